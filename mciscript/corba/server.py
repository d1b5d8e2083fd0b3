"""`mci serve`: the arm as MCI CORBA objects of both revisions at once.

The controller runs on the wall clock, its kernel in the control loop's own
process (mciscript.controller.loop), forked before the ORB starts its threads.
Four objects are served: the NEDO revision's Common and Middle (the language's
units) and the JARA revision's (SI units). Their IORs go to --ior-dir, and
their names to a naming service with --naming, once the ORB answers; SIGINT
or SIGTERM brakes the arm on its path, removes the IOR files and the names,
and ends with 130 or 143 (docs/corba.md).
"""

from __future__ import annotations

import os
import signal
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from mciscript.errors import EXIT_BACKEND, EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_USAGE

HEARTBEAT = 0.5  # s between the checks that the control loop still runs
DEFAULT_NAME = "mciscript"

# The four objects: the file (--ior-dir) and the name (--naming) of each, its revision and level.
OBJECTS = (
    ("Common", "NEDO", "Common"),
    ("Middle", "NEDO", "Middle"),
    ("JARA_Common", "JARA", "Common"),
    ("JARA_Middle", "JARA", "Middle"),
)


class ServeError(Exception):
    """A problem that stops `mci serve` before it serves (exit 2 with the message)."""


@dataclass(frozen=True)
class Listen:
    host: str
    port: int  # 0: any free port

    @property
    def endpoint(self) -> str:
        host = "" if self.host in ("0.0.0.0", "*") else self.host  # omniORB: an empty host is every address
        return f"giop:tcp:{host}:{self.port}"


def parse_listen(text: str | None) -> Listen:
    """HOST[:PORT], default the loopback address and a free port."""
    if not text:
        return Listen("127.0.0.1", 0)
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "0")
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not host or not 0 <= number <= 65535:
        raise ServeError(f"mci: --listen takes HOST or HOST:PORT (a port from 0 to 65535), not {text!r}")
    return Listen(host, number)


def skeletons() -> dict[tuple[str, str], tuple[type, object]]:
    """(revision, level) -> (POA skeleton class, Revision)."""
    from mciscript.corba.convert import jara, nedo
    from mciscript.corba.stubs.jara import JARA_ARM__POA
    from mciscript.corba.stubs.nedo import _GlobalIDL__POA

    n, j = nedo(), jara()
    return {
        ("NEDO", "Common"): (_GlobalIDL__POA.ManipulatorCommonInterface_Common, n),
        ("NEDO", "Middle"): (_GlobalIDL__POA.ManipulatorCommonInterface_Middle, n),
        ("JARA", "Common"): (JARA_ARM__POA.ManipulatorCommonInterface_Common, j),
        ("JARA", "Middle"): (JARA_ARM__POA.ManipulatorCommonInterface_Middle, j),
    }


