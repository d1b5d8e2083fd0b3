"""The `mci` command line: run, check, repl, test, commands (LANGUAGE.md §7).

`main(argv, stdout, stderr)` returns the exit code and never raises, so the
golden-test runner calls it in-process exactly as a user's shell would.
Nothing heavy is imported on the paths of `mci check` and `mci commands`.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import signal
import sys
import threading
import traceback
from typing import TextIO

from mciscript import __version__
from mciscript.errors import (
    EXIT_BACKEND,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUNTIME,
    EXIT_STATIC,
    EXIT_TERMINATED,
    EXIT_USAGE,
    ErrorList,
    MciError,
)

EXIT_INTERNAL = 70  # a bug in mciscript itself (never a user's mistake)

BACKENDS = ("kinematic", "sim", "serial")
SCAN_BAUDRATES = (57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
# The rates a DYNAMIXEL (protocol 2.0) can be set to: its Baud Rate register's table.
DYNAMIXEL_BAUDRATES = (9_600, 57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000, 4_500_000)
DEFAULT_BACKEND = "sim"
DEFAULT_ROBOT = "panda"


class UsageError(Exception):
    """A wrong command line: exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        raise UsageError(f"{self.prog}: {message}")

    def exit(self, status: int = 0, message: str | None = None):
        if message:
            raise UsageError(message.strip())
        raise _Exit(status)


class _Exit(Exception):
    def __init__(self, status: int):
        self.status = status


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mci", description="Run, check and test mciscript robot-arm programs.")
    parser.add_argument("--version", action="version", version=f"mci {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    run = sub.add_parser("run", help="run a program", description="Run a program on a backend.")
    run.add_argument("file", metavar="FILE", help="the program (.mci)")
    add_run_options(run)
    run.add_argument("--time-limit", type=_seconds, metavar="SECONDS",
                     help="stop when the program's time (simulated, or the wall clock's with --realtime) passes "
                          "SECONDS: a bound for runaway programs")

    check = sub.add_parser("check", help="parse and check programs without running them",
                           description="Parse and statically check programs; report every error; move nothing.")
    check.add_argument("files", metavar="FILE", nargs="+", help="programs to check")

    repl = sub.add_parser("repl", help="the interactive prompt", description="The interactive prompt.")
    add_run_options(repl)

    test = sub.add_parser("test", help="run golden programs",
                          description="Run golden programs (# expect: comments and .out files) and compare their output.")
    test.add_argument("paths", metavar="PATH", nargs="*", help="files or folders (default: programs/)")
    test.add_argument("--update", action="store_true", help="rewrite .out files from a real run")
    test.add_argument("--verbose", "-v", action="store_true", help="show the output of failed programs in full")

    scan = sub.add_parser("scan", help="list the DYNAMIXEL servos on a serial port",
                          description="Ping servo ids 0..252 at a baud rate (or at each common one) and list "
                                      "the id, model and firmware of each servo that answers.")
    scan.add_argument("--port", required=True, metavar="DEV", help="a serial device or pyserial URL")
    scan.add_argument("--baud", type=_baudrate, metavar="B", help=f"the baud rate (default: each of {', '.join(map(str, SCAN_BAUDRATES))})")

    serve = sub.add_parser("serve", help="serve the arm as MCI CORBA objects (NEDO and JARA revisions)",
                           description="Serve the arm over CORBA as the MCI's Common and Middle objects, in the "
                                       "NEDO revision (mm, degree) and the JARA revision (SI units) at once, on the "
                                       "wall clock, until SIGINT or SIGTERM (docs/corba.md).")
    serve.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                       help=f"the arm behind the objects (default: {DEFAULT_BACKEND})")
    serve.add_argument("--robot", default="panda", metavar="NAME|PROFILE.toml",
                       help="a shipped robot profile or a profile file (default: panda)")
    serve.add_argument("--port", metavar="DEV", help="the serial port, for --backend serial")
    serve.add_argument("--ior-dir", metavar="DIR",
                       help="write Common.ior, Middle.ior, JARA_Common.ior and JARA_Middle.ior here once serving")
    serve.add_argument("--naming", metavar="CORBALOC",
                       help="bind the objects in this naming service, e.g. corbaloc::127.0.0.1:2809/NameService")
    serve.add_argument("--name", default="mciscript", metavar="NAME",
                       help="the naming context the objects are bound in, with --naming (default: mciscript)")
    serve.add_argument("--listen", metavar="HOST[:PORT]",
                       help="the address to listen on (default: 127.0.0.1 and a free port)")

    commands = sub.add_parser("commands", help="list the MCI commands",
                              description="List every MCI command with its parameters, units and return codes.")
    commands.add_argument("name", metavar="NAME", nargs="?", help="show one command in full")
    return parser


