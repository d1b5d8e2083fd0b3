"""Every command's bad inputs (issue 7, item 2), generated from the command table.

For every command of `mciscript.commands.COMMANDS` and every one of its `in`
parameters, the cases that its MCI type calls for are generated here: a wrong
type (each other kind of value), lists too short, too long, empty and nested,
NaN, +inf and -inf (made by arithmetic in the program), values just outside,
far outside and extremely far outside the accepted range, zero and negative
where only positive makes sense, non-proper rotations. A new command, or a
new parameter, is covered by the generic cases of its type without touching
this file; the tables below (RANGES, MINIMA, UPPER_BOUNDS, PARAM_WORDS) add
the command-specific ranges and the controller's words for the parameter.

Each case runs in two forms:

- `inline`: the bad value written in the call. When the checker can see it
  (a literal of the wrong kind, or a list with an element of the wrong kind)
  the program must be refused statically, exit code 3, with an error on the
  call's line that names the command and the parameter.
- `var` (always) and `inline` (when the checker cannot see it): the value
  reaches the command at run time; `try CMD ...` must give VALUE_ERR with a
  comment that names the parameter (its IDL name, or the controller's words
  for it: "speed ratio", "J3", "soft limit of x", ...), prints numbers as the
  language does (no 300-digit numbers), and leaves the controller as it was:
  every getter's result, the joints, the state bits and the queue (`sync 0`
  returns OK) are the same as before the call, and so are the controller's
  settings, setpoint and queue seen from inside.

The run-time cases of one command run as one program (one line of output per
case), in-process, and once more through `mci run --backend kinematic`, whose
output must be the same.
"""

from __future__ import annotations

import io
import os
import re
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache

import pytest

from mciscript.checker import PARAM_KINDS, analyse
from mciscript.cli import main
from mciscript.commands import COMMANDS, MCI_TYPES, Command, Param
from mciscript.controller import Controller
from mciscript.controller.clock import SimulatedClock
from mciscript.interpreter import Interpreter
from mciscript.mcitypes import OK, VALUE_ERR
from mciscript.profile import load_profile
from mciscript.source import Source

ROBOT = "panda"
PROFILE = load_profile(ROBOT)
N = PROFILE.axis_count
K = 2  # the joint whose element is broken in the per-joint cases (J3)
JK = f"J{K + 1}"

# --- values written in the program -------------------------------------------------------

INF = "(1e308 * 10)"
NINF = "(-1e308 * 10)"
NAN = "(1e308 * 10 - 1e308 * 10)"


def lit(x: float) -> str:
    """A number as program text."""
    if float(x).is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x)).replace("e+", "e")


def list_text(items) -> str:
    return "[" + ", ".join(items) + "]"


def numbers(values) -> list[str]:
    return [lit(v) for v in values]


def limit_text(lower: str, upper: str) -> str:
    return f"limit({lower}, {upper})"


def replaced(items: list[str], index: int, text: str) -> str:
    items = list(items)
    items[index] = text
    return list_text(items)


def hgmatrix(rows) -> str:
    return "HgMatrix(" + list_text(list_text(numbers(r) if not isinstance(r[0], str) else r) for r in rows) + ")"


# The language kind each MCI type takes (commands.py, the comment above MCI_TYPES; checked against
# the checker's PARAM_KINDS in test_the_table_covers_every_mci_type).
ACCEPTED_KIND = {
    "JointPos": "list", "DoubleSeq": "list", "LimitSeq": "list",
    "HgMatrix": "HgMatrix", "CarPosWithElbow": "CarPosWithElbow", "LimitValue": "LimitValue",
    "CartesianSpeed": "CartesianSpeed", "ULONG": "number", "double": "number",
}
ITEM_KIND = {"JointPos": "number", "DoubleSeq": "number", "LimitSeq": "LimitValue"}

# One literal of every kind the checker can see, for the wrong-type cases.
KIND_LITERALS = {
    "string": '"abc"',
    "bool": "true",
    "number": "5",
    "list": "[1, 2]",
    "HgMatrix": "frame(0, 0, 0, 0, 0, 0)",
    "CarPosWithElbow": "pose(400, 0, 300, 180, 0, 0)",
    "LimitValue": "limit(-1, 1)",
    "CartesianSpeed": "speed(100, 10)",
}
# Values of other types that the checker cannot see in the text (names of constants).
HIDDEN_WRONG = {"return-id": "OK", "free": "free", "alarm-type": "FAULT"}

