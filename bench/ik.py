"""Benchmark: IK success rate, accuracy and time on random reachable targets, for each profile.

Targets are the control-point poses of random in-limit configurations, solved
from the profile's start configuration: "elbow given" passes the redundant
joint's angle and the configuration's structFlag; "free" keeps the redundant
joint at its start value (the configurations are drawn with it there) and
structFlag 0, i.e. the start's branch (the configurations are drawn on it).
Every time is printed as a ratio to one Pinocchio forward kinematics + frame
Jacobian, measured in the same run, interleaved with the solves (the machine is
shared: the ratio of medians taken side by side is what counts). Then the round
trip through the controller (tests/round_trip.py): the share of random
configurations a taught pose brings the arm back to, within 0.1 degree.
Usage: python bench/ik.py [TARGETS [ROUND_TRIPS]]  (ROUND_TRIPS 0: no round trip)
"""

from __future__ import annotations

import math
import statistics
import sys
import time

import os

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # for tests.round_trip

from timing import baseline_sample  # bench/timing.py (the script's folder is on sys.path)

from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix
from mciscript.planner.kinematics import ArmKinematics
from mciscript.profile import load_profile


def targets(kin, profile, count: int, free: bool, rng):
    lower = np.array([j.lower for j in profile.joints])
    upper = np.array([j.upper for j in profile.joints])
    tool = profile.defaults.control_point_offset
    start_flag = kin.struct_flag(profile.start)
    found = []
    while len(found) < count:
        q = lower + (upper - lower) * rng.random(len(lower))
        if free and kin.redundant is not None:
            q[kin.redundant] = profile.start[kin.redundant]
        pose = kin.pose(tuple(q), HgMatrix.identity(), tool)
        if free:
            if kin.struct_bits and pose.structFlag != start_flag:
                continue
            pose = CarPosWithElbow(pose.carPos, FREE, 0)
        found.append(pose)
    return found


def iteration_call(kin, profile):
    """One Pinocchio forward kinematics + frame Jacobian (the model calls of one IK iteration),
    as a call."""
    import pinocchio as pin

    q = kin._q(profile.start)
    return lambda: (pin.framesForwardKinematics(kin.model, kin.data, q),
                    pin.computeFrameJacobian(kin.model, kin.data, q, kin.flange, pin.LOCAL))


def run(name: str, count: int, free: bool) -> None:
    profile = load_profile(name)
    kin = ArmKinematics(profile)
    tool = profile.defaults.control_point_offset
    base = HgMatrix.identity()
    rng = np.random.default_rng(12)
    poses = targets(kin, profile, count, free, rng)
    iteration = iteration_call(kin, profile)
    times, baselines, position_errors, rotation_errors, solved = [], [], [], [], 0
    for pose in poses:
        t0 = time.perf_counter()
        result = kin.solve(pose, profile.start, base, tool)
        times.append(time.perf_counter() - t0)
        baselines.append(baseline_sample(iteration))  # side by side with the solve
        if result.joints is None:
            continue
        solved += 1
        reached = kin.control_point(result.joints, base, tool)
        position_errors.append(math.dist(reached.translation, pose.carPos.translation))
        r1, r2 = reached.rotation, pose.carPos.rotation
        trace = sum(r1[k][i] * r2[k][i] for i in range(3) for k in range(3))
        rotation_errors.append(math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1) / 2)))))
    times.sort()
    p99 = times[min(len(times) - 1, int(0.99 * len(times)))]
    mode = "free" if free else "elbow given"
    median = statistics.median(times)
    baseline = statistics.median(baselines)
    print(f"  {name:8} {mode:11}  success {100 * solved / count:6.2f} %   time median {median / baseline:6.0f}x"
          f"  p99 {p99 / baseline:6.0f}x one FK+Jacobian ({baseline * 1e6:.2f} us)"
          f"   error max {max(position_errors):.5f} mm {max(rotation_errors):.5f} deg")


PROFILES = ("panda", "crane_x7", "xarm6")


def main() -> None:
    from tests.round_trip import round_trip

    count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    trips = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    print(f"IK on {count} random reachable targets per case (targets: success 100 %, median <= 50x, p99 <= 500x)")
    for name in PROFILES:
        for free in (False, True):
            run(name, count, free)
    if trips == 0:
        return
    print(f"Round trip (joints -> getFeedbackPosCartesian -> start -> movePTPCartesianAbs), {trips} configurations "
          f"(target: >= 99.5 % within 0.1 degree)")
    for name in PROFILES:
        tried, same, _ = round_trip(name, trips)
        print(f"  {name:8} {100 * same / tried:6.2f} % back on the same joints")


if __name__ == "__main__":
    main()
