"""Ctrl-C (SIGINT) and SIGTERM while a program runs, on every backend, sent to real `mci`
processes: the arm decelerates to rest on its path, the record is complete, the message says
where the program was, and the exit code is 130 (143 for SIGTERM)."""

from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

# "moving" comes when the arm has moved there and back once and is on its way again: the
# test waits for that text, not for a time, so the signal always finds the arm at work.
PROGRAM = """servoON
rounds = 0
while true {
    movePTPJointRel [30, 0, 0, 0, 0, 0, 0]
    movePTPJointRel [-30, 0, 0, 0, 0, 0, 0]
    if rounds == 1 {
        print "moving"
    }
    sync
    rounds = rounds + 1
}
"""
SAFETY_NET = 600  # seconds: only a run that hangs gets near it

BACKENDS = {
    "kinematic": ["--backend", "kinematic"],
    "sim": ["--backend", "sim"],
    "serial": ["--backend", "serial", "--robot", "crane_x7", "--port", "dxlsim://crane_x7"],
}


def start(tmp_path, backend: str):
    program = tmp_path / "p.mci"
    program.write_text(PROGRAM)
    record = tmp_path / "run.csv"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    process = subprocess.Popen(
        [sys.executable, "-m", "mciscript", "run", *BACKENDS[backend], "--record", str(record), str(program)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
    )
    killer = threading.Timer(SAFETY_NET, process.kill)  # a hang ends the readline below, and the test
    killer.daemon = True
    killer.start()
    assert process.stdout.readline() == "moving\n", process.stderr.read() if process.poll() is not None else ""
    killer.cancel()
    return process, record


def finish(process) -> tuple[int, str]:
    try:
        _, err = process.communicate(timeout=SAFETY_NET)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    return process.returncode, err


def rows_of(record) -> list[list[float]]:
    with open(record) as f:
        rows = list(csv.reader(f))[1:]
    return [[float(v) for v in row] for row in rows]


def assert_came_to_rest_smoothly(rows, axes: int, max_speed: float) -> None:
    assert len(rows) > 5
    commanded, measured = slice(1, 1 + axes), slice(1 + axes, 1 + 2 * axes)
    last = rows[-1]
    assert max(abs(c - m) for c, m in zip(last[commanded], last[measured])) < 0.2  # at rest where it was told
    for a, b in zip(rows, rows[1:]):
        dt = b[0] - a[0]
        if dt <= 0:
            continue
        for qa, qb in zip(a[commanded], b[commanded]):
            assert abs(qb - qa) / dt <= max_speed * 1.01  # no jump: it braked along its path


@pytest.mark.parametrize("backend", list(BACKENDS))
@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_a_signal_stops_the_arm_and_keeps_the_record(tmp_path, backend, sig, code, word):
    process, record = start(tmp_path, backend)
    process.send_signal(sig)
    returncode, err = finish(process)
    assert returncode == code, err
    assert f"{word} at " in err and "p.mci:" in err and "the arm was stopped" in err
    assert "Traceback" not in err
    axes = 7
    assert_came_to_rest_smoothly(rows_of(record), axes, max_speed=280.0)


@pytest.mark.parametrize("backend", ["serial", "sim"])
def test_a_second_ctrl_c_does_not_cut_the_deceleration_short(tmp_path, backend):
    """On wall time (the serial backend, and the simulator with --realtime) the arm takes
    a while to come to rest; Ctrl-C pressed again meanwhile changes nothing."""
    if backend == "sim":
        BACKENDS["sim-realtime"] = ["--backend", "sim", "--realtime"]
        backend = "sim-realtime"
    process, record = start(tmp_path, backend)
    process.send_signal(signal.SIGINT)
    time.sleep(0.05)  # a user pressing again a little later; whatever the spacing, the verdict is the same
    process.send_signal(signal.SIGINT)
    time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    returncode, err = finish(process)
    assert returncode == 130, err
    assert "Traceback" not in err
    assert_came_to_rest_smoothly(rows_of(record), 7, max_speed=280.0)


# ---- where an interrupt found the program, in-process --------------------------------------------


class _CtrlCWhilePrinting(io.StringIO):
    """A stdout on which Ctrl-C comes while the program prints (its `nth` write)."""

    def __init__(self, nth: int = 1):
        super().__init__()
        self.writes = nth

    def write(self, text: str) -> int:
        self.writes -= 1
        if self.writes == 0:
            raise KeyboardInterrupt
        return super().write(text)


@pytest.mark.parametrize("program, line", [
    ("servoON\nwait 1\nprint 1\n", 3),  # was "p.mci:2": the wait before it
    ("x = 1\nprint x\n", 2),  # was no line at all
    ("def f(a) {\n    wait 0.1\n    return a\n}\nprint f(2)\n", 5),  # back from the call: was "p.mci:2"
])
def test_an_interrupt_names_the_statement_running_then(tmp_path, program, line):
    from mciscript.cli import main

    path = tmp_path / "p.mci"
    path.write_text(program)
    err = io.StringIO()
    assert main(["run", "--backend", "kinematic", str(path)], _CtrlCWhilePrinting(), err) == 130
    assert f"interrupted at {path}:{line}: the arm was stopped" in err.getvalue(), err.getvalue()


def test_an_interrupt_in_the_repl_names_the_line_of_the_input():
    from mciscript import repl
    from mciscript.controller import Controller
    from mciscript.controller.clock import SimulatedClock
    from mciscript.profile import load_profile

    controller = Controller(load_profile("panda"))
    err = io.StringIO()
    session = repl.Session(controller, SimulatedClock(controller), _CtrlCWhilePrinting(2), err)
    assert session.execute("x = 2")
    assert session.execute('print "ready"')
    try:
        session.execute('print "waiting"; wait 600')  # Ctrl-C as "waiting" is printed
    except KeyboardInterrupt:
        session.interrupted()
    assert err.getvalue() == "interrupted at <stdin>:3: the arm was stopped\n"  # was "interrupted: ..."
