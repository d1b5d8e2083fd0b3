"""The controller: the 39 MCI commands, the state, the alarms and the settings.

This is the non-motion part (CONTROLLER.md §5, §6): servo, state bits,
alarms, pause/resume/stop, every setter and getter with its checks, and the
simulated time that a clock advances. Motion and gripper commands do their
state and argument checks and then return NOT_IMPLEMENTED; the motion queue is
here but stays empty until the planner arrives.

Besides the MCI methods, a clock uses `advance`, `now`, `is_idle` and
`is_paused`, and a backend reports alarms with `raise_alarm`.
"""

from __future__ import annotations

import math
from collections import deque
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
    STATE_ALARM,
    STATE_MOVING,
    STATE_PAUSED,
    STATE_QUEUE_FULL,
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
    ReturnId,
)
from mciscript.backends.base import Backend
from mciscript.backends.kinematic import KinematicBackend
from mciscript.controller.motion import ArmMotion, GripperMotion
from mciscript.controller.relative import compose_relative
from mciscript.profile import RobotProfile

if TYPE_CHECKING:
    from mciscript.planner.planner import Planner

SERVO_OFF = ReturnId(NOT_SV_ON_ERR, "servo is off: call servoON first")
# Alarm codes (Alarm.code): the vendor-specific part of the MCI, mciscript's own.
ALARM_TRACKING = 100
NO_GRIPPER = ReturnId(NOT_IMPLEMENTED, "this robot has no gripper")

# Control cycles are counted from time 0; a time within this fraction of a cycle
# of a cycle's start counts as reaching it (so that wait 0.1 ten times runs 1000 cycles).
_CYCLE_EPSILON = 1e-9


def _value_error(problem: str | None) -> ReturnId | None:
    return None if problem is None else ReturnId(VALUE_ERR, problem)


