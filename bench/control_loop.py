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
  cycle: both of mci's processes, read from /proc over a `wait` with the servo on;
- the share of the CPU time the machine wanted that its host kept (steal, on a
  virtual machine): a host that keeps a lot of it delays every process, the
  control loop's and the servo bus's included, whatever their priority.

Usage: python bench/control_loop.py [--hold SECONDS]
"""

from __future__ import annotations

import argparse
import math
import os
import signal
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
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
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
        # Hardware keeps no history: the bus's records of what it heard and said, which grow
        # every cycle and would make its collector's pauses grow, are dropped once looked at.
        del bus.instructions[:]
        bus.received.clear()
        bus.sent.clear()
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


def run_mci(program: str, port: str, profile: str, folder: str) -> None:
    """Run a program on the served bus."""
    path = os.path.join(folder, "p.mci")
    with open(path, "w") as f:
        f.write(program)
    result = subprocess.run([sys.executable, "-m", "mciscript", "run", "--backend", "serial", "--robot", profile,
                             "--port", port, path], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"mci run failed ({result.returncode}):\n{result.stderr}")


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
    before = _cpu_ticks()
    run_mci(MOVES, port, profile, folder)
    conn.send("times")
    times = conn.recv()
    stolen = _stolen_share(before, _cpu_ticks())
    intervals = [(b - a) * 1000 for a, b in zip(times, times[1:])]
    cycle_ms = cycle * 1000
    median, p99, worst = statistics.median(intervals), percentile(intervals, 0.99), max(intervals)
    print(f"  16 linear moves of 30 mm, planned while the arm moves: {len(times)} goal writes")
    print(f"    interval between goal writes: median {median:.2f} ms ({median / cycle_ms:.2f}x the cycle), "
          f"p99 {p99:.2f} ms ({p99 / cycle_ms:.2f}x), max {worst:.2f} ms ({worst / cycle_ms:.2f}x)")
    print(f"    the host kept {stolen * 100:.0f} % of the CPU time this machine's processes were ready for (steal)")
    share, per_cycle, interpreter = holding_still(conn, port, profile, hold, folder)
    print(f"    holding still with the servo on: the control loop {share * 100:.1f} % of one core, "
          f"{per_cycle * 1e6:.0f} us CPU per cycle ({per_cycle / cycle:.3f}x the cycle); "
          f"the interpreter's process {interpreter * 100:.1f} %")


def holding_still(conn, port: str, profile: str, hold: float, folder: str) -> tuple[float, float, float]:
    """The CPU of both of mci's processes over `hold` seconds of a wait with the servo on, read
    from /proc: (the loop's share of a core, its CPU per goal write, the interpreter's share)."""
    path = os.path.join(folder, "hold.mci")
    with open(path, "w") as f:
        f.write(f"servoON\nwait {hold + 600}\n")  # ended by Ctrl-C once measured
    process = subprocess.Popen([sys.executable, "-m", "mciscript", "run", "--backend", "serial", "--robot", profile,
                                "--port", port, path], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        loop = _wait_for_the_loop(process, conn)
        before = time.monotonic(), _cpu_seconds(loop), _cpu_seconds(process.pid)
        time.sleep(hold)
        after = time.monotonic(), _cpu_seconds(loop), _cpu_seconds(process.pid)
        conn.send("times")
        writes = len(conn.recv())
    finally:
        process.send_signal(signal.SIGINT)
        process.wait()
    wall = after[0] - before[0]
    loop_cpu, interpreter_cpu = after[1] - before[1], after[2] - before[2]
    return loop_cpu / wall, loop_cpu / max(1, writes), interpreter_cpu / wall


def _wait_for_the_loop(process: subprocess.Popen, conn) -> int:
    """The loop's pid, once the servo is on and goals arrive (mci starts slowly on a loaded
    machine); the times before are forgotten."""
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and process.poll() is None:
        children = _children(process.pid)
        conn.send("times")
        arrived = len(conn.recv())
        if children and arrived > 10:
            time.sleep(0.5)  # past servoON's own writes
            conn.send("times")
            conn.recv()
            return children[0]
        time.sleep(0.2)
    raise SystemExit("mci run did not start holding the arm within 120 s")


def _children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(p) for p in f.read().split()]


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _cpu_ticks() -> tuple[int, int]:
    """(busy, stolen) clock ticks of all CPUs so far, from /proc/stat: busy is user, nice,
    system, irq and softirq time; stolen is the time a virtual machine's host ran something
    else while one of its CPUs had work."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields[:8]
    return user + nice + system + irq + softirq, steal


def _stolen_share(before: tuple[int, int], after: tuple[int, int]) -> float:
    """The share of the CPU time wanted between two readings that the host did not give."""
    busy, stolen = after[0] - before[0], after[1] - before[1]
    return stolen / max(1, busy + stolen)


def host_speed() -> float:
    """Milliseconds for a fixed stretch of pure Python, the best of five: the same on a given
    machine unless the host gives this one less of its CPUs (a shared virtual machine), which
    shows here as a larger number and in every figure above as a longer cycle."""
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        total = 0
        for i in range(300_000):
            total += i
        best = min(best, time.perf_counter() - t0)
    return best * 1000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold", type=float, default=10.0, help="seconds of holding still to measure the CPU over")
    options = parser.parse_args()
    ours, theirs = Pipe()
    bus = Process(target=serve_bus, args=(theirs,), daemon=True)
    bus.start()
    port = ours.recv()
    print(f"the simulated CRANE-X7 bus in process {bus.pid}, on {port}")
    print(f"host speed: {host_speed():.1f} ms for a fixed stretch of Python (lower is faster)")
    try:
        with tempfile.TemporaryDirectory() as folder:
            for cycle in (0.005, 0.002):
                print(f"control cycle {cycle * 1000:g} ms:")
                profile = "crane_x7" if cycle == 0.005 else profile_with_cycle(folder, cycle)
                measure(ours, port, profile, cycle, options.hold, folder)
    finally:
        ours.send("end")
        bus.join(5)
    print(f"host speed at the end: {host_speed():.1f} ms")


if __name__ == "__main__":
    main()
