"""Kinematics of one arm on Pinocchio: forward kinematics, IK, elbow and structFlag.

The model is the profile's URDF, read from an installed package, reduced to
the arm joints (the gripper joints are locked). Everything outside this module
speaks the MCI's units: degrees and millimetres; Pinocchio's radians and
metres stay in here.

The control point in the robot frame is  base offset · FK(flange) · control-point offset.
IK for a CarPosWithElbow holds the profile's redundant joint at `elbow` (or at
its start value for `free`) and solves the other joints by damped least
squares, from the start configuration first and then from deterministic
seeds, keeping joint limits. structFlag bits are defined by the profile
(CONTROLLER.md §4).
"""

from __future__ import annotations

import functools
import importlib.resources
import math
import operator
import os
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from eigenpy import LLT  # Pinocchio's own linear algebra: 4x faster than numpy's solve on 6x6

from mciscript.errors import BackendError
from mciscript.mcitypes import FREE, CarPosWithElbow, HgMatrix
from mciscript.numtext import format_number
from mciscript.planner.analytic_ik import ClosedFormIk, LayoutError
from mciscript.planner.batch_fk import chain_fk
from mciscript.profile import IK_BRANCHES as BRANCHES
from mciscript.profile import RobotProfile, StructFlagBit, urdf_file
from mciscript.quiet import quiet

# IK accuracy (CONTROLLER.md: 0.01 mm and 0.01 degree; we solve ten times tighter).
POSITION_TOLERANCE = 1e-6  # m
ROTATION_TOLERANCE = 1e-5  # rad
START_ITERATIONS = 15  # from the start configuration
SEED_ITERATIONS = 40  # from each stored seed
SEED_TRIES = 100  # stored seeds tried, nearest the target first
EXACT_SEED_TRIES = 12  # of them, for the closed form, when only label bits are missing (preferred, not required)
SEED_TABLE_SIZE = 512
FIRST_SEEDS = 8  # seeds put in order by a partial sort, before the whole table is sorted
ELBOW_BAND = 10.0  # degrees: one seed table per band of the held redundant joint
ROTATION_WEIGHT = 0.15  # metres per radian, for "nearest the target"
LABEL_SEED_TRIES = 24  # the numerical IK's search for a given flag's labels (_search_exact): stored seeds
LABEL_RUNS = 60  # at most, Levenberg-Marquardt runs of that search (from the seeds and near their solutions)
FOLD_HOP = math.radians(3.0)  # rad: how far a seed is set across a fold from a solution with other labels
LABEL_PENALTY = 10.0  # metres, more than any seed's distance: those with the flag's labels come first
MAX_STEP = 0.5  # rad: a longer step is shortened
FAILURES_REMEMBERED = 64
STALL_WINDOW = 6  # iterations
STALL_RATIO = 0.25  # the squared error must shrink at least this much per window
INITIAL_DAMPING = 1e-3  # Levenberg-Marquardt damping, divided by DAMPING_DOWN after each good step
DAMPING_DOWN = 3.0
NEWTON_ITERATIONS = 3  # track_flange_newton: steps from a predicted solution before giving up
NEWTON_DAMPING = 1e-12  # only keeps the solve defined on an exactly singular Jacobian
# A whole-turn bit is set past half a turn from the start value, and a little more: exactly half
# a turn away (a wrist flipped from the start) both turns are equally far, and the numerical
# IK's last digits (its tolerances allow some 1e-3 degree) must not decide which the bit names.
EDGE_MARGIN = 0.01  # degrees
HALF_TURN = 180.0 + EDGE_MARGIN  # degrees
# Every bit that looks at one joint keeps that margin at its edges (a half_turn bit at both, a
# turn bit at 0, a joint bit at `below`): a joint at the edge (the ready pose's J1 at 0, a pose
# taught there) has it clear whichever side of the edge the IK's last digits put it.


def urdf_path(profile: RobotProfile) -> str:
    """The URDF file inside its installed package (never a download)."""
    path = urdf_file(profile)
    if path is None:
        raise ModelError(f"{profile.source}: the package '{profile.urdf.package}' that holds the URDF is not installed")
    if not os.path.isfile(path):
        raise ModelError(f"{profile.source}: no URDF '{profile.urdf.path}' in the package '{profile.urdf.package}'")
    return path


class ModelError(BackendError):
    """The robot model could not be loaded; the message is for the user (exit code 4)."""


_SE3_CACHE: dict[HgMatrix, pin.SE3] = {}


def to_se3(m: HgMatrix) -> pin.SE3:
    """The SE3 of a matrix (the offsets recur on every call: the last few are kept)."""
    found = _SE3_CACHE.get(m)
    if found is None:
        found = _make_se3(m)
        if len(_SE3_CACHE) >= 16:
            _SE3_CACHE.pop(next(iter(_SE3_CACHE)))
        _SE3_CACHE[m] = found
    return found.copy()


@functools.lru_cache(maxsize=16)
def _offset_length(offset: HgMatrix) -> float:
    """How far an offset (a tool's) moves a point from the frame's origin (m)."""
    return math.hypot(*offset.translation) / 1000.0


def _make_se3(m: HgMatrix) -> pin.SE3:
    r0, r1, r2 = m.rows
    placement = pin.SE3.Identity()  # (set by attribute: a third of SE3(rotation, translation)'s time)
    placement.rotation = np.array((r0[:3], r1[:3], r2[:3]))
    placement.translation = np.array((r0[3], r1[3], r2[3])) / 1000.0
    return placement


def to_hgmatrix(placement: pin.SE3) -> HgMatrix:
    r = placement.rotation
    t = placement.translation * 1000.0
    return HgMatrix(tuple(tuple(float(v) for v in (*r[i], t[i])) for i in range(3)))  # type: ignore[arg-type]


@dataclass(frozen=True)
class IkResult:
    joints: tuple[float, ...] | None  # degrees; None when no solution was found
    position_error: float  # mm, of the best attempt
    rotation_error: float  # degrees, of the best attempt
    reason: str = ""  # why the best attempt is not a solution


