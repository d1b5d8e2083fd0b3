"""The controller's settings and the checks of every command argument.

`Settings` holds the current value of every MCI setting (speeds, acceleration
times, soft limits, offsets). It is immutable: a setter makes a new one, so a
motion can keep the Settings it was planned with (CONTROLLER.md §3).

Each `check_*` function takes the arguments of one command and returns None
when they are acceptable, or the comment of the VALUE_ERR: what the value is
and which values are accepted (CONTROLLER.md §6). Nothing here raises on a
bad value.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from mciscript.mcitypes import CarPosWithElbow, CartesianSpeed, FreeElbow, HgMatrix, LimitValue, is_finite_number
from mciscript.numtext import decimals_apart, format_number
from mciscript.profile import RobotProfile

ROTATION_TOLERANCE = 1e-6  # HgMatrix.rotation_defect() accepted for a proper rotation
ULONG_MAX = 2**32 - 1
SPEED_RATIO_RANGE = (1, 100)
GRIPPER_RATIO_RANGE = (0, 100)


@dataclass(frozen=True)
class Settings:
    """The value of every setting now (units: degree, mm, s, %)."""

    speed_ratio_joint: int
    speed_ratio_cartesian: int
    max_speed_joint: tuple[float, ...]
    max_speed_cartesian: CartesianSpeed
    accel_time_joint: float
    accel_time_cartesian: float
    min_accel_time_joint: float
    min_accel_time_cartesian: float
    soft_limit_cartesian: tuple[LimitValue, LimitValue, LimitValue]
    soft_limit_joint: tuple[LimitValue, ...]
    base_offset: HgMatrix
    control_point_offset: HgMatrix

    @staticmethod
    def from_profile(profile: RobotProfile) -> Settings:
        """The settings before any setter: the profile's defaults, the hardware
        joint limits and velocities, no base offset."""
        d = profile.defaults
        return Settings(
            speed_ratio_joint=d.speed_ratio_joint,
            speed_ratio_cartesian=d.speed_ratio_cartesian,
            max_speed_joint=profile.max_velocities,
            max_speed_cartesian=d.max_speed_cartesian,
            accel_time_joint=d.accel_time_joint,
            accel_time_cartesian=d.accel_time_cartesian,
            min_accel_time_joint=d.min_accel_time_joint,
            min_accel_time_cartesian=d.min_accel_time_cartesian,
            soft_limit_cartesian=d.soft_limit_cartesian,
            soft_limit_joint=profile.hardware_limits,
            base_offset=HgMatrix.identity(),
            control_point_offset=d.control_point_offset,
        )


# --- formatting values for comments ------------------------------------------------


def fmt(value: Any, decimals: int = 3) -> str:
    """A number as the language prints it: up to 3 decimals, trailing zeros
    removed, never -0; ints exactly; 15 significant digits from 1e15 on; nan, inf, -inf."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return format_number(value, decimals)
    return str(value)


def fmt_limit(limit: LimitValue, decimals: int = 3) -> str:
    return f"limit({fmt(limit.lower, decimals)}, {fmt(limit.upper, decimals)})"


def _joint_name(index: int) -> str:
    return f"J{index + 1}"


# --- small building blocks -----------------------------------------------------------


def _finite(what: str, value: Any, unit: str = "") -> str | None:
    if is_finite_number(value):
        return None
    return f"{what} is {fmt(value)}{_unit(unit)}, not a finite number"


def _positive(what: str, value: Any, unit: str) -> str | None:
    problem = _finite(what, value, unit)
    if problem is None and value <= 0:
        problem = f"{what} is {fmt(value, decimals_apart(value, 0.0))}{_unit(unit)}, it must be above 0"
    return problem


def _whole_in(what: str, value: Any, low: int, high: int) -> str | None:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        return f"{what} {fmt(value)} is not a whole number in {low}..{high}"
    if not low <= value <= high:
        return f"{what} {fmt(value)} is outside {low}..{high}"
    return None


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""


def _count(command: str, values: tuple, expected: int, noun: str) -> str | None:
    if len(values) == expected:
        return None
    return f"{command} needs {expected} {noun} (one per joint), got {len(values)}"


def _first(problems: Iterable[str | None]) -> str | None:
    """The first problem found (the checks run lazily, in order), or None."""
    return next((p for p in problems if p), None)


def _limit(what: str, limit: LimitValue, unit: str) -> str | None:
    if not (is_finite_number(limit.lower) and is_finite_number(limit.upper)):
        return f"{what} is {fmt_limit(limit)}: both bounds must be finite numbers"
    if limit.lower >= limit.upper:
        shown = fmt_limit(limit, decimals_apart(limit.lower, limit.upper))
        return f"{what} is {shown} {unit}: lower must be below upper"
    return None


def _determinant(m: HgMatrix) -> float:
    r = m.rotation
    return (
        r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
    )


def _transform(what: str, m: HgMatrix) -> str | None:
    """A finite HgMatrix whose rotation part is a proper rotation."""
    for i, row in enumerate(m.rows):
        for j, v in enumerate(row):
            if not is_finite_number(v):
                return f"{what} has {fmt(v)} at [{i}][{j}], not a finite number"
    defect = m.rotation_defect()
    if defect <= ROTATION_TOLERANCE:
        return None
    det = _determinant(m)
    if det < 0:
        return f"{what} is a reflection (determinant {fmt(det)}), not a rotation"
    return (
        f"{what} is not a proper rotation (determinant {fmt(det, decimals_apart(det, 1.0))}, "
        f"off by {fmt(defect, decimals_apart(defect, 0.0))}):"
        f" the rotation part must be orthonormal with determinant +1, within 1e-6"
    )