class Controller:
    """One arm's MCI controller, built from its robot profile."""

    def __init__(self, profile: RobotProfile, backend: Backend | None = None, planner: Planner | None = None) -> None:
        """planner: one made for this profile beforehand (it loads the robot model), or made when first needed."""
        self.profile = profile
        self.backend = backend if backend is not None else KinematicBackend(profile)
        self._settings = Settings.from_profile(profile)
        self._joints, self._gripper = self.backend.feedback()  # measured
        self._setpoint: tuple[float, ...] = tuple(self._joints)  # commanded
        self._gripper_setpoint = self._gripper
        self._servo_on = False
        self._servo_off_pending = False  # servoOFF while moving: off once the arm has braked
        self._paused = False
        self._alarms: list[Alarm] = []
        self._active: ArmMotion | GripperMotion | None = None  # the motion being executed
        self._queue: deque[ArmMotion | GripperMotion] = deque()  # waiting to start
        self._now = 0.0
        self._cycles_done = 0
        self._planner: Planner | None = planner
        # Observers (recording, movies): called after every control cycle, and when a motion starts.
        self.cycle_hooks: list = []
        self.motion_hooks: list = []

    # --- for clocks and backends (not MCI) -------------------------------------------

    @property
    def now(self) -> float:
        """Simulated time in seconds since the controller started."""
        return self._now

    @property
    def control_cycle(self) -> float:
        return self.profile.control_cycle

    @property
    def settings(self) -> Settings:
        """The current settings; a planner reads them when a motion is queued."""
        return self._settings

    def advance(self, seconds: float) -> None:
        """Let `seconds` of time pass, running every control cycle that falls in it."""
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"cannot advance the controller by {seconds} s")
        end = self._now + seconds
        cycle = self.control_cycle
        due = math.floor(end / cycle + _CYCLE_EPSILON)
        if abs(end - due * cycle) <= _CYCLE_EPSILON * cycle:
            end = due * cycle  # snap to the cycle: no drift from adding up many small steps
        while self._cycles_done < due:
            self._cycles_done += 1
            self._now = self._cycles_done * cycle  # what the cycle's observers see
            self._run_cycle()
        self._now = end

    def is_idle(self) -> bool:
        """Nothing queued and the arm at rest."""
        return not self._queue and self._active is None

    def is_paused(self) -> bool:
        return self._paused

    @property
    def _moving(self) -> bool:
        """Moving, or about to: a motion runs, or one is queued and will start at the next cycle."""
        active = self._active
        if active is not None:
            return active.started and not active.at_rest
        return bool(self._queue) and not self._paused and self._servo_on and not self._alarms

    def is_moving(self) -> bool:
        return self._moving

    @property
    def setpoint(self) -> tuple[float, ...]:
        """The joints commanded this cycle (degrees)."""
        return self._setpoint

    @property
    def joints(self) -> tuple[float, ...]:
        """The joints measured this cycle (degrees)."""
        return self._joints

    @property
    def gripper_opening(self) -> float:
        """The measured gripper opening (%)."""
        return self._gripper

    @property
    def gripper_setpoint(self) -> float:
        """The gripper opening commanded this cycle (%)."""
        return self._gripper_setpoint

    def control_point_pose(self) -> tuple[float, float, float, float, float, float]:
        """x, y, z (mm), roll, pitch, yaw (degrees) of the control point now."""
        m = self.planner.pose(self._joints, self._settings).carPos
        return (*m.translation, *m.rpy())

    def queue_length(self) -> int:
        """Motions queued and not finished, the one running included."""
        return len(self._queue) + (self._active is not None)

    @property
    def planner(self) -> Planner:
        """The planner, made when first needed (it loads the robot model)."""
        if self._planner is None:
            from mciscript.planner.planner import Planner

            self._planner = Planner(self.profile)
        return self._planner

    def raise_alarm(self, alarm: Alarm) -> None:
        """Stop the arm where it is (no braking along the path: something is wrong), discard
        the queue and list the alarm; motion commands give STATUS_ERR until clearAlarms."""
        self._queue.clear()
        self._active = None
        self._paused = False
        self._setpoint = tuple(self._joints)
        self._gripper_setpoint = self._gripper
        self._alarms.append(alarm)

    def _run_cycle(self) -> None:
        """One control cycle: advance the motion, command the backend, read it back."""
        dt = self.profile.control_cycle
        active = self._active
        if active is None and self._queue and not self._paused and self._servo_on and not self._alarms:
            active = self._active = self._queue.popleft()
            if active.is_gripper:
                active.start(self._gripper_setpoint)
            else:
                active.start()
            for hook in self.motion_hooks:
                hook(self)
        if active is not None:
            if active.is_gripper:
                self._gripper_setpoint = active.advance(dt)
            else:
                self._setpoint = active.advance(dt)
        self.backend.command(self._setpoint, self._gripper_setpoint)
        self.backend.step(dt)
        self._joints, self._gripper = self.backend.feedback()
        if active is not None:
            if active.is_gripper:
                active.observe(self._gripper, dt)
            if active.done:
                self._active = None
                if self._servo_off_pending:  # servoOFF while moving: off now that the arm has braked
                    self._servo_off_pending = False
                    self.backend.set_servo(False)
        for alarm in self.backend.poll_alarms():
            self.raise_alarm(alarm)
        self._check_tracking()
        for hook in self.cycle_hooks:
            hook(self)

    def _check_tracking(self) -> None:
        """An arm that lags its setpoint by more than the profile's bound raises an alarm."""
        bound = self.profile.planner.tracking_error_limit
        errors = [abs(a - b) for a, b in zip(self._joints, self._setpoint)]
        worst = max(errors)
        if worst > bound and not self._alarms:
            n = errors.index(worst) + 1
            self.raise_alarm(Alarm(ALARM_TRACKING, AlarmType.FAULT,
                                   f"tracking error: J{n} is {checks.fmt(worst)} degrees from its setpoint (bound {checks.fmt(bound)})"))

    def _discard_motion(self) -> None:
        """Stop, servo off and alarms end the motion and the queue, and with them a pause:
        nothing is left to resume. A moving arm brakes on its path first."""
        self._queue.clear()
        if self._active is not None:
            self._active.brake(stopping=True)
            if self._active.done:
                self._active = None
        self._gripper_setpoint = self._gripper  # the gripper stops where it is
        self._paused = False

    # --- queuing motions ----------------------------------------------------------------

    def _queued_end(self) -> tuple[float, ...]:
        """Where the next queued motion starts: the end of the last arm motion in the queue,
        or the commanded position when nothing is queued."""
        for motion in reversed(self._queue):
            if not motion.is_gripper:
                return motion.end_joints
        if self._active is not None and not self._active.is_gripper:
            return self._active.end_joints
        return self._setpoint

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
        self._queue.append(ArmMotion(plan))
        return RID_OK

    # --- shared checks of the queued commands ----------------------------------------

    def _refuse_motion(self) -> ReturnId | None:
        """Why a motion or gripper command cannot be accepted in this state, or None."""
        if not self._servo_on:
            return SERVO_OFF
        if self._alarms:
            alarm = self._alarms[0].description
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
            target = compose_relative(planner.pose(start, settings), carPoint) if relative else carPoint
            return (planner.linear if linear else planner.ptp_cartesian)(start, target, settings)

        return self._enqueue_plan(plan)

    def _queue_gripper_motion(self, ratio: int) -> ReturnId:
        refused = self._refuse_gripper() or self._queue_full()
        if refused:
            return refused
        self._queue.append(GripperMotion(float(ratio), self.profile.planner.gripper_speed))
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

    # --- Middle level: gripper --------------------------------------------------------

    def openGripper(self) -> ReturnId:
        return self._queue_gripper_motion(100)

    def closeGripper(self) -> ReturnId:
        return self._queue_gripper_motion(0)

    def moveGripper(self, angleRatio: int, /) -> ReturnId:
        # A bad ratio is reported before an alarm or a missing gripper; only the servo comes first.
        if not self._servo_on:
            return SERVO_OFF
        return _value_error(checks.check_gripper_ratio(angleRatio)) or self._queue_gripper_motion(angleRatio)

    # --- Middle level: pause, resume, stop --------------------------------------------

    def pause(self) -> ReturnId:
        self._paused = True
        if self._active is not None:
            self._active.brake(stopping=False)
        return RID_OK

    def resume(self) -> ReturnId:
        if not self._paused:
            return ReturnId(NG, "not paused")
        self._paused = False
        if self._active is not None:
            self._active.resume()
        return RID_OK

    def stop(self) -> ReturnId:
        self._discard_motion()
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
        if self._moving:
            return ReturnId(STATUS_ERR, "the control point cannot change while the arm is moving")
        return self._set(checks.check_control_point_offset(offset), control_point_offset=offset)

    # --- Middle level: feedback -------------------------------------------------------

    def getFeedbackPosCartesian(self) -> tuple[ReturnId, CarPosWithElbow | None]:
        return RID_OK, self.planner.pose(self._joints, self._settings)

    # --- Common level -----------------------------------------------------------------

    def servoON(self) -> ReturnId:
        hold = self.backend.set_servo(True)
        if hold is not None:  # a real arm: hold where it is, not where it was last told to be
            self._setpoint = tuple(hold)
        self._servo_on = True
        self._servo_off_pending = False
        return RID_OK

    def servoOFF(self) -> ReturnId:
        """A moving arm is stopped first (CONTROLLER.md §5): motion commands are refused at
        once, and the servo bit clears when the arm has braked to rest."""
        self._discard_motion()
        self._servo_on = False
        self._servo_off_pending = self._active is not None
        if not self._servo_off_pending:
            self.backend.set_servo(False)
        return RID_OK

    def getState(self) -> tuple[ReturnId, int]:
        return RID_OK, self._state_bits()

    def _state_bits(self) -> int:
        flags = (
            (self._servo_on or self._servo_off_pending, STATE_SERVO_ON),
            (self._moving, STATE_MOVING),
            (bool(self._alarms), STATE_ALARM),
            (self._queue_full() is not None, STATE_QUEUE_FULL),
            (self._paused, STATE_PAUSED),
        )
        return sum(bit for on, bit in flags if on)

    def getManipInfo(self) -> tuple[ReturnId, ManipInfo]:
        p = self.profile
        cycle_ms = max(1, round(p.control_cycle * 1000))
        return RID_OK, ManipInfo(p.manufacturer, p.model, p.axis_count, cycle_ms, p.gripper is not None)

    def clearAlarms(self) -> ReturnId:
        self._alarms.clear()
        return RID_OK

    def getActiveAlarm(self) -> tuple[ReturnId, tuple[Alarm, ...]]:
        return RID_OK, tuple(self._alarms)

    def getFeedbackPosJoint(self) -> tuple[ReturnId, tuple[float, ...]]:
        return RID_OK, self._joints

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
