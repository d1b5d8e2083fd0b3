"""The command table: the single source of truth for the 44 MCI commands.

Every command of the Middle level (30 in both MCI revisions, 5 more in the
JARA revision) and of the Common level (9) is declared here once, with the
revisions that have it, its `in` and `out` parameters (IDL names and order,
MCI types, NEDO units: the language's units in both revisions), the return
codes the spec lists for it and an English description. The checker, the interpreter's dispatch, `mci commands`, the
REPL's help and docs/commands.md are all derived from this table.
"""

from __future__ import annotations

from dataclasses import dataclass

from mciscript.mcitypes import RETURN_CODES

# MCI types a parameter can have. The language maps them to its values:
#   JointPos, DoubleSeq -> list of numbers;  LimitSeq -> list of limit(...)
#   HgMatrix -> frame(...);  CarPosWithElbow -> pose(...);  LimitValue -> limit(...)
#   CartesianSpeed -> speed(...);  ULONG -> whole number;  double -> number
#   AlarmSeq -> list of Alarm;  ManipInfo -> ManipInfo
MCI_TYPES = (
    "JointPos",
    "DoubleSeq",
    "LimitSeq",
    "HgMatrix",
    "CarPosWithElbow",
    "LimitValue",
    "CartesianSpeed",
    "ULONG",
    "double",
    "AlarmSeq",
    "ManipInfo",
)


@dataclass(frozen=True)
class Param:
    name: str  # the IDL parameter name
    type: str  # one of MCI_TYPES
    unit: str  # NEDO unit ("degree", "mm, degree", "s", "%", "degree/s", ...), "" when none
    description: str


# The MCI revisions a command is in (mci-spec.md §1): the NEDO Middle IDL rev. 20100318 has 30
# commands; the JARA one, rev. 20140205, has the same 30 and 5 more (circular moves and home).
# The Common level's 9 are in both.
BOTH_REVISIONS = "NEDO+JARA"
JARA_ONLY = "JARA"
REVISIONS: dict[str, str] = {
    BOTH_REVISIONS: "NEDO 20100318 and JARA 20140205",
    JARA_ONLY: "JARA 20140205 only",
}


@dataclass(frozen=True)
class Command:
    name: str
    level: str  # "Middle" or "Common"
    group: str  # for listings and help: "motion", "gripper", "control", "servo", "alarm", "feedback", "setting"
    inputs: tuple[Param, ...]
    outputs: tuple[Param, ...]
    returns: tuple[str, ...]  # return-code names the spec lists, OK first
    summary: str  # one line
    description: str  # a paragraph, written from the reference
    revision: str = BOTH_REVISIONS  # a key of REVISIONS

    @property
    def is_motion(self) -> bool:
        """Queued commands: refused with NOT_SV_ON_ERR while servo is off."""
        return self.group in ("motion", "gripper")


# Display order and headings of the groups (listings, help, docs).
GROUPS: dict[str, tuple[str, str]] = {
    "motion": (
        "Motion",
        "Arm motions, checked, planned and queued; OK means accepted, not arrived.",
    ),
    "gripper": (
        "Gripper",
        "Gripper motions, queued with the arm motions; 0 % is fully closed, 100 % fully open.",
    ),
    "control": ("Motion control", "Pause, resume or stop the motion in progress and the queue."),
    "servo": ("Servo", "Switch the servo of all axes on or off."),
    "alarm": ("Alarms", "Read and clear the alarms that stop the arm."),
    "feedback": ("Feedback and state", "Where the arm is, the controller's state, which robot it is."),
    "setting": ("Settings", "Speeds, acceleration times, soft limits, offsets and the home position."),
}

# What each return code means in general (per-command details are in the descriptions).
RETURN_CODE_MEANINGS: dict[str, str] = {
    "OK": "success (a queued command: accepted)",
    "NG": "refused for another reason",
    "STATUS_ERR": "not possible in the current state",
    "VALUE_ERR": "an argument is invalid or out of range",
    "NOT_SV_ON_ERR": "the servo is off",
    "FULL_MOTION_QUEUE_ERR": "the motion queue is full; nothing queued",
    "NOT_IMPLEMENTED": "not available on this robot",
}


def _p(name: str, type_: str, unit: str, description: str) -> Param:
    """Build a Param (a short helper for the table below)."""
    return Param(name, type_, unit, description)


def _c(
    name: str,
    level: str,
    group: str,
    inputs: tuple[Param, ...],
    outputs: tuple[Param, ...],
    returns: tuple[str, ...],
    summary: str,
    description: str,
    revision: str = BOTH_REVISIONS,
) -> Command:
    """Build a Command: return codes sorted OK, NG, STATUS_ERR, ...; description whitespace collapsed."""
    codes = tuple(sorted(set(returns), key=lambda code: -RETURN_CODES[code]))
    return Command(name, level, group, inputs, outputs, codes, summary, " ".join(description.split()), revision)


