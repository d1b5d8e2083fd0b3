"""Fuzzing mciscript: generated, mutated and random programs through `mci check` and `mci run`.

Three kinds of input, each made from a fixed seed and its index alone (so any
input can be made again with --replay KIND:INDEX):

  grammar   programs built from the grammar's rules (grammar/mciscript.ebnf):
            statements, blocks, procedures, small loops, expressions, calls of
            the real commands of mciscript.commands.COMMANDS with arguments of
            the right and (sometimes) the wrong type
  mutation  every program under programs/, with tokens (from mciscript.lexer)
            inserted, deleted, swapped, duplicated or replaced, and bytes
            flipped, inserted, deleted and spliced
  bytes     raw bytes: random, invalid UTF-8, NUL, odd line ends, huge
            numbers, deep nesting, long lines

Each input is written to a temporary folder and run in-process through
mciscript.cli.main as `mci check FILE` and
`mci run --backend kinematic --step-budget N --time-limit T FILE`. The property: each exits
0, or 1 or 3 with a located error ("FILE:LINE:COL: error:" or
"FILE:LINE: error:") on stderr; never 70 (internal error), another exit code,
a Python traceback, a hang or a run too slow. `mci check` and `mci run` must
also agree on whether the program has static errors. The step budget bounds
loops and calls, the time limit (300 simulated seconds by default) the motions
and waits.

Hangs are found without the wall clock, so that a loaded machine finds the
same ones as an idle one: a CPU-time timer (ITIMER_PROF) ticks every --timeout
seconds of this process's CPU time, and a command that made no progress since
the last tick (no step of the interpreter, no simulated time passing) is a
hang. A command that does progress (long simulated `wait`s and `sync`s take
about 1.4 ms of CPU time per simulated second) is counted as slow and goes on,
up to --slow-limit seconds of CPU time; past that it is "too slow". A wall-clock
timer of --wall-limit seconds (30 minutes) is only a safety net for a run that
blocks without using the CPU.

Usage:
    python bench/fuzz.py --inputs N --seed S [--kind grammar|mutation|bytes|all] [--out DIR] [--jobs J]
    python bench/fuzz.py --replay grammar:123 --seed S     # one input again, with its output
    python bench/fuzz.py --minimize FILE                   # shrink a failing input, keeping its failure

Prints the inputs tried, the inputs per second and the distinct failures
(grouped by exception type and the mciscript function where it was raised),
writes each failing input (at most --keep per failure) and a summary.json to
the output folder, and exits 1 when any input failed.

Speed: building the argparse parser of `mci` (gettext look-ups) and reading
the robot profile cost more than checking a small program, and neither depends
on the input, so by default both are built once per process (--no-cache turns
this off). Memory is bounded by an address-space limit (--memory-mb above the
process's size at start), so that a program that grows a string without end
fails with MemoryError in this process instead of waking the OOM killer.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import functools
import io
import json
import multiprocessing
import os
import random
import re
import resource
import shutil
import signal
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from mciscript import cli  # noqa: E402
from mciscript.builtins import BUILTINS, CONSTANTS  # noqa: E402
from mciscript.commands import COMMANDS  # noqa: E402
from mciscript.errors import EXIT_INTERRUPTED  # noqa: E402
from mciscript.interpreter import Interpreter  # noqa: E402
from mciscript.lexer import KEYWORDS, tokenize  # noqa: E402
from mciscript.source import Source  # noqa: E402
from mciscript.values import ALL_FIELD_NAMES, WITH_FIELD_NAMES  # noqa: E402

PROGRAMS_DIR = ROOT / "programs"
KINDS = ("grammar", "mutation", "bytes")
PACKAGE_DIRS = tuple(str(p) + os.sep for p in (ROOT / "mciscript", ROOT / "backends"))

# =============================================================================================
# The vocabulary, shared with tests/fuzz_strategies.py
# =============================================================================================

HOME = (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0)  # the panda's start position (degrees)
N_JOINTS = len(HOME)
COMMAND_NAMES = tuple(COMMANDS)
BUILTIN_NAMES = tuple(BUILTINS)
CONSTANT_NAMES = tuple(CONSTANTS)
RETURN_CODE_NAMES = ("OK", "NG", "STATUS_ERR", "VALUE_ERR", "NOT_SV_ON_ERR", "FULL_MOTION_QUEUE_ERR", "NOT_IMPLEMENTED")
OPERATORS = ("->", "==", "!=", "<=", ">=", "+", "-", "*", "/", "%", "<", ">", "=", "(", ")", "[", "]", "{", "}", ",", ".", ";")
BINARY_NUMBER_OPS = ("+", "-", "*", "/", "%")
COMPARISONS = ("==", "!=", "<", "<=", ">", ">=")
FIELDS = tuple(ALL_FIELD_NAMES)
WITH_FIELDS = tuple(WITH_FIELD_NAMES)

# Numbers that sit on or next to an edge somewhere: ratios 1..100, ULONG, 3600 s waits, angles, floats.
INTERESTING_NUMBERS = (
    "0", "1", "2", "-1", "0.5", ".5", "1.5", "-0", "7", "6", "8", "10", "45", "90", "-90", "180", "-180",
    "360", "100", "101", "99", "1000", "3600", "3601", "3599.999", "4294967295", "4294967296", "1e308",
    "1e309", "-1e308", "1e-320", "5e-324", "1e-9", "2.5e-3", "123456789012345678901234567890", "9007199254740993",
    "1e15", "1e16", "0.0001", "1e3", "10000000", "10000001", "5e4", "1e5", "3e5",
)
SMALL_WAITS = ("0", "0.001", "0.01", "0.02", "0.05", "0.1", "0.2", "0.3")
STRINGS = ('""', '"s"', '"home"', '"a\\nb"', '"\\t"', '"\\\\"', '"\\""', '"é"', '"日本"', '"x = "', '"OK"',
           '"' + "long " * 20 + '"')
BAD_STRINGS = ('"\\u"', "'s'", '"open', '"tab\there"')
INCLUDE_TARGETS = ('"_lib.mci"', '"_helpers.mci"', '"_divide.mci"', '"_cycle_a.mci"', '"fuzz.mci"',
                   '"missing.mci"', '"."', '""', '"sub"', '"sub/_inner.mci"', '"/dev/null"')
# The files written next to each input, for its includes.
HELPER_FILES = {
    "_lib.mci": "lib_value = 3\ndef lib_twice(x) {\n    return x * 2\n}\nprint \"lib loaded\"\n",
    "sub/_inner.mci": "inner = [1, 2, 3]\ndef inner_sum(l) {\n    s = 0\n    for v in l { s = s + v }\n    return s\n}\n",
}

# Value types of the generator; each MCI parameter type maps to one.
MCI_TO_TYPE = {
    "JointPos": "joints", "DoubleSeq": "joints", "LimitSeq": "limits", "HgMatrix": "frame",
    "CarPosWithElbow": "pose", "LimitValue": "limit", "CartesianSpeed": "speed", "ULONG": "ulong",
    "double": "num", "AlarmSeq": "alarms", "ManipInfo": "info",
}
VALUE_TYPES = ("num", "ulong", "bool", "str", "joints", "list", "limits", "pose", "frame", "limit", "speed", "rid")
TYPE_FIELDS = {
    "pose": ("x", "y", "z", "roll", "pitch", "yaw", "elbow", "flag", "structFlag", "carPos"),
    "frame": ("x", "y", "z", "roll", "pitch", "yaw"),
    "limit": ("lower", "upper"),
    "speed": ("translation", "rotation"),
    "rid": ("id", "comment", "name"),
    "info": ("manufactur", "type", "axisNum", "cmdCycle", "isGripper"),
}
NUMBER_FIELDS = {
    "pose": ("x", "y", "z", "roll", "pitch", "yaw", "flag", "structFlag"),
    "frame": ("x", "y", "z", "roll", "pitch", "yaw"),
    "limit": ("lower", "upper"),
    "speed": ("translation", "rotation"),
    "rid": ("id",),
}


def fmt(x: float) -> str:
    """A number as mciscript source (no exponent for ordinary values, never a leading '-')."""
    if x == int(x) and abs(x) < 1e12:
        s = str(int(x))
    else:
        s = repr(round(x, 4))
    return s if not s.startswith("-") else "-" + s[1:]


# =============================================================================================
# grammar: a random-based generator following grammar/mciscript.ebnf
# =============================================================================================


class GrammarGen:
    """One program from a random.Random, rule by rule; mostly well-formed, sometimes not quite.

    Variables are tracked with the type of the value they were given, so that
    most programs get past the checker and run; with a small probability an
    argument or an operand has the wrong type, a count is off, or a name is
    unknown, to reach the checker's and the interpreter's error paths.
    """

    def __init__(self, rng: random.Random):
        self.r = rng
        # A clean program makes no deliberate mistake (its errors come from values at run time); a
        # noisy one has wrong types, wrong counts, unknown names and misplaced statements now and then.
        self.noise = 0.0 if rng.random() < 0.7 else rng.choice((0.5, 1.0, 2.0))
        self.wrong = self.noise * rng.choice((0.01, 0.03, 0.08))  # how often a value is of the wrong type
        self.vars: dict[str, str] = {}  # visible name -> value type
        self.procs: dict[str, int] = {}  # name -> parameter count
        self.counter = 0
        self.in_loop = 0
        self.in_proc = False
        self.statements = 0
        self.max_statements = rng.choice((4, 8, 15, 30))
        self.big_wait_left = 1 if rng.random() < 0.0001 else 0  # a long simulated wait is rare: it costs seconds

    # ---- names ---------------------------------------------------------------------------

    def oops(self, p: float) -> bool:
        """A deliberate mistake, with probability p in a noisy program (never in a clean one)."""
        return self.noise > 0 and self.r.random() < p * self.noise

    def fresh(self, prefix: str = "v") -> str:
        self.counter += 1
        return f"{prefix}{self.counter}"

    def var_of(self, t: str) -> str | None:
        names = [n for n, vt in self.vars.items() if vt == t]
        return self.r.choice(names) if names else None

    # ---- expressions (expr = or_expr ...) ------------------------------------------------

    def expr(self, t: str, depth: int = 3) -> str:
        r = self.r
        if r.random() < self.wrong:
            t = r.choice(VALUE_TYPES)
        if depth <= 0 or r.random() < 0.35:
            return self.leaf(t)
        d = depth - 1
        if r.random() < 0.08:
            return "(" + self.expr(t, d) + ")"
        return getattr(self, "ex_" + t, self.ex_any)(d)

    def leaf(self, t: str) -> str:
        r = self.r
        name = self.var_of(t)
        if name is not None and r.random() < 0.5:
            return name
        if t == "num":
            return r.choice(INTERESTING_NUMBERS) if r.random() < 0.2 else fmt(r.choice((r.randint(-5, 200), r.uniform(-200, 200))))
        if t == "ulong":
            return r.choice(("1", "10", "30", "50", "100", "0", "101", "-1", "1.5", "4294967295", "4294967296")) if r.random() < 0.3 else str(r.randint(1, 100))
        if t == "bool":
            return r.choice(("true", "false"))
        if t == "str":
            return r.choice(BAD_STRINGS) if self.oops(0.02) else r.choice(STRINGS)
        if t == "joints":
            return self.joint_list()
        if t == "list":
            return "[" + ", ".join(self.leaf(r.choice(("num", "num", "str", "bool"))) for _ in range(r.randint(0, 4))) + "]"
        if t == "limits":
            return "[" + ", ".join(f"limit({fmt(-150 + r.randint(-30, 30))}, {fmt(150 + r.randint(-30, 30))})" for _ in range(self.count())) + "]"
        if t == "pose":
            return self.pose_literal()
        if t == "frame":
            return "frame(" + ", ".join(self.coords(small=True)) + ")"
        if t == "limit":
            a = r.randint(-900, 100)
            return f"limit({fmt(a)}, {fmt(a + r.choice((0, 1, 500, 1500, -10)))})"
        if t == "speed":
            return f"speed({r.choice(('250', '100', '1', '0', '-5', '1e6', '50.5'))}, {r.choice(('90', '30', '1', '0', '360', '1e308'))})"
        if t == "rid":
            return r.choice(("rc", "rc", *RETURN_CODE_NAMES))
        if t == "alarms" or t == "info":
            return self.leaf("list")
        return self.leaf(r.choice(VALUE_TYPES))

    def count(self) -> int:
        """How many joints a list has: mostly the right number, sometimes one off, empty or long."""
        r = self.r.random()
        if r < 0.85:
            return N_JOINTS
        return self.r.choice((0, 1, N_JOINTS - 1, N_JOINTS + 1, 20))

    def joint_list(self) -> str:
        r = self.r
        n = self.count()
        spread = r.choice((0, 2, 10, 40, 400))
        values = [(HOME[i] if i < N_JOINTS else 0.0) + r.uniform(-spread, spread) for i in range(n)]
        items = [fmt(round(v, r.choice((0, 1, 3)))) for v in values]
        if items and self.oops(0.03):
            items[r.randrange(len(items))] = r.choice(("1e308", "1e309 - 1e309", '"x"', "true", "[1]", "free", "1e309"))
        return "[" + ", ".join(items) + (", " if items and r.random() < 0.05 else "") + "]"

    def coords(self, small: bool = False) -> list[str]:
        r = self.r
        if small:
            xyz = [r.randint(-100, 100), r.randint(-100, 100), r.randint(-100, 100)]
        else:
            xyz = [r.randint(300, 600), r.randint(-250, 250), r.randint(50, 600)]
        rpy = [r.choice((180, 180, 179, -180, 170, 0, 90)), r.choice((0, 0, 5, -10, 90, -90)), r.choice((0, 0, 45, -90, 180))]
        out = [fmt(v) for v in xyz + rpy]
        if self.oops(0.03):
            out[r.randrange(6)] = r.choice(("1e308", "1e309", "1e309 - 1e309", "-0", "1e-320", "x"))
        return out

    def pose_literal(self, rel: bool = False) -> str:
        r = self.r
        if rel:
            parts = [fmt(r.choice((0, 0, 10, -20, 50, -50, 5))) for _ in range(3)] + ["0", "0", fmt(r.choice((0, 0, 10, -30)))]
        else:
            parts = self.coords()
        extra = []
        if r.random() < 0.3:
            extra.append("elbow = " + r.choice(("free", "0", "30", "-45", "170", "1e308", "free")))
        if r.random() < 0.2:
            extra.append("flag = " + r.choice(("0", "1", "2", "4294967295", "4294967296", "-1", "0.5")))
        if r.random() < 0.05:
            r.shuffle(extra)
        if self.oops(0.02):
            extra.append(r.choice(("elbw = 0", "flag = 1, flag = 2", "x = 1")))
        return "pose(" + ", ".join(parts + extra) + ")"

    def ex_num(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.3:
            return f"{self.expr('num', d)} {r.choice(BINARY_NUMBER_OPS)} {self.expr('num', d)}"
        if k < 0.38:
            return "-" + self.expr("num", d)
        if k < 0.6:
            t = r.choice(tuple(NUMBER_FIELDS))
            return f"{self.postfix_base(t, d)}.{r.choice(NUMBER_FIELDS[t])}"
        if k < 0.68:
            return f"{self.expr('joints', d)}[{r.choice(('0', '1', '6', '7', '-1', '0.5', str(r.randint(0, 6))))}]"
        if k < 0.75:
            return f"len({self.expr(r.choice(('joints', 'str', 'list')), d)})"
        fn = r.choice(("abs", "sqrt", "sin", "cos", "tan", "asin", "acos", "atan2", "round", "min", "max", "round"))
        if fn == "atan2":
            return f"atan2({self.expr('num', d)}, {self.expr('num', d)})"
        if fn == "round":
            return f"round({self.expr('num', d)}" + (f", {r.choice(('0', '2', '15', '16', '-1', '1.5'))})" if r.random() < 0.5 else ")")
        if fn in ("min", "max"):
            if r.random() < 0.4:
                return f"{fn}({self.expr('joints', d)})"
            return f"{fn}(" + ", ".join(self.expr("num", d) for _ in range(r.randint(1, 3))) + ")"
        return f"{fn}({self.expr('num', d)})"

    def ex_ulong(self, d: int) -> str:
        r = self.r
        if r.random() < 0.5:
            return f"round({self.expr('num', d)})"
        return f"{self.leaf('ulong')} {r.choice(('+', '-', '*'))} {r.randint(0, 3)}"

    def ex_bool(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.35:
            t = r.choice(("num", "num", "str"))
            return f"{self.expr(t, d)} {r.choice(COMPARISONS)} {self.expr(t, d)}"
        if k < 0.5:
            t = r.choice(VALUE_TYPES)
            return f"{self.expr(t, d)} {r.choice(('==', '!='))} {self.expr(r.choice((t, t, 'num')), d)}"
        if k < 0.65:
            return f"not {self.expr('bool', d)}"
        if k < 0.85:
            return f"{self.expr('bool', d)} {r.choice(('and', 'or'))} {self.expr('bool', d)}"
        return f"rc == {r.choice(RETURN_CODE_NAMES)}"

    def ex_str(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.35:
            return f"str({self.expr(r.choice(VALUE_TYPES), d)})"
        if k < 0.6:
            return f"{self.expr('str', d)} + {self.expr('str', d)}"
        if k < 0.75:
            return f"{self.expr('str', d)}[{r.choice(('0', '1', '-1', '100'))}]"
        return f"{self.postfix_base('rid', d)}.{r.choice(('comment', 'name'))}"

    def ex_joints(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.3:
            return f"{self.expr('joints', d)} {r.choice(('+', '-'))} {self.joint_list() if r.random() < 0.7 else self.expr('joints', d)}"
        if k < 0.45:
            return f"{self.expr('joints', d)} * {r.choice(('0', '1', '0.5', '-1', '2', '1e308'))}"
        if k < 0.55:
            return f"[{', '.join(self.expr('num', d) for _ in range(self.count()))}]"
        return self.joint_list()

    def ex_list(self, d: int) -> str:
        r = self.r
        if r.random() < 0.4:
            n = r.choice(("0", "1", "3", "5", "-1", "2.5", "10000000", "10000001"))
            if r.random() < 0.98 and n in ("10000000", "10000001"):
                n = "3"  # a ten-million-number list costs a second: keep it rare
            return r.choice((f"range({n})", f"range(1, {n})", f"range(0, {n}, 2)", "range(5, 0, -1)", "range(0, 1, 0)"))
        return "[" + ", ".join(self.expr(r.choice(VALUE_TYPES), d) for _ in range(r.randint(0, 3))) + "]"

    def ex_limits(self, d: int) -> str:
        return "[" + ", ".join(self.expr("limit", d) for _ in range(self.count())) + "]"

    def ex_pose(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.35:
            updates = ", ".join(f"{r.choice(TYPE_FIELDS['pose'][:8])} = {self.expr('num', d)}" for _ in range(r.randint(1, 2)))
            return f"{self.postfix_base('pose', d)} with {updates}"
        if k < 0.5:
            return f"{self.expr('frame', d)} * {self.expr('pose', d)}"
        if k < 0.6:
            return f"CarPosWithElbow({self.expr('frame', d)}, {r.choice(('free', '0', '30', '-1e309'))}, {r.choice(('0', '1', '3', '7', '-1'))})"
        return self.pose_literal(rel=r.random() < 0.3)

    def ex_frame(self, d: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.25:
            return f"{self.expr('frame', d)} * {self.expr('frame', d)}"
        if k < 0.4:
            return f"inv({self.expr(r.choice(('frame', 'frame', 'pose')), d)})"
        if k < 0.5:
            return f"{self.postfix_base('pose', d)}.carPos"
        if k < 0.6:
            rows = [[r.choice(("1", "0", "0", "0.5", "-1", "2")) for _ in range(3)] + [fmt(r.randint(-100, 100))] for _ in range(r.choice((3, 3, 3, 2, 4)))]
            return "HgMatrix([" + ", ".join("[" + ", ".join(row) + "]" for row in rows) + "])"
        if k < 0.75:
            return f"{self.postfix_base('frame', d)} with {r.choice(TYPE_FIELDS['frame'])} = {self.expr('num', d)}"
        return "frame(" + ", ".join(self.expr("num", d - 1) if r.random() < 0.2 else c for c in self.coords(small=True)) + ")"

    def ex_limit(self, d: int) -> str:
        r = self.r
        if r.random() < 0.4:
            return f"{self.postfix_base('limit', d)} with {r.choice(('lower', 'upper'))} = {self.expr('num', d)}"
        return f"limit({self.expr('num', d)}, {self.expr('num', d)})"

    def ex_speed(self, d: int) -> str:
        r = self.r
        if r.random() < 0.4:
            return f"{self.postfix_base('speed', d)} with {r.choice(('translation', 'rotation'))} = {self.expr('num', d)}"
        return f"speed({self.expr('num', d)}, {self.expr('num', d)})"

    def ex_rid(self, d: int) -> str:
        return self.leaf("rid")

    def ex_any(self, d: int) -> str:
        return self.expr(self.r.choice(VALUE_TYPES), d)

    def postfix_base(self, t: str, d: int) -> str:
        """A value that a postfix (.field, [i], with) applies to: a name or a parenthesised expression."""
        name = self.var_of(t)
        if name is not None and self.r.random() < 0.6:
            return name
        if t == "rid":
            return "rc"
        e = self.expr(t, d)
        return e if re.fullmatch(r"[A-Za-z_]\w*(\(.*\))?", e) and "with" not in e else "(" + e + ")"

    def call_expr(self, d: int) -> str:
        """A procedure used as a function inside an expression."""
        if not self.procs:
            return self.expr("num", d)
        name = self.r.choice(tuple(self.procs))
        n = self.procs[name] + (self.r.choice((-1, 1)) if self.oops(0.02) else 0)
        return f"{name}(" + ", ".join(self.expr(self.r.choice(("num", "joints", "pose")), d) for _ in range(max(0, n))) + ")"

    # ---- statements ------------------------------------------------------------------------

    def program(self) -> str:
        r = self.r
        lines: list[str] = []
        if r.random() < 0.03:
            lines.append(r.choice(("\ufeff", "#!/usr/bin/env mci", "# a program")))
        if r.random() < 0.85:
            lines.append("servoON")
        if r.random() < 0.3:
            lines.append(f"setSpeedJoint {r.choice(('100', '80', '100', '50'))}")
        if r.random() < 0.05:
            lines.append(f"include {r.choice(INCLUDE_TARGETS)}")
        # Procedures are known before the program runs: draw their names and arities first.
        defs = []
        for _ in range(r.choice((0, 0, 1, 1, 2, 3))):
            name = self.fresh("proc")
            self.procs[name] = r.randint(0, 3)
            defs.append(name)
        saved = dict(self.vars)
        for name in defs:
            lines.append(self.def_stmt(name))
        self.vars = saved
        while self.statements < self.max_statements:
            lines.append(self.statement(depth=3))
        if r.random() < 0.3:
            lines.append(r.choice(("sync", "try sync", "sync 5", "wait 0.1", "stop", "pause", "print rc")))
        return self.join(lines)

    def join(self, lines: list[str]) -> str:
        r = self.r
        style = r.random()
        out = []
        for i, line in enumerate(lines):
            if style < 0.1 and i and not line.startswith(("def ", "\ufeff", "#", "include")) and not lines[i - 1].startswith(("def ", "\ufeff", "#")):
                out.append("; " + line)
            else:
                out.append(("\n" if i else "") + line)
            if r.random() < 0.03:
                out.append("  # " + r.choice(("a comment", "{ ( [", "\"", "é", "#")))
            if r.random() < 0.03:
                out.append(r.choice(("\n", "\n\n", "\r\n", "\t")))
        text = "".join(out)
        return text + ("\n" if r.random() < 0.8 else "")

    def block(self, depth: int) -> str:
        r = self.r
        n = r.choice((0, 1, 1, 2, 3))
        body = [self.statement(depth) for _ in range(n)]
        if not body:
            return "{ }" if r.random() < 0.5 else "{}"
        if r.random() < 0.25 and all("\n" not in s for s in body) and not any(s.startswith("def") for s in body):
            return "{ " + "; ".join(body) + " }"
        inner = "\n".join(body)
        return "{\n" + "\n".join("    " + line for line in inner.split("\n")) + "\n}"

    def statement(self, depth: int) -> str:
        self.statements += 1
        r = self.r
        choices = [
            (self.call_stmt, 30), (self.assign_stmt, 18), (self.print_stmt, 8), (self.if_stmt, 6 if depth else 0),
            (self.repeat_stmt, 4 if depth else 0), (self.for_stmt, 4 if depth else 0), (self.while_stmt, 3 if depth else 0),
            (self.wait_stmt, 5), (self.sync_stmt, 4), (self.assert_stmt, 3), (self.proc_call_stmt, 6 if self.procs else 0),
            (self.loop_exit_stmt, 4 if self.in_loop else 0.2 * self.noise),
            (self.return_stmt, 3 if self.in_proc else 0.2 * self.noise), (self.odd_stmt, 0.6 * self.noise),
        ]
        fns, weights = zip(*choices)
        return r.choices(fns, weights)[0](max(0, depth - 1))

    def def_stmt(self, name: str) -> str:
        r = self.r
        n = self.procs[name]
        params = [self.fresh("p") for _ in range(n)]
        if n >= 2 and self.oops(0.02):
            params[1] = params[0]  # duplicate parameter: a static error
        self.in_proc, saved = True, dict(self.vars)
        for p in params:
            self.vars[p] = r.choice(("num", "joints", "pose"))
        body = self.block(2)
        if r.random() < 0.7:
            ret = "return " + self.expr(r.choice(("num", "num", "rid", "pose", "joints")), 2)
            body = body[:-1].rstrip() + ("\n    " if body.startswith("{\n") else "; ") + ret + ("\n}" if body.startswith("{\n") else " }")
        self.in_proc, self.vars = False, saved
        return f"def {name}({', '.join(params)}) {body}"

    def args_for(self, command) -> list[str]:
        r = self.r
        args = []
        for p in command.inputs:
            t = MCI_TO_TYPE[p.type]
            if t == "pose" and command.name.endswith("Rel") and r.random() < 0.8:
                args.append(self.pose_literal(rel=True))
            elif t == "num" and r.random() < 0.7:
                args.append(r.choice(("0.3", "0.1", "0.5", "0.05", "1", "0", "-0.1", "2")))
            elif t == "limits" and r.random() < 0.5 and self.var_of("limits"):
                args.append(self.var_of("limits"))
            else:
                args.append(self.expr(t, 2))
        if self.oops(0.01):  # a wrong count of arguments
            if args and r.random() < 0.5:
                args.pop()
            else:
                args.append(self.expr("num", 1))
        return args

    def call_stmt(self, depth: int) -> str:
        r = self.r
        name = r.choice(COMMAND_NAMES)
        if self.oops(0.01):
            name = r.choice(("movePTPJointAbz", "servoOn", "print_", "proc1", "len", "OK"))
        command = COMMANDS.get(name)
        args = self.args_for(command) if command else [self.expr("num", 1)]
        text = name + (" " + ", ".join(args) if args else "")
        if command and command.outputs and r.random() < 0.8:
            targets = [self.fresh() for _ in command.outputs]
            if self.oops(0.02):
                targets = targets[:-1] if len(targets) > 1 and r.random() < 0.5 else targets + ["extra"]
            for t, p in zip(targets, command.outputs):
                self.vars[t] = MCI_TO_TYPE[p.type]
            text += " -> " + ", ".join(targets)
        elif self.oops(0.01):
            text += " -> " + self.fresh()
        if r.random() < 0.5:
            text = "try " + text
        return text

    def proc_call_stmt(self, depth: int) -> str:
        r = self.r
        name = r.choice(tuple(self.procs))
        n = self.procs[name] + (r.choice((-1, 1)) if self.oops(0.02) else 0)
        text = name + (" " + ", ".join(self.expr(r.choice(("num", "joints", "pose")), 2) for _ in range(max(0, n))) if n > 0 else "")
        if r.random() < 0.3:
            target = self.fresh()
            self.vars[target] = "num"
            text += " -> " + target
        return ("try " if r.random() < 0.4 else "") + text

    def assign_stmt(self, depth: int) -> str:
        r = self.r
        if self.vars and r.random() < 0.3:
            name = r.choice(tuple(self.vars))
            t = self.vars[name]
        else:
            name, t = self.fresh(), r.choice(VALUE_TYPES)
        value = self.call_expr(2) if self.procs and r.random() < 0.1 else self.expr(t, 3)
        if self.oops(0.01):
            name = r.choice(("rc", "OK", "free", "len", "servoON"))  # assigning a read-only name
        self.vars[name] = t
        return f"{name} = {value}"

    def print_stmt(self, depth: int) -> str:
        r = self.r
        n = r.choice((0, 1, 1, 2, 3))
        return "print" + (" " + ", ".join(self.expr(r.choice(VALUE_TYPES), 2) for _ in range(n)) if n else "")

    def wait_stmt(self, depth: int) -> str:
        r = self.r
        if self.big_wait_left and not self.in_loop and not self.in_proc:
            self.big_wait_left = 0
            return "wait " + r.choice(("3600", "3599.5", "100", "1000"))
        k = r.random()
        if self.oops(0.15):
            return "wait " + r.choice(('"1"', "[1]", "true"))
        if k < 0.9:
            return "wait " + r.choice(SMALL_WAITS)
        if k < 0.95:
            return "wait " + r.choice(("-1", "3600.001", "3601", "1e309", "1e309 - 1e309", "-0", "1e-320"))
        return f"wait min(0.1, abs({self.expr('num', 1)}))"

    def sync_stmt(self, depth: int) -> str:
        r = self.r
        timeout = r.choice(("", "", "", " 0", " 0.5", " 10", " -1", " 1e309", " 3601", " 3600", " 1e-320"))
        if self.oops(0.1):
            timeout = r.choice((' "x"', " [1]", " true"))
        return ("try " if r.random() < 0.5 else "") + "sync" + timeout

    def assert_stmt(self, depth: int) -> str:
        r = self.r
        cond = r.choice(("true", "rc == OK", "1 < 2", self.expr("bool", 2)))
        return f"assert {cond}" + (f", {self.expr('str', 1)}" if r.random() < 0.5 else "")

    def if_stmt(self, depth: int) -> str:
        r = self.r
        text = f"if {self.expr('bool', 2)} {self.block(depth)}"
        for _ in range(r.choice((0, 0, 1, 2))):
            text += ("\n" if r.random() < 0.3 else " ") + f"elif {self.expr('bool', 2)} {self.block(depth)}"
        if r.random() < 0.4:
            text += ("\n" if r.random() < 0.3 else " ") + f"else {self.block(depth)}"
        return text

    def loop_body(self, depth: int) -> str:
        self.in_loop += 1
        try:
            return self.block(depth)
        finally:
            self.in_loop -= 1

    def repeat_stmt(self, depth: int) -> str:
        r = self.r
        n = r.choice(("0", "1", "2", "3", "3", "-1", "1.5", "1e9", "len([1, 2])", "1e309"))
        if self.oops(0.1):
            n = r.choice(('"2"', "[1]", "true"))
        return f"repeat {n} {self.loop_body(depth)}"

    def for_stmt(self, depth: int) -> str:
        r = self.r
        name = self.fresh("i")
        self.vars[name] = "num"
        source = r.choice(("range(3)", "[1, 2]", "[]", "range(2, 0, -1)", self.joint_list(), "[pose(400, 0, 300, 180, 0, 0)]", "range(0)"))
        if self.oops(0.1):
            source = r.choice(('"ab"', "3", "true"))
        return f"for {name} in {source} {self.loop_body(depth)}"

    def while_stmt(self, depth: int) -> str:
        r = self.r
        k = r.random()
        if k < 0.6:
            name = self.fresh("n")
            self.vars[name] = "num"
            body = self.loop_body(depth)
            step = f"{name} = {name} + 1"
            body = "{ " + step + " }" if body in ("{}", "{ }") else body[:-1].rstrip() + ("\n    " if body.startswith("{\n") else "; ") + step + ("\n}" if body.startswith("{\n") else " }")
            return f"{name} = 0\nwhile {name} < {r.randint(0, 3)} {body}"
        if k < 0.85:
            body = self.loop_body(depth)
            body = "{ break }" if body in ("{}", "{ }") else body[:-1].rstrip() + ("\n    break\n}" if body.startswith("{\n") else "; break }")
            return f"while true {body}"
        return f"while {self.expr('bool', 1)} {self.loop_body(depth)}"  # the step budget ends it

    def loop_exit_stmt(self, depth: int) -> str:
        return self.r.choice(("break", "continue")) if self.in_loop or self.r.random() < 0.5 else "break"

    def return_stmt(self, depth: int) -> str:
        r = self.r
        return "return" + (" " + self.expr(r.choice(("num", "rid", "pose")), 1) if r.random() < 0.7 else "")

    def odd_stmt(self, depth: int) -> str:
        """Statements in places the checker refuses, or rarely used forms."""
        r = self.r
        return r.choice((
            f"include {r.choice(INCLUDE_TARGETS)}", "def inner() { }", "try x = 1", "else { }", "elif true { }",
            f"print {self.expr('num', 1)}, {self.expr('str', 1)},", "try sync 0", "}", "{", "x =", "-> a",
            f"{self.fresh()} = {self.call_expr(1)}", "print a < b < c", "getState -> s; print s",
            "pause; resume; stop", "servoOFF; try movePTPJointAbs [0, -45, 0, -135, 0, 90, 45]; servoON",
        ))


def grammar_input(rng: random.Random) -> tuple[str, bytes]:
    return "fuzz.mci", GrammarGen(rng).program().encode("utf-8")


# =============================================================================================
# mutation: the programs under programs/, token by token and byte by byte
# =============================================================================================


@dataclass
class Seed:
    name: str  # the file's name, kept so that `include "include_self.mci"` still finds itself
    data: bytes
    pieces: list[tuple[str, str, str]]  # (text before the token, the token's text, its kind)
    tail: str


def load_seeds(directory: Path = PROGRAMS_DIR) -> list[Seed]:
    seeds = []
    for path in sorted(directory.rglob("*.mci")):
        data = path.read_bytes()
        text = data.decode("utf-8-sig")
        tokens, _ = tokenize(Source(path.name, text))
        pieces, pos = [], 0
        for tok in tokens[:-1]:  # not EOF
            pieces.append((text[pos:tok.start], text[tok.start:tok.end], tok.kind))
            pos = tok.end
        seeds.append(Seed(path.name, data, pieces, text[pos:]))
    return seeds


# Tokens that any program may get: keywords, operators, commands, built-ins, edge numbers, strings.
GLOBAL_TOKENS = (
    *sorted(KEYWORDS), *OPERATORS, *COMMAND_NAMES, *BUILTIN_NAMES, *CONSTANT_NAMES, *INTERESTING_NUMBERS,
    *STRINGS, *BAD_STRINGS, "rc", "x", "home", "\n", ";", "'", "@", "\\", "$", "1.", "12abc", '"unterminated', "#",
)
BAD_UTF8 = (b"\xff", b"\xfe", b"\xc0\xaf", b"\xed\xa0\x80", b"\xf4\x90\x80\x80", b"\x80", b"\xe6\x97", b"\xc3",
            b"\x00", b"\xef\xbb\xbf", b"\r", b"\x0b", b"\x0c", b"\xe2\x80\xa8", b"\xc2\x85", b"\x1b[31m")


class Mutator:
    def __init__(self, seeds: list[Seed]):
        self.seeds = seeds
        self.pools = [[p[1] for p in s.pieces] or ["x"] for s in seeds]

    def mutate(self, rng: random.Random) -> tuple[str, bytes]:
        i = rng.randrange(len(self.seeds))
        seed = self.seeds[i]
        name = seed.name if not seed.name.startswith("_") else "m" + seed.name
        mode = rng.random()
        if mode < 0.3 and seed.pieces:
            data = self.gentle_mutations(rng, seed).encode("utf-8", "surrogatepass")
        elif mode < 0.65 or not seed.pieces:
            data = self.token_mutations(rng, seed, self.pools[i]).encode("utf-8", "surrogatepass")
        elif mode < 0.85:
            data = self.byte_mutations(rng, seed.data)
        else:
            data = self.byte_mutations(rng, self.token_mutations(rng, seed, self.pools[i]).encode("utf-8", "surrogatepass"))
        return name, data

    @staticmethod
    def how_many(rng: random.Random) -> int:
        n = 1
        while n < 8 and rng.random() < 0.35:
            n += 1
        return n

    def gentle_mutations(self, rng: random.Random, seed: Seed) -> str:
        """Changes that mostly keep a program valid, so that it runs: edge numbers in place of numbers,
        and whole lines deleted, duplicated or swapped."""
        pieces = list(seed.pieces)
        numbers = [i for i, p in enumerate(pieces) if p[2] == "NUMBER"]
        ops = self.how_many(rng)
        for _ in range(ops):
            if numbers and rng.random() < 0.5:
                i = rng.choice(numbers)
                gap, _, kind = pieces[i]
                pieces[i] = (gap, rng.choice(INTERESTING_NUMBERS), kind)
        text = "".join(g + t for g, t, _ in pieces) + seed.tail
        lines = text.split("\n")
        for _ in range(ops):
            if len(lines) < 2 or rng.random() < 0.5:
                continue
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            op = rng.random()
            if op < 0.35:
                del lines[i]
            elif op < 0.7:
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
        return "\n".join(lines)

    def token_mutations(self, rng: random.Random, seed: Seed, pool: list[str]) -> str:
        pieces = list(seed.pieces)
        for _ in range(self.how_many(rng)):
            if not pieces:
                pieces.append((" ", rng.choice(GLOBAL_TOKENS), "?"))
                continue
            op = rng.random()
            at = rng.randrange(len(pieces))
            if op < 0.2:  # delete 1..3 tokens (the white space before them stays)
                n = rng.choice((1, 1, 1, 2, 3))
                gaps = "".join(p[0] for p in pieces[at:at + n])
                del pieces[at:at + n]
                if at < len(pieces):
                    pieces[at] = (gaps + pieces[at][0], pieces[at][1], pieces[at][2])
            elif op < 0.45:  # insert a token of this program, of any program, or an edge value
                k = rng.random()
                tok = rng.choice(pool) if k < 0.5 else rng.choice(GLOBAL_TOKENS) if k < 0.9 else rng.choice(self.pools[rng.randrange(len(self.pools))])
                pieces.insert(at, (rng.choice((" ", " ", "", "\n")), tok, "?"))
            elif op < 0.6:  # swap two tokens (neighbours or anywhere)
                other = min(len(pieces) - 1, at + 1) if rng.random() < 0.5 else rng.randrange(len(pieces))
                a, b = pieces[at], pieces[other]
                pieces[at], pieces[other] = (a[0], b[1], b[2]), (b[0], a[1], a[2])
            elif op < 0.75:  # duplicate a run of 1..10 tokens, right after itself or somewhere else
                n = rng.randint(1, 10)
                run = pieces[at:at + n]
                where = at + len(run) if rng.random() < 0.6 else rng.randrange(len(pieces) + 1)
                pieces[where:where] = run
            else:  # replace a token by one of the same kind (numbers by edge numbers)
                gap, tok, kind = pieces[at]
                if kind == "NUMBER":
                    new = rng.choice(INTERESTING_NUMBERS)
                elif kind == "IDENT":
                    new = rng.choice((*COMMAND_NAMES, *BUILTIN_NAMES, *CONSTANT_NAMES, *[p for p in pool if p[:1].isalpha()]))
                elif kind == "STRING":
                    new = rng.choice(STRINGS + INCLUDE_TARGETS)
                elif kind in KEYWORDS:
                    new = rng.choice(sorted(KEYWORDS))
                else:
                    new = rng.choice(OPERATORS)
                pieces[at] = (gap, new, kind)
        return "".join(g + t for g, t, _ in pieces) + seed.tail

    def byte_mutations(self, rng: random.Random, data: bytes) -> bytes:
        b = bytearray(data)
        for _ in range(self.how_many(rng)):
            op = rng.random()
            at = rng.randrange(len(b) + 1)
            if op < 0.15 and b:  # flip a bit
                at = min(at, len(b) - 1)
                b[at] ^= 1 << rng.randrange(8)
            elif op < 0.3 and b:  # overwrite a byte
                b[min(at, len(b) - 1)] = rng.randrange(256)
            elif op < 0.5:  # insert bytes: a bad UTF-8 sequence, a structural character, or random
                k = rng.random()
                ins = rng.choice(BAD_UTF8) if k < 0.4 else rng.choice((b"{", b"}", b"(", b")", b"[", b"]", b'"', b"\n", b";", b",", b"#", b"\\", b"-", b".")) if k < 0.8 else bytes(rng.randrange(256) for _ in range(rng.randint(1, 4)))
                b[at:at] = ins
            elif op < 0.7 and b:  # delete a range
                n = rng.choice((1, 1, 2, 5, 20, 100))
                del b[at:at + n]
            elif op < 0.85 and b:  # duplicate a chunk
                n = rng.choice((1, 3, 10, 40, 200))
                start = rng.randrange(len(b))
                chunk = b[start:start + n]
                b[at:at] = chunk * rng.choice((1, 1, 2, 10))
            else:  # splice a chunk of another program
                other = self.seeds[rng.randrange(len(self.seeds))].data
                if other:
                    start = rng.randrange(len(other))
                    b[at:at] = other[start:start + rng.choice((10, 50, 200, 1000))]
        return bytes(b)


# =============================================================================================
# bytes: raw random input
# =============================================================================================

ALPHABET = "abcdefxyz_ 019.eE+-*/%<>=!(){}[],;\"\\#\n\t'"


def bytes_input(rng: random.Random, seeds: list[Seed] | None = None) -> tuple[str, bytes]:
    k = rng.random()
    if k < 0.25:  # uniform bytes
        data = bytes(rng.randrange(256) for _ in range(rng.choice((0, 1, 2, 8, 32, 100, 256))))
    elif k < 0.45:  # characters that mean something to the lexer
        data = "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 300))).encode()
    elif k < 0.55:  # a soup of tokens
        data = " ".join(rng.choice(GLOBAL_TOKENS) for _ in range(rng.randint(0, 60))).encode()
    elif k < 0.65:  # a valid statement with encoding trouble around it
        stmt = rng.choice(("print 1", "x = 1\nprint x", 'print "é"', "servoON\nprint rc", "def f() { return 1 }\nprint f()"))
        parts = [stmt.encode()]
        for _ in range(rng.randint(1, 3)):
            where = rng.randrange(len(parts) + 1)
            parts.insert(where, rng.choice(BAD_UTF8) * rng.choice((1, 1, 3)))
        data = b"".join(parts)
    elif k < 0.75:  # huge and odd numbers in every place a number goes
        digits = rng.choice((20, 309, 400, 1000, 5000))
        num = rng.choice((
            "9" * digits, "1" + "0" * digits, "0." + "0" * digits + "1", "1e" + "9" * rng.choice((3, 20, 400)),
            "1e-" + "9" * rng.choice((3, 20)), "." + "5" * digits, "1" * digits + ".5", "1e308 * 10", "-1e309",
            "1e309 - 1e309", "0.1e999999", "4294967296" * rng.choice((1, 2)),
        ))
        place = rng.choice((
            "print {n}", "x = {n}\nprint x", "wait {n}", "sync {n}", "repeat {n} {{ }}", "servoON\nsetSpeedJoint {n}",
            "print round(1.5, {n})", "print [1, 2][{n}]", "print pose(0, 0, 0, 0, 0, 0, flag={n})", "print range({n})",
            "print frame(0, 0, 0, {n}, 0, 0)", 'print "ab"[{n}]', "print sin({n})", "print {n} % 3", "print 5 % {n}",
            "servoON\nmoveGripper {n}", "servoON\nmovePTPJointAbs [{n}, 0, 0, 0, 0, 0, 0]", "print str({n})",
            "print round({n})", "print range(0, {n}, {n})", "for i in range({n}) {{ }}",
        ))
        data = place.format(n=num).encode()
    elif k < 0.9:  # deep nesting
        # Past 400 levels each level costs the parser's recovery ~0.1 ms: the deepest are rare.
        depth = rng.choices((10, 50, 100, 340, 399, 400, 401, 1000, 3000, 8000), (10, 10, 10, 10, 10, 10, 10, 4, 0.6, 0.15))[0]
        opener, closer = rng.choice((
            ("(", ")"), ("[", "]"), ("{", "}"), ("-", ""), ("not ", ""), ("1 + ", ""), ("if true { ", "} "),
            ("while false { ", "}"), ("f(", ")"), ("[[", "]]"), ("(1 + ", ")"), ("x.", ""), ("repeat 1 { ", "}"),
            ("def f() { ", "}"), ("pose(1, 2, 3, 0, 0, 0) with x = ", ""), ("try ", ""),
        ))
        prefix = rng.choice(("x = ", "print ", "", "wait ", "assert ", "movePTPJointAbs "))
        closed = rng.random() < 0.6
        body = rng.choice(("1", "true", "x", "", "[1]"))
        text = prefix + opener * depth + body + (closer * depth if closed else closer * rng.randrange(depth + 1))
        if rng.random() < 0.2:
            text = "def g(x) {\n    return " + text.replace("\n", " ") + "\n}\nprint g(1)"
        data = text.encode()
    elif k < 0.95:  # long lines and many statements
        n = rng.choice((100, 1000, 5000))
        unit = rng.choice(("x = 1; ", "print 1; ", "1, ", "# c\n", "\n", ";", "x = x + 1\n", "[1], ", '"a" + '))
        data = (rng.choice(("", "x = 0\n", "print ", "x = [")) + unit * n).encode()
    else:  # a real program cut at a random place, with noise
        if seeds:
            s = seeds[rng.randrange(len(seeds))].data
            cut = rng.randrange(len(s) + 1)
            data = s[:cut] + bytes(rng.randrange(256) for _ in range(rng.randint(0, 8)))
        else:
            data = b""
    return "fuzz.mci", data


# =============================================================================================
# The harness
# =============================================================================================

LOCATED = re.compile(r"^.+?:\d+(?::\d+)?: error: ", re.M)
TRACEBACK = re.compile(r"^Traceback \(most recent call last\):", re.M)
INTERNAL = re.compile(r"^internal error: ", re.M)
INTERPRETER_FILE = os.path.join("mciscript", "interpreter.py")


class FuzzTimeout(BaseException):
    """Raised by the timer's handler: the input stopped progressing, or ran too long
    (not an Exception, so mci passes it on)."""

    def __init__(self, where: str, kind: str, why: str):
        super().__init__(where)
        self.where = where
        self.kind = kind  # "hang", "too slow" or "blocked"
        self.why = why


class _ProgressWatch:
    """Decides, at each tick of a CPU-time timer, whether a command is stuck.

    A tick comes every `timeout` seconds of this process's CPU time. The command is
    stuck ("hang") when the program made no progress since the previous tick: the
    interpreter counted no step and the simulated clock did not move (or there is no
    interpreter yet: the checker, the parser, the set-up). A command that does make
    progress is slow, not stuck, and goes on, but only up to `slow_limit` seconds of CPU
    time ("too slow"): the step budget and the time limit bound every program, so a run
    that needs more is a defect. CPU time, steps and simulated time do not depend on what
    else the machine is doing, so neither does the verdict.
    """

    def __init__(self, progress, slow_limit: float):
        self.progress = progress
        self.slow_limit = slow_limit
        self.last = None
        self.slow = False

    def tick(self, cpu_seconds: float) -> tuple[str, str] | None:
        now = self.progress()
        moved, self.last = now is not None and now != self.last, now
        if not moved:
            return "hang", "no step and no simulated time passed in a tick of the CPU-time timer"
        if cpu_seconds >= self.slow_limit:
            return "too slow", f"still running after {self.slow_limit:g} s of CPU time (--slow-limit)"
        self.slow = True
        return None


class _Sink(io.TextIOBase):
    """stdout of the program: counted and thrown away (a program may print a lot)."""

    def __init__(self):
        self.chars = 0

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        self.chars += len(s)
        return len(s)


@dataclass
class Result:
    command: str
    code: int | None
    stderr: str
    seconds: float
    exception: BaseException | None = None
    slow: bool = False  # ran past a tick of the timer, making progress, and was let go on
    warnings: tuple[str, ...] = ()  # Python warnings raised during the run (a user would see them on stderr)
    cpu_seconds: float = 0.0


@dataclass
class Outcome:
    key: str | None  # the failure's group, None when the input passed
    detail: str = ""
    results: list[Result] = field(default_factory=list)
    slow: bool = False  # ran past --timeout seconds of CPU time, making progress (not a failure)
    seconds: float = 0.0


def _innermost_frame(tb) -> str:
    """module.function of the innermost frame inside mciscript (or 'outside mciscript')."""
    where = "outside mciscript"
    while tb is not None:
        code = tb.tb_frame.f_code
        if code.co_filename.startswith(PACKAGE_DIRS):
            rel = os.path.relpath(code.co_filename, ROOT)
            where = f"{rel[:-3].replace(os.sep, '.')}.{code.co_name}"
        tb = tb.tb_next
    return where


def _frame_where(frame) -> str:
    """module.function of the innermost mciscript frame of a live stack."""
    f = frame
    while f is not None:
        code = f.f_code
        if code.co_filename.startswith(PACKAGE_DIRS):
            rel = os.path.relpath(code.co_filename, ROOT)
            return f"{rel[:-3].replace(os.sep, '.')}.{code.co_name}:{f.f_lineno}"
        f = f.f_back
    return "outside mciscript"


def _hang_where(frame) -> str:
    """Where a run was stuck, coarse enough to group by: the innermost statement of the interpreter
    (its closure: call, wait, sync, while_, ...), else the innermost function of the command line
    (the drain at the end of a run, the stop after an abort), else the innermost mciscript function."""
    chain = []
    f = frame
    while f is not None:
        chain.append(f.f_code)
        f = f.f_back
    for suffix in (INTERPRETER_FILE, os.path.join("mciscript", "cli.py")):
        for code in chain:  # innermost first
            if code.co_filename.endswith(suffix):
                return f"{suffix[:-3].replace(os.sep, '.')}.{code.co_name}"
    return _frame_where(frame).rsplit(":", 1)[0]


def _vm_bytes() -> int:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


@contextlib.contextmanager
def memory_limit(megabytes: int | None):
    """An address-space limit of `megabytes` above what the process uses now (restored after)."""
    if not megabytes:
        yield
        return
    old = resource.getrlimit(resource.RLIMIT_AS)
    limit = _vm_bytes() + megabytes * 1024 * 1024
    if old[1] != resource.RLIM_INFINITY:
        limit = min(limit, old[1])
    resource.setrlimit(resource.RLIMIT_AS, (limit, old[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, old)


DEFAULT_TIME_LIMIT = 300.0  # simulated seconds of a run: a few seconds of wall time on the kinematic backend
DEFAULT_TIMEOUT = 5.0  # CPU seconds without a step or simulated time passing: a hang
DEFAULT_SLOW_LIMIT = 60.0  # CPU seconds of a command that keeps progressing: too slow
DEFAULT_WALL_LIMIT = 1800.0  # wall seconds: a run blocked without using the CPU (a safety net, not a measure)


class Harness:
    """Runs one input through `mci check` and `mci run --backend kinematic` in this process."""

    def __init__(self, workdir: str, step_budget: int = 1000, timeout: float = DEFAULT_TIMEOUT,
                 slow_limit: float = DEFAULT_SLOW_LIMIT, cache: bool = True, time_limit: float | None = DEFAULT_TIME_LIMIT,
                 wall_limit: float = DEFAULT_WALL_LIMIT):
        self.workdir = workdir
        self.step_budget = step_budget
        self.time_limit = time_limit
        self.timeout = timeout  # CPU seconds between two looks at the program's progress
        self.slow_limit = slow_limit  # CPU seconds a command may take while it progresses
        self.wall_limit = wall_limit  # wall seconds: only a safety net for a run blocked off the CPU (0: none)
        self.exception: BaseException | None = None
        self.interpreter = None  # the interpreter of the command running now, for its progress
        for name, text in HELPER_FILES.items():
            path = os.path.join(workdir, name)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w", encoding="utf-8") as f:
                f.write(text)
        for helper in PROGRAMS_DIR.rglob("_*.mci"):  # the includes of the programs under programs/
            shutil.copy(helper, os.path.join(workdir, helper.name))
        self._patches = []
        self._patch(cli, "_COMMANDS", {name: self._recording(fn) for name, fn in cli._COMMANDS.items()})
        self._patch(Interpreter, "__init__", self._watched(Interpreter.__init__))
        if cache:
            import mciscript.profile as profile_module

            self._patch(cli, "build_parser", functools.lru_cache(maxsize=None)(cli.build_parser))
            self._patch(profile_module, "load_profile", functools.lru_cache(maxsize=8)(profile_module.load_profile))

    def _patch(self, obj, name, value):
        self._patches.append((obj, name, getattr(obj, name)))
        setattr(obj, name, value)

    def close(self) -> None:
        for obj, name, value in reversed(self._patches):
            setattr(obj, name, value)
        self._patches.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _watched(self, init):
        """Interpreter.__init__, keeping the new interpreter for the progress watch."""

        @functools.wraps(init)
        def __init__(interpreter, *args, **kwargs):
            init(interpreter, *args, **kwargs)
            self.interpreter = interpreter

        return __init__

    def _recording(self, fn):
        """A command of `mci` that keeps the exception it raised (main() turns it into exit 70)."""

        def command(options, stdout, stderr):
            try:
                return fn(options, stdout, stderr)
            except BaseException as e:
                self.exception = e
                raise

        return command

    # ---- one input ---------------------------------------------------------------------------

    def run(self, name: str, data: bytes) -> Outcome:
        path = os.path.join(self.workdir, name)
        with open(path, "wb") as f:
            f.write(data)
        started = time.perf_counter()
        results = [
            self._main(["check", path]),
            self._main(["run", "--backend", "kinematic", "--step-budget", str(self.step_budget), *self._time_limit(), path]),
        ]
        outcome = self.judge(results)
        outcome.seconds = time.perf_counter() - started
        return outcome

    def _time_limit(self) -> list[str]:
        return [] if self.time_limit is None else ["--time-limit", str(self.time_limit)]

    def _main(self, argv: list[str]) -> Result:
        self.exception = None
        self.interpreter = None
        started, cpu_started = time.perf_counter(), time.process_time()
        watch = _ProgressWatch(self._progress, self.slow_limit)

        def on_timer(signum, frame):
            if signum == signal.SIGALRM:  # the wall-clock safety net: stuck without using the CPU
                signal.setitimer(signal.ITIMER_REAL, self.wall_limit)  # again, should the clean-up itself hang
                raise FuzzTimeout(f"{_hang_where(frame)} (innermost: {_frame_where(frame)})", "blocked",
                                  f"no end after {self.wall_limit:.0f} s of wall time, {time.process_time() - cpu_started:.1f} s of CPU time")
            verdict = watch.tick(time.process_time() - cpu_started)
            if verdict is not None:
                raise FuzzTimeout(f"{_hang_where(frame)} (innermost: {_frame_where(frame)})", *verdict)

        # mci defers Ctrl-C and SIGTERM while it stops the arm; a timer verdict can land in the middle
        # of that, so the process's handlers are put back after every command, whatever happened.
        previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(sig) is not None}
        previous.update({sig: signal.signal(sig, on_timer) for sig in (signal.SIGPROF, signal.SIGALRM)})
        stdout, stderr = _Sink(), io.StringIO()
        code, exception, caught = None, None, []
        signal.setitimer(signal.ITIMER_PROF, self.timeout, self.timeout)
        if self.wall_limit:
            signal.setitimer(signal.ITIMER_REAL, self.wall_limit)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                code = cli.main(argv, stdout, stderr)
        except BaseException as e:  # FuzzTimeout, or anything main() let out
            exception = e
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.setitimer(signal.ITIMER_REAL, 0)
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        shown = tuple(f"{w.category.__name__}: {w.message} ({os.path.basename(w.filename)}:{w.lineno})" for w in caught)
        if exception is None and code == cli.EXIT_INTERNAL:
            exception = self.exception
        if isinstance(exception, KeyboardInterrupt):
            raise exception
        if code == EXIT_INTERRUPTED:  # no program makes mci exit 130: the user pressed Ctrl-C, mci caught it
            raise KeyboardInterrupt
        return Result(argv[0], code, stderr.getvalue(), time.perf_counter() - started, exception, watch.slow, shown,
                      time.process_time() - cpu_started)

    def _progress(self) -> tuple[int, float] | None:
        """The program's own progress: the interpreter's steps and the controller's simulated time."""
        interpreter = self.interpreter
        if interpreter is None:
            return None
        try:
            return interpreter.steps, interpreter.controller.now
        except Exception:  # a half-built interpreter
            return None

    def judge(self, results: list[Result]) -> Outcome:
        outcome = Outcome(None, results=results, slow=any(r.slow for r in results))
        for r in results:
            e = r.exception
            if isinstance(e, FuzzTimeout):
                outcome.key = f"{e.kind} in {r.command}: {e.where.split(' ')[0]}"
                outcome.detail = (f"mci {r.command} ran for {r.cpu_seconds:.1f} s of CPU time ({r.seconds:.1f} s of wall time): "
                                  f"{e.why}; stopped in {e.where}")
                return outcome
            if e is not None and (r.code is None or r.code == cli.EXIT_INTERNAL):
                outcome.key = f"{type(e).__name__} in {_innermost_frame(e.__traceback__)}"
                outcome.detail = f"mci {r.command} exit {r.code}: {type(e).__name__}: {str(e)[:300]}\n" + _format_tb(e)
                return outcome
            if r.code == cli.EXIT_INTERNAL or INTERNAL.search(r.stderr):
                outcome.key = f"internal error in {r.command}"
                outcome.detail = r.stderr[-2000:]
                return outcome
            if r.warnings:
                outcome.key = f"warning from {r.command}: {r.warnings[0]}"
                outcome.detail = "\n".join(r.warnings)
                return outcome
            if TRACEBACK.search(r.stderr):
                outcome.key = f"traceback on stderr of {r.command}"
                outcome.detail = r.stderr[-2000:]
                return outcome
            allowed = (0, 3) if r.command == "check" else (0, 1, 3)
            if r.code not in allowed:
                outcome.key = f"exit {r.code} from {r.command}"
                outcome.detail = r.stderr[-2000:]
                return outcome
            if r.code != 0 and not LOCATED.search(r.stderr):
                first = r.stderr.strip().splitlines()[0] if r.stderr.strip() else "(empty stderr)"
                outcome.key = f"unlocated error from {r.command}: {re.sub(r'[0-9]+', 'N', first)[:80]}"
                outcome.detail = r.stderr[-2000:]
                return outcome
        check, run = results
        if check.code is not None and run.code is not None and (check.code == 3) != (run.code == 3):
            outcome.key = f"check exit {check.code} but run exit {run.code}"
            outcome.detail = f"check:\n{check.stderr[-1000:]}\nrun:\n{run.stderr[-1000:]}"
        return outcome