class ArmKinematics:
    """FK and IK of one arm; a separate instance per controller (Pinocchio data is not shared)."""

    def __init__(self, profile: RobotProfile):
        self.profile = profile
        path = urdf_path(profile)
        try:
            with quiet(2):  # urdfdom prints its own parse errors on fd 2; ours says it better
                full = pin.buildModelFromUrdf(path)
        except Exception as e:  # Pinocchio raises plain ValueError/RuntimeError for bad files
            raise ModelError(f"{profile.source}: the URDF {path} could not be read: {e}") from None
        arm_names = [j.urdf_name for j in profile.joints]
        for name in arm_names:
            if not full.existJointName(name):
                raise ModelError(f"{profile.source}: the URDF has no joint '{name}'")
        locked = [i for i in range(1, full.njoints) if full.names[i] not in arm_names]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.data = self.model.createData()
        if self.model.nq != len(arm_names) or self.model.nv != len(arm_names):
            raise ModelError(f"{profile.source}: the arm joints must be single-axis joints (revolute or prismatic)")
        # Profile order J1..Jn -> Pinocchio's q index.
        self.index = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in arm_names])
        if not self.model.existFrame(profile.flange_frame):
            raise ModelError(f"{profile.source}: the URDF has no frame '{profile.flange_frame}' (the flange)")
        self.flange = self.model.getFrameId(profile.flange_frame)
        if not self.model.existFrame(profile.tcp_frame):  # only documentation today, but a wrong name is a wrong profile
            raise ModelError(f"{profile.source}: the URDF has no frame '{profile.tcp_frame}' (the tool centre point)")
        self.lower = np.radians([j.lower for j in profile.joints])
        self.upper = np.radians([j.upper for j in profile.joints])
        self._lower_list, self._upper_list = self.lower.tolist(), self.upper.tolist()
        self.redundant = profile.redundant_joint
        self.struct_bits: tuple[StructFlagBit, ...] = profile.struct_flag_bits
        for b in self.struct_bits:
            if b.wrist_frame and not self.model.existFrame(b.wrist_frame):
                raise ModelError(f"{profile.source}: structFlag bit {b.bit}: the URDF has no frame '{b.wrist_frame}'")
        self._wrist_frames = {
            b.wrist_frame: self.model.getFrameId(b.wrist_frame) for b in self.struct_bits if b.wrist_frame
        }
        self._q_lower = np.full(self.model.nq, -np.inf)
        self._q_upper = np.full(self.model.nq, np.inf)
        self._q_lower[self.index], self._q_upper[self.index] = self.lower, self.upper
        # Pinocchio's q is the profile's joints in order (every shipped arm): no reordering needed.
        self._q_is_joints = self.index.tolist() == list(range(self.model.nq))
        self._columns_all = self._free_columns(False)
        self._columns_held = self._free_columns(True)
        # For _solve_from: the limits, and as lists with the margin at which a joint counts as at one.
        self._limits = (self._q_lower, self._q_upper, (self._q_lower + 1e-9).tolist(), (self._q_upper - 1e-9).tolist())
        self._tables: dict[int, _SeedTable] = {}
        self._failures: dict[tuple, IkResult] = {}
        self._label_misses: dict[tuple, bool] = {}
        self._last_start: tuple | None = None
        self._last_start_q: tuple | None = None
        self._wanted_made: dict[tuple[int, bool], _Wanted] = {}
        self._frames: tuple | None = None
        self._shoulder, self._reach = self._reach_sphere()
        self._shoulder_list = self._shoulder.tolist()
        self._chain_lengths = self._chain_order_lengths()
        self.closed_form = self._closed_form()
        self._chain = chain_fk(self.model, self.flange)
        self._start_signs = self.closed_form.signs(np.radians(profile.start)) if self.closed_form else None
        self._branch_bits = tuple((1 << b.bit, BRANCHES.index(b.branch)) for b in self.struct_bits if b.branch in BRANCHES)
        self._only_branch_bits = len(self._branch_bits) == len(self.struct_bits)
        self._start_determinant = self._held_determinant(self._q(profile.start)) > 0.0
        # Bits that name a solution but no branch of the arm with its redundant joint held: the
        # arm crosses their edges without a singularity (turn bits; with J3 held, the branches
        # of the closed form that holds J7).
        sweeps = self.closed_form is not None and self.closed_form.sweeps
        self.label_mask = sum(1 << b.bit for b in self.struct_bits if b.turn or b.label or (sweeps and b.branch in BRANCHES))
        # Whole-turn bits: IK turns a solution to them (_on_the_turns), so a seed need not have them.
        self._whole_turn_mask = sum(1 << b.bit for b in self.struct_bits if b.whole_turn)
        # The numerical IK looks for a given flag's other labels too (the closed form has them all).
        self._labels_searched = self.closed_form is None and bool(self.label_mask & ~self._whole_turn_mask)
        # Turn bits of joints that can turn a full turn more within their limits: there the same
        # pose has a solution a turn away, which only the turn bit tells apart.
        self._whole_turns = tuple(
            (b, 1 << b.bit, int(self.index[b.joint]), self.lower[b.joint], self.upper[b.joint])
            for b in self.struct_bits
            if b.turn and not b.half_turn and self.upper[b.joint] - self.lower[b.joint] > 2 * math.pi
        )

    def _closed_form(self) -> ClosedFormIk | None:
        if not self.profile.ik_solver:
            return None
        try:
            return ClosedFormIk(self.model, self.profile.ik_solver, self.redundant, self.flange, (self.lower[3], self.upper[3]))
        except LayoutError as e:
            raise ModelError(f"{self.profile.source}: [ik] solver: {e}") from None

    def _reach_sphere(self) -> tuple[np.ndarray, float]:
        """The first joint's origin (it does not move) and the longest the chain from there to
        the flange can be: no flange pose beyond that sphere is reachable."""
        q = pin.neutral(self.model)
        pin.framesForwardKinematics(self.model, self.data, q)
        joint_ids = sorted(self.model.getJointId(j.urdf_name) for j in self.profile.joints)
        points = [self.data.oMi[i].translation.copy() for i in joint_ids]
        points.append(self.data.oMf[self.flange].translation.copy())
        segments = [float(np.linalg.norm(b - a)) for a, b in zip(points, points[1:])]
        # Per joint (profile order): the length of the chain from its origin to the flange, which
        # no point of the flange can be farther from its axis (None: a prismatic joint stretches it).
        revolute = all("P" not in self.model.joints[i].shortname() for i in joint_ids)
        serial = all(self.model.parents[b] == a for a, b in zip(joint_ids, joint_ids[1:]))
        self._arm_lengths = None
        if revolute and serial:
            beyond = {joint: sum(segments[k:]) for k, joint in enumerate(joint_ids)}
            self._arm_lengths = np.array([beyond[self.model.getJointId(j.urdf_name)] for j in self.profile.joints])
        self._arm_length_list = None if self._arm_lengths is None else self._arm_lengths.tolist()
        return points[0], sum(segments)

    def travel_bound(self, start_deg, end_deg, tool: HgMatrix) -> float | None:
        """A bound (mm) on how far the control point can be from where it starts or ends, along
        the straight joint-space line from start to end: each joint turning by dq moves a point at
        most |dq| times the point's distance from its axis, which the chain's length from that
        joint to the flange (and the tool's offset) bounds. None when the arm has a prismatic
        joint or is not one chain."""
        lengths = self._arm_length_list
        if lengths is None:
            return None
        offset = _offset_length(tool)
        # (in plain floats: numpy's overhead on seven numbers was most of the bound's time)
        return sum(math.radians(abs(b - a)) * (length + offset)
                   for a, b, length in zip(start_deg, end_deg, lengths)) * 1000.0

    @property
    def axis_distance_bounds(self) -> np.ndarray | None:
        """Per joint (m): a bound on the flange origin's distance from the joint's axis in every
        configuration, the chain's length from the joint to the flange. None unless the arm is one
        chain of revolute joints whose profile order is the chain's and Pinocchio's (then the
        Jacobian's columns are the profile's joints, base to flange)."""
        return self._chain_lengths

    def _chain_order_lengths(self) -> np.ndarray | None:
        if self._arm_lengths is None or self.index.tolist() != list(range(self.model.nv)):
            return None
        ids = [self.model.getJointId(j.urdf_name) for j in self.profile.joints]
        return self._arm_lengths if ids == sorted(ids) else None

    # ---- conversions between the profile's joint order (degrees) and Pinocchio's q ----------

    def _q(self, joints_deg) -> np.ndarray:
        q = np.zeros(self.model.nq)
        q[self.index] = np.radians(joints_deg)
        return q

    def _joints(self, q: np.ndarray) -> tuple[float, ...]:
        return tuple(np.degrees(q[self.index]).tolist())

    # ---- forward kinematics -------------------------------------------------------------------

    def flange_placement(self, joints_deg) -> pin.SE3:
        q = self._q(joints_deg)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.flange].copy()

    def control_point(self, joints_deg, base: HgMatrix, tool: HgMatrix) -> HgMatrix:
        """The control point's pose in the robot frame (mm)."""
        return to_hgmatrix(to_se3(base) * self.flange_placement(joints_deg) * to_se3(tool))

    def control_point_positions(self, joints_rows_deg: np.ndarray, base: HgMatrix, tool: HgMatrix) -> np.ndarray:
        """The control point's position (mm, robot frame) for each row of joint angles, all
        rows at once (batch_fk; Pinocchio row by row for a model that is not a plain chain)."""
        b, t = to_se3(base), to_se3(tool)
        q = np.zeros((len(joints_rows_deg), self.model.nq))
        q[:, self.index] = np.radians(joints_rows_deg)
        if self._chain is not None:
            points = self._chain.points(q, t.translation)
        else:
            points = np.empty((len(q), 3))
            for i, row in enumerate(q):
                pin.framesForwardKinematics(self.model, self.data, row)
                m = self.data.oMf[self.flange]
                points[i] = m.rotation @ t.translation + m.translation
        return (points @ b.rotation.T + b.translation) * 1000.0

    def pose(self, joints_deg, base: HgMatrix, tool: HgMatrix) -> CarPosWithElbow:
        """The feedback pose: control point, the redundant joint's angle, and the structFlag bits."""
        elbow = float(joints_deg[self.redundant]) if self.redundant is not None else 0.0
        return CarPosWithElbow(self.control_point(joints_deg, base, tool), elbow, self.struct_flag(joints_deg))

    def struct_flag(self, joints_deg) -> int:
        signs = self.closed_form.signs(np.radians(joints_deg)) if self._branch_bits else None
        return self._flag(signs, joints_deg)

    def _flag(self, signs, joints_deg) -> int:
        """The structFlag of a configuration whose closed-form branch signs are known."""
        flag = 0
        for mask, branch in self._branch_bits:
            if signs[branch] != self._start_signs[branch]:
                flag |= mask
        if self._only_branch_bits:
            return flag
        for bit in self.struct_bits:
            if bit.branch not in BRANCHES and self._bit_is_set(bit, joints_deg):
                flag |= 1 << bit.bit
        return flag

    def _held_determinant(self, q: np.ndarray) -> float:
        """det of the Jacobian of the joints IK moves (the redundant joint held)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.flange, pin.LOCAL)[:, self._columns_held]
        return float(np.linalg.det(J))

    def _bit_is_set(self, bit: StructFlagBit, joints_deg) -> bool:
        if bit.branch:  # "jacobian": the closed form's branches are counted in _flag
            return (self._held_determinant(self._q(joints_deg)) > 0.0) != self._start_determinant
        if bit.wrist_frame:
            # Shoulder: the wrist centre behind the plane of J1's axis and its heading.
            pin.forwardKinematics(self.model, self.data, self._q(joints_deg))  # (that frame alone, below)
            x, y, _ = pin.updateFramePlacement(self.model, self.data, self._wrist_frames[bit.wrist_frame]).translation.tolist()
            heading = math.radians(joints_deg[0])
            return x * math.cos(heading) + y * math.sin(heading) < 0.0
        return self._joint_bit(bit, joints_deg[bit.joint])

    def _joint_bit(self, bit: StructFlagBit, angle: float) -> bool:
        """Whether a bit that looks at its joint alone is set with the joint at angle (degrees)."""
        if bit.whole_turn:
            return abs(angle - self.profile.start[bit.joint]) > HALF_TURN
        if bit.half_turn:  # modulo a whole turn within the half turn under `below` (0: -180 < angle < 0)
            return HALF_TURN < (angle - bit.below) % 360.0 < 360.0 - EDGE_MARGIN
        if bit.turn:  # negative, by more than the margin: a joint at 0 (the ready pose's J1) has it clear
            return angle < -EDGE_MARGIN
        return angle < bit.below - EDGE_MARGIN

    def manipulability(self, joints_deg) -> float:
        """sqrt(det(J Jᵀ)) of the joints IK moves (the redundant joint held), in m-rad units."""
        q = self._q(joints_deg)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.flange, pin.LOCAL)[:, self._columns_held]
        with np.errstate(divide="ignore", invalid="ignore"):  # exactly singular: det is 0, not a warning
            determinant = float(np.linalg.det(J @ J.T))
        return math.sqrt(determinant) if determinant > 0.0 else 0.0

    # ---- inverse kinematics -------------------------------------------------------------------------

    def _free_columns(self, hold_redundant: bool) -> np.ndarray:
        cols = list(range(self.model.nv))
        if hold_redundant and self.redundant is not None:
            cols.remove(int(self.index[self.redundant]))
        return np.array(cols)

    def solve(self, target: CarPosWithElbow, start_deg, base: HgMatrix, tool: HgMatrix) -> IkResult:
        """Joints that put the control point at target: nearest the start for structFlag 0,
        else on the requested branch. The redundant joint is held at elbow (free: its start value).
        A failure is remembered: a program that asks again (a loop of tries) gets it at once."""
        if self._failures:  # (the key is hashed only when there is a failure to look up)
            failed = self._failures.get(_solve_key(target, start_deg, base, tool))
            if failed is not None:
                return failed
        result = self._solve(target, start_deg, base, tool)
        if result.joints is None:
            _remember(self._failures, _solve_key(target, start_deg, base, tool), result)
        return result

    def _solve(self, target: CarPosWithElbow, start_deg, base: HgMatrix, tool: HgMatrix) -> IkResult:
        flange_target = self._flange_target(target.carPos, base, tool)
        beyond = math.dist(flange_target.translation.tolist(), self._shoulder_list) - self._reach  # no overflow for huge offsets
        if beyond > 1e-4:  # a quick answer for the hopeless case
            return IkResult(None, beyond * 1000.0, 0.0,
                            f"the target is {format_number(beyond * 1000.0)} mm beyond the arm's reach")
        start = self._q(start_deg)
        held = None
        if self.redundant is not None:
            elbow = start_deg[self.redundant] if target.elbow is FREE else float(target.elbow)
            j = self.profile.joints[self.redundant]
            if not j.lower <= elbow <= j.upper:
                return IkResult(None, math.inf, math.inf,
                                f"elbow {format_number(elbow)} is outside J{self.redundant + 1}'s range {format_number(j.lower)}..{format_number(j.upper)}")
            held = math.radians(elbow)
            start[self.index[self.redundant]] = held
        # structFlag 0: the branch of the start (its turn bits preferred, not required); a
        # Cartesian move never flips a branch unless asked.
        wanted = self._wanted(target.structFlag, start_deg) if self.struct_bits else None
        if self.closed_form is not None:
            found = self._solve_with_closed_form(flange_target, held, start, wanted)
            if found is not None:
                return IkResult(self._joints(self._on_the_turns(found, wanted, start)), 0.0, 0.0)
            # No solution: the numerical search below says how near it gets (and catches a root
            # the closed form lost to rounding at the edge of the reach).
        q, best, reason = self._search(start, flange_target, held, wanted, SEED_TRIES)
        if q is None:
            return IkResult(None, best[0] * 1000.0, math.degrees(best[1]), reason)
        q = self._on_the_turns(q, wanted, start)
        if (self._labels_searched and wanted is not None and not wanted.nearest
                and self.struct_flag(self._joints(q)) != wanted.preferred):
            # Labels are preferred, not required: the branch's solution stands if none has them.
            # A miss is remembered (a flag written by hand may name labels no solution has, and
            # a loop asks again).
            key = _solve_key(target, start_deg, base, tool)
            if key not in self._label_misses:
                exact = self._search_exact(q, start, flange_target, held, wanted)
                if exact is None:
                    _remember(self._label_misses, key, True)
                else:
                    q = exact
        return IkResult(self._joints(q), 0.0, 0.0)

    def _on_the_turns(self, q: np.ndarray, wanted: _Wanted | None, start: np.ndarray) -> np.ndarray:
        """q, with each joint that has a turn bit and room for a whole turn more moved by that turn
        where the flag asks for the other turn (structFlag 0, or no bits: where that is nearer
        the start). The pose is the same; the search may have ended on either turn."""
        for bit, mask, i, lower, upper in self._whole_turns:
            here = float(q[i])
            turns = [v for v in (here - 2 * math.pi, here + 2 * math.pi) if lower <= v <= upper]
            if not turns:
                continue
            other = min(turns, key=lambda v: abs(v - start[i]))
            # the flag asks for the other turn's bit, and the other turn has it
            want = wanted is not None and bool(wanted.preferred & mask)
            asked = (wanted is not None and self._joint_bit(bit, math.degrees(here)) != want
                     and self._joint_bit(bit, math.degrees(other)) == want)
            if wanted is None or wanted.nearest:
                nearer = abs(here - start[i]) - abs(other - start[i])
                better = nearer > 1e-12 or (abs(nearer) <= 1e-12 and asked)  # a tie: the start's turn
            else:
                better = asked
            if better:
                q = q.copy()
                q[i] = other
        return q

    def _flange_target(self, pose: HgMatrix, base: HgMatrix, tool: HgMatrix) -> pin.SE3:
        """The flange pose (Pinocchio's units, the arm's base frame) that puts the control point
        at pose; the base and tool offsets' SE3s are kept for the objects last given."""
        frames = self._frames
        if frames is None or frames[0] is not base or frames[1] is not tool:
            frames = self._frames = (base, tool, to_se3(base), to_se3(tool).inverse())
        return frames[2].actInv(_make_se3(pose)) * frames[3]

    def _solve_with_closed_form(self, target: pin.SE3, held: float | None, start: np.ndarray, wanted: _Wanted | None):
        """The solution with every bit of the flag if there is one, else (labels being only
        preferred) the one found from the start on its branch; None when neither is found."""
        if wanted is None or wanted.mask == -1:  # every bit required
            return self._solve_closed_form(target, held, start, wanted)
        exact = _Wanted(wanted.preferred, -1, wanted.preferred)
        nearest = None
        if self.closed_form.sweeps:  # slow: first the solution nearest the start
            q, _, _ = self._solve_from(start, target, held, START_ITERATIONS)
            flag = None if q is None else self.struct_flag(self._joints(q))
            if flag is not None and wanted.fits(flag):
                if wanted.nearest or flag == wanted.preferred:
                    return q
                nearest = q
        found = self._solve_closed_form(target, held, start, exact)
        if found is None:  # a branch's stretch too short for the search to see: a few seeds
            found, _, _ = self._search(start, target, held, exact, EXACT_SEED_TRIES)
        return found if found is not None else nearest  # None: the numerical search takes over

    def _search(self, start: np.ndarray, target: pin.SE3, held: float | None, wanted: _Wanted | None, tries: int):
        """Levenberg-Marquardt from the start and from up to `tries` stored seeds on the wanted
        branch: (q or None, the best errors (m, rad), why none fits)."""
        best = (math.inf, math.inf)
        reason = ""
        for seed, budget in self._seed_order(start, target, held, wanted, tries):
            q, pos_err, rot_err = self._solve_from(seed, target, held, budget)
            if q is None:
                best = min(best, (pos_err, rot_err))
                continue
            if wanted is not None and not wanted.fits(self.struct_flag(self._joints(q))):
                reason = f"no solution on the branch structFlag={wanted.value} was found"
                continue
            return q, best, reason
        return None, best, reason

    def _search_exact(self, found: np.ndarray, start: np.ndarray, target: pin.SE3, held: float | None,
                      wanted: _Wanted) -> np.ndarray | None:
        """A flag given whose label bits the numerical IK only prefers, and found, the branch's
        solution, lacks one: the solution with every bit (turned to its whole-turn bits),
        looked for near found, then from the stored seeds on the branch, those with the flag's
        labels first, nearest the target first, and near the solution each gives; None when
        none of LABEL_RUNS Levenberg-Marquardt runs gets there."""
        seeds = self._seed_order(start, target, held, wanted, LABEL_SEED_TRIES, prefer=True)
        pending = list(self._near_solutions(found))
        for _ in range(LABEL_RUNS):
            from_a_seed = not pending
            if from_a_seed:
                seed = next(seeds, None)
                if seed is None:
                    return None
                q0 = seed[0]
            else:
                q0 = pending.pop(0)
            q, _, _ = self._solve_from(q0, target, held, SEED_ITERATIONS)
            if q is None:
                continue
            exact = self._with_every_bit(q, target, held, wanted, start)
            if exact is not None:
                return exact
            if from_a_seed:
                pending.extend(self._near_solutions(q))
        return None

    def _with_every_bit(self, q: np.ndarray, target: pin.SE3, held: float | None, wanted: _Wanted, start: np.ndarray):
        """q turned to the flag's whole turns and polished by Newton's method (near a fold IK's
        tolerance leaves the joints a tenth of a degree loose, and the solution the labels name
        is often near one), if it then has every bit of the flag; else None."""
        q = self._on_the_turns(q, wanted, start)
        polished = self.track_flange_newton(target, self._joints(q), None if held is None else math.degrees(held), polish=True)
        if polished is not None:
            q = self._q(polished[0])
        return q if self.struct_flag(self._joints(q)) == wanted.preferred else None

    def _near_solutions(self, q: np.ndarray):
        """Seeds for the solutions of q's pose that lie near q: with the wrist flipped (J4 and J6
        half a turn on, J5 negated: a spherical wrist's other solution, a 6-joint arm's, where the
        limits allow it), and a little way along the direction of the Jacobian's smallest singular
        value, both ways (across a fold of the arm's reach, where two solutions meet, to the
        other one)."""
        if len(self.index) == 6:
            flipped = self._wrist_flipped(q)
            if flipped is not None:
                yield flipped
        J = pin.computeFrameJacobian(self.model, self.data, q, self.flange, pin.LOCAL)[:, self._columns_held]
        direction = np.zeros(self.model.nv)
        direction[self._columns_held] = np.linalg.svd(J)[2][-1]
        for side in (FOLD_HOP, -FOLD_HOP):
            yield q + side * direction

    def _wrist_flipped(self, q: np.ndarray) -> np.ndarray | None:
        """q with J4 and J6 half a turn on (either way) and J5 negated, None when that leaves a
        joint's limits."""
        flipped = q.copy()
        lower, upper = self._q_lower, self._q_upper
        j4, j5, j6 = (int(i) for i in self.index[3:6])
        for j in (j4, j6):
            turned = [v for v in (q[j] + math.pi, q[j] - math.pi) if lower[j] <= v <= upper[j]]
            if not turned:
                return None
            flipped[j] = turned[0]
        flipped[j5] = -q[j5]
        return flipped if lower[j5] <= flipped[j5] <= upper[j5] else None

    def _wanted(self, flag: int, start_deg) -> _Wanted:
        """What a structFlag asks for: its branch bits required, its label bits (which name
        no branch) preferred, not required; 0: the start's branch, nearest the start first."""
        given = flag or self._start_flag(start_deg)
        key = (given, not flag)
        wanted = self._wanted_made.get(key)
        if wanted is None:  # (the same few recur: made once each)
            wanted = self._wanted_made[key] = _Wanted(given & ~self.label_mask, ~self.label_mask, given, nearest=not flag)
        return wanted

    def _flag_of_start(self, start: np.ndarray) -> int:
        """struct_flag of a configuration in radians, remembered for the last one (every solve
        that searches asks it of its start)."""
        key = start.tobytes()
        if self._last_start_q is None or self._last_start_q[0] != key:
            self._last_start_q = (key, self.struct_flag(self._joints(start)))
        return self._last_start_q[1]

    def _start_flag(self, start_deg) -> int:
        """struct_flag of the start, remembered for the last start (a program solves many poses
        from the same start)."""
        key = tuple(start_deg)
        if self._last_start is None or self._last_start[0] != key:
            self._last_start = (key, self.struct_flag(start_deg))
        return self._last_start[1]

    def _wanted_signs(self, wanted: _Wanted | None) -> list:
        """The closed form's (shoulder, elbow, wrist) signs that the flag asks for; None: any."""
        signs: list = [None, None, None]
        if wanted is not None:
            for mask, branch in self._branch_bits:
                signs[branch] = -self._start_signs[branch] if wanted.preferred & mask else self._start_signs[branch]
        return signs

    def _solve_closed_form(self, target: pin.SE3, held: float | None, start: np.ndarray, wanted: _Wanted | None):
        """The closed-form solution on the wanted branch within the joint limits (nearest the
        start if the profile's bits leave several), polished if the model needs it; else None."""
        found = self._closed_form_on(target, held, start, wanted, self._wanted_signs(wanted))
        if found is None and wanted is not None and self.closed_form.sweeps and self.label_mask & ~wanted.mask:
            found = self._closed_form_on(target, held, start, wanted, (None, None, None))  # labels are only preferred
        return found

    def _closed_form_on(self, target: pin.SE3, held: float | None, start: np.ndarray, wanted: _Wanted | None, signs_wanted):
        candidates = []
        for q, signs in self.closed_form.solve_lists(target, held, signs_wanted):
            q = _into_limits(q, self._lower_list, self._upper_list)
            if q is None:
                continue
            if wanted is not None:  # (joint angles are needed only for bits that are not branches)
                flag = self._flag(signs, None if self._only_branch_bits else np.degrees(q))
            else:
                flag = 0
            if wanted is not None and not wanted.fits(flag):
                continue  # (the closed form gave only the wanted branches; other bits are checked here)
            labels_differ = wanted is not None and not wanted.nearest and flag != wanted.preferred
            candidates.append((labels_differ, q))
        if len(candidates) > 1:  # (one: no ranks needed)
            start_list = start[self.index].tolist()
            candidates = sorted(candidates, key=lambda c: (c[0], max(abs(a - b) for a, b in zip(c[1], start_list))))
        for _, best in candidates:
            if self._q_is_joints:
                q = np.array(best)
            else:
                q = np.zeros(self.model.nq)
                q[self.index] = best
            pin.forwardKinematics(self.model, self.data, q)
            e = pin.log6(pin.updateFramePlacement(self.model, self.data, self.flange).actInv(target)).vector.tolist()
            if (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] >= POSITION_TOLERANCE**2
                    or e[3] * e[3] + e[4] * e[4] + e[5] * e[5] >= ROTATION_TOLERANCE**2):
                q, _, _ = self._solve_from(q, target, held, START_ITERATIONS)  # a searched root, or the model's rounding
                if q is None or not (wanted is None or wanted.fits(self.struct_flag(self._joints(q)))):
                    continue  # polished onto the other side of a branch's edge
            return q
        return None

    def track(self, target: CarPosWithElbow, previous_deg, base: HgMatrix, tool: HgMatrix) -> tuple[float, ...] | None:
        """The joints for a pose a small step from the previous one, solved from there only
        (a path must not jump to another solution); None when that fails."""
        flange_target = to_se3(base).actInv(to_se3(target.carPos)) * to_se3(tool).inverse()
        elbow = None if target.elbow is FREE else float(target.elbow)
        return self.track_flange(flange_target, previous_deg, elbow)

    def track_flange(self, flange_target: pin.SE3, previous_deg, elbow: float | None) -> tuple[float, ...] | None:
        """track, for a flange pose (Pinocchio's units) and the redundant joint's angle (degrees;
        None: where it is)."""
        q = self._q(previous_deg)
        held = None
        if self.redundant is not None:
            held = math.radians(elbow) if elbow is not None else q[self.index[self.redundant]]
            q[self.index[self.redundant]] = held
        solution, _, _ = self._solve_from(q, flange_target, held, SEED_ITERATIONS)
        return None if solution is None else self._joints(solution)

    def track_flange_newton(self, flange_target: pin.SE3, guess_deg, elbow: float | None, polish: bool = False):
        """A cheaper track_flange for a path's long steps: Newton's method from guess (a prediction
        of the solution, not a solved configuration), no damping and no active set. (joints in
        degrees, the flange's Jacobian at them, LOCAL, every joint's column), or None when it does not
        converge within NEWTON_ITERATIONS or leaves the joint limits: the caller takes a shorter
        step, or track_flange. polish: one more step once within the tolerance (the end of a
        path, whose pose the program reads back, lands on its target to rounding)."""
        model, data, fid = self.model, self.data, self.flange
        q = np.radians(guess_deg) if self._q_is_joints else self._q(guess_deg)
        cols = self._columns_all
        if self.redundant is not None:
            if elbow is not None:
                q[self.index[self.redundant]] = math.radians(elbow)
            cols = self._columns_held
        position_tolerance, rotation_tolerance = POSITION_TOLERANCE**2, ROTATION_TOLERANCE**2
        for _ in range(NEWTON_ITERATIONS + 1):
            pin.computeJointJacobians(model, data, q)  # (and the joints' placements)
            placement = pin.updateFramePlacement(model, data, fid)  # (data.oMf[fid], without the lookup)
            full = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
            J = full.take(cols, axis=1)  # (the columns, in a quarter of fancy indexing's time)
            err = pin.log6(placement.actInv(flange_target)).vector
            e = err.tolist()
            if (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < position_tolerance
                    and e[3] * e[3] + e[4] * e[4] + e[5] * e[5] < rotation_tolerance):
                if polish:
                    polish = False
                    q[cols] += _newton_step(J, err)
                    continue
                joints = self._joints_within_limits(q)
                return None if joints is None else (joints, full)
            q[cols] += _newton_step(J, err)
        return None

    def _joints_within_limits(self, q: np.ndarray) -> tuple[float, ...] | None:
        """q's joints in degrees, or None when one is outside the model's limits (in plain floats
        for a q in the profile's order: a few numpy calls cost more than the comparisons)."""
        if not self._q_is_joints:
            if bool((q < self._q_lower).any() or (q > self._q_upper).any()):
                return None
            return tuple(np.degrees(q[self.index]).tolist())
        values = q.tolist()
        for v, lower, upper in zip(values, self._lower_list, self._upper_list):
            if not lower <= v <= upper:
                return None
        return tuple(map(math.degrees, values))  # (math.degrees and np.degrees: the same product)

    def _seed_order(self, start: np.ndarray, target: pin.SE3, held: float | None, wanted: _Wanted | None, tries: int,
                    prefer: bool = False):
        """The start first (for the nearest solution), then stored configurations on the wanted
        branch whose flange pose is nearest the target, with the redundant joint at the held angle.
        prefer (the search for a flag's labels, which began from the start already): not the
        start, and those with the flag's labels too (whole turns aside) before the others."""
        if not prefer and (wanted is None or wanted.fits(self._flag_of_start(start))):
            yield start, START_ITERATIONS
        seeds = self._seed_table(held)
        px, py, pz = target.translation.tolist()
        dx, dy, dz = seeds.x - px, seeds.y - py, seeds.z - pz
        distance = np.sqrt(dx * dx + dy * dy + dz * dz)  # (the sums of np.linalg.norm(axis=1), in that order)
        cos_angle = (seeds.rotation_rows @ target.rotation.ravel() - 1.0) / 2.0  # trace(Rᵀ R_seed), one product
        distance += ROTATION_WEIGHT * np.arccos(np.minimum(np.maximum(cos_angle, -1.0), 1.0))
        if wanted is not None:
            distance[(seeds.flags & wanted.mask) != wanted.value] = np.inf
            if prefer:
                distance[((seeds.flags ^ wanted.preferred) & self.label_mask & ~self._whole_turn_mask) != 0] += LABEL_PENALTY
        for i in _nearest_first(distance, tries):
            seed = seeds.configurations[i].copy()
            if held is not None:
                seed[self.index[self.redundant]] = held
            yield seed, SEED_ITERATIONS

    def _seed_table(self, held: float | None) -> _SeedTable:
        """Stored configurations and their flange poses; for a redundant arm one table per
        band of the held joint's angle, made when first needed (deterministic)."""
        band = 0 if held is None else int(round(math.degrees(held) / ELBOW_BAND))
        table = self._tables.get(band)
        if table is None:
            table = self._make_seed_table(band, held is not None)
            self._tables[band] = table
        return table

    def _make_seed_table(self, band: int, banded: bool) -> _SeedTable:
        rng = np.random.default_rng(20261212 + band)
        n = self.model.nq
        configurations = np.zeros((SEED_TABLE_SIZE, n))
        positions = np.zeros((SEED_TABLE_SIZE, 3))
        rotations = np.zeros((SEED_TABLE_SIZE, 3, 3))
        flags = np.zeros(SEED_TABLE_SIZE, dtype=np.int64)
        span = np.minimum(self.upper - self.lower, 2 * math.pi)
        low = (self.upper + self.lower) / 2 - span / 2
        for i in range(SEED_TABLE_SIZE):
            q = np.zeros(n)
            q[self.index] = low + span * rng.random(len(self.index))
            if banded:
                k = self.redundant
                q[self.index[k]] = np.clip(math.radians(band * ELBOW_BAND), self.lower[k], self.upper[k])
            pin.framesForwardKinematics(self.model, self.data, q)
            placement = self.data.oMf[self.flange]
            configurations[i], positions[i], rotations[i] = q, placement.translation, placement.rotation
            if self.struct_bits:
                flags[i] = self.struct_flag(self._joints(q))
        return _SeedTable(configurations, positions, rotations, flags)

    def _solve_from(self, q0: np.ndarray, target: pin.SE3, held: float | None, budget: int):
        """Levenberg-Marquardt from q0 with joint limits as an active set.
        (q, 0, 0) on success, else (None, position error m, rotation error rad).
        A trial is evaluated by forward kinematics of the flange alone; the Jacobian is computed
        once per configuration stepped from (a rejected trial leaves q's, which the next step
        reuses) and Pinocchio's data need not be restored. A held joint's column of the Jacobian
        is zero (its step is then zero: the same step for the others as without the column)."""
        model, data, fid = self.model, self.data, self.flange
        held_column = None if held is None or self.redundant is None else int(self.index[self.redundant])
        lower, upper, at_lower, at_upper = self._limits
        q = np.minimum(np.maximum(q0, self._q_lower), self._q_upper)
        forward, update, log6 = pin.forwardKinematics, pin.updateFramePlacement, pin.log6
        forward(model, data, q)
        err = log6(update(model, data, fid).actInv(target)).vector
        J_q = None
        e = err.tolist()  # (plain floats: numpy's overhead on 6-vectors was most of the checks)
        cost = e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3] + e[4] * e[4] + e[5] * e[5]
        damping = INITIAL_DAMPING
        position_tolerance, rotation_tolerance = POSITION_TOLERANCE**2, ROTATION_TOLERANCE**2
        checkpoint = cost
        le, ge = operator.le, operator.ge
        for iteration in range(1, budget + 1):
            if iteration % STALL_WINDOW == 0:  # a seed that is not closing in is left for the next
                if cost > STALL_RATIO * checkpoint:
                    break
                checkpoint = cost
            if (e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < position_tolerance
                    and e[3] * e[3] + e[4] * e[4] + e[5] * e[5] < rotation_tolerance):
                return q, 0.0, 0.0
            if J_q is None:
                J_q = np.asfortranarray(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL))  # (column-major)
                if held_column is not None:
                    J_q[:, held_column] = 0.0
            J = J_q
            dq = J.T @ LLT(_damped(J, damping)).solve(err)
            qc = q
            values = qc.tolist()
            if any(map(le, values, at_lower)) or any(map(ge, values, at_upper)):
                for _ in range(3):  # joints at a limit that the step pushes further out are held
                    blocked = ((qc <= lower + 1e-9) & (dq < 0)) | ((qc >= upper - 1e-9) & (dq > 0))
                    if not blocked.any():
                        break
                    Jb = J.copy()
                    Jb[:, blocked] = 0.0
                    dq = Jb.T @ LLT(_damped(Jb, damping)).solve(err)
            norm2 = float(dq @ dq)
            if norm2 > MAX_STEP * MAX_STEP:
                dq *= MAX_STEP / math.sqrt(norm2)
            trial = np.minimum(np.maximum(qc + dq, lower), upper)
            forward(model, data, trial)
            trial_err = log6(update(model, data, fid).actInv(target)).vector
            t = trial_err.tolist()
            trial_cost = t[0] * t[0] + t[1] * t[1] + t[2] * t[2] + t[3] * t[3] + t[4] * t[4] + t[5] * t[5]
            if trial_cost < cost:
                q, err, e, cost, J_q = trial, trial_err, t, trial_cost, None
                damping = max(damping / DAMPING_DOWN, 1e-12)
            else:
                damping *= 10.0
                if damping > 1e3:
                    break
        return None, math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]), math.sqrt(e[3] * e[3] + e[4] * e[4] + e[5] * e[5])