_GETTER = ("OK", "NG")
_SETTER = ("OK", "NG", "VALUE_ERR")
_MOTION = ("OK", "NG", "STATUS_ERR", "VALUE_ERR", "NOT_SV_ON_ERR", "FULL_MOTION_QUEUE_ERR")
_GRIPPER = _MOTION + ("NOT_IMPLEMENTED",)

_CAR_POINT_ABS = _p(
    "carPoint", "CarPosWithElbow", "mm, degree", "absolute target pose of the control point, robot frame"
)
_CAR_POINT_REL = _p(
    "carPoint", "CarPosWithElbow", "mm, degree", "increment relative to the start of the motion"
)
_ACL_TIME_CART = _p("aclTime", "double", "s", "acceleration time of linear motions")
_ACL_TIME_JOINT = _p("aclTime", "double", "s", "acceleration time of PTP motions")
_MIN_ACL_CART = _p("aclTime", "double", "s", "minimum acceleration time of linear motions")
_MIN_ACL_JOINT = _p("aclTime", "double", "s", "minimum acceleration time of PTP motions")


def _xyz_limits(what: str) -> tuple[Param, ...]:
    """The three Cartesian soft-limit parameters, xLimit, yLimit, zLimit."""
    return tuple(_p(f"{axis}Limit", "LimitValue", "mm", f"{what} of {axis}, robot frame") for axis in "xyz")


