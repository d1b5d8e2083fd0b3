"""`mci test` on golden programs it cannot test as written: each is a FAIL with the reason,
and the run goes on with the next program (docs/testing.md)."""

from __future__ import annotations

import io
import os
import subprocess
import sys

import pytest

from mciscript.cli import main
from mciscript.loader import MAX_FILE_BYTES

GOOD = "print 1  # expect: 1\n"


def mci_test(*argv: str) -> tuple[int, dict[str, list[str]], str]:
    """Run `mci test ARGV` in-process: the exit code, each program's reasons ([] for a PASS), the summary."""
    out, err = io.StringIO(), io.StringIO()
    code = main(["test", *argv], out, err)
    return (code, *read_report(out.getvalue()))


def read_report(text: str) -> tuple[dict[str, list[str]], str]:
    lines = text.splitlines()
    report: dict[str, list[str]] = {}
    program = None
    for line in lines[:-1]:
        if line.startswith(("PASS ", "FAIL ")):
            program = line[5:]
            report[program] = []
        else:
            report[program].append(line.strip())
    return report, lines[-1] if lines else ""


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A scratch folder to run `mci test` from, so that paths read as a user types them."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_an_out_file_that_is_a_folder_or_not_utf8_fails_its_program_only(folder):
    (folder / "a.mci").write_text("print 1\n")
    (folder / "a.out").mkdir()
    (folder / "b.mci").write_text("print 1\n")
    (folder / "b.out").write_bytes(b"\xff\xfe\x00bin")
    (folder / "c.mci").write_text(GOOD)
    code, report, summary = mci_test("a.mci", "b.mci", "c.mci")
    assert report == {
        "a.mci": ["a.out is a folder"],
        "b.mci": ["b.out is not UTF-8 text (byte 0xff)"],
        "c.mci": [],
    }
    assert (code, summary) == (1, "1 passed, 2 failed")


@pytest.mark.skipif(not os.path.exists("/proc/version"), reason="needs /proc/version, a file nobody can write")
def test_update_reports_an_out_file_that_cannot_be_written_and_updates_the_others(folder):
    (folder / "c.mci").write_text("print 1\n")
    (folder / "c.out").symlink_to("/proc/version")
    (folder / "d.mci").write_text("print 6 * 7\n")
    (folder / "d.out").write_text("stale\n")
    code, report, summary = mci_test("--update", "c.mci", "d.mci")
    assert [reason.split(": ")[0] for reason in report["c.mci"]] == ["cannot write c.out"]
    assert report["d.mci"] == []
    assert (folder / "d.out").read_text() == "42\n"
    assert (code, summary) == (1, "1 passed, 1 failed")