def _solve_key(target: CarPosWithElbow, start_deg, base: HgMatrix, tool: HgMatrix) -> tuple:
    """What an IK answer depends on: the key of the memories of failures and label misses."""
    return (target, tuple(start_deg), base, tool)


def _remember(memory: dict, key, value) -> None:
    """Keep value under key, the oldest entry dropped beyond FAILURES_REMEMBERED."""
    if len(memory) >= FAILURES_REMEMBERED:
        memory.pop(next(iter(memory)))
    memory[key] = value


def _nearest_first(distance: np.ndarray, tries: int):
    """The indices of the finite distances, nearest first, at most tries of them: the first
    FIRST_SEEDS by a partial sort (most solves need one or two seeds), the rest by a full sort
    only when they are asked for (the same order: the distances are distinct)."""
    n = len(distance)
    few = min(tries, FIRST_SEEDS, n)
    first = np.argpartition(distance, few - 1)[:few] if few < n else np.arange(n)
    first = first[np.argsort(distance[first])]
    for i, d in zip(first.tolist(), distance[first].tolist()):
        if not math.isfinite(d):
            return
        yield i
    if tries <= few:
        return
    order = np.argsort(distance)[few:tries]
    for i, d in zip(order.tolist(), distance[order].tolist()):
        if not math.isfinite(d):
            return
        yield i