_MIDDLE = (
    _c(
        "closeGripper", "Middle", "gripper", (), (), _GRIPPER,
        "Close the gripper fully (opening 0 %), in order with the arm motions.",
        """Queues a gripper motion to the fully closed position, the same as
        moveGripper 0. It joins the motion queue behind the arm motions already
        there and runs when they are done; OK means the command was accepted, not
        that the fingers have closed (sync waits for that). With the servo off it
        returns NOT_SV_ON_ERR, with an active alarm STATUS_ERR and with a full
        queue FULL_MOTION_QUEUE_ERR; a robot profile without a gripper returns
        NOT_IMPLEMENTED.""",
    ),
    _c(
        "getBaseOffset", "Middle", "setting", (),
        (_p("offset", "HgMatrix", "mm, degree", "base offset; translation in mm"),),
        _GETTER,
        "Read the base offset between the arm frame and the robot frame.",
        """Returns the transform last given to setBaseOffset. It relates the
        arm's own coordinate system, at its base, to the robot coordinate system
        that all arms of a system share and in which Cartesian targets, feedback
        and soft limits are expressed. Until setBaseOffset is called it is the
        identity (no rotation, no translation). The translation is in mm; the
        rotation reads as roll, pitch and yaw in degrees.""",
    ),
    _c(
        "getFeedbackPosCartesian", "Middle", "feedback", (),
        (_p("pos", "CarPosWithElbow", "mm, degree", "current pose of the control point, robot frame"),),
        _GETTER,
        "Read the current pose of the control point in the robot frame.",
        """Returns where the control point (the flange with the control-point
        offset applied) is now, computed from the joint feedback: the position in
        mm and the orientation (roll, pitch, yaw in degrees) in the robot
        coordinate system. elbow is the present angle of the redundant joint that
        the robot profile names and structFlag holds the IK branch bits of the
        present configuration, so giving the pose back to a move command reaches
        the same joints. On a 6-joint arm elbow has no meaning.""",
    ),
    _c(
        "getMaxSpeedCartesian", "Middle", "setting", (),
        (_p("speed", "CartesianSpeed", "mm/s, degree/s", "maximum translation and rotation speed"),),
        _GETTER,
        "Read the maximum Cartesian speed (translation and rotation).",
        """Returns the speed limits of linear motions, translation in mm/s and
        rotation in degree/s: the value last given to setMaxSpeedCartesian, or
        the robot profile's default before that. A linear motion runs at most
        at these speeds times the ratio set with setSpeedCartesian.""",
    ),
    _c(
        "getMaxSpeedJoint", "Middle", "setting", (),
        (_p("speed", "DoubleSeq", "degree/s", "maximum speed per joint, J1, J2, ..."),),
        _GETTER,
        "Read the maximum speed of each joint.",
        """Returns one maximum speed per joint, in degree/s and in the order J1,
        J2, ...: the value last given to setMaxSpeedJoint, or the robot
        profile's default before that. PTP motions move each joint at most at
        this speed times the ratio set with setSpeedJoint.""",
    ),
    _c(
        "getMinAccelTimeCartesian", "Middle", "setting", (), (_MIN_ACL_CART,), _GETTER,
        "Read the minimum acceleration time of Cartesian (linear) motions.",
        """Returns the shortest time, in seconds, that a linear motion may take
        to accelerate from rest to full speed; setAccelTimeCartesian refuses a
        shorter time. It is the value last given to setMinAccelTimeCartesian,
        or the robot profile's default before that.""",
    ),
    _c(
        "getMinAccelTimeJoint", "Middle", "setting", (), (_MIN_ACL_JOINT,), _GETTER,
        "Read the minimum acceleration time of joint (PTP) motions.",
        """Returns the shortest time, in seconds, that a PTP motion may take to
        accelerate from rest to full speed; setAccelTimeJoint refuses a shorter
        time. It is a single value for all joints: the one last given to
        setMinAccelTimeJoint, or the robot profile's default before that.""",
    ),
    _c(
        "getSoftLimitCartesian", "Middle", "setting", (), _xyz_limits("soft limit"), _GETTER,
        "Read the Cartesian soft-limit box of the control point.",
        """Returns the box, in mm in the robot frame, that the control point must
        stay inside: one limit(lower, upper) each for x, y and z. Every move
        command checks its target and the path to it against this box and
        returns VALUE_ERR, queuing nothing, when it would leave it. The values
        are the ones last given to setSoftLimitCartesian, or the robot
        profile's defaults before that.""",
    ),
    _c(
        "moveGripper", "Middle", "gripper",
        (_p("angleRatio", "ULONG", "%", "opening, 0 (closed) to 100 (open)"),), (), _GRIPPER,
        "Move the gripper to an opening from 0 % (closed) to 100 % (open).",
        """Queues a gripper motion to the given opening, a whole-number
        percentage of the full stroke: 0 % is fully closed, 100 % fully open.
        The MCI does not list FULL_MOTION_QUEUE_ERR for this command, but in
        mciscript the gripper motion goes into the same queue as the arm motions
        and runs in order with them, so a full queue gives that code; OK means
        accepted. A value
        outside 0..100 gives VALUE_ERR, the servo off NOT_SV_ON_ERR, an active
        alarm STATUS_ERR, and a robot without a gripper NOT_IMPLEMENTED.""",
    ),
    _c(
        "moveLinearCartesianAbs", "Middle", "motion", (_CAR_POINT_ABS,), (), _MOTION,
        "Move the control point in a straight line to an absolute pose.",
        """Checks, plans and queues a linear motion: the control point travels on
        the straight line from the start of the motion to the target pose, given
        in the robot frame (mm, degrees), its orientation turning smoothly on the
        same timing, no faster than the maximum Cartesian speeds times the
        Cartesian speed ratio. The motion starts where the previous queued
        motion ends, or at the current pose when the queue is empty. A path that
        leaves the reach or the soft limits, passes through a singularity, breaks
        a joint limit, would need more than the joint speed limits, or would
        bring the arm closer than the collision margin to itself, the floor or a
        fixed obstacle is refused with VALUE_ERR before anything moves, the
        comment saying where along the path and why. elbow fixes the redundant joint (free keeps it) and is
        ignored on a 6-joint arm. OK means accepted, not arrived.""",
    ),
    _c(
        "moveLinearCartesianRel", "Middle", "motion", (_CAR_POINT_REL,), (), _MOTION,
        "Move the control point in a straight line by a relative pose.",
        """Like moveLinearCartesianAbs, but carPoint is an increment from the
        start of the motion, which is the end of the previous queued motion, or
        the current pose when the queue is empty. Its translation is added in
        the robot (base) frame, and its rotation is applied about the control
        point in the robot frame (R_target = R_delta * R_start). The path is a
        straight line, checked and refused with VALUE_ERR as for the absolute
        form; OK means accepted, not arrived.""",
    ),
    _c(
        "movePTPCartesianAbs", "Middle", "motion", (_CAR_POINT_ABS,), (), _MOTION,
        "Move to an absolute pose by joint interpolation (PTP).",
        """Solves the inverse kinematics of the target pose, given in the robot
        frame (mm, degrees), and queues a point-to-point motion in joint space:
        all joints start and stop together on one time-synchronised,
        jerk-limited profile, so the control point does not move on a straight
        line. structFlag 0 takes the solution nearest the start configuration;
        other bits select a branch as the robot profile defines. elbow fixes the
        redundant joint (free keeps it) and is ignored on a 6-joint arm. A target
        out of reach or outside the joint limits, a path that leaves the
        Cartesian soft limits, or one that would bring the arm closer than the
        collision margin to itself, the floor or a fixed obstacle gives VALUE_ERR
        naming the links and the % of the way, and nothing is queued. OK means
        accepted, not arrived.""",
    ),
    _c(
        "movePTPCartesianRel", "Middle", "motion", (_CAR_POINT_REL,), (), _MOTION,
        "Move by a relative pose using joint interpolation (PTP).",
        """Like movePTPCartesianAbs, with carPoint taken as an increment from the
        start of the motion: the end of the previous queued motion, or the
        current pose when the queue is empty. The translation is added in the
        robot (base) frame and the rotation is applied about the control point
        in the robot frame (R_target = R_delta * R_start). The arm gets there by
        joint interpolation; the checks and the meaning of OK are those of
        movePTPCartesianAbs.""",
    ),
    _c(
        "movePTPJointAbs", "Middle", "motion",
        (_p("jointPoints", "JointPos", "degree", "target angle per joint, J1, J2, ..."),), (), _MOTION,
        "Move to absolute joint angles by joint interpolation (PTP).",
        """Queues a point-to-point motion to the given joint angles, in degrees
        and in the order J1, J2, ... All joints start and stop together on one
        time-synchronised, jerk-limited profile, each joint no faster than its
        maximum speed times the joint speed ratio, the acceleration from rest
        taking the joint acceleration time. A list of the wrong length, a value
        that is not finite, a joint outside its soft limits, a control-point
        path that leaves the Cartesian soft limits, or a path that would bring
        the arm closer than the collision margin to itself, the floor or a fixed
        obstacle gives VALUE_ERR (naming the links and the % of the way) and
        nothing is queued. OK means the motion was accepted; sync waits until it has
        finished.""",
    ),
    _c(
        "movePTPJointRel", "Middle", "motion",
        (_p("jointPoints", "JointPos", "degree", "increment per joint, J1, J2, ..."),), (), _MOTION,
        "Move all joints by relative angles using joint interpolation (PTP).",
        """Like movePTPJointAbs, but each value is added to the angle of its joint
        at the start of the motion: the end of the previous queued motion, or
        the current joint position when the queue is empty. Degrees, in the
        order J1, J2, ...; the checks and the meaning of OK are those of
        movePTPJointAbs.""",
    ),
    _c(
        "openGripper", "Middle", "gripper", (), (), _GRIPPER,
        "Open the gripper fully (opening 100 %), in order with the arm motions.",
        """Queues a gripper motion to the fully open position, the same as
        moveGripper 100. It joins the motion queue behind the arm motions already
        there; OK means accepted, not open yet. With the servo off it returns
        NOT_SV_ON_ERR, with an active alarm STATUS_ERR and with a full queue
        FULL_MOTION_QUEUE_ERR; a robot profile without a gripper returns
        NOT_IMPLEMENTED.""",
    ),
    _c(
        "pause", "Middle", "control", (), (), _GETTER,
        "Bring the arm to rest on its path and hold it, keeping the queue.",
        """Slows the arm down to rest along its current path on a jerk-limited
        profile and holds it there. The rest of the interrupted motion and
        everything in the queue are kept; motions commanded while paused are
        queued but do not start before resume. A pause while already paused
        returns OK and changes nothing. getState shows the paused state with bit
        0x10, an mciscript extension. Turning the servo off or an alarm discards
        the held motions.""",
    ),
    _c(
        "resume", "Middle", "control", (), (), _GETTER,
        "Continue the motion interrupted by pause, then the queue.",
        """Ends a pause: the interrupted motion goes on to its original target on
        its original path (a linear motion stays on its line), and the queued
        motions follow in order. Called when the arm is not paused it returns
        NG.""",
    ),
    _c(
        "stop", "Middle", "control", (), (), _GETTER,
        "Bring the arm to rest and discard the current motion and the queue.",
        """Slows the arm down to rest, drops the motion in progress and empties
        the motion queue, whether the arm was moving or paused. Nothing stays
        latched: the next move command is accepted as usual.""",
    ),
    _c(
        "setAccelTimeCartesian", "Middle", "setting", (_ACL_TIME_CART,), (), _SETTER,
        "Set the acceleration time of Cartesian (linear) motions.",
        """Sets how long, in seconds, a linear motion takes to accelerate from
        rest to its full speed. It must not be shorter than the minimum
        acceleration time (getMinAccelTimeCartesian); a shorter or non-finite
        value gives VALUE_ERR. The value is read when a motion is queued, so
        motions already in the queue keep the time they were planned with.""",
    ),
    _c(
        "setAccelTimeJoint", "Middle", "setting", (_ACL_TIME_JOINT,), (), _SETTER,
        "Set the acceleration time of joint (PTP) motions.",
        """Sets how long, in seconds, a PTP motion takes to accelerate from rest
        to its full speed. It must not be shorter than the minimum acceleration
        time (getMinAccelTimeJoint); a shorter or non-finite value gives
        VALUE_ERR. The value is read when a motion is queued, so motions already
        in the queue keep the time they were planned with.""",
    ),
    _c(
        "setBaseOffset", "Middle", "setting",
        (_p("offset", "HgMatrix", "mm, degree", "base offset; translation in mm"),), (), _SETTER,
        "Set the base offset between the arm frame and the robot frame.",
        """Sets the transform between this arm's own coordinate system, at its
        base, and the robot coordinate system that all arms of a system share;
        Cartesian targets, feedback and soft limits are expressed in the robot
        frame. The rotation part must be a proper rotation (orthonormal with
        determinant +1, within 1e-6) and every entry finite, otherwise
        VALUE_ERR. Motions already queued keep the offset they were planned
        with. The default is the identity.""",
    ),
    _c(
        "setControlPointOffset", "Middle", "setting",
        (_p("offset", "HgMatrix", "mm, degree", "control point relative to the flange; translation in mm"),),
        (), ("OK", "NG", "STATUS_ERR", "VALUE_ERR"),
        "Set the control point (tool centre point) relative to the flange.",
        """Sets the transform from the flange to the control point, the tool
        point that Cartesian moves, Cartesian feedback and the soft-limit box
        refer to. The rotation part must be a proper rotation (orthonormal with
        determinant +1, within 1e-6) and every entry finite, otherwise
        VALUE_ERR. It cannot be changed while the arm is moving, nor while a
        paused motion waits (it was planned for the control point as it is):
        that gives STATUS_ERR. Before the first call the robot profile's
        default applies.""",
    ),
    _c(
        "setMaxSpeedCartesian", "Middle", "setting",
        (_p("speed", "CartesianSpeed", "mm/s, degree/s", "maximum translation and rotation speed"),), (),
        _SETTER,
        "Set the maximum Cartesian speed (translation and rotation).",
        """Sets the maximum translation speed (mm/s) and rotation speed
        (degree/s) of linear motions; the ratio of setSpeedCartesian scales
        both. Each must be positive and finite, otherwise VALUE_ERR. The value
        is read when a motion is queued.""",
    ),
    _c(
        "setMaxSpeedJoint", "Middle", "setting",
        (_p("speed", "DoubleSeq", "degree/s", "maximum speed per joint, J1, J2, ..."),), (), _SETTER,
        "Set the maximum speed of each joint.",
        """Sets the maximum speed of every joint, one value per joint in degree/s
        and in the order J1, J2, ... PTP motions use it times the joint speed
        ratio, and a linear motion that would need more is refused. The list
        must have one value per joint and each value must be above 0 and at
        most the hardware velocity limit of the robot profile, otherwise
        VALUE_ERR. The value is read when a motion is queued.""",
    ),
    _c(
        "setMinAccelTimeCartesian", "Middle", "setting", (_MIN_ACL_CART,), (), _SETTER,
        "Set the minimum acceleration time of Cartesian (linear) motions.",
        """Sets the lower bound, in seconds, of the acceleration time of linear
        motions. It must be above 0 and finite, otherwise VALUE_ERR. If the
        current acceleration time (setAccelTimeCartesian) is below the new
        minimum, it is raised to it.""",
    ),
    _c(
        "setMinAccelTimeJoint", "Middle", "setting", (_MIN_ACL_JOINT,), (), _SETTER,
        "Set the minimum acceleration time of joint (PTP) motions.",
        """Sets the lower bound, in seconds, of the acceleration time of PTP
        motions, one value for all joints. It must be above 0 and finite,
        otherwise VALUE_ERR. If the current acceleration time
        (setAccelTimeJoint) is below the new minimum, it is raised to it.""",
    ),
    _c(
        "setSoftLimitCartesian", "Middle", "setting", _xyz_limits("soft limit"), (), _SETTER,
        "Set the Cartesian soft-limit box of the control point.",
        """Sets the box, in mm in the robot frame, that the control point must
        stay inside, as limit(lower, upper) for x, y and z. Each axis needs a
        finite lower below its upper, otherwise VALUE_ERR. Motions queued from
        then on whose target, or any point of whose path, lies outside the box
        are refused with VALUE_ERR and nothing is queued.""",
    ),
    _c(
        "setSpeedCartesian", "Middle", "setting",
        (_p("spdRatio", "ULONG", "%", "ratio of the maximum Cartesian speed, 1 to 100"),), (), _SETTER,
        "Set the speed of Cartesian (linear) motions as a percentage.",
        """Sets the speed of linear motions as a whole-number percentage, 1 to
        100, of the maximum Cartesian speeds (getMaxSpeedCartesian); any other
        value gives VALUE_ERR. The ratio is read when a motion is queued, so it
        applies to the motions commanded after it.""",
    ),
    _c(
        "setSpeedJoint", "Middle", "setting",
        (_p("spdRatio", "ULONG", "%", "ratio of the maximum joint speeds, 1 to 100"),), (), _SETTER,
        "Set the speed of joint (PTP) motions as a percentage.",
        """Sets the speed of PTP motions as a whole-number percentage, 1 to 100,
        of the maximum joint speeds (getMaxSpeedJoint); any other value gives
        VALUE_ERR. The ratio is read when a motion is queued, so it applies to
        the motions commanded after it.""",
    ),
)

