"""The planner: turns a motion command into a checked path and its speed limits.

It knows the arm (kinematics) and the settings a motion was queued with, never
which backend runs. Every refusal is a PlanError whose message is the comment
of the VALUE_ERR the command returns: what is wrong and where along the path
(CONTROLLER.md §3). Nothing is queued when a plan is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix, LimitValue
from mciscript.numtext import format_number
from mciscript.planner.collision import CollisionModel
from mciscript.planner.kinematics import ArmKinematics, to_se3
from mciscript.planner.paths import JointPath, SampledPath
from mciscript.planner.timing import PathLimits, TimingLaw
from mciscript.profile import RobotProfile

# How finely a PTP move's control-point path is sampled for the Cartesian soft limits.
PTP_SAMPLES = 40
# Before sampling, a PTP move is proven inside the box on at most this many pieces (a power of 2).
BOX_PIECES = 8
# Along a linear path: IK every `linear_step` mm (profile) and at most every this many degrees.
LINEAR_STEP_DEGREES = 1.0
MAX_LINEAR_SAMPLES = 5000
# Between two neighbouring samples of a linear path no joint may turn more than this:
# a larger jump is a change of configuration (a branch flip), not a straight line.
MAX_JOINT_JUMP = 5.0  # degrees
# Below these a linear path's control point counts as still (only the elbow moves).
STILL_MM = 1e-3
STILL_DEGREES = 1e-3


class PlanError(Exception):
    """A motion that cannot be planned; the message is the VALUE_ERR comment."""


# A motion longer than this is refused: its settings (a tiny speed, a huge acceleration time) are a mistake.
MAX_MOTION_TIME = 600.0  # s


def timed(velocity: float, accel_time: float, what: str) -> PathLimits:
    """The path limits of a motion, checked by planning its timing law now: settings that are
    accepted one by one but cannot time a motion together are refused here, not when it starts."""
    try:
        limits = PathLimits.from_speed(velocity, accel_time)
        duration = TimingLaw.to_position((0.0, 0.0, 0.0), 1.0, limits).duration
    except Exception:  # Ruckig raises its own RuckigError; overflow and zero division come from the limits
        duration = math.inf
    if not math.isfinite(duration) or duration > MAX_MOTION_TIME:
        raise PlanError(f"the {what} cannot be timed with the speed and acceleration settings in force "
                        f"(it would take more than {MAX_MOTION_TIME:.0f} s, or its acceleration is out of range)")
    return limits


@dataclass(frozen=True)
class Plan:
    path: JointPath | SampledPath
    limits: PathLimits | None  # None: the arm is already there
    kind: str  # "ptp", "linear" or "circular"

    @property
    def target(self) -> tuple[float, ...]:
        return self.path.end


class Planner:
    def __init__(self, profile: RobotProfile, fixed_boxes=()):
        """fixed_boxes: the scene's obstacles (name, size and position in mm, yaw in degrees), which
        the collision pre-flight keeps the arm clear of, with the floor and the arm itself."""
        self.profile = profile
        self.kinematics = ArmKinematics(profile)
        self.collisions = CollisionModel(profile, fixed_boxes, profile.planner.collision_margin)
        self._refused: dict[tuple, str] = {}  # recent linear moves refused, by (start, target, settings)
        self._planned: dict[tuple, Plan] = {}  # recent linear plans (immutable), by the same key

    def forget_plans(self) -> None:
        """Drop the remembered linear plans and refusals (a benchmark measures planning itself)."""
        self._planned.clear()
        self._refused.clear()

    # ---- feedback ---------------------------------------------------------------------------

    def pose(self, joints, settings) -> CarPosWithElbow:
        return self.kinematics.pose(joints, settings.base_offset, settings.control_point_offset)

    # ---- PTP ------------------------------------------------------------------------------------

    def ptp_joint(self, start: tuple[float, ...], target: tuple[float, ...], settings) -> Plan:
        self._check_joint_limits(target, settings.soft_limit_joint, "the target")
        path = JointPath(start, target)
        ratio = settings.speed_ratio_joint / 100.0
        velocity = math.inf
        for delta, vmax in zip((b - a for a, b in zip(start, target)), settings.max_speed_joint):
            if abs(delta) > 1e-9:
                velocity = min(velocity, vmax * ratio / abs(delta))
        if not math.isfinite(velocity):
            return Plan(path, None, "ptp")
        self._check_ptp_box(path, settings)
        return self._collision_checked(Plan(path, timed(velocity, settings.accel_time_joint, "move"), "ptp"), settings)

    def check_struct_flag(self, flag: int) -> None:
        """A structFlag may use only the bits the profile defines."""
        defined = {b.bit for b in self.kinematics.struct_bits}
        unknown = [bit for bit in range(32) if flag >> bit & 1 and bit not in defined]
        if not unknown:
            return
        if not defined:
            raise PlanError(f"the {self.profile.name} profile defines no structFlag bits: give flag 0 (the arm's own branch)")
        bits = ", ".join(f"{b.bit} {b.name}" for b in self.kinematics.struct_bits)
        raise PlanError(f"structFlag bit {unknown[0]} is not defined for the {self.profile.name} profile (its bits: {bits})")

    def ptp_cartesian(self, start: tuple[float, ...], target: CarPosWithElbow, settings) -> Plan:
        self.check_struct_flag(target.structFlag)
        self._check_point_in_box(target.carPos.translation, settings.soft_limit_cartesian, "the target")
        joints = self._solve(target, start, settings)
        return self.ptp_joint(start, joints, settings)

    def _solve(self, target: CarPosWithElbow, start, settings) -> tuple[float, ...]:
        result = self.kinematics.solve(target, start, settings.base_offset, settings.control_point_offset)
        if result.joints is None:
            if result.reason:
                raise PlanError(f"the target cannot be reached: {result.reason}")
            raise PlanError(
                f"the target is out of reach: the best IK attempt stayed {format_number(result.position_error)} mm "
                f"and {format_number(result.rotation_error)} degrees from it"
            )
        return result.joints

    def _check_ptp_box(self, path: JointPath, settings) -> None:
        """The Cartesian soft limits at PTP_SAMPLES points of the move, checked in one batch;
        the points are walked one by one only when one is outside (for the message). First a bound:
        no point of the move is farther than half the control point's travel bound from the start
        (first half) or the end (second half), so when both ends are that far inside the box, so
        is every point, and the samples would all pass."""
        box = settings.soft_limit_cartesian
        if self._ptp_inside_box(path, settings):
            return
        s = np.arange(PTP_SAMPLES + 1) / PTP_SAMPLES
        start, end = np.array(path.start), np.array(path.end)
        points = self.kinematics.control_point_positions(start + np.outer(s, end - start), settings.base_offset,
                                                         settings.control_point_offset)
        lower = np.array([limit.lower for limit in box]) - 1e-9
        upper = np.array([limit.upper for limit in box]) + 1e-9
        if bool(((points >= lower) & (points <= upper)).all()):
            return
        watch = BoxWatch(self, box, tuple(points[0]))
        for i in range(1, PTP_SAMPLES + 1):
            watch.check(tuple(float(v) for v in points[i]), f"{format_number(100 * s[i])} % along the move")

    def _ptp_inside_box(self, path: JointPath, settings) -> bool:
        """True when every point of the move is proven inside the Cartesian box: a piece of the
        move is, when both its ends are inside by half the bound on the control point's travel
        along it (kinematics.travel_bound); a piece that is not is halved, up to BOX_PIECES pieces.
        False: not proven (the samples decide)."""
        kin, box = self.kinematics, settings.soft_limit_cartesian
        tool = settings.control_point_offset
        travel = kin.travel_bound(path.start, path.end, tool)
        if travel is None:
            return False
        base, tool_point = to_se3(settings.base_offset), to_se3(tool).translation
        q = np.zeros((2, kin.model.nq))
        q[:, kin.index] = np.radians((path.start, path.end))
        start, turn = q[0], q[1] - q[0]
        ends = {}

        def inside(s: float, half: float) -> bool:
            point = ends.get(s)
            if point is None:
                point = ends[s] = self._control_point_position(start + s * turn, base, tool_point)
            return all(limit.lower + half <= v <= limit.upper - half for v, limit in zip(point, box))

        pieces = [(0.0, 1.0)]
        while pieces:
            a, b = pieces.pop()
            half = travel * (b - a) / 2.0 + 1e-6
            if inside(a, half) and inside(b, half):
                continue
            if b - a <= 1.0 / BOX_PIECES + 1e-12:
                return False
            pieces += [(a, (a + b) / 2.0), ((a + b) / 2.0, b)]
        return True

    def _control_point_position(self, q: np.ndarray, base: pin.SE3, tool_point: np.ndarray) -> list[float]:
        """Where the control point is (mm, robot frame) at Pinocchio's configuration q: control_point's
        position, from the flange frame alone (no other frame, no HgMatrix; the same up to
        rounding)."""
        kin = self.kinematics
        pin.forwardKinematics(kin.model, kin.data, q)
        flange = pin.updateFramePlacement(kin.model, kin.data, kin.flange)
        return [v * 1000.0 for v in base.act(flange.act(tool_point)).tolist()]

    # ---- linear ---------------------------------------------------------------------------------

    def linear(self, start: tuple[float, ...], target: CarPosWithElbow, settings) -> Plan:
        """A straight line to target, checked all along; a refusal and a plan are remembered (a
        plan depends only on the start, the target, the settings and the planner's scene), so that
        a loop of tries of the same move (queued and stopped, or refused) is answered at once."""
        key = (tuple(start), target, settings)
        refused = self._refused.get(key)
        if refused is not None:
            raise PlanError(refused)
        planned = self._planned.get(key)
        if planned is not None:
            return planned
        try:
            plan = self._collision_checked(self._linear(start, target, settings), settings)
        except PlanError as e:
            _remember(self._refused, key, str(e))
            raise
        _remember(self._planned, key, plan, 16)
        return plan

    def _linear(self, start: tuple[float, ...], target: CarPosWithElbow, settings, cartesian=None) -> Plan:
        """cartesian: the control point's path from the start to target, a StraightLine when None (a
        circular move gives its arc: mciscript/planner/circular.py)."""
        kin = self.kinematics
        base, tool = settings.base_offset, settings.control_point_offset
        start_pose = kin.control_point(start, base, tool)
        self._check_point_in_box(target.carPos.translation, settings.soft_limit_cartesian, "the target")
        cartesian = cartesian or StraightLine(start_pose, target.carPos)
        p0 = start_pose.translation
        length, angle = cartesian.length, cartesian.angle
        self.check_struct_flag(target.structFlag)
        # A linear move keeps the branch; label bits (a joint's sign, say) come out as the line
        # takes them.
        if kin.struct_bits and target.structFlag and (target.structFlag ^ kin.struct_flag(start)) & ~kin.label_mask:
            raise PlanError(
                f"a {cartesian.kind} move cannot change the arm's configuration: it starts with structFlag="
                f"{kin.struct_flag(start)}, the target asks for {target.structFlag}"
            )
        redundant = kin.redundant
        elbow0 = start[redundant] if redundant is not None else 0.0
        elbow1 = elbow0 if (redundant is None or target.elbow is FREE) else float(target.elbow)
        self._solve(target, start, settings)  # an unreachable target is said so, not found on the way
        steps = (length / self.profile.planner.linear_step, angle / LINEAR_STEP_DEGREES, abs(elbow1 - elbow0) / LINEAR_STEP_DEGREES)
        n = max(1, math.ceil(max(steps)))
        if n > MAX_LINEAR_SAMPLES:
            raise PlanError(f"the {cartesian.kind} path is too long to check ({format_number(length)} mm, {format_number(angle)} degrees)")
        samples = [tuple(start)]
        previous = tuple(start)
        box = BoxWatch(self, settings.soft_limit_cartesian, p0)
        # The line's poses as _interpolate gives them, built once per sample straight into the
        # flange pose tracked (the same numbers as through HgMatrix and to_se3).
        ra = np.array(start_pose.rotation)
        turn = pin.log3(ra.T @ np.array(target.carPos.rotation))
        base_se3, tool_inverse = to_se3(base), to_se3(tool).inverse()
        joint_limits, min_manipulability = settings.soft_limit_joint, self.profile.planner.min_manipulability
        for i in range(1, n + 1):
            s = i / n
            xyz = cartesian.position_at(s)
            rotation = np.array([[float(v) for v in row] for row in ra @ pin.exp3(s * turn)])
            flange = base_se3.actInv(pin.SE3(rotation, np.array(xyz) / 1000.0)) * tool_inverse
            joints = kin.track_flange(flange, previous, None if redundant is None else elbow0 + (elbow1 - elbow0) * s)
            if joints is None:
                raise PlanError(f"the {cartesian.noun} leaves the arm's reach {_along(length, angle, s)}")
            for q, limit in zip(joints, joint_limits):
                if not limit.lower - 1e-9 <= q <= limit.upper + 1e-9:
                    self._check_joint_limits(joints, joint_limits, _along(length, angle, s))
            box.check(xyz, s, length, angle)
            if kin.manipulability(joints) < min_manipulability:
                raise PlanError(f"the {cartesian.noun} passes through a singularity {_along(length, angle, s)}")
            jump = max(abs(a - b) for a, b in zip(joints, previous))
            if jump > MAX_JOINT_JUMP:
                raise PlanError(f"the arm would have to change its configuration {_along(length, angle, s)} "
                                f"(a joint jumps {format_number(jump)} degrees)")
            samples.append(joints)
            previous = joints
        path = SampledPath(tuple(samples))
        limits = self._linear_limits(length, angle, samples, settings, f"{cartesian.kind} move")
        if limits is None:  # nothing moves: the arm is there already
            return Plan(path, None, cartesian.kind)
        self._check_joint_speeds(samples, limits.velocity, settings, length, angle)
        return Plan(path, limits, cartesian.kind)

    def _linear_limits(self, length: float, angle: float, samples, settings, what: str = "linear move") -> PathLimits | None:
        ratio = settings.speed_ratio_cartesian / 100.0
        speed = settings.max_speed_cartesian
        velocity = math.inf
        if length > STILL_MM:
            velocity = speed.translation * ratio / length
        if angle > STILL_DEGREES:
            velocity = min(velocity, speed.rotation * ratio / angle)
        if not math.isfinite(velocity):
            # The control point stays put and only the elbow moves: pace the joints as a PTP move would.
            n = len(samples) - 1
            joint_ratio = settings.speed_ratio_joint / 100.0
            for i in range(1, len(samples)):
                for a, b, vmax in zip(samples[i - 1], samples[i], settings.max_speed_joint):
                    if abs(b - a) > 1e-12:
                        velocity = min(velocity, vmax * joint_ratio / (abs(b - a) * n))
            return timed(velocity, settings.accel_time_joint, what) if math.isfinite(velocity) else None
        return timed(velocity, settings.accel_time_cartesian, what)

    def _check_joint_speeds(self, samples, path_velocity: float, settings, length: float, angle: float) -> None:
        """ṡ · dq/ds must stay within every joint's speed limit all along the path."""
        n = len(samples) - 1
        limits = settings.max_speed_joint
        for i in range(1, len(samples)):
            for j, (a, b) in enumerate(zip(samples[i - 1], samples[i])):
                needed = abs(b - a) * n * path_velocity
                if needed > limits[j] * (1 + 1e-9):
                    where = _along(length, angle, i / n)
                    raise PlanError(
                        f"J{j + 1} would need {format_number(needed)} degree/s {where}, above its maximum speed "
                        f"{format_number(limits[j])} (lower the Cartesian speed)"
                    )

    # ---- checks ------------------------------------------------------------------------------------

    def _collision_checked(self, plan: Plan, settings, where_at=None) -> Plan:
        """The collision pre-flight (planner/collision.py): the plan, or a PlanError naming the links
        and where along the path (mm or degrees of a linear move, % of a PTP move; where_at(s)
        says it for another path)."""
        if plan.limits is None:  # nothing moves
            return plan
        path = plan.path
        try:
            hit = self.collisions.check_path(path)
        except OverflowError:
            raise PlanError("the path is too long to check for collisions") from None
        if hit is None:
            return plan
        if where_at is not None:
            where = where_at(hit.s)
        elif plan.kind == "linear":
            start, end = (self.kinematics.control_point(q, settings.base_offset, settings.control_point_offset) for q in (path.start, path.end))
            where = _along(math.dist(start.translation, end.translation), _rotation_angle(start, end), hit.s)
        else:
            where = f"{format_number(100 * hit.s)} % along the move"
        if hit.distance <= 0.0:
            raise PlanError(f"{where}: {hit.first} would collide with {hit.second}")
        raise PlanError(f"{where}: {hit.first} would come {format_number(hit.distance)} mm from {hit.second}, "
                        f"inside the collision margin of {format_number(hit.margin)} mm")

    @staticmethod
    def _check_joint_limits(joints, limits: tuple[LimitValue, ...], where: str) -> None:
        for n, (q, limit) in enumerate(zip(joints, limits), start=1):
            if not limit.lower - 1e-9 <= q <= limit.upper + 1e-9:
                raise PlanError(
                    f"{where}: J{n} at {format_number(q)} is outside its soft limit {format_number(limit.lower)}..{format_number(limit.upper)}"
                )

    @staticmethod
    def _check_point_in_box(point, box: tuple[LimitValue, LimitValue, LimitValue], where: str) -> None:
        for axis, value, limit in zip("xyz", point, box):
            if not limit.lower - 1e-9 <= value <= limit.upper + 1e-9:
                raise PlanError(
                    f"{where}: the control point would be at {axis} = {format_number(value)} mm, outside the Cartesian "
                    f"soft limit {format_number(limit.lower)}..{format_number(limit.upper)}"
                )


