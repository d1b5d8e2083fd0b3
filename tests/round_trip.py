"""Teach a pose, go home, come back: does a feedback pose passed back reach the same joints?

On the kinematic backend, for random in-limit configurations: move there by joints,
read getFeedbackPosCartesian, go to the start configuration, movePTPCartesianAbs the
pose, and compare the joints. Used by tests/test_round_trip.py and bench/ik.py.
"""

from __future__ import annotations

import numpy as np

from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.mcitypes import OK
from mciscript.profile import load_profile

TOLERANCE = 0.1  # degrees, every joint


def round_trip(robot: str, count: int, seed: int = 12) -> tuple[int, int, list[str]]:
    """(configurations tried, of them back on the same joints, a line per one that was not)."""
    profile = load_profile(robot)
    controller = Controller(profile)
    clock = SimulatedClock(controller)
    controller.servoON()
    controller.setSpeedJoint(100)  # shorter moves: only where they end counts
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower for j in profile.joints])
    upper = np.array([j.upper for j in profile.joints])
    tried = same = 0
    misses = []
    while tried < count:
        q = tuple(float(v) for v in lower + (upper - lower) * rng.random(len(lower)))
        if controller.movePTPJointAbs(q).id != OK:  # the Cartesian box along the way: another one
            continue
        clock.drain()
        _, pose = controller.getFeedbackPosCartesian()
        if controller.movePTPJointAbs(profile.start).id != OK:  # the way home leaves the box: another one
            continue
        clock.drain()
        tried += 1
        rid = controller.movePTPCartesianAbs(pose)
        if rid.id != OK:
            misses.append(f"{q}: {rid.comment}")
            continue
        clock.drain()
        _, back = controller.getFeedbackPosJoint()
        off = max(abs(a - b) for a, b in zip(back, q))
        if off <= TOLERANCE:
            same += 1
        else:
            misses.append(f"{q}: back at {tuple(round(v, 1) for v in back)} (structFlag {pose.structFlag}), {off:.1f} degrees off")
    return tried, same, misses