_CAR_POINT_R_ABS = _p(
    "carPointR", "CarPosWithElbow", "mm, degree",
    "via pose, robot frame: the arc passes through its position (its orientation is not used)",
)
_CAR_POINT_T_ABS = _p("carPointT", "CarPosWithElbow", "mm, degree", "absolute target pose of the control point, robot frame")
_CAR_POINT_R_REL = _p(
    "carPointR", "CarPosWithElbow", "mm, degree",
    "via pose as an increment relative to the start of the motion (its orientation is not used)",
)
_CAR_POINT_T_REL = _p("carPointT", "CarPosWithElbow", "mm, degree", "target as an increment relative to the start of the motion")
_HOME = _p("jointPoint", "JointPos", "degree", "home angle per joint, J1, J2, ...")

# The Middle commands that only the JARA revision has, at the end of its IDL as there.
_JARA_MIDDLE = (
    _c(
        "moveCircularCartesianAbs", "Middle", "motion", (_CAR_POINT_R_ABS, _CAR_POINT_T_ABS), (), _MOTION,
        "Move the control point on a circular arc through a via point to an absolute pose.",
        """Checks, plans and queues a circular motion: the control point travels
        on the circle through three positions, the start of the motion, the
        position of carPointR and that of carPointT, leaving the start towards
        carPointR and passing it on the way to carPointT; both are in the robot
        frame (mm, degrees). The motion starts where the previous queued motion
        ends, or at the current pose when the queue is empty. The orientation
        turns from the start's to carPointT's on the same timing as the
        position, as in a linear move: carPointR's orientation, elbow and
        structFlag are not used (it must still be a valid pose), and carPointT's
        elbow and structFlag count as in moveLinearCartesianAbs. The control
        point moves along the arc no faster than the maximum Cartesian speeds
        times the Cartesian speed ratio, on the linear moves' acceleration time
        and timing law. Three positions that define no circle (two of them
        less than 0.001 mm apart, or all three on one line) give VALUE_ERR, and
        so does an arc that leaves the reach or the soft limits, passes through
        a singularity, breaks a joint limit, would need more than the joint
        speed limits or would bring the arm closer than the collision margin to
        itself, the floor or a fixed obstacle, the comment saying where along
        the arc (mm) and why; nothing is queued then. OK means accepted, not
        arrived.""",
        JARA_ONLY,
    ),
    _c(
        "moveCircularCartesianRel", "Middle", "motion", (_CAR_POINT_R_REL, _CAR_POINT_T_REL), (), _MOTION,
        "Move the control point on a circular arc through a via point, both given relative to the start.",
        """Like moveCircularCartesianAbs, but carPointR and carPointT are both
        increments from the start of the motion (the end of the previous queued
        motion, or the current pose when the queue is empty), each composed with
        it as moveLinearCartesianRel composes its increment: the translation is
        added in the robot (base) frame and the rotation is applied about the
        control point in the robot frame (R = R_delta * R_start). carPointT is
        relative to the start, not to carPointR. The checks and the meaning of
        OK are those of the absolute form.""",
        JARA_ONLY,
    ),
    _c(
        "setHome", "Middle", "setting", (_HOME,), (), _SETTER,
        "Set the home position (joint angles) that goHome moves to.",
        """Sets the home position as absolute joint angles, in degrees and in the
        order J1, J2, ... A list of the wrong length, a value that is not finite
        or an angle outside its joint's soft limit (getSoftLimitJoint) gives
        VALUE_ERR, and the home stays as it was. A goHome already queued keeps
        the home it was queued with.""",
        JARA_ONLY,
    ),
    _c(
        "getHome", "Middle", "setting", (), (_HOME,), _GETTER,
        "Read the home position (joint angles) that goHome moves to.",
        """Returns the home position in degrees, in the order J1, J2, ...: the
        angles last given to setHome, or before that the start configuration of
        the robot profile (its ready pose, where the arm stands when the
        controller starts).""",
        JARA_ONLY,
    ),
    _c(
        "goHome", "Middle", "motion", (), (), _MOTION,
        "Move to the home position by joint interpolation (PTP).",
        """Queues a movePTPJointAbs to the home position as getHome reads it when
        goHome is called: joint interpolation on the joint speed and
        acceleration settings, with that command's checks and refusals. The
        servo off gives NOT_SV_ON_ERR, an active alarm STATUS_ERR and a full
        queue FULL_MOTION_QUEUE_ERR; a home outside joint soft limits set since
        setHome, or a path that leaves the Cartesian soft limits or would bring
        the arm closer than the collision margin to itself, the floor or a fixed
        obstacle, gives VALUE_ERR and nothing is queued. OK means accepted, not
        arrived.""",
        JARA_ONLY,
    ),
)