def _damped(J: np.ndarray, damping: float) -> np.ndarray:
    """J Jᵀ + damping I (the damping added on the diagonal in place: the same sums as adding
    damping times the identity, one array operation fewer)."""
    A = J @ J.T
    A.ravel()[::7] += damping  # (a view of the diagonal: A is contiguous; cheaper than A.flat)
    return A


def _newton_step(J: np.ndarray, err: np.ndarray) -> np.ndarray:
    """Jᵀ (J Jᵀ + NEWTON_DAMPING I)⁻¹ err. (ndarray.dot: a third of the @ operator's overhead
    on 6 x 6 arrays, the same products.)"""
    return J.T.dot(LLT(J.dot(J.T) + _NEWTON_DIAGONAL).solve(err))


_NEWTON_DIAGONAL = NEWTON_DAMPING * np.eye(6)


def _into_limits(q: list, lower, upper) -> list | None:
    """The angles (radians, from the closed form in -pi..pi; a list, changed in place) moved by
    whole turns into the joint limits; None when a joint cannot be."""
    for i, (lo, hi) in enumerate(zip(lower, upper)):
        v = q[i]
        if v < lo - 1e-9:
            v += 2 * math.pi
        elif v > hi + 1e-9:
            v -= 2 * math.pi
        if not lo - 1e-9 <= v <= hi + 1e-9:
            return None
        q[i] = lo if v < lo else hi if v > hi else v
    return q


@dataclass(frozen=True)
class _Wanted:
    """The structFlag IK looks for: flag & mask must be value; preferred is the whole flag
    it takes first when several solutions fit."""

    value: int
    mask: int
    preferred: int
    nearest: bool = False  # structFlag 0: the solution nearest the start on the branch comes first

    def fits(self, flag: int) -> bool:
        return flag & self.mask == self.value


@dataclass(frozen=True)
class _SeedTable:
    configurations: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray
    flags: np.ndarray

    def __post_init__(self):
        # The positions' coordinates each contiguous, the rotations' rows of 9: the distances to a
        # target in a few whole-array operations.
        x, y, z = (np.ascontiguousarray(c) for c in self.positions.T)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "rotation_rows", self.rotations.reshape(len(self.rotations), 9))
