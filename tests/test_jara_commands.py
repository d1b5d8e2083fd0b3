"""The JARA revision's commands on the controller: moveCircularCartesianAbs/Rel (bad values,
how Rel composes, where the arc starts) and setHome, getHome, goHome."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mciscript.controller import Controller, SimulatedClock
from mciscript.controller.relative import compose_relative
from mciscript.mcitypes import (
    FREE,
    FULL_MOTION_QUEUE_ERR,
    NOT_SV_ON_ERR,
    OK,
    VALUE_ERR,
    CarPosWithElbow,
    HgMatrix,
    LimitValue,
)
from mciscript.planner.planner import LINE_TOLERANCE_MM
from mciscript.profile import load_profile

NAN, INF = math.nan, math.inf


@pytest.fixture(scope="module")
def panda_profile():
    return load_profile("panda")


@pytest.fixture
def panda(panda_profile):
    controller = Controller(panda_profile)
    controller.servoON()
    return controller


def pose(x, y, z, roll=180, pitch=0, yaw=0, elbow=FREE, flag=0) -> CarPosWithElbow:
    return CarPosWithElbow(HgMatrix.from_xyz_rpy(x, y, z, roll, pitch, yaw), elbow, flag)


def current(controller) -> CarPosWithElbow:
    return controller.getFeedbackPosCartesian()[1]


def assert_same_pose(a: HgMatrix, b: HgMatrix, mm=0.01, rotation=1e-5):
    assert a.translation == pytest.approx(b.translation, abs=mm)
    assert np.array(a.rotation) == pytest.approx(np.array(b.rotation), abs=rotation)


def queued_plans(controller):
    """Record the plans the controller queues from now on."""
    plans = []
    enqueue = controller.kernel.enqueue

    def recording(motion):
        plans.append(motion.plan)
        enqueue(motion)

    controller.kernel.enqueue = recording
    return plans


def positions(controller, plan) -> np.ndarray:
    """The control point along the path as it runs, at 401 points (the samples are farther apart)."""
    settings = controller.settings
    return np.array([controller.planner.kinematics.control_point(plan.path.joints_at(s), settings.base_offset,
                                                                 settings.control_point_offset).translation
                     for s in np.linspace(0.0, 1.0, 401)])


# ---- moveCircularCartesianAbs/Rel: bad values -------------------------------------------------


VIA_DELTA = pose(50, 50, 0, 0, 0, 0)
TARGET_DELTA = pose(100, 0, 0, 0, 0, 30)
NAN_XYZ = CarPosWithElbow(HgMatrix(((1.0, 0.0, 0.0, NAN), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))), FREE, 0)
REFLECTION = CarPosWithElbow(HgMatrix(((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0))), FREE, 0)


@pytest.mark.parametrize(
    "via, target, comment",
    [
        (NAN_XYZ, TARGET_DELTA, "via pose (carPointR) has nan at [0][3], not a finite number"),
        (pose(50, 50, 0, 0, 0, 0, elbow=INF), TARGET_DELTA, "elbow of the via pose (carPointR) is inf degree, not a finite number"),
        (pose(50, 50, 0, 0, 0, 0, flag=-1), TARGET_DELTA, "structFlag of the via pose (carPointR) -1 is outside 0..4294967295"),
        (REFLECTION, TARGET_DELTA, "via pose (carPointR) is a reflection (determinant -1), not a rotation"),
        (VIA_DELTA, NAN_XYZ, "target pose has nan at [0][3], not a finite number"),
        (VIA_DELTA, pose(100, 0, 0, elbow=NAN), "elbow is nan degree, not a finite number"),
        (VIA_DELTA, REFLECTION, "target pose is a reflection (determinant -1), not a rotation"),
    ],
)
def test_a_bad_number_in_either_pose_is_value_err_naming_it(panda, via, target, comment):
    for command in (panda.moveCircularCartesianAbs, panda.moveCircularCartesianRel):
        result = command(via, target)
        assert (result.id, result.comment) == (VALUE_ERR, comment)
        assert panda.is_idle()


@pytest.mark.parametrize(
    "via, target, comment",
    [
        ((0, 0, 0), (100, 0, 0), "the via point is at the same position as the start (306.891, 0, 485.282) mm: "
                                 "a circle needs three distinct points"),
        ((100, 0, 0), (100, 0, 0), "the via point is at the same position as the target (406.891, 0, 485.282) mm: "
                                   "a circle needs three distinct points"),
        ((50, 50, 0), (0, 0, 0), "the target is at the same position as the start (306.891, 0, 485.282) mm: "
                                 "a circle needs three distinct points"),
        ((50, 0, 0), (100, 0, 0), "the start (306.891, 0, 485.282), the via point (356.891, 0, 485.282) and the "
                                  "target (406.891, 0, 485.282) mm lie on one line (within 0.001 mm): no circle "
                                  "passes through them, and a linear move goes along the line"),
        ((200, 0, 0), (100, 0, 0), "lie on one line"),
    ],
)
def test_three_positions_that_define_no_circle_are_value_err(panda, via, target, comment):
    start = current(panda).carPos
    rel = panda.moveCircularCartesianRel(pose(*via, 0, 0, 0), pose(*target, 0, 0, 0))
    absolute = panda.moveCircularCartesianAbs(
        *(pose(*(a + b for a, b in zip(start.translation, p))) for p in (via, target)))
    for result in (rel, absolute):
        assert result.id == VALUE_ERR
        assert comment in result.comment
    assert panda.is_idle()


def test_servo_off_comes_before_a_bad_value(panda_profile):
    controller = Controller(panda_profile)
    result = controller.moveCircularCartesianAbs(NAN_XYZ, NAN_XYZ)
    assert (result.id, result.comment) == (NOT_SV_ON_ERR, "servo is off: call servoON first")


# ---- moveCircularCartesianRel: composition ------------------------------------------------


def test_rel_target_composes_exactly_as_move_linear_cartesian_rel(panda_profile):
    """The arc's end is where moveLinearCartesianRel would take the same increment (a turn about
    the control point in the robot frame, the translation added in the robot frame)."""
    delta = pose(80, -40, -60, 10, 20, 30)
    ends = []
    for move in ("circular", "linear"):
        controller = Controller(panda_profile)
        controller.servoON()
        start = current(controller)
        if move == "circular":
            result = controller.moveCircularCartesianRel(pose(30, -40, 0, 0, 0, 0), delta)
        else:
            result = controller.moveLinearCartesianRel(delta)
        assert result.id == OK, result.comment
        assert SimulatedClock(controller).sync().id == OK
        ends.append(current(controller).carPos)
    assert_same_pose(ends[0], ends[1])
    assert_same_pose(ends[0], compose_relative(start, delta).carPos)


def test_rel_points_are_both_relative_to_the_start_of_the_motion_the_end_of_the_queue(panda):
    plans = queued_plans(panda)
    assert panda.movePTPJointRel((10, 5, 0, 0, 0, 0, 0)).id == OK  # still queued: the arc starts at its end
    queue_end = panda.planner.pose(plans[0].target, panda.settings)
    via, target = pose(40, 40, 0, 0, 0, 0), pose(80, 0, -20, 0, 0, 15)
    assert panda.moveCircularCartesianRel(via, target).id == OK
    arc = plans[1]
    assert arc.kind == "circular" and arc.path.start == plans[0].target
    points = positions(panda, arc)  # (under 0.5 mm apart: one of them is within 1 mm of the via point)
    via_abs = np.array(compose_relative(queue_end, via).carPos.translation)
    assert min(np.linalg.norm(points - via_abs, axis=1)) < 1.0
    assert SimulatedClock(panda).sync().id == OK
    assert_same_pose(current(panda).carPos, compose_relative(queue_end, target).carPos)


def test_abs_arc_starts_at_the_end_of_the_queue_and_passes_the_via_point(panda):
    plans = queued_plans(panda)
    assert panda.moveLinearCartesianRel(pose(0, 0, -50, 0, 0, 0)).id == OK
    start = panda.planner.pose(plans[0].target, panda.settings).carPos
    x, y, z = start.translation
    via, target = pose(x + 60, y + 60, z), pose(x + 120, y, z, 180, 0, -20)
    assert panda.moveCircularCartesianAbs(via, target).id == OK
    assert plans[1].path.start == plans[0].target
    points = positions(panda, plans[1])
    assert min(np.linalg.norm(points - np.array(via.carPos.translation), axis=1)) < 1.0
    # The arc's top is the via point (the path within LINE_TOLERANCE_MM of the arc, IK's 0.001 mm).
    assert max(points[:, 1]) == pytest.approx(y + 60, abs=LINE_TOLERANCE_MM + 0.001)
    assert SimulatedClock(panda).sync().id == OK
    assert_same_pose(current(panda).carPos, target.carPos)


# ---- setHome, getHome, goHome ---------------------------------------------------------------


@pytest.mark.parametrize("robot", ["panda", "xarm6"])
def test_get_home_before_set_home_is_the_profiles_start_configuration(robot):
    profile = load_profile(robot)
    result, home = Controller(profile).getHome()
    assert result.id == OK
    assert home == tuple(float(a) for a in profile.start)


HOME = (10.0, -30.0, 5.0, -120.0, 0.0, 95.0, 40.0)


@pytest.mark.parametrize(
    "joints, comment",
    [
        ((0.0,) * 6, "setHome needs 7 values (one per joint), got 6"),
        ((0.0,) * 8, "setHome needs 7 values (one per joint), got 8"),
        ((), "setHome needs 7 values (one per joint), got 0"),
        ((10.0, NAN, 5.0, -120.0, 0.0, 95.0, 40.0), "J2 is nan degree, not a finite number"),
        ((10.0, -30.0, 5.0, -120.0, 0.0, 95.0, -INF), "J7 is -inf degree, not a finite number"),
        ((10.0, -30.0, 5.0, 0.0, 0.0, 95.0, 40.0), "J4 at 0 degree is outside its soft limit -176..-4"),
        ((10.0, -101.0001, 5.0, -120.0, 0.0, 95.0, 40.0), "J2 at -101.0001 degree is outside its soft limit -101..101"),
    ],
)
def test_set_home_refuses_bad_joints_and_keeps_the_home(panda, joints, comment):
    before = panda.getHome()[1]
    result = panda.setHome(joints)
    assert (result.id, result.comment) == (VALUE_ERR, comment)
    assert panda.getHome()[1] == before


def test_set_home_checks_the_soft_limits_in_force(panda):
    limits = list(panda.getSoftLimitJoint()[1])
    limits[0] = LimitValue(-5.0, 5.0)
    assert panda.setSoftLimitJoint(tuple(limits)).id == OK
    result = panda.setHome(HOME)
    assert (result.id, result.comment) == (VALUE_ERR, "J1 at 10 degree is outside its soft limit -5..5")


def test_set_home_then_get_home_and_go_home(panda):
    assert panda.setHome(HOME).id == OK
    result, home = panda.getHome()
    assert result.id == OK and home == HOME
    assert panda.goHome().id == OK
    assert not panda.is_idle()
    assert SimulatedClock(panda).sync().id == OK
    assert panda.getFeedbackPosJoint()[1] == pytest.approx(HOME, abs=1e-6)


def test_set_home_needs_no_servo(panda_profile):
    controller = Controller(panda_profile)
    assert controller.setHome(HOME).id == OK
    assert controller.getHome()[1] == HOME
    result = controller.goHome()
    assert (result.id, result.comment) == (NOT_SV_ON_ERR, "servo is off: call servoON first")


def test_go_home_is_a_ptp_joint_move_to_home(panda_profile):
    """Same plan as movePTPJointAbs to the same angles."""
    plans = []
    for command in ("goHome", "movePTPJointAbs"):
        controller = Controller(panda_profile)
        controller.servoON()
        controller.setHome(HOME)
        recorded = queued_plans(controller)
        assert (controller.goHome() if command == "goHome" else controller.movePTPJointAbs(HOME)).id == OK
        plans.append(recorded[0])
    assert plans[0] == plans[1] and plans[0].kind == "ptp"


def test_a_queued_go_home_keeps_the_home_it_was_queued_with(panda):
    assert panda.setHome(HOME).id == OK
    assert panda.goHome().id == OK
    assert panda.setHome((0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)).id == OK
    assert SimulatedClock(panda).sync().id == OK
    assert panda.getFeedbackPosJoint()[1] == pytest.approx(HOME, abs=1e-6)


def test_go_home_outside_soft_limits_set_since_is_value_err(panda):
    assert panda.setHome(HOME).id == OK
    limits = list(panda.getSoftLimitJoint()[1])
    limits[0] = LimitValue(-5.0, 5.0)
    assert panda.setSoftLimitJoint(tuple(limits)).id == OK
    result = panda.goHome()
    assert (result.id, result.comment) == (VALUE_ERR, "the target: J1 at 10 is outside its soft limit -5..5")
    assert panda.is_idle()


def test_go_home_with_a_full_queue_is_full_motion_queue_err(panda):
    for _ in range(panda.profile.queue_capacity):
        assert panda.movePTPJointRel((1.0, 0, 0, 0, 0, 0, 0)).id == OK
    result = panda.goHome()
    assert result.id == FULL_MOTION_QUEUE_ERR
    assert panda.queue_length() == panda.profile.queue_capacity
