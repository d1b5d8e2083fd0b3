"""The control loop (mciscript/controller/loop.py): on the wall clock the motion kernel runs in a
process of its own, whatever the program does. Checked on the simulated DYNAMIXEL bus, as a user
would: the servos keep getting goals while the program computes, the REPL's prompt does not stop
a motion, and a killed `mci` leaves the servos to their Bus Watchdog. No verdict here depends on
the machine's speed: the tests wait for events, with safety nets of minutes."""

from __future__ import annotations

import io
import itertools
import os
import signal
import subprocess
import sys
import time

import pytest

from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as dxl
from mciscript.backends.dynamixel import servo_bus
from mciscript.cli import main
from mciscript.profile import _shipped_files

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAFETY_NET = 300.0  # seconds: only a real hang takes this long
GOAL = ct.field("Goal Position")
_names = itertools.count()


@pytest.fixture
def bus():
    """A simulated CRANE-X7 bus in this process, reachable as dxlsim://NAME from the loop's process."""
    name = f"loop_arm_{next(_names)}"
    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    servo_bus.register_bus(name, servos)
    yield servos, f"dxlsim://{name}"
    servo_bus.unregister_bus(name)


def run(tmp_path, url: str, program: str) -> tuple[int, str, str]:
    path = tmp_path / "p.mci"
    path.write_text(program)
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "serial", "--robot", "crane_x7", "--port", url, str(path)], out, err)
    return code, out.getvalue(), err.getvalue()


def goals_of(bus, servo_id: int) -> list[int]:
    """Every Goal Position the bus received for one servo, in order."""
    goals = []
    for packet in list(bus.instructions):
        if packet.instruction == dxl.SYNC_WRITE:
            address, size, data = dxl.parse_sync_write(packet)
            if address == GOAL.address and servo_id in data:
                goals.append(ct.decode("Goal Position", data[servo_id]))
    return goals


def test_the_arm_moves_on_while_the_program_computes_without_waiting(tmp_path):
    """Between the two readings the program only computes (no wait, no sync): the arm moved
    meanwhile, so the servos kept getting goals; and the motion ends without an alarm. The
    program runs in a process of its own, so that its loop cannot keep the bus (a thread of
    this process) from answering."""
    program = tmp_path / "p.mci"
    program.write_text("""servoON
setSpeedJoint 20
movePTPJointRel [60, 0, 0, 0, 0, 0, 0]
getFeedbackPosJoint -> before
x = 0
for i in range(200000) {
    x = x + i % 7
}
getFeedbackPosJoint -> after
print after[0] > before[0]
sync
getFeedbackPosJoint -> q
print q[0]
""")
    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    with servo_bus.PtyServoBus(servos, poll=0.005) as served:
        done = subprocess.run([sys.executable, "-m", "mciscript", "run", "--backend", "serial", "--robot",
                               slow_profile(tmp_path), "--port", served.path, str(program)],
                              cwd=ROOT, capture_output=True, text=True, timeout=SAFETY_NET)
    assert done.returncode == 0, done.stderr
    moved, final = done.stdout.splitlines()
    assert moved == "true"
    assert abs(float(final) - 60.0) <= 0.1
    goals = goals_of(servos, 2)
    steps = [abs(b - a) for a, b in zip(goals, goals[1:])]
    assert max(steps) * 360.0 / 4096 < 5.0  # a smooth stream: no step as large as the tracking bound


def test_a_loop_whose_backend_fails_reports_it_and_the_run_ends_with_exit_4(tmp_path, bus, monkeypatch):
    servos, url = bus
    original = servos.receive
    calls = itertools.count()

    def unplugged_after_a_while(data):
        if next(calls) > 200:
            raise OSError("unplugged")
        return original(data)

    monkeypatch.setattr(servos, "receive", unplugged_after_a_while)
    code, _, err = run(tmp_path, url, "servoON\nmovePTPJointRel [30, 0, 0, 0, 0, 0, 0]\nsync\nwait 100\n")
    assert code == 4, err
    assert "the serial line was lost" in err and "Traceback" not in err


def slow_profile(tmp_path) -> str:
    """The shipped CRANE-X7 profile with a serial timeout of a second: a bus served by a thread
    of this (busy) test process may answer late, and a late answer is not what these tests check."""
    text = _shipped_files()["crane_x7"].read_text()
    text = text.replace("timeout = 0.02 ", "timeout = 1.0 ")
    assert "timeout = 1.0 " in text
    path = tmp_path / "crane_x7_patient.toml"
    path.write_text(text)
    return str(path)


