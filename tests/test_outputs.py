"""The files a run writes (--record, --plot, --snapshot, --movie) and its stdout: checked before
the run, never overwriting an input, and a failure to write is a message and an exit code."""

from __future__ import annotations

import errno
import io
import os

import pytest

from mciscript.cli import main

PROGRAM = "servoON\nmovePTPJointRel [0, 0, 0, -10, 0, 0, 0]\nsync\nprint \"done\"\n"


def run(tmp_path, *options: str, program: str = PROGRAM, stdout=None) -> tuple[int, str, str]:
    path = tmp_path / "p.mci"
    path.write_text(program)
    out, err = stdout or io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "kinematic", *options, str(path)], out, err)
    return code, out.getvalue() if isinstance(out, io.StringIO) else "", err.getvalue()


@pytest.mark.parametrize("options, message", [
    (["--plot", "out.xyz"], "--plot writes .png, .pdf or .svg files; 'out.xyz' has another ending"),
    (["--plot", "out"], "--plot writes .png, .pdf or .svg files"),
    (["--plot", ""], "--plot needs a file name"),
    (["--record", ""], "--record needs a file name"),
    (["--plot", "missing/x.png"], "cannot write 'missing/x.png': the folder 'missing' does not exist"),
    (["--record", "."], "cannot write '.': it is a folder"),
    (["--record", "/proc/x.csv"], "cannot write '/proc/x.csv'"),
    (["--record", "p.mci"], "--record p.mci would overwrite the program"),
    (["--record", "same.png", "--plot", "same.png"], "--plot same.png would overwrite the file of --record"),
])
def test_an_output_that_cannot_be_written_is_refused_before_anything_runs(tmp_path, monkeypatch, options, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.mci").write_text(PROGRAM)
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "kinematic", *options, "p.mci"], out, err)
    assert (code, out.getvalue()) == (2, "")  # nothing ran
    assert message in err.getvalue()
    assert (tmp_path / "p.mci").read_text() == PROGRAM
    assert sorted(os.listdir(tmp_path)) == ["p.mci"]  # and nothing was left behind


@pytest.mark.parametrize("name", ["arm.toml", "arm.TOML", "arm.cfg"])  # --robot takes any path with a /
def test_the_record_would_not_overwrite_the_robot_profile(tmp_path, name):
    from pathlib import Path

    import mciscript.backends

    profile = tmp_path / name
    profile.write_text((Path(mciscript.backends.__file__).parent / "robots" / "panda.toml").read_text())
    code, _, err = run(tmp_path, "--robot", str(profile), "--record", str(profile))
    assert code == 2 and "would overwrite the robot profile" in err


def test_an_output_may_not_overwrite_the_shipped_profile_its_model_or_any_of_mciscripts_own_files(tmp_path, monkeypatch):
    import mciscript
    from mciscript import cli, recording
    from mciscript.profile import load_profile, profile_file, urdf_file

    # (should the checks ever let one through, nothing is written: the writers are stand-ins)
    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: io.StringIO())
    monkeypatch.setattr(recording, "write_plot", lambda *args: None)
    shipped, model = profile_file("panda"), urdf_file(load_profile("panda"))
    code, _, err = run(tmp_path, "--record", shipped)  # the default robot, by name
    assert code == 2 and f"mci: --record {shipped} would overwrite the robot profile" in err
    code, _, err = run(tmp_path, "--record", model)
    assert code == 2 and f"mci: --record {model} would overwrite the robot's model (its URDF)" in err
    code, _, err = run(tmp_path, "--robot", "crane_x7", "--record", shipped)
    assert code == 2 and "is inside mciscript's own folder" in err
    code, _, err = run(tmp_path, "--plot", os.path.join(os.path.dirname(mciscript.__file__), "new.png"))
    assert code == 2 and "is inside mciscript's own folder" in err