def _seconds(text: str) -> float:
    try:
        seconds = float(text)
    except ValueError:
        seconds = math.nan
    if not (0 < seconds < math.inf):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds above 0")
    return seconds


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number above 0")
    return value


def _baudrate(text: str) -> int:
    value = _count(text)
    if value not in DYNAMIXEL_BAUDRATES:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rate a DYNAMIXEL can be set to "
                                         f"({', '.join(map(str, DYNAMIXEL_BAUDRATES))})")
    return value


def add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
                   help=f"where the program runs (default: {DEFAULT_BACKEND})")
    p.add_argument("--robot", default=DEFAULT_ROBOT, metavar="NAME|PROFILE.toml",
                   help="a shipped robot profile or a profile file (default: panda)")
    p.add_argument("--port", metavar="DEV", help="the serial port, for --backend serial")
    p.add_argument("--gui", action="store_true", help="show the simulation in a window (implies --realtime)")
    p.add_argument("--realtime", action="store_true", help="pace the clock to the wall clock")
    p.add_argument("--remote", metavar="TARGET",
                   help="run on a remote MCI server: a folder holding Common.ior and Middle.ior, or a corbaname URL "
                        "(docs/corba.md)")
    p.add_argument("--trace", action="store_true", help="print one line per executed call, with the time")
    p.add_argument("--record", metavar="OUT.csv", help="record the run to a CSV file (a row every 10 control cycles)")
    p.add_argument("--plot", metavar="OUT.png", help="plot joints and the control point's path")
    p.add_argument("--scene", metavar="SCENE.toml", help="boxes to put on the simulator's floor")
    p.add_argument("--snapshot", metavar="OUT.png", help="a picture of the simulation at the end of the run")
    p.add_argument("--movie", metavar="OUT.gif", help="an animation of the simulation, 10 frames per simulated second")
    p.add_argument("--traceback", action="store_true", help="show Python tracebacks (for mciscript's developers)")
    p.add_argument("--step-budget", type=_count, metavar="N",
                   help="stop after N loop iterations and procedure calls, counting a step per 10,000 list elements "
                        "that built-ins, operators and print go through (a bound for generated programs)")


def main(argv: list[str] | None = None, stdout: TextIO | None = None, stderr: TextIO | None = None) -> int:
    stdout = stdout or sys.stdout or _devnull()  # sys.stdout is None when the shell closed it (>&-)
    stderr = stderr or sys.stderr or _devnull()
    argv = sys.argv[1:] if argv is None else argv
    show_traceback = "--traceback" in argv
    try:
        parser = build_parser()
        try:
            with contextlib.redirect_stdout(stdout):  # --help and --version print to sys.stdout
                options = parser.parse_args(argv)
        except _Exit as e:
            return e.status
        if options.command is None:
            parser.print_help(stdout)
            return EXIT_USAGE
        return _COMMANDS[options.command](options, stdout, stderr)
    except UsageError as e:
        stderr.write(f"{e}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        stderr.write("interrupted\n")
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `mci commands | head`: the reader left; not an error of ours
        _silence_stdout()
        return EXIT_RUNTIME
    except Exception as e:  # a bug in mciscript: say so plainly, unless the output could not be written
        if isinstance(e, OSError) and e.errno in _OUTPUT_ERRNOS:
            if stdout is sys.stdout:  # what is left in its buffer cannot be written either
                _silence_stdout()
            _write_safely(stderr, f"mci: cannot write the output: {e.strerror}\n")
            return EXIT_RUNTIME
        if show_traceback:
            traceback.print_exc(file=stderr)
        stderr.write(f"internal error: {type(e).__name__}: {e}\n"
                     "This is a bug in mciscript; run again with --traceback and report it.\n")
        return EXIT_INTERNAL


# A disk that is full, a quota, a device that fails: the output cannot be written, through no fault of ours.
_OUTPUT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO}


def _devnull(mode: str = "w"):
    return open(os.devnull, mode, encoding="utf-8")


def _write_safely(stream: TextIO, text: str) -> None:
    try:
        stream.write(text)
        stream.flush()
    except (OSError, ValueError):
        pass


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


