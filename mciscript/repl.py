"""`mci repl`: the interactive prompt, and its piped mode (LANGUAGE.md §7, docs/repl.md).

A `Session` holds what lives across inputs: one interpreter (its globals,
procedures and `rc`), the names the checker has seen, and the line counter
that makes every error read `<stdin>:LINE:COL` with lines counted across the
session. Each input is parsed, checked against what earlier inputs defined,
and run; an error of any kind is printed as `mci run` prints it and the
session goes on. `help` and `status` lines are REPL commands, handled before
parsing.

On a terminal the prompt is prompt_toolkit's (imported only then): line
editing, history, completion, highlighting from the lexer's tokens, and a
continuation prompt while the parser reports an input that ends inside an
open `{ ( [` (MciError.at_eof). Without a terminal the statements are read
from standard input line by line, and only the program's output is written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import select
import traceback
from collections.abc import Callable, Iterable, Iterator
from typing import TextIO

from mciscript import ast, repl_help
from mciscript.builtins import BUILTINS, CONSTANTS
from mciscript.checker import check, suggest
from mciscript.commands import COMMANDS, GROUPS
from mciscript.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUNTIME, STATIC, SYNTAX, BackendError, MciError, visible
from mciscript.interpreter import Interpreter
from mciscript.lexer import KEYWORDS, tokenize
from mciscript.loader import load_program
from mciscript.marshal import from_mci
from mciscript.recording import RecordWriteError, drain_past_a_record_failure
from mciscript.mcitypes import OK, STATE_MOVING, STATE_PAUSED, STATE_SERVO_ON
from mciscript.parser import parse_echo, parse_recovering
from mciscript.source import Source
from mciscript.values import ALL_FIELD_NAMES, OpError, format_number, repr_value

SOURCE_NAME = "<stdin>"
PROMPT = "mci> "
CONTINUATION = "...  "
INDENT = 4
CLOCK_TICK = 0.05  # seconds between catch-ups of the wall clock while the prompt waits
DRAIN_STEP = 0.02  # seconds between looks at the keyboard while the queue drains at exit

# What an input is, once read so far (Session.input_state).
COMPLETE = "complete"
MORE = "more"  # ends inside an open { ( [: read another line
OPEN_IF = "open-if"  # piped mode: an `if` that an `elif`/`else` on the next line may continue

_HELP_RE = re.compile(r"\s*help(?:\s+([A-Za-z_][A-Za-z0-9_]*))?\s*")
_STATUS_RE = re.compile(r"\s*status\s*")
_TRAILING_COMMENTS_RE = re.compile(r"(?:\s|#[^\n]*)*")
_CONTINUES_IF_RE = re.compile(r"\s*(?:(?:elif|else)\b|#|$)")
_STARTS_WITH_BRANCH_RE = re.compile(r"\s*(?:elif|else)\b")
_EXIT_RE = re.compile(r"\s*(?:exit|quit)(?:\(\))?\s*")


class SessionSource(Source):
    """One input of the session: its lines are numbered from `first_line` on."""

    __slots__ = ("first_line",)

    def __init__(self, text: str, first_line: int, name: str = SOURCE_NAME):
        super().__init__(name, text)
        self.first_line = first_line

    def line_col(self, offset: int) -> tuple[int, int]:
        line, col = super().line_col(offset)
        return line + self.first_line - 1, col

    def line_text(self, line: int) -> str:
        return super().line_text(line - self.first_line + 1)


# ---- the session ----------------------------------------------------------------------------


class Session:
    """The REPL's state across inputs, and how one input is run."""

    def __init__(self, controller, clock, out: TextIO, err: TextIO, *, trace: bool = False,
                 step_budget: int | None = None, show_traceback: bool = False, directory: str = ".", on_call=None):
        self.controller = controller
        self.clock = clock
        self.out = out
        self.err = err
        self.show_traceback = show_traceback
        self.directory = directory  # where `include` paths start
        self.interpreter = Interpreter(controller, clock, out, trace=trace, step_budget=step_budget, on_call=on_call)
        self.known_globals: set[str] = set()
        self.next_line = 1
        self.failures = 0

    # ---- reading -------------------------------------------------------------------------

    def input_state(self, text: str) -> str:
        """COMPLETE, MORE (an open bracket or block at the end) or OPEN_IF."""
        if _repl_command(text) is not None:
            return COMPLETE
        program, errors = parse_recovering(Source(SOURCE_NAME, text))
        if any(e.at_eof for e in errors):
            return MORE
        if not errors and _ends_with_open_if(program, text):
            return OPEN_IF
        return COMPLETE

    def needs_more(self, text: str) -> bool:
        return self.input_state(text) == MORE

    # ---- running -------------------------------------------------------------------------

    def execute(self, text: str) -> bool:
        """Run one input (or a REPL command); report its errors; False when there was one.

        A KeyboardInterrupt while it runs is left to the caller (see interrupted())."""
        source = SessionSource(text, self.next_line)
        self.next_line += text.count("\n") + 1
        command = _repl_command(text)
        if command is not None:
            ok = self.repl_command(*command)
        elif not text.strip():
            ok = True
        else:
            ok = self.run_source(source)
        if not ok:
            self.failures += 1
        return ok

    def run_source(self, source: SessionSource) -> bool:
        program, resolution, errors = self.analyse(source)
        if errors:
            echo = self.analyse_echo(source)
            if echo is None:
                self.report_static(errors, source.text)
                return False
            program, resolution, echo_errors = echo
            if echo_errors:
                # `nope + 1` is no statement at all: say what is wrong with it as an expression;
                # `sevoON` and `movePTPJointAbz [0]` are statements with a misspelt command.
                meant_as_a_value = any(e.kind == SYNTAX for e in errors)
                self.report_static(echo_errors if meant_as_a_value else errors, source.text)
                return False
        self.known_globals = set(resolution.globals)
        interpreter = self.interpreter
        interpreter.where = None
        interpreter.steps = 0  # --step-budget counts per input
        self.clock.now()  # catch up with the wall clock before anything reads the arm
        try:
            interpreter.run(program, resolution)
            return True
        except MciError as e:
            self.failed(e.format(), e)
        except BackendError as e:  # the backend failed while time passed (wait, sync)
            self.failed(f"error: the backend failed: {e}", e)
        except RecordWriteError as e:  # --record's file, as time passed (a full disk): the session goes on
            where = interpreter.location_text()
            e.reported = True
            self.failed(f"{where + ': ' if where else ''}error: {e}", e)
        except RecursionError as e:
            where = interpreter.location_text()
            self.failed(f"{where + ': ' if where else ''}error: the input nests too deeply for the interpreter", e)
        finally:
            self.out.flush()
        return False

    def failed(self, message: str, e: BaseException) -> None:
        """A run-time failure: as in `mci run`, the arm is not left moving; then the error."""
        moving = not _safely(self.controller.is_idle)
        self.stop_arm()
        if self.show_traceback:
            traceback.print_exception(e, file=self.err)
        self.err.write(message + "\n")
        if moving:
            self.err.write("note: the arm was stopped\n")

    def analyse(self, source: SessionSource):
        """Load and check one input against the earlier ones: (program, resolution, errors)."""
        program, errors = load_program(source, self.directory)
        redefined, redefinition_errors = self.redefinitions(program)
        known = {name: p.node for name, p in self.interpreter.procedures.items() if name not in redefined}
        resolution, check_errors = check(program, self.known_globals, known)
        errors = errors + redefinition_errors + check_errors
        errors.sort(key=lambda e: (e.source is not source, e.source.name if e.source else "", e.start))
        return program, resolution, errors

    def analyse_echo(self, source: SessionSource):
        """An input that is a bare expression (`p`, `q[1] + 2`), as in Python's prompt: a program
        that prints its value, its resolution and its errors; None when it is not one."""
        program = parse_echo(source)
        if program is None:
            return None
        known = {name: p.node for name, p in self.interpreter.procedures.items()}
        resolution, errors = check(program, self.known_globals, known)
        return program, resolution, errors

    def redefinitions(self, program: ast.Program) -> tuple[set[str], list[MciError]]:
        """The procedures an input defines again, and the errors of those that may not be.

        A new definition replaces the old one; it may change the number of parameters
        only when no other procedure calls it, since those calls were checked against it."""
        defs = _top_level_defs(program)
        names = {node.name for node, _ in defs}
        errors = []
        for node, source in defs:
            old = self.interpreter.procedures.get(node.name)
            if old is None or len(old.params) == len(node.params):
                continue
            callers = sorted(p.name for p in self.interpreter.procedures.values()
                             if p.name not in names and node.name in _called_names(p.node.body))
            if callers:
                errors.append(_arity_change_error(node, source, len(old.params), callers))
        return names, errors

    # ---- errors --------------------------------------------------------------------------

    def report_static(self, errors: list[MciError], text: str) -> None:
        for e in errors:
            self.err.write(e.format() + "\n")
        if _STARTS_WITH_BRANCH_RE.match(text):
            self.err.write("note: in the REPL an 'if' runs when its '}' is entered: "
                           "write '} else {' or '} elif ... {' on one line\n")
        elif _EXIT_RE.fullmatch(text):
            self.err.write("note: Ctrl-D ends the REPL\n")

    def finish(self) -> None:
        """The end of the session: let the queued motion finish, and leave none behind
        (motion that waits in a pause is stopped)."""
        self.say_record_failure(drain_past_a_record_failure(self.clock))
        if not self.controller.is_idle():
            self.stop_arm()

    def say_record_failure(self, e: RecordWriteError | None) -> None:
        """A record failure while the arm came to rest: said at once (the session may go on)."""
        if e is not None:
            e.reported = True
            self.err.write(f"error: {e}\n")

    def interrupted(self) -> None:
        """Ctrl-C while an input ran: stop the arm and say where the input was."""
        where = self.interpreter.location_text()
        self.stop_arm()
        self.err.write(f"interrupted{' at ' + where if where else ''}: the arm was stopped\n")

    def stop_arm(self) -> None:
        try:
            self.controller.stop()
            self.say_record_failure(drain_past_a_record_failure(self.clock))
        except KeyboardInterrupt:  # a second Ctrl-C: the stop was already sent
            pass
        except Exception as e:  # the backend may be what failed; say so and go on
            self.err.write(f"error: could not stop the arm: {e}\n")

    def internal_error(self, e: BaseException) -> None:
        """A bug in mciscript: stop the arm, report it and keep the prompt."""
        self.stop_arm()
        if self.show_traceback:
            traceback.print_exception(e, file=self.err)
        self.err.write(f"internal error: {type(e).__name__}: {e}\n"
                       "This is a bug in mciscript; run again with --traceback and report it.\n")
        self.failures += 1

    # ---- REPL commands -------------------------------------------------------------------

    def repl_command(self, command: str, argument: str | None) -> bool:
        if command == "status":
            self.out.write(status_text(self.controller, self.clock) + "\n")
            return True
        if argument is None:
            self.out.write(repl_help.overview() + "\n")
            return True
        text = repl_help.help_for(argument) or self.help_for_name(argument)
        if text is None:
            candidates = [*repl_help.topics(), *self.variables(), *self.procedures()]
            self.err.write(f"help: no command, keyword or name '{argument}'{suggest(argument, candidates)}\n")
            return False
        self.out.write(text.rstrip("\n") + "\n")
        return True

    def help_for_name(self, name: str) -> str | None:
        """Help on the session's own names: a procedure's definition, a variable's value."""
        proc = self.interpreter.procedures.get(name)
        if proc is not None:
            line = proc.source.line_col(proc.node.start)[0]
            definition = proc.source.text[proc.node.start:proc.node.end]
            return f"{name}({', '.join(proc.params)}): a procedure defined at {visible(proc.source.name)}:{line}\n\n{definition}"
        if name in self.interpreter.globals:
            try:
                shown = repr_value(self.interpreter.globals[name])
            except OpError as e:
                shown = f"a value that cannot be shown: {e}"
            return f"{name}: a variable, now {shown}"
        if name in self.known_globals:
            return f"{name}: a variable, not set yet"
        return None

    # ---- names, for completion and highlighting -------------------------------------------

    def variables(self) -> set[str]:
        return set(self.interpreter.globals) | self.known_globals

    def procedures(self) -> dict[str, tuple[str, ...]]:
        return {name: p.params for name, p in self.interpreter.procedures.items()}


