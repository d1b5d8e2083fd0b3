"""Benchmark: how fast simulated time runs on the kinematic backend.

40 long PTP moves of the Panda (J1 swinging 180 degrees at 10 % speed, about
7.7 s each), queued in fours and synced, through the controller and the
simulated clock as `mci run --backend kinematic` drives them. Printed: the
simulated seconds per wall second with nobody watching the cycles (the
kernel jumps over the cycles in which no motion starts or ends), and the same
with an observer on every cycle (as with --record) as the baseline measured in
this run, and their ratio. Planning is included in both.

Usage: python bench/simulated_time.py
"""

from __future__ import annotations

import time

from mciscript.controller import Controller, SimulatedClock
from mciscript.profile import load_profile

A = (90.0, -20.0, 30.0, -100.0, 40.0, 100.0, 60.0)
B = (-90.0, -60.0, -30.0, -150.0, -40.0, 60.0, -60.0)


def run(watch_every_cycle: bool) -> tuple[float, float]:
    """(simulated seconds, wall seconds) of the 40 moves."""
    controller = Controller(load_profile("panda"))
    controller.planner  # the robot model is loaded before the clock starts
    clock = SimulatedClock(controller)
    if watch_every_cycle:
        controller.cycle_hooks.append(lambda c: None)
    controller.servoON()
    controller.setSpeedJoint(10)
    t0 = time.perf_counter()
    for group in range(10):
        for n in range(4):
            assert controller.movePTPJointAbs(A if n % 2 == 0 else B).id == 0
        assert clock.sync().id == 0
    return controller.now, time.perf_counter() - t0


def main() -> None:
    run(False)  # warm up
    simulated, jumping = run(False)
    _, every_cycle = run(True)
    print(f"40 long PTP moves on the kinematic backend: {simulated:.1f} s of simulated time")
    print(f"  nobody watching the cycles: {jumping:.3f} s wall = {simulated / jumping:,.0f} simulated s per wall s")
    print(f"  an observer on every cycle (baseline): {every_cycle:.3f} s wall = "
          f"{simulated / every_cycle:,.0f} simulated s per wall s")
    print(f"ratio: {every_cycle / jumping:.1f}x faster when nobody watches")


if __name__ == "__main__":
    main()
