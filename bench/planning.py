"""Benchmark: planning time per queued motion for each move type, against a bare Ruckig calculate.

Each move type is queued many times from the Panda's ready pose on the
kinematic backend (the queue emptied between calls); the baseline is one
7-DoF Ruckig `calculate` for the same joint move, measured in this run.
A linear move is also given against one Pinocchio FK + frame Jacobian of the
Panda (the issue's unit for Cartesian work), planned only and planned and run
on the kinematic backend. Also: simulated seconds per wall second for a
20-motion program on the kinematic backend. Every figure is a ratio to a
baseline measured in this run; those of the moves side by side: a sample of
each baseline right after each timed call (timing.side_by_side), the ratio of
their medians, so a host that slows down or speeds up in the middle of the run
moves both (the collision pre-flight's, a share of its plan, to the median of
those Ruckig samples).
Usage: python bench/planning.py [REPEATS]
"""

from __future__ import annotations

import io
import statistics
import sys
import time

from ruckig import InputParameter, Ruckig, Trajectory

from timing import median_time, side_by_side  # bench/timing.py (the script's folder is on sys.path)

from mciscript.checker import analyse
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.interpreter import Interpreter
from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix
from mciscript.profile import load_profile
from mciscript.source import Source

READY = (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)
JOINT_TARGET = (30.0, -30.0, 10.0, -120.0, 10.0, 100.0, 60.0)
POSE = CarPosWithElbow(HgMatrix.from_xyz_rpy(450, 100, 350, 180, 0, 0), FREE, 0)
DELTA = CarPosWithElbow(HgMatrix.from_xyz_rpy(0, 100, -100, 0, 0, 0), FREE, 0)
LINE_100 = CarPosWithElbow(HgMatrix.from_xyz_rpy(0, 100, 0, 0, 0, 0), FREE, 0)  # 100 mm sideways


def fk_jacobian_call(controller: Controller):
    """One Pinocchio forward kinematics + frame Jacobian of the arm, as a call."""
    import pinocchio as pin

    kin = controller.planner.kinematics
    q = kin._q(READY)
    return lambda: (pin.framesForwardKinematics(kin.model, kin.data, q),
                    pin.computeFrameJacobian(kin.model, kin.data, q, kin.flange, pin.LOCAL))


def ruckig_call():
    """One bare 7-DoF Ruckig calculate, as a call."""
    otg, trajectory = Ruckig(7), Trajectory(7)
    inp = InputParameter(7)
    inp.current_position = [0.0] * 7
    inp.target_position = [0.5, 0.3, 0.2, 0.25, 0.2, 0.2, 0.3]
    inp.max_velocity = [1.0] * 7
    inp.max_acceleration = [6.0] * 7
    inp.max_jerk = [40.0] * 7
    return lambda: otg.calculate(inp, trajectory)


def linear_run_time(repeats: int, baselines: dict) -> tuple[float, dict]:
    """A 100 mm moveLinearCartesianRel from the ready pose, queued and run to its end
    (the median; a PTP move back to the ready pose between, not timed)."""
    controller = Controller(load_profile("panda"))
    clock = SimulatedClock(controller)
    controller.servoON()

    def once() -> float:
        controller.planner.forget_plans()  # the same move again: planned, not remembered
        t0 = time.perf_counter()
        assert controller.moveLinearCartesianRel(LINE_100).id == 0
        clock.drain()
        elapsed = time.perf_counter() - t0
        controller.movePTPJointAbs(READY)
        clock.drain()
        return elapsed

    once()  # the first loads the model and seed tables
    return side_by_side(repeats, once, baselines)


def plan_time(controller: Controller, command: str, argument, repeats: int, baselines: dict) -> tuple[float, dict]:
    method = getattr(controller, command)

    def queue_one():
        controller.planner.forget_plans()  # a linear move is remembered: each one planned here
        rid = method(argument)
        assert rid.id == 0, rid
        controller.stop()  # nothing has started: the queue is emptied at once

    queue_one()  # loads the model and the seed tables once
    return side_by_side(repeats, queue_one, baselines)


