"""The command line: subcommands, options and exit codes (LANGUAGE.md §6, §7)."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import pytest

from mciscript.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def mci(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), out, err)
    return code, out.getvalue(), err.getvalue()


def write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_run_ok(tmp_path):
    code, out, err = mci("run", write(tmp_path, "p.mci", "servoON\nprint 1 + 1\n"))
    assert (code, out, err) == (0, "2\n", "")


def test_run_stops_at_a_value_err_with_exit_1(tmp_path):
    path = write(tmp_path, "p.mci", "print 1\nsetSpeedJoint 150\nprint 2\n")
    code, out, err = mci("run", path)
    assert code == 1
    assert out == "1\n"
    assert err.splitlines() == [
        f"{path}:2:1: error: setSpeedJoint returned VALUE_ERR: speed ratio 150 is outside 1..100",
        "    setSpeedJoint 150",
        "    ^",
    ]


def test_check_reports_five_located_errors_and_exits_3(tmp_path):
    path = write(tmp_path, "p.mci", "servoOn\nsetSpeedJoint 1, 2\nx = y\nbreak\ngetState -> a, b\n")
    code, out, err = mci("check", path)
    assert code == 3
    located = [line for line in err.splitlines() if ": error: " in line]
    assert [line.split(":")[1] for line in located] == ["1", "2", "3", "4", "5"]
    assert err.splitlines()[-1] == "5 errors"


def test_check_of_a_good_file_says_so(tmp_path):
    code, out, err = mci("check", write(tmp_path, "a.mci", "servoON\n"), write(tmp_path, "b.mci", "print 1\n"))
    assert (code, out, err) == (0, "2 files checked, no errors\n", "")


def test_run_with_a_syntax_error_runs_nothing(tmp_path):
    code, out, err = mci("run", write(tmp_path, "p.mci", 'print "ran"\nx = (1,\n'))
    assert code == 3 and out == ""
    assert err.endswith("1 error; nothing was run\n")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "no/such/file.mci"], "cannot open 'no/such/file.mci': no such file"),
        (["run"], "the following arguments are required: FILE"),
        (["run", "--frobnicate", "x.mci"], "unrecognized arguments: --frobnicate"),
        (["run", "--backend", "warp", "x.mci"], "invalid choice: 'warp'"),
        (["frob"], "invalid choice: 'frob'"),
        (["commands", "servoOn"], "no command 'servoOn' (did you mean 'servoON'?)"),
        (["test", "no/such/dir"], "no such file or folder: no/such/dir"),
        (["scan", "--port", "loop://", "--baud", "12345"], "'12345' is not a rate a DYNAMIXEL can be set to (9600, 57600,"),
    ],
)
def test_wrong_command_lines_exit_2(argv, message):
    code, out, err = mci(*argv)
    assert code == 2
    assert message in err


def test_spaces_of_other_scripts_stay_as_they_are_in_an_error(tmp_path):
    path = tmp_path / "テスト\u3000a.mci"  # an ideographic space, in the name and the message
    path.write_text('assert false, "ロボット\u3000停止\u00a0!"\n')
    out, err = io.StringIO(), io.StringIO()
    assert main(["run", "--backend", "kinematic", str(path)], out, err) == 1
    assert err.getvalue().startswith(f"{path}:1:1: error: assertion failed: ロボット\u3000停止\u00a0!\n")


def test_a_file_name_with_an_escape_sequence_is_shown_harmlessly_where_the_run_stopped(tmp_path):
    (tmp_path / "\x1b[31mred.mci").write_text("servoON\nmovePTPJointRel [0, 0, 0, -30, 0, 0, 0]\n")
    path = tmp_path / "main.mci"
    path.write_text('include "\x1b[31mred.mci"\n')
    out, err = io.StringIO(), io.StringIO()
    assert main(["run", "--backend", "kinematic", "--time-limit", "0.1", str(path)], out, err) == 1
    assert err.getvalue().startswith(f"{tmp_path}/\u241b[31mred.mci:2: error: the time limit of 0.1 s is used up")
    assert "\x1b" not in err.getvalue()


def test_a_test_run_with_no_program_to_test_is_a_usage_error_not_a_pass(tmp_path):
    (tmp_path / "_library.mci").write_text("x = 1\n")
    code, out, err = mci("test", str(tmp_path))
    assert (code, out) == (2, "") and f"no programs to test in {tmp_path}" in err


def test_run_of_a_folder_is_a_usage_error(tmp_path):
    code, _, err = mci("run", str(tmp_path))
    assert code == 2 and "is a folder" in err


def test_unknown_robot_profile_is_a_usage_error(tmp_path):
    code, _, err = mci("run", "--robot", "r2d2", write(tmp_path, "p.mci", "servoON\n"))
    assert code == 2 and "r2d2" in err


def test_the_serial_backend_needs_a_profile_with_servos_and_a_port(tmp_path):
    path = write(tmp_path, "p.mci", "servoON\n")
    code, _, err = mci("run", "--backend", "serial", "--port", "/dev/null", path)
    assert code == 2 and "the panda profile has no [serial] table" in err
    code, _, err = mci("run", "--backend", "serial", "--robot", "crane_x7", path)
    assert code == 2 and "--backend serial needs --port" in err
    code, _, err = mci("run", "--backend", "serial", "--robot", "crane_x7", "--port", "", path)
    assert code == 2 and "--backend serial needs --port" in err


@pytest.mark.parametrize("flag", [["--gui"], ["--snapshot", "x.png"], ["--movie", "x.gif"], ["--scene", "s.toml"]])
def test_simulator_options_are_refused_on_other_backends(tmp_path, flag):
    code, _, err = mci("run", "--backend", "kinematic", *flag, write(tmp_path, "p.mci", "servoON\n"))
    assert code == 2 and "goes with --backend sim" in err


def test_non_utf8_file_is_a_located_error(tmp_path):
    path = tmp_path / "p.mci"
    path.write_bytes(b'print "caf\xe9"\n')
    code, _, err = mci("check", str(path))
    assert code == 3
    assert f"{path}:1:11: error: the file is not UTF-8 text (byte 0xe9)" in err


def test_commands_lists_all_44_with_units_codes_and_revisions():
    from mciscript.commands import COMMANDS

    code, out, _ = mci("commands")
    assert code == 0
    for name in COMMANDS:
        assert name in out
    assert "degree" in out and "FULL_MOTION_QUEUE_ERR" in out
    assert out.count("JARA 20140205 only") == 6  # the note at the top and the five JARA commands


def test_commands_name_shows_one_command_in_full():
    code, out, _ = mci("commands", "movePTPJointAbs")
    assert code == 0
    assert "jointPoints" in out and "degree" in out and "VALUE_ERR" in out
    assert "MCI revision: NEDO 20100318 and JARA 20140205." in out
    code, out, _ = mci("commands", "goHome")
    assert code == 0 and "MCI revision: JARA 20140205 only." in out


def test_help_and_version():
    code, out, _ = mci("--help")
    assert code == 0 and "run" in out and "check" in out
    for sub in ("run", "check", "repl", "test", "commands"):
        code, out, _ = mci(sub, "--help")
        assert code == 0 and "usage: mci " + sub in out
    code, out, _ = mci("--version")
    assert code == 0 and out.startswith("mci ")


def test_trace_option(tmp_path):
    code, out, _ = mci("run", "--trace", write(tmp_path, "p.mci", "servoON\nprint 1\n"))
    assert out == "[  0.000] L1 servoON -> OK\n1\n"


def test_mci_test_passes_and_a_broken_expectation_fails_with_a_diff(tmp_path):
    good = write(tmp_path, "good.mci", "print 1  # expect: 1\n")
    bad = write(tmp_path, "bad.mci", "print 1\nprint 2\n# expect: 1\n# expect: 3\n")
    code, out, _ = mci("test", good)
    assert code == 0 and out.splitlines()[-1] == "1 passed, 0 failed"
    code, out, _ = mci("test", str(tmp_path))
    assert code == 1
    assert out.splitlines()[-1] == "1 passed, 1 failed"
    assert f"FAIL {bad}" in out
    assert "-3" in out and "+2" in out  # the unified diff of stdout


def test_mci_test_update_rewrites_out_files_from_a_real_run(tmp_path):
    write(tmp_path, "p.mci", "print 6 * 7\n")
    out_file = tmp_path / "p.out"
    out_file.write_text("stale\n")
    code, _, _ = mci("test", str(tmp_path))
    assert code == 1
    code, _, _ = mci("test", "--update", str(tmp_path))
    assert code == 0 and out_file.read_text() == "42\n"


def test_expect_error_and_exit_lines(tmp_path):
    write(tmp_path, "e.mci", "# expect error: e.mci:2:1: error: assertion failed: 1 == 2\nassert 1 == 2\n")
    write(tmp_path, "s.mci", "# expect error: unknown variable 'q'\n# expect exit: 3\nprint q\n")
    code, out, _ = mci("test", str(tmp_path))
    assert code == 0, out


def test_mci_options_line(tmp_path):
    write(tmp_path, "t.mci", "# mci: --trace\nservoON\n# expect: [  0.000] L2 servoON -> OK\n")
    code, out, _ = mci("test", str(tmp_path))
    assert code == 0, out


def test_python_dash_m_and_the_console_script_are_the_same(tmp_path):
    path = write(tmp_path, "p.mci", "print 40 + 2\n")
    result = subprocess.run([sys.executable, "-m", "mciscript", "run", path], capture_output=True, text=True)
    assert (result.returncode, result.stdout) == (0, "42\n")
    bad = write(tmp_path, "bad.mci", "setSpeedJoint 0\n")
    result = subprocess.run([sys.executable, "-m", "mciscript", "run", bad], capture_output=True, text=True)
    assert result.returncode == 1 and "Traceback" not in result.stderr


def test_check_reports_unreadable_files_and_goes_on(tmp_path):
    a = write(tmp_path, "a.mci", "servoOn\n")
    b = write(tmp_path, "b.mci", "x = y\n")
    code, out, err = mci("check", a, str(tmp_path / "missing.mci"), b)
    assert code == 2
    assert "cannot open" in err and "a.mci:1:1" in err and "b.mci:1:5" in err and "2 errors" in err


def test_a_byte_order_mark_is_not_part_of_the_program(tmp_path):
    path = tmp_path / "bom.mci"
    path.write_bytes(b"\xef\xbb\xbfprint 1\n")
    assert mci("run", str(path))[:2] == (0, "1\n")


def test_special_files_are_read_with_a_bound(tmp_path):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    code, _, err = mci("check", "/dev/zero")
    assert code == 2 and "larger than the limit" in err
    path = write(tmp_path, "p.mci", 'include "/dev/zero"\n')
    code, _, err = mci("check", path)
    assert code == 3 and "cannot include '/dev/zero': not a regular file" in err  # an include must be a file


def test_an_include_chain_deeper_than_the_limit_is_a_clean_error(tmp_path):
    from mciscript.loader import MAX_INCLUDE_DEPTH

    for i in range(MAX_INCLUDE_DEPTH + 5):
        (tmp_path / f"f{i}.mci").write_text(f'include "f{i + 1}.mci"\n')
    (tmp_path / f"f{MAX_INCLUDE_DEPTH + 5}.mci").write_text("print 1\n")
    code, _, err = mci("check", str(tmp_path / "f0.mci"))
    assert code == 3 and f"includes nest more than {MAX_INCLUDE_DEPTH} files deep" in err


def test_golden_expectations(tmp_path):
    write(tmp_path, "a.mci", 'print "a "\n# expect: a \nprint "# expect: 5"  # expect: # expect: 5\n')
    write(tmp_path, "b.mci", "setSpeedJoint 150\n# expect exit: 1\n")
    write(tmp_path, "c.mci", '# mci: "unclosed\nprint 1\n')
    code, out, _ = mci("test", str(tmp_path))
    assert out.splitlines()[-1] == "2 passed, 1 failed", out
    assert "the '# mci:' options cannot be read" in out


MOTION_PROGRAM = """
servoON
home = [0, -45, 0, -135, 0, 90, 45]
movePTPJointAbs home + [20, 10, 0, 10, 0, 0, 0]
movePTPCartesianRel pose(0, 50, -50, 0, 0, 10)
moveLinearCartesianRel pose(30, 0, 0, 0, 0, 0)
wait 0.3
pause
getFeedbackPosJoint -> q
print q
resume
closeGripper
sync
getFeedbackPosCartesian -> p
print p
"""


def test_the_same_program_gives_byte_identical_traces_in_every_process(tmp_path):
    path = write(tmp_path, "p.mci", MOTION_PROGRAM)
    outputs = set()
    for seed in ("0", "1", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        result = subprocess.run([sys.executable, "-m", "mciscript", "run", "--trace", path],
                                capture_output=True, text=True, env=env)
        assert result.returncode == 0, result.stderr
        outputs.add(result.stdout)
    assert len(outputs) == 1
    assert "moveLinearCartesianRel" in outputs.pop()


def test_realtime_paces_the_clock_to_the_wall(tmp_path):
    import time

    path = write(tmp_path, "p.mci", "servoON\nmovePTPJointRel [10, 0, 0, 0, 0, 0, 0]\nsync\nwait 0.2\nprint 1\n")
    t0 = time.monotonic()
    code, out, err = mci("run", "--realtime", path)
    elapsed = time.monotonic() - t0
    assert (code, out) == (0, "1\n"), err
    assert elapsed >= 0.2 + 0.3  # the move (about 0.45 s) and the wait took wall time


def test_control_characters_of_a_source_line_are_shown_harmlessly_in_an_error(tmp_path):
    path = tmp_path / "ctl.mci"
    path.write_bytes("x = 1 +\x1b]0;pwned\x07 \u202e\n".encode())  # would retitle the terminal and reverse the text
    out, err = io.StringIO(), io.StringIO()
    assert main(["check", str(path)], out, err) == 3
    excerpt = err.getvalue().splitlines()[1:3]
    assert excerpt == ["    x = 1 +\u241b]0;pwned\u2407 \ufffd", "           ^"]
    assert not any(ch in err.getvalue() for ch in "\x1b\x07\u202e")


def test_an_error_message_quoting_the_programs_text_sends_no_escape_sequence(tmp_path):
    """The message itself (an assert's text, an include's file name) is shown as the source line is."""
    for text, code in [('assert false, "\x1b[31mRED\x1b[0m"\n', 1), ('include "\x1b]0;pwned\x07.mci"\n', 3),
                       ('assert false, ["\x1b[2J"]\n', 1)]:
        path = tmp_path / "esc.mci"
        path.write_bytes(text.encode())
        out, err = io.StringIO(), io.StringIO()
        assert main(["run", "--backend", "kinematic", str(path)], out, err) == code
        header = err.getvalue().splitlines()[0]
        assert "\u241b" in header, header  # the message quotes the text, ESC as its picture
        assert not any(ch in err.getvalue() for ch in "\x1b\x07"), err.getvalue()