def wait_for(condition, what: str) -> None:
    deadline = time.monotonic() + SAFETY_NET
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {SAFETY_NET:.0f} s")
        time.sleep(0.02)


def start_a_long_move(tmp_path, path: str) -> subprocess.Popen:
    program = tmp_path / "long.mci"
    program.write_text("servoON\nsetSpeedJoint 30\nmovePTPJointRel [150, 0, 0, 0, 0, 0, 0]\nsync\n")
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.Popen([sys.executable, "-m", "mciscript", "run", "--backend", "serial", "--robot",
                             slow_profile(tmp_path), "--port", path, str(program)],
                            cwd=ROOT, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def at_speed(servos) -> bool:
    """J1's goals step by 3 counts or more a cycle (about 50 degrees/s)."""
    goals = goals_of(servos, 2)
    return len(goals) > 2 and abs(goals[-1] - goals[-2]) >= 3


def killed_during_a_move(tmp_path, kill) -> servo_bus.ServoBus:
    """The simulated CRANE-X7 after `mci` was killed by kill(pid) while J1 moved at speed and the
    servos' Bus Watchdog then stopped them."""
    servos = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    with servo_bus.PtyServoBus(servos, poll=0.005) as served:
        process = start_a_long_move(tmp_path, served.path)
        try:
            wait_for(lambda: at_speed(servos), "the move")
        finally:
            kill(process.pid)
            process.wait()

        def tripped() -> bool:
            servos.update()
            return all(servos[i].watchdog_tripped for i in range(2, 10))

        wait_for(tripped, "the Bus Watchdog's stop")
    return servos


def test_killed_with_sigkill_mci_leaves_the_servos_to_their_bus_watchdog(tmp_path):
    # mci and its control loop, with no chance to clean up
    servos = killed_during_a_move(tmp_path, lambda pid: os.killpg(pid, signal.SIGKILL))
    assert all(servos[i].velocity == 0.0 for i in range(2, 10))  # they stopped by themselves


def test_when_mci_alone_is_killed_its_control_loop_brakes_the_arm_then_the_watchdog_holds_it(tmp_path):
    # the interpreter's process only: the control loop sees it go
    servos = killed_during_a_move(tmp_path, lambda pid: os.kill(pid, signal.SIGKILL))
    goals = goals_of(servos, 2)
    assert abs(goals[-1] - goals[-2]) <= 1  # the goals came to rest: braked on the path, not cut off at speed
    assert all(servos[i].velocity == 0.0 for i in range(2, 10))


def test_a_motion_goes_on_while_the_repl_sits_at_its_prompt(tmp_path):
    from tests.test_repl import Terminal, _environment

    t = Terminal(_environment(tmp_path), "--backend", "serial", "--robot", "crane_x7", "--port", "dxlsim://crane_x7")
    try:
        t.expect(r"`help` lists the commands", timeout=SAFETY_NET)
        t.prompt()
        t.line("servoON")
        t.prompt()
        t.line("setSpeedJoint 20")
        t.prompt()
        t.line("movePTPJointRel [60, 0, 0, 0, 0, 0, 0]")
        t.expect(r"moving", timeout=SAFETY_NET)  # the toolbar, while nothing is typed
        t.expect(r"at rest \| queue 0 \| alarms 0", timeout=SAFETY_NET)  # redrawn in part: what changed
        t.line("status")
        t.expect(r"joints\s+\[60(\.0\d*)?, 0, 0, 0, 0, 0, 0\]", timeout=SAFETY_NET)
        t.prompt()
        t.type("\x04")
        assert t.wait_exit(timeout=SAFETY_NET) == 0
    finally:
        t.close()


def test_the_outputs_of_a_run_on_the_wall_clock_are_complete(tmp_path):
    """--record, --snapshot and --movie of a --realtime run on the simulator, whose backend lives
    in the control loop's process: the record has every tenth cycle up to the end, at rest."""
    program = tmp_path / "p.mci"
    program.write_text("servoON\nsetSpeedJoint 50\nmovePTPJointRel [20, 0, 0, 0, 0, 0, 0]\nsync\nprint \"done\"\n")
    record, snapshot, movie = tmp_path / "r.csv", tmp_path / "s.png", tmp_path / "m.gif"
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--realtime", "--record", str(record), "--snapshot", str(snapshot), "--movie", str(movie),
                 str(program)], out, err)
    assert (code, out.getvalue()) == (0, "done\n"), err.getvalue()
    rows = [line.split(",") for line in record.read_text().splitlines()[1:]]
    times = [float(r[0]) for r in rows]
    assert times == sorted(times) and len(times) > 10
    steps = [b - a for a, b in zip(times, times[1:-1])]
    assert max(steps) <= 0.0101  # every tenth cycle of 1 ms, none missing (the last row is the end)
    assert abs(float(rows[-1][1]) - 20.0) < 1e-6 and rows[-1][-1] == "1"  # commanded J1 at 20, servo on, at rest
    assert snapshot.read_bytes()[:4] == b"\x89PNG" and movie.read_bytes()[:3] == b"GIF"