def _repl_command(text: str) -> tuple[str, str | None] | None:
    """("help", NAME or None) or ("status", None) when the input is a REPL command line."""
    m = _HELP_RE.fullmatch(text)
    if m:
        return "help", m.group(1)
    if _STATUS_RE.fullmatch(text):
        return "status", None
    return None


def _ends_with_open_if(program: ast.Program, text: str) -> bool:
    """The input ends with an `if` without `else`, followed by nothing but comments."""
    if not program.body:
        return False
    last = program.body[-1]
    return type(last) is ast.If and last.orelse is None and _TRAILING_COMMENTS_RE.fullmatch(text, last.end) is not None


def _arity_change_error(node: ast.Def, source: Source, count: int, callers: list[str]) -> MciError:
    one = len(callers) == 1
    message = (f"procedure '{node.name}' takes {count} argument{'s' if count != 1 else ''} and "
               f"{', '.join(repr(c) for c in callers)} call{'s' if one else ''} it so: define "
               f"{'it' if one else 'them'} again in the same input, or give the new procedure another name")
    return MciError(message, source, node.name_start, node.name_start + len(node.name), STATIC)


def _top_level_defs(program: ast.Program, seen: set[int] | None = None) -> list[tuple[ast.Def, Source]]:
    """The procedures a program defines, with those of the files it includes."""
    seen = set() if seen is None else seen
    if id(program) in seen:
        return []
    seen.add(id(program))
    defs = []
    for node in program.body:
        if type(node) is ast.Def:
            defs.append((node, program.source))
        elif type(node) is ast.Include and node.program is not None:
            defs += _top_level_defs(node.program, seen)
    return defs