# --- what the spec says about each parameter (beyond its type) --------------------------

DEFAULTS = PROFILE.defaults
# Whole-number ranges (commands.py: "1 to 100", "0 (closed) to 100 (open)").
RANGES = {
    ("setSpeedJoint", "spdRatio"): (1, 100),
    ("setSpeedCartesian", "spdRatio"): (1, 100),
    ("moveGripper", "angleRatio"): (0, 100),
}
# Lower bounds that are not 0: the acceleration time may not be below the minimum (the profile's default).
MINIMA = {
    ("setAccelTimeJoint", "aclTime"): DEFAULTS.min_accel_time_joint,
    ("setAccelTimeCartesian", "aclTime"): DEFAULTS.min_accel_time_cartesian,
}
# Per-joint upper bounds: the hardware velocity limits.
UPPER_BOUNDS = {("setMaxSpeedJoint", "speed"): PROFILE.max_velocities}
# The controller's words for a parameter, besides its IDL name ("*" = any command).
PARAM_WORDS = {
    ("setSpeedJoint", "spdRatio"): ("speed ratio",),
    ("setSpeedCartesian", "spdRatio"): ("speed ratio",),
    ("moveGripper", "angleRatio"): ("gripper ratio",),
    ("setAccelTimeJoint", "aclTime"): ("acceleration time",),
    ("setAccelTimeCartesian", "aclTime"): ("acceleration time",),
    ("setMinAccelTimeJoint", "aclTime"): ("minimum acceleration time",),
    ("setMinAccelTimeCartesian", "aclTime"): ("minimum acceleration time",),
    ("setSoftLimitCartesian", "xLimit"): ("soft limit of x",),
    ("setSoftLimitCartesian", "yLimit"): ("soft limit of y",),
    ("setSoftLimitCartesian", "zLimit"): ("soft limit of z",),
    ("setBaseOffset", "offset"): ("base offset",),
    ("setControlPointOffset", "offset"): ("control-point offset",),
    ("*", "carPoint"): ("target",),
    ("*", "carPointR"): ("via",),
    ("*", "carPointT"): ("target",),
}
# Generic cases that do not apply to a parameter, with the reason: the circular moves' via pose
# gives only its position (commands.py), so its elbow and structFlag are not values it can get wrong.
NOT_APPLICABLE = {
    (command, "carPointR"): ("elbow-far-outside", "elbow-extreme", "structFlag-undefined-bit", "structFlag-all-bits")
    for command in ("moveCircularCartesianAbs", "moveCircularCartesianRel")
}
# Good values of the other parameters of a command with several, that no getter gives (see _fillers).
GOOD_VALUES = {
    ("moveCircularCartesianAbs", "carPointR"): "here with x = here.x + 50, y = here.y + 50",
    ("moveCircularCartesianAbs", "carPointT"): "here with x = here.x + 100",
    ("moveCircularCartesianRel", "carPointR"): "pose(50, 50, 0, 0, 0, 0)",
    ("moveCircularCartesianRel", "carPointT"): "pose(100, 0, 0, 0, 0, 0)",
}


def positive_only(param: Param) -> bool:
    """Times and speeds: only values above 0 make sense."""
    return param.unit in ("s", "degree/s", "mm/s", "mm/s, degree/s")


def is_relative(command: Command) -> bool:
    return command.name.endswith("Rel")


# --- the cases ------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    command: str
    param: str
    name: str
    expr: str  # the bad value as program text
    static: bool  # written inline, the checker must refuse it
    names: tuple[str, ...]  # the comment must contain one of these (the IDL name is always accepted)
    forbid: tuple[str, ...] = ()  # the comment must not contain these

    @property
    def id(self) -> str:
        return f"{self.command}-{self.param}-{self.name}"


@dataclass
class _Builder:
    command: Command
    param: Param
    cases: list[Case] = field(default_factory=list)

    def words(self, *extra: str) -> tuple[str, ...]:
        key = (self.command.name, self.param.name)
        own = PARAM_WORDS.get(key) or PARAM_WORDS.get(("*", self.param.name), ())
        return (self.param.name, *own, *extra)

    def add(self, name: str, expr: str, static: bool = False, names: tuple[str, ...] | None = None,
            forbid: tuple[str, ...] = ()):
        assert all(c.name != name for c in self.cases), name
        self.cases.append(Case(self.command.name, self.param.name, name, expr, static, names or self.words(), forbid))

    def element(self, name: str, items: list[str], text: str, static: bool = False):
        """A per-joint list with element K replaced: the comment names that joint."""
        self.add(f"{JK}-{name}", replaced(items, K, text), static, self.words(JK))

    def count(self, base: list[str]):
        names = self.words(f"{self.command.name} needs {N}")
        self.add("too-short", list_text(base[:-1]), names=names)
        self.add("too-long", list_text(base + [base[-1]]), names=names)
        self.add("empty-list", "[]", names=names)
        self.add("far-too-long", list_text(base * 20), names=names)


