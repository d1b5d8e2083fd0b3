"""How numbers are written (mciscript/numtext.py): one rule for print, the trace and every message."""

from __future__ import annotations

import math

import pytest

from mciscript.numtext import format_number, number_for_message


@pytest.mark.parametrize("x, text", [
    (0.0, "0"), (-0.0, "0"), (-0.0001, "0"), (2.5, "2.5"), (123.4567, "123.457"), (0.0005, "0.001"),
    (1e15, "1e+15"), (-2.5e20, "-2.5e+20"), (999999999999999.0, "999999999999999"),
    (math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf"),
])
def test_the_language_writes_up_to_three_decimals(x, text):
    assert format_number(x) == text


def test_more_decimals_when_asked():
    assert format_number(0.0999, 4) == "0.0999" and format_number(0.0999) == "0.1"


@pytest.mark.parametrize("x, text", [
    (1e-300, "1e-300"), (-0.0001, "-0.0001"), (3.3333e-5, "3.33e-05"), (2.0000001, "2.0000001"),
    (2.0, "2"), (2.5, "2.5"), (1e300, "1e+300"), (7, "7"),
])
def test_a_message_never_shows_a_fraction_as_a_whole_number(x, text):
    assert number_for_message(x) == text