def _called_names(body: list[ast.Node]) -> set[str]:
    """The names of the commands, procedures and functions a body calls."""
    names: set[str] = set()
    stack: list[object] = list(body)
    while stack:
        node = stack.pop()
        if isinstance(node, (list, tuple)):
            stack.extend(node)
            continue
        if not isinstance(node, ast.Node):
            continue
        if type(node) is ast.CallStmt:
            names.add(node.name)
        elif type(node) is ast.Call and type(node.func) is ast.Name:
            names.add(node.func.name)
        stack.extend(getattr(node, f.name) for f in dataclasses.fields(node))
    return names


# ---- the state of the arm -------------------------------------------------------------------


def queue_length(controller) -> int | None:
    """How many motions are queued, the one in progress included; None when the controller cannot say."""
    count = _safely(controller.queue_length)
    return count if isinstance(count, int) else None


def status_text(controller, clock) -> str:
    """What `status` prints: servo, motion, pause, alarms, queue, joints, pose, robot, time."""
    now = _safely(clock.now)
    rows = [("servo", "?"), ("motion", "?"), ("paused", "?")]
    state = _safely(controller.getState)
    if isinstance(state, tuple) and state[0].id == OK:
        bits = state[1]
        rows = [
            ("servo", "on" if bits & STATE_SERVO_ON else "off"),
            ("motion", "moving" if bits & STATE_MOVING else "at rest"),
            ("paused", "yes (resume goes on, stop ends the motion)" if bits & STATE_PAUSED else "no"),
        ]
    rows += [
        ("alarms", _alarms_text(controller)),
        ("queue", _queue_text(controller)),
        ("joints", _feedback_text(controller.getFeedbackPosJoint, "JointPos", " (degrees)")),
        ("pose", _feedback_text(controller.getFeedbackPosCartesian, "CarPosWithElbow", " (mm, degrees)")),
        ("robot", _robot_text(controller)),
    ]
    if isinstance(now, float):
        rows.append(("time", f"{format_number(now)} s since the REPL started"))
    return "\n".join(f"{name:<8}{value}" for name, value in rows)


