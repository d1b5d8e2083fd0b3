"""The values of the language: their names, printing, equality, fields, `with`, and operators.

Numbers are Python floats (IEEE doubles), booleans bools, strings strs, lists
tuples (values are immutable), and records the MCI types of mcitypes. The
operator functions here are the slow, checked paths; the interpreter inlines
the common float cases. They raise OpError with a message; the interpreter
adds the position.
"""

from __future__ import annotations

import math

from mciscript.mcitypes import (
    FREE,
    Alarm,
    AlarmType,
    CarPosWithElbow,
    CartesianSpeed,
    FreeElbow,
    HgMatrix,
    LimitValue,
    ManipInfo,
    ReturnId,
)
from mciscript.numtext import format_number


class OpError(Exception):
    """A run-time type or value error inside an operation; the caller knows where it happened."""


_TYPE_NAMES = {
    float: "number",
    bool: "bool",
    str: "string",
    tuple: "list",
    ReturnId: "RETURN_ID",
    HgMatrix: "HgMatrix",
    CarPosWithElbow: "CarPosWithElbow",
    LimitValue: "LimitValue",
    CartesianSpeed: "CartesianSpeed",
    Alarm: "Alarm",
    ManipInfo: "ManipInfo",
    FreeElbow: "free",
    AlarmType: "AlarmType",
}


def type_name(value: object) -> str:
    return _TYPE_NAMES.get(type(value), type(value).__name__)


def a_type_name(value: object) -> str:
    """'a number', 'an HgMatrix', 'free'."""
    name = type_name(value)
    if name == "free":
        return name
    return ("an " if name[0] in "AEIOUaeiouH" else "a ") + name


# ---- printing (LANGUAGE.md §5) -----------------------------------------------------


def format_value(value: object) -> str:
    """A value as `print` shows it: strings as their text, everything else by repr_value."""
    if type(value) is str:
        return value
    return repr_value(value)


# The longest string a program may build, and the most list elements a value may print: documented
# limits (a string doubled in a loop, or a list holding itself twice at each level, grows exponentially).
MAX_STRING = 10_000_000
MAX_PRINTED_ELEMENTS = 1_000_000  # formatting takes about 0.4 µs a number: 1,000,000 print in well under a second


def repr_value(value: object) -> str:
    """A value in the form that builds it again (strings quoted)."""
    try:
        if type(value) is tuple and _element_count(value) > MAX_PRINTED_ELEMENTS:
            raise OpError(f"the list is too large to print (more than {MAX_PRINTED_ELEMENTS:,} elements, nested ones counted)")
        return _repr(value)
    except RecursionError:  # (a list in a list ... some 10,000 deep; the program itself is fine)
        raise OpError("the list is nested too deeply to show") from None


def _element_count(value: tuple) -> int:
    """Elements of a list, nested lists' elements counted as often as they appear (shared ones too)."""
    counts: dict[int, int] = {}

    def count(v) -> int:
        key = id(v)
        if key not in counts:
            counts[key] = len(v) + sum(count(x) for x in v if type(x) is tuple)
        return counts[key]

    return count(value)


def _repr(value: object) -> str:
    t = type(value)
    if t is float:
        return format_number(value)
    if t is bool:
        return "true" if value else "false"
    if t is str:
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'
    if t is tuple:
        return "[" + ", ".join(_repr(v) for v in value) + "]"
    if t is ReturnId:
        return f"{value.name} {repr_value(value.comment)}" if value.comment else value.name
    if t is HgMatrix:
        if not value.is_rigid(1e-6):
            return "HgMatrix(" + repr_value(value.rows) + ")"
        return "frame(" + _frame_numbers(value) + ")"
    if t is CarPosWithElbow:
        m = value.carPos
        elbow = "free" if value.elbow is FREE else format_number(float(value.elbow))
        if not m.is_rigid(1e-6):
            return f"CarPosWithElbow(HgMatrix({repr_value(m.rows)}), {elbow}, {value.structFlag})"
        return f"pose({_frame_numbers(m)}, elbow={elbow}, flag={value.structFlag})"
    if t is LimitValue:
        return f"limit({format_number(value.lower)}, {format_number(value.upper)})"
    if t is CartesianSpeed:
        return f"speed({format_number(value.translation)}, {format_number(value.rotation)})"
    if t is Alarm:
        return f"Alarm(code={value.code}, type={value.type.name}, description={repr_value(value.description)})"
    if t is ManipInfo:
        return (
            f"ManipInfo(manufactur={repr_value(value.manufactur)}, type={repr_value(value.type)}, "
            f"axisNum={value.axisNum}, cmdCycle={value.cmdCycle}, isGripper={repr_value(value.isGripper)})"
        )
    if t is FreeElbow:
        return "free"
    if t is AlarmType:
        return value.name
    return repr(value)


