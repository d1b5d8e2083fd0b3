"""`mci repl`: the prompt on a real pseudo-terminal, the piped mode, and the REPL's parts.

The terminal tests start `python -m mciscript repl` on a pty, type into it
and read what it draws, the way a user would; a reader thread answers the
terminal's cursor-position requests as a real terminal does. Timeouts are
generous and every wait is for a text to appear, never a fixed sleep.
"""

from __future__ import annotations

import io
import os
import pty
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from mciscript import commands, repl, repl_help
from mciscript.cli import main
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.lexer import KEYWORDS
from mciscript.profile import load_profile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TIMEOUT = 300.0  # seconds for any one thing to appear: a safety net for a hang, never a measure
START_JOINTS = "[0, -45, 0, -135, 0, 90, 45]"  # the panda profile's start position

_ANSI_RE = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b[()][A-Za-z0-9]|\x1b[=>]|\r")


def _python_path() -> str:
    """The project first, then whatever the tests were given."""
    return os.pathsep.join(p for p in (ROOT, os.environ.get("PYTHONPATH", "")) if p)


def _environment(tmp_path, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PROMPT_TOOLKIT", "XDG_"))}
    env.update(PYTHONPATH=_python_path(), TERM="xterm", HOME=str(tmp_path), XDG_DATA_HOME=str(tmp_path / "data"),
               COLUMNS="100", LINES="30")
    env.update(extra)
    return env


class Terminal:
    """`mci repl` on a pseudo-terminal: type into it, wait for text on its screen."""

    def __init__(self, env: dict[str, str], *args: str):
        self.pid, self.fd = pty.fork()
        if self.pid == 0:  # the child: the pty is its controlling terminal, so Ctrl-C is SIGINT
            try:
                import fcntl
                import struct
                import termios

                fcntl.ioctl(0, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
                os.chdir(ROOT)
                os.execve(sys.executable, [sys.executable, "-m", "mciscript", "repl", *args], env)
            finally:
                os._exit(127)
        self._raw = b""
        self._lock = threading.Lock()
        self._seen = 0
        self.status: int | None = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.fd, 65536)
            except OSError:  # EIO: the child has gone
                return
            if not data:
                return
            if b"\x1b[6n" in data:  # a cursor position request: answer as a terminal would
                try:
                    os.write(self.fd, b"\x1b[1;1R")
                except OSError:
                    pass
            with self._lock:
                self._raw += data

    def screen(self) -> str:
        """Everything drawn so far, without escape sequences and carriage returns."""
        with self._lock:
            raw = self._raw
        return _ANSI_RE.sub("", raw.decode("utf-8", errors="replace"))

    def expect(self, pattern: str, timeout: float = TIMEOUT) -> re.Match:
        """Wait until the pattern appears after the previous match; move past it."""
        deadline = time.monotonic() + timeout
        regex = re.compile(pattern)
        while True:
            screen = self.screen()
            m = regex.search(screen, self._seen)
            if m:
                self._seen = m.end()
                return m
            if time.monotonic() > deadline:
                raise AssertionError(f"{pattern!r} did not appear; the screen ends with:\n{screen[-1500:]}")
            time.sleep(0.02)

    def type(self, keys: str) -> None:
        os.write(self.fd, keys.encode())

    def line(self, text: str) -> None:
        self.type(text + "\r")

    def prompt(self) -> None:
        self.expect(r"mci> ")

    def wait_exit(self, timeout: float = TIMEOUT) -> int:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.status = os.waitstatus_to_exitcode(status)
                return self.status
            time.sleep(0.02)
        raise AssertionError(f"the REPL did not exit; the screen ends with:\n{self.screen()[-1500:]}")

    def close(self) -> None:
        if self.status is None:
            try:
                os.kill(self.pid, signal.SIGKILL)
                os.waitpid(self.pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
        os.close(self.fd)


@pytest.fixture
def terminal(tmp_path):
    started: list[Terminal] = []

    def start(*args: str, **env: str) -> Terminal:
        t = Terminal(_environment(tmp_path, **env), *args)
        started.append(t)
        t.expect(r"`help` lists the commands")
        t.prompt()
        return t

    yield start
    for t in started:
        t.close()


# ---- on a terminal ----------------------------------------------------------------------------


def test_a_session_on_a_terminal(terminal, tmp_path):
    t = terminal()
    # A procedure typed across lines: the prompt continues while the block is open.
    t.line("def twice(x) {")
    t.expect(r"\.\.\. ")
    t.line("return 2 * x")
    t.expect(r"\.\.\. ")
    t.line("}")
    t.prompt()
    t.line("twice 21 -> r")
    t.prompt()
    t.line("print r")
    t.expect(r"\n42\n")
    t.prompt()
    # An error, located with lines counted across the session, then a line that works.
    t.line("movePTPJointAbz [0]")
    t.expect(r"<stdin>:6:1: error: unknown command or procedure 'movePTPJointAbz' \(did you mean 'movePTPJointAbs'\?\)")
    t.prompt()
    t.line("print 1 + 1")
    t.expect(r"\n2\n")
    t.prompt()
    # Help from the command table.
    t.line("help movePTPJointAbs")
    t.expect(r"jointPoints: JointPos \[degree\]")
    t.expect(r"FULL_MOTION_QUEUE_ERR")
    t.prompt()
    # The arm: servo on (the toolbar follows), a sync, and the joints, with Tab completion.
    t.line("servoON")
    t.prompt()
    t.expect(r"servo on \| at rest \| queue 0")
    t.line("sync")
    t.prompt()
    t.type("getFeedbackPosJ\t")
    t.expect(r"getFeedbackPosJoint")
    t.line(" -> q")
    t.prompt()
    t.line("print q")
    t.expect(r"\n" + re.escape(START_JOINTS) + r"\n")
    t.prompt()
    t.type("\x04")
    assert t.wait_exit() == 0
    history = (tmp_path / "data" / "mciscript" / "history").read_text()
    assert "+servoON\n" in history
    assert "+def twice(x) {\n+    return 2 * x\n+}\n" in history


def test_control_keys_on_a_terminal(terminal, tmp_path):
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("")
    t = terminal(XDG_DATA_HOME=str(not_a_folder))  # the history cannot be kept: the prompt works anyway
    assert "the history is not kept" in t.screen()
    # Ctrl-C at the prompt clears the line.
    t.type("print 12345")
    t.expect(r"12345")
    t.type("\x03")
    t.prompt()
    t.line("print 7")
    t.expect(r"\n7\n")
    t.prompt()
    assert not re.search(r"\n12345\n", t.screen())
    # Ctrl-C while the input runs stops it and the arm, and the prompt comes back. The key is
    # pressed once the input shows that it runs ("waiting"), and the message can only come from
    # an interrupted wait: a wait that ran out would print nothing.
    t.line('print "waiting"; wait 600')
    t.expect(r"\nwaiting\n")
    t.type("\x03")
    t.expect(r"interrupted at <stdin>:2: the arm was stopped")
    t.prompt()
    t.line("status")
    t.expect(r"servo\s+off")
    t.expect(r"joints\s+" + re.escape(START_JOINTS))
    t.prompt()
    t.type("\x04")
    assert t.wait_exit() == 0


def _motion_available() -> bool:
    """Whether this installation plans motions (the planner and its libraries are there)."""
    try:
        controller = Controller(load_profile("panda"))
        controller.servoON()
        return controller.movePTPJointAbs((0.0, -30.0, 0.0, -120.0, 0.0, 90.0, 45.0)).id == 0
    except Exception:
        return False


@pytest.mark.skipif(not _motion_available(), reason="motion planning is not available in this installation")
def test_a_motion_with_sync_on_a_terminal(terminal):
    t = terminal("--trace")
    t.line("servoON")
    t.prompt()
    t.line("movePTPJointAbs [0, -30, 0, -120, 0, 90, 45]")
    t.prompt()
    t.line("sync")
    t.expect(r"L3 sync -> OK")
    t.prompt()
    t.line("getFeedbackPosJoint -> q")
    t.prompt()
    t.line("print q")
    t.expect(r"\n\[0, -30, 0, -120, 0, 90, 45\]\n")
    t.prompt()
    # Ctrl-C during a sync stops the arm on its way: it never gets to the target.
    t.line("setSpeedJoint 1; movePTPJointAbs [0, -45, 0, -135, 0, 90, 45]; sync")
    t.expect(r"L6 movePTPJointAbs \[0, -45, 0, -135, 0, 90, 45\] -> OK")
    t.type("\x03")
    t.expect(r"interrupted at <stdin>:6: the arm was stopped")
    t.prompt()
    t.line("getFeedbackPosJoint -> q; print q[1] > -45")
    t.expect(r"\ntrue\n")
    t.prompt()
    t.line("status")
    t.expect(r"motion\s+at rest")
    t.expect(r"queue\s+0 motions queued")
    t.prompt()
    t.type("\x04")
    assert t.wait_exit() == 0


# ---- without a terminal ----------------------------------------------------------------------------


def _piped(text: str, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=_python_path())
    return subprocess.run([sys.executable, "-m", "mciscript", "repl", *args], input=text, capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=600)


def test_piped_mode_writes_only_the_programs_output():
    result = _piped("servoON\ngetFeedbackPosJoint -> q\nprint q\n")
    assert (result.returncode, result.stdout, result.stderr) == (0, START_JOINTS + "\n", "")


def test_piped_mode_goes_on_after_errors_and_exits_1():
    result = _piped("print 1\nprint nope\nx = 1 / 0\nsetSpeedJoint 150\nprint 2\n")
    assert result.returncode == 1
    assert result.stdout == "1\n2\n"
    located = [line for line in result.stderr.splitlines() if ": error: " in line]
    assert located == [
        "<stdin>:2:7: error: unknown variable 'nope'",
        "<stdin>:3:7: error: division by zero",
        "<stdin>:4:1: error: setSpeedJoint returned VALUE_ERR: speed ratio 150 is outside 1..100",
    ]


def test_piped_mode_reads_blocks_as_a_program_file_has_them():
    text = ("def f(a) {\n    return a * 2\n}\nf 3 -> r\n"
            "if r > 100 {\n    print \"big\"\n}\n\n# still the if\nelse {\n    print \"small\"\n}\n"
            "print [1,\n  2]\n")
    result = _piped(text)
    assert (result.returncode, result.stdout, result.stderr) == (0, "small\n[1, 2]\n", "")


def test_piped_mode_reports_a_block_left_open_at_the_end():
    result = _piped("print 1\ndef g() {\n    print 2\n")
    assert result.returncode == 1
    assert result.stdout == "1\n"
    assert "<stdin>:2:9: error: this block is never closed" in result.stderr


# ---- the command line, in-process ---------------------------------------------------------------


def _repl(monkeypatch, text: str, *args: str) -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "stdin", io.StringIO(text))
    out, err = io.StringIO(), io.StringIO()
    code = main(["repl", *args], out, err)
    return code, out.getvalue(), err.getvalue()


def test_repl_takes_the_options_of_run(monkeypatch):
    code, out, err = _repl(monkeypatch, "servoON\nprint 1\n", "--trace", "--robot", "xarm6")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert re.fullmatch(r"\[ *\d+\.\d{3}\] L1 servoON -> OK", lines[0])
    assert lines[1] == "1"


def test_repl_refuses_what_run_refuses(monkeypatch):
    assert _repl(monkeypatch, "", "--backend", "serial")[0] == 2  # no --port
    assert _repl(monkeypatch, "", "--backend", "kinematic", "--gui")[0] == 2


def test_step_budget_counts_per_input(monkeypatch):
    text = "repeat 3 { x = 1 }\nrepeat 3 { x = 2 }\nrepeat 4 { x = 3 }\n"
    code, out, err = _repl(monkeypatch, text, "--step-budget", "3")
    assert code == 1
    assert [line.split(": error")[0] for line in err.splitlines() if ": error" in line] == ["<stdin>:3:1"]


# ---- the session, in-process -------------------------------------------------------------------------


class _Clock(SimulatedClock):
    """Simulated time whose sync can be made to wait until interrupted (Ctrl-C)."""

    interrupt_sync = False

    def sync(self, timeout=None):
        if self.interrupt_sync:
            raise KeyboardInterrupt
        return super().sync(timeout)


def _session(**options) -> repl.Session:
    controller = Controller(load_profile("panda"))
    return repl.Session(controller, _Clock(controller), io.StringIO(), io.StringIO(), **options)


def _run(session: repl.Session, text: str) -> tuple[int, str, str]:
    session.out.seek(0), session.out.truncate()
    session.err.seek(0), session.err.truncate()
    code = repl.run_piped(session, io.StringIO(text))
    return code, session.out.getvalue(), session.err.getvalue()


def test_names_and_rc_live_across_inputs():
    s = _session()
    assert s.execute("x = 2") and s.execute("def sq(a) {\n    return a * a\n}") and s.execute("try setSpeedJoint 150")
    assert _run(s, "print sq(x), rc.name\n") == (0, "4 VALUE_ERR\n", "")


def test_an_input_with_a_static_error_runs_nothing():
    s = _session()
    code, out, err = _run(s, "print 1; print nope\nprint 2\n")
    assert (code, out) == (1, "2\n")
    assert err.startswith("<stdin>:1:16: error: unknown variable 'nope'")


def test_a_run_time_error_stops_the_arm(monkeypatch):
    s = _session()
    busy = iter([False])  # moving when the error happens, at rest once stopped
    monkeypatch.setattr(s.controller, "is_idle", lambda: next(busy, True))
    stops = []
    monkeypatch.setattr(s.controller, "stop", lambda: stops.append(1))
    code, out, err = _run(s, "servoON\nassert 1 > 2, \"too small\"\nprint 3\n")
    assert (code, out, stops) == (1, "3\n", [1])
    assert err.splitlines()[0] == "<stdin>:2:1: error: assertion failed: too small"
    assert err.splitlines()[-1] == "note: the arm was stopped"


def test_a_procedure_can_be_defined_again():
    s = _session()
    assert _run(s, "def f(a) {\n  return a\n}\ndef f(a) {\n  return a + 1\n}\nprint f(1)\n") == (0, "2\n", "")
    # With no caller, the number of parameters may change too.
    assert _run(s, "def f(a, b) {\n  return a + b\n}\nprint f(1, 2)\n") == (0, "3\n", "")


def test_a_procedure_others_call_keeps_its_parameters():
    s = _session()
    text = "def f(a) {\n  return a\n}\ndef g() {\n  return f(1)\n}\ndef f() {\n  return 0\n}\nprint g()\n"
    code, out, err = _run(s, text)
    assert (code, out) == (1, "1\n")
    assert "<stdin>:7:5: error: procedure 'f' takes 1 argument and 'g' calls it so" in err


def test_help_comes_from_the_command_table():
    s = _session()
    assert s.execute("help movePTPJointAbs")
    assert s.out.getvalue() == commands.format_help(commands.COMMANDS["movePTPJointAbs"]) + "\n"
    listing = _run(s, "help\n")[1]
    for group, (title, _) in commands.GROUPS.items():
        assert title in listing
    assert all(name in listing for name in commands.COMMANDS)


def test_help_explains_every_keyword_and_name():
    assert set(KEYWORDS) <= set(repl_help.KEYWORD_HELP)
    for topic in repl_help.topics():
        text = repl_help.help_for(topic)
        assert text and max(len(line) for line in text.splitlines()) <= 78, topic
    s = _session()
    code, out, err = _run(s, "help while\nhelp pose\nhelp VALUE_ERR\nhelp status\n")
    assert code == 0 and err == ""
    assert "while cond { ... }" in out and "pose(x, y, z, roll, pitch, yaw" in out
    assert "VALUE_ERR (-3)" in out and "servo, motion, pause" in out


def test_help_on_the_sessions_names_and_unknown_ones():
    s = _session()
    code, out, err = _run(s, "def half(v) {\n  return v / 2\n}\nk = 4\nhelp half\nhelp k\nhelp movePTPJointAbz\n")
    assert code == 1
    assert "half(v): a procedure defined at <stdin>:1" in out and "return v / 2" in out
    assert "k: a variable, now 4" in out
    assert err == "help: no command, keyword or name 'movePTPJointAbz' (did you mean 'movePTPJointAbs'?)\n"


def test_help_on_a_variable_too_large_to_show_says_so():
    s = _session()
    code, out, err = _run(s, "big = range(2000000)\nhelp big\n")
    assert (code, err) == (0, "")
    assert "big: a variable, now a value that cannot be shown: the list is too large to print" in out


def test_status_shows_the_arm_without_changing_rc():
    s = _session()
    code, out, err = _run(s, "try setSpeedJoint 150\nservoON\ntry resume\nstatus\nprint rc.name\n")
    assert (code, err) == (0, "")
    rows = dict(line.split(None, 1) for line in out.splitlines()[:-1])
    assert rows["servo"] == "on" and rows["paused"] == "no" and rows["alarms"] == "none"
    assert rows["queue"] == "0 motions queued"
    assert rows["joints"] == START_JOINTS + " (degrees)"
    # NOT_IMPLEMENTED until the kinematics land; then the control point's pose.
    assert rows["pose"].startswith(("not available (NOT_IMPLEMENTED", "pose("))
    assert out.splitlines()[-1] == "NG"
    assert "servo on | at rest | queue 0 | alarms 0" in repl.toolbar_text(s.controller)


def test_ctrl_c_during_sync_stops_the_arm(monkeypatch):
    s = _session()
    stops = []
    monkeypatch.setattr(s.controller, "stop", lambda: stops.append(1) or type(s.controller).stop(s.controller))
    s.clock.interrupt_sync = True
    repl._execute_interactively(s, "servoON\nsync")
    assert stops == [1]
    assert s.err.getvalue() == "interrupted at <stdin>:2: the arm was stopped\n"
    s.clock.interrupt_sync = False
    assert s.execute("sync")  # the session goes on


def test_ctrl_d_waits_for_the_queue_and_a_second_one_stops(monkeypatch):
    s = _session()
    busy = iter([False, False, False])  # a queue that would drain after three looks; Ctrl-D comes first
    monkeypatch.setattr(s.controller, "is_idle", lambda: next(busy, True))
    stops = []
    monkeypatch.setattr(s.controller, "stop", lambda: stops.append(1))
    read_end, write_end = os.pipe()
    os.write(write_end, b"\x04")
    with os.fdopen(read_end, "rb") as keys:
        repl._drain_before_exit(s, keys)
    os.close(write_end)
    assert stops == [1]
    assert "waiting for the queued motion to finish" in s.err.getvalue()


def test_ctrl_d_stops_motion_held_by_a_pause(monkeypatch):
    s = _session()
    monkeypatch.setattr(s.controller, "is_idle", lambda: False)
    stops = []
    monkeypatch.setattr(s.controller, "stop", lambda: stops.append(1))
    s.controller.pause()
    repl._drain_before_exit(s, io.StringIO())
    assert stops == [1] and s.err.getvalue() == ""


def test_internal_errors_do_not_end_the_session(monkeypatch):
    s = _session()
    monkeypatch.setattr(s.interpreter, "run", lambda *a: 1 / 0)
    code, out, err = _run(s, "print 1\nhelp\n")
    assert code == 1 and "internal error: ZeroDivisionError" in err and "Commands, by group" in out


# ---- reading, completion, highlighting ------------------------------------------------------------


def test_the_parser_says_when_an_input_goes_on():
    s = _session()
    inputs = ("def f() {", "print [1,", "x = (1 +", "print 1", "x = 1 +", "if true { }", "help")
    assert [s.input_state(t) for t in inputs] \
        == [repl.MORE, repl.MORE, repl.MORE, repl.COMPLETE, repl.COMPLETE, repl.OPEN_IF, repl.COMPLETE]


def test_lines_are_grouped_into_inputs():
    lines = ["a = 1\n", "def f() {\n", "  return 1\n", "}\n", "if a == 1 {\n", "}\n", "else {\n", "}\n", "print a\n"]
    inputs = list(repl.read_inputs(lines, _session().input_state))
    assert inputs == ["a = 1", "def f() {\n  return 1\n}", "if a == 1 {\n}\nelse {\n}", "print a"]


def test_a_long_block_is_one_input_and_the_parser_is_asked_rarely_inside_it():
    calls = []

    def state_of(text):
        calls.append(text.count("\n"))
        return _session().input_state(text)

    body = ["    x = 1\n"] * 4000
    inputs = list(repl.read_inputs(["def f() {\n", *body, "}\n", "print 2\n"], state_of))
    assert inputs == ["def f() {\n" + "".join(body) + "}", "print 2"]
    assert len(calls) < 2 * repl.EAGER_LINES + 20  # not once per line (it was quadratic: 60 s for 4000 lines)


def test_reading_long_blocks_sparingly_groups_lines_exactly_as_parsing_every_line(monkeypatch):
    import random
    from pathlib import Path

    state_of = _session().input_state
    programs = sorted((Path(__file__).parent.parent / "programs").rglob("*.mci"))
    rng = random.Random(7)
    for path in programs:
        lines = path.read_text().splitlines(keepends=True)
        for variant in range(3):  # as written, and with lines dropped or repeated (syntax errors in blocks)
            mutated = list(lines)
            for _ in range(variant * 2):
                if mutated:
                    i = rng.randrange(len(mutated))
                    mutated.insert(i, mutated[i]) if rng.random() < 0.5 else mutated.pop(i)
            monkeypatch.setattr(repl, "EAGER_LINES", 10**9)
            every_line = list(repl.read_inputs(mutated, state_of))
            monkeypatch.setattr(repl, "EAGER_LINES", 2)  # skip as much as possible
            sparing = list(repl.read_inputs(mutated, state_of))
            assert sparing == every_line, (path.name, variant)


def test_a_long_if_keeps_its_else(monkeypatch):
    lines = ["c = true", "if c {"] + [f'    print "then {i}"' for i in range(70)] + ["}", "else {", '    print "else"', "}", 'print "after"']
    code, out, err = _repl(monkeypatch, "\n".join(lines) + "\n", "--backend", "kinematic")
    assert code == 0, err
    assert out.splitlines()[-2:] == ["then 69", "after"]


def test_statements_after_a_broken_long_block_still_run(monkeypatch):
    lines = ["def p() {"] + [f"    a{i} = {i}" for i in range(100)] + ["    x = max(1", "    y = 2", "}"] \
        + [f'print "after {i}"' for i in range(3)]
    code, out, err = _repl(monkeypatch, "\n".join(lines) + "\n", "--backend", "kinematic")
    assert code == 1 and "<stdin>:103:5: error" in err
    assert out.splitlines()[-3:] == ["after 0", "after 1", "after 2"]


def test_a_syntax_error_deep_in_a_long_block_is_still_reported_and_the_next_input_runs(monkeypatch):
    lines = ["def f() {"] + ["    x = 1"] * 300 + ["    y = = 2"] + ["    x = 1"] * 300 + ["}", "print 2"]
    code, out, err = _repl(monkeypatch, "\n".join(lines) + "\n", "--backend", "kinematic")
    assert code == 1 and "<stdin>:302:9: error: expected a value after '='" in err
    assert out.endswith("2\n")


def test_completion_fits_the_place():
    def names(before: str) -> list[str]:
        return [name for name, _ in repl.complete(before, {"home", "speed_ratio"}, {"pick": ("p",)})[1]]

    assert names("getFeedbackPosJ") == ["getFeedbackPosJoint"]
    assert names("servoO") == ["servoOFF", "servoON"]
    assert names("pri") == ["print"]
    assert names("pi") == ["pick"]
    assert names("movePTPJointAbs ho") == ["home"]
    assert names("x = sq") == ["sqrt"] and "speed_ratio" in names("x = sp")
    assert names("print p.ca") == ["carPos"]
    assert names("getState -> ") == ["home", "speed_ratio"]
    assert "status" in names("st") and "status" not in names("print 1; st")
    assert names("help wh") == ["while"]


def test_highlighting_follows_the_tokens():
    lines = repl.highlight('print "a#b" # note\nmovePTPJointAbs home + [1]', ["pick"])
    assert lines[0] == [("class:keyword", "print"), ("", " "), ("class:string", '"a#b"'), ("", " "),
                        ("class:comment", "# note")]
    assert ("class:command", "movePTPJointAbs") in lines[1] and ("class:number", "1") in lines[1]
    assert repl.highlight('print "unfinished')[0][-1] == ("class:string", '"unfinished')


def test_new_lines_are_indented_by_what_is_open():
    assert repl.indent_after("def f() {") == 4
    assert repl.indent_after("def f() {\n    x = [1,") == 8
    assert repl.indent_after("print \"{\"") == 0


def test_the_history_lives_in_the_users_data_folder():
    assert repl.history_path({"XDG_DATA_HOME": "/data"}) == "/data/mciscript/history"
    relative = repl.history_path({"XDG_DATA_HOME": "data"})
    assert relative == os.path.join(os.path.expanduser("~"), ".local", "share", "mciscript", "history")


def test_the_repl_module_leaves_prompt_toolkit_for_the_terminal():
    code = "import sys, mciscript.cli, mciscript.repl; print('prompt_toolkit' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=_python_path()), timeout=600)
    assert result.stdout.strip() == "False"



def test_a_bare_expression_prints_its_value_as_pythons_prompt_does():
    s = _session()
    assert s.execute("p = pose(500, 0, 220, 180, 0, 0)") and s.execute("q = [1, 2, 3]")
    code, out, err = _run(s, 'p\nq[1] + 2\n"text"\nservoON\nq[7]\nsevoON\nnope + 1\n')
    assert out == 'pose(500, 0, 220, 180, 0, 0, elbow=free, flag=0)\n4\n"text"\n'  # servoON is still a command
    assert s.controller.getState()[1] & 1  # it ran: the servo is on
    assert code == 1
    assert "<stdin>:7:3: error: index 7 is out of range" in err  # located in the input as typed
    assert "unknown command or procedure 'sevoON' (did you mean 'servoON'?)" in err
    assert "unknown variable 'nope'" in err
