"""The controller's non-motion behaviour: CONTROLLER.md §5 and §6.

Every setter's accepted and refused values, the getters' defaults, the state
bits, servo/alarm gating of the motion commands, pause/resume/stop, the
manipulator info and the clocks.
"""

from __future__ import annotations

import inspect
import math

import pytest

from mciscript.commands import COMMANDS
from mciscript.controller import Controller, MciController, SimulatedClock, command_names
from mciscript.controller.settings import fmt
from mciscript.mcitypes import (
    FREE,
    NG,
    NOT_IMPLEMENTED,
    NOT_SV_ON_ERR,
    OK,
    STATE_ALARM,
    STATE_PAUSED,
    STATE_SERVO_ON,
    STATUS_ERR,
    VALUE_ERR,
    Alarm,
    AlarmType,
    CarPosWithElbow,
    CartesianSpeed,
    HgMatrix,
    LimitValue,
    ManipInfo,
)
from mciscript.profile import load_profile

NAN = math.nan
INF = math.inf
PANDA_VMAX = (124.6, 124.6, 124.6, 124.6, 149.5, 149.5, 149.5)
PANDA_HW = ((-166, 166), (-101, 101), (-166, 166), (-176, -4), (-166, 166), (-1, 215), (-166, 166))


@pytest.fixture(scope="module")
def panda_profile():
    return load_profile("panda")


@pytest.fixture(scope="module")
def xarm_profile():
    return load_profile("xarm6")


@pytest.fixture
def panda(panda_profile):
    return Controller(panda_profile)


@pytest.fixture
def xarm(xarm_profile):
    return Controller(xarm_profile)


def limits(pairs):
    return tuple(LimitValue(lo, hi) for lo, hi in pairs)


def with_value(values, index, value):
    """A copy of `values` with one element replaced."""
    values = list(values)
    values[index] = value
    return tuple(values)


def panda_limits_with(index, lower, upper):
    """The Panda's hardware joint ranges with one joint's limit replaced."""
    return with_value(limits(PANDA_HW), index, LimitValue(lower, upper))


def scaled(factor):
    return HgMatrix(((factor, 0.0, 0.0, 0.0), (0.0, factor, 0.0, 0.0), (0.0, 0.0, factor, 0.0)))


REFLECTION = HgMatrix(((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0)))
SKEWED = HgMatrix(((1.0, 0.1, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)))
NEARLY_PROPER = HgMatrix(((1.0 + 1e-9, 0.0, 0.0, 5.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)))
A_FRAME = HgMatrix.from_xyz_rpy(100, -20, 50, 10, 20, 30)
NAN_ENTRY = HgMatrix(((1.0, 0.0, 0.0, NAN), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)))
INF_ENTRY = HgMatrix(((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, INF)))


# --- the MCI surface ------------------------------------------------------------------