def _frame_numbers(m: HgMatrix) -> str:
    """x, y, z, roll, pitch, yaw as printed; an angle that rounds to -180 prints as 180 ((-180, 180])."""
    roll, pitch, yaw = m.rpy()
    return ", ".join(format_number(v) for v in (*m.translation, _printable_angle(roll), pitch, _printable_angle(yaw)))


# ---- equality and order ----------------------------------------------------------------


def equal(a: object, b: object) -> bool:
    if a is b and type(a) is not float:  # NaN is not equal to itself
        return True
    ta, tb = type(a), type(b)
    if ta is not tb:
        return False
    if ta is ReturnId:
        return a.id == b.id
    if ta is tuple:
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b))
    return a == b


class TooMuchWork(Exception):
    """lists_equal went through more elements than it was allowed."""


def lists_equal(a: tuple, b: tuple, limit: float) -> tuple[bool, int]:
    """equal for two lists, and how many elements it went through (nested ones as often as they
    are compared); TooMuchWork as soon as that passes limit. Without recursion: a list nested
    deeper than Python's stack compares too. (The same order as equal: left to right, depth first.)"""
    work = 0
    pending = [(a, b)]
    while pending:
        x, y = pending.pop()
        if type(x) is not tuple or type(y) is not tuple or x is y:
            if not equal(x, y):
                return False, work
            continue
        if len(x) != len(y):
            return False, work
        work += len(x)
        if work > limit:
            raise TooMuchWork
        pending.extend(zip(reversed(x), reversed(y)))
    return True, work


def compare(op: str, a: object, b: object) -> bool:
    ta, tb = type(a), type(b)
    if not ((ta is float and tb is float) or (ta is str and tb is str)):
        raise OpError(f"'{op}' compares two numbers or two strings, not {a_type_name(a)} and {a_type_name(b)}")
    if op == "<":
        return a < b
    if op == "<=":
        return a <= b
    if op == ">":
        return a > b
    return a >= b


# ---- arithmetic ------------------------------------------------------------------------------


def _numeric_list(value: object) -> bool:
    return type(value) is tuple and all(type(v) is float for v in value)


def _elementwise(op: str, a: tuple, b: tuple) -> tuple:
    if not (_numeric_list(a) and _numeric_list(b)):
        raise OpError(f"'{op}' works element-wise on lists of numbers only")
    if len(a) != len(b):
        raise OpError(f"'{op}' needs lists of the same length, got {len(a)} and {len(b)} elements")
    if op == "+":
        return tuple(x + y for x, y in zip(a, b))
    return tuple(x - y for x, y in zip(a, b))


def add(a: object, b: object) -> object:
    ta, tb = type(a), type(b)
    if ta is float and tb is float:
        return a + b
    if ta is str and tb is str:
        if len(a) + len(b) > MAX_STRING:
            raise OpError(f"the string would be {len(a) + len(b):,} characters long, more than the limit of {MAX_STRING:,}")
        return a + b
    if ta is tuple and tb is tuple:
        return _elementwise("+", a, b)
    if ta is str or tb is str:
        raise OpError(f"'+' joins two strings, not {a_type_name(a)} and {a_type_name(b)}: use str(x) to make a string")
    raise OpError(f"'+' cannot add {a_type_name(a)} and {a_type_name(b)}")


def subtract(a: object, b: object) -> object:
    ta, tb = type(a), type(b)
    if ta is float and tb is float:
        return a - b
    if ta is tuple and tb is tuple:
        return _elementwise("-", a, b)
    raise OpError(f"'-' cannot subtract {a_type_name(b)} from {a_type_name(a)}")