def toolbar_text(controller) -> str:
    """The bottom toolbar: the state at a glance (the joints are in `status`)."""
    state = _safely(controller.getState)
    if not (isinstance(state, tuple) and state[0].id == OK):
        return ""
    bits = state[1]
    alarms = _safely(controller.getActiveAlarm)
    count = len(alarms[1]) if isinstance(alarms, tuple) and alarms[0].id == OK else "?"
    queued = queue_length(controller)
    parts = [
        f"servo {'on' if bits & STATE_SERVO_ON else 'off'}",
        "moving" if bits & STATE_MOVING else "at rest",
        *(["PAUSED"] if bits & STATE_PAUSED else []),
        f"queue {'?' if queued is None else queued}",
        f"alarms {count}",
        "help · status · Ctrl-D ends",
    ]
    return " " + " | ".join(parts) + " "


def _safely(call: Callable):
    """A controller call for display: its result, or the exception it raised."""
    try:
        return call()
    except Exception as e:
        return e


def _alarms_text(controller) -> str:
    result = _safely(controller.getActiveAlarm)
    if not isinstance(result, tuple) or result[0].id != OK:
        return f"? ({_problem(result)})"
    alarms = result[1]
    if not alarms:
        return "none"
    return "; ".join(f"{a.code} {a.type.name}: {a.description}" for a in alarms) + " (clearAlarms clears them)"


def _queue_text(controller) -> str:
    n = queue_length(controller)
    if n is None:
        return "?"
    return f"{n} motion{'s' if n != 1 else ''} queued"


def _feedback_text(getter: Callable, mci_type: str, unit: str) -> str:
    result = _safely(getter)
    if not isinstance(result, tuple) or result[0].id != OK:
        return f"not available ({_problem(result)})"
    return repr_value(from_mci(result[1], mci_type)) + unit


def _robot_text(controller) -> str:
    result = _safely(controller.getManipInfo)
    if not isinstance(result, tuple) or result[0].id != OK:
        return f"? ({_problem(result)})"
    info = result[1]
    gripper = "a gripper" if info.isGripper else "no gripper"
    return f"{info.manufactur} {info.type}, {info.axisNum} axes, {gripper}, control cycle {info.cmdCycle} ms"


def _problem(result) -> str:
    if isinstance(result, BaseException):
        return f"{type(result).__name__}: {result}"
    if isinstance(result, tuple):
        result = result[0]
    return repr_value(result)


# ---- completion --------------------------------------------------------------------------------

STATEMENT_KEYWORDS = ("def", "if", "while", "repeat", "for", "try", "print", "wait", "sync",
                      "assert", "include", "return", "break", "continue")