class BoxWatch:
    """The Cartesian soft limits along a path. A path that starts outside the box (the box
    was set around an arm outside it) may come in, to get the arm back, but not leave again."""

    def __init__(self, planner: Planner, box, start_point):
        self.planner, self.box = planner, box
        self.inside = self._inside(start_point)

    def _inside(self, point) -> bool:
        return all(limit.lower - 1e-9 <= v <= limit.upper + 1e-9 for v, limit in zip(point, self.box))

    def check(self, point, where, length: float = 0.0, angle: float = 0.0) -> None:
        """where: a text, or s along a linear path of that length and angle (the text made only
        for a message)."""
        if self._inside(point):
            self.inside = True
        elif self.inside:
            self.planner._check_point_in_box(point, self.box, where if isinstance(where, str) else _along(length, angle, where))


def _remember(memo: dict, key, value, size: int = 64) -> None:
    """Keep value under key, the oldest entry dropped beyond size."""
    if len(memo) >= size:
        memo.pop(next(iter(memo)))
    memo[key] = value


def _along(length: float, angle: float, s: float) -> str:
    """Where a point of a linear path is, for a message: mm along it, or degrees into a turn in place."""
    if length > 1e-9:
        return f"{format_number(length * s)} mm along the path"
    if angle > 1e-9:
        return f"{format_number(angle * s)} degrees into the turn"
    return f"{format_number(100 * s)} % of the way"