_COMMON = (
    _c(
        "clearAlarms", "Common", "alarm", (), (), _GETTER,
        "Clear the active alarms so that motion commands are accepted again.",
        """Removes every active alarm. An alarm (a collision in the simulator, a
        tracking error beyond the robot profile's bound, a servo hardware error,
        a lost serial line) stops the arm and discards the queue, and motion and
        gripper commands then return STATUS_ERR; after clearAlarms they are
        accepted again.""",
    ),
    _c(
        "getActiveAlarm", "Common", "alarm", (),
        (_p("alarms", "AlarmSeq", "", "the active alarms, empty when none"),), _GETTER,
        "List the active alarms.",
        """Returns the alarms that are active now, each with its code, its type
        (FAULT, WARNING or UNKNOWN) and a description of what happened. The list
        is empty when there is none. Alarms stay active until clearAlarms.""",
    ),
    _c(
        "getFeedbackPosJoint", "Common", "feedback", (),
        (_p("pos", "JointPos", "degree", "current angle per joint, J1, J2, ..."),), _GETTER,
        "Read the current joint angles.",
        """Returns the measured angle of each arm joint, in degrees and in the
        order J1, J2, ..., one value per joint as movePTPJointAbs takes them,
        so the result can be passed back to it.""",
    ),
    _c(
        "getManipInfo", "Common", "feedback", (),
        (_p("manipInfo", "ManipInfo", "", "maker, model, joints, control cycle, gripper"),), _GETTER,
        "Read the description of the robot.",
        """Returns what the robot profile says about the arm: the maker (the
        field is spelled manufactur, as in the IDL), the model in type, the
        number of arm joints in axisNum, the control cycle in milliseconds in
        cmdCycle, and in isGripper whether the arm has a gripper.""",
    ),
    _c(
        "getSoftLimitJoint", "Common", "setting", (),
        (_p("softLimit", "LimitSeq", "degree", "limit(lower, upper) per joint, J1, J2, ..."),), _GETTER,
        "Read the joint soft limits.",
        """Returns one limit(lower, upper) per joint, in degrees and in the order
        J1, J2, ...: the values last given to setSoftLimitJoint, or the robot
        profile's defaults before that. A move whose target or path would take
        a joint outside them is refused with VALUE_ERR.""",
    ),
    _c(
        "getState", "Common", "feedback", (),
        (_p("state", "ULONG", "", "state bits"),), _GETTER,
        "Read the controller state as bits.",
        """Returns the state as a bit set: 0x01 servo on, 0x02 moving, 0x04 an
        alarm is active, 0x08 the motion queue is full, and 0x10 paused (an
        extension to the MCI, as two public implementations have it).""",
    ),
    _c(
        "servoOFF", "Common", "servo", (), (), _GETTER,
        "Turn the servo of all axes off.",
        """Turns the servo of all axes off. A moving arm is stopped first, and the
        motion queue is discarded. In the simulator the joints are then held as
        brakes would hold them; on a real arm over the serial backend the torque
        is switched off, so the arm is no longer held. Motion and gripper
        commands return NOT_SV_ON_ERR until servoON.""",
    ),
    _c(
        "servoON", "Common", "servo", (), (), _GETTER,
        "Turn the servo of all axes on.",
        """Turns the servo of all axes on, after which motion and gripper commands
        are accepted. The arm starts with the servo off, at the start
        configuration of its robot profile, so a program calls servoON before
        its first motion.""",
    ),
    _c(
        "setSoftLimitJoint", "Common", "setting",
        (_p("softLimit", "LimitSeq", "degree", "limit(lower, upper) per joint, J1, J2, ..."),), (), _SETTER,
        "Set the joint soft limits.",
        """Sets one limit(lower, upper) per joint, in degrees and in the order J1,
        J2, ... Each needs a lower below its upper, both inside the robot
        profile's hardware joint range; a wrong number of limits or a bad limit
        gives VALUE_ERR. Motions queued from then on are checked against
        them.""",
    ),
)

