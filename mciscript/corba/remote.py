"""`mci run --remote` and `mci repl --remote`: a program's MCI statements as calls on a
remote MCI server (an `mci serve`, or any servant of either revision).

Each MCI statement is exactly one call on the remote Common or Middle object, in
order. Values are checked here only for their types (and for what the IDL can
carry at all, such as an unsigned long); the server decides the rest, and its
RETURN_ID is the statement's rc. A JARA server is known by its type and spoken
to in SI units. CORBA::NO_IMPLEMENT is NOT_IMPLEMENTED; a server that cannot be
reached, or goes away, is a backend error (exit 4) that names it.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

from mciscript.backends import BackendError
from mciscript.commands import COMMANDS, Command
from mciscript.controller.clock import PAUSED, TimeLimitReached, _timed_out
from mciscript.mcitypes import (NG, NOT_IMPLEMENTED, OK, STATE_ALARM, STATE_MOVING, STATE_PAUSED, STATUS_ERR, VALUE_ERR,
                                ReturnId)

NEDO_IDS = ("IDL:ManipulatorCommonInterface_Common:1.0", "IDL:ManipulatorCommonInterface_Middle:1.0")
JARA_IDS = ("IDL:JARA_ARM/ManipulatorCommonInterface_Common:1.0", "IDL:JARA_ARM/ManipulatorCommonInterface_Middle:1.0")
CALL_TIMEOUT_MS = 60_000  # a call unanswered this long: the server is taken to have gone away
SYNC_POLL = 0.02  # s between the getState calls of `sync`
ULONG_LIMIT = 2**32

# System exceptions that mean the server cannot be reached (any more).
_GONE = ("TRANSIENT", "COMM_FAILURE", "OBJECT_NOT_EXIST", "TIMEOUT", "INV_OBJREF")


class RemoteError(Exception):
    """The target cannot be used: not found, not an MCI server (exit 4 with the message)."""


def _orb():
    from omniORB import CORBA

    return CORBA.ORB_init(["mci", "-ORBclientCallTimeOutPeriod", str(CALL_TIMEOUT_MS)], CORBA.ORB_ID)


def _name_of(e: BaseException) -> str:
    return f"CORBA::{type(e).__name__}"


def _references(orb, target: str):
    """(Common, Middle) object references of TARGET: a folder with Common.ior and Middle.ior,
    or a corbaname URL naming a context that holds Common and Middle, or naming a Middle
    object whose Common is beside it (NAME/JARA_Middle -> NAME/JARA_Common). JARA_Common and
    JARA_Middle beside Common and Middle (as mci serve publishes them) are taken first: the
    JARA revision has every NEDO command and five more."""
    from omniORB import CORBA

    if os.path.isdir(target):
        refs = []
        jara = all((Path(target) / f"JARA_{name}.ior").exists() for name in ("Common", "Middle"))
        for name in (("JARA_Common", "JARA_Middle") if jara else ("Common", "Middle")):
            path = Path(target) / f"{name}.ior"
            try:
                text = path.read_text(encoding="ascii", errors="replace").strip()
            except OSError as e:
                raise RemoteError(f"cannot read {path}: {e.strerror or e}") from None
            try:
                refs.append(orb.string_to_object(text))
            except CORBA.Exception:
                raise RemoteError(f"{path} does not hold an IOR") from None
        return tuple(refs)
    if not target.startswith("corbaname:"):
        raise RemoteError(f"--remote takes a folder holding Common.ior and Middle.ior (or JARA_Common.ior and "
                          f"JARA_Middle.ior), or a corbaname URL, not {target!r}")
    import CosNaming

    try:
        found = orb.string_to_object(target)
        context = found._narrow(CosNaming.NamingContext) if found._is_a(CosNaming.NamingContext._NP_RepositoryId) else None
        if context is not None:
            def resolve(names):
                return tuple(context.resolve([CosNaming.NameComponent(n, "")]) for n in names)

            try:
                return resolve(("JARA_Common", "JARA_Middle"))
            except CosNaming.NamingContext.NotFound:  # a NEDO server's names only
                return resolve(("Common", "Middle"))
        address, _, name = target.partition("#")
        *context_path, last = name.split("/")
        sibling = f"{address}#{'/'.join([*context_path, last.replace('Middle', 'Common')])}"
        return orb.string_to_object(sibling), found
    except CosNaming.NamingContext.NotFound:
        raise RemoteError(f"{target}: the naming context has no Common and Middle objects") from None
    except CORBA.Exception as e:
        raise RemoteError(f"cannot resolve {target}: {_name_of(e)}") from None


def _revision_of(middle, common):
    """The Revision the objects speak, from their types."""
    from mciscript.corba.convert import jara, nedo

    for ids, revision in ((JARA_IDS, jara), (NEDO_IDS, nedo)):
        if middle._is_a(ids[1]):
            if not common._is_a(ids[0]):
                raise RemoteError(f"the Middle object is of the {revision().name} revision but the Common object is not")
            return revision()
    raise RemoteError("the objects are not MCI Middle and Common objects of the NEDO or the JARA revision")


class RemoteArm:
    """A controller whose MCI methods are calls on remote objects (mciscript.controller.protocol)."""

    remote = True

    def __init__(self, target: str) -> None:
        from omniORB import CORBA

        self.target = target
        self.orb = _orb()
        try:
            common, middle = _references(self.orb, target)
            self.revision = _revision_of(middle, common)
        except CORBA.Exception as e:
            raise BackendError(f"cannot reach the MCI server at {target}: {_name_of(e)}") from None
        except RemoteError as e:
            raise BackendError(f"{target}: {e}") from None
        stubs = self._interfaces()
        self.common = common._narrow(stubs[0])
        self.middle = middle._narrow(stubs[1])
        self.profile = _RemoteProfile(self)
        self._methods: dict[str, object] = {}

    def _interfaces(self):
        if self.revision.name == "JARA":
            from mciscript.corba.stubs.jara import JARA_ARM

            return JARA_ARM.ManipulatorCommonInterface_Common, JARA_ARM.ManipulatorCommonInterface_Middle
        from mciscript.corba.stubs.nedo import _GlobalIDL

        return _GlobalIDL.ManipulatorCommonInterface_Common, _GlobalIDL.ManipulatorCommonInterface_Middle

    def __getattr__(self, name: str):
        command = COMMANDS.get(name)
        if command is None or name.startswith("_"):
            raise AttributeError(name)
        method = self._methods.get(name)
        if method is None:
            method = self._methods[name] = self._method(command)
        return method

    def _method(self, command: Command):
        target = self.common if command.level == "Common" else self.middle
        if not hasattr(target, command.name):  # a JARA command, and a server of the NEDO revision
            refused = ReturnId(NOT_IMPLEMENTED, f"the server speaks the {self.revision.name} revision of the MCI, "
                                                f"which has no {command.name}")

            def not_in_this_revision(*values):
                return (refused, *(None,) * len(command.outputs)) if command.outputs else refused

            return not_in_this_revision

        def call(*values):
            return self.invoke(target, command, values)

        call.__name__ = command.name
        return call

    def invoke(self, target, command: Command, values: tuple):
        """One call of `command` on `target`: a ReturnId, or (ReturnId, outs...)."""
        from omniORB import CORBA

        outs_none = (None,) * len(command.outputs)
        try:
            args = [self._argument(v, p) for v, p in zip(values, command.inputs)]
        except ValueError as e:
            rid = ReturnId(VALUE_ERR, str(e))
            return (rid, *outs_none) if command.outputs else rid
        try:
            reply = getattr(target, command.name)(*args)
        except CORBA.NO_IMPLEMENT:
            rid = ReturnId(NOT_IMPLEMENTED, f"the server does not implement {command.name} (CORBA::NO_IMPLEMENT)")
            return (rid, *outs_none) if command.outputs else rid
        except CORBA.BAD_PARAM as e:  # refused while marshalling here: a value the IDL cannot carry
            rid = ReturnId(VALUE_ERR, f"{command.name}: the ORB refused an argument ({_name_of(e)})")
            return (rid, *outs_none) if command.outputs else rid
        except CORBA.SystemException as e:
            if isinstance(e, tuple(getattr(CORBA, name) for name in _GONE)):
                raise BackendError(f"the MCI server at {self.target} went away ({_name_of(e)} in {command.name})") from None
            rid = ReturnId(NG, f"the server raised {_name_of(e)} in {command.name}")
            return (rid, *outs_none) if command.outputs else rid
        if not command.outputs:
            return self.revision.result_in(reply)
        rid = self.revision.result_in(reply[0])
        if rid.id != OK:
            return (rid, *outs_none)
        try:
            outs = tuple(self.revision.from_wire(v, p.type, p.unit) for v, p in zip(reply[1:], command.outputs))
        except (TypeError, ValueError, KeyError, AttributeError) as e:
            return (ReturnId(NG, f"{command.name}: the server's reply cannot be read: {e}"), *outs_none)
        return (rid, *outs)

    def _argument(self, value, param):
        """A language value as the IDL's; ValueError naming it for what the IDL cannot carry."""
        if param.type == "ULONG" and not 0 <= value < ULONG_LIMIT:
            raise ValueError(f"{param.name} {value} cannot be sent: the IDL's unsigned long takes 0 to {ULONG_LIMIT - 1}")
        return self.revision.to_wire(value, param.type, param.unit)

    # ---- what the interpreter's session needs beside the MCI --------------------------------------

    def state(self) -> int | ReturnId:
        """getState's bits, or its ReturnId when it fails."""
        rid, bits = self.getState()
        return bits if rid.id == OK else rid

    def is_idle(self) -> bool:
        bits = self.state()
        return not isinstance(bits, ReturnId) and not bits & STATE_MOVING

    def is_paused(self) -> bool:
        bits = self.state()
        return not isinstance(bits, ReturnId) and bool(bits & STATE_PAUSED)

    def queue_length(self) -> int | None:
        return None  # the MCI has no call that tells

    def deliver_cycles(self) -> None:
        pass

    @property
    def backend(self):
        return None

    def close(self) -> None:
        try:
            self.orb.destroy()
        except Exception:
            pass


