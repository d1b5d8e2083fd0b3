"""The control loop: the motion kernel in a process of its own, on the wall clock.

Whenever time is the wall clock's (the serial backend, `--realtime`, `--gui`,
`mci repl`), the backend belongs to a child process that runs a MotionKernel
at the profile's control cycle, whatever the interpreter, the planner or the
prompt is doing: they run in the parent, in another process, so neither the
GIL nor a long planning call can delay a cycle. The parent's Controller
plans motions and sends them, already planned, to the kernel; it reads state
and sends pause, stop and servo commands, each a request answered between two
cycles. Why a process and not a thread: docs/controller.md, "The control loop".

The protocol, over one socket pair (multiprocessing Connections, pickled tuples):
- parent to kernel: (seq, operation, args); operations are in `_Loop.OPERATIONS`;
- kernel to parent: ("reply", seq, ok, value), or ("samples", [...]) with the
  cycles the parent's observers (a --record, a --movie) have not seen yet.
`wait_until` and `sync` (also the end of a program's drain) are answered when
their condition holds, not at once. In the parent a thread takes every message
as it comes; the program waits for its answer in short sleeps on a condition,
so Ctrl-C interrupts it at once.

Each cycle's setpoint is the trajectory at the moment the cycle runs: a late
cycle evaluates the path at its own time, so it never makes a step in the path.
A backend that integrates physics (the simulator) instead runs every missed
cycle, up to MAX_BACKLOG, so that the simulation stays stepped at its rate.

When the parent goes away (killed with SIGKILL, say), the kernel sees the
socket close, brakes the arm on its path, closes the backend and ends; if the
kernel is killed too, the servos' own Bus Watchdog stops them (docs/serial.md).
"""

from __future__ import annotations

import gc
import math
import os
import select
import signal
import time
import threading
import traceback
from collections import deque
from collections.abc import Callable
from multiprocessing import Pipe
from multiprocessing.connection import Connection

from mciscript.controller.kernel import MotionKernel
from mciscript.errors import BackendError
from mciscript.mcitypes import RID_OK

MAX_BACKLOG = 0.2  # s of physics a simulating backend makes up at once; beyond it the run is in slow motion
SAMPLE_PUSH_PERIOD = 0.05  # s between pushes of observed cycles while the parent waits
REALTIME_PRIORITY = 10  # SCHED_FIFO 1..99: above ordinary programs, below the kernel's own threads
FAILED_POLL = 0.5  # s between looks at whether the parent is still there, once the backend failed
# s a request that is answered between two cycles may take: far beyond any cycle (a servo that does
# not answer costs its retries, at most 3 s), so only a loop that is stuck runs into it.
REPLY_TIMEOUT = 30.0
_WAITS = frozenset({"wait_until", "sync"})
_WAKE_UP = 0.25  # s: the longest a wait for a reply sleeps at once
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_SELECT_LIMIT = 1024  # FD_SETSIZE on Linux and macOS: select() takes only descriptors below it


class LoopEnded(BackendError):
    """The kernel's process is gone (killed, or crashed)."""


# ---- the parent's side --------------------------------------------------------------------------


