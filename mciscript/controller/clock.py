"""Clocks: what makes time pass for the controller (CONTROLLER.md §2).

The interpreter's `wait`, `sync` and the end of a program go through a clock.
`SimulatedClock` advances the controller as fast as the machine allows, so a
program gives the same output every time; `LoopClock` is the wall clock of the
control loop, whose own process runs the cycles (`--realtime`, `--gui`, the
serial backend, the REPL). Both have the same methods: `now()`,
`wait(seconds)`, `sync(timeout)` and `drain()`.

A clock may have a time limit (`mci run --time-limit`): when time would have
to pass beyond it (a `wait` that ends later, a `sync` or the end of a program
with the arm still moving at the limit), the clock raises TimeLimitReached
once (the caller stops the arm and reports where the program was), then lets
time pass freely again so that the arm can brake to rest. Reaching the limit
exactly is not an error.
"""

from __future__ import annotations

import math

from mciscript.controller.controller import Controller
from mciscript.controller.settings import fmt
from mciscript.mcitypes import RID_OK, STATUS_ERR, VALUE_ERR, ReturnId

PAUSED = ReturnId(STATUS_ERR, "the arm is paused: resume before sync")
MAX_FAST_FORWARD = 10**9  # cycles: beyond every motion's length (the planner refuses those over 10 minutes)
_TIME_EPSILON = 1e-12  # simulated seconds left over from float rounding, not worth another step


def _check_duration(seconds: float) -> None:
    if not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f"cannot wait {seconds} s: the time must be a finite number, 0 or more")


def _check_timeout(timeout: float | None) -> ReturnId | None:
    if timeout is None or (math.isfinite(timeout) and timeout >= 0):
        return None
    return ReturnId(VALUE_ERR, f"sync timeout {fmt(timeout)} s must be a finite number, 0 or more")


def _timed_out(timeout: float, braking: bool | None) -> ReturnId:
    """braking: after a stop, the queue discarded, while the arm brakes to rest; None: not known
    (a remote arm, whose MCI does not tell)."""
    what = {True: "while the arm was still braking", False: "with motion still queued",
            None: "while the arm was still moving"}[braking]
    return ReturnId(STATUS_ERR, f"sync timed out after {fmt(timeout)} s {what}")


class TimeLimitReached(Exception):
    """The program's time passed the clock's time limit."""

    def __init__(self, limit: float):
        super().__init__(f"the time limit of {fmt(limit)} s is used up")
        self.limit = limit


class Clock:
    """The interface of every clock; sync and drain are written once here, on top
    of `now()`, `_step()` and `_pass_time(seconds)`."""

    controller: Controller
    time_limit: float = math.inf  # seconds of the program's time; see TimeLimitReached

    def _check_time_limit(self) -> None:
        if self.controller.now >= self.time_limit - _TIME_EPSILON:
            limit, self.time_limit = self.time_limit, math.inf  # once: the arm must be able to brake afterwards
            raise TimeLimitReached(limit)

    def _left_before_limit(self, seconds: float) -> float:
        return min(seconds, max(0.0, self.time_limit - self.controller.now))

    def now(self) -> float:
        raise NotImplementedError

    def _pass_time(self, seconds: float) -> None:
        raise NotImplementedError

    def _step(self) -> float:
        raise NotImplementedError

    def sync(self, timeout: float | None = None) -> ReturnId:
        """Let time pass until nothing is queued and the arm is at rest.

        OK at once when already idle (even while paused); STATUS_ERR while
        paused with motion queued, when `timeout` seconds pass first, or when
        an alarm is active (it stopped the arm and discarded the queue)."""
        problem = _check_timeout(timeout)
        if problem:
            return problem
        deadline = None if timeout is None else self.now() + timeout
        self._fast_forward(deadline)
        while not self.controller.is_idle():
            if self.controller.is_paused():
                return PAUSED
            step = self._step()
            if deadline is not None:
                remaining = deadline - self.now()
                if remaining <= _TIME_EPSILON:
                    return _timed_out(timeout, self.controller.is_stopping())
                step = min(step, remaining)
            self._pass_time(self._left_before_limit(step))
            if not self.controller.is_idle():
                self._check_time_limit()
        return self._after_sync()

    def _after_sync(self) -> ReturnId:
        alarms = self.controller.getActiveAlarm()[1]
        if alarms:  # the queue is empty because an alarm stopped the arm, not because it arrived
            return ReturnId(STATUS_ERR, f"an alarm is active ({alarms[0].description}): call clearAlarms first")
        return RID_OK

    def _fast_forward(self, deadline: float | None) -> None:
        """Where a clock can, run the whole cycles before the deadline and the time limit at once,
        up to the one at which the arm is idle; the step-by-step loop does the rest."""

    def drain(self) -> None:
        """The end of a program: let the queued motion finish; return at once while paused."""
        self._fast_forward(None)
        while not self.controller.is_idle() and not self.controller.is_paused():
            self._pass_time(self._left_before_limit(self._step()))
            if not self.controller.is_idle():
                self._check_time_limit()