def test_a_plot_that_fails_at_the_end_keeps_the_record_and_exits_1(tmp_path, monkeypatch):
    from mciscript import recording

    def full_disk(*args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(recording, "write_plot", full_disk)
    record, plot = tmp_path / "r.csv", tmp_path / "r.png"
    code, out, err = run(tmp_path, "--record", str(record), "--plot", str(plot))
    assert (code, out) == (1, "done\n")
    assert f"error: cannot write {plot}: No space left on device" in err
    rows = record.read_text().splitlines()
    assert len(rows) > 10 and rows[-1].split(",")[4] == "-145.00000"  # complete, to the end of the move


class FullDisk(io.StringIO):
    def write(self, text):
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_on_stdout_is_a_message_not_an_internal_error(tmp_path):
    record = tmp_path / "r.csv"
    code, _, err = run(tmp_path, "--record", str(record), stdout=FullDisk())
    assert code == 1 and "mci: cannot write the output: No space left on device" in err
    assert "internal error" not in err
    last = record.read_text().splitlines()[-1].split(",")
    assert last[1:8] == last[8:15]  # the arm was brought to rest and the record finished


class FillingUp(io.StringIO):
    """A record's file on a disk that fills up after a few rows."""

    name = "r.csv"

    def __init__(self, rows: int = 5):
        super().__init__()
        self.flushes, self.rows = 0, rows

    def flush(self):
        self.flushes += 1
        if self.flushes > self.rows:
            raise OSError(errno.ENOSPC, "No space left on device")


def test_a_record_that_fills_the_disk_stops_the_run_where_it_was_and_keeps_the_plot(tmp_path, monkeypatch):
    from mciscript import cli

    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp())
    plot = tmp_path / "r.png"
    code, out, err = run(tmp_path, "--record", "r.csv", "--plot", str(plot))
    assert (code, out) == (1, "")  # the sync at line 3 did not return
    assert err == (f"{tmp_path / 'p.mci'}:3: error: cannot write the record r.csv: No space left on device "
                   "(the file ends here); the arm was stopped\n")
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_repl_says_the_record_fills_the_disk_and_goes_on(tmp_path, monkeypatch):
    from mciscript import cli

    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp())
    monkeypatch.setattr("sys.stdin", io.StringIO(PROGRAM + PROGRAM))
    out, err = io.StringIO(), io.StringIO()
    code = main(["repl", "--backend", "kinematic", "--record", "r.csv"], out, err)
    assert (code, out.getvalue()) == (1, "done\ndone\n")
    assert err.getvalue().startswith("<stdin>:3: error: cannot write the record r.csv: No space left on device "
                                     "(the file ends here)\n"), err.getvalue()
    assert "internal error" not in err.getvalue()


def test_a_record_that_fills_the_disk_while_the_arm_stops_after_an_error_is_said_too(tmp_path, monkeypatch):
    from mciscript import cli
    from mciscript.controller.controller import Controller

    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp(rows=32))
    at_close = []
    close = Controller.close
    monkeypatch.setattr(Controller, "close", lambda self: (at_close.append(self.is_idle()), close(self)))
    program = "servoON\nmovePTPJointRel [0, 0, 0, 60, 0, 0, 0]\nwait 0.3\nassert false\n"  # row 32 while it brakes
    code, _, err = run(tmp_path, "--record", "r.csv", program=program)
    assert code == 1 and at_close == [True]  # the arm came to rest
    assert err.endswith("error: assertion failed: false\n    assert false\n    ^\n"
                        "error: cannot write the record r.csv: No space left on device (the file ends here)\n"), err


def test_a_record_that_fails_on_its_last_row_is_said_once(tmp_path, monkeypatch):
    from mciscript import cli

    files = []
    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: files.append(FillingUp(rows=10**6)) or files[-1])
    assert run(tmp_path, "--record", "r.csv")[0] == 0
    rows = files[0].flushes  # a run that writes them all: now the last one fails
    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp(rows=rows - 1))
    code, out, err = run(tmp_path, "--record", "r.csv")
    assert (code, out, err) == (1, "done\n", "error: cannot write the record r.csv: No space left on device (the file ends here)\n")


def test_the_repl_says_a_record_that_fills_the_disk_as_the_session_ends(tmp_path, monkeypatch):
    from mciscript import cli

    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp(rows=3))
    monkeypatch.setattr("sys.stdin", io.StringIO("servoON\nmovePTPJointRel [0, 0, 0, -10, 0, 0, 0]\nprint \"queued\"\n"))
    out, err = io.StringIO(), io.StringIO()
    code = main(["repl", "--backend", "kinematic", "--record", "r.csv"], out, err)
    assert (code, out.getvalue()) == (1, "queued\n")
    assert err.getvalue() == "error: cannot write the record r.csv: No space left on device (the file ends here)\n"