def test_protocol_has_the_44_commands_of_the_command_table():
    assert len(command_names()) == 44
    assert set(command_names()) == set(COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_protocol_parameters_are_the_idl_in_parameters(name):
    params = list(inspect.signature(getattr(MciController, name)).parameters)[1:]
    assert params == [p.name for p in COMMANDS[name].inputs]


@pytest.mark.parametrize("name", command_names())
def test_controller_methods_match_the_protocol(name):
    expected = list(inspect.signature(getattr(MciController, name)).parameters)
    assert list(inspect.signature(getattr(Controller, name)).parameters) == expected


def test_controller_is_an_mci_controller(panda):
    assert isinstance(panda, MciController)


# --- setters: accepted and refused values ---------------------------------------------

# (method, arguments, expected code, text the comment must contain)
SETTER_CASES = [
    ("setSpeedJoint", (1,), OK, ""),
    ("setSpeedJoint", (100,), OK, ""),
    ("setSpeedJoint", (0,), VALUE_ERR, "speed ratio 0 is outside 1..100"),
    ("setSpeedJoint", (101,), VALUE_ERR, "speed ratio 101 is outside 1..100"),
    ("setSpeedJoint", (150,), VALUE_ERR, "speed ratio 150 is outside 1..100"),
    ("setSpeedJoint", (-5,), VALUE_ERR, "speed ratio -5 is outside 1..100"),
    ("setSpeedJoint", (2**40,), VALUE_ERR, f"speed ratio {2**40} is outside 1..100"),
    ("setSpeedJoint", (NAN,), VALUE_ERR, "speed ratio nan"),
    ("setSpeedJoint", (2.5,), VALUE_ERR, "speed ratio 2.5 is not a whole number"),
    ("setSpeedCartesian", (1,), OK, ""),
    ("setSpeedCartesian", (100,), OK, ""),
    ("setSpeedCartesian", (0,), VALUE_ERR, "speed ratio 0 is outside 1..100"),
    ("setSpeedCartesian", (101,), VALUE_ERR, "speed ratio 101 is outside 1..100"),
    ("setSpeedCartesian", (INF,), VALUE_ERR, "speed ratio inf"),
    ("setMaxSpeedJoint", (PANDA_VMAX,), OK, ""),
    ("setMaxSpeedJoint", ((0.001,) * 7,), OK, ""),
    ("setMaxSpeedJoint", ((10.0,) * 6,), VALUE_ERR, "setMaxSpeedJoint needs 7 values (one per joint), got 6"),
    ("setMaxSpeedJoint", ((10.0,) * 8,), VALUE_ERR, "needs 7 values (one per joint), got 8"),
    ("setMaxSpeedJoint", ((),), VALUE_ERR, "got 0"),
    (
        "setMaxSpeedJoint",
        (with_value(PANDA_VMAX, 2, 500.0),),
        VALUE_ERR,
        "maximum speed of J3 is 500 degree/s, above the hardware limit 124.6",
    ),
    ("setMaxSpeedJoint", (with_value(PANDA_VMAX, 6, 149.6),), VALUE_ERR, "J7 is 149.6 degree/s, above"),
    ("setMaxSpeedJoint", (with_value(PANDA_VMAX, 0, 0.0),), VALUE_ERR, "maximum speed of J1 is 0 degree/s"),
    ("setMaxSpeedJoint", (with_value(PANDA_VMAX, 1, -3.0),), VALUE_ERR, "maximum speed of J2 is -3 degree/s"),
    ("setMaxSpeedJoint", (with_value(PANDA_VMAX, 4, NAN),), VALUE_ERR, "maximum speed of J5 is nan"),
    ("setMaxSpeedJoint", (with_value(PANDA_VMAX, 5, INF),), VALUE_ERR, "maximum speed of J6 is inf"),
    ("setMaxSpeedCartesian", (CartesianSpeed(0.001, 0.001),), OK, ""),
    ("setMaxSpeedCartesian", (CartesianSpeed(2000.0, 720.0),), OK, ""),
    ("setMaxSpeedCartesian", (CartesianSpeed(0.0, 90.0),), VALUE_ERR, "maximum translation speed is 0 mm/s"),
    ("setMaxSpeedCartesian", (CartesianSpeed(-1.0, 90.0),), VALUE_ERR, "translation speed is -1 mm/s"),
    ("setMaxSpeedCartesian", (CartesianSpeed(250.0, 0.0),), VALUE_ERR, "rotation speed is 0 degree/s"),
    ("setMaxSpeedCartesian", (CartesianSpeed(NAN, 90.0),), VALUE_ERR, "translation speed is nan"),
    ("setMaxSpeedCartesian", (CartesianSpeed(250.0, INF),), VALUE_ERR, "rotation speed is inf"),
    ("setMinAccelTimeJoint", (0.001,), OK, ""),
    ("setMinAccelTimeJoint", (5.0,), OK, ""),
    ("setMinAccelTimeJoint", (0.0,), VALUE_ERR, "minimum acceleration time is 0 s, it must be above 0"),
    ("setMinAccelTimeJoint", (-0.2,), VALUE_ERR, "minimum acceleration time is -0.2 s"),
    ("setMinAccelTimeJoint", (NAN,), VALUE_ERR, "minimum acceleration time is nan"),
    ("setMinAccelTimeCartesian", (0.05,), OK, ""),
    ("setMinAccelTimeCartesian", (0.0,), VALUE_ERR, "minimum acceleration time is 0 s"),
    ("setMinAccelTimeCartesian", (INF,), VALUE_ERR, "minimum acceleration time is inf"),
    ("setAccelTimeJoint", (0.1,), OK, ""),  # exactly the default minimum
    ("setAccelTimeJoint", (2.0,), OK, ""),
    ("setAccelTimeJoint", (0.05,), VALUE_ERR, "is 0.05 s, below the minimum acceleration time 0.1 s"),
    ("setAccelTimeJoint", (0.0,), VALUE_ERR, "acceleration time is 0 s"),
    ("setAccelTimeJoint", (NAN,), VALUE_ERR, "acceleration time is nan"),
    ("setAccelTimeCartesian", (0.1,), OK, ""),
    ("setAccelTimeCartesian", (0.0999,), VALUE_ERR, "is 0.0999 s, below the minimum acceleration time 0.1 s"),
    ("setAccelTimeCartesian", (-INF,), VALUE_ERR, "acceleration time is -inf"),
    ("setSoftLimitCartesian", limits([(-500, 500), (-400, 400), (0, 800)]), OK, ""),
    ("setSoftLimitCartesian", limits([(-1e6, 1e6), (-1e6, 1e6), (-1e6, 1e6)]), OK, ""),
    ("setSoftLimitCartesian", limits([(10, 5), (-4, 4), (0, 8)]), VALUE_ERR, "of x is limit(10, 5)"),
    ("setSoftLimitCartesian", limits([(-5, 5), (3, 3), (0, 8)]), VALUE_ERR, "of y is limit(3, 3)"),
    ("setSoftLimitCartesian", limits([(-5, 5), (-5, 5), (NAN, 8)]), VALUE_ERR, "of z is limit(nan, 8)"),
    ("setSoftLimitCartesian", limits([(-5, 5), (-INF, 5), (0, 8)]), VALUE_ERR, "of y is limit(-inf, 5)"),
    ("setSoftLimitJoint", (limits(PANDA_HW),), OK, ""),
    ("setSoftLimitJoint", (limits([(-10, 10)] * 3 + [(-90, -10), (-10, 10), (10, 20), (0, 1)]),), OK, ""),
    ("setSoftLimitJoint", (limits(PANDA_HW[:6]),), VALUE_ERR, "needs 7 limits (one per joint), got 6"),
    ("setSoftLimitJoint", (limits(PANDA_HW + ((0, 1),)),), VALUE_ERR, "got 8"),
    (
        "setSoftLimitJoint",
        (panda_limits_with(1, -120, 90),),
        VALUE_ERR,
        "soft limit of J2 is limit(-120, 90), outside the hardware range -101..101",
    ),
    ("setSoftLimitJoint", (panda_limits_with(3, -100, 0),), VALUE_ERR, "J4 is limit(-100, 0)"),
    ("setSoftLimitJoint", (panda_limits_with(0, 20, 10),), VALUE_ERR, "J1 is limit(20, 10)"),
    ("setSoftLimitJoint", (panda_limits_with(6, 5, 5),), VALUE_ERR, "J7 is limit(5, 5)"),
    ("setSoftLimitJoint", (panda_limits_with(2, NAN, 5),), VALUE_ERR, "J3 is limit(nan, 5)"),
    ("setBaseOffset", (HgMatrix.identity(),), OK, ""),
    ("setBaseOffset", (A_FRAME,), OK, ""),
    ("setBaseOffset", (NEARLY_PROPER,), OK, ""),
    ("setBaseOffset", (scaled(2.0),), VALUE_ERR, "base offset is not a proper rotation (determinant 8"),
    ("setBaseOffset", (REFLECTION,), VALUE_ERR, "base offset is a reflection (determinant -1)"),
    ("setBaseOffset", (SKEWED,), VALUE_ERR, "not a proper rotation (determinant 1, off by 0.1)"),
    ("setBaseOffset", (NAN_ENTRY,), VALUE_ERR, "base offset has nan at [0][3]"),
    ("setBaseOffset", (INF_ENTRY,), VALUE_ERR, "base offset has inf at [2][3]"),
    # A value that would print like the bound it breaks is shown with more decimals.
    (
        "setMaxSpeedJoint",
        (with_value(PANDA_VMAX, 0, 124.6001),),
        VALUE_ERR,
        "maximum speed of J1 is 124.6001 degree/s, above the hardware limit 124.6",
    ),
    ("setMinAccelTimeJoint", (-0.0001,), VALUE_ERR, "minimum acceleration time is -0.0001 s"),
    ("setSoftLimitCartesian", limits([(5.0001, 5), (-5, 5), (0, 8)]), VALUE_ERR, "limit(5.0001, 5)"),
    (
        "setSoftLimitJoint",
        (panda_limits_with(1, -101, 101.0001),),
        VALUE_ERR,
        "J2 is limit(-101, 101.0001), outside the hardware range -101..101",
    ),
    ("setControlPointOffset", (A_FRAME,), OK, ""),
    ("setControlPointOffset", (scaled(0.5),), VALUE_ERR, "control-point offset is not a proper rotation"),
    ("setControlPointOffset", (REFLECTION,), VALUE_ERR, "control-point offset is a reflection"),
    ("setControlPointOffset", (NAN_ENTRY,), VALUE_ERR, "control-point offset has nan at [0][3]"),
]


@pytest.mark.parametrize(
    "method, args, code, comment",
    SETTER_CASES,
    ids=[f"{m}-{i}" for i, (m, *_rest) in enumerate(SETTER_CASES)],
)
def test_setter_accepts_or_refuses(panda, method, args, code, comment):
    result = getattr(panda, method)(*args)
    assert result.id == code, result.comment
    assert comment in result.comment
    if code == OK:
        assert result.comment == ""


def test_refused_setter_changes_nothing(panda):
    before = panda.settings
    for method, args, code, _ in SETTER_CASES:
        if code != OK:
            getattr(panda, method)(*args)
    assert panda.settings == before


def test_xarm_checks_against_its_own_joints(xarm):
    assert xarm.setMaxSpeedJoint((179.9,) * 6).id == OK
    result = xarm.setMaxSpeedJoint((180.0,) * 6)
    assert result.comment == "maximum speed of J1 is 180 degree/s, above the hardware limit 179.9"
    assert "needs 6 values (one per joint), got 7" in xarm.setMaxSpeedJoint((10.0,) * 7).comment
    assert "needs 6 limits" in xarm.setSoftLimitJoint(limits([(-1, 1)] * 7)).comment


# --- getters: the defaults, then what was set ------------------------------------------


def test_getters_return_the_profile_defaults(panda):
    assert panda.getMaxSpeedJoint() == (panda.getMaxSpeedJoint()[0], PANDA_VMAX)
    assert panda.getMaxSpeedJoint()[0].id == OK
    assert panda.getMaxSpeedCartesian()[1] == CartesianSpeed(250.0, 90.0)
    assert panda.getMinAccelTimeJoint()[1] == 0.1
    assert panda.getMinAccelTimeCartesian()[1] == 0.1
    assert panda.getSoftLimitCartesian()[1:] == limits([(-855, 855), (-855, 855), (-360, 1190)])
    assert panda.getSoftLimitJoint()[1] == limits(PANDA_HW)
    assert panda.getBaseOffset()[1] == HgMatrix.identity()
    s = panda.settings
    assert (s.speed_ratio_joint, s.speed_ratio_cartesian) == (50, 50)
    assert (s.accel_time_joint, s.accel_time_cartesian) == (0.3, 0.3)


def test_getters_return_what_was_set(panda):
    joint_limits = limits([(-10, 10), (-10, 10), (-10, 10), (-90, -10), (-10, 10), (10, 20), (0, 1)])
    box = limits([(-500, 500), (-400, 400), (0, 800)])
    assert panda.setMaxSpeedJoint((50, 60, 70, 80, 90, 100, 110)).id == OK
    assert panda.setMaxSpeedCartesian(CartesianSpeed(100.0, 45.0)).id == OK
    assert panda.setMinAccelTimeJoint(0.2).id == OK
    assert panda.setMinAccelTimeCartesian(0.25).id == OK
    assert panda.setSoftLimitCartesian(*box).id == OK
    assert panda.setSoftLimitJoint(joint_limits).id == OK
    assert panda.setBaseOffset(A_FRAME).id == OK
    assert panda.setSpeedJoint(10).id == OK
    assert panda.setSpeedCartesian(20).id == OK
    assert panda.getMaxSpeedJoint()[1] == (50, 60, 70, 80, 90, 100, 110)
    assert panda.getMaxSpeedCartesian()[1] == CartesianSpeed(100.0, 45.0)
    assert panda.getMinAccelTimeJoint()[1] == 0.2
    assert panda.getMinAccelTimeCartesian()[1] == 0.25
    assert panda.getSoftLimitCartesian()[1:] == box
    assert panda.getSoftLimitJoint()[1] == joint_limits
    assert panda.getBaseOffset()[1] == A_FRAME
    assert (panda.settings.speed_ratio_joint, panda.settings.speed_ratio_cartesian) == (10, 20)


def test_control_point_offset_default_is_the_panda_tcp(panda, xarm):
    offset = panda.settings.control_point_offset
    assert offset.translation == (0.0, 0.0, 105.0)
    assert offset.rpy() == pytest.approx((0.0, 0.0, -45.0))
    assert xarm.settings.control_point_offset == HgMatrix.identity()


def test_minimum_above_the_accel_time_raises_it(panda):
    assert panda.setMinAccelTimeJoint(0.5).id == OK
    assert panda.settings.accel_time_joint == 0.5
    assert panda.setMinAccelTimeCartesian(0.2).id == OK
    assert panda.settings.accel_time_cartesian == 0.3  # already above: unchanged
    assert panda.setAccelTimeJoint(0.4).id == VALUE_ERR
    assert panda.setAccelTimeJoint(0.5).id == OK


def test_lower_minimum_keeps_the_accel_time(panda):
    assert panda.setAccelTimeJoint(1.0).id == OK
    assert panda.setMinAccelTimeJoint(0.05).id == OK
    assert panda.settings.accel_time_joint == 1.0
    assert panda.setAccelTimeJoint(0.05).id == OK


def queue_a_long_motion(controller):
    """A real queued motion that lasts well over a second (J1 turns 90 degrees)."""
    controller.servoON()
    target = (90.0,) + tuple(controller.profile.start[1:])
    assert controller.movePTPJointAbs(target).id == OK


def test_control_point_offset_cannot_change_while_moving(panda):
    queue_a_long_motion(panda)
    panda.advance(0.2)
    assert panda.is_moving()
    result = panda.setControlPointOffset(A_FRAME)
    assert result.id == STATUS_ERR
    assert "moving" in result.comment


# --- state, servo, alarms --------------------------------------------------------------


def test_initial_state(panda, panda_profile):
    assert panda.getState()[1] == 0
    assert panda.getFeedbackPosJoint()[1] == (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)
    assert panda.getFeedbackPosJoint()[1] == panda_profile.start
    assert panda.getActiveAlarm() == (panda.getActiveAlarm()[0], ())
    assert panda.is_idle() and not panda.is_paused()
    assert panda.now == 0.0


def test_state_bits(panda):
    assert panda.servoON().id == OK
    assert panda.getState()[1] == STATE_SERVO_ON
    assert panda.pause().id == OK
    assert panda.getState()[1] == STATE_SERVO_ON | STATE_PAUSED == 0x11
    panda.raise_alarm(Alarm(7, AlarmType.FAULT, "collision of panda_link4 with the table"))
    assert panda.getState()[1] == STATE_SERVO_ON | STATE_ALARM == 0x05  # the alarm ended the pause
    assert panda.servoOFF().id == OK
    assert panda.getState()[1] == STATE_ALARM == 0x04
    assert panda.clearAlarms().id == OK
    assert panda.getState()[1] == 0


def test_servo_on_and_off_are_idempotent(panda):
    assert [panda.servoON().id, panda.servoON().id] == [OK, OK]
    assert panda.getState()[1] == 0x01
    assert [panda.servoOFF().id, panda.servoOFF().id] == [OK, OK]
    assert panda.getState()[1] == 0


def test_alarms_are_listed_until_cleared(panda):
    first = Alarm(1, AlarmType.FAULT, "collision")
    second = Alarm(2, AlarmType.WARNING, "tracking error")
    panda.raise_alarm(first)
    panda.raise_alarm(second)
    assert panda.getActiveAlarm()[1] == (first, second)
    assert panda.clearAlarms().id == OK
    assert panda.getActiveAlarm()[1] == ()
    assert panda.clearAlarms().id == OK


def test_cartesian_feedback_at_the_ready_pose(panda):
    result, pos = panda.getFeedbackPosCartesian()
    assert result.id == OK
    assert pos.carPos.translation == pytest.approx((306.891, 0.0, 485.282), abs=1e-3)
    assert (pos.elbow, pos.structFlag) == (0.0, 0)


# --- motion and gripper commands --------------------------------------------------------

MOTION_COMMANDS = [name for name in command_names() if COMMANDS[name].is_motion]
SAMPLE_POSE = CarPosWithElbow(HgMatrix.from_xyz_rpy(400, 0, 300, 180, 0, 0), FREE, 0)
SAMPLE_DELTA = CarPosWithElbow(HgMatrix.from_xyz_rpy(0, 0, -50, 0, 0, 0), FREE, 0)
# Via points of a circular move from the ready pose (306.891, 0, 485.282) to those targets.
SAMPLE_VIA = CarPosWithElbow(HgMatrix.from_xyz_rpy(380, 40, 420, 180, 0, 0), FREE, 0)
SAMPLE_VIA_DELTA = CarPosWithElbow(HgMatrix.from_xyz_rpy(0, 25, -25, 0, 0, 0), FREE, 0)


def sample_args(name, axis_count=7):
    start = {7: (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0), 6: (0.0, -30.0, -60.0, 0.0, 90.0, 0.0)}[axis_count]
    samples = {
        "jointPoints": start if name.endswith("Abs") else (0.0,) * axis_count,
        "carPoint": SAMPLE_POSE if name.endswith("Abs") else SAMPLE_DELTA,
        "carPointR": SAMPLE_VIA if name.endswith("Abs") else SAMPLE_VIA_DELTA,
        "carPointT": SAMPLE_POSE if name.endswith("Abs") else SAMPLE_DELTA,
        "angleRatio": 50,
    }
    params = list(inspect.signature(getattr(MciController, name)).parameters)[1:]
    return tuple(samples[p] for p in params)


def test_motion_commands_are_the_twelve_queued_ones():
    assert sorted(MOTION_COMMANDS) == sorted(
        [
            "movePTPJointAbs", "movePTPJointRel", "movePTPCartesianAbs", "movePTPCartesianRel",
            "moveLinearCartesianAbs", "moveLinearCartesianRel", "openGripper", "closeGripper", "moveGripper",
            "moveCircularCartesianAbs", "moveCircularCartesianRel", "goHome",
        ]
    )


@pytest.mark.parametrize("name", MOTION_COMMANDS)
def test_motion_with_servo_off_is_not_sv_on_err(panda, xarm, name):
    for controller, axes in ((panda, 7), (xarm, 6)):
        result = getattr(controller, name)(*sample_args(name, axes))
        assert result.id == NOT_SV_ON_ERR
        assert result.comment == "servo is off: call servoON first"


@pytest.mark.parametrize("name", MOTION_COMMANDS)
def test_motion_with_an_alarm_is_status_err(panda, name):
    panda.servoON()
    panda.raise_alarm(Alarm(3, AlarmType.FAULT, "collision"))
    result = getattr(panda, name)(*sample_args(name))
    assert result.id == STATUS_ERR
    assert "clearAlarms" in result.comment
    panda.clearAlarms()
    assert getattr(panda, name)(*sample_args(name)).id == OK


@pytest.mark.parametrize("name", MOTION_COMMANDS)
def test_motion_commands_are_accepted_and_queued(panda, name):
    panda.servoON()
    result = getattr(panda, name)(*sample_args(name))
    assert result.id == OK, result.comment
    assert not panda.is_idle()


@pytest.mark.parametrize("name", ["openGripper", "closeGripper", "moveGripper"])
def test_gripper_commands_on_a_robot_without_gripper(xarm, name):
    xarm.servoON()
    result = getattr(xarm, name)(*sample_args(name, 6))
    assert (result.id, result.comment) == (NOT_IMPLEMENTED, "this robot has no gripper")


@pytest.mark.parametrize(
    "ratio, code", [(0, OK), (100, OK), (101, VALUE_ERR), (-1, VALUE_ERR)]
)
def test_move_gripper_checks_its_ratio(panda, ratio, code):
    panda.servoON()
    result = panda.moveGripper(ratio)
    assert result.id == code
    if code == VALUE_ERR:
        assert result.comment == f"gripper ratio {ratio} is outside 0..100"


def test_move_gripper_ratio_comes_before_alarm_and_missing_gripper(panda, xarm):
    assert panda.moveGripper(150).id == NOT_SV_ON_ERR  # servo first
    panda.servoON()
    panda.raise_alarm(Alarm(1, AlarmType.FAULT, "collision"))
    assert panda.moveGripper(150).id == VALUE_ERR
    xarm.servoON()
    assert xarm.moveGripper(150).id == VALUE_ERR


@pytest.mark.parametrize(
    "name, args, comment",
    [
        ("movePTPJointAbs", ((0.0,) * 6,), "movePTPJointAbs needs 7 values (one per joint), got 6"),
        ("movePTPJointRel", ((0.0,) * 8,), "movePTPJointRel needs 7 values (one per joint), got 8"),
        ("movePTPJointAbs", (with_value((0.0,) * 7, 6, NAN),), "J7 is nan degree, not a finite number"),
        ("movePTPJointRel", (with_value((0.0,) * 7, 0, INF),), "J1 is inf degree"),
        ("movePTPCartesianAbs", (CarPosWithElbow(NAN_ENTRY),), "target pose has nan at [0][3]"),
        ("moveLinearCartesianAbs", (CarPosWithElbow(scaled(2.0)),), "target pose is not a proper rotation"),
        ("moveLinearCartesianRel", (CarPosWithElbow(REFLECTION),), "target pose is a reflection"),
        ("movePTPCartesianRel", (CarPosWithElbow(A_FRAME, NAN),), "elbow is nan degree"),
        ("movePTPCartesianAbs", (CarPosWithElbow(A_FRAME, 0, -1),), "structFlag -1 is outside 0..4294967295"),
        ("movePTPCartesianAbs", (CarPosWithElbow(A_FRAME, 0.0, 2**32),), "structFlag 4294967296 is outside"),
    ],
)
def test_motion_arguments_are_checked(panda, name, args, comment):
    panda.servoON()
    result = getattr(panda, name)(*args)
    assert result.id == VALUE_ERR
    assert comment in result.comment


# --- pause, resume, stop ----------------------------------------------------------------


def test_pause_resume_stop(panda):
    assert panda.resume().id == NG
    assert panda.resume().comment == "not paused"
    assert panda.pause().id == OK
    assert panda.is_paused()
    assert panda.pause().id == OK  # a second pause changes nothing
    assert panda.is_paused()
    assert panda.resume().id == OK
    assert not panda.is_paused()
    assert panda.resume().id == NG
    assert panda.stop().id == OK
    assert panda.stop().id == OK
    assert panda.is_idle()


def test_stop_and_servo_off_discard_the_queue_and_end_a_pause(panda):
    for discard in (panda.stop, panda.servoOFF, lambda: panda.raise_alarm(Alarm(1, AlarmType.FAULT, "x"))):
        panda.clearAlarms()
        queue_a_long_motion(panda)
        assert panda.pause().id == OK
        assert not panda.is_idle()
        discard()
        assert panda.is_idle()
        assert not panda.is_paused()
        assert panda.resume().id == NG


# --- manipulator info -------------------------------------------------------------------


def test_manip_info(panda, xarm):
    assert panda.getManipInfo()[1] == ManipInfo("Franka Emika", "Panda", 7, 1, True)
    assert xarm.getManipInfo()[1] == ManipInfo("UFACTORY", "xArm6", 6, 1, False)
    assert panda.getManipInfo()[0].id == OK


# --- time and clocks --------------------------------------------------------------------


def test_advance_moves_time_on(panda):
    panda.advance(0.0015)
    assert panda.now == pytest.approx(0.0015)
    for _ in range(10):
        panda.advance(0.1)
    assert panda.now == pytest.approx(1.0015)
    assert panda.kernel.cycles_done == 1001
    with pytest.raises(ValueError):
        panda.advance(-1.0)
    with pytest.raises(ValueError):
        panda.advance(NAN)


def test_simulated_clock_wait_and_sync(panda):
    clock = SimulatedClock(panda)
    clock.wait(1.25)
    assert clock.now() == 1.25
    assert clock.sync().id == OK  # nothing queued
    assert clock.sync(0.0).id == OK
    panda.pause()
    assert clock.sync().id == OK  # paused but idle: nothing to wait for
    clock.drain()
    assert clock.now() == 1.25


def test_sync_while_paused_with_motion_queued(panda):
    clock = SimulatedClock(panda)
    queue_a_long_motion(panda)
    panda.pause()
    result = clock.sync()
    assert (result.id, result.comment) == (STATUS_ERR, "the arm is paused: resume before sync")
    clock.drain()  # returns at once while paused
    assert clock.now() == 0.0


def test_the_control_point_cannot_change_under_a_paused_motion(panda):
    clock = SimulatedClock(panda)
    queue_a_long_motion(panda)
    clock.wait(0.3)
    assert panda.pause().id == OK
    clock.wait(1.0)  # braked to rest: not moving, the motion held
    assert not panda.is_moving()
    offset = HgMatrix.from_xyz_rpy(0, 0, 105, 0, 0, 0)
    result = panda.setControlPointOffset(offset)
    assert (result.id, result.comment) == (
        STATUS_ERR, "the control point cannot change while a paused motion waits (resume or stop first)")
    assert panda.stop().id == OK
    clock.drain()
    assert panda.setControlPointOffset(offset).id == OK


def test_sync_timeout(panda):
    clock = SimulatedClock(panda)
    queue_a_long_motion(panda)
    result = clock.sync(0.25)
    assert (result.id, result.comment) == (STATUS_ERR, "sync timed out after 0.25 s with motion still queued")
    assert clock.now() == pytest.approx(0.25)
    assert clock.sync(-1.0).id == VALUE_ERR
    assert clock.sync(NAN).id == VALUE_ERR


def test_a_sync_timeout_while_the_arm_brakes_after_a_stop_says_so(panda):
    clock = SimulatedClock(panda)
    queue_a_long_motion(panda)
    clock.wait(0.5)
    panda.stop()  # the queue is discarded; the arm brakes to rest
    assert panda.is_stopping() and panda.is_moving()
    result = clock.sync(0.0)
    assert (result.id, result.comment) == (STATUS_ERR, "sync timed out after 0 s while the arm was still braking")
    assert clock.sync().id == OK


def test_wait_refuses_negative_time(panda):
    with pytest.raises(ValueError):
        SimulatedClock(panda).wait(-0.5)


# --- number formatting in comments ------------------------------------------------------


@pytest.mark.parametrize(
    "value, text",
    [
        (150, "150"), (124.6, "124.6"), (2.0, "2"), (1 / 3, "0.333"), (-0.0001, "0"), (-0.0, "0"),
        (0.1 + 0.2, "0.3"), (NAN, "nan"), (INF, "inf"), (-INF, "-inf"), (-2.5, "-2.5"),
        (2**40, str(2**40)), (1e300, "1e+300"),
    ],
)
def test_fmt(value, text):
    assert fmt(value) == text