def _wrong_types(b: _Builder):
    accepted = ACCEPTED_KIND[b.param.type]
    for kind, text in KIND_LITERALS.items():
        if kind != accepted:
            b.add(f"wrong-type-{kind}", text, static=True, names=(b.param.name,))
    for name, text in HIDDEN_WRONG.items():
        b.add(f"wrong-type-{name}", text, names=(b.param.name,))
    if accepted != "list":
        b.add("empty-list", "[]", static=True, names=(b.param.name,))
        b.add("nested-list", "[[1, 2], [3, 4]]", static=True, names=(b.param.name,))


def _number_cases(b: _Builder):
    key = (b.command.name, b.param.name)
    b.add("nan", NAN)
    b.add("inf", INF)
    b.add("minus-inf", NINF)
    if b.param.type == "ULONG":
        b.add("not-whole", "50.5")
        b.add("negative", "-1")
        b.add("ulong-overflow", lit(2**32))
        b.add("extreme", "1e308")
        b.add("extreme-negative", "-1e308")
    if key in RANGES:
        low, high = RANGES[key]
        if low - 1 >= 0:
            b.add("zero" if low - 1 == 0 else "just-below", lit(low - 1))
        b.add("just-above", lit(high + 1))
        b.add("far-above", "1e9")
    if positive_only(b.param):
        b.add("zero", "0")
        b.add("just-below-zero", "-1e-9")
        b.add("negative", "-1")
        b.add("far-negative", "-1e9")
        b.add("extreme-negative", "-1e308")
    if key in MINIMA:
        b.add("just-below-minimum", lit(MINIMA[key] - 1e-4))
        b.add("far-below-minimum", "1e-9")


def _joint_list_cases(b: _Builder):
    """JointPos and DoubleSeq: one number per joint."""
    key = (b.command.name, b.param.name)
    if b.param.type == "JointPos":
        base = numbers([0.0] * N if is_relative(b.command) else PROFILE.start)
    else:
        base = numbers(UPPER_BOUNDS.get(key, [1.0] * N))
    b.count(base)
    b.add("nested-list", list_text([list_text(base)]), static=True)
    b.add("nested-elements", list_text(f"[{x}]" for x in base), static=True)
    b.element("string", base, '"abc"', static=True)
    b.element("bool", base, "true", static=True)
    b.element("limit", base, "limit(0, 1)", static=True)
    b.element("return-id", base, "OK")
    b.element("nan", base, NAN)
    b.element("inf", base, INF)
    b.element("minus-inf", base, NINF)
    if b.param.type == "JointPos":  # a target outside the joint's range (the soft limits are the hardware's)
        hw = PROFILE.hardware_limits[K]
        shift = PROFILE.start[K] if is_relative(b.command) else 0.0
        b.element("just-above", base, lit(hw.upper + 0.001 - shift))
        b.element("just-below", base, lit(hw.lower - 0.001 - shift))
        b.element("far-above", base, "1e9")
        b.element("far-below", base, "-1e9")
        b.element("extreme", base, "1e308")
    if positive_only(b.param):
        b.element("zero", base, "0")
        b.element("negative", base, "-1")
        b.element("extreme-negative", base, "-1e308")
    if key in UPPER_BOUNDS:
        b.element("just-above", base, lit(UPPER_BOUNDS[key][K] + 0.001))
        b.element("far-above", base, "1e9")
        b.element("extreme", base, "1e308")