class Server:
    """The ORB, the four servants, their IOR files and names."""

    def __init__(self, controller, listen: Listen, log: TextIO) -> None:
        from omniORB import CORBA

        from mciscript.corba.servants import Arm, servant

        self.log = log
        self.arm = Arm(controller, log)
        try:
            self.orb = CORBA.ORB_init(["mci", "-ORBendPoint", listen.endpoint], CORBA.ORB_ID)
            self.poa = self.orb.resolve_initial_references("RootPOA")  # (where the endpoint is opened)
        except CORBA.SystemException as e:
            raise ServeError(f"mci: cannot listen on {listen.host}:{listen.port} ({_exception_name(e)}); "
                             "is the port in use, or the address not this machine's?") from None
        kinds = skeletons()
        self.objects = {}
        self.servants = []  # held here: the POA does not keep a Python servant alive
        for name, revision, level in OBJECTS:
            skeleton, rev = kinds[(revision, level)]
            one = servant(skeleton, rev, self.arm)
            self.poa.activate_object(one)
            self.servants.append(one)
            self.objects[name] = self.poa.servant_to_reference(one)
        self.poa._get_the_POAManager().activate()
        self.ior_files: list[Path] = []
        self.naming = None  # (root context, NAME's path, NAME's context, whether we made it)

    def ior(self, name: str) -> str:
        return self.orb.object_to_string(self.objects[name])

    def answers(self) -> bool:
        """The Middle object answers a call through its own IOR."""
        ref = self.orb.string_to_object(self.ior("Middle"))
        return not ref._non_existent()

    # ---- publishing -------------------------------------------------------------------------------

    def write_iors(self, folder: str) -> None:
        """Common.ior, Middle.ior, JARA_Common.ior, JARA_Middle.ior: each one line, written atomically."""
        base = Path(folder)
        try:
            base.mkdir(parents=True, exist_ok=True)
            for name, _, _ in OBJECTS:
                path = base / f"{name}.ior"
                scratch = base / f".{name}.ior.{os.getpid()}.tmp"
                scratch.write_text(self.ior(name) + "\n", encoding="ascii")
                os.replace(scratch, path)
                self.ior_files.append(path)
        except OSError as e:
            raise ServeError(f"mci: cannot write the IOR files in '{folder}': {e.strerror or e}") from None

    def bind_names(self, naming: str, name: str) -> None:
        """Bind the four objects as NAME/Common, NAME/Middle, NAME/JARA_Common, NAME/JARA_Middle."""
        from omniORB import CORBA
        import CosNaming

        try:
            root = self.orb.string_to_object(naming)._narrow(CosNaming.NamingContext)
            if root is None:
                raise ServeError(f"mci: {naming} is not a naming context")
            path = [CosNaming.NameComponent(name, "")]
            made = False
            try:
                context = root.bind_new_context(path)
                made = True
            except CosNaming.NamingContext.AlreadyBound:
                context = root.resolve(path)._narrow(CosNaming.NamingContext)
                if context is None:
                    raise ServeError(f"mci: '{name}' is bound in {naming} to an object that is not a naming context")
            for object_name, _, _ in OBJECTS:
                context.rebind([CosNaming.NameComponent(object_name, "")], self.objects[object_name])
            self.naming = (root, path, context, made)
        except CORBA.Exception as e:
            raise ServeError(f"mci: cannot bind the names in the naming service at {naming}: {_exception_name(e)}") from None

    # ---- ending -----------------------------------------------------------------------------------

    def withdraw(self) -> None:
        """Remove the IOR files and the names: no client finds a server that is going away."""
        for path in self.ior_files:
            try:
                path.unlink()
            except OSError:
                pass
        self.ior_files = []
        if self.naming is not None:
            import CosNaming

            root, path, context, made = self.naming
            self.naming = None
            try:
                for object_name, _, _ in OBJECTS:
                    context.unbind([CosNaming.NameComponent(object_name, "")])
                if made:
                    root.unbind(path)
                    context.destroy()
            except Exception as e:  # the naming service may have gone first
                self.log.write(f"warning: could not remove the names from the naming service: {_exception_name(e)}\n")

    def shutdown(self) -> None:
        self.orb.shutdown(True)
        self.orb.destroy()
        self.servants = []
        self.arm.controller = None  # the ORB's threads may outlive this; the controller must not


def _exception_name(e: BaseException) -> str:
    name = type(e).__name__
    module = type(e).__module__
    return f"CORBA::{name}" if module in ("omniORB.CORBA", "CORBA") else f"{name}: {e}" if str(e) else name


def serve(options, controller, clock, stdout: TextIO, stderr: TextIO) -> int:
    """Serve until SIGINT or SIGTERM; the exit code."""
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum, frame):
        received.append(signum)
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    server = None
    try:
        try:
            server = Server(controller, parse_listen(options.listen), stderr)
            if not server.answers():
                raise ServeError("mci: the ORB does not answer its own objects")
            if options.naming:
                server.bind_names(options.naming, options.name)
            if options.ior_dir:
                server.write_iors(options.ior_dir)
        except ServeError as e:
            stderr.write(f"{e}\n")
            return EXIT_USAGE
        _announce(server, options, controller, stdout)
        failure = None
        while not stop.wait(HEARTBEAT):
            failure = server.arm.backend_failure or _loop_failure(server.arm)
            if failure:
                break
        code = _end(server, clock, received, failure, stderr)
        server = None
        return code
    finally:
        if server is not None:  # an error before serving: nothing may be left behind
            server.withdraw()
            server.shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _loop_failure(arm) -> str | None:
    """The control loop's error if it has ended, else None."""
    from mciscript.backends import BackendError

    with arm.lock:
        try:
            arm.controller.is_idle()
        except BackendError as e:
            return str(e)
    return None


def _announce(server: Server, options, controller, stdout: TextIO) -> None:
    where = f"IORs in {options.ior_dir}" if options.ior_dir else "no --ior-dir"
    named = f", names {options.name}/... in {options.naming}" if options.naming else ""
    stdout.write(f"mci serve: {controller.profile.name} on the {options.backend} backend, NEDO and JARA revisions; "
                 f"{where}{named}\n")
    if not options.ior_dir and not options.naming:
        stdout.write(f"Middle: {server.ior('Middle')}\n")
    stdout.flush()


def _end(server: Server, clock, received: list[int], failure: str | None, stderr: TextIO) -> int:
    """Withdraw the objects, brake the arm on its path, stop the ORB; the exit code."""
    arm = server.arm
    server.withdraw()
    with arm.lock:
        arm.closing = True
        try:
            arm.controller.stop()
            clock.time_limit = float("inf")
            clock.drain()
        except Exception:
            pass
    server.shutdown()
    if failure:
        stderr.write(f"error: {failure}\n")
        return EXIT_BACKEND
    if received and received[0] == signal.SIGTERM:
        stderr.write("terminated: the arm was stopped\n")
        return EXIT_TERMINATED
    stderr.write("interrupted: the arm was stopped\n")
    return EXIT_INTERRUPTED