class KernelClient:
    """The Controller's kernel when the kernel runs in its own process: the same methods as a
    MotionKernel, each one request. `observers` (set by the Controller) gets the cycles the
    kernel reports, when it has hooks to call."""

    def __init__(self, profile, open_backend: Callable[[], object]) -> None:
        """Start the kernel's process, which opens the backend with open_backend(); BackendError
        (with the backend's own message) when it cannot."""
        self.profile = profile
        self.observers = None
        self._observing = False
        self._seq = 0
        self._replies: dict[int, tuple[bool, object]] = {}
        self._abandoned: set[int] = set()
        self._pending: deque[Sample] = deque()  # cycles reported and not yet given to the observers
        self._waiting = self._delivering = False
        self._closed = False
        parent_end, child_end = Pipe(duplex=True)
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:  # the kernel's process: it never returns from here
            parent_end.close()
            for other in _PARENT_ENDS:  # another loop's: held here, its kernel would never see its parent go
                other.close()
            _kernel_process(child_end, profile, open_backend, parent)
        child_end.close()
        _PARENT_ENDS.add(parent_end)
        self._conn, self.pid = parent_end, pid
        # A thread takes every message as it comes, so the loop never waits to send one (its
        # reports of the cycles go out as they happen, whatever this process is doing).
        self._arrived = threading.Condition()
        self._ended: str | None = None  # why no more messages will come
        self._messages = threading.Thread(target=self._take_messages, name="control loop messages", daemon=True)
        self._messages.start()
        try:
            ok, value = self._receive_reply(0)
        except BaseException:  # the loop crashed while it started
            self._reap()
            raise
        if not ok:
            self._reap()
            raise BackendError(value)
        self.t0 = value
        self.backend = BackendStandIn(self)

    # ---- requests ---------------------------------------------------------------------

    def _call(self, operation: str, *args):
        """Send one request and return its answer; observed cycles that arrive meanwhile go
        to the observers. BackendError when the backend failed in the kernel."""
        if self._closed:
            raise LoopEnded("the control loop has ended")
        wanted = self._wants_samples()
        if wanted != self._observing:
            self._observing = wanted
            self._send(("observe", (wanted,)))
        self._seq += 1
        seq = self._seq
        waiting = operation in ("wait_until", "sync") and not self._waiting
        try:
            if waiting:
                self._waiting = True
                self.deliver_pending()  # inside the try: a Ctrl-C in an observer must not leave _waiting set
            self._send((operation, args), seq)
            ok, value = self._receive_reply(seq, None if waiting or operation in _WAITS else REPLY_TIMEOUT)
        finally:
            if waiting:
                self._waiting = False
        if not ok:
            kind, message = value
            if kind == "backend":
                raise BackendError(message)
            raise RuntimeError(f"the control loop failed:\n{message}")
        return value

    def _wants_samples(self) -> bool:
        observers = self.observers
        return observers is not None and bool(observers.cycle_hooks or observers.motion_hooks)

    def _send(self, request, seq: int = 0) -> None:
        operation, args = request
        with _signals_held():  # a Ctrl-C must not cut a message in half
            try:
                self._conn.send((seq, operation, args))
            except OSError:
                raise LoopEnded("the control loop ended unexpectedly") from None

    def _receive_reply(self, seq: int, timeout: float | None = None) -> tuple[bool, object]:
        """The answer to request seq; while the program waits, the cycles reported meanwhile go to
        the observers. A request left by an exception (Ctrl-C in a sync) is given up: its answer
        is dropped when it comes."""
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while True:
                with self._arrived:
                    if seq in self._replies:
                        return self._replies.pop(seq)
                    if self._ended is not None:
                        self._closed = True
                        raise (LoopEnded if self._ended == "" else RuntimeError)(self._ended or "the control loop ended unexpectedly")
                    if not (self._waiting and self._pending):
                        left = _WAKE_UP if deadline is None else min(_WAKE_UP, deadline - time.monotonic())
                        if left <= 0:
                            self._give_up()
                        self._arrived.wait(left)  # in short waits: a Ctrl-C gets through at once
                if self._waiting and self._pending:
                    self.deliver_pending()
        except BaseException:
            with self._arrived:
                if self._replies.pop(seq, None) is None:
                    self._abandoned.add(seq)
            raise

    def _take_messages(self) -> None:
        """The message thread: replies and reports, filed as they come."""
        while True:
            try:
                message = self._conn.recv()
            except (EOFError, OSError, TypeError, ValueError):  # the loop ended, or close() closed the socket
                message = ("ended", "")
            with self._arrived:
                kind = message[0]
                if kind == "samples":
                    self._pending.extend(message[1])
                elif kind in ("ended", "crash"):
                    self._ended = "" if kind == "ended" else f"the control loop failed:\n{message[1]}"
                else:
                    _, got, ok, value = message
                    if got in self._abandoned:
                        self._abandoned.discard(got)
                    else:
                        self._replies[got] = (ok, value)
                self._arrived.notify_all()
            if kind in ("ended", "crash"):
                return

    def _give_up(self) -> None:
        """The loop does not answer: end it, so that nothing waits on it for ever (the servos'
        Bus Watchdog stops a real arm), and say so."""
        self._closed = True
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._reap()
        raise LoopEnded(f"the control loop did not answer for {REPLY_TIMEOUT:g} s and was ended")

    def deliver_pending(self) -> None:
        """Hand the cycles reported so far to the observers. This happens while the parent waits
        (wait, sync, the end of a program) and when asked, never in the middle of another call,
        so an observer's own calls (a recorder reading the pose) do not interleave with them."""
        observers = self.observers
        if self._delivering or observers is None:
            return
        self._delivering = True
        try:
            while self._pending:
                sample = self._pending.popleft()
                view = CycleView(observers, sample)
                if sample.started:
                    observers._motion_started(view)
                observers._cycle_done(view)
        finally:
            self._delivering = False

    # ---- what a MotionKernel has --------------------------------------------------------

    @property
    def now(self) -> float:
        return self._call("now")

    joints = property(lambda self: self._call("get", "joints"))
    gripper = property(lambda self: self._call("get", "gripper"))
    setpoint = property(lambda self: self._call("get", "setpoint"))
    gripper_setpoint = property(lambda self: self._call("get", "gripper_setpoint"))
    servo_on = property(lambda self: self._call("get", "servo_on"))
    alarms = property(lambda self: self._call("get", "alarms"))

    def advance(self, seconds: float) -> None:
        raise RuntimeError("the control loop runs on the wall clock: time is not advanced by hand")

    def is_idle(self) -> bool:
        return self._call("is_idle")

    def is_paused(self) -> bool:
        return self._call("is_paused")

    def is_moving(self) -> bool:
        return self._call("is_moving")

    def queue_length(self) -> int:
        return self._call("queue_length")

    def is_stopping(self) -> bool:
        return self._call("is_stopping")

    def queued_end(self) -> tuple[float, ...]:
        return self._call("queued_end")

    def state_bits(self) -> int:
        return self._call("state_bits")

    def enqueue(self, motion) -> None:
        self._call("enqueue", motion)

    def raise_alarm(self, alarm) -> None:
        self._call("raise_alarm", alarm)

    def clear_alarms(self) -> None:
        self._call("clear_alarms")

    def pause(self) -> None:
        self._call("pause")

    def resume(self) -> bool:
        return self._call("resume")

    def stop(self) -> None:
        self._call("stop")

    def servo(self, on: bool) -> None:
        self._call("servo", on)

    # ---- waiting, answered by the kernel when the time comes ---------------------------------

    def wait_until(self, t: float) -> None:
        """Return when the kernel's time reaches t."""
        self._call("wait_until", t)

    def sync(self, deadline: float) -> str:
        """Return when the arm is idle ("idle"), paused with motion queued ("paused") or the
        kernel's time reaches the deadline ("deadline")."""
        return self._call("sync", deadline)

    # ---- the end ---------------------------------------------------------------------------

    def close(self) -> None:
        """Close the backend in the kernel's process and end it. Safe to call twice."""
        if self._closed:
            self._reap()
            return
        self.observers = None  # the outputs are finished: the last cycles reported are not theirs any more
        self._waiting = False
        try:
            self._call("close")
        except BackendError:
            pass
        finally:
            self._closed = True
            self._messages.join(REPLY_TIMEOUT)  # the loop's end of the socket closes as it exits
            _PARENT_ENDS.discard(self._conn)
            self._conn.close()
            self._reap()

    def _reap(self) -> None:
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass


class BackendStandIn:
    """The backend as the parent sees it: its name and profile, and its other methods (render,
    box_positions) called in the kernel's process."""

    def __init__(self, client: KernelClient):
        self._client = client
        self.profile = client.profile

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        is_method, value = self._client._call("backend_attribute", name)
        if not is_method:
            return value
        return lambda *args, **kwargs: self._client._call("backend_call", name, args, kwargs)

    def close(self) -> None:
        self._client.close()


class CycleView:
    """One control cycle as the kernel reported it, for the observers' hooks (the same names
    as the Controller's)."""

    def __init__(self, controller, sample: Sample):
        self._controller = controller
        self._sample = sample
        self.profile = controller.profile
        self.now = sample.now
        self.setpoint = sample.setpoint
        self.joints = sample.joints
        self.gripper_setpoint = sample.gripper_setpoint
        self.gripper_opening = sample.gripper

    def getState(self):
        return RID_OK, self._sample.state

    def control_point_pose(self):
        return self._controller.control_point_pose(self.joints)


class Sample:
    __slots__ = ("now", "setpoint", "joints", "gripper_setpoint", "gripper", "state", "started")

    def __init__(self, kernel: MotionKernel, started: bool):
        self.now = kernel.now
        self.setpoint = kernel.setpoint
        self.joints = kernel.joints
        self.gripper_setpoint = kernel.gripper_setpoint
        self.gripper = kernel.gripper
        self.state = kernel.state_bits()
        self.started = started

    def __getstate__(self):
        return tuple(getattr(self, name) for name in self.__slots__)

    def __setstate__(self, state):
        for name, value in zip(self.__slots__, state):
            setattr(self, name, value)


