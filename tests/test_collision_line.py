"""The collision pre-flight of a PTP move (one straight line in joint space) has a path of its own
in planner/collision.py; on random moves, many refused, it must give exactly what the general
walk gives for the same line as a path of two samples: the same refusal (where, which pair, the
distance, to the last bit) or the same acceptance.

Coal warm-starts each pair's distance query from that pair's last one (Pinocchio turns it on),
so a distance's last digits depend on what was checked before: the two ways are compared on two
models of the same scene given the same moves in the same order."""

from __future__ import annotations

import numpy as np
import pytest

from mciscript.backends.scene import Box
from mciscript.planner.collision import CollisionModel
from mciscript.planner.paths import JointPath, SampledPath
from mciscript.profile import load_profile

from tests.test_planner_bounds import random_moves

WALL = Box("the wall", (40.0, 400.0, 400.0), (450.0, 0.0, 200.0), fixed=True)
TABLE = Box("the table", (300.0, 600.0, 100.0), (-400.0, 0.0, 50.0), yaw=20.0, fixed=True)

SCENES = {  # name: (profile, fixed boxes, margin in mm)
    "panda": ("panda", (), 10.0),
    "panda, two boxes": ("panda", (WALL, TABLE), 10.0),
    "panda, no margin": ("panda", (WALL,), 0.0),
    "panda, wide margin": ("panda", (), 60.0),
    "crane_x7": ("crane_x7", (), 10.0),
    "xarm6, a box": ("xarm6", (WALL,), 10.0),
}


@pytest.fixture(scope="module", params=list(SCENES))
def scene(request):
    """The profile and two models of the scene (no query made yet)."""
    name, boxes, margin = SCENES[request.param]
    profile = load_profile(name)
    return profile, CollisionModel(profile, boxes, margin), CollisionModel(profile, boxes, margin)


def outcome(model: CollisionModel, path):
    try:
        return model.check_path(path)
    except OverflowError as e:
        return str(e)


def moves(profile, seed: int):
    """Random moves, short and long, from random configurations (some already in contact)."""
    rng = np.random.default_rng(seed)
    for spread in (5.0, 30.0, 90.0, 360.0):
        yield from random_moves(profile, 25, rng, spread)


def test_a_joint_move_is_checked_as_the_general_walk_checks_it(scene):
    profile, model, reference = scene
    refused = 0
    for a, b in moves(profile, 11):
        line = outcome(model, JointPath(a, b))
        assert line == outcome(reference, SampledPath((a, b))), (a, b)
        refused += line is not None
    assert 5 <= refused <= 95  # both kinds are compared