COMMANDS: dict[str, Command] = {cmd.name: cmd for cmd in _MIDDLE + _JARA_MIDDLE + _COMMON}


def lookup(name: str) -> Command | None:
    """The command called `name` (exact, case-sensitive IDL spelling), or None."""
    return COMMANDS.get(name)


def _param_text(param: Param) -> str:
    """`name: Type [unit]`, the unit left out when there is none."""
    text = f"{param.name}: {param.type}"
    return f"{text} [{param.unit}]" if param.unit else text


def _signature_tokens(cmd: Command) -> list[str]:
    """The signature as unbreakable pieces: name, `in` params, `->`, `out` params."""
    tokens = [cmd.name]
    for params, arrow in ((cmd.inputs, False), (cmd.outputs, True)):
        if not params:
            continue
        if arrow:
            tokens.append("->")
        texts = [_param_text(p) for p in params]
        tokens += [t + "," for t in texts[:-1]] + [texts[-1]]
    return tokens


def _wrap_tokens(tokens: list[str], width: int, first: str, rest: str) -> list[str]:
    """Join tokens with spaces into lines of at most `width` columns where possible."""
    lines: list[str] = []
    line = first + tokens[0]
    for token in tokens[1:]:
        if len(line) + 1 + len(token) <= width:
            line += " " + token
        else:
            lines.append(line)
            line = rest + token
    lines.append(line)
    return lines


