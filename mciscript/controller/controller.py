"""The controller: the 44 MCI commands, the state, the alarms and the settings.

This is what the interpreter talks to (CONTROLLER.md §5, §6): every setter and
getter with its checks, the settings, and the motion commands, which are
checked and planned here and then handed to the motion kernel
(mciscript.controller.kernel) that runs them cycle by cycle. On simulated time
the kernel is an object of this process that a clock advances; on the wall
clock it is a process of its own (mciscript.controller.loop), reached through
a client with the same methods.

Besides the MCI methods, a clock uses `advance`, `now`, `is_idle` and
`is_paused`, and observers (recording, movies) register in `cycle_hooks` and
`motion_hooks`: they are called with an object that has `now`, `setpoint`,
`joints`, `gripper_opening`, `gripper_setpoint`, `getState()` and
`control_point_pose()` (the controller itself, or on the wall clock a view of
the cycle the kernel reported).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING, Any

from mciscript.controller import settings as checks
from mciscript.controller.settings import Settings
from mciscript.mcitypes import (
    FULL_MOTION_QUEUE_ERR,
    NG,
    NOT_IMPLEMENTED,
    NOT_SV_ON_ERR,
    RID_OK,
    STATUS_ERR,
    VALUE_ERR,
    Alarm,
    CarPosWithElbow,
    CartesianSpeed,
    HgMatrix,
    LimitValue,
    ManipInfo,
    ReturnId,
)
from mciscript.backends.base import Backend
from mciscript.backends.kinematic import KinematicBackend
from mciscript.controller.kernel import MotionKernel
from mciscript.controller.motion import ArmMotion, GripperMotion
from mciscript.controller.relative import compose_relative
from mciscript.profile import RobotProfile

if TYPE_CHECKING:
    from mciscript.planner.planner import Planner

SERVO_OFF = ReturnId(NOT_SV_ON_ERR, "servo is off: call servoON first")
NO_GRIPPER = ReturnId(NOT_IMPLEMENTED, "this robot has no gripper")


def _value_error(problem: str | None) -> ReturnId | None:
    return None if problem is None else ReturnId(VALUE_ERR, problem)


class Controller:
    """One arm's MCI controller, built from its robot profile."""

    def __init__(self, profile: RobotProfile, backend: Backend | None = None, planner: Planner | None = None,
                 *, kernel=None) -> None:
        """planner: one made for this profile beforehand (it loads the robot model), or made when first needed.
        kernel: the motion kernel to use (a KernelClient on the wall clock); by default one in this
        process on `backend` (the kinematic backend when none is given)."""
        self.profile = profile
        if kernel is None:
            kernel = MotionKernel(profile, backend if backend is not None else KinematicBackend(profile))
            kernel.on_cycle = self._cycle_done
            kernel.on_motion_start = self._motion_started
            kernel.observed = lambda: bool(self.cycle_hooks or self.motion_hooks)
        else:
            kernel.observers = self
        self.kernel = kernel
        self._settings = Settings.from_profile(profile)
        self._home = tuple(float(a) for a in profile.start)  # goHome's target until setHome
        self._planner: Planner | None = planner
        # Observers (recording, movies): called after every control cycle, and when a motion starts.
        self.cycle_hooks: list = []
        self.motion_hooks: list = []

    # --- for clocks, observers and the command line (not MCI) --------------------------

    @property
    def backend(self):
        """The backend (on the wall clock, a stand-in that forwards calls to the kernel's process)."""
        return self.kernel.backend

    def close(self) -> None:
        """Release the backend (and on the wall clock end the kernel's process)."""
        self.kernel.close()

    def deliver_cycles(self) -> None:
        """On the wall clock, hand the observers the cycles the kernel has reported so far (they
        get them while the program waits, and when this is called); on simulated time they
        already have them."""
        deliver = getattr(self.kernel, "deliver_pending", None)
        if deliver is not None:
            deliver()

    @property
    def now(self) -> float:
        """The controller's time in seconds since it started."""
        return self.kernel.now

    @property
    def control_cycle(self) -> float:
        return self.profile.control_cycle

    @property
    def settings(self) -> Settings:
        """The current settings; a planner reads them when a motion is queued."""
        return self._settings

    def advance(self, seconds: float) -> None:
        """Let `seconds` of simulated time pass, running every control cycle that falls in it."""
        self.kernel.advance(seconds)

    def is_idle(self) -> bool:
        """Nothing queued and the arm at rest."""
        return self.kernel.is_idle()

    def is_paused(self) -> bool:
        return self.kernel.is_paused()

    def is_moving(self) -> bool:
        return self.kernel.is_moving()

    @property
    def setpoint(self) -> tuple[float, ...]:
        """The joints commanded this cycle (degrees)."""
        return self.kernel.setpoint

    @property
    def joints(self) -> tuple[float, ...]:
        """The joints measured this cycle (degrees)."""
        return self.kernel.joints

    @property
    def gripper_opening(self) -> float:
        """The measured gripper opening (%)."""
        return self.kernel.gripper

    @property
    def gripper_setpoint(self) -> float:
        """The gripper opening commanded this cycle (%)."""
        return self.kernel.gripper_setpoint

    def control_point_pose(self, joints: tuple[float, ...] | None = None) -> tuple[float, float, float, float, float, float]:
        """x, y, z (mm), roll, pitch, yaw (degrees) of the control point now (or at these joints)."""
        m = self.planner.pose(self.joints if joints is None else joints, self._settings).carPos
        return (*m.translation, *m.rpy())

    def queue_length(self) -> int:
        """Motions queued and not finished, the one running included."""
        return self.kernel.queue_length()

    def is_stopping(self) -> bool:
        """Braking to rest after a stop (or servo off), the queue discarded."""
        return self.kernel.is_stopping()

    @property
    def planner(self) -> Planner:
        """The planner, made when first needed (it loads the robot model)."""
        if self._planner is None:
            from mciscript.planner.planner import Planner

            self._planner = Planner(self.profile)
        return self._planner

    def raise_alarm(self, alarm: Alarm) -> None:
        """Stop the arm where it is, discard the queue and list the alarm (see MotionKernel.raise_alarm)."""
        self.kernel.raise_alarm(alarm)

    def _cycle_done(self, view=None) -> None:
        for hook in self.cycle_hooks:
            hook(self if view is None else view)

    def _motion_started(self, view=None) -> None:
        for hook in self.motion_hooks:
            hook(self if view is None else view)

    # --- queuing motions ----------------------------------------------------------------

    def _queued_end(self) -> tuple[float, ...]:
        """Where the next queued motion starts (see MotionKernel.queued_end)."""
        return self.kernel.queued_end()

    def _queue_full(self) -> ReturnId | None:
        if self.queue_length() >= self.profile.queue_capacity:
            return ReturnId(FULL_MOTION_QUEUE_ERR, f"the motion queue is full ({self.profile.queue_capacity} motions)")
        return None

    def _enqueue_plan(self, plan_motion) -> ReturnId:
        """Plan with the settings in force now and queue; a refused plan is VALUE_ERR."""
        from mciscript.planner.planner import PlanError

        full = self._queue_full()
        if full:
            return full
        try:
            plan = plan_motion(self.planner, self._queued_end(), self._settings)
        except PlanError as e:
            return ReturnId(VALUE_ERR, str(e))
        self.kernel.enqueue(ArmMotion(plan))
        return RID_OK

    # --- shared checks of the queued commands ----------------------------------------

    def _refuse_motion(self) -> ReturnId | None:
        """Why a motion or gripper command cannot be accepted in this state, or None."""
        if not self.kernel.servo_on:
            return SERVO_OFF
        alarms = self.kernel.alarms
        if alarms:
            alarm = alarms[0].description
            return ReturnId(STATUS_ERR, f"an alarm is active ({alarm}): call clearAlarms first")
        return None

    def _refuse_gripper(self) -> ReturnId | None:
        return self._refuse_motion() or (None if self.profile.gripper else NO_GRIPPER)

    def _queue_joint_motion(self, command: str, jointPoints: tuple, relative: bool) -> ReturnId:
        refused = self._refuse_motion() or _value_error(
            checks.check_joint_target(command, jointPoints, self.profile.axis_count)
        )
        if refused:
            return refused

        def plan(planner: Planner, start, settings):
            target = tuple(a + b for a, b in zip(start, jointPoints)) if relative else tuple(jointPoints)
            return planner.ptp_joint(start, target, settings)

        return self._enqueue_plan(plan)

    def _queue_cartesian_motion(self, carPoint: CarPosWithElbow, relative: bool, linear: bool) -> ReturnId:
        refused = self._refuse_motion() or _value_error(checks.check_pose(carPoint))
        if refused:
            return refused

        def plan(planner: Planner, start, settings):
            target = compose_relative(planner.relative_start(start, settings), carPoint) if relative else carPoint
            return (planner.linear if linear else planner.ptp_cartesian)(start, target, settings)

        return self._enqueue_plan(plan)

    def _queue_circular_motion(self, carPointR: CarPosWithElbow, carPointT: CarPosWithElbow, relative: bool) -> ReturnId:
        refused = self._refuse_motion() or _value_error(
            checks.check_pose(carPointR, "via pose (carPointR)") or checks.check_pose(carPointT)
        )
        if refused:
            return refused

        def plan(planner: Planner, start, settings):
            from mciscript.planner.circular import plan_circular  # the planner loads Pinocchio: not at start-up

            via, target = carPointR, carPointT
            if relative:
                start_pose = planner.relative_start(start, settings)
                via, target = compose_relative(start_pose, via), compose_relative(start_pose, target)
            return plan_circular(planner, start, via, target, settings)

        return self._enqueue_plan(plan)

    def _queue_gripper_motion(self, ratio: int) -> ReturnId:
        refused = self._refuse_gripper() or self._queue_full()
        if refused:
            return refused
        self.kernel.enqueue(GripperMotion(float(ratio), self.profile.planner.gripper_speed))
        return RID_OK

    def _set(self, problem: str | None, **changes: Any) -> ReturnId:
        """Apply a setter's changes when its check found no problem."""
        if problem is not None:
            return ReturnId(VALUE_ERR, problem)
        self._settings = replace(self._settings, **changes)
        return RID_OK

    # --- Middle level: motion ---------------------------------------------------------

    def movePTPJointAbs(self, jointPoints: tuple[float, ...], /) -> ReturnId:
        return self._queue_joint_motion("movePTPJointAbs", jointPoints, relative=False)

    def movePTPJointRel(self, jointPoints: tuple[float, ...], /) -> ReturnId:
        return self._queue_joint_motion("movePTPJointRel", jointPoints, relative=True)

    def movePTPCartesianAbs(self, carPoint: CarPosWithElbow, /) -> ReturnId:
        return self._queue_cartesian_motion(carPoint, relative=False, linear=False)

    def movePTPCartesianRel(self, carPoint: CarPosWithElbow, /) -> ReturnId:
        return self._queue_cartesian_motion(carPoint, relative=True, linear=False)

    def moveLinearCartesianAbs(self, carPoint: CarPosWithElbow, /) -> ReturnId:
        return self._queue_cartesian_motion(carPoint, relative=False, linear=True)

    def moveLinearCartesianRel(self, carPoint: CarPosWithElbow, /) -> ReturnId:
        return self._queue_cartesian_motion(carPoint, relative=True, linear=True)

    # --- Middle level, JARA revision only: circular moves and home -------------------

    def moveCircularCartesianAbs(self, carPointR: CarPosWithElbow, carPointT: CarPosWithElbow, /) -> ReturnId:
        return self._queue_circular_motion(carPointR, carPointT, relative=False)

    def moveCircularCartesianRel(self, carPointR: CarPosWithElbow, carPointT: CarPosWithElbow, /) -> ReturnId:
        return self._queue_circular_motion(carPointR, carPointT, relative=True)

    def setHome(self, jointPoint: tuple[float, ...], /) -> ReturnId:
        problem = checks.check_home(jointPoint, self._settings.soft_limit_joint)
        if problem is not None:
            return ReturnId(VALUE_ERR, problem)
        self._home = tuple(float(a) for a in jointPoint)
        return RID_OK

    def getHome(self) -> tuple[ReturnId, tuple[float, ...]]:
        return RID_OK, self._home

    def goHome(self) -> ReturnId:
        return self._queue_joint_motion("goHome", self._home, relative=False)

    # --- Middle level: gripper --------------------------------------------------------

    def openGripper(self) -> ReturnId:
        return self._queue_gripper_motion(100)

    def closeGripper(self) -> ReturnId:
        return self._queue_gripper_motion(0)

    def moveGripper(self, angleRatio: int, /) -> ReturnId:
        # A bad ratio is reported before an alarm or a missing gripper; only the servo comes first.
        if not self.kernel.servo_on:
            return SERVO_OFF
        return _value_error(checks.check_gripper_ratio(angleRatio)) or self._queue_gripper_motion(angleRatio)

    # --- Middle level: pause, resume, stop --------------------------------------------

    def pause(self) -> ReturnId:
        self.kernel.pause()
        return RID_OK

    def resume(self) -> ReturnId:
        return RID_OK if self.kernel.resume() else ReturnId(NG, "not paused")

    def stop(self) -> ReturnId:
        self.kernel.stop()
        return RID_OK

    # --- Middle level: settings -------------------------------------------------------

    def setSpeedJoint(self, spdRatio: int, /) -> ReturnId:
        return self._set(checks.check_speed_ratio(spdRatio), speed_ratio_joint=_whole(spdRatio))

    def setSpeedCartesian(self, spdRatio: int, /) -> ReturnId:
        return self._set(checks.check_speed_ratio(spdRatio), speed_ratio_cartesian=_whole(spdRatio))

    def setMaxSpeedJoint(self, speed: tuple[float, ...], /) -> ReturnId:
        problem = checks.check_max_speed_joint(speed, self.profile)
        return self._set(problem, max_speed_joint=_floats(speed))

    def getMaxSpeedJoint(self) -> tuple[ReturnId, tuple[float, ...]]:
        return RID_OK, self._settings.max_speed_joint

    def setMaxSpeedCartesian(self, speed: CartesianSpeed, /) -> ReturnId:
        return self._set(checks.check_max_speed_cartesian(speed), max_speed_cartesian=speed)

    def getMaxSpeedCartesian(self) -> tuple[ReturnId, CartesianSpeed]:
        return RID_OK, self._settings.max_speed_cartesian

    def setAccelTimeJoint(self, aclTime: float, /) -> ReturnId:
        problem = checks.check_accel_time(aclTime, self._settings.min_accel_time_joint)
        return self._set(problem, accel_time_joint=aclTime)

    def setAccelTimeCartesian(self, aclTime: float, /) -> ReturnId:
        problem = checks.check_accel_time(aclTime, self._settings.min_accel_time_cartesian)
        return self._set(problem, accel_time_cartesian=aclTime)

    def setMinAccelTimeJoint(self, aclTime: float, /) -> ReturnId:
        problem = checks.check_min_accel_time(aclTime)
        if problem:
            return ReturnId(VALUE_ERR, problem)
        accel = max(self._settings.accel_time_joint, aclTime)
        return self._set(None, min_accel_time_joint=aclTime, accel_time_joint=accel)

    def setMinAccelTimeCartesian(self, aclTime: float, /) -> ReturnId:
        problem = checks.check_min_accel_time(aclTime)
        if problem:
            return ReturnId(VALUE_ERR, problem)
        accel = max(self._settings.accel_time_cartesian, aclTime)
        return self._set(None, min_accel_time_cartesian=aclTime, accel_time_cartesian=accel)

    def getMinAccelTimeJoint(self) -> tuple[ReturnId, float]:
        return RID_OK, self._settings.min_accel_time_joint

    def getMinAccelTimeCartesian(self) -> tuple[ReturnId, float]:
        return RID_OK, self._settings.min_accel_time_cartesian

    def setSoftLimitCartesian(
        self, xLimit: LimitValue, yLimit: LimitValue, zLimit: LimitValue, /
    ) -> ReturnId:
        limits = (xLimit, yLimit, zLimit)
        return self._set(checks.check_soft_limit_cartesian(limits), soft_limit_cartesian=limits)

    def getSoftLimitCartesian(self) -> tuple[ReturnId, LimitValue, LimitValue, LimitValue]:
        return (RID_OK, *self._settings.soft_limit_cartesian)

    def setBaseOffset(self, offset: HgMatrix, /) -> ReturnId:
        return self._set(checks.check_base_offset(offset), base_offset=offset)

    def getBaseOffset(self) -> tuple[ReturnId, HgMatrix]:
        return RID_OK, self._settings.base_offset

    def setControlPointOffset(self, offset: HgMatrix, /) -> ReturnId:
        if self.kernel.is_moving():
            return ReturnId(STATUS_ERR, "the control point cannot change while the arm is moving")
        if not self.kernel.is_idle():  # paused: the motion held was planned for the control point as it is
            return ReturnId(STATUS_ERR, "the control point cannot change while a paused motion waits (resume or stop first)")
        return self._set(checks.check_control_point_offset(offset), control_point_offset=offset)

    # --- Middle level: feedback -------------------------------------------------------

    def getFeedbackPosCartesian(self) -> tuple[ReturnId, CarPosWithElbow | None]:
        return RID_OK, self.planner.pose(self.kernel.joints, self._settings)

    # --- Common level -----------------------------------------------------------------

    def servoON(self) -> ReturnId:
        self.kernel.servo(True)
        return RID_OK

    def servoOFF(self) -> ReturnId:
        """A moving arm is stopped first (CONTROLLER.md §5): motion commands are refused at
        once, and the servo bit clears when the arm has braked to rest."""
        self.kernel.servo(False)
        return RID_OK

    def getState(self) -> tuple[ReturnId, int]:
        return RID_OK, self.kernel.state_bits()

    def getManipInfo(self) -> tuple[ReturnId, ManipInfo]:
        p = self.profile
        cycle_ms = max(1, round(p.control_cycle * 1000))
        return RID_OK, ManipInfo(p.manufacturer, p.model, p.axis_count, cycle_ms, p.gripper is not None)

    def clearAlarms(self) -> ReturnId:
        self.kernel.clear_alarms()
        return RID_OK

    def getActiveAlarm(self) -> tuple[ReturnId, tuple[Alarm, ...]]:
        return RID_OK, tuple(self.kernel.alarms)

    def getFeedbackPosJoint(self) -> tuple[ReturnId, tuple[float, ...]]:
        return RID_OK, self.kernel.joints

    def setSoftLimitJoint(self, softLimit: tuple[LimitValue, ...], /) -> ReturnId:
        problem = checks.check_soft_limit_joint(softLimit, self.profile)
        return self._set(problem, soft_limit_joint=tuple(softLimit))

    def getSoftLimitJoint(self) -> tuple[ReturnId, tuple[LimitValue, ...]]:
        return RID_OK, self._settings.soft_limit_joint


def _whole(value: Any) -> Any:
    """A whole-number float (100.0) as an int; anything else unchanged (the check refuses it)."""
    return int(value) if isinstance(value, float) and value.is_integer() else value


def _floats(values: Any) -> Any:
    try:
        return tuple(float(v) for v in values)
    except (TypeError, ValueError, OverflowError):
        return values  # refused by the check anyway
