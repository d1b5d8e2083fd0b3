"""The planner: turns a motion command into a checked path and its speed limits.

It knows the arm (kinematics) and the settings a motion was queued with, never
which backend runs. Every refusal is a PlanError whose message is the comment
of the VALUE_ERR the command returns: what is wrong and where along the path
(CONTROLLER.md §3). Nothing is queued when a plan is refused.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from eigenpy import SelfAdjointEigenSolver

from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix, LimitValue
from mciscript.numtext import decimals_apart, format_number
from mciscript.planner.chord import ChordBounds, SampleFacts, manipulability_floor
from mciscript.planner.collision import CollisionModel
from mciscript.planner.kinematics import POSITION_TOLERANCE, ROTATION_TOLERANCE, ArmKinematics, to_se3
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
# A linear path's samples are as far apart as the bounds of planner/chord.py prove the arm within
# these of the path between them (with the joints interpolated linearly, as they are run), and
# never closer than the grid above, on whose points they lie (docs/controller.md).
LINE_TOLERANCE_MM = 0.1
LINE_TOLERANCE_DEGREES = 0.05
INITIAL_STRIDE_MM = 8.0  # the first long step tried; later ones are sized by the bounds
MAX_BACKOFF = 16  # grid steps: where long steps keep failing, they are tried this rarely
# Near a limit the grid's own checks decide (with their messages): a long step is not taken
# when a joint would come within the step's widest turn of its soft limit, or would need more
# than this share of its maximum speed.
SPEED_SHARE = 0.75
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
        self._chord_bounds: dict[tuple, ChordBounds | None] = {}
        self._last_control_point: tuple | None = None

    def chord_bounds(self, tool_length: float, columns) -> ChordBounds | None:
        """The bounds of planner/chord.py for this arm and a control point tool_length (m) from the
        flange (the last few kept); None when the arm is not a chain they hold for."""
        key = (tool_length, tuple(columns))
        found = self._chord_bounds.get(key, False)
        if found is False:
            distances = self.kinematics.axis_distance_bounds
            found = None if distances is None else ChordBounds(distances, tool_length, columns)
            _remember(self._chord_bounds, key, found, 8)
        return found

    def forget_plans(self) -> None:
        """Drop the remembered linear plans and refusals (a benchmark measures planning itself)."""
        self._planned.clear()
        self._refused.clear()

    # ---- feedback ---------------------------------------------------------------------------

    def pose(self, joints, settings) -> CarPosWithElbow:
        return self.kinematics.pose(joints, settings.base_offset, settings.control_point_offset)

    def relative_start(self, joints, settings) -> CarPosWithElbow:
        """The pose a relative move composes its delta with: the control point and the elbow, with
        structFlag 0 (a relative move's structFlag is its own: the start's is not computed)."""
        kin = self.kinematics
        elbow = float(joints[kin.redundant]) if kin.redundant is not None else 0.0
        return CarPosWithElbow(self._control_point(joints, settings), elbow, 0)

    def _control_point(self, joints, settings) -> HgMatrix:
        """kinematics.control_point, the last one kept (a relative move asks twice for its start's)."""
        key = (tuple(joints), settings.base_offset, settings.control_point_offset)
        last = self._last_control_point
        if last is None or last[0] != key:
            last = self._last_control_point = (key, self.kinematics.control_point(joints, *key[1:]))
        return last[1]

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
        the points are walked one by one only when one is outside (for the message; a move that
        starts outside may come in, not leave again, and must end inside). First a bound:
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
        end = tuple(float(v) for v in points[-1])
        if not watch._inside(end):  # from outside, a move may come back in, not stay out (as a Cartesian target)
            self._check_point_in_box(end, box, "the target")

    def _ptp_inside_box(self, path: JointPath, settings) -> bool:
        """True when every point of the move is proven inside the Cartesian box: a piece of the
        move is, when both its ends are inside by half the bound on the control point's travel
        along it (kinematics.travel_bound); a piece that is not is halved, up to BOX_PIECES pieces.
        False: not proven (the samples decide)."""
        kin = self.kinematics
        tool = settings.control_point_offset
        travel = kin.travel_bound(path.start, path.end, tool)
        if travel is None:
            return False
        base, tool_point = to_se3(settings.base_offset), to_se3(tool).translation
        (xl, xu), (yl, yu), (zl, zu) = ((limit.lower, limit.upper) for limit in settings.soft_limit_cartesian)
        start, end = kin._q(path.start), kin._q(path.end)
        ends = {}

        def inside(s: float, half: float) -> bool:
            point = ends.get(s)
            if point is None:
                q = start if s == 0.0 else end if s == 1.0 else start + s * (end - start)
                point = ends[s] = self._control_point_position(q, base, tool_point)
            x, y, z = point
            return xl + half <= x <= xu - half and yl + half <= y <= yu - half and zl + half <= z <= zu - half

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
            plan = self.linear_collision_checked(start, target, settings)
        except PlanError as e:
            _remember(self._refused, key, str(e))
            raise
        _remember(self._planned, key, plan, 16)
        return plan

    def linear_collision_checked(self, start, target: CarPosWithElbow, settings, cartesian=None, where_at=None) -> Plan:
        """_linear's plan through the collision pre-flight. The pre-flight checks the path as it
        runs, which with long steps is up to LINE_TOLERANCE_MM off the grid's; a refusal names
        the grid's first collision, as it always did, when the grid's path has one too."""
        plan = self._linear(start, target, settings, cartesian)
        try:
            return self._collision_checked(plan, settings, where_at)
        except PlanError:
            if plan.path.positions is None:
                raise
            self._collision_checked(self._linear(start, target, settings, cartesian, grid=True), settings, where_at)
            raise

    def _linear(self, start: tuple[float, ...], target: CarPosWithElbow, settings, cartesian=None, grid=False) -> Plan:
        """cartesian: the control point's path from the start to target, a StraightLine when None (a
        circular move gives its arc: mciscript/planner/circular.py); grid: a sample at every grid
        point (no long steps)."""
        kin = self.kinematics
        start_pose = self._control_point(start, settings)
        self._check_point_in_box(target.carPos.translation, settings.soft_limit_cartesian, "the target")
        cartesian = cartesian or StraightLine(start_pose, target.carPos)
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
        try:
            steps = (length / self.profile.planner.linear_step, angle / LINEAR_STEP_DEGREES, abs(elbow1 - elbow0) / LINEAR_STEP_DEGREES)
            n = max(1, math.ceil(max(steps)))
            if n > MAX_LINEAR_SAMPLES:
                raise PlanError(f"the {cartesian.kind} path is too long to check ({format_number(length)} mm, {format_number(angle)} degrees)")
            walk = _LineWalk(self, start, start_pose, target.carPos, cartesian, settings, n, (elbow0, elbow1), grid)
            samples, indices = walk.run()
            path = SampledPath(tuple(samples), None if len(indices) == n + 1 else tuple(k / n for k in indices))
            limits = self._linear_limits(length, angle, samples, settings, f"{cartesian.kind} move")
            if limits is None:  # nothing moves: the arm is there already
                return Plan(path, None, cartesian.kind)
            self._check_joint_speeds(samples, indices, n, limits.velocity, settings, length, angle)
        except PlanError:
            # An unreachable target is said so, not found on the way. (A path that gets there has
            # reached it: the target's own IK, slower than the whole path, runs only on a refusal.)
            self._solve(target, start, settings)
            raise
        return Plan(path, limits, cartesian.kind)

    def _linear_limits(self, length: float, angle: float, samples, settings, what: str = "linear move") -> PathLimits | None:
        velocity = _path_speed(length, angle, settings)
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

    def _check_joint_speeds(self, samples, indices, n: int, path_velocity: float, settings, length: float, angle: float) -> None:
        """ṡ · dq/ds must stay within every joint's speed limit all along the path; the samples
        are at s = indices[i] / n, the joints linear in s between them."""
        limits = settings.max_speed_joint
        for i in range(1, len(samples)):
            steps = indices[i] - indices[i - 1]
            for j, (a, b) in enumerate(zip(samples[i - 1], samples[i])):
                needed = abs(b - a) * n / steps * path_velocity
                if needed > limits[j] * (1 + 1e-9):
                    where = _along(length, angle, indices[i] / n)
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
                d = decimals_apart(float(q), limit.lower if q < limit.lower else limit.upper)
                raise PlanError(f"{where}: J{n} at {format_number(q, d)} is outside its soft limit "
                                f"{format_number(limit.lower, d)}..{format_number(limit.upper, d)}")

    @staticmethod
    def _check_point_in_box(point, box: tuple[LimitValue, LimitValue, LimitValue], where: str) -> None:
        for axis, value, limit in zip("xyz", point, box):
            if not limit.lower - 1e-9 <= value <= limit.upper + 1e-9:
                d = decimals_apart(float(value), limit.lower if value < limit.lower else limit.upper)
                raise PlanError(
                    f"{where}: the control point would be at {axis} = {format_number(value, d)} mm, outside the Cartesian "
                    f"soft limit {format_number(limit.lower, d)}..{format_number(limit.upper, d)}"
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


def _path_speed(length: float, angle: float, settings) -> float:
    """The peak ṡ (1/s) of a linear path of that length (mm) and turn (degrees) at the Cartesian
    speeds in force; inf when the control point stays put (only the elbow moves)."""
    ratio = settings.speed_ratio_cartesian / 100.0
    speed = settings.max_speed_cartesian
    velocity = math.inf
    if length > STILL_MM:
        velocity = speed.translation * ratio / length
    if angle > STILL_DEGREES:
        velocity = min(velocity, speed.rotation * ratio / angle)
    return velocity


class _LineWalk:
    """The IK samples of a linear (or circular) path, on the grid of n steps (s = k / n) that
    linear_step and LINEAR_STEP_DEGREES make. Where the bounds of planner/chord.py prove the
    joints' linear interpolation within LINE_TOLERANCE_MM and LINE_TOLERANCE_DEGREES of the
    path, and away from the limits, the walk takes long steps, several grid steps at once;
    anywhere else it takes the grid's steps, each with the checks and refusals a linear move
    always had (the first refusal along the grid is the one given)."""

    def __init__(self, planner: Planner, start, start_pose: HgMatrix, end: HgMatrix, cartesian, settings, n: int, elbows,
                 grid: bool = False):
        self.planner, self.kin, self.cartesian, self.n = planner, planner.kinematics, cartesian, n
        self.start = tuple(start)
        self.length, self.angle = cartesian.length, cartesian.angle
        self.elbows = elbows
        self.ra = np.array(start_pose.rotation)
        self.turn = pin.log3(self.ra.T @ np.array(end.rotation))
        self.base = to_se3(settings.base_offset)
        tool_length, self.tool_inverse, to_control_point = _tool_facts(settings.control_point_offset)
        self.joint_limits = settings.soft_limit_joint
        self.min_manipulability = planner.profile.planner.min_manipulability
        self.box_failure = self._first_box_failure(start_pose.translation, settings.soft_limit_cartesian)
        self.box = settings.soft_limit_cartesian
        self.speed = _path_speed(self.length, self.angle, settings)
        self.max_speeds = settings.max_speed_joint
        self.bounds = None
        if math.isfinite(self.speed) and not grid:  # (an elbow-only move is paced by its samples)
            self.columns = self.kin._columns_held if self.kin.redundant is not None else self.kin._columns_all
            self.to_control_point = to_control_point
            self.bounds = planner.chord_bounds(tool_length, self.columns)
        if self.bounds is not None:
            # IK's own tolerance at the samples, on the control point (its rotation moves the tool's tip)
            self.sample_position = POSITION_TOLERANCE + ROTATION_TOLERANCE * tool_length
            self.turn_radians = math.radians(self.angle)

    def run(self) -> tuple[list, list]:
        """The samples and their grid indices, from the start (k = 0) to the end (k = n)."""
        samples, grid = [self.start], [0]
        k, previous, facts = 0, self.start, None
        stride = max(1, round(INITIAL_STRIDE_MM * self.n / self.length)) if self.length > STILL_MM else 1
        wait, backoff = 0, 1  # grid steps before a long step is tried again, after one failed
        while k < self.n:
            m = min(self.n, k + stride)
            if self.box_failure is not None:
                m = min(m, max(k + 1, self.box_failure - 1))
            found = None
            if self.bounds is not None and m > k + 1:
                if facts is None:
                    facts = self._facts_at(k, previous)
                if facts is not None:
                    found = self._long_step(k, m, previous, _extrapolate(samples, grid, m), facts)
            if found is None and m > k + 1:
                stride = (m - k) // 2
                if stride == 1:
                    wait, backoff = backoff, min(2 * backoff, MAX_BACKOFF)
                continue
            if found is None:
                joints, facts = self._grid_step(m, previous), None
                wait -= 1
                stride = 2 if wait <= 0 else 1
            else:
                joints, facts, room = found
                stride = max(1, min(2 * (m - k), int((m - k) * room)))
                backoff = 1
            samples.append(joints)
            grid.append(m)
            k, previous = m, joints
        if facts is None and len(samples) > 1:  # (a long step's end is polished as it is solved)
            samples[-1] = self._polished_end(samples[-1])
        return samples, grid

    def _polished_end(self, joints):
        """The end of the path one Newton step closer to its target than IK's tolerance: the pose
        a program reads back at the end is the target to rounding, however the walk got there."""
        _, flange, elbow = self._pose_at(self.n)
        found = self.kin.track_flange_newton(flange, joints, elbow, polish=True)
        return joints if found is None else found[0]

    def _first_box_failure(self, p0, box) -> int | None:
        """The grid index where the Cartesian soft limits refuse the path (BoxWatch), None if
        nowhere. A straight line whose ends are both inside the box is inside all along."""
        inside = lambda p: all(limit.lower <= v <= limit.upper for v, limit in zip(p, box))  # noqa: E731
        if isinstance(self.cartesian, StraightLine) and inside(p0) and inside(self.cartesian.end.translation):
            return None
        watch = BoxWatch(self.planner, box, p0)
        for k in range(1, self.n + 1):
            point = self.cartesian.position_at(k / self.n)
            if watch._inside(point):
                watch.inside = True
            elif watch.inside:
                return k
        return None

    def _pose_at(self, k: int):
        """The path's point at grid index k (mm), the flange pose that puts the control point
        there (Pinocchio's units) and the redundant joint's angle (None: not redundant)."""
        s = k / self.n
        xyz = self.cartesian.position_at(s)
        # The line's poses as _interpolate gives them, built straight into the flange pose tracked
        # (the same numbers as through HgMatrix and to_se3).
        rotation = self.ra @ pin.exp3(s * self.turn) if self.angle else self.ra  # (exp3(0) is exactly I)
        flange = self.base.actInv(pin.SE3(rotation, np.array(xyz) / 1000.0)) * self.tool_inverse
        elbow0, elbow1 = self.elbows
        return xyz, flange, None if self.kin.redundant is None else elbow0 + (elbow1 - elbow0) * s

    def _where(self, k: int) -> str:
        return _along(self.length, self.angle, k / self.n)

    def _grid_step(self, k: int, previous):
        """The sample at grid index k, tracked from the one before it, with every check of a
        linear path's sample; a PlanError naming where when one fails."""
        xyz, flange, elbow = self._pose_at(k)
        kin, cartesian = self.kin, self.cartesian
        joints = kin.track_flange(flange, previous, elbow)
        if joints is None:
            raise PlanError(f"the {cartesian.noun} leaves the arm's reach {self._where(k)}")
        for q, limit in zip(joints, self.joint_limits):
            if not limit.lower - 1e-9 <= q <= limit.upper + 1e-9:
                self.planner._check_joint_limits(joints, self.joint_limits, self._where(k))
        if k == self.box_failure:
            self.planner._check_point_in_box(xyz, self.box, self._where(k))
        if kin.manipulability(joints) < self.min_manipulability:
            raise PlanError(f"the {cartesian.noun} passes through a singularity {self._where(k)}")
        jump = max(abs(a - b) for a, b in zip(joints, previous))
        if jump > MAX_JOINT_JUMP:
            raise PlanError(f"the arm would have to change its configuration {self._where(k)} "
                            f"(a joint jumps {format_number(jump)} degrees)")
        return joints

    def _jacobian_facts(self, jacobian: np.ndarray) -> SampleFacts:
        """What the bounds need of a sample's flange Jacobian (LOCAL)."""
        held = jacobian.take(self.columns, axis=1)  # (take: a quarter of fancy indexing's time)
        # (the eigenvalues of J Jᵀ are the squared singular values; this is 2x faster than an SVD)
        values = [math.sqrt(max(v, 0.0)) for v in SelfAdjointEigenSolver(held.dot(held.T)).eigenvalues().tolist()]
        x, y, z = jacobian[:3].tolist()
        distances = [math.sqrt(a * a + b * b + c * c) for a, b, c in zip(x, y, z)]
        columns = self.to_control_point.dot(jacobian)
        return SampleFacts(values, distances, columns[:3], columns[3:], columns.T)

    def _facts_at(self, k: int, joints):
        _, flange, elbow = self._pose_at(k)
        found = self.kin.track_flange_newton(flange, joints, elbow)  # (already there: its Jacobian)
        return self._jacobian_facts(found[1]) if found is not None else None

    def _long_step(self, k: int, m: int, previous, guess, facts):
        """The sample at grid index m, solved from k's, when the bounds prove the joints'
        interpolation between them on the path and clear of every limit: (joints, the facts of
        their Jacobian, how much longer a step the bounds would have allowed); None when not (the
        walk takes a shorter step)."""
        _, flange, elbow = self._pose_at(m)
        steps = m - k
        found = self.kin.track_flange_newton(flange, guess, elbow, polish=m == self.n)
        if found is None:
            return None
        joints, jacobian = found
        turns = [b - a for a, b in zip(previous, joints)]
        widest = max(map(abs, turns))
        if widest > MAX_JOINT_JUMP:
            return None
        pace = self.n / steps * self.speed
        for q, t, limit, vmax in zip(joints, turns, self.joint_limits, self.max_speeds):
            if not limit.lower + widest <= q <= limit.upper - widest:
                return None  # near a soft limit: the grid decides
            if abs(t) * pace > SPEED_SHARE * vmax:
                return None  # near a speed limit: the grid decides, with its message
        dq = [math.radians(t) for t in turns]
        new_facts = self._jacobian_facts(jacobian)
        bounds = self.bounds
        position, orientation = bounds.deviation(dq, self.turn_radians * steps / self.n, facts, new_facts)
        position = (position + self.sample_position) * 1000.0 + self.cartesian.chord_error(steps / self.n)
        orientation = math.degrees(orientation + ROTATION_TOLERANCE)
        if position > LINE_TOLERANCE_MM or orientation > LINE_TOLERANCE_DEGREES:
            return None
        drift = bounds.jacobian_drift(dq)
        floors = (manipulability_floor(f.singular_values, drift) for f in (facts, new_facts))
        if min(floors) < self.min_manipulability:
            return None
        room = 0.95 * math.sqrt(min(LINE_TOLERANCE_MM / position, LINE_TOLERANCE_DEGREES / orientation))
        return joints, new_facts, room


@functools.lru_cache(maxsize=16)
def _tool_facts(control_point_offset: HgMatrix) -> tuple[float, pin.SE3, np.ndarray]:
    """For a control point offset: its distance from the flange (m), the inverse of its SE3, and
    [[I, -[t]×], [0, I]], which takes a flange Jacobian's column (LOCAL) to the control point's
    (t in the flange's frame, m): its linear part v + ω × t, its axis ω. (Kept: every linear move
    asks for them.)"""
    tool = to_se3(control_point_offset)
    to_control_point = np.eye(6)
    to_control_point[:3, 3:] = -pin.skew(tool.translation)
    to_control_point.flags.writeable = False
    return float(np.linalg.norm(tool.translation)), tool.inverse(), to_control_point


def _extrapolate(samples, grid, m: int) -> tuple[float, ...]:
    """A guess of the joints at grid index m: on the line through the last two samples (the
    start itself at first). (Through the last three was tried: Newton took as many steps.)"""
    if len(samples) == 1:
        return samples[-1]
    (k0, k1), (q0, q1) = grid[-2:], samples[-2:]
    beyond = (m - k1) / (k1 - k0)
    return tuple(b + (b - a) * beyond for a, b in zip(q0, q1))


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

    @functools.cached_property  # (asked for by the planner and the walk)
    def length(self) -> float:
        """mm"""
        return math.dist(self.start.translation, self.end.translation)

    @functools.cached_property
    def angle(self) -> float:
        """degrees the orientation turns"""
        return _rotation_angle(self.start, self.end)

    def position_at(self, s: float) -> tuple[float, float, float]:
        return tuple(p + (q - p) * s for p, q in zip(self.start.translation, self.end.translation))

    @staticmethod
    def chord_error(ds: float) -> float:
        """mm: how far the path strays from the chord between two of its points ds apart (a
        straight line: nowhere)."""
        return 0.0

    def at(self, s: float) -> HgMatrix:
        return _interpolate(self.start, self.end, s)


def _interpolate(a: HgMatrix, b: HgMatrix, s: float) -> HgMatrix:
    """Position on the straight line and orientation by slerp, at s in [0, 1]."""
    ra, rb = np.array(a.rotation), np.array(b.rotation)
    rotation = ra @ pin.exp3(s * pin.log3(ra.T @ rb))
    xyz = tuple(p + (q - p) * s for p, q in zip(a.translation, b.translation))
    return HgMatrix.from_parts(tuple(tuple(float(v) for v in row) for row in rotation), xyz)