def _limit_seq_cases(b: _Builder):
    """LimitSeq: one limit(lower, upper) per joint, inside the hardware range."""
    hw = PROFILE.hardware_limits
    base = [limit_text(lit(x.lower), lit(x.upper)) for x in hw]
    lo, hi = lit(hw[K].lower), lit(hw[K].upper)
    b.count(base)
    b.add("nested-list", list_text([list_text(base)]), static=True)
    b.add("pairs-not-limits", list_text(list_text([lit(x.lower), lit(x.upper)]) for x in hw), static=True)
    b.element("number", base, "5", static=True)
    b.element("string", base, '"abc"', static=True)
    b.element("speed", base, "speed(1, 1)", static=True)
    b.element("swapped", base, limit_text(hi, lo))
    b.element("equal", base, limit_text("0", "0"))
    b.element("nan-lower", base, limit_text(NAN, hi))
    b.element("inf-upper", base, limit_text(lo, INF))
    b.element("minus-inf-lower", base, limit_text(NINF, hi))
    b.element("just-below-hardware", base, limit_text(lit(hw[K].lower - 0.001), hi))
    b.element("just-above-hardware", base, limit_text(lo, lit(hw[K].upper + 0.001)))
    b.element("far-outside-hardware", base, limit_text("-1e9", "1e9"))
    b.element("extreme", base, limit_text("-1e308", "1e308"))


def _limit_value_cases(b: _Builder):
    b.add("swapped", limit_text("10", "5"))
    b.add("equal", limit_text("5", "5"))
    b.add("far-swapped", limit_text("1e9", "-1e9"))
    b.add("extreme-swapped", limit_text("1e308", "-1e308"))
    b.add("nan-lower", limit_text(NAN, "5"))
    b.add("nan-upper", limit_text("-5", NAN))
    b.add("inf-upper", limit_text("-5", INF))
    b.add("minus-inf-lower", limit_text(NINF, "5"))


def _speed_cases(b: _Builder):
    good = DEFAULTS.max_speed_cartesian
    for i, fieldname in enumerate(("translation", "rotation")):
        def with_field(text: str) -> str:
            parts = [lit(good.translation), lit(good.rotation)]
            parts[i] = text
            return f"speed({parts[0]}, {parts[1]})"

        names = b.words(fieldname)
        for name, text in (("nan", NAN), ("inf", INF), ("minus-inf", NINF)):
            b.add(f"{fieldname}-{name}", with_field(text), names=names)
        if positive_only(b.param):
            for name, text in (("zero", "0"), ("just-below-zero", "-1e-9"), ("negative", "-1"),
                               ("extreme-negative", "-1e308")):
                b.add(f"{fieldname}-{name}", with_field(text), names=names)


def _rotation_rows(kind: str):
    return {
        "scaled": ((2, 0, 0, 0), (0, 2, 0, 0), (0, 0, 2, 0)),
        "slightly-scaled": ((1 + 1e-5, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0)),
        "reflection": ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, -1, 0)),
        "skewed": ((1, 0.1, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0)),
        "zero-rotation": ((0, 0, 0, 0), (0, 0, 0, 0), (0, 0, 0, 0)),
        "extreme-entries": ((1e308, 0, 0, 0), (0, 1e308, 0, 0), (0, 0, 1e308, 0)),
    }[kind]


NAN_ROTATION = ((NAN, "0", "0", "0"), ("0", "1", "0", "0"), ("0", "0", "1", "0"))
ROTATION_KINDS = ("scaled", "slightly-scaled", "reflection", "skewed", "zero-rotation", "extreme-entries")
# A matrix refused for being off by more than 1e-6 must not be said to be "off by 0" (controller.md:
# "more decimals when needed to tell a value from the bound it breaks").
ROTATION_FORBID = {"slightly-scaled": ("off by 0)", "off by 0:")}


def _matrix_cases(b: _Builder):
    for kind in ROTATION_KINDS:
        b.add(kind, hgmatrix(_rotation_rows(kind)), forbid=ROTATION_FORBID.get(kind, ()))
    b.add("nan-rotation", hgmatrix(NAN_ROTATION))
    b.add("nan-translation", f"frame({NAN}, 0, 0, 0, 0, 0)")
    b.add("inf-translation", f"frame(0, {INF}, 0, 0, 0, 0)")
    b.add("minus-inf-translation", f"frame(0, 0, {NINF}, 0, 0, 0)")