_PARENT_ENDS: set[Connection] = set()  # the parent's ends of the loops that run: none is left open in a kernel


class _signals_held:
    """Ctrl-C and SIGTERM are held back (and delivered after) while one message is sent or read."""

    def __enter__(self):
        self._old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)

    def __exit__(self, *exc):
        signal.pthread_sigmask(signal.SIG_SETMASK, self._old)


# ---- the kernel's process ----------------------------------------------------------------------


def _kernel_process(conn: Connection, profile, open_backend, parent: int) -> None:
    """The child after the fork: open the backend, run the loop, and end without returning into
    the parent's code (no atexit handlers, no flushing of the parent's buffers)."""
    code = 0
    # Everything inherited from the parent (the interpreter, the models, a REPL's history) is
    # set aside from the collector: a full collection would otherwise walk it all, a pause of
    # milliseconds in the middle of the cycles, growing with whatever the parent held.
    gc.freeze()
    try:
        # The parent decides: it stops the arm and then closes the loop. A hang-up (the terminal
        # closed) or a quit ends the parent at once; the loop, left alone, brakes the arm.
        for sig in (*_SIGNALS, signal.SIGHUP, signal.SIGQUIT):
            signal.signal(sig, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_SETMASK, set())
        try:
            backend = open_backend()
        except BackendError as e:
            conn.send(("reply", 0, False, str(e)))
            return
        _raise_priority(real_time=not getattr(backend, "physics_steps", False))
        loop = _Loop(MotionKernel(profile, backend), conn, parent)
        conn.send(("reply", 0, True, loop.t0))
        loop.run()
    except BaseException:  # noqa: BLE001 - a bug here must not run the parent's code in this process
        code = 70
        try:
            conn.send(("crash", traceback.format_exc()))
        except Exception:  # noqa: BLE001 - the parent is gone too
            pass
    finally:
        os._exit(code)


def _raise_priority(real_time: bool) -> None:
    """Run before the interpreter's process and other programs when they want the CPU too, as far
    as the system allows: a real-time priority (SCHED_FIFO, as robot controllers run their loops),
    or else a higher nice level, or else the normal one (both need privileges). The loop sleeps
    between cycles, and Linux keeps a share of each core for other processes all the same.

    A loop that integrates physics (the simulator) takes the higher nice level only: when late it
    runs every missed cycle at once (up to MAX_BACKLOG of physics), a stretch of CPU that at a
    real-time priority would hold a core from everything else, other programs' real-time loops
    (a real arm's) included; at nice -10 it still runs before the planner when both want a core."""
    if real_time:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(REALTIME_PRIORITY))
            return
        except (OSError, AttributeError):
            pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
    except OSError:
        pass


