"""The collision pre-flight of a PTP move (one straight line in joint space) has a path of its own
in planner/collision.py; on random moves, many refused, it must give exactly what the general
walk gives for the same line as a path of two samples: the same refusal (where, which pair, the
distance, to the last bit) or the same acceptance. A sampled path (a linear or circular move's
knots) is given the same kind of proof before its walk: with it, the same verdicts as without.

Coal warm-starts each pair's distance query from that pair's last one (Pinocchio turns it on),
so a distance's last digits depend on what was checked before: the two ways are compared on two
models of the same scene given the same moves in the same order."""

from __future__ import annotations

import numpy as np
import pytest

from mciscript.backends.scene import Box
from mciscript.planner.collision import Collision, CollisionModel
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


def test_a_joint_move_is_walked_as_the_general_walk_walks_it(scene):
    """The line's own walk (the proof switched off): bitwise what the general walk gives."""
    profile, model, reference = scene
    model._line_clear = lambda line, travel: False
    reference._path_clear = lambda path: False  # (the general walk's own proof, off too)
    try:
        refused = 0
        for a, b in moves(profile, 11):
            line = outcome(model, JointPath(a, b))
            assert line == outcome(reference, SampledPath((a, b))), (a, b)
            refused += line is not None
    finally:
        del model._line_clear, reference._path_clear
    assert 5 <= refused <= 95  # both kinds are compared


def test_the_proof_that_a_joint_move_is_clear_changes_no_refusal(scene):
    """With the proof, the same moves are accepted and refused, and a refusal names the same
    pair at the same place; the proof clears many moves without the walk. (A move the proof
    clears is not walked, so the pairs' warm starts differ afterwards: the distances and places
    may differ, in digits far below those a message shows.)"""
    profile, model, reference = scene
    proofs = []
    prove = model._line_clear
    model._line_clear = lambda line, travel: proofs.append(prove(line, travel)) or proofs[-1]
    try:
        refused = 0
        for a, b in moves(profile, 12):
            mine, theirs = outcome(model, JointPath(a, b)), outcome(reference, SampledPath((a, b)))
            if isinstance(theirs, Collision):
                assert isinstance(mine, Collision), (a, b)
                assert (mine.first, mine.second, mine.margin) == (theirs.first, theirs.second, theirs.margin)
                assert mine.s == pytest.approx(theirs.s, abs=1e-7)
                assert mine.distance == pytest.approx(theirs.distance, abs=1e-5)
                refused += 1
            else:
                assert mine == theirs, (a, b)
    finally:
        del model._line_clear
    assert 5 <= refused <= 95
    assert sum(proofs) >= 10  # and the proof clears moves


def test_the_proof_leaves_out_only_a_turn_that_moves_nothing_nearer_the_floor(scene):
    """The proof's bound for a pair with the floor leaves out J1 (every shipped arm's J1 turns
    about the vertical axis of its base): turning J1 alone keeps every link's distance to the
    floor; nothing else is left out."""
    profile, model, _ = scene
    with_floor = np.array([model.names[b] == "the floor" for _, b in model.pairs])
    changed = model._proof_reach != model._joint_reach
    assert changed[0, with_floor].any() and not changed[1:].any() and not changed[:, ~with_floor].any()
    rng = np.random.default_rng(13)
    for a, _ in random_moves(profile, 20, rng):
        turned = (a[0] + rng.uniform(-90.0, 90.0),) + a[1:]
        assert model.distances(turned)[with_floor] == pytest.approx(model.distances(a)[with_floor], abs=1e-9)


def sampled_paths(profile, seed: int):
    """Random bent paths of 2 to 11 knots at uneven s, short and long (some already in contact)."""
    rng = np.random.default_rng(seed)
    for spread in (2.0, 5.0, 15.0, 40.0):
        for a, b in random_moves(profile, 25, rng, spread):
            s = np.sort(np.concatenate([[0.0, 1.0], rng.random(int(rng.integers(0, 10)))]))
            a, b = np.array(a), np.array(b)
            bend = (rng.random(len(a)) - 0.5) * spread * 0.2
            yield SampledPath(tuple(tuple(a + u * (b - a) + np.sin(np.pi * u) * bend) for u in s), tuple(s))


def test_the_proof_that_a_sampled_path_is_clear_changes_no_refusal(scene):
    """A sampled path with the proof, and walked without it: the same paths accepted and refused,
    a refusal naming the same pair at the same place; the proof clears paths without the walk.
    (As for a joint move, the pairs' warm starts differ after a path the proof clears: the
    distances may differ in digits far below those a message shows.)"""
    profile, model, reference = scene
    reference._path_clear = lambda path: False
    proofs = []
    prove = model._path_clear
    model._path_clear = lambda path: proofs.append(prove(path)) or proofs[-1]
    try:
        refused = 0
        for path in sampled_paths(profile, 14):
            mine, theirs = outcome(model, path), outcome(reference, path)
            if isinstance(theirs, Collision):
                assert isinstance(mine, Collision), path
                assert (mine.first, mine.second, mine.margin) == (theirs.first, theirs.second, theirs.margin)
                assert mine.s == pytest.approx(theirs.s, abs=1e-7)
                assert mine.distance == pytest.approx(theirs.distance, abs=1e-5)
                refused += 1
            else:
                assert mine == theirs, path
    finally:
        del model._path_clear, reference._path_clear
    assert 5 <= refused <= 95  # both kinds are compared
    assert sum(proofs) >= 10  # and the proof clears paths