def test_a_ctrl_c_while_the_record_takes_cycles_leaves_none_for_after_it_is_closed():
    """Ctrl-C can come while an observer writes a cycle (during a sync); the run then stops the
    arm, closes the record and the loop: closing must not hand the closed record more cycles
    (it was 'I/O operation on closed file', seen under load)."""
    from mciscript.backends import open_backend
    from mciscript.controller import Controller
    from mciscript.controller.clock import LoopClock
    from mciscript.controller.loop import KernelClient
    from mciscript.profile import load_profile

    profile = load_profile("panda")
    controller = Controller(profile, kernel=KernelClient(profile, lambda: open_backend("kinematic", profile)))
    clock = LoopClock(controller)
    seen, closed = [], []

    def record(view):
        if closed:
            raise AssertionError("a cycle reached the record after it was closed")
        seen.append(view.now)
        if len(seen) == 3:
            raise KeyboardInterrupt  # as the first Ctrl-C, in the middle of writing a row

    controller.cycle_hooks.append(record)
    try:
        assert controller.servoON().ok
        assert controller.movePTPJointRel((30.0, 0, 0, 0, 0, 0, 0)).ok
        with pytest.raises(KeyboardInterrupt):
            clock.sync()
        controller.stop()
        clock.drain()
        closed.append(True)
    finally:
        controller.close()
    assert len(seen) >= 3


def loop_scheduling(backend_name: str, profile_name: str, **options) -> tuple[int, int]:
    """(scheduling policy, nice level) of the control loop's process on that backend."""
    from mciscript.backends import open_backend
    from mciscript.controller.loop import KernelClient
    from mciscript.profile import load_profile

    profile = load_profile(profile_name)
    client = KernelClient(profile, lambda: open_backend(backend_name, profile, **options))
    try:
        return os.sched_getscheduler(client.pid), os.getpriority(os.PRIO_PROCESS, client.pid)
    finally:
        client.close()


@pytest.mark.skipif(not hasattr(os, "sched_getscheduler"), reason="no scheduling policies on this system")
def test_a_real_arms_loop_runs_at_a_real_time_priority_and_a_simulators_does_not(bus):
    """A real arm's loop gets SCHED_FIFO where the system allows it; the simulator's, which makes
    up missed cycles in one long stretch of CPU, only nice -10 (it must not hold a core from a
    real arm's loop)."""
    servos, url = bus
    privileged = os.geteuid() == 0  # else the system may refuse both, and the loop runs as it can
    serial_policy, _ = loop_scheduling("serial", "crane_x7", port=url)
    sim_policy, sim_nice = loop_scheduling("sim", "panda")
    assert sim_policy == os.SCHED_OTHER
    if privileged:
        assert serial_policy == os.SCHED_FIFO
        assert sim_nice == -10


def test_a_sync_timeout_on_the_wall_clock_says_what_it_waited_for(tmp_path):
    # found in review: the loop's kernel client could not say whether the arm was braking
    path = tmp_path / "p.mci"
    path.write_text("servoON\nsetSpeedJoint 1\nmovePTPJointRel [90, 0, 0, 0, 0, 0, 0]\n"  # about 100 s at 1 %
                    "try sync 0.05\nprint rc\nstop\n")
    out, err = io.StringIO(), io.StringIO()
    code = main(["run", "--backend", "kinematic", "--realtime", str(path)], out, err)
    assert (code, out.getvalue()) == (0, 'STATUS_ERR "sync timed out after 0.05 s with motion still queued"\n'), err.getvalue()