# --- one check per setter -----------------------------------------------------------


def check_speed_ratio(ratio: Any) -> str | None:
    """setSpeedJoint, setSpeedCartesian: a whole number 1..100."""
    return _whole_in("speed ratio", ratio, *SPEED_RATIO_RANGE)


def check_max_speed_joint(speeds: tuple, profile: RobotProfile) -> str | None:
    """setMaxSpeedJoint: one value per joint, each > 0 and at most the hardware velocity."""
    hardware = profile.max_velocities
    return _count("setMaxSpeedJoint", speeds, profile.axis_count, "values") or _first(
        _max_speed(i, speed, limit) for i, (speed, limit) in enumerate(zip(speeds, hardware))
    )


def _max_speed(index: int, speed: Any, hardware: float) -> str | None:
    what = f"maximum speed of {_joint_name(index)}"
    problem = _positive(what, speed, "degree/s")
    if problem is None and speed > hardware:
        d = decimals_apart(speed, hardware)
        problem = f"{what} is {fmt(speed, d)} degree/s, above the hardware limit {fmt(hardware, d)}"
    return problem


def check_max_speed_cartesian(speed: CartesianSpeed) -> str | None:
    """setMaxSpeedCartesian: translation > 0 (mm/s) and rotation > 0 (degree/s)."""
    return _positive("maximum translation speed", speed.translation, "mm/s") or _positive(
        "maximum rotation speed", speed.rotation, "degree/s"
    )


def check_min_accel_time(time: Any) -> str | None:
    """setMinAccelTimeJoint, setMinAccelTimeCartesian: > 0 s."""
    return _positive("minimum acceleration time", time, "s")


def check_accel_time(time: Any, minimum: float) -> str | None:
    """setAccelTimeJoint, setAccelTimeCartesian: at least the minimum acceleration time."""
    problem = _positive("acceleration time", time, "s")
    if problem is None and time < minimum:
        d = decimals_apart(time, minimum)
        problem = (
            f"acceleration time is {fmt(time, d)} s, below the minimum acceleration time {fmt(minimum, d)} s"
        )
    return problem


def check_soft_limit_cartesian(limits: tuple[LimitValue, LimitValue, LimitValue]) -> str | None:
    """setSoftLimitCartesian: lower < upper on each axis (mm)."""
    return _first(_limit(f"soft limit of {axis}", limit, "mm") for axis, limit in zip("xyz", limits))


def check_soft_limit_joint(limits: tuple, profile: RobotProfile) -> str | None:
    """setSoftLimitJoint: one limit per joint, lower < upper, inside the hardware range."""
    return _count("setSoftLimitJoint", limits, profile.axis_count, "limits") or _first(
        _joint_limit(i, limit, joint.limit) for i, (limit, joint) in enumerate(zip(limits, profile.joints))
    )


def _joint_limit(index: int, limit: LimitValue, hardware: LimitValue) -> str | None:
    what = f"soft limit of {_joint_name(index)}"
    problem = _limit(what, limit, "degree")
    if problem is None and (limit.lower < hardware.lower or limit.upper > hardware.upper):
        d = max(
            decimals_apart(limit.lower, hardware.lower) if limit.lower < hardware.lower else 3,
            decimals_apart(limit.upper, hardware.upper) if limit.upper > hardware.upper else 3,
        )
        hw_range = f"{fmt(hardware.lower, d)}..{fmt(hardware.upper, d)}"
        problem = f"{what} is {fmt_limit(limit, d)}, outside the hardware range {hw_range}"
    return problem


def check_base_offset(offset: HgMatrix) -> str | None:
    return _transform("base offset", offset)


def check_control_point_offset(offset: HgMatrix) -> str | None:
    return _transform("control-point offset", offset)


# --- checks of the motion commands' arguments (the planner checks the rest) ---------


def check_gripper_ratio(ratio: Any) -> str | None:
    """moveGripper: a whole number 0..100."""
    return _whole_in("gripper ratio", ratio, *GRIPPER_RATIO_RANGE)


def check_joint_target(command: str, joints: tuple, axis_count: int) -> str | None:
    """movePTPJointAbs/Rel: one finite value per joint."""
    return _count(command, joints, axis_count, "values") or _first(
        _finite(_joint_name(i), value, "degree") for i, value in enumerate(joints)
    )


def check_pose(pose: CarPosWithElbow, what: str = "target pose") -> str | None:
    """A CarPosWithElbow (a target, or what `what` names): finite, a proper rotation, elbow
    finite or free, structFlag a ULONG."""
    owner = "" if what == "target pose" else f" of the {what}"
    problem = _transform(what, pose.carPos)
    if problem is None and not isinstance(pose.elbow, FreeElbow):
        problem = _finite(f"elbow{owner}", pose.elbow, "degree")
    if problem is None:
        problem = _whole_in(f"structFlag{owner}", pose.structFlag, 0, ULONG_MAX)
    return problem


def check_home(joints: tuple, soft_limits: tuple[LimitValue, ...]) -> str | None:
    """setHome: one finite value per joint, each inside its joint's soft limit."""
    return check_joint_target("setHome", joints, len(soft_limits)) or _first(
        _inside_soft_limit(i, value, limit) for i, (value, limit) in enumerate(zip(joints, soft_limits))
    )


def _inside_soft_limit(index: int, value: float, limit: LimitValue) -> str | None:
    if limit.lower <= value <= limit.upper:
        return None
    d = max(decimals_apart(value, limit.lower), decimals_apart(value, limit.upper))
    return (f"{_joint_name(index)} at {fmt(value, d)} degree is outside its soft limit "
            f"{fmt(limit.lower, d)}..{fmt(limit.upper, d)}")
