"""The documented limits (docs/language.md): beyond them a clean located error, never a
RecursionError, MemoryError or traceback; an endless loop can be interrupted."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys

import pytest

from mciscript.cli import main
from mciscript.loader import MAX_FILE_BYTES
from mciscript.parser import MAX_NESTING


def run(tmp_path, text: str, *options: str) -> tuple[int, str, str]:
    path = tmp_path / "p.mci"
    path.write_text(text)
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "kinematic", *options, str(path)], out, err)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize(
    "text",
    [
        "x = " + "(" * 10_000 + "1" + ")" * 10_000 + "\n",
        "x = " + "[" * 10_000 + "]" * 10_000 + "\n",
        "x = " + "-" * 10_000 + "1\n",
        "x = 1" + " + 1" * 10_000 + "\n",
        "if true { " * 10_000 + "}" * 10_000 + "\n",
        "x = p" + ".x" * 10_000 + "\n",
    ],
    ids=["parentheses", "lists", "minus", "chain", "blocks", "fields"],
)
def test_ten_thousand_levels_of_nesting_are_a_clean_syntax_error(tmp_path, text):
    code, _, err = run(tmp_path, text)
    assert code == 3
    assert f"nested too deeply (more than {MAX_NESTING} levels" in err
    assert "p.mci:1:" in err and "Traceback" not in err


def test_a_ten_megabyte_program_runs(tmp_path):
    big = "a" * (10 * 1024 * 1024)
    code, out, err = run(tmp_path, f'servoON\ns = "{big}"\nprint len(s)\n')
    assert (code, out) == (0, f"{len(big)}\n"), err


def test_a_program_over_the_file_limit_is_refused_cleanly(tmp_path):
    path = tmp_path / "huge.mci"
    path.write_bytes(b"#" * (MAX_FILE_BYTES + 10))
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", str(path)], out, err) == 2
    assert "larger than the limit" in err.getvalue()


def test_a_million_element_list(tmp_path):
    code, out, err = run(tmp_path, "l = range(1000000)\nm = l + l\nprint len(m), m[999999], max(l)\n")
    assert (code, out) == (0, "1000000 1999998 999999\n"), err


def test_a_range_above_the_limit_is_a_clean_error(tmp_path):
    code, _, err = run(tmp_path, "l = range(100000000)\n")
    assert code == 1 and "range of 100,000,000 numbers is more than the limit" in err


def test_recursion_beyond_the_limit_is_a_clean_error(tmp_path):
    code, _, err = run(tmp_path, "def f(n) { return f(n + 1) }\nprint f(0)\n")
    assert code == 1 and "nested more than 1000 deep" in err and "Traceback" not in err


@pytest.mark.parametrize("body", ["", "wait 0.001"])
def test_an_endless_loop_can_be_interrupted(tmp_path, body):
    path = tmp_path / "loop.mci"
    # "looping" is printed by the loop itself, on line 2: the signal can only come in the loop.
    path.write_text(f'n = 0\nwhile true {{ n = n + 1; if n == 2 {{ print "looping" }}; {body} }}\n')
    process = subprocess.Popen([sys.executable, "-m", "mciscript", "run", "--backend", "kinematic", str(path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dict(os.environ, PYTHONUNBUFFERED="1"))
    assert process.stdout.readline() == "looping\n"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=600)  # a safety net: the run ends at once
    assert process.returncode == 130
    assert "interrupted at" in err and "loop.mci:2" in err


def test_an_endless_loop_is_bounded_by_the_step_budget(tmp_path):
    code, _, err = run(tmp_path, "while true { }\n", "--step-budget", "10000")
    assert code == 1 and "step budget of 10000" in err


# ---- --time-limit ------------------------------------------------------------------------------

_LONG_MOVE = "servoON\nmovePTPJointRel [0, 0, 0, -30, 0, 0, 0]\n"


def _final_row(record) -> list[float]:
    rows = record.read_text().splitlines()[1:]
    return [float(v) for v in rows[-1].split(",")]


@pytest.mark.parametrize("waiting, line", [("wait 5\n", 3), ("sync\n", 3), ("", 2)], ids=["wait", "sync", "end"])
def test_the_time_limit_stops_the_arm_where_the_program_waits(tmp_path, waiting, line):
    record = tmp_path / "run.csv"
    code, out, err = run(tmp_path, _LONG_MOVE + waiting + 'print "after"\n', "--time-limit", "0.3", "--record", str(record))
    assert code == 1 and "the time limit of 0.3 s is used up" in err, err
    assert f"p.mci:{line}:" in err and "Traceback" not in err
    assert "after" not in out or waiting == ""
    final = _final_row(record)
    assert 0.3 < final[0] < 1.0  # braked from 0.3 s, well before the move's end
    assert final[1:8] == final[8:15]  # at rest: the arm is where it was told to be
    assert final[4] > -165.0 + 1.0  # stopped short of the target (J4 = -165)


def test_an_error_right_at_the_time_limit_still_brings_the_arm_to_rest(tmp_path):
    record = tmp_path / "run.csv"
    program = "servoON\nsetSpeedJoint 20\nmovePTPJointRel [0, 0, 0, -30, 0, 0, 0]\nwait 0.5\nassert false\n"
    code, _, err = run(tmp_path, program, "--time-limit", "0.5", "--record", str(record))
    assert code == 1 and "assertion failed" in err
    final = _final_row(record)
    assert final[0] > 0.5 and final[1:8] == final[8:15]  # it braked past the limit, to rest


def test_reaching_the_time_limit_exactly_is_not_an_error(tmp_path):
    program = _LONG_MOVE + 'sync\nprint "synced"\n'
    code, out, _ = run(tmp_path, program, "--trace")
    end = float(out.splitlines()[-2].split("]")[0].strip("[ "))  # "[  0.782] L3 sync -> OK"
    assert run(tmp_path, program, "--time-limit", f"{end:.3f}")[:2] == (0, "synced\n")
    assert run(tmp_path, _LONG_MOVE, "--time-limit", f"{end:.3f}")[0] == 0  # the end of the program too
    assert run(tmp_path, program, "--time-limit", f"{end - 0.001:.3f}")[0] == 1
    for waits in ("wait 0.7\nwait 0.3\n", "wait 0.3\nwait 0.7\n"):
        assert run(tmp_path, waits + "print 1\n", "--time-limit", "1")[:2] == (0, "1\n")


def test_a_program_within_its_time_limit_is_not_touched(tmp_path):
    code, out, err = run(tmp_path, _LONG_MOVE + "sync\nwait 2\nprint \"done\"\n", "--time-limit", "30")
    assert (code, out) == (0, "done\n"), err


def test_the_time_limit_bounds_a_recursion_of_real_moves(tmp_path):
    program = "servoON\ndef bounce(p) {\n    movePTPCartesianRel pose(0, 0, 50, 0, 0, 0)\n" \
              "    movePTPCartesianRel pose(0, 0, -50, 0, 0, 0)\n    sync\n    bounce p\n}\nbounce 1\n"
    code, _, err = run(tmp_path, program, "--time-limit", "20")
    assert code == 1 and "p.mci:5:5: error: the time limit of 20 s is used up" in err, err


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "soon"])
def test_a_time_limit_must_be_a_positive_number_of_seconds(tmp_path, value):
    code, _, err = run(tmp_path, "servoON\n", "--time-limit", value)
    assert code == 2 and "not a number of seconds above 0" in err


# ---- regressions from fuzzing (bench/fuzz.py) -------------------------------------------------


def test_a_sync_timeout_above_the_wait_limit_is_clamped(tmp_path):
    code, out, err = run(tmp_path, "sync 3601\nprint rc\n")
    assert (code, out) == (0, "OK\n"), err


def test_a_string_doubled_in_a_loop_stops_at_its_limit(tmp_path):
    code, _, err = run(tmp_path, 's = "ab"\nrepeat 40 { s = s + s }\n')
    assert code == 1 and "more than the limit of 10,000,000" in err


def test_a_million_elements_print_and_more_are_refused(tmp_path):
    code, out, err = run(tmp_path, "print range(1000000)\n")
    assert code == 0 and out.startswith("[0, 1, 2, ") and out.endswith(", 999999]\n"), err
    code, out, err = run(tmp_path, "x = range(10000000)\nprint len(x)\nprint x\n")  # found by fuzzing: 8 s of output
    assert (code, out) == (1, "10000000\n") and "too large to print (more than 1,000,000 elements" in err


def test_a_list_holding_itself_twice_per_level_cannot_print_forever(tmp_path):
    code, out, err = run(tmp_path, "x = []\nrepeat 40 { x = [x, x] }\nprint len(x)\nprint x\n")
    assert (code, out) == (1, "2\n") and "too large to print" in err


@pytest.mark.parametrize("loop", ["repeat 1", "while false", "for i in []"])
def test_loops_nested_up_to_the_limit_are_checked_without_recursion_errors(tmp_path, loop):
    depth = MAX_NESTING - 5
    code, _, err = run(tmp_path, f"{loop} {{ " * depth + "}" * depth + "\n")
    assert code == 0, err


def test_the_same_refused_linear_move_in_a_loop_is_refused_every_time(tmp_path):
    program = "servoON\nn = 0\nrepeat 300 {\n    try moveLinearCartesianAbs pose(4, 8, 8, 0, 90, 45)\n" \
              "    if rc == VALUE_ERR { n = n + 1 }\n}\nprint n\n"
    code, out, err = run(tmp_path, program)
    assert (code, out) == (0, "300\n"), err


def test_an_include_whose_name_holds_a_nul_byte_is_a_located_error(tmp_path):
    path = tmp_path / "p.mci"
    path.write_bytes(b'servoON\ninclude "_cycle_b.\x00ci"\n')  # found by fuzzing: ValueError from os.path
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", str(path)], out, err) == 3
    assert "p.mci:2:1: error: cannot include '_cycle_b.\\0ci': a file name cannot contain a NUL character" in err.getvalue()


def test_an_include_of_a_fifo_is_refused_instead_of_waiting_for_a_writer(tmp_path):
    os.mkfifo(tmp_path / "pipe.mci")
    code, _, err = run(tmp_path, 'include "pipe.mci"\n')
    assert code == 3 and "p.mci:1:1: error: cannot include 'pipe.mci': not a regular file" in err


def test_a_robot_profile_that_is_a_folder_is_named_as_one(tmp_path):
    (tmp_path / "arm.toml").mkdir()
    code, _, err = run(tmp_path, "servoON\n", "--robot", str(tmp_path / "arm.toml"))
    assert code == 2 and "is a folder, not a .toml file" in err


@pytest.mark.parametrize("body", ["x = range(100000)", "x = l + l", "x = l * 2", "x = -l", "print len(l)", "x = max(l)"])
def test_the_step_budget_counts_work_on_long_lists(tmp_path, body):
    # found by fuzzing: 1,000 recursive calls each making range(10000000) are bounded, but took 20 minutes
    program = f"l = range(100000)\nrepeat 500 {{\n    {body}\n}}\n"  # 500 rounds alone are within the budget
    assert run(tmp_path, program.replace(body, "x = 1"), "--step-budget", "1000")[0] == 0
    code, _, err = run(tmp_path, program, "--step-budget", "1000")
    assert code == 1 and "the step budget of 1000 loop iterations and calls is used up" in err


def test_a_single_long_list_can_use_up_the_step_budget(tmp_path):
    code, _, err = run(tmp_path, "x = range(10000000)\n", "--step-budget", "500")
    assert code == 1 and "p.mci:1:5: error: the step budget of 500 loop iterations and calls is used up " \
                         "(long lists count too: a step per 10,000 elements)" in err


def test_without_a_step_budget_long_lists_are_not_counted(tmp_path):
    code, out, err = run(tmp_path, "l = range(100000)\nrepeat 2000 { x = l * 2 }\nprint len(x)\n")
    assert (code, out) == (0, "100000\n"), err


def test_comparing_lists_counts_against_the_step_budget(tmp_path):
    program = "a = range(300000)\nb = range(300000)\nrepeat 5 {\n    x = a == b\n}\n"  # each list 30 steps
    assert run(tmp_path, program.replace("a == b", "1"), "--step-budget", "200")[0] == 0
    code, _, err = run(tmp_path, program, "--step-budget", "200")
    assert code == 1 and "p.mci:4:9: error: the step budget of 200 loop iterations and calls is used up" in err


def test_nested_lists_count_as_often_as_they_are_compared(tmp_path):
    # found in review: a list holding another twice at each level is 40 steps to build and 2**40
    # elements to compare; the comparison hung with any step budget
    program = "a = [1]\nb = [1]\nrepeat 40 {\n    a = [a, a]\n    b = [b, b]\n}\nprint a != b\n"
    code, _, err = run(tmp_path, program, "--step-budget", "100")
    assert code == 1 and "p.mci:7:7: error: the step budget of 100 loop iterations and calls is used up" in err


def test_lists_nested_deeper_than_pythons_stack_compare(tmp_path):
    program = ("a = [1]\nb = [1]\nrepeat 100000 {\n    a = [a]\n    b = [b]\n}\n"
               "print a == b, a != b, [1, [2, \"x\"]] == [1, [2, \"y\"]], [[1, 2]] == [[1, 2]]\n")
    code, out, err = run(tmp_path, program)
    assert (code, out) == (0, "true false false true\n"), err


def test_a_wait_beyond_its_limit_is_an_error_that_names_the_limit(tmp_path):
    code, _, err = run(tmp_path, "wait 3601\n")
    assert code == 1 and "p.mci:1:6: error: wait 3601 is longer than the limit of 3600 s" in err


def test_a_refused_target_shows_the_decimals_that_tell_it_from_its_bound(tmp_path):
    program = ("servoON\ntry movePTPJointAbs [0, -45, 0, -176.0001, 0, 90, 45]\nprint rc\n"
               "setSoftLimitCartesian limit(-855, 855), limit(-855, 855), limit(-360, 1190)\n"
               "try movePTPCartesianAbs pose(855.0001, 0, 300, 180, 0, 0)\nprint rc\n")
    code, out, err = run(tmp_path, program)
    assert (code, out.splitlines()) == (0, [
        'VALUE_ERR "the target: J4 at -176.0001 is outside its soft limit -176..-4"',
        'VALUE_ERR "the target: the control point would be at x = 855.0001 mm, outside the Cartesian soft limit -855..855"',
    ]), err
