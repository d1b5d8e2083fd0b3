"""The closed-form IK (mciscript/planner/analytic_ik.py): every solution it gives reaches the pose,
the configuration the pose came from is among them, each labelled with the branch signs that
the configuration's own signs say; and the profile keys that choose it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mciscript.planner.analytic_ik import ClosedFormIk, LayoutError
from mciscript.planner.kinematics import ArmKinematics, ModelError
from mciscript.mcitypes import HgMatrix
from mciscript.profile import ProfileError, load_profile
from tests.test_profile import variant


@pytest.mark.parametrize("robot, layout, held", [("crane_x7", "srs", 2), ("panda", "panda", 6)])
def test_every_solution_reaches_the_pose_and_the_original_is_among_them(robot, layout, held):
    kin = ArmKinematics(load_profile(robot))
    solver = ClosedFormIk(kin.model, layout, held, kin.flange)
    rng = np.random.default_rng(7)
    for _ in range(60):
        q = kin.lower + (kin.upper - kin.lower) * rng.random(7)
        pin.framesForwardKinematics(kin.model, kin.data, q)
        target = kin.data.oMf[kin.flange].copy()
        solutions = solver.solve(target, q[held])
        assert len(solutions) >= 2
        for joints, signs in solutions:
            pin.framesForwardKinematics(kin.model, kin.data, joints)
            assert np.linalg.norm(pin.log6(kin.data.oMf[kin.flange].actInv(target)).vector) < 1e-9
            assert solver.signs(joints) == signs
            assert joints[held] == pytest.approx(q[held])
        matches = [s for j, s in solutions if np.abs((j - q + math.pi) % (2 * math.pi) - math.pi).max() < 1e-7]
        assert matches == [solver.signs(q)]
        # Asking for one branch gives that solution only.
        assert [s for _, s in solver.solve(target, q[held], matches[0])] == matches


def test_a_model_without_the_layout_is_refused():
    kin = ArmKinematics(load_profile("panda"))
    with pytest.raises(LayoutError, match="J4 on J3's axis"):
        ClosedFormIk(kin.model, "srs", 2, kin.flange)  # the Panda's elbow is offset


def test_a_profile_whose_model_does_not_fit_its_solver_is_a_model_error(tmp_path):
    path = variant(tmp_path, 'solver = "panda"', 'solver = "srs"')  # the Panda's elbow is offset
    with pytest.raises(ModelError, match=r"\[ik\] solver: the 'srs' solver needs J4 on J3's axis"):
        ArmKinematics(load_profile(str(path)))


def test_unknown_solvers_and_branch_bits_without_a_solver_are_refused(tmp_path):
    path = variant(tmp_path, 'solver = "panda"', 'solver = "spherical"')
    with pytest.raises(ProfileError, match=r"key 'ik.solver' must be one of 'srs', 'panda', got \"spherical\""):
        load_profile(str(path))
    path = variant(tmp_path, '[ik]\nsolver = "panda"', "")  # its shoulder, elbow and wrist bits stay
    with pytest.raises(ProfileError, match=r"needs a closed-form IK solver \(\[ik\] solver\)"):
        load_profile(str(path))
    path = variant(tmp_path, 'branch = "jacobian"', 'branch = "knee"')
    with pytest.raises(ProfileError, match="must be one of 'shoulder', 'elbow', 'wrist', 'jacobian'"):
        load_profile(str(path))


@pytest.mark.parametrize("robot", ["panda", "crane_x7", "xarm6"])
def test_the_batched_forward_kinematics_agrees_with_pinocchio(robot):
    kin = ArmKinematics(load_profile(robot))
    assert kin._chain is not None
    tool = load_profile(robot).defaults.control_point_offset
    rng = np.random.default_rng(5)
    rows = np.degrees(kin.lower + (kin.upper - kin.lower) * rng.random((25, len(kin.lower))))
    batched = kin.control_point_positions(rows, HgMatrix.identity(), tool)
    for row, point in zip(rows, batched):
        assert point == pytest.approx(kin.control_point(tuple(row), HgMatrix.identity(), tool).translation, abs=1e-9)


def test_the_panda_with_j3_held_finds_the_original_among_every_branch_at_once():
    """The J7 search of the shipped Panda (J3 held) runs every branch at once: each solution
    is at the pose with J3 at the held angle (near it: IK polishes a searched root by
    Levenberg-Marquardt), and the configuration the pose came from is among them, labelled
    with its own signs; one branch asked for gives that branch's solutions only, the same."""
    kin = ArmKinematics(load_profile("panda"))
    solver = kin.closed_form
    assert solver.sweeps
    rng = np.random.default_rng(11)
    for _ in range(8):
        q = kin.lower + (kin.upper - kin.lower) * rng.random(7)
        pin.framesForwardKinematics(kin.model, kin.data, q)
        target = kin.data.oMf[kin.flange].copy()
        solutions = solver.solve(target, q[2])
        for joints, signs in solutions:
            pin.framesForwardKinematics(kin.model, kin.data, joints)
            assert np.linalg.norm(pin.log6(kin.data.oMf[kin.flange].actInv(target)).vector) < 1e-4
            assert joints[2] == q[2]
        near = [s for j, s in solutions if np.abs((j - q + math.pi) % (2 * math.pi) - math.pi).max() < 1e-3]
        assert solver.signs(q) in near
        one = solver.solve(target, q[2], solver.signs(q))
        same = [(j, s) for j, s in solutions if s == solver.signs(q)]
        assert [s for _, s in one] == [s for _, s in same]
        for (j1, _), (j2, _) in zip(one, same):  # (a round of few angles is evaluated in plain floats: rounding)
            assert j1 == pytest.approx(j2, abs=1e-9)


def test_the_j7_held_closed_form_in_plain_floats_agrees_with_the_array_one():
    kin = ArmKinematics(load_profile("panda"))
    solver = kin.closed_form
    rng = np.random.default_rng(12)
    for _ in range(10):
        q = kin.lower + (kin.upper - kin.lower) * rng.random(7)
        pin.framesForwardKinematics(kin.model, kin.data, q)
        end = kin.data.oMf[kin.flange] * solver.flange_inverse
        q7s = rng.uniform(-math.pi, math.pi, 12)
        signs = rng.choice([-1.0, 1.0], (12, 3))
        rows = solver._panda_over_j7(end, q7s, signs.T)
        E, p = tuple(end.rotation.ravel().tolist()), tuple(end.translation.tolist())
        for row, q7, sign in zip(rows, q7s.tolist(), signs.tolist()):
            one = np.array(solver._panda_at(E, p, q7, sign))
            assert (np.isnan(one) == np.isnan(row)).all()
            assert one[~np.isnan(one)] == pytest.approx(row[~np.isnan(row)], abs=1e-9)