PROGRAM = """
servoON
home = [0, -45, 0, -135, 0, 90, 45]
repeat 5 {
    movePTPJointAbs home + [30, 10, 0, 10, 0, 0, 0]
    movePTPCartesianAbs pose(450, 100, 350, 180, 0, 0)
    moveLinearCartesianRel pose(0, -150, 0, 0, 0, 0)
    movePTPJointAbs home
}
sync
"""


def simulated_rate() -> tuple[float, float]:
    program, resolution, errors = analyse(Source("bench.mci", PROGRAM), ".")
    assert not errors
    controller = Controller(load_profile("panda"))
    clock = SimulatedClock(controller)
    t0 = time.perf_counter()
    Interpreter(controller, clock, io.StringIO()).run(program, resolution)
    clock.drain()
    wall = time.perf_counter() - t0
    return clock.now(), wall


def preflight_cost(repeats: int, baseline: float) -> None:
    """The collision pre-flight's share of queuing a motion: the check alone on each move type's
    planned path (planner/collision.py), against the bare Ruckig baseline and the whole plan."""
    controller = Controller(load_profile("panda"))
    controller.servoON()
    planner, settings = controller.planner, controller.settings
    cases = [
        ("movePTPJointAbs", lambda: planner.ptp_joint(READY, JOINT_TARGET, settings)),
        ("movePTPCartesianAbs", lambda: planner.ptp_cartesian(READY, POSE, settings)),
        ("moveLinearCartesianAbs", lambda: (planner.forget_plans(), planner.linear(READY, POSE, settings))[1]),
    ]
    print("collision pre-flight per queued motion (the check alone):")
    for command, plan in cases:
        path = plan().path
        whole = median_time(repeats, plan)
        check = median_time(repeats, lambda: planner.collisions.check_path(path))
        print(f"  {command:24} {check * 1e3:8.3f} ms   {check / baseline:8.0f}x Ruckig   {100 * check / whole:5.1f} % of the plan")


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    controller = Controller(load_profile("panda"))
    controller.servoON()
    baselines = {"ruckig": ruckig_call(), "fk": fk_jacobian_call(controller)}
    print("baselines, measured side by side with each figure: a bare Ruckig calculate (7 DoF), "
          "one FK + frame Jacobian of the Panda")
    cases = [
        ("movePTPJointAbs", JOINT_TARGET),
        ("movePTPCartesianAbs", POSE),
        ("moveLinearCartesianRel", DELTA),
    ]
    ruckig = []
    for command, argument in cases:
        t, base = plan_time(controller, command, argument, repeats, baselines)
        ruckig.append(base["ruckig"])
        print(f"  {command:24} per queued motion {t / base['ruckig']:8.0f}x Ruckig  {t / base['fk']:8.0f}x FK+Jacobian"
              f"   (Ruckig {base['ruckig'] * 1e6:.2f} us, FK+Jacobian {base['fk'] * 1e6:.2f} us)")
    t, base = plan_time(controller, "moveLinearCartesianRel", LINE_100, repeats, baselines)
    print(f"  100 mm linear move, planned         {t / base['fk']:8.0f}x FK+Jacobian ({base['fk'] * 1e6:.2f} us)")
    t, base = linear_run_time(max(20, repeats // 5), baselines)
    print(f"  100 mm linear move, planned and run {t / base['fk']:8.0f}x FK+Jacobian ({base['fk'] * 1e6:.2f} us)")
    preflight_cost(repeats, statistics.median(ruckig))
    simulated, wall = simulated_rate()
    print(f"20-motion program on the kinematic backend: {simulated:.2f} s simulated in {wall:.3f} s wall "
          f"= {simulated / wall:.1f} simulated seconds per wall second")


if __name__ == "__main__":
    main()
