"""Benchmark: what one control cycle costs in Python, counted rather than timed.

The control loop of `mci run --backend serial` (its MotionKernel and
SerialBackend, the real `_Loop`) runs in this process, holding still with the
servo on, over a pseudo-terminal to the simulated CRANE-X7 bus in a process of
its own (as bench/control_loop.py does). Printed per cycle: the Python calls
(`--count calls`) or the bytecodes executed (`--count bytecodes`), which do not
depend on how busy the machine is, and the CPU of the loop's thread, which
does (and which counting slows down: compare counts with counts, CPU with CPU
from `--count none`).

Usage: python bench/control_cycle_calls.py [--count calls|bytecodes|none] [--seconds S] [--robot PROFILE]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import threading
import time
from multiprocessing import Pipe, Process

from mciscript.backends.dynamixel import servo_bus
from mciscript.backends.serial import SerialBackend
from mciscript.controller.kernel import MotionKernel
from mciscript.controller.loop import _Loop, _raise_priority
from mciscript.profile import load_profile


def serve_bus(conn) -> None:
    """The servo bus's process, before ordinary processes where the system allows it."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    except OSError:
        pass
    bus = servo_bus.crane_x7_bus(clock=servo_bus.WallClock())
    with servo_bus.PtyServoBus(bus, poll=0.001) as served:
        conn.send(served.path)
        conn.recv()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", choices=("calls", "bytecodes", "none"), default="calls")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--robot", default="crane_x7", help="a profile with the CRANE-X7's [serial] table")
    options = parser.parse_args()
    ours, theirs = Pipe()
    bus = Process(target=serve_bus, args=(theirs,), daemon=True)
    bus.start()
    profile = load_profile(options.robot)
    kernel = MotionKernel(profile, SerialBackend(profile, ours.recv()))
    kernel.servo(True)
    parent_end, loop_end = Pipe()
    loop = _Loop(kernel, loop_end, os.getppid())

    def close_later() -> None:  # as the interpreter's process would, at the end of a wait
        time.sleep(options.seconds)
        parent_end.send((1, "close", ()))
        parent_end.recv()

    threading.Thread(target=close_later, daemon=True).start()
    counted = 0

    def count_calls(frame, event, arg):
        nonlocal counted
        if event in ("call", "c_call"):
            counted += 1

    def count_bytecodes(frame, event, arg):
        nonlocal counted
        frame.f_trace_opcodes = True
        if event == "opcode":
            counted += 1
        return count_bytecodes

    _raise_priority()
    before = resource.getrusage(resource.RUSAGE_THREAD)
    if options.count == "calls":
        sys.setprofile(count_calls)
    elif options.count == "bytecodes":
        sys.settrace(count_bytecodes)
    loop.run()
    sys.setprofile(None)
    sys.settrace(None)
    after = resource.getrusage(resource.RUSAGE_THREAD)
    ours.send("end")
    cycles = kernel.cycles_done
    cpu = (after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime) / cycles
    print(f"{cycles} cycles of {profile.control_cycle * 1000:g} ms holding still: {cpu * 1e6:.0f} us CPU a cycle"
          + (f", {counted / cycles:.0f} {options.count} a cycle" if options.count != "none" else ""))
    if kernel.alarms:
        print(f"  alarms: {[a.description for a in kernel.alarms]}")


if __name__ == "__main__":
    main()