class _RemoteProfile:
    """What the REPL's banner shows of the arm: the server's ManipInfo."""

    def __init__(self, arm: RemoteArm) -> None:
        self.arm = arm

    @property
    def name(self) -> str:
        rid, info = self.arm.getManipInfo()
        what = f"{info.manufactur} {info.type}".strip() if rid.id == OK and info is not None else "an MCI server"
        return f"{what} at {self.arm.target} ({self.arm.revision.name} revision)"


class RemoteClock:
    """The wall clock of a remote run: `wait` sleeps; `sync` asks getState until the arm is
    not moving; the end of the program does not wait (the server owns its queue)."""

    def __init__(self, arm: RemoteArm) -> None:
        self.arm = arm
        self.started = time.monotonic()
        self.time_limit = math.inf

    def now(self) -> float:
        return time.monotonic() - self.started

    def _check_time_limit(self) -> None:
        if self.now() >= self.time_limit:
            limit, self.time_limit = self.time_limit, math.inf  # once: the arm must be able to brake afterwards
            raise TimeLimitReached(limit)

    def wait(self, seconds: float) -> None:
        end = min(self.now() + seconds, self.time_limit)
        while (left := end - self.now()) > 0:
            time.sleep(min(left, 0.1))
        if seconds > 0:
            self._check_time_limit()

    def sync(self, timeout: float | None = None) -> ReturnId:
        deadline = math.inf if timeout is None else self.now() + timeout
        while True:
            bits = self.arm.state()
            if isinstance(bits, ReturnId):
                return bits
            if bits & STATE_PAUSED:  # the MCI cannot say whether motion is left in the queue: take it that there is
                return PAUSED
            if not bits & STATE_MOVING:
                if bits & STATE_ALARM:  # it stopped because of an alarm, not because it arrived
                    return ReturnId(STATUS_ERR, "an alarm is active: call clearAlarms first")
                return ReturnId(OK)
            if self.now() >= deadline:
                return _timed_out(timeout, None)
            self._check_time_limit()
            time.sleep(SYNC_POLL)

    def drain(self) -> None:
        pass