# ---- mci run ----------------------------------------------------------------------------


def cmd_run(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.checker import analyse
    from mciscript.loader import included_files

    unavailable = _unavailable_options(options)
    if unavailable:
        raise UsageError(unavailable)
    try:
        source = _read_program(options.file)
    except ErrorList as e:
        return _report(e.errors, stderr)
    program, resolution, errors = analyse(source, os.path.dirname(options.file) or ".")
    if errors:
        return _report(errors, stderr)
    _check_outputs(options, options.file, included_files(program))
    session = _open_remote_session(options, stderr) if options.remote else _open_session(options, stderr)
    if isinstance(session, int):
        return session
    controller, clock = session
    if options.time_limit is not None:
        clock.time_limit = options.time_limit
    return _execute(program, resolution, controller, clock, options, stdout, stderr)


def _execute(program, resolution, controller, clock, options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.interpreter import Interpreter

    outputs = _Outputs(controller, options)
    interpreter = Interpreter(controller, clock, stdout, trace=options.trace, step_budget=options.step_budget,
                              on_call=outputs.on_call)
    with _interruptible():
        code = _run_to_the_end(interpreter, program, resolution, controller, clock, options, outputs, stdout, stderr)
    return EXIT_RUNTIME if code == EXIT_OK and outputs.failed else code


def _check_outputs(options, program: str | None, included: list[str] = ()) -> None:
    """Every output option can be written, and none would overwrite an input or another output."""
    from mciscript.output_paths import OutputPathError, check_output_paths

    from mciscript.profile import load_profile, profile_file, urdf_file

    profile = profile_file(options.robot)
    try:
        model = urdf_file(load_profile(options.robot))
    except Exception:  # (a profile that cannot be loaded is said when the arm is made)
        model = None
    scene = getattr(options, "scene", None) or _scene_beside(program, options.backend)
    try:
        check_output_paths(options, [program, profile, scene, model, *included])
    except OutputPathError as e:
        raise UsageError(str(e)) from None


def _run_to_the_end(interpreter, program, resolution, controller, clock, options, outputs, stdout, stderr) -> int:
    from mciscript.backends import BackendError
    from mciscript.controller.clock import TimeLimitReached
    from mciscript.recording import RecordWriteError

    try:
        interpreter.run(program, resolution)
        clock.drain()
        if not getattr(controller, "remote", False):  # a server keeps its own queue, paused or not
            _discard_if_paused(controller, stderr)
        return EXIT_OK
    except MciError as e:
        _stop_arm(controller, clock)
        _print_error(e, stderr, options.traceback)
        return e.exit_code
    except (KeyboardInterrupt, Terminated) as e:
        _stop_arm(controller, clock)
        where = interpreter.location_text()
        what = "terminated" if isinstance(e, Terminated) else "interrupted"
        stderr.write(f"{what}{' at ' + where if where else ''}: the arm was stopped\n")
        return EXIT_TERMINATED if isinstance(e, Terminated) else EXIT_INTERRUPTED
    except TimeLimitReached as e:  # at the end of the program, while the queued motion finished
        _stop_arm(controller, clock)
        where = interpreter.location_text()
        stderr.write(f"{where + ': ' if where else ''}error: {e} (the program had ended; its queued motion was still running)\n")
        return EXIT_RUNTIME
    except BackendError as e:  # the backend failed while time passed (wait, sync, the end)
        _stop_arm(controller, clock)
        where = interpreter.location_text()
        stderr.write(f"{where + ': ' if where else ''}error: {e}\n")
        return EXIT_BACKEND
    except RecordWriteError as e:  # the record could not be written on as time passed: stop there
        _stop_arm(controller, clock)
        outputs.failed = e.reported = True
        where = interpreter.location_text()
        stderr.write(f"{where + ': ' if where else ''}error: {e}; the arm was stopped\n")
        return EXIT_RUNTIME
    except BaseException:  # a bug of ours or an I/O failure: the arm still must not be left moving
        _stop_arm(controller, clock)
        raise
    finally:
        try:
            stdout.flush()
        finally:  # a full disk must not cost the record and the pictures
            try:
                outputs.finish(program.source.name, stderr)
            finally:
                controller.close()


class _Outputs:
    """The files a run writes: --record (as it goes), --plot, --snapshot and --movie (at the end)."""

    def __init__(self, controller, options):
        from mciscript.recording import Movie, Recorder

        self.failed = False  # an output could not be written
        self.options = options
        self.backend = controller.backend
        self.csv_file = None
        self.recorder = self.movie = None
        if options.record:
            self.csv_file = _open_output(options.record, newline="")
        if options.record or options.plot:
            self.recorder = Recorder(controller, self.csv_file)
        if getattr(options, "movie", None):
            self.movie = Movie(controller, controller.backend)

    def on_call(self, name: str, line: int, result) -> None:
        if self.recorder is not None:
            self.recorder.on_call(name, line, result)

    def finish(self, title: str, stderr: TextIO) -> None:
        """Close the record and write the pictures, also after an abort. Each output is written
        even when another fails; a failure is reported (and sets `failed`), not raised."""
        from mciscript.recording import write_plot, write_snapshot

        options = self.options
        steps = []
        if self.recorder is not None:
            steps.append((options.record or options.plot, self._close_record))
        if options.plot:
            steps.append((options.plot, lambda: write_plot(self.recorder, options.plot, title)))
        if getattr(options, "snapshot", None):
            steps.append((options.snapshot, lambda: write_snapshot(self.backend, options.snapshot)))
        if self.movie is not None:
            steps.append((options.movie, lambda: self.movie.write(options.movie)))
        from mciscript.recording import RecordWriteError

        for path, step in steps:
            try:
                step()
            except RecordWriteError as e:  # (its message names the file)
                self.failed = e.reported = True
                stderr.write(f"error: {e}\n")
            except Exception as e:  # a full disk, a folder removed meanwhile: the other outputs still get written
                self.failed = True
                reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
                stderr.write(f"error: cannot write {path}: {reason}\n")
        failure = self.recorder.failure if self.recorder is not None else None
        if failure is not None:
            self.failed = True
            if not failure.reported:  # (while the arm was stopped after another error)
                failure.reported = True
                stderr.write(f"error: {failure}\n")

    def _close_record(self) -> None:
        try:
            self.recorder.finish()
        finally:
            if self.csv_file is not None:
                self.csv_file.close()


def _open_output(path: str, **kwargs):
    try:
        return open(path, "w", encoding="utf-8", **kwargs)
    except OSError as e:
        raise UsageError(f"mci: cannot write '{path}': {e.strerror or e}") from None


def _discard_if_paused(controller, stderr: TextIO) -> None:
    """A program that ends while paused cannot drain its queue: say so, and stop."""
    if controller.is_paused() and not controller.is_idle():
        stderr.write("warning: the program ended while the arm was paused; the motion left in the queue was discarded\n")
        controller.stop()


def _stop_arm(controller, clock) -> None:
    """After an abort the arm is never left moving: stop it and let it come to rest. A second
    Ctrl-C (or a SIGTERM) meanwhile does not cut the deceleration short."""
    clock.time_limit = math.inf  # braking takes the time it takes, also past --time-limit
    from mciscript.recording import drain_past_a_record_failure

    with _signals_deferred():
        try:
            controller.stop()
            drain_past_a_record_failure(clock)  # (a record failure meanwhile is said at the end)
        except Exception:  # the backend may be the thing that failed; the error is reported by the caller
            pass


class Terminated(BaseException):
    """SIGTERM while a program runs: handled like Ctrl-C (the arm is stopped), exit code 143."""


@contextlib.contextmanager
def _interruptible():
    """While a program runs, the first Ctrl-C raises KeyboardInterrupt and a SIGTERM raises
    Terminated, so that the arm is stopped first; from then on until the block ends, further
    signals are ignored, so that none cuts the stopping short."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    interrupted = []

    def first(signum, frame):
        interrupted.append(signum)
        # SIG_IGN, not a Python handler: it stays in force while Python shuts down, too.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    previous = {sig: signal.signal(sig, first) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        if not interrupted:  # after an interrupt `mci` is about to exit: a late Ctrl-C changes nothing
            for sig, handler in previous.items():
                signal.signal(sig, handler)


@contextlib.contextmanager
def _signals_deferred():
    """Ctrl-C and SIGTERM are noted but not acted on meanwhile (the arm is coming to rest)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _unavailable_options(options) -> str:
    """Options that do not go with the chosen backend."""
    if getattr(options, "remote", None):
        return _unavailable_with_remote(options)
    for flag in ("gui", "scene", "snapshot", "movie"):
        if getattr(options, flag, None) and options.backend != "sim":
            return f"mci: --{flag} goes with --backend sim (the simulator)"
    if options.port is not None and options.backend != "serial":
        return "mci: --port goes with --backend serial"
    if options.backend == "serial" and not options.port:
        return "mci: --backend serial needs --port DEV (a serial device, or dxlsim://PROFILE for a simulated bus)"
    return ""


def _unavailable_with_remote(options) -> str:
    for flag in ("port", "gui", "record", "plot", "scene", "snapshot", "movie"):
        if getattr(options, flag, None):
            return f"mci: --{flag} goes with a local arm, not with --remote (the server's arm is used)"
    if options.backend != DEFAULT_BACKEND or options.robot != DEFAULT_ROBOT:
        return "mci: --backend and --robot choose a local arm; with --remote the server's arm is used"
    return ""


def _open_remote_session(options, stderr: TextIO):
    """The remote arm and the wall clock for --remote, or an exit code."""
    from mciscript.backends import BackendError
    from mciscript.corba.remote import RemoteArm, RemoteClock

    try:
        arm = RemoteArm(options.remote)
    except BackendError as e:
        stderr.write(f"error: {e}\n")
        return EXIT_BACKEND
    options.backend = "remote"
    return arm, RemoteClock(arm)


def _scene_beside(program: str | None, backend: str) -> str | None:
    """NAME.scene.toml beside NAME.mci: the simulator's scene for that program, when --scene is not given."""
    if program is None or backend != "sim":
        return None
    path = os.path.splitext(program)[0] + ".scene.toml"
    return path if os.path.isfile(path) else None


def _open_session(options, stderr: TextIO):
    """The controller and the clock for the chosen backend, or an exit code.

    On simulated time the backend and the motion kernel are objects of this process; on the wall
    clock (a real arm, --realtime, --gui, the REPL) they run in the control loop's own process."""
    from mciscript.backends import REAL_ARMS, BackendError, open_backend
    from mciscript.backends.scene import SceneError, read_scene, scene_boxes
    from mciscript.controller import Controller
    from mciscript.controller.clock import LoopClock, SimulatedClock
    from mciscript.planner.planner import Planner
    from mciscript.profile import ProfileError, load_profile

    try:
        profile = load_profile(options.robot)
    except ProfileError as e:
        raise UsageError(f"mci: {e}") from None
    if options.backend == "serial" and profile.serial is None:
        raise UsageError(f"mci: the {profile.name} profile has no [serial] table: it does not say how to drive "
                         "real servos (the shipped crane_x7 does; see docs/serial.md)")
    scene_path = getattr(options, "scene", None) or _scene_beside(getattr(options, "file", None), options.backend)
    try:
        scene = read_scene(scene_path) if scene_path else ()  # the simulator adds the profile's own boxes
        # The pre-flight keeps the arm clear of the fixed boxes, the profile's and the scene's (docs/controller.md).
        fixed_boxes = tuple(box for box in (*scene_boxes(profile), *scene) if box.fixed)
    except SceneError as e:  # an input file of the user's, like the profile
        raise UsageError(f"mci: {e}") from None
    try:
        planner = Planner(profile, fixed_boxes)  # loads the robot model: a broken one is found before anything starts
    except BackendError as e:
        stderr.write(f"error: {e}\n")
        return EXIT_BACKEND

    def start_backend():
        return open_backend(options.backend, profile, port=options.port, gui=options.gui, scene=scene)

    wall_clock = options.realtime or options.gui or options.backend in REAL_ARMS
    try:
        if wall_clock:
            from mciscript.controller.loop import KernelClient

            _import_backend_module(options.backend)  # before the fork: the loop's process imports nothing
            controller = Controller(profile, planner=planner, kernel=KernelClient(profile, start_backend))
        else:
            controller = Controller(profile, start_backend(), planner)
    except BackendError as e:
        stderr.write(f"error: {e}\n")
        return EXIT_BACKEND
    clock = LoopClock(controller) if wall_clock else SimulatedClock(controller)
    return controller, clock


def _import_backend_module(name: str) -> None:
    import importlib

    importlib.import_module(f"mciscript.backends.{name}")  # each backend's module has its name


def _read_program(path: str):
    from mciscript.loader import read_source

    try:
        return read_source(path)
    except ErrorList:
        raise
    except IsADirectoryError:
        raise UsageError(f"mci: '{path}' is a folder, not a program file") from None
    except FileNotFoundError:
        raise UsageError(f"mci: cannot open '{path}': no such file") from None
    except OSError as e:
        raise UsageError(f"mci: cannot read '{path}': {e.strerror or e}") from None


def _print_error(e: MciError, stderr: TextIO, show_traceback: bool) -> None:
    if show_traceback:
        traceback.print_exception(e, file=stderr)
    stderr.write(e.format() + "\n")


def _report(errors: list[MciError], stderr: TextIO) -> int:
    for e in errors:
        stderr.write(e.format() + "\n")
    n = len(errors)
    stderr.write(f"{n} error{'s' if n != 1 else ''}; nothing was run\n")
    return EXIT_STATIC


# ---- mci check ---------------------------------------------------------------------------------


def cmd_check(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.checker import analyse

    total = unreadable = 0
    for path in options.files:
        try:
            source = _read_program(path)
            _, _, errors = analyse(source, os.path.dirname(path) or ".")
        except ErrorList as e:
            errors = e.errors
        except UsageError as e:  # report the file and go on with the others
            stderr.write(f"{e}\n")
            unreadable += 1
            continue
        for e in errors:
            stderr.write(e.format() + "\n")
        total += len(errors)
    if total:
        stderr.write(f"{total} error{'s' if total != 1 else ''}\n")
    if unreadable:
        return EXIT_USAGE
    if total:
        return EXIT_STATIC
    files = len(options.files)
    stdout.write(f"{files} file{'s' if files != 1 else ''} checked, no errors\n")
    return EXIT_OK


# ---- mci commands, repl, test ----------------------------------------------------------------------


def cmd_commands(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript import commands
    from mciscript.checker import suggest

    if options.name is None:
        stdout.write(commands.format_listing().rstrip("\n") + "\n")
        return EXIT_OK
    command = commands.lookup(options.name)
    if command is None:
        raise UsageError(f"mci: no command '{options.name}'{suggest(options.name, commands.COMMANDS)}")
    stdout.write(commands.format_help(command).rstrip("\n") + "\n")
    return EXIT_OK


def cmd_repl(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.repl import run_repl

    unavailable = _unavailable_options(options)
    if unavailable:
        raise UsageError(unavailable)
    options.realtime = True  # in the REPL a queued motion happens while the user watches
    _check_outputs(options, None)
    session = _open_remote_session(options, stderr) if options.remote else _open_session(options, stderr)
    if isinstance(session, int):
        return session
    controller, clock = session
    stdin = sys.stdin or _devnull("r")  # a closed stdin (<&-) is an empty one
    outputs = _Outputs(controller, options)
    try:
        code = run_repl(controller, clock, options, stdin, stdout, stderr, on_call=outputs.on_call)
    finally:  # also after a broken pipe: the arm is never left moving, and the backend closes as at the end of a run
        _stop_arm(controller, clock)
        try:
            outputs.finish("mci repl", stderr)
        finally:
            controller.close()
    return EXIT_RUNTIME if code == EXIT_OK and outputs.failed else code


def cmd_serve(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.corba.server import serve

    options.realtime, options.gui, options.scene = True, False, None  # a server runs on the wall clock
    unavailable = _unavailable_options(options)
    if unavailable:
        raise UsageError(unavailable)
    session = _open_session(options, stderr)
    if isinstance(session, int):
        return session
    controller, clock = session
    try:
        return serve(options, controller, clock, stdout, stderr)
    finally:
        controller.close()


def cmd_scan(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.backends import BackendError
    from mciscript.backends.serial import scan

    baudrates = [options.baud] if options.baud else list(SCAN_BAUDRATES)
    try:
        found = scan(options.port, baudrates, write=lambda line: stdout.write(line + "\n"))
    except BackendError as e:
        stderr.write(f"error: {e}\n")
        return EXIT_BACKEND
    stdout.write(f"{len(found)} servo{'s' if len(found) != 1 else ''} found\n")
    return EXIT_OK


def cmd_test(options, stdout: TextIO, stderr: TextIO) -> int:
    from mciscript.golden import run_tests

    return run_tests(options.paths or ["programs"], update=options.update, verbose=options.verbose, stdout=stdout)


_COMMANDS = {"run": cmd_run, "check": cmd_check, "repl": cmd_repl, "test": cmd_test, "commands": cmd_commands,
             "scan": cmd_scan, "serve": cmd_serve}

__all__ = ["main", "EXIT_STATIC", "EXIT_INTERNAL"]
