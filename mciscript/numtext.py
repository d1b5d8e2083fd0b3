"""Numbers as text: the one way mciscript writes a number (LANGUAGE.md §5).

`print`, the trace, and the messages of the controller, the planner and the
robot profiles all write numbers with `format_number`. A message about a value
that this would misrepresent (1e-300 written as 0) uses `number_for_message`.
This module imports nothing of mciscript, so that every layer may use it.
"""

from __future__ import annotations

import math


def format_number(x: float, decimals: int = 3) -> str:
    """Up to `decimals` decimals without trailing zeros, never -0; whole numbers without a point;
    from 1e15 up 15 significant digits; nan, inf, -inf."""
    if x.is_integer() and -1e15 < x < 1e15:
        return str(int(x))
    if x != x:
        return "nan"
    if x == math.inf:
        return "inf"
    if x == -math.inf:
        return "-inf"
    if abs(x) >= 1e15:
        return f"{x:.15g}"
    text = f"{x:.{decimals}f}".rstrip("0").rstrip(".")
    return "0" if text == "-0" else text


def decimals_apart(a: float | int, b: float | int) -> int:
    """The fewest decimals (3 or more) that print a and b differently, so that a
    comment never reads "0.1 s, below the minimum 0.1 s" for 0.0999."""
    if a == b:
        return 3
    for decimals in range(3, 15):
        if _with_decimals(a, decimals) != _with_decimals(b, decimals):
            return decimals
    return 15


def _with_decimals(value: float | int, decimals: int) -> str:
    return format_number(value, decimals) if isinstance(value, float) else str(value)  # (ints exactly)


def number_for_message(x: float | int) -> str:
    """format_number, unless that writes a number that is not whole as a whole one (1e-300 as 0,
    2.0000001 as 2): then the fewest significant digits, 3 or more, that show it is not."""
    if isinstance(x, int):
        return str(x)
    shown = format_number(x)
    if not math.isfinite(x) or x.is_integer() or not float(shown).is_integer():
        return shown
    for digits in range(3, 18):
        text = f"{x:.{digits}g}"
        if not float(text).is_integer():
            return text
    return repr(x)
