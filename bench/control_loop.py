"""Benchmark: the control loop's cycle on a real-arm setup, while the program plans.

The simulated CRANE-X7 servo bus runs in a process of its own on a
pseudo-terminal, as a real arm's servos are another device; `mci run --backend
serial` drives it. The bus notes the arrival time of every SYNC_WRITE of Goal
Position. Printed, for the profile's 5 ms cycle and for a copy of the profile
with a 2 ms cycle:

- the interval between goal writes (median, p99, max) while the program
  queues 16 linear moves of 30 mm back to back (the planner busy in the
  interpreter's process while the arm moves), also as a ratio to the cycle;
- the CPU of holding still with the servo on, as a share of one core and per
  cycle (the CPU of a 10 s `wait` with the servo on, less that of a run
  without the wait, both measured in this run).

Usage: python bench/control_loop.py [--hold SECONDS]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from multiprocessing import Pipe, Process

from mciscript.backends.dynamixel import control_table as ct
from mciscript.backends.dynamixel import protocol as dxl
from mciscript.backends.dynamixel import servo_bus

GOAL_ADDRESS = ct.field("Goal Position").address

MOVES = """servoON
setSpeedJoint 50
movePTPJointAbs [0, -15, 0, -105, 0, -60, 0]
sync
setSpeedCartesian 100
for i in range(16) {
    moveLinearCartesianRel pose(30 - 60 * (i % 2), 0, 0, 0, 0, 0)
}
sync
"""


def serve_bus(conn) -> None:
    """The servo bus's process: serve a CRANE-X7 on a pty, note when goals arrive, and hand the
    times over when asked. It stands for hardware, so it runs before ordinary processes where
    the system allows it."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
    except OSError:
        pass
    bus = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    goal_times: list[float] = []
    original = bus.receive

    def receive(data: bytes) -> bytes:
        now = time.monotonic()
        before = len(bus.instructions)
        answer = original(data)
        for packet in bus.instructions[before:]:
            if packet.instruction == dxl.SYNC_WRITE and dxl.unpack_u16(packet.params, 0) == GOAL_ADDRESS:
                goal_times.append(now)
        return answer

    bus.receive = receive
    with servo_bus.PtyServoBus(bus, poll=0.001) as served:
        conn.send(served.path)
        while True:
            request = conn.recv()
            if request == "times":
                conn.send(goal_times[:])
                goal_times.clear()
            elif request == "end":
                return


def run_mci(program: str, port: str, profile: str, folder: str) -> float:
    """Run a program on the served bus; the CPU seconds it took (the control loop's included)."""
    path = os.path.join(folder, "p.mci")
    with open(path, "w") as f:
        f.write(program)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([sys.executable, "-m", "mciscript", "run", "--backend", "serial", "--robot", profile,
                             "--port", port, path], capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"mci run failed ({result.returncode}):\n{result.stderr}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def profile_with_cycle(folder: str, cycle: float) -> str:
    from mciscript.profile import _shipped_files

    text = _shipped_files()["crane_x7"].read_text()
    text = text.replace("control_cycle = 0.005", f"control_cycle = {cycle}")
    path = os.path.join(folder, f"crane_x7_{round(cycle * 1000)}ms.toml")
    with open(path, "w") as f:
        f.write(text)
    return path


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def measure(conn, port: str, profile: str, cycle: float, hold: float, folder: str) -> None:
    conn.send("times")
    conn.recv()  # forget what came before
    run_mci(MOVES, port, profile, folder)
    conn.send("times")
    times = conn.recv()
    intervals = [(b - a) * 1000 for a, b in zip(times, times[1:])]
    cycle_ms = cycle * 1000
    median, p99, worst = statistics.median(intervals), percentile(intervals, 0.99), max(intervals)
    print(f"  16 linear moves of 30 mm, planned while the arm moves: {len(times)} goal writes")
    print(f"    interval between goal writes: median {median:.2f} ms ({median / cycle_ms:.2f}x the cycle), "
          f"p99 {p99:.2f} ms ({p99 / cycle_ms:.2f}x), max {worst:.2f} ms ({worst / cycle_ms:.2f}x)")
    baseline = run_mci("servoON\n", port, profile, folder)
    holding = run_mci(f"servoON\nwait {hold}\n", port, profile, folder)
    share = max(0.0, holding - baseline) / hold
    print(f"    holding still with the servo on: {share * 100:.1f} % of one core, "
          f"{share * cycle_ms * 1000:.0f} us CPU per cycle "
          f"(a {hold:g} s wait: {holding:.2f} s CPU; the same run without it: {baseline:.2f} s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=float, default=10.0, help="seconds of holding still to measure the CPU over")
    options = parser.parse_args()
    ours, theirs = Pipe()
    bus = Process(target=serve_bus, args=(theirs,), daemon=True)
    bus.start()
    port = ours.recv()
    print(f"the simulated CRANE-X7 bus in process {bus.pid}, on {port}")
    try:
        with tempfile.TemporaryDirectory() as folder:
            for cycle in (0.005, 0.002):
                print(f"control cycle {cycle * 1000:g} ms:")
                profile = "crane_x7" if cycle == 0.005 else profile_with_cycle(folder, cycle)
                measure(ours, port, profile, cycle, options.hold, folder)
    finally:
        ours.send("end")
        bus.join(5)


if __name__ == "__main__":
    main()