def format_signature(cmd: Command) -> str:
    """One line, e.g. `movePTPJointAbs jointPoints: JointPos [degree]` or
    `getSoftLimitCartesian -> xLimit: LimitValue [mm], ...`; just the name when
    the command has no parameters."""
    return " ".join(_signature_tokens(cmd))


def format_help(cmd: Command) -> str:
    """The text of `help NAME` (REPL) and `mci commands NAME`, at most 78 columns."""
    import textwrap

    width = 78
    lines = _wrap_tokens(_signature_tokens(cmd), width, "", "    ")
    lines += textwrap.wrap(cmd.summary, width)
    lines.append(f"{cmd.level} level, group {cmd.group} ({GROUPS[cmd.group][0]}).")
    lines.append(f"MCI revision: {REVISIONS[cmd.revision]}.")
    lines.append("")
    lines += textwrap.wrap(cmd.description, width, break_on_hyphens=False)
    lines.append("")
    params = [("in", p) for p in cmd.inputs] + [("out", p) for p in cmd.outputs]
    if params:
        lines.append("Parameters:")
        for direction, p in params:
            lines.append(f"  {direction:<4}{_param_text(p)}")
            lines += textwrap.wrap(p.description, width, initial_indent=" " * 8, subsequent_indent=" " * 8)
    else:
        lines.append("Parameters: none")
    lines.append("")
    lines.append("Return codes:")
    for code in cmd.returns:
        lines.append(f"  {code:<22}{RETURN_CODES[code]:>3}  {RETURN_CODE_MEANINGS[code]}")
    return "\n".join(lines)


