"""The planner's bounds that let it skip work: each one must hold wherever it is used (checked
against sampling on random moves), so a skipped check is one that would have passed."""

from __future__ import annotations

import numpy as np
import pytest

import dataclasses

from mciscript.controller.settings import Settings
from mciscript.mcitypes import HgMatrix, LimitValue
from mciscript.planner.paths import JointPath
from mciscript.planner.planner import Planner
from mciscript.profile import load_profile


@pytest.fixture(scope="module", params=["panda", "crane_x7", "xarm6"])
def planner(request):
    return Planner(load_profile(request.param))


def random_moves(profile, count, rng, spread=80.0):
    lower = np.array([j.lower for j in profile.joints])
    upper = np.array([j.upper for j in profile.joints])
    for _ in range(count):
        a = lower + (upper - lower) * rng.random(len(lower))
        b = np.clip(a + (rng.random(len(lower)) - 0.5) * 2 * spread, lower, upper)
        yield tuple(a), tuple(b)


def test_the_travel_bound_holds_all_along_a_joint_move(planner):
    kin = planner.kinematics
    tool = planner.profile.defaults.control_point_offset
    base = HgMatrix.identity()
    rng = np.random.default_rng(5)
    for a, b in random_moves(planner.profile, 40, rng):
        bound = kin.travel_bound(a, b, tool)
        s = np.linspace(0.0, 1.0, 41)
        points = kin.control_point_positions(np.array(a) + np.outer(s, np.subtract(b, a)), base, tool)
        farthest = np.max(np.minimum(np.linalg.norm(points - points[0], axis=1) / np.maximum(s, 1e-12),
                                     np.linalg.norm(points - points[-1], axis=1) / np.maximum(1 - s, 1e-12)))
        assert farthest <= bound + 1e-6


def test_a_move_proven_inside_the_box_has_every_sample_inside(planner):
    """Boxes around the move's own points, some tight: the proof never says inside when a sample
    is out, and it does prove the easy ones."""
    kin = planner.kinematics
    rng = np.random.default_rng(6)
    proven = 0
    for a, b in random_moves(planner.profile, 60, rng):
        settings = Settings.from_profile(planner.profile)
        base, tool = settings.base_offset, settings.control_point_offset
        s = np.linspace(0.0, 1.0, 401)
        points = kin.control_point_positions(np.array(a) + np.outer(s, np.subtract(b, a)), base, tool)
        grow = rng.choice([-20.0, 0.0, 50.0, 400.0])
        box = tuple(LimitValue(float(points[:, k].min()) - grow, float(points[:, k].max()) + grow) for k in range(3))
        settings = dataclasses.replace(settings, soft_limit_cartesian=box)
        inside = planner._ptp_inside_box(JointPath(a, b), settings)
        if inside:
            proven += 1
            assert grow > 0
    assert proven > 0