def _pose_cases(b: _Builder):
    rel = is_relative(b.command)
    box = DEFAULTS.soft_limit_cartesian[0]

    def at(x="0", y="0", z="0", extra=""):
        if rel:
            return f"pose({x}, {y}, {z}, 0, 0, 0{extra})"
        return f"pose({x if x != '0' else '400'}, {y}, {z if z != '0' else '300'}, 180, 0, 0{extra})"

    def with_matrix(kind):
        return f"CarPosWithElbow({hgmatrix(_rotation_rows(kind))}, free, 0)"

    for kind in ROTATION_KINDS:
        b.add(kind, with_matrix(kind), forbid=ROTATION_FORBID.get(kind, ()))
    b.add("nan-rotation", f"CarPosWithElbow({hgmatrix(NAN_ROTATION)}, free, 0)")
    b.add("nan-x", at(x=NAN))
    b.add("inf-y", at(y=INF))
    b.add("minus-inf-z", at(z=NINF))
    here_x = "here.x" if rel else "0"
    just = lit(box.upper + 0.001)
    b.add("just-outside-box", f"pose({just} - {here_x}, 0, 0, 0, 0, 0)" if rel else f"here with x = {just}")
    b.add("far-outside", at(x="1e9"))
    b.add("extreme", at(x="1e308"))
    b.add("extreme-negative", at(y="-1e308"))
    elbow = b.words("elbow")
    base = "pose(0, 0, 0, 0, 0, 0" if rel else None

    def with_elbow(text):
        return f"{base}, elbow={text})" if rel else f"here with elbow = {text}"

    b.add("elbow-nan", with_elbow(NAN), names=elbow)
    b.add("elbow-inf", with_elbow(INF), names=elbow)
    b.add("elbow-minus-inf", with_elbow(NINF), names=elbow)
    b.add("elbow-far-outside", with_elbow("1e9"), names=elbow)
    b.add("elbow-extreme", with_elbow("1e308"), names=elbow)
    flag = b.words("structFlag")
    # Bit 30: no shipped profile defines it (the Panda's bits are 0..5).
    b.add("structFlag-undefined-bit", f"{base}, flag=1073741824)" if rel else "here with flag = 1073741824", names=flag)
    b.add("structFlag-all-bits", f"{base}, flag=4294967295)" if rel else "here with flag = 4294967295", names=flag)


BY_TYPE = {
    "JointPos": _joint_list_cases,
    "DoubleSeq": _joint_list_cases,
    "LimitSeq": _limit_seq_cases,
    "LimitValue": _limit_value_cases,
    "CartesianSpeed": _speed_cases,
    "HgMatrix": _matrix_cases,
    "CarPosWithElbow": _pose_cases,
    "ULONG": _number_cases,
    "double": _number_cases,
}


def cases_for(command: Command, param: Param) -> list[Case]:
    b = _Builder(command, param)
    _wrong_types(b)
    BY_TYPE[param.type](b)
    skipped = NOT_APPLICABLE.get((command.name, param.name), ())
    return [case for case in b.cases if case.name not in skipped]


def generate() -> list[Case]:
    return [case for command in COMMANDS.values() for param in command.inputs for case in cases_for(command, param)]


CASES = generate()
CASES_BY_COMMAND: dict[str, list[Case]] = {}
for _case in CASES:
    CASES_BY_COMMAND.setdefault(_case.command, []).append(_case)

# Cases that show a bug: case id (+ "-var" / "-inline" for one form only) -> reason, a strict xfail.
# (The matrix "off by 0" comments and the extreme settings that broke the planner were fixed.)
KNOWN_BUGS: dict[str, str] = {}

# --- the programs ---------------------------------------------------------------------------


def _getters() -> list[Command]:
    """Every command that reads something: no in parameters, out parameters."""
    return [c for c in COMMANDS.values() if not c.inputs and c.outputs]


def _fillers(command: Command) -> dict[str, str]:
    """For a command of several parameters, a good value of each: what its getter returns
    (set... -> get... with the same out parameters), or GOOD_VALUES."""
    if all((command.name, p.name) in GOOD_VALUES for p in command.inputs):
        return {p.name: f"good_{p.name}" for p in command.inputs}
    getter = COMMANDS.get("get" + command.name[3:]) if command.name.startswith("set") else None
    if getter is None or [(p.name, p.type) for p in getter.outputs] != [(p.name, p.type) for p in command.inputs]:
        assert len(command.inputs) <= 1, f"{command.name}: no good values known for its other parameters"
        return {}
    return {p.name: f"good_{p.name}" for p in command.inputs}


def _preamble(command: Command) -> list[str]:
    lines = ["servoON", "getFeedbackPosCartesian -> here"]
    fillers = _fillers(command)
    if fillers and (command.name, command.inputs[0].name) in GOOD_VALUES:
        lines += [f"{name} = {GOOD_VALUES[command.name, p]}" for p, name in fillers.items()]
    elif fillers:
        getter = "get" + command.name[3:]
        lines.append(f"{getter} -> {', '.join(fillers.values())}")
    return lines