class _Loop:
    """The kernel's process: cycles on time, requests between them."""

    OPERATIONS = frozenset({
        "now", "get", "is_idle", "is_paused", "is_moving", "is_stopping", "queue_length", "queued_end", "state_bits",
        "enqueue", "raise_alarm", "clear_alarms", "pause", "resume", "stop", "servo",
        "wait_until", "sync", "observe", "backend_attribute", "backend_call", "close",
    })

    def __init__(self, kernel: MotionKernel, conn: Connection, parent: int):
        self.kernel = kernel
        self.conn = conn
        self.parent = parent
        self.cycle = kernel.profile.control_cycle
        self.physics = getattr(kernel.backend, "physics_steps", False)
        self.t0 = time.monotonic()
        self.next_due = self.t0 + self.cycle
        self.last_cycle = self.t0
        self.waiter = None  # (seq, kind, argument): the one blocking request being waited on
        self.samples: list[Sample] = []
        self.observing = False
        self.last_push = self.t0
        self.failure: tuple[str, str] | None = None  # the backend failed: ("backend", message)
        self.parent_gone = False
        self.closing = False
        kernel.on_motion_start = self._note_start
        self._started = False
        # The wait for a request, which is also the wait for the next cycle, must end on time to
        # the microsecond: poll's timeout is whole milliseconds, rounded up, so a cycle waited for
        # with poll started up to 1 ms late (a 2 ms cycle's intervals spread from 1 to 3 ms).
        # select has no such rounding, but takes only descriptors below FD_SETSIZE. Either is
        # made once: Connection.poll builds a selector every call, which costs more than the rest
        # of a quiet cycle's waiting.
        fd = conn.fileno()
        self._fds = [fd]
        self._poll = None
        if fd >= _SELECT_LIMIT:
            self._poll = select.poll()
            self._poll.register(fd, select.POLLIN)

    def _readable(self, seconds: float) -> bool:
        """A request (or the parent's end) is there to read, waiting up to `seconds` for it."""
        if self._poll is None:
            return bool(select.select(self._fds, (), (), max(0.0, seconds))[0])
        return bool(self._poll.poll(max(0.0, seconds) * 1000.0))

    # ---- the loop --------------------------------------------------------------------------

    def run(self) -> None:
        while not self.closing:
            if self.failure is not None:  # no more cycles: answer requests until the parent closes
                if self.parent_gone:
                    break
                self._wait_for_requests(FAILED_POLL)
                continue
            now = time.monotonic()
            if now >= self.next_due:
                self._cycles(now)
                if os.getppid() != self.parent:  # the parent died, whoever else holds its socket
                    self._parent_went_away()
                self._answer_waiter()
                if self.parent_gone and self.kernel.is_idle():
                    break
                if time.monotonic() >= self.next_due:  # else the wait below serves them as they come
                    self._serve_waiting_requests()
                continue
            deadline = min(self.next_due, self._waiter_deadline())
            self._wait_for_requests(max(0.0, deadline - now))
        self._close_backend()

    def _wait_for_requests(self, seconds: float) -> None:
        """Until a request comes (and is handled) or the time passes."""
        if self.parent_gone:
            time.sleep(seconds)
            return
        try:
            if self._readable(seconds):
                self._handle(*self.conn.recv())
            else:
                self._answer_waiter()
                if self.failure is not None and os.getppid() != self.parent:
                    self._parent_went_away()
        except (EOFError, OSError):
            self._parent_went_away()

    def _serve_waiting_requests(self) -> None:
        """The requests that came in during a cycle after which the next is due already: at least
        one (a cycle that takes longer than the cycle time must not starve them)."""
        if self.parent_gone:
            return
        try:
            while self._readable(0.0):
                self._handle(*self.conn.recv())
                if time.monotonic() >= self.next_due or self.closing:
                    return
        except (EOFError, OSError):
            self._parent_went_away()

    def _cycles(self, now: float) -> None:
        """The cycle that is due (a real arm: one, at the time it runs), or every missed one (physics)."""
        kernel, cycle = self.kernel, self.cycle
        try:
            if self.physics:
                missed = min(int((now - self.next_due) / cycle) + 1, max(1, round(MAX_BACKLOG / cycle)))
                for _ in range(missed):
                    kernel.cycles_done += 1
                    kernel.now = kernel.cycles_done * cycle
                    self._one_cycle(cycle)
                self.next_due += missed * cycle
                if self.next_due <= now - cycle:  # more than MAX_BACKLOG behind: the rest is dropped
                    self.next_due = now
            else:
                kernel.cycles_done += 1
                kernel.now = now - self.t0
                self._one_cycle(now - self.last_cycle)
                # Stay on the grid of cycles: a late one does not shift the ones after it.
                skipped = math.floor((now - self.next_due) / cycle)
                self.next_due += (skipped + 1) * cycle
        except BackendError as e:
            self.failure = ("backend", str(e))
        self.last_cycle = now

    def _one_cycle(self, dt: float) -> None:
        self._started = False
        self.kernel.run_cycle(dt)
        if self.observing:
            self.samples.append(Sample(self.kernel, self._started))

    def _note_start(self) -> None:
        self._started = True

    def _now(self) -> float:
        return self.kernel.now if self.physics else time.monotonic() - self.t0

    # ---- requests ---------------------------------------------------------------------------

    def _handle(self, seq: int, operation: str, args: tuple) -> None:
        if operation not in self.OPERATIONS:
            self._reply(seq, False, ("internal", f"unknown operation {operation!r}"))
            return
        if operation == "observe":
            self.observing = bool(args[0])
            return
        if operation == "close":
            self.closing = True
            self._close_backend()
            self._reply(seq, True, None)
            return
        if self.failure is not None:
            self._reply(seq, False, self.failure)
            return
        if operation in ("wait_until", "sync"):
            self.waiter = (seq, operation, args[0])  # a new wait replaces one the parent gave up
            self._answer_waiter()
            return
        try:
            value = getattr(self, "op_" + operation, None)
            value = value(*args) if value is not None else getattr(self.kernel, operation)(*args)
        except BackendError as e:
            self.failure = ("backend", str(e))
            self._reply(seq, False, self.failure)
            return
        except Exception:  # noqa: BLE001 - reported to the parent as an internal error
            self._reply(seq, False, ("internal", traceback.format_exc()))
            return
        self._reply(seq, True, value)

    def op_now(self) -> float:
        return self._now()

    def op_get(self, name: str):
        value = getattr(self.kernel, name)
        return tuple(value) if isinstance(value, list) else value

    def op_backend_attribute(self, name: str) -> tuple[bool, object]:
        """(True, None) for a method, to be called with backend_call; (False, value) otherwise."""
        value = getattr(self.kernel.backend, name)
        return (True, None) if callable(value) else (False, value)

    def op_backend_call(self, name: str, args, kwargs):
        return getattr(self.kernel.backend, name)(*args, **kwargs)

    def _waiter_deadline(self) -> float:
        """When the waiting request's time comes, on the monotonic clock (inf: not before a cycle)."""
        if self.waiter is None or self.physics:
            return math.inf
        return self.t0 + self.waiter[2]

    def _answer_waiter(self) -> None:
        if self.waiter is None:
            self._push_samples_now_and_then()
            return
        seq, kind, t = self.waiter
        if self.failure is not None:
            self.waiter = None
            self._reply(seq, False, self.failure)
            return
        now = self._now()
        answer = None
        if kind == "wait_until":
            if now >= t - 1e-9:
                answer = None, True
        else:
            kernel = self.kernel
            if kernel.is_idle():
                answer = "idle", True
            elif kernel.is_paused():
                answer = "paused", True
            elif now >= t - 1e-9:
                answer = "deadline", True
        if answer is None:
            self._push_samples_now_and_then()
            return
        self.waiter = None
        self._reply(seq, True, answer[0])

    def _push_samples_now_and_then(self) -> None:
        """The parent hears of the observed cycles every SAMPLE_PUSH_PERIOD (its message thread
        takes them at once, so a report never waits for room, and none piles up here)."""
        if self.samples and time.monotonic() - self.last_push >= SAMPLE_PUSH_PERIOD:
            self._push_samples()

    def _push_samples(self) -> None:
        samples, self.samples = self.samples, []
        self.last_push = time.monotonic()
        self._send(("samples", samples))

    def _reply(self, seq: int, ok: bool, value) -> None:
        if self.samples:  # the cycles before this answer reach the observers before it
            self._push_samples()
        self._send(("reply", seq, ok, value))

    def _send(self, message) -> None:
        if self.parent_gone:
            return
        try:
            self.conn.send(message)
        except (OSError, ValueError):
            self._parent_went_away()

    # ---- the end ----------------------------------------------------------------------------

    def _parent_went_away(self) -> None:
        """No one will send requests any more: brake the arm on its path, then end."""
        if self.parent_gone:
            return
        self.parent_gone = True
        self.waiter = None
        self.samples = []
        self.observing = False
        self.kernel.stop()

    def _close_backend(self) -> None:
        backend, self.kernel.backend = self.kernel.backend, None
        if backend is not None:
            try:
                backend.close()
            except Exception:  # noqa: BLE001 - a lost port may fail to close too
                pass
