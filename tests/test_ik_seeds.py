"""IK's numerical search (mciscript/planner/kinematics.py). The order in which it tries its stored
seeds: nearest the target first, the configurations off the wanted branch (an infinite distance)
never; the first few are put in order by a partial sort, the rest by a full one, and the order is
the full sort's. And its held joint stays where it is held."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mciscript.planner.kinematics import FIRST_SEEDS, _nearest_first


def full_order(distance: np.ndarray, tries: int) -> list[int]:
    return [int(i) for i in np.argsort(distance)[:tries] if math.isfinite(distance[i])]


@pytest.mark.parametrize("n", [3, FIRST_SEEDS, FIRST_SEEDS + 1, 512])
@pytest.mark.parametrize("tries", [1, FIRST_SEEDS - 1, FIRST_SEEDS, FIRST_SEEDS + 1, 12, 100, 1000])
def test_the_seeds_come_nearest_first_as_a_full_sort_gives_them(n, tries):
    rng = np.random.default_rng(n * 1000 + tries)
    for share_off_branch in (0.0, 0.5, 0.99, 1.0):
        distance = rng.random(n) * 3.0
        distance[rng.random(n) < share_off_branch] = np.inf
        assert list(_nearest_first(distance, tries)) == full_order(distance, tries)


@pytest.mark.parametrize("robot", ["panda", "crane_x7"])
def test_the_numerical_search_keeps_the_held_joint_exactly_where_it_is_held(robot):
    """Levenberg-Marquardt with the redundant joint held (a path's small steps, track) moves
    every other joint onto the pose and leaves the held one at the angle asked for."""
    from mciscript.mcitypes import CarPosWithElbow, HgMatrix
    from mciscript.planner.kinematics import ArmKinematics
    from mciscript.profile import load_profile

    profile = load_profile(robot)
    kin = ArmKinematics(profile)
    tool, base = profile.defaults.control_point_offset, HgMatrix.identity()
    rng = np.random.default_rng(5)
    lower, upper = np.degrees(kin.lower), np.degrees(kin.upper)
    held = kin.redundant
    for _ in range(20):
        q = lower + 0.1 + (upper - lower - 0.2) * rng.random(len(lower))
        goal = q + rng.uniform(-3.0, 3.0, len(q))
        goal = np.minimum(np.maximum(goal, lower + 0.1), upper - 0.1)
        pose = kin.pose(tuple(goal), base, tool)
        elbow = float(goal[held])
        solved = kin.track(CarPosWithElbow(pose.carPos, elbow, 0), tuple(q), base, tool)
        assert solved is not None
        assert solved[held] == pytest.approx(elbow, abs=1e-9)  # (to the degrees-radians round trip)
        reached = kin.control_point(solved, base, tool)
        assert math.dist(reached.translation, pose.carPos.translation) < 1e-3