def _call(case: Case, value: str) -> str:
    command = COMMANDS[case.command]
    fillers = _fillers(command)
    args = [value if p.name == case.param else fillers[p.name] for p in command.inputs]
    return f"try {command.name} {', '.join(args)}"


def _snapshot_def() -> list[str]:
    lines = ["def snapshot(tag) {"]
    values = []
    for g in _getters():
        names = [f"s_{g.name}_{p.name}" for p in g.outputs]
        lines.append(f"    {g.name} -> {', '.join(names)}")
        values += names
    lines.append(f'    print "STATE", tag, {", ".join(values)}')
    lines.append("    try sync 0")
    lines.append('    print "SYNC", tag, rc.id, rc.comment')
    lines.append("}")
    return lines


@dataclass
class Batch:
    """The run-time cases of one command, run as one program."""

    text: str
    case_lines: dict[str, int]  # "<case id>-<form>" -> line of its call
    output: str = ""
    error: str = ""  # a Python exception raised by the run
    records: dict[int, list] = field(default_factory=dict)  # line -> [(command, rid, before, after)]
    cli: tuple[int, str, str] | None = None  # exit code, stdout, stderr of `mci run`


def runtime_forms(case: Case) -> list[str]:
    return ["var"] if case.static else ["var", "inline"]


def build_program(command: Command, cases: list[Case]) -> tuple[str, dict[str, int]]:
    lines = _preamble(command) + _snapshot_def() + ['snapshot "base"']
    case_lines = {}
    for i, case in enumerate(cases):
        for form in runtime_forms(case):
            key = f"{case.id}-{form}"
            if form == "var":
                lines.append(f"bad_{i} = {case.expr}")
                lines.append(_call(case, f"bad_{i}"))
            else:
                lines.append(_call(case, case.expr))
            case_lines[key] = len(lines)
            lines.append(f'print "CASE", "{key}", rc.id, rc.comment')
            lines.append(f'snapshot "{key}"')
    return "\n".join(lines) + "\n", case_lines


def fingerprint(controller: Controller) -> tuple:
    """Everything about the controller that a refused call must leave alone."""
    return (
        controller.settings,
        tuple(controller.joints),
        tuple(controller.setpoint),
        controller.gripper_opening,
        controller.queue_length(),
        controller.is_idle(),
        controller.is_moving(),
        controller.is_paused(),
        controller.getState()[1],
        tuple(controller.getActiveAlarm()[1]),
    )


def run_in_process(text: str) -> tuple[str, str, dict[int, list]]:
    program, resolution, errors = analyse(Source("bad_inputs.mci", text), ".")
    if errors:
        return "", "static errors: " + "; ".join(e.message for e in errors), {}
    controller = Controller(PROFILE)
    clock = SimulatedClock(controller)
    out = io.StringIO()
    records: dict[int, list] = {}
    last = [fingerprint(controller)]

    def on_call(name, line, rid):
        now = fingerprint(controller)
        records.setdefault(line, []).append((name, rid, last[0], now))
        last[0] = now

    try:
        Interpreter(controller, clock, out, on_call=on_call).run(program, resolution)
        clock.drain()
    except Exception as e:  # noqa: BLE001 - a bug to report, per case
        return out.getvalue(), f"{type(e).__name__}: {e}", records
    return out.getvalue(), "", records