class SimulatedClock(Clock):
    """Simulated time: statements take none, waiting advances the controller at once."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller

    def now(self) -> float:
        return self.controller.now

    def wait(self, seconds: float) -> None:
        """Advance the controller by `seconds` (ValueError if negative or not finite)."""
        _check_duration(seconds)
        left = self._left_before_limit(seconds)
        self.controller.advance(left)
        if seconds - left > _TIME_EPSILON:
            self._check_time_limit()

    def _pass_time(self, seconds: float) -> None:
        self.controller.advance(seconds)

    def _step(self) -> float:
        return self.controller.control_cycle

    def _fast_forward(self, deadline: float | None) -> None:
        # The same cycles, the same end time as the loop's one-cycle steps, without the loop: on
        # the grid of cycles each step of the loop runs exactly one cycle. The last whole cycle
        # before the deadline or the limit is left to the loop, which knows their edges.
        kernel = self.controller.kernel
        if not kernel.on_the_grid() or self.controller.is_paused():
            return
        end = min(math.inf if deadline is None else deadline, self.time_limit)
        cycle = self.controller.control_cycle
        most = math.inf if end == math.inf else math.floor((end - self.controller.now) / cycle) - 1
        if most > 0:
            kernel.run_until_idle(min(most, MAX_FAST_FORWARD))


class LoopClock(Clock):
    """The wall clock of the control loop (mciscript.controller.loop): the kernel's process
    keeps the time and runs the cycles; `wait`, `sync` and `drain` are answered by it when
    their time comes, and block here without spinning meanwhile. A simulating backend that
    cannot keep up runs in slow motion: its time is the simulation's."""

    def __init__(self, controller: Controller) -> None:
        self.controller = controller
        self.kernel = controller.kernel

    def now(self) -> float:
        return self.kernel.now

    def wait(self, seconds: float) -> None:
        """Let `seconds` pass (ValueError if negative or not finite)."""
        _check_duration(seconds)
        now = self.kernel.now
        left = min(seconds, max(0.0, self.time_limit - now))
        self.kernel.wait_until(now + left)
        if seconds - left > _TIME_EPSILON:
            self._check_time_limit()

    def sync(self, timeout: float | None = None) -> ReturnId:
        problem = _check_timeout(timeout)
        if problem:
            return problem
        timeout_at = math.inf if timeout is None else self.kernel.now + timeout
        outcome = self.kernel.sync(min(timeout_at, self.time_limit))
        if outcome == "paused":
            return PAUSED
        if outcome == "deadline":
            if timeout_at <= self.time_limit:
                return _timed_out(timeout, self.controller.is_stopping())
            self._check_time_limit()
        return self._after_sync()

    def drain(self) -> None:
        """The end of a program: let the queued motion finish; return at once while paused."""
        if self.kernel.sync(self.time_limit) == "deadline":
            self._check_time_limit()