def test_a_program_that_is_too_large_or_not_utf8_fails(folder):
    with open(folder / "big.mci", "wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: no disk is used
    (folder / "latin1.mci").write_bytes(b'print "caf\xe9"\n')
    (folder / "c.mci").write_text(GOOD)
    code, report, summary = mci_test(".")
    assert report == {
        "./big.mci": [f"./big.mci is larger than the limit of {MAX_FILE_BYTES} bytes"],
        "./c.mci": [],
        "./latin1.mci": ["./latin1.mci is not UTF-8 text (byte 0xe9)"],
    }
    assert (code, summary) == (1, "1 passed, 2 failed")


def mci_test_in_a_process(folder, *argv: str) -> tuple[int, dict[str, list[str]], str]:
    """`mci test` in a child process, for what would block or end the process running the tests
    (the generous timeout only keeps a regression from hanging the suite)."""
    result = subprocess.run([sys.executable, "-m", "mciscript", "test", *argv], cwd=folder,
                            capture_output=True, text=True, timeout=300, env=dict(os.environ, DISPLAY=""))
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr
    return (result.returncode, *read_report(result.stdout))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_program_or_out_file_that_is_a_fifo_fails_instead_of_blocking(folder):
    os.mkfifo(folder / "fifo.mci")
    (folder / "p.mci").write_text("print 1\n")
    os.mkfifo(folder / "p.out")
    (folder / "c.mci").write_text(GOOD)
    code, report, summary = mci_test_in_a_process(folder, "--update", "fifo.mci", "p.mci", "c.mci")
    assert report == {
        "fifo.mci": ["fifo.mci is not a regular file"],
        "p.mci": ["p.out is not a regular file"],
        "c.mci": [],
    }
    assert (code, summary) == (1, "1 passed, 2 failed")


def test_gui_in_the_mci_options_is_refused_without_opening_a_window(folder):
    (folder / "d.mci").write_text("# mci: --gui\n" + GOOD)
    (folder / "c.mci").write_text(GOOD)
    code, report, summary = mci_test_in_a_process(folder, "d.mci", "c.mci")
    assert report["d.mci"] == ["the '# mci:' option --gui cannot be used in a golden test: "
                               "it needs a display and paces the run to the wall clock"]
    assert report["c.mci"] == []
    assert (code, summary) == (1, "1 passed, 1 failed")


def test_realtime_and_output_files_in_the_mci_options_are_refused(folder):
    (folder / "r.mci").write_text("# mci: --realtime\n" + GOOD)
    program = "# mci: --backend kinematic --record l.mci\n" + GOOD
    (folder / "l.mci").write_text(program)
    (folder / "p.mci").write_text("# mci: --backend kinematic --plo=p.out\n" + GOOD)  # an abbreviation
    code, report, summary = mci_test("r.mci", "l.mci", "p.mci")
    assert report["r.mci"] == ["the '# mci:' option --realtime cannot be used in a golden test: "
                               "it paces the run to the wall clock, so the run is slow and its times vary"]
    assert report["l.mci"] == ["the '# mci:' option --record cannot be used in a golden test: "
                               "a golden test writes no files; it compares stdout, stderr and the exit code"]
    assert report["p.mci"][0].startswith("the '# mci:' option --plot cannot be used")
    assert (folder / "l.mci").read_text() == program
    assert not (folder / "p.out").exists()
    assert (code, summary) == (1, "0 passed, 3 failed")


def test_mci_options_that_name_a_program_file_are_refused(folder):
    (folder / "f.mci").write_text("# mci: other.mci\n" + GOOD)
    (folder / "g.mci").write_text("# mci: --trace g.mci\n" + GOOD)
    code, report, _ = mci_test("f.mci", "g.mci")
    assert report == {
        "f.mci": ["the '# mci:' options may not name a program file (other.mci): `mci test` runs f.mci itself"],
        "g.mci": ["the '# mci:' options may not name a program file (g.mci): `mci test` runs g.mci itself"],
    }
    assert code == 1


@pytest.mark.parametrize("lines, reason", [
    ("# expect error:\nassert 1 == 2\n", "line 1: '# expect error:' needs the text to find in stderr"),
    ("print 1\n# expect error:   \n", "line 2: '# expect error:' needs the text to find in stderr"),
    ("# expect exit: -1\n", "line 1: '# expect exit: -1' can never match: an exit code is a whole number 0..255"),
    ("# expect exit: 256\n", "line 1: '# expect exit: 256' can never match: an exit code is a whole number 0..255"),
    ("# expect exit: one\n", "line 1: '# expect exit: one' can never match: an exit code is a whole number 0..255"),
    ("# expect exit: " + "9" * 5000 + "\n",
     "line 1: '# expect exit: 99999999999999999999...' can never match: an exit code is a whole number 0..255"),
    ("# expect exit: 0\n# expect exit: 1\n", "line 2: a second '# expect exit:' (the first is on line 1)"),
])
def test_malformed_expectations_are_refused_with_their_line(folder, lines, reason):
    (folder / "m.mci").write_text(lines)
    code, report, summary = mci_test("m.mci")
    assert report == {"m.mci": [reason]}
    assert (code, summary) == (1, "0 passed, 1 failed")


def test_well_formed_exit_expectations_still_pass(folder):
    (folder / "zero.mci").write_text("print 1  # expect: 1\n# expect exit: 0\n")
    (folder / "one.mci").write_text("# expect exit: 1\nsetSpeedJoint 150\n")
    code, report, summary = mci_test("zero.mci", "one.mci")
    assert (code, summary) == (0, "2 passed, 0 failed"), report
