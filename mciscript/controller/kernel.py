"""The motion kernel: what runs every control cycle, and nothing else.

It owns the backend and the queue of planned motions, and each cycle it
advances the running motion, commands the backend and reads it back, raises
alarms (the backend's, and a tracking error) and ends motions. Pause, resume,
stop and servo on/off change what the next cycle does. Planning, settings and
the MCI commands' checks are the Controller's; the kernel takes motions that
are already planned.

On simulated time the Controller holds a MotionKernel and a clock advances
it (`advance`), deterministically. On the wall clock a MotionKernel runs in
a process of its own at the profile's cycle (mciscript.controller.loop), and
the Controller talks to it through a KernelClient with the same methods.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections import deque
from collections.abc import Callable

from mciscript.controller.motion import ArmMotion, GripperMotion
from mciscript.controller.settings import fmt
from mciscript.mcitypes import (
    STATE_ALARM,
    STATE_MOVING,
    STATE_PAUSED,
    STATE_QUEUE_FULL,
    STATE_SERVO_ON,
    Alarm,
    AlarmType,
)

# Alarm codes (Alarm.code): the vendor-specific part of the MCI, mciscript's own.
ALARM_TRACKING = 100

# Control cycles are counted from time 0; a time within this fraction of a cycle
# of a cycle's start counts as reaching it (so that wait 0.1 ten times runs 1000 cycles).
_CYCLE_EPSILON = 1e-9

Motion = ArmMotion | GripperMotion


class MotionKernel:
    """The queued motions of one arm, run on its backend one control cycle at a time."""

    def __init__(self, profile, backend) -> None:
        self.profile = profile
        self.backend = backend
        self.joints, self.gripper = backend.feedback()  # measured
        self.setpoint: tuple[float, ...] = tuple(self.joints)  # commanded
        self.gripper_setpoint = self.gripper
        self.servo_on = False
        self.servo_off_pending = False  # servoOFF while moving: off once the arm has braked
        self.paused = False
        self.alarms: list[Alarm] = []
        self.active: Motion | None = None  # the motion being executed
        self.queue: deque[Motion] = deque()  # waiting to start
        self.now = 0.0
        self.cycles_done = 0
        # Called after every cycle, and when a motion starts (the Controller's observers);
        # observed() says whether anyone listens (cycles may be skipped when not).
        self.on_cycle: Callable[[], None] | None = None
        self.on_motion_start: Callable[[], None] | None = None
        self.observed: Callable[[], bool] = lambda: True
        # The setpoints of the last cycles, newest last, when the feedback trails them (the
        # tracking check compares it with those it may be answering).
        self._lag = backend.feedback_lag
        self._recent = deque((self.setpoint,) * (self._lag + 1), maxlen=self._lag + 1)

    # ---- time ---------------------------------------------------------------------------------

    def advance(self, seconds: float) -> None:
        """Simulated time: let `seconds` pass, running every control cycle that falls in it."""
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"cannot advance the controller by {seconds} s")
        end = self.now + seconds
        cycle = self.profile.control_cycle
        due = math.floor(end / cycle + _CYCLE_EPSILON)
        if abs(end - due * cycle) <= _CYCLE_EPSILON * cycle:
            end = due * cycle  # snap to the cycle: no drift from adding up many small steps
        self._run_cycles_to(due, cycle, until_idle=False)
        self.now = end

    def run_until_idle(self, most: int) -> None:
        """Simulated time: run up to `most` cycles, stopping after the one at which nothing is
        queued and the arm is at rest (or at once when that holds, or while paused). On the grid
        of cycles, as many one-cycle `advance` calls would."""
        cycle = self.profile.control_cycle
        self._run_cycles_to(self.cycles_done + most, cycle, until_idle=True)
        self.now = self.cycles_done * cycle

    def _run_cycles_to(self, last: int, cycle: float, until_idle: bool) -> None:
        """Run the cycles up to number `last`, quiet ones at once where nobody can tell."""
        skipping = not self.backend.needs_every_cycle and not self.observed()
        while self.cycles_done < last and not (until_idle and (self.is_idle() or self.paused)):
            if skipping and self._skip_quiet_cycles(last - self.cycles_done, cycle):
                continue
            self.cycles_done += 1
            self.now = self.cycles_done * cycle  # what the cycle's observers see
            self.run_cycle(cycle)

    def on_the_grid(self) -> bool:
        """Whether the time is that of the last cycle run (no part of a cycle has passed since)."""
        return self.now == self.cycles_done * self.profile.control_cycle

    def _skip_quiet_cycles(self, most: int, dt: float) -> bool:
        """Run, at once, the cycles ahead in which nothing but the setpoint changes (no motion
        starts or ends): the trajectory is evaluated once, where they end. Only for a backend
        that tracks exactly and with no observer, so nobody can tell; the motion's time adds
        up cycle by cycle as in run_cycle, so every value read afterwards is the same bit for
        bit. False when the next cycle must run in full."""
        active = self.active
        if active is None:
            if self.queue and not self.paused and self.servo_on and not self.alarms:
                return False  # a motion starts at the next cycle
            count = most
        elif active.is_gripper or active.law is None:
            return False
        elif active.at_rest:  # held by a pause until resume: nothing changes
            count = most
            active.t += dt * count
        else:
            count, t = _cycles_before(active.t, active.law.duration, dt, most)
            if count == 0:
                return False
            active.t = t
            active.state = active.law.at(t)
            self.setpoint = active.plan.path.joints_at(active.state[0])
            self.backend.command(self.setpoint, self.gripper_setpoint)
            self.joints, self.gripper = self.backend.feedback()
        self.cycles_done += count
        self.now = self.cycles_done * dt
        return True

    def run_cycle(self, dt: float) -> None:
        """One control cycle, dt after the last: advance the motion, command the backend, read it back."""
        active = self.active
        if active is None and self.queue and not self.paused and self.servo_on and not self.alarms:
            active = self.active = self.queue.popleft()
            if active.is_gripper:
                active.start(self.gripper_setpoint)
            else:
                active.start()
            if self.on_motion_start is not None:
                self.on_motion_start()
        if active is not None:
            if active.is_gripper:
                self.gripper_setpoint = active.advance(dt)
            else:
                self.setpoint = active.advance(dt)
        self.backend.command(self.setpoint, self.gripper_setpoint)
        if self._lag:
            self._recent.append(self.setpoint)
        self.backend.step(dt)
        self.joints, self.gripper = self.backend.feedback()
        if active is not None:
            if active.is_gripper:
                active.observe(self.gripper, dt)
            if active.done:
                self.active = None
                if self.servo_off_pending:  # servoOFF while moving: off now that the arm has braked
                    self.servo_off_pending = False
                    self.backend.set_servo(False)
        for alarm in self.backend.poll_alarms():
            self.raise_alarm(alarm)
        self._check_tracking()
        if self.on_cycle is not None:
            self.on_cycle()

    def _check_tracking(self) -> None:
        """An arm that lags its setpoint by more than the profile's bound raises an alarm.

        A reading taken right after a setpoint went out (the backend's feedback_lag cycles ago)
        may show the arm anywhere between that setpoint and the one before, depending on how
        soon it came: the error is the distance from that span. With no lag it is from the
        setpoint."""
        bound = self.profile.planner.tracking_error_limit
        if self._lag:
            recent = self._recent
            errors = [_outside(q, a, b) for q, a, b in zip(self.joints, recent[0], recent[1])]
        else:
            errors = [abs(a - b) for a, b in zip(self.joints, self.setpoint)]
        worst = max(errors)
        if worst > bound and not self.alarms:
            n = errors.index(worst) + 1
            self.raise_alarm(Alarm(ALARM_TRACKING, AlarmType.FAULT,
                                   f"tracking error: J{n} is {fmt(worst)} degrees from its setpoint (bound {fmt(bound)})"))

    # ---- what the Controller reads -------------------------------------------------------------

    def is_idle(self) -> bool:
        """Nothing queued and the arm at rest."""
        return not self.queue and self.active is None

    def is_paused(self) -> bool:
        return self.paused

    def is_moving(self) -> bool:
        """Moving, or about to: a motion runs, or one is queued and will start at the next cycle."""
        active = self.active
        if active is not None:
            return active.started and not active.at_rest
        return bool(self.queue) and not self.paused and self.servo_on and not self.alarms

    def queue_length(self) -> int:
        """Motions queued and not finished, the one running included."""
        return len(self.queue) + (self.active is not None)

    def is_stopping(self) -> bool:
        """Braking to rest after a stop (or servo off), the queue discarded."""
        return self.active is not None and self.active.stopping and not self.queue

    def queued_end(self) -> tuple[float, ...]:
        """Where the next queued motion starts: the end of the last arm motion in the queue,
        or the commanded position when nothing is queued."""
        for motion in reversed(self.queue):
            if not motion.is_gripper:
                return motion.end_joints
        if self.active is not None and not self.active.is_gripper:
            return self.active.end_joints
        return self.setpoint

    def state_bits(self) -> int:
        flags = (
            (self.servo_on or self.servo_off_pending, STATE_SERVO_ON),
            (self.is_moving(), STATE_MOVING),
            (bool(self.alarms), STATE_ALARM),
            (self.queue_length() >= self.profile.queue_capacity, STATE_QUEUE_FULL),
            (self.paused, STATE_PAUSED),
        )
        return sum(bit for on, bit in flags if on)

    # ---- what the Controller commands ---------------------------------------------------------

    def enqueue(self, motion: Motion) -> None:
        self.queue.append(motion)

    def raise_alarm(self, alarm: Alarm) -> None:
        """Stop the arm where it is (no braking along the path: something is wrong), discard
        the queue and list the alarm; motion commands give STATUS_ERR until clearAlarms."""
        self.queue.clear()
        self.active = None
        self.paused = False
        self._hold(tuple(self.joints))
        self.gripper_setpoint = self.gripper
        self.alarms.append(alarm)

    def _hold(self, joints: tuple[float, ...]) -> None:
        """Make joints the setpoint outside a cycle (the arm is told to stay where it is): the
        tracking check's earlier setpoints are forgotten."""
        self.setpoint = joints
        self._recent.extend((joints,) * len(self._recent))

    def clear_alarms(self) -> None:
        self.alarms.clear()

    def pause(self) -> None:
        self.paused = True
        if self.active is not None:
            self.active.brake(stopping=False)

    def resume(self) -> bool:
        """False when not paused."""
        if not self.paused:
            return False
        self.paused = False
        if self.active is not None:
            self.active.resume()
        return True

    def stop(self) -> None:
        """Stop, servo off and alarms end the motion and the queue, and with them a pause:
        nothing is left to resume. A moving arm brakes on its path first."""
        self.queue.clear()
        if self.active is not None:
            self.active.brake(stopping=True)
            if self.active.done:
                self.active = None
        self.gripper_setpoint = self.gripper  # the gripper stops where it is
        self.paused = False

    def servo(self, on: bool) -> None:
        if on:
            hold = self.backend.set_servo(True)
            if hold is not None:  # a real arm: hold where it is, not where it was last told to be
                self._hold(tuple(hold))
            self.servo_on = True
            self.servo_off_pending = False
            return
        self.stop()  # a moving arm is stopped first (CONTROLLER.md §5)
        self.servo_on = False
        self.servo_off_pending = self.active is not None
        if not self.servo_off_pending:
            self.backend.set_servo(False)

    def close(self) -> None:
        self.backend.close()


def _cycles_before(t: float, end: float, dt: float, most: int) -> tuple[int, float]:
    """(count, time) of the cycles, up to most, that a motion at time t runs before the one that
    reaches its end (which runs in full): the time added up cycle by cycle, as run_cycle adds it,
    so that it is the same to the bit, in one pass in C (itertools.accumulate)."""
    if not t + dt < end:
        return 0, t
    bound = min(most, int((end - t) / dt) + 2)  # more than enough: the rest is cut below
    times = list(itertools.accumulate(itertools.repeat(dt, bound), initial=t))
    count = bisect.bisect_left(times, end, 1) - 1  # the first time that reaches the end is not run
    return count, times[count]


def _outside(q: float, a: float, b: float) -> float:
    """How far q lies outside the span from a to b."""
    low, high = (a, b) if a <= b else (b, a)
    return low - q if q < low else q - high if q > high else 0.0