def run_cli(argv_head: list[str], text: str) -> tuple[int, str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bad_inputs.mci")
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        out, err = io.StringIO(), io.StringIO()
        code = main([*argv_head, path], out, err)
        return code, out.getvalue(), err.getvalue()


@lru_cache(maxsize=None)
def batch(command_name: str) -> Batch:
    command = COMMANDS[command_name]
    text, case_lines = build_program(command, CASES_BY_COMMAND[command_name])
    result = Batch(text, case_lines)
    result.output, result.error, result.records = run_in_process(text)
    result.cli = run_cli(["run", "--backend", "kinematic"], text)
    return result


@lru_cache(maxsize=None)
def single(case: Case, form: str) -> Batch:
    """One case on its own: when the batch broke, so that each case's failure is its own."""
    command = COMMANDS[case.command]
    text, lines = build_program(command, [case])
    key = f"{case.id}-{form}"
    result = Batch(text, {key: lines[key]})
    result.output, result.error, result.records = run_in_process(text)
    return result


def parse_output(output: str) -> tuple[dict[str, str], dict[str, str], dict[str, str]]:
    calls, states, syncs = {}, {}, {}
    for line in output.splitlines():
        kind, _, rest = line.partition(" ")
        tag, _, value = rest.partition(" ")
        {"CASE": calls, "STATE": states, "SYNC": syncs}.get(kind, {})[tag] = value
    return calls, states, syncs


# --- parametrization -------------------------------------------------------------------------


def _param(case: Case, form: str):
    reason = KNOWN_BUGS.get(f"{case.id}-{form}") or KNOWN_BUGS.get(case.id)
    marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
    return pytest.param(case, form, id=f"{case.id}-{form}", marks=marks)


STATIC_PARAMS = [_param(c, "inline") for c in CASES if c.static]
RUNTIME_PARAMS = [_param(c, form) for c in CASES for form in runtime_forms(c)]


# --- the tests -------------------------------------------------------------------------------

ERROR_LINE = re.compile(r"^.*bad_inputs\.mci:(\d+):(\d+): error: (.*)$")
LONG_NUMBER = re.compile(r"\d{18,}")


@pytest.mark.parametrize(("case", "form"), STATIC_PARAMS)
def test_static_error_names_the_parameter(case: Case, form: str):
    command = COMMANDS[case.command]
    lines = _preamble(command) + [_call(case, case.expr)]
    code, out, err = run_cli(["check"], "\n".join(lines) + "\n")
    assert code == 3, (code, err)
    errors = [m.groups() for m in map(ERROR_LINE.match, err.splitlines()) if m]
    assert len(errors) == 1, err
    line, _, message = errors[0]
    assert int(line) == len(lines), err
    assert message.startswith(f"{case.command}: "), message
    assert re.search(rf"\b{case.param}\b", message), message
    assert "Traceback" not in err and "internal error" not in err


@pytest.mark.parametrize(("case", "form"), RUNTIME_PARAMS)
def test_value_err_names_the_parameter_and_changes_nothing(case: Case, form: str):
    key = f"{case.id}-{form}"
    result = batch(case.command)
    if result.error or key not in parse_output(result.output)[0]:
        result = single(case, form)  # the batch broke: see this case alone
    assert not result.error, f"{result.error}\n--- program ---\n{result.text}"
    calls, states, syncs = parse_output(result.output)
    assert key in calls, result.output
    rc_id, _, comment = calls[key].partition(" ")
    assert float(rc_id) == VALUE_ERR, f"{case.command} returned {calls[key]!r}, not VALUE_ERR"
    assert any(word in comment for word in case.names), f"the comment {comment!r} names none of {case.names}"
    assert not LONG_NUMBER.search(comment), f"the comment prints a number the language would not: {comment!r}"
    assert not [text for text in case.forbid if text in comment], f"the comment {comment!r} says {case.forbid}"
    # The getters, the joints, the state bits and the queue, seen from the program.
    assert states[key] == states["base"], f"before: {states['base']}\nafter:  {states[key]}"
    assert syncs[key].split(" ")[0] == str(OK), syncs[key]
    # The same, and the settings without getters (speed ratios, acceleration times, control point), inside.
    [(name, rid, before, after)] = result.records[result.case_lines[key]]
    assert name == case.command and rid.id == VALUE_ERR
    assert before == after, "the refused call changed the controller"


@pytest.mark.parametrize("command_name", sorted(CASES_BY_COMMAND))
def test_the_batch_runs_the_same_through_mci_run(command_name: str):
    result = batch(command_name)
    code, out, err = result.cli
    assert (code, err) == (0, ""), err
    assert out == result.output


# --- extremes that the spec accepts ----------------------------------------------------------
#
# A time or a speed must be above 0 and finite: 1e308 and 1e-300 are accepted by the letter of the
# spec. Either the setter refuses them (VALUE_ERR naming the parameter) or the controller plans
# and runs motions with them (OK or VALUE_ERR); it never breaks. Generated for every setter's
# positive-only number parameter (double, DoubleSeq, CartesianSpeed).

EXTREMES = {"huge": "1e308", "tiny": "1e-300"}
# Setters whose value must not be below another setting: that one is set to the value first.
SET_FIRST = {("setAccelTimeJoint", "aclTime"): "setMinAccelTimeJoint",
             ("setAccelTimeCartesian", "aclTime"): "setMinAccelTimeCartesian"}
AFTER_SETTING = [
    "try movePTPJointRel " + list_text(["10"] + ["0"] * (N - 1)),
    'print "PTP", rc',
    "wait 0.05",
    "stop",
    "try sync 5",
    "try moveLinearCartesianRel pose(0, 0, 10, 0, 0, 0)",
    'print "LINEAR", rc',
    "wait 0.05",
    "stop",
    "try sync 5",
]
EXTREME_BUGS: dict[str, str] = {}  # none known; see KNOWN_BUGS


def _extreme_value(param: Param, text: str) -> str:
    if param.type == "DoubleSeq":
        return list_text([text] * N)
    if param.type == "CartesianSpeed":
        return f"speed({text}, {text})"
    return text


EXTREME_PARAMS = []
for _command in COMMANDS.values():
    if not _command.name.startswith("set"):
        continue
    for _p in _command.inputs:
        if _p.type not in ("double", "DoubleSeq", "CartesianSpeed") or not positive_only(_p):
            continue
        for _name, _text in EXTREMES.items():
            _id = f"{_command.name}-{_p.name}-{_name}"
            _marks = [pytest.mark.xfail(strict=True, reason=EXTREME_BUGS[_id])] if _id in EXTREME_BUGS else []
            EXTREME_PARAMS.append(pytest.param(_command.name, _p.name, _text, id=_id, marks=_marks))


@pytest.mark.parametrize(("command_name", "param_name", "text"), EXTREME_PARAMS)
def test_an_accepted_extreme_setting_does_not_break_the_motions(command_name: str, param_name: str, text: str):
    command = COMMANDS[command_name]
    param = next(p for p in command.inputs if p.name == param_name)
    value = _extreme_value(param, text)
    lines = ["servoON"]
    if (command_name, param_name) in SET_FIRST:
        lines.append(f"{SET_FIRST[command_name, param_name]} {value}")
    lines += [f"try {command_name} {value}", 'print "SET", rc.id, rc.comment', *AFTER_SETTING]
    code, out, err = run_cli(["run", "--backend", "kinematic"], "\n".join(lines) + "\n")
    assert (code, err) == (0, ""), err
    rc_id, _, comment = out.splitlines()[0].removeprefix("SET ").partition(" ")
    if float(rc_id) != OK:
        assert float(rc_id) == VALUE_ERR, out
        words = _Builder(command, param).words()
        assert any(word in comment for word in words), f"the comment {comment!r} names none of {words}"


ARITY_PARAMS = []
for _command in COMMANDS.values():
    _args = ", ".join(["5"] * (len(_command.inputs) + 1))
    ARITY_PARAMS.append(pytest.param(_command.name, _args, id=f"{_command.name}-(arguments)-one-too-many"))
    if _command.inputs:
        _args = ", ".join(["5"] * (len(_command.inputs) - 1))
        ARITY_PARAMS.append(pytest.param(_command.name, _args, id=f"{_command.name}-(arguments)-one-missing"))


@pytest.mark.parametrize(("command_name", "args"), ARITY_PARAMS)
def test_wrong_number_of_arguments_is_a_static_error(command_name: str, args: str):
    code, out, err = run_cli(["check"], f"try {command_name} {args}\n".replace(" \n", "\n"))
    assert code == 3, err
    assert f"'{command_name}' takes" in err, err


def test_the_table_covers_every_mci_type():
    """Every MCI type an `in` parameter can have has a case generator and a kind, the same
    kinds the checker uses; every command's every parameter has cases of all the sorts."""
    in_types = {p.type for c in COMMANDS.values() for p in c.inputs}
    assert in_types <= set(BY_TYPE) <= set(MCI_TYPES)
    for mci_type in in_types:
        assert PARAM_KINDS[mci_type][0] == {ACCEPTED_KIND[mci_type]}
    for command in COMMANDS.values():
        for param in command.inputs:
            names = {c.name for c in CASES if (c.command, c.param) == (command.name, param.name)}
            assert any(n.startswith("wrong-type-") for n in names)
            assert any("nan" in n for n in names) and any("inf" in n for n in names)
    for key in [*RANGES, *MINIMA, *UPPER_BOUNDS, *PARAM_WORDS]:
        if key[0] != "*":
            assert key[1] in [p.name for p in COMMANDS[key[0]].inputs], key


def test_the_matrix_size():
    params = [(c.name, p.name) for c in COMMANDS.values() for p in c.inputs]
    assert len({case.command for case in CASES}) == len({name for name, _ in params})
    assert {(case.command, case.param) for case in CASES} == set(params)
    assert len(RUNTIME_PARAMS) > len(STATIC_PARAMS) > 0