EXPRESSION_KEYWORDS = ("and", "or", "not", "true", "false", "with")

_WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_AFTER_ARROW_RE = re.compile(r"->\s*(?:[A-Za-z_][A-Za-z0-9_]*\s*,\s*)*\Z")
_NEW_NAME_RE = re.compile(r"\s*(?:def|for)\s+\Z")
_FOR_IN_RE = re.compile(r"\s*for\s+[A-Za-z_][A-Za-z0-9_]*\s+\Z")
_HELP_ARG_RE = re.compile(r"\s*help\s+\Z")


def complete(before: str, variables: Iterable[str],
             procedures: dict[str, tuple[str, ...]]) -> tuple[str, list[tuple[str, str]]]:
    """The word before the cursor and the names that may complete it, each with a description."""
    m = _WORD_RE.search(before)
    word = m.group() if m else ""
    head = before[: len(before) - len(word)]
    candidates = _candidates(head, variables, procedures)
    lowered = word.lower()
    matches = [(name, meta) for name, meta in candidates.items() if name.lower().startswith(lowered) and name != word]
    matches.sort(key=lambda c: (not c[0].startswith(word), c[0].lower()))
    return word, matches


def _candidates(head: str, variables: Iterable[str], procedures: dict[str, tuple[str, ...]]) -> dict[str, str]:
    """The names that fit where the word starts, by what comes before it."""
    if head.endswith("."):
        return {name: "field" for name in ALL_FIELD_NAMES}
    if _HELP_ARG_RE.fullmatch(head):
        topics = {t: "help" for t in repl_help.topics() if t not in COMMANDS}
        return {**_command_names(), **_procedure_names(procedures), **topics}
    statement = re.split(r"[;{}\n]", head)[-1]
    stripped = statement.strip()
    if not stripped:
        names = {**_command_names(), **_procedure_names(procedures), **{k: "keyword" for k in STATEMENT_KEYWORDS},
                 **_variable_names(variables)}
        if not head.strip():
            names.update(help="REPL: help, help NAME", status="REPL: the arm at a glance")
        return names
    if stripped == "try":
        return {**_command_names(), **_procedure_names(procedures), "sync": "keyword"}
    if _AFTER_ARROW_RE.search(statement):
        return _variable_names(variables)
    if _NEW_NAME_RE.fullmatch(statement):
        return {}
    if _FOR_IN_RE.fullmatch(statement):
        return {"in": "keyword"}
    return {**_variable_names(variables), **_procedure_names(procedures), **_builtin_names(),
            **{name: "constant" for name in CONSTANTS}, "rc": "the last result",
            **{k: "keyword" for k in EXPRESSION_KEYWORDS}}


def _command_names() -> dict[str, str]:
    return {c.name: f"{GROUPS[c.group][0].lower()}: {_shorten(c.summary)}" for c in COMMANDS.values()}


def _procedure_names(procedures: dict[str, tuple[str, ...]]) -> dict[str, str]:
    return {name: f"procedure({', '.join(params)})" for name, params in procedures.items()}


def _builtin_names() -> dict[str, str]:
    return {b.name: _shorten(b.signature) for b in BUILTINS.values()}


def _variable_names(variables: Iterable[str]) -> dict[str, str]:
    return {name: "variable" for name in variables}


def _shorten(text: str, width: int = 48) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


# ---- highlighting ------------------------------------------------------------------------------

_OPERATOR_STYLE = "class:operator"


def highlight(text: str, procedures: Iterable[str] = ()) -> list[list[tuple[str, str]]]:
    """The text split into lines of (style, text) fragments, styled by the lexer's tokens."""
    styles = _character_styles(text, set(procedures))
    lines: list[list[tuple[str, str]]] = []
    start = 0
    for line in text.split("\n"):
        lines.append(_fragments(line, styles[start:start + len(line)]))
        start += len(line) + 1
    return lines


def _character_styles(text: str, procedures: set[str]) -> list[str]:
    tokens, _ = tokenize(Source("", text))
    styles = [""] * len(text)
    previous_end = 0
    for tok in tokens:
        _style_comments(text, styles, previous_end, tok.start)
        style = _token_style(tok, procedures)
        if style:
            styles[tok.start:tok.end] = [style] * (tok.end - tok.start)
        previous_end = tok.end
    return styles


def _style_comments(text: str, styles: list[str], start: int, end: int) -> None:
    """Between two tokens there is only white space and comments."""
    i = text.find("#", start, end)
    while i >= 0:
        stop = text.find("\n", i, end)
        stop = end if stop < 0 else stop
        styles[i:stop] = ["class:comment"] * (stop - i)
        i = text.find("#", stop, end)