def _rotation_angle(a: HgMatrix, b: HgMatrix) -> float:
    """The angle in degrees of the rotation from a's orientation to b's."""
    ra, rb = a.rotation, b.rotation
    trace = sum(ra[k][i] * rb[k][i] for i in range(3) for k in range(3))
    return math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1.0) / 2.0))))


@dataclass(frozen=True)
class StraightLine:
    """The control point's path of a linear move; an arc (circular.py) has the same members."""

    start: HgMatrix
    end: HgMatrix
    kind = "linear"  # for messages: "the linear path", "a linear move"
    noun = "straight line"

    @property
    def length(self) -> float:
        """mm"""
        return math.dist(self.start.translation, self.end.translation)

    @property
    def angle(self) -> float:
        """degrees the orientation turns"""
        return _rotation_angle(self.start, self.end)

    def position_at(self, s: float) -> tuple[float, float, float]:
        return tuple(p + (q - p) * s for p, q in zip(self.start.translation, self.end.translation))

    def at(self, s: float) -> HgMatrix:
        return _interpolate(self.start, self.end, s)


def _interpolate(a: HgMatrix, b: HgMatrix, s: float) -> HgMatrix:
    """Position on the straight line and orientation by slerp, at s in [0, 1]."""
    ra, rb = np.array(a.rotation), np.array(b.rotation)
    rotation = ra @ pin.exp3(s * pin.log3(ra.T @ rb))
    xyz = tuple(p + (q - p) * s for p, q in zip(a.translation, b.translation))
    return HgMatrix.from_parts(tuple(tuple(float(v) for v in row) for row in rotation), xyz)