def multiply(a: object, b: object) -> object:
    ta, tb = type(a), type(b)
    if ta is float and tb is float:
        return a * b
    if ta is tuple and tb is float and _numeric_list(a):
        return tuple(x * b for x in a)
    if ta is float and tb is tuple and _numeric_list(b):
        return tuple(a * x for x in b)
    if ta is HgMatrix and tb is HgMatrix:
        return a.compose(b)
    if ta is HgMatrix and tb is CarPosWithElbow:
        return CarPosWithElbow(a.compose(b.carPos), b.elbow, b.structFlag)
    if ta is CarPosWithElbow and tb is HgMatrix:
        return CarPosWithElbow(a.carPos.compose(b), a.elbow, a.structFlag)
    if (ta is tuple and tb is float) or (ta is float and tb is tuple):
        raise _not_all_numbers("*", a if ta is tuple else b)
    raise OpError(f"'*' cannot multiply {a_type_name(a)} by {a_type_name(b)}")


def _not_all_numbers(op: str, values: tuple) -> OpError:
    """A list that an operator would take element-wise holds something else than numbers."""
    other = next(v for v in values if type(v) is not float)
    return OpError(f"'{op}' works element-wise on lists of numbers only, and this list holds {a_type_name(other)}")


def divide(a: object, b: object) -> object:
    ta, tb = type(a), type(b)
    if tb is float and (ta is float or _numeric_list(a)):
        if b == 0.0:
            raise OpError("division by zero")
        return a / b if ta is float else tuple(x / b for x in a)
    if ta is tuple and tb is float:
        raise _not_all_numbers("/", a)
    raise OpError(f"'/' cannot divide {a_type_name(a)} by {a_type_name(b)}")


def modulo(a: object, b: object) -> object:
    if type(a) is float and type(b) is float:
        if b == 0.0:
            raise OpError("modulo by zero")
        return a % b
    raise OpError(f"'%' needs two numbers, not {a_type_name(a)} and {a_type_name(b)}")


def negate(a: object) -> object:
    if type(a) is float:
        return -a
    if _numeric_list(a):
        return tuple(-x for x in a)
    raise OpError(f"'-' cannot negate {a_type_name(a)}")


BINARY_OPERATORS = {"+": add, "-": subtract, "*": multiply, "/": divide, "%": modulo}


def truth(value: object, what: str) -> bool:
    """A condition's value, which must be a bool (there is no implicit truthiness)."""
    if type(value) is bool:
        return value
    raise OpError(f"{what} must be true or false, not {a_type_name(value)}")


# ---- fields and `with` --------------------------------------------------------------------------

_POSE_FIELDS = ("x", "y", "z", "roll", "pitch", "yaw")


def _frame_field(m: HgMatrix, name: str) -> float:
    if name in ("x", "y", "z"):
        return m.translation["xyz".index(name)]
    angle = m.rpy()[("roll", "pitch", "yaw").index(name)]
    return _printable_angle(angle) if name != "pitch" else angle


def _printable_angle(angle: float) -> float:
    """roll and yaw as they print, in (-180, 180]: an angle that rounds to -180 is 180."""
    return angle + 360.0 if round(angle, 3) <= -180.0 else angle


def _elbow_value(elbow: object) -> object:
    return elbow if elbow is FREE else float(elbow)


FIELDS: dict[type, dict[str, object]] = {
    HgMatrix: {name: (lambda v, n=name: _frame_field(v, n)) for name in _POSE_FIELDS},
    CarPosWithElbow: {
        "carPos": lambda v: v.carPos,
        "elbow": lambda v: _elbow_value(v.elbow),
        "structFlag": lambda v: float(v.structFlag),
        "flag": lambda v: float(v.structFlag),
        **{name: (lambda v, n=name: _frame_field(v.carPos, n)) for name in _POSE_FIELDS},
    },
    LimitValue: {"lower": lambda v: v.lower, "upper": lambda v: v.upper},
    CartesianSpeed: {"translation": lambda v: v.translation, "rotation": lambda v: v.rotation},
    ReturnId: {"id": lambda v: float(v.id), "comment": lambda v: v.comment, "name": lambda v: v.name},
    Alarm: {"code": lambda v: float(v.code), "type": lambda v: v.type, "description": lambda v: v.description},
    ManipInfo: {
        "manufactur": lambda v: v.manufactur,
        "type": lambda v: v.type,
        "axisNum": lambda v: float(v.axisNum),
        "cmdCycle": lambda v: float(v.cmdCycle),
        "isGripper": lambda v: v.isGripper,
    },
}