def _token_style(tok, procedures: set[str]) -> str:
    kind = tok.kind
    if kind in KEYWORDS:
        return "class:keyword"
    if kind == "IDENT":
        name = tok.value
        if name in COMMANDS:
            return "class:command"
        if name in BUILTINS:
            return "class:builtin"
        if name in CONSTANTS or name == "rc":
            return "class:constant"
        if name in procedures:
            return "class:procedure"
        return ""
    if kind == "NUMBER":
        return "class:number"
    if kind == "STRING":
        return "class:string"
    if kind == "ERROR":
        # A string still being typed is a string, not yet an error.
        return "class:string" if str(tok.value).startswith('"') else "class:error"
    if kind in ("NEWLINE", "EOF"):
        return ""
    return _OPERATOR_STYLE


def _fragments(line: str, styles: list[str]) -> list[tuple[str, str]]:
    fragments: list[tuple[str, str]] = []
    for ch, style in zip(line, styles):
        if fragments and fragments[-1][0] == style:
            fragments[-1] = (style, fragments[-1][1] + ch)
        else:
            fragments.append((style, ch))
    return fragments


def indent_after(text_before_cursor: str) -> int:
    """Spaces to indent a new line: INDENT per bracket or block still open."""
    tokens, _ = tokenize(Source("", text_before_cursor))
    depth = 0
    for tok in tokens:
        if tok.kind in ("{", "(", "["):
            depth += 1
        elif tok.kind in ("}", ")", "]"):
            depth = max(0, depth - 1)
    return INDENT * depth


# ---- piped mode ------------------------------------------------------------------------------------


# Past this many lines an input with a bracket still open is parsed again only each time its
# length doubles, so that a long block (a procedure piped in) costs linear time, not quadratic.
EAGER_LINES = 64


def read_inputs(lines: Iterable[str], state_of: Callable[[str], str]) -> Iterator[str]:
    """Group lines into inputs: a statement ends where the parser says it is complete.

    An `if` is held until the next line shows whether an `elif` or `else` goes on
    with it, as in a program file. The parser is asked after every line while the
    input is short or its brackets balance; inside a long open block only as the
    block doubles (EAGER_LINES), and when such a parse finds the input complete (a
    syntax error inside the block), the line where it became complete is found by
    bisection and the lines after it are read again as the next inputs: the inputs
    are the same as when the parser is asked after every line."""
    source = iter(lines)
    again: list[str] = []  # lines read past the end of an input, to be read again (last first)
    held: list[str] = []
    state, depth, parsed = COMPLETE, 0, 0  # parsed: lines of `held` at the last parse
    while True:
        line = again.pop() if again else next(source, None)
        if line is None:
            if state != MORE or len(held) == parsed:
                break
            count = len(held)  # the end of input, with lines not parsed yet: parse them now
        else:
            if state == OPEN_IF and not _CONTINUES_IF_RE.match(line):
                yield _chomp("".join(held))
                held, state, depth, parsed = [], COMPLETE, 0, 0
            held.append(line)
            depth += _bracket_change(line)
            count = len(held)
            if state == MORE and depth > 0 and count > EAGER_LINES and count < 2 * parsed:
                continue  # still open: more lines are needed
        new_state = state_of("".join(held))
        if state == MORE and new_state != MORE and count - parsed > 1:  # it ended somewhere in the skipped lines
            end = _first_end(held, parsed, count, state_of)
            again.extend(reversed(held[end:]))
            del held[end:]
            new_state = state_of("".join(held))
            depth = sum(_bracket_change(h) for h in held)
        state, parsed = new_state, len(held)
        if state == COMPLETE:
            yield _chomp("".join(held))
            held, state, depth, parsed = [], COMPLETE, 0, 0
    if held:
        yield _chomp("".join(held))


def _first_end(held: list[str], more: int, ended: int, state_of: Callable[[str], str]) -> int:
    """The number of lines at which the input stops needing more: the first n in (more, ended]
    whose prefix the parser no longer calls MORE, by bisection (the prefix of `more` lines is MORE)."""
    while ended - more > 1:
        middle = (more + ended) // 2
        if state_of("".join(held[:middle])) == MORE:
            more = middle
        else:
            ended = middle
    return ended


def _bracket_change(line: str) -> int:
    """Brackets and braces the line opens minus those it closes (strings and comments end
    with their line, so one line's tokens are enough)."""
    change = 0
    for tok in tokenize(Source(SOURCE_NAME, line))[0]:
        change += _BRACKET_CHANGE.get(tok.kind, 0)
    return change


_BRACKET_CHANGE = {"(": 1, "[": 1, "{": 1, ")": -1, "]": -1, "}": -1}


def _chomp(text: str) -> str:
    return text[:-1] if text.endswith("\n") else text