def test_the_repl_writes_the_record_and_plot_of_its_session(tmp_path, monkeypatch):
    record, plot = tmp_path / "r.csv", tmp_path / "r.png"
    monkeypatch.setattr("sys.stdin", io.StringIO(PROGRAM))
    out, err = io.StringIO(), io.StringIO()
    code = main(["repl", "--backend", "kinematic", "--record", str(record), "--plot", str(plot)], out, err)
    assert (code, out.getvalue()) == (0, "done\n"), err.getvalue()
    assert len(record.read_text().splitlines()) > 10
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_repl_refuses_an_output_it_cannot_write(tmp_path, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO(PROGRAM))
    out, err = io.StringIO(), io.StringIO()
    assert main(["repl", "--backend", "kinematic", "--record", str(tmp_path / "no" / "r.csv")], out, err) == 2
    assert "the folder" in err.getvalue() and out.getvalue() == ""


@pytest.mark.parametrize("option", [["--step-budget", "-1"], ["--step-budget", "0"], ["--time-limit", "0"]])
def test_bounds_must_be_above_zero(tmp_path, option):
    code, _, err = run(tmp_path, *option)
    assert code == 2 and "above 0" in err


def test_gui_without_a_display_is_refused_cleanly(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path = tmp_path / "p.mci"
    path.write_text(PROGRAM)
    out, err = io.StringIO(), io.StringIO()
    assert main(["run", "--gui", str(path)], out, err) == 4
    assert "--gui needs a display" in err.getvalue()


@pytest.mark.parametrize("backend", ["kinematic", "sim"])  # the model load and PyBullet's import silence fd 2
def test_a_run_with_stderr_closed_still_runs(tmp_path, backend):
    import subprocess
    import sys

    path = tmp_path / "p.mci"
    path.write_text('print "hi"\n')
    done = subprocess.run(f'"{sys.executable}" -m mciscript run --backend {backend} "{path}" 2>&-', shell=True,
                          capture_output=True, text=True, timeout=600)
    assert (done.returncode, done.stdout) == (0, "hi\n")


def test_a_record_into_a_fifo_streams_to_its_reader(tmp_path):
    import subprocess

    fifo = tmp_path / "record.fifo"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE, text=True)
    code, out, err = run(tmp_path, "--record", str(fifo))
    received = reader.communicate(timeout=600)[0]
    assert (code, out) == (0, "done\n"), err
    assert received.startswith("time_s,") and len(received.splitlines()) > 10


def test_a_record_through_a_dangling_link_creates_its_target_and_keeps_the_link(tmp_path):
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "target.csv")
    code, _, err = run(tmp_path, "--record", str(link))
    assert code == 0, err
    assert link.is_symlink() and (tmp_path / "target.csv").read_text().startswith("time_s,")


def test_the_repl_closes_its_backend_at_the_end(tmp_path, monkeypatch):
    from mciscript.backends.dynamixel import servo_bus

    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    servo_bus.register_bus("repl_closes", servos)
    try:
        monkeypatch.setattr("sys.stdin", io.StringIO("servoON\nmovePTPJointRel [10, 0, 0, 0, 0, 0, 0]\nsync\n"))
        out, err = io.StringIO(), io.StringIO()
        code = main(["repl", "--backend", "serial", "--robot", "crane_x7", "--port", "dxlsim://repl_closes"], out, err)
        assert code == 0, err.getvalue()
    finally:
        servo_bus.unregister_bus("repl_closes")
    assert servos.ports_closed == 1  # closing the backend is what applies the profile's on_exit


def test_an_output_would_not_overwrite_an_included_file(tmp_path):
    (tmp_path / "_lib.mci").write_text("x = 1\n")
    code, _, err = run(tmp_path, "--record", str(tmp_path / "_lib.mci"), program='include "_lib.mci"\nprint x\n')
    assert code == 2 and "would overwrite the included file _lib.mci" in err
    assert (tmp_path / "_lib.mci").read_text() == "x = 1\n"


def test_the_repl_says_a_record_that_fails_while_the_arm_stops_at_once_and_exits_1(tmp_path, monkeypatch):
    from mciscript import cli

    monkeypatch.setattr(cli, "_open_output", lambda path, **kwargs: FillingUp(rows=21))
    program = "servoON\nmovePTPJointRel [0, 0, 0, 30, 0, 0, 0]\nwait 0.2\nassert false\nprint \"after\"\n"
    monkeypatch.setattr("sys.stdin", io.StringIO(program))
    out, err = io.StringIO(), io.StringIO()
    code = main(["repl", "--backend", "kinematic", "--record", "r.csv"], out, err)
    assert (code, out.getvalue()) == (1, "after\n")
    record_failure = "error: cannot write the record r.csv: No space left on device (the file ends here)\n"
    assert err.getvalue().count(record_failure) == 1
    assert err.getvalue().index(record_failure) < err.getvalue().index("note: the arm was stopped")  # at once