def _format_tb(e: BaseException) -> str:
    import traceback

    return "".join(traceback.format_exception(type(e), e, e.__traceback__)[-12:])


# =============================================================================================
# Campaigns
# =============================================================================================


class Inputs:
    """Input number i of a kind, for a seed: the same bytes on every machine and every run."""

    def __init__(self, seed: int):
        self.seed = seed
        self.seeds = load_seeds()
        self.mutator = Mutator(self.seeds)

    def make(self, kind: str, index: int) -> tuple[str, bytes]:
        rng = random.Random(f"{self.seed}:{kind}:{index}")
        if kind == "grammar":
            return grammar_input(rng)
        if kind == "mutation":
            return self.mutator.mutate(rng)
        if kind == "bytes":
            return bytes_input(rng, self.seeds)
        raise ValueError(kind)


@dataclass
class Failure:
    key: str
    count: int = 0
    first: str = ""  # the path of the first input written
    shortest: tuple[int, str] = (1 << 62, "")  # (length, where it came from: kind:index)
    detail: str = ""


@dataclass
class Summary:
    seed: int
    tried: dict[str, int] = field(default_factory=lambda: {k: 0 for k in KINDS})
    seconds: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k in KINDS})
    exits: dict[str, dict[str, int]] = field(default_factory=lambda: {"check": {}, "run": {}})
    slow: list[str] = field(default_factory=list)
    failures: dict[str, Failure] = field(default_factory=dict)
    wall: float = 0.0
    source: str = ""

    @property
    def total(self) -> int:
        return sum(self.tried.values())

    @property
    def failing_inputs(self) -> int:
        return sum(f.count for f in self.failures.values())

    def by_category(self) -> dict[str, int]:
        """Failing inputs per category: internal error, hang, flaky hang, wrong exit or message."""
        counts: dict[str, int] = {}
        for f in self.failures.values():
            counts[category(f.key)] = counts.get(category(f.key), 0) + f.count
        return counts

    def as_json(self) -> dict:
        return {
            "seed": self.seed, "source": self.source, "tried": self.tried, "total": self.total, "seconds": self.seconds, "wall": self.wall,
            "inputs_per_second": self.total / self.wall if self.wall else 0.0, "exits": self.exits,
            "slow": self.slow, "failing_inputs": self.failing_inputs, "by_category": self.by_category(),
            "failures": {k: {"count": f.count, "first": f.first, "shortest": list(f.shortest), "detail": f.detail}
                         for k, f in self.failures.items()},
        }