def _input_lines(stdin) -> Iterator[str]:
    """Lines of standard input as they come; bytes that are not UTF-8 become U+FFFD."""
    binary = getattr(stdin, "buffer", None)
    if binary is None:
        yield from iter(stdin.readline, "")
        return
    for raw in iter(binary.readline, b""):
        yield raw.decode("utf-8", errors="replace")


def run_piped(session: Session, stdin) -> int:
    """Run standard input statement by statement; 0 when nothing failed, else 1."""
    try:
        for text in read_inputs(_input_lines(stdin), session.input_state):
            try:
                session.execute(text)
            except (KeyboardInterrupt, BrokenPipeError):
                raise
            except Exception as e:
                session.internal_error(e)
        session.finish()
    except KeyboardInterrupt:
        session.interrupted()
        return EXIT_INTERRUPTED
    return EXIT_RUNTIME if session.failures else EXIT_OK


# ---- the interactive prompt ---------------------------------------------------------------------


def history_path(environ=os.environ) -> str:
    """$XDG_DATA_HOME/mciscript/history, or ~/.local/share/mciscript/history."""
    base = environ.get("XDG_DATA_HOME", "")
    if not os.path.isabs(base):
        base = os.path.join(os.path.expanduser("~"), ".local", "share")
    return os.path.join(base, "mciscript", "history")


def _make_history(path: str):
    """A file history that never raises; (history, a warning or "")."""
    from prompt_toolkit.history import FileHistory, InMemoryHistory

    class SafeFileHistory(FileHistory):
        problem = ""

        def load_history_strings(self):
            try:
                return list(super().load_history_strings())
            except OSError as e:
                self.problem = f"cannot read {path}: {e.strerror or e}"
                return []

        def store_string(self, string: str) -> None:
            try:
                super().store_string(string)
            except OSError as e:
                self.problem = f"cannot write {path}: {e.strerror or e}"

    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
    except OSError as e:
        folder = os.path.dirname(path)
        return InMemoryHistory(), f"mci: the history is not kept: cannot create {folder}: {e.strerror or e}"
    return SafeFileHistory(path), ""


def _prompt_session(session: Session, history):
    """The prompt_toolkit PromptSession: editing, completion, highlighting, continuation, toolbar."""
    from prompt_toolkit import PromptSession
    from prompt_toolkit.completion import Completer, Completion
    from prompt_toolkit.lexers import Lexer
    from prompt_toolkit.styles import Style

    class MciCompleter(Completer):
        def get_completions(self, document, complete_event):
            word, matches = complete(document.text_before_cursor, session.variables(), session.procedures())
            for name, meta in matches:
                yield Completion(name, start_position=-len(word), display_meta=meta)

    class MciLexer(Lexer):
        def lex_document(self, document):
            lines = highlight(document.text, session.procedures())
            return lambda i: lines[i] if i < len(lines) else []

    def continuation(width: int, line_number: int, wrap_count: int):
        return [("class:continuation", CONTINUATION.ljust(width))]

    def toolbar():
        return toolbar_text(session.controller)

    return PromptSession(
        [("class:prompt", PROMPT)],
        multiline=True,
        prompt_continuation=continuation,
        history=history,
        completer=MciCompleter(),
        complete_while_typing=False,
        lexer=MciLexer(),
        style=Style.from_dict(_STYLE),
        include_default_pygments_style=False,
        bottom_toolbar=toolbar,
        key_bindings=_key_bindings(session),
    )


_STYLE = {
    "prompt": "ansigreen bold",
    "continuation": "ansibrightblack",
    "keyword": "ansiblue bold",
    "command": "ansicyan",
    "procedure": "ansicyan italic",
    "builtin": "ansimagenta",
    "constant": "ansiyellow",
    "number": "ansiyellow",
    "string": "ansigreen",
    "comment": "ansibrightblack italic",
    "error": "ansired underline",
}


def _key_bindings(session: Session):
    """Enter runs a complete input and continues an open one; Esc Enter runs it as it is."""
    from prompt_toolkit.key_binding import KeyBindings

    bindings = KeyBindings()

    @bindings.add("enter")
    def _enter(event):
        buffer = event.current_buffer
        state = buffer.complete_state
        if state is not None and state.current_completion is not None:
            buffer.complete_state = None  # Enter takes the chosen completion, like Tab
            return
        document = buffer.document
        editing_inside = "\n" in buffer.text and not document.is_cursor_at_the_end
        if editing_inside or session.needs_more(buffer.text):
            buffer.insert_text("\n" + " " * indent_after(document.text_before_cursor))
        else:
            buffer.validate_and_handle()

    @bindings.add("escape", "enter")
    def _run_as_is(event):
        event.current_buffer.validate_and_handle()

    @bindings.add("}")
    def _close_block(event):
        buffer = event.current_buffer
        before = buffer.document.current_line_before_cursor
        if before and not before.strip():
            buffer.delete_before_cursor(min(INDENT, len(before)))
        buffer.insert_text("}")

    return bindings


