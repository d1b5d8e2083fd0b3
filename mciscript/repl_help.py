"""What `help` says in the REPL about everything that is not an MCI command.

Commands are explained from the command table (mciscript.commands) and
built-in functions from their declarations (mciscript.builtins); this module
holds the short texts for the language's keywords, the REPL's own commands,
`rc` and the constants, and puts every help answer together.
"""

from __future__ import annotations

import textwrap

from mciscript import commands
from mciscript.builtins import BUILTINS, CONSTANTS
from mciscript.lexer import KEYWORDS
from mciscript.mcitypes import RETURN_CODES, AlarmType

_IF = """\
if cond { ... } elif cond { ... } else { ... }
Runs the block of the first condition that is true, or the else block. A
condition is true or false, never a number or a list. In the REPL an `if`
runs as soon as its closing `}` is entered, so write `} else {` and
`} elif cond {` on one line."""

_FOR = """\
for name in list { ... }
Runs the block once for each element of the list, with `name` set to it:
`for j in range(7) { print j }`."""

_LOGIC = """\
a and b, a or b, not a
Logic on true and false. `and` looks at its right side only when the left
is true, `or` only when it is false. Any other value is an error."""

_BOOL = """\
true, false
The two booleans, the results of comparisons and the values that
conditions take. `1 == true` is false: numbers are not booleans."""

KEYWORD_HELP: dict[str, str] = {
    "def": """\
def name(a, b) { ... }
Defines a procedure, called like a command (`name 1, 2 -> r`) or inside an
expression (`x = name(1, 2)`). Its parameters and every name it assigns are
local; it can read the global variables. `def` stands at the top level.
In the REPL a procedure may be defined again: the new body replaces the old.""",
    "return": """\
return, return value
Ends the procedure. `-> r` at the call binds the value; `return` alone gives
OK. Returning a RETURN_ID other than OK makes the call fail, as a command
would, unless the call is prefixed with `try`.""",
    "if": _IF,
    "elif": _IF,
    "else": _IF,
    "while": """\
while cond { ... }
Runs the block again and again as long as the condition is true.""",
    "repeat": """\
repeat n { ... }
Runs the block n times; n is a whole number from 0 up.""",
    "for": _FOR,
    "in": _FOR,
    "break": """\
break
Leaves the innermost while, repeat or for loop at once.""",
    "continue": """\
continue
Skips the rest of the block and goes on with the next round of the
innermost loop.""",
    "try": """\
try NAME args -> vars, try sync
Runs one command, procedure call or sync without stopping when its result
is not OK. The result is in `rc`: `try setSpeedJoint 150` then `print rc`.""",
    "and": _LOGIC,
    "or": _LOGIC,
    "not": _LOGIC,
    "true": _BOOL,
    "false": _BOOL,
    "with": """\
value with field = expr, field = expr
A copy of a pose, frame, limit or speed with some fields changed, e.g.
`p with z = p.z + 100`. The original value stays as it was.""",
    "print": """\
print value, value, ...
Writes the values separated by one space, then a new line. Numbers show at
most 3 decimals; records show as the call that builds them, such as
`pose(400, 0, 300, 180, 0, 0, elbow=free, flag=0)`.""",
    "wait": """\
wait seconds
Lets time pass while queued motion goes on. In the REPL this is wall-clock
time; Ctrl-C ends the wait and stops the arm.""",
    "sync": """\
sync, sync timeout
Waits until the motion queue is empty and the arm is at rest. It fails with
STATUS_ERR while the arm is paused, or when `timeout` seconds pass first.
In the REPL, Ctrl-C during a sync stops the arm.""",
    "assert": """\
assert cond, assert cond, message
Stops with an error when the condition is false, showing the message (or
the condition's text). In the REPL only the current input stops.""",
    "include": """\
include "file.mci"
Runs another file's statements at this point and defines its procedures.
The path is relative to the including file; in the REPL, to the current
folder.""",
}