CATEGORIES = ("internal error", "hang", "too slow", "flaky hang", "wrong exit or message")
TIMER_VERDICTS = ("hang", "blocked", "too slow")  # the keys the timers give (see _ProgressWatch)


def category(key: str) -> str:
    """What kind of failure a key is: an exception or exit 70, a hang (stuck on or off the CPU),
    too slow (progressing past --slow-limit), a timer verdict that did not come back when the
    input ran again, or a wrong exit code or message."""
    if key.startswith(("hang", "blocked")):
        return "hang"
    if key.startswith("too slow"):
        return "too slow"
    if key.startswith("flaky "):
        return "flaky hang"
    if key.startswith(("exit ", "unlocated error", "check exit")):
        return "wrong exit or message"
    return "internal error"  # an exception (grouped by type and function), exit 70 or a traceback


def _slug(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key)[:90].strip("_")


def fuzz(n: int, seed: int, kinds=KINDS, out: str | None = None, harness: Harness | None = None,
         start: int = 0, keep: int = 20, progress: float = 0.0, memory_mb: int | None = 2048,
         step_budget: int = 1000, timeout: float = DEFAULT_TIMEOUT, slow_limit: float = DEFAULT_SLOW_LIMIT,
         cache: bool = True, log=sys.stderr, source: str = "", max_seconds: float | None = None,
         time_limit: float | None = DEFAULT_TIME_LIMIT, wall_limit: float = DEFAULT_WALL_LIMIT) -> Summary:
    """Run n inputs (taking the kinds in turn) from index `start`; failing inputs go to `out`."""
    inputs = Inputs(seed)
    summary = Summary(seed, source=source)
    own_work = None
    if harness is None:
        own_work = tempfile.mkdtemp(prefix="mci-fuzz-")
        harness = Harness(own_work, step_budget=step_budget, timeout=timeout, slow_limit=slow_limit, cache=cache,
                          time_limit=time_limit, wall_limit=wall_limit)
    if out:
        os.makedirs(out, exist_ok=True)
    started = last_report = time.perf_counter()
    try:
        with memory_limit(memory_mb):
            for i in range(n):
                if max_seconds is not None and time.perf_counter() - started > max_seconds:
                    print(f"stopped after {max_seconds:.0f} s (--max-seconds), {i} of {n} inputs", file=log, flush=True)
                    break
                kind = kinds[i % len(kinds)]
                index = start + i // len(kinds)
                name, data = inputs.make(kind, index)
                try:
                    outcome = harness.run(name, data)
                except KeyboardInterrupt:
                    print(f"stopped by Ctrl-C after {i} of {n} inputs", file=log, flush=True)
                    break
                if outcome.key is not None and outcome.key.startswith(TIMER_VERDICTS):
                    again = harness.run(name, data)  # CPU time and progress are deterministic: this should agree
                    if again.key is None:
                        outcome.key = "flaky " + outcome.key + " (passed when run again)"
                summary.tried[kind] += 1
                summary.seconds[kind] += outcome.seconds
                for r in outcome.results:
                    bucket = summary.exits[r.command]
                    label = str(r.code) if r.code is not None else type(r.exception).__name__
                    bucket[label] = bucket.get(label, 0) + 1
                if outcome.slow:
                    summary.slow.append(f"{kind}:{index}")
                    if out:
                        _write(out, "slow", f"{kind}-{index}", name, data, outcome, seed, kind, index)
                if outcome.key is not None:
                    failure = summary.failures.setdefault(outcome.key, Failure(outcome.key, detail=outcome.detail))
                    failure.count += 1
                    if len(data) < failure.shortest[0]:
                        failure.shortest = (len(data), f"{kind}:{index}")
                    if out and failure.count <= keep:
                        path = _write(out, _slug(outcome.key), f"{kind}-{index}", name, data, outcome, seed, kind, index)
                        failure.first = failure.first or path
                    if failure.count <= 3:
                        print(f"FAIL {kind}:{index} {outcome.key}" + (" (further ones are counted, not shown)" if failure.count == 3 else ""),
                              file=log, flush=True)
                now = time.perf_counter()
                if progress and now - last_report >= progress:
                    last_report = now
                    done = i + 1
                    print(f"[{now - started:7.0f} s] {done} inputs, {done / (now - started):.0f}/s, "
                          f"{len(summary.failures)} distinct failures, {len(summary.slow)} slow", file=log, flush=True)
                    if out:
                        summary.wall = now - started
                        _write_summary(out, summary)
    finally:
        summary.wall = time.perf_counter() - started
        if own_work is not None:
            harness.close()
            shutil.rmtree(own_work, ignore_errors=True)
        if out:
            _write_summary(out, summary)
    return summary