async def _follow_wall_clock(app, session: Session) -> None:
    """While the prompt waits, let the controller follow the wall clock and keep the toolbar current."""
    import asyncio

    shown = None
    while True:
        await asyncio.sleep(CLOCK_TICK)
        try:
            session.clock.now()
            text = toolbar_text(session.controller)
        except Exception:
            continue
        if text != shown:
            shown = text
            app.invalidate()


def run_interactive(session: Session, stdin, banner: str) -> int:
    """The prompt on a terminal: read, run, report, until Ctrl-D."""
    history, warning = _make_history(history_path())
    if warning:
        session.err.write(warning + "\n")
    prompt = _prompt_session(session, history)
    session.out.write(banner + "\n")
    session.out.flush()
    history_reported = False

    def pre_run():
        prompt.app.create_background_task(_follow_wall_clock(prompt.app, session))

    while True:
        try:
            text = prompt.prompt(pre_run=pre_run)
        except KeyboardInterrupt:
            continue  # Ctrl-C at the prompt clears the line
        except (EOFError, OSError):  # Ctrl-D, or the terminal went away
            break
        problem = getattr(history, "problem", "")
        if problem and not history_reported:
            session.err.write(f"mci: the history is not saved: {problem}\n")
            history_reported = True
        _execute_interactively(session, text)
    _drain_before_exit(session, stdin)
    return EXIT_OK


def _execute_interactively(session: Session, text: str) -> None:
    try:
        session.execute(text)
    except KeyboardInterrupt:
        session.interrupted()
    except Exception as e:
        session.internal_error(e)
    finally:
        session.err.flush()


def _drain_before_exit(session: Session, stdin) -> None:
    """Ctrl-D: let the queued motion finish; Ctrl-C or a second Ctrl-D stops the arm and ends at once.

    Motion that waits in a pause is stopped: the REPL leaves none behind."""
    controller, clock = session.controller, session.clock
    if controller.is_idle():
        return
    if not controller.is_paused():
        session.err.write("waiting for the queued motion to finish (Ctrl-C or Ctrl-D stops the arm)\n")
        session.err.flush()
        try:
            with _keys_without_echo(stdin) as keys:
                while not controller.is_idle() and not controller.is_paused():
                    try:
                        clock.wait(DRAIN_STEP)
                    except RecordWriteError as e:  # the motion goes on
                        session.say_record_failure(e)
                    if "\x04" in keys():
                        break
        except KeyboardInterrupt:
            pass
    if not controller.is_idle():
        try:
            controller.stop()  # and end at once, without waiting for the arm to come to rest
        except Exception as e:
            session.err.write(f"error: could not stop the arm: {e}\n")


@contextlib.contextmanager
def _keys_without_echo(stdin):
    """The keys typed meanwhile, read without waiting: a function giving what came since the last call."""
    try:
        fd = stdin.fileno()
    except (AttributeError, ValueError, OSError):
        yield lambda: ""
        return
    import termios
    import tty

    try:
        saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)  # keys one by one, no echo; Ctrl-C still interrupts
    except (termios.error, OSError):
        saved = None

    def keys() -> str:
        text = ""
        while select.select([fd], [], [], 0)[0]:
            data = os.read(fd, 1024)
            if not data:
                return text + "\x04"  # the end of input counts as Ctrl-D
            text += data.decode("utf-8", errors="replace")
        return text

    try:
        yield keys
    finally:
        if saved is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)


# ---- the entry point ----------------------------------------------------------------------------------


def is_terminal(stdin, stdout) -> bool:
    try:
        return stdin.isatty() and stdout.isatty()
    except (AttributeError, ValueError):
        return False


def run_repl(controller, clock, options, stdin, stdout: TextIO, stderr: TextIO, on_call=None) -> int:
    """`mci repl`: the prompt on a terminal, piped mode otherwise. on_call: see Interpreter."""
    session = Session(controller, clock, stdout, stderr, trace=options.trace,
                      step_budget=options.step_budget, show_traceback=options.traceback, on_call=on_call)
    if not is_terminal(stdin, stdout):
        return run_piped(session, stdin)
    from mciscript import __version__

    banner = (f"mciscript {__version__} on {controller.profile.name} ({options.backend} backend). "
              "`help` lists the commands, Ctrl-D ends.")
    return run_interactive(session, stdin, banner)


__all__ = ["Session", "SessionSource", "run_repl", "run_piped", "read_inputs", "complete", "highlight",
           "status_text", "toolbar_text", "history_path", "indent_after"]
