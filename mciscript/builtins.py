"""The built-in functions and constants of the language (LANGUAGE.md §4).

Each function is declared once in BUILTINS with its arity and named
parameters, so that the checker can check calls before anything runs. A
function raises ArgError(message, index) for a bad argument; the interpreter
turns it into an error at that argument's position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from mciscript.mcitypes import (
    FREE,
    RETURN_CODES,
    AlarmType,
    CarPosWithElbow,
    CartesianSpeed,
    HgMatrix,
    LimitValue,
    ReturnId,
)
from mciscript.numtext import number_for_message
from mciscript.values import MAX_STRING, OpError, a_type_name, format_value, repr_value, to_flag

# Range lengths and list sizes made by range() are bounded so that a typo cannot eat the memory.
MAX_RANGE = 10_000_000


class ArgError(Exception):
    """A bad argument to a built-in function: index is the argument (-1 for the call as a whole)."""

    def __init__(self, message: str, index: int = -1, keyword: str | None = None):
        super().__init__(message)
        self.message = message
        self.index = index
        self.keyword = keyword


@dataclass(frozen=True)
class Builtin:
    name: str
    signature: str  # for help and errors
    min_args: int
    max_args: int  # -1: any number
    keywords: tuple[str, ...]
    returns: str  # the type name, for the checker ("number", "list", "CarPosWithElbow", ...; "" unknown)
    function: Callable
    summary: str


def _number(args: tuple, i: int, what: str = "") -> float:
    v = args[i]
    if type(v) is not float:
        raise ArgError(f"{what or 'argument ' + str(i + 1)} must be a number, not {a_type_name(v)}", i)
    return v


def _numbers(args: tuple, names: str) -> list[float]:
    return [_number(args, i, name) for i, name in enumerate(names.split())]


def _finite_angles(args: tuple, values: list[float]) -> None:
    for i in (3, 4, 5):
        if not math.isfinite(values[i]):
            name = ("roll", "pitch", "yaw")[i - 3]
            raise ArgError(f"{name} must be a finite angle, not {format_value(values[i])}", i)


def _pose(args: tuple, kwargs: dict) -> CarPosWithElbow:
    values = _numbers(args, "x y z roll pitch yaw")
    _finite_angles(args, values)
    x, y, z, roll, pitch, yaw = values
    elbow = kwargs.get("elbow", FREE)
    if elbow is not FREE and type(elbow) is not float:
        raise ArgError(f"elbow must be a number (degrees) or free, not {a_type_name(elbow)}", keyword="elbow")
    flag = _flag(kwargs.get("flag", 0.0), keyword="flag")
    return CarPosWithElbow(HgMatrix.from_xyz_rpy(x, y, z, roll, pitch, yaw), elbow, flag)


def _flag(value: object, index: int = -1, keyword: str | None = None) -> int:
    try:
        return to_flag(value)
    except OpError as e:
        raise ArgError(str(e), index, keyword) from None


def _frame(args: tuple, kwargs: dict) -> HgMatrix:
    values = _numbers(args, "x y z roll pitch yaw")
    _finite_angles(args, values)
    return HgMatrix.from_xyz_rpy(*values)


def _hgmatrix(args: tuple, kwargs: dict) -> HgMatrix:
    rows = args[0]
    ok = (
        type(rows) is tuple
        and len(rows) == 3
        and all(type(r) is tuple and len(r) == 4 and all(type(v) is float for v in r) for r in rows)
    )
    if not ok:
        raise ArgError("HgMatrix takes a 3×4 list of numbers: [[r11, r12, r13, x], [r21, r22, r23, y], [r31, r32, r33, z]]", 0)
    return HgMatrix(rows)


def _carpos(args: tuple, kwargs: dict) -> CarPosWithElbow:
    m, elbow = args[0], args[1]
    if type(m) is not HgMatrix:
        raise ArgError(f"the first argument must be an HgMatrix (use frame(...)), not {a_type_name(m)}", 0)
    if elbow is not FREE and type(elbow) is not float:
        raise ArgError(f"elbow must be a number (degrees) or free, not {a_type_name(elbow)}", 1)
    return CarPosWithElbow(m, elbow, _flag(args[2], 2))


def _limit(args: tuple, kwargs: dict) -> LimitValue:
    lower, upper = _numbers(args, "lower upper")
    return LimitValue(lower, upper)


def _speed(args: tuple, kwargs: dict) -> CartesianSpeed:
    translation, rotation = _numbers(args, "translation rotation")
    return CartesianSpeed(translation, rotation)


def _inv(args: tuple, kwargs: dict) -> HgMatrix:
    m = args[0]
    if type(m) is CarPosWithElbow:
        m = m.carPos
    if type(m) is not HgMatrix:
        raise ArgError(f"inv takes an HgMatrix, not {a_type_name(m)}", 0)
    if not m.is_rigid():
        raise ArgError("inv takes a rigid transform (its rotation part must be a proper rotation)", 0)
    return m.inverse()


def _abs(args: tuple, kwargs: dict) -> float:
    return abs(_number(args, 0))


def _min_max(pick: Callable, name: str) -> Callable:
    def function(args: tuple, kwargs: dict) -> float:
        values = args[0] if len(args) == 1 and type(args[0]) is tuple else args
        if not values:
            raise ArgError(f"{name} of an empty list", 0)
        for i, v in enumerate(values):
            if type(v) is not float:
                raise ArgError(f"{name} takes numbers, not {a_type_name(v)}", i if values is args else 0)
        return pick(values)

    return function


def _round(args: tuple, kwargs: dict) -> float:
    x = _number(args, 0)
    if not math.isfinite(x):
        return x
    if len(args) == 1:
        return float(round(x))
    n = _number(args, 1, "the number of decimals")
    if not n.is_integer() or not 0 <= n <= 15:
        raise ArgError(f"the number of decimals must be a whole number from 0 to 15, not {format_value(n)}", 1)
    return float(round(x, int(n)))


def _sqrt(args: tuple, kwargs: dict) -> float:
    x = _number(args, 0)
    if x < 0:
        raise ArgError(f"sqrt of a negative number ({format_value(x)})", 0)
    return math.sqrt(x)


def _trig(fn: Callable) -> Callable:
    def function(args: tuple, kwargs: dict) -> float:
        x = _number(args, 0)
        if math.isinf(x):
            raise ArgError(f"{fn.__name__} of an infinite angle", 0)
        return fn(math.radians(x))

    return function


def _inverse_trig(fn: Callable) -> Callable:
    def function(args: tuple, kwargs: dict) -> float:
        x = _number(args, 0)
        if not -1.0 <= x <= 1.0:
            raise ArgError(f"{fn.__name__} takes a number from -1 to 1, not {format_value(x)}", 0)
        return math.degrees(fn(x))

    return function


def _atan2(args: tuple, kwargs: dict) -> float:
    y, x = _numbers(args, "y x")
    return math.degrees(math.atan2(y, x))


def _len(args: tuple, kwargs: dict) -> float:
    v = args[0]
    if type(v) not in (tuple, str):
        raise ArgError(f"len takes a list or a string, not {a_type_name(v)}", 0)
    return float(len(v))


def _how_many(count: int) -> str:
    """A count for a message: in full up to 15 digits, else as a float's three digits."""
    if count < 10**15:
        return f"{count:,}"
    return f"{float(count):.3g}" if count < 10**308 else "more than 1e+308"