def fuzz_in_processes(jobs: int, n: int, seed: int, kinds=KINDS, out: str | None = None, start: int = 0,
                      source: str = "", **options) -> Summary:
    """The inputs of fuzz(n, seed, kinds, start=start), shared by `jobs` processes, in one summary.

    Each process takes a slice of consecutive indices of every kind (a multiple of
    len(kinds) inputs), so the inputs tried are the same as in a single process; each
    writes its failing inputs and its summary.json under OUT/job-J, the merged summary
    goes to OUT/summary.json."""
    share = -(-n // (jobs * len(kinds))) * len(kinds)
    slices = [(j, min(share, n - j * share), start + j * share // len(kinds)) for j in range(jobs) if n > j * share]
    started = time.perf_counter()
    context = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(len(slices), mp_context=context) as pool:
        futures = [pool.submit(_fuzz_job, f"job {j}: ", count, seed, kinds, out=out and os.path.join(out, f"job-{j}"),
                               start=first, source=source, **options)
                   for j, count, first in slices]
        parts = [_result_after_ctrl_c(f) for f in futures]
    summary = merge_summaries(parts, seed, source)
    summary.wall = time.perf_counter() - started
    if out:
        _write_summary(out, summary)
    return summary


def _result_after_ctrl_c(future):
    """A job's summary; Ctrl-C reaches the jobs too, and they stop and report: wait for that."""
    while True:
        try:
            return future.result()
        except KeyboardInterrupt:
            continue


def _fuzz_job(label: str, *args, **kwargs) -> Summary:
    """One process's share of a campaign, its log lines labelled."""
    return fuzz(*args, log=_Labelled(sys.stderr, label), **kwargs)


def merge_summaries(parts: list[Summary], seed: int, source: str) -> Summary:
    """One summary of campaigns over separate inputs (wall time: the caller's)."""
    merged = Summary(seed, source=source)
    for part in parts:
        for k in KINDS:
            merged.tried[k] += part.tried[k]
            merged.seconds[k] += part.seconds[k]
        for command, bucket in part.exits.items():
            for label, count in bucket.items():
                merged.exits[command][label] = merged.exits[command].get(label, 0) + count
        merged.slow.extend(part.slow)
        for key, f in part.failures.items():
            into = merged.failures.setdefault(key, Failure(key, first=f.first, detail=f.detail))
            into.count += f.count
            into.shortest = min(into.shortest, f.shortest)
            into.first = into.first or f.first
    return merged


class _Labelled(io.TextIOBase):
    """A log that starts each line with a label (which process of a campaign wrote it)."""

    def __init__(self, log, label: str):
        self.log, self.label, self.at_line_start = log, label, True

    def writable(self) -> bool:
        return True

    def write(self, s: str) -> int:
        for piece in s.splitlines(keepends=True):
            self.log.write((self.label if self.at_line_start else "") + piece)
            self.at_line_start = piece.endswith("\n")
        return len(s)

    def flush(self) -> None:
        self.log.flush()


def _write_summary(out: str, summary: Summary) -> None:
    path = os.path.join(out, "summary.json")
    with open(path + ".tmp", "w") as f:
        json.dump(summary.as_json(), f, indent=1)
    os.replace(path + ".tmp", path)


def source_state() -> str:
    """The commit and the changed files of the tree under test (others may be editing it)."""
    import subprocess

    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "mciscript", "backends"], capture_output=True, text=True, timeout=10).stdout.split("\n")
        changed = [line[3:] for line in dirty if line.strip()]
        return head + (f" with changes to {', '.join(changed)}" if changed else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _write(out: str, group: str, stem: str, name: str, data: bytes, outcome: Outcome, seed: int, kind: str, index: int) -> str:
    folder = os.path.join(out, group)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, stem + ".mci")
    with open(path, "wb") as f:
        f.write(data)
    meta = {
        "key": outcome.key, "slow": outcome.slow, "seed": seed, "kind": kind, "index": index, "file_name": name,
        "replay": f"python bench/fuzz.py --seed {seed} --replay {kind}:{index}", "detail": outcome.detail,
        "results": [{"command": r.command, "exit": r.code, "seconds": round(r.seconds, 3), "stderr": r.stderr[-3000:]}
                    for r in outcome.results],
    }
    with open(path[:-4] + ".json", "w") as f:
        json.dump(meta, f, indent=1)
    return path


def print_summary(summary: Summary, out: str | None, file=sys.stdout) -> None:
    p = functools.partial(print, file=file)
    wall = summary.wall or 1e-9
    p(f"inputs tried: {summary.total} ({', '.join(f'{k} {v}' for k, v in summary.tried.items() if v)})")
    p(f"wall time: {summary.wall:.1f} s; inputs per second: {summary.total / wall:.1f}")
    for k in KINDS:
        if summary.tried[k]:
            p(f"  {k:9s} {summary.tried[k] / max(summary.seconds[k], 1e-9):8.1f} inputs/s of its own time")
    for command, bucket in summary.exits.items():
        p(f"mci {command} exits: " + ", ".join(f"{k}: {v}" for k, v in sorted(bucket.items())))
    p(f"slow inputs (past --timeout of CPU time, still progressing, completed): {len(summary.slow)}"
      + (f" ({', '.join(summary.slow[:5])}{', ...' if len(summary.slow) > 5 else ''})" if summary.slow else ""))
    p(f"distinct failures: {len(summary.failures)}; failing inputs: {summary.failing_inputs}")
    categories = summary.by_category()
    p("  " + ", ".join(f"{name}: {categories.get(name, 0)}" for name in CATEGORIES))
    for f in sorted(summary.failures.values(), key=lambda f: -f.count):
        p(f"  [{f.count}] {f.key}")
        p(f"      shortest: {f.shortest[1]} ({f.shortest[0]} bytes)" + (f"; first written: {f.first}" if f.first else ""))
    if out:
        p(f"failing inputs and summary.json in {out}")


# =============================================================================================
# Minimising a failing input
# =============================================================================================


def minimize(harness: Harness, name: str, data: bytes, key: str | None = None, budget: float = 120.0) -> bytes:
    """Delta debugging over lines, then tokens of characters: the shortest input with the same failure key
    (within `budget` seconds of CPU time)."""
    if key is None:
        key = harness.run(name, data).key
        if key is None:
            raise SystemExit("the input does not fail")
    deadline = time.process_time() + budget

    def fails(candidate: bytes) -> bool:
        return harness.run(name, candidate).key == key

    for split in (lambda d: d.splitlines(keepends=True), lambda d: re.findall(rb"\s+|\w+|.", d, re.S), lambda d: [bytes([c]) for c in d]):
        parts = split(data)
        chunk = max(1, len(parts) // 2)
        while chunk >= 1 and time.process_time() < deadline:
            i, changed = 0, False
            while i < len(parts) and time.process_time() < deadline:
                candidate = b"".join(parts[:i] + parts[i + chunk:])
                if fails(candidate):
                    parts = parts[:i] + parts[i + chunk:]
                    changed = True
                else:
                    i += chunk
            if not changed:
                chunk //= 2
        data = b"".join(parts)
    return data


# =============================================================================================
# The command line
# =============================================================================================


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Fuzz mciscript's `mci check` and `mci run --backend kinematic`.")
    ap.add_argument("--inputs", type=int, default=1000, help="how many inputs in all (kinds taken in turn)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kind", choices=(*KINDS, "all"), default="all")
    ap.add_argument("--jobs", type=int, default=1, help="processes sharing the inputs (one summary; the same inputs as one process)")
    ap.add_argument("--start", type=int, default=0, help="the first input index of each kind")
    ap.add_argument("--out", help="where failing inputs go (default /tmp/fuzz/out-SEED)")
    ap.add_argument("--keep", type=int, default=20, help="failing inputs written per distinct failure")
    ap.add_argument("--step-budget", type=int, default=1000)
    ap.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, help="simulated seconds per run (0: none)")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT,
                    help="CPU seconds in which a run must make progress (a step, or simulated time passing), else it is a hang")
    ap.add_argument("--slow-limit", type=float, default=DEFAULT_SLOW_LIMIT,
                    help="CPU seconds a command may take while it makes progress, else it is too slow")
    ap.add_argument("--wall-limit", type=float, default=DEFAULT_WALL_LIMIT,
                    help="wall seconds after which a command is a hang even off the CPU (a safety net; 0: none)")
    ap.add_argument("--memory-mb", type=int, default=2048, help="address space allowed above the start (0: no limit)")
    ap.add_argument("--max-seconds", type=float, help="stop (and report) after this much wall time")
    ap.add_argument("--progress", type=float, default=30.0, help="seconds between progress lines on stderr (0: none)")
    ap.add_argument("--no-cache", action="store_true", help="build mci's argument parser and the profile for every run")
    ap.add_argument("--replay", metavar="KIND:INDEX", help="run one input again and show what happened")
    ap.add_argument("--save", metavar="FILE", help="with --replay: write the input to FILE")
    ap.add_argument("--minimize", metavar="FILE", help="shrink a failing input; writes FILE.min")
    ap.add_argument("--name", default=None, help="with --minimize: the file name the input is run as")
    args = ap.parse_args(argv)

    if args.replay or args.minimize:
        work = tempfile.mkdtemp(prefix="mci-fuzz-")
        try:
            with Harness(work, args.step_budget, args.timeout, args.slow_limit, cache=not args.no_cache,
                         time_limit=args.time_limit or None, wall_limit=args.wall_limit) as harness, memory_limit(args.memory_mb):
                if args.replay:
                    kind, index = args.replay.split(":")
                    name, data = Inputs(args.seed).make(kind, int(index))
                    if args.save:
                        Path(args.save).write_bytes(data)
                    print(f"--- input {args.replay} as {name} ({len(data)} bytes)")
                    print(data.decode("utf-8", "backslashreplace")[:4000])
                else:
                    data = Path(args.minimize).read_bytes()
                    name = args.name or "fuzz.mci"
                    small = minimize(harness, name, data)
                    Path(args.minimize + ".min").write_bytes(small)
                    print(f"--- minimized to {len(small)} bytes: {args.minimize}.min")
                    print(small.decode("utf-8", "backslashreplace"))
                    data = small
                outcome = harness.run(name, data)
                for r in outcome.results:
                    print(f"--- mci {r.command}: exit {r.code} in {r.seconds:.3f} s ({r.cpu_seconds:.3f} s of CPU time)")
                    print(r.stderr[:3000], end="")
                print(f"--- {'FAIL ' + outcome.key if outcome.key else 'ok'}{' (slow)' if outcome.slow else ''}")
                if outcome.detail:
                    print(outcome.detail)
                return 1 if outcome.key else 0
        finally:
            shutil.rmtree(work, ignore_errors=True)

    kinds = KINDS if args.kind == "all" else (args.kind,)
    out = args.out or f"/tmp/fuzz/out-{args.seed}"
    source = source_state()
    print(f"fuzzing mciscript {source}: {args.inputs} inputs, seed {args.seed}, kinds {', '.join(kinds)}", flush=True)
    options = dict(keep=args.keep, progress=args.progress, memory_mb=args.memory_mb or None, step_budget=args.step_budget,
                   timeout=args.timeout, slow_limit=args.slow_limit, cache=not args.no_cache, max_seconds=args.max_seconds,
                   time_limit=args.time_limit or None, wall_limit=args.wall_limit)
    if args.jobs > 1:
        summary = fuzz_in_processes(args.jobs, args.inputs, args.seed, kinds, out=out, start=args.start, source=source, **options)
    else:
        summary = fuzz(args.inputs, args.seed, kinds, out=out, start=args.start, source=source, **options)
    print_summary(summary, out)
    return 1 if summary.failures else 0


if __name__ == "__main__":
    sys.exit(main())