ALL_FIELD_NAMES = sorted({name for table in FIELDS.values() for name in table})
# The fields `with` can replace (on a pose, frame, limit or speed).
WITH_FIELD_NAMES = sorted({*_POSE_FIELDS, "carPos", "elbow", "structFlag", "flag", "lower", "upper", "translation", "rotation"})


def get_field(value: object, name: str) -> object:
    table = FIELDS.get(type(value))
    if table is None:
        raise OpError(f"{a_type_name(value)} has no fields (asked for '.{name}')")
    getter = table.get(name)
    if getter is None:
        raise OpError(f"{a_type_name(value)} has no field '{name}'; its fields are {', '.join(table)}")
    return getter(value)


def with_fields(value: object, updates: list[tuple[str, object]]) -> object:
    """A copy of a record with some fields replaced (`v with z = 100, yaw = 90`)."""
    for name, new in updates:
        value = _with_field(value, name, new)
    return value


def _need_number(name: str, new: object) -> float:
    if type(new) is not float:
        raise OpError(f"field '{name}' must be a number, not {a_type_name(new)}")
    return new


def _frame_with(m: HgMatrix, name: str, new: object) -> HgMatrix:
    new = _need_number(name, new)
    x, y, z = m.translation
    roll, pitch, yaw = m.rpy()
    parts = {"x": x, "y": y, "z": z, "roll": roll, "pitch": pitch, "yaw": yaw}
    if name in ("x", "y", "z"):
        t = list(m.translation)
        t["xyz".index(name)] = new
        return HgMatrix.from_parts(m.rotation, tuple(t))
    if not math.isfinite(new):
        raise OpError(f"field '{name}' must be a finite angle, not {format_number(new)}")
    parts[name] = new
    return HgMatrix.from_xyz_rpy(*(parts[n] for n in _POSE_FIELDS))


def _with_field(value: object, name: str, new: object) -> object:
    t = type(value)
    if t is HgMatrix and name in _POSE_FIELDS:
        return _frame_with(value, name, new)
    if t is CarPosWithElbow:
        if name in _POSE_FIELDS:
            return CarPosWithElbow(_frame_with(value.carPos, name, new), value.elbow, value.structFlag)
        if name == "carPos":
            if type(new) is not HgMatrix:
                raise OpError(f"field 'carPos' must be an HgMatrix, not {a_type_name(new)}")
            return CarPosWithElbow(new, value.elbow, value.structFlag)
        if name == "elbow":
            if new is not FREE:
                new = _need_number(name, new)
            return CarPosWithElbow(value.carPos, new, value.structFlag)
        if name in ("structFlag", "flag"):
            return CarPosWithElbow(value.carPos, value.elbow, to_flag(new))
    if t is LimitValue and name in ("lower", "upper"):
        new = _need_number(name, new)
        return LimitValue(new, value.upper) if name == "lower" else LimitValue(value.lower, new)
    if t is CartesianSpeed and name in ("translation", "rotation"):
        new = _need_number(name, new)
        return CartesianSpeed(new, value.rotation) if name == "translation" else CartesianSpeed(value.translation, new)
    table = FIELDS.get(t)
    if table is None or t in (ReturnId, Alarm, ManipInfo):
        raise OpError(f"'with' makes a copy of a pose, frame, limit or speed, not of {a_type_name(value)}")
    raise OpError(f"{a_type_name(value)} has no field '{name}' to replace; its fields are {', '.join(table)}")


def to_flag(value: object) -> int:
    """A structFlag: a whole number from 0 to 2**32 - 1."""
    if type(value) is not float or not value.is_integer() or not 0 <= value < 2**32:
        shown = format_value(value) if type(value) is float else a_type_name(value)
        raise OpError(f"a structFlag is a whole number from 0 to 4294967295, not {shown}")
    return int(value)