REPL_HELP: dict[str, str] = {
    "help": """\
help, help NAME
`help` lists the commands by group; `help NAME` explains a command (from
the MCI command table), a keyword, a built-in function, a constant, or one
of your variables and procedures. A REPL command: it must be a line of its
own.""",
    "status": """\
status
Shows the arm at a glance: servo, motion, pause, alarms, queued motions,
the joints and the control point's pose. A REPL command: it must be a line
of its own, and it does not change `rc`.""",
    "rc": """\
rc
The RETURN_ID of the last call, sync or procedure call: `rc.id` (0 is OK),
`rc.name`, `rc.comment`. It is read-only; compare it with a constant:
`rc == VALUE_ERR`.""",
    "free": """\
free
The elbow value that leaves the arm's redundant joint where it is:
`pose(400, 0, 300, 180, 0, 0, elbow = free)`. It is what a pose gets when no
elbow is given.""",
}

_ALARM_TYPE_HELP = {
    AlarmType.FAULT.name: "a fault, which stops the arm",
    AlarmType.WARNING.name: "a warning",
    AlarmType.UNKNOWN.name: "an alarm of no known kind",
}


def topics() -> list[str]:
    """Every name that `help NAME` explains without knowing the session."""
    return sorted({*commands.COMMANDS, *KEYWORDS, *BUILTINS, *CONSTANTS, *REPL_HELP})


def help_for(name: str) -> str | None:
    """The help text for a command, keyword, built-in, constant or REPL command; None when unknown."""
    command = commands.COMMANDS.get(name)
    if command is not None:
        return commands.format_help(command)
    if name in KEYWORD_HELP:
        return f"{name}: a keyword\n\n{KEYWORD_HELP[name]}"
    if name in REPL_HELP:
        return REPL_HELP[name]
    builtin = BUILTINS.get(name)
    if builtin is not None:
        return _wrapped(builtin.signature, f"A built-in function: {builtin.summary}.")
    if name in RETURN_CODES:
        meaning = commands.RETURN_CODE_MEANINGS[name]
        return _wrapped(f"{name} ({RETURN_CODES[name]})",
                        f"A RETURN_ID constant: {meaning}. Compare with it: `rc == {name}`.")
    if name in _ALARM_TYPE_HELP:
        return _wrapped(name, f"An alarm type (the field .type of an Alarm): {_ALARM_TYPE_HELP[name]}. "
                              f"Compare with it: `alarm.type == {name}`.")
    return None


def _wrapped(title: str, text: str, width: int = 78) -> str:
    return "\n".join([title, *textwrap.wrap(text, width)])


def overview(width: int = 78) -> str:
    """What `help` alone prints: the commands by group, then the other names."""
    lines = ["Commands, by group (`help NAME` shows one in full):"]
    for group, (title, note) in commands.GROUPS.items():
        names = [c.name for c in commands.COMMANDS.values() if c.group == group]
        lines.append("")
        lines += textwrap.wrap(f"{title}: {note}", width)
        lines += textwrap.wrap("  ".join(names), width, initial_indent="  ", subsequent_indent="  ")
    jara = [c.name for c in commands.COMMANDS.values() if c.revision == commands.JARA_ONLY]
    lines.append("")
    lines += textwrap.wrap(f"MCI revisions: every command is in {commands.REVISIONS[commands.BOTH_REVISIONS]}, "
                           f"except these, {commands.REVISIONS[commands.JARA_ONLY]}: {'  '.join(jara)}.", width)
    lines.append("")
    lines += _name_list("Keywords", sorted(KEYWORDS), width)
    lines += _name_list("Built-in functions", list(BUILTINS), width)
    lines += _name_list("Constants", [*CONSTANTS, "rc"], width)
    lines.append("")
    lines += textwrap.wrap(
        "In the REPL: `help NAME`, `status`; Tab completes a name; an open { ( [ continues the "
        "input on the next line; Ctrl-C stops a running wait or sync (and the arm) or clears "
        "the line; Ctrl-D ends the REPL once the queued motion is done.", width)
    return "\n".join(lines)


def _name_list(title: str, names: list[str], width: int) -> list[str]:
    return textwrap.wrap(f"{title}: {' '.join(names)}", width, subsequent_indent="  ")