def revision_note() -> tuple[str, str]:
    """Which revisions the commands are in, for the listings: two lines."""
    return (f"Every command is in both MCI revisions, {REVISIONS[BOTH_REVISIONS]},",
            f"except those marked {REVISIONS[JARA_ONLY]}.")


def format_listing() -> str:
    """What `mci commands` prints: the revision note, then per group a heading and two
    lines per command (signature; the JARA-only mark and the return-code names), at most
    100 columns."""
    width = 100
    blocks: list[str] = ["\n".join(revision_note())]
    for group, (title, note) in GROUPS.items():
        lines = _wrap_tokens(f"{title} ({group}): {note}".split(), width, "", "    ")
        for cmd in COMMANDS.values():
            if cmd.group != group:
                continue
            lines += _wrap_tokens(_signature_tokens(cmd), width, "  ", "      ")
            mark = [f"{REVISIONS[cmd.revision]};"] if cmd.revision != BOTH_REVISIONS else []
            lines += _wrap_tokens([*mark, "returns", *cmd.returns], width, "      ", "        ")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def markdown_reference() -> str:
    """docs/commands.md: every command, by group, with signature, description,
    parameter table and return codes."""
    out = [
        "# Command reference",
        "",
        "This page is generated from `mciscript/commands.py` by `markdown_reference()`, "
        "so change the table there and regenerate the page rather than editing it.",
        "",
        " ".join(revision_note()),
    ]
    for group, (title, note) in GROUPS.items():
        out += ["", f"## {title}", "", note]
        for cmd in COMMANDS.values():
            if cmd.group != group:
                continue
            out += ["", f"### {cmd.name}", "", f"`{format_signature(cmd)}`", ""]
            revision = f" MCI revision: {REVISIONS[cmd.revision]}." if cmd.revision != BOTH_REVISIONS else ""
            out += [f"{cmd.level} level.{revision} {cmd.summary}", "", cmd.description, ""]
            params = [("in", p) for p in cmd.inputs] + [("out", p) for p in cmd.outputs]
            if params:
                out += ["| Parameter | In/out | Type | Unit | Description |", "|---|---|---|---|---|"]
                for direction, p in params:
                    out.append(f"| `{p.name}` | {direction} | `{p.type}` | {p.unit or '-'} | {p.description} |")
            else:
                out.append("No parameters.")
            codes = ", ".join(f"`{code}` ({RETURN_CODES[code]})" for code in cmd.returns)
            out += ["", f"Return codes: {codes}."]
    return "\n".join(out) + "\n"