def _range(args: tuple, kwargs: dict) -> tuple:
    for i, v in enumerate(args):
        if type(v) is not float or not v.is_integer():
            shown = number_for_message(v) if type(v) is float else a_type_name(v)
            raise ArgError(f"range takes whole numbers, not {shown}", i)
    if not all(math.isfinite(v) for v in args):
        raise ArgError("range takes finite whole numbers")
    ints = [int(v) for v in args]
    start, stop, step = (0, ints[0], 1) if len(ints) == 1 else (ints[0], ints[1], ints[2] if len(ints) == 3 else 1)
    if step == 0:
        raise ArgError("the step of range cannot be 0", 2)
    count = max(0, (stop - start + step - (1 if step > 0 else -1)) // step)
    if count > MAX_RANGE:
        raise ArgError(f"range of {_how_many(count)} numbers is more than the limit of {MAX_RANGE:,}")
    return tuple(float(v) for v in range(start, stop, step))


def _str(args: tuple, kwargs: dict) -> str:
    try:
        text = format_value(args[0])
    except OpError as e:
        raise ArgError(str(e), 0) from None
    if len(text) > MAX_STRING:
        raise ArgError(f"the string would be {len(text):,} characters long, more than the limit of {MAX_STRING:,}", 0)
    return text


_ANY = -1

BUILTINS: dict[str, Builtin] = {
    b.name: b
    for b in (
        Builtin("pose", "pose(x, y, z, roll, pitch, yaw, elbow=free, flag=0)", 6, 6, ("elbow", "flag"), "CarPosWithElbow", _pose,
                "a Cartesian pose (mm, degrees) with elbow angle and structFlag"),
        Builtin("frame", "frame(x, y, z, roll, pitch, yaw)", 6, 6, (), "HgMatrix", _frame,
                "a homogeneous transform from a position (mm) and roll, pitch, yaw (degrees)"),
        Builtin("HgMatrix", "HgMatrix([[r11, r12, r13, x], [r21, r22, r23, y], [r31, r32, r33, z]])", 1, 1, (), "HgMatrix",
                _hgmatrix, "a homogeneous transform from its 3×4 rows"),
        Builtin("CarPosWithElbow", "CarPosWithElbow(m, elbow, flag)", 3, 3, (), "CarPosWithElbow", _carpos,
                "a pose from an HgMatrix, an elbow angle (or free) and a structFlag"),
        Builtin("limit", "limit(lower, upper)", 2, 2, (), "LimitValue", _limit, "a LimitValue"),
        Builtin("speed", "speed(translation, rotation)", 2, 2, (), "CartesianSpeed", _speed,
                "a CartesianSpeed (mm/s, degrees/s)"),
        Builtin("inv", "inv(m)", 1, 1, (), "HgMatrix", _inv, "the inverse of a transform"),
        Builtin("abs", "abs(x)", 1, 1, (), "number", _abs, "the absolute value"),
        Builtin("min", "min(a, b, ...) or min(list)", 1, _ANY, (), "number", _min_max(min, "min"), "the smallest number"),
        Builtin("max", "max(a, b, ...) or max(list)", 1, _ANY, (), "number", _min_max(max, "max"), "the largest number"),
        Builtin("round", "round(x) or round(x, n)", 1, 2, (), "number", _round,
                "x rounded to n decimals (default 0), half to even"),
        Builtin("sqrt", "sqrt(x)", 1, 1, (), "number", _sqrt, "the square root"),
        Builtin("sin", "sin(degrees)", 1, 1, (), "number", _trig(math.sin), "the sine of an angle in degrees"),
        Builtin("cos", "cos(degrees)", 1, 1, (), "number", _trig(math.cos), "the cosine of an angle in degrees"),
        Builtin("tan", "tan(degrees)", 1, 1, (), "number", _trig(math.tan), "the tangent of an angle in degrees"),
        Builtin("asin", "asin(x)", 1, 1, (), "number", _inverse_trig(math.asin), "the arc sine, in degrees"),
        Builtin("acos", "acos(x)", 1, 1, (), "number", _inverse_trig(math.acos), "the arc cosine, in degrees"),
        Builtin("atan2", "atan2(y, x)", 2, 2, (), "number", _atan2, "the angle of (x, y), in degrees"),
        Builtin("len", "len(list)", 1, 1, (), "number", _len, "the number of elements of a list or characters of a string"),
        Builtin("range", "range(n), range(a, b) or range(a, b, step)", 1, 3, (), "list", _range,
                "the list of whole numbers a, a + step, ... below b"),
        Builtin("str", "str(x)", 1, 1, (), "string", _str, "a value as print shows it"),
    )
}

# Predeclared constants: the return codes, the free elbow and the alarm types.
CONSTANTS: dict[str, object] = {
    **{name: ReturnId(code) for name, code in RETURN_CODES.items()},
    "free": FREE,
    **{t.name: t for t in AlarmType},
}

__all__ = ["ArgError", "BUILTINS", "CONSTANTS", "Builtin", "repr_value"]
