"""Lexer tests: source text to a compact token dump, and every lexical error with its position."""

from __future__ import annotations

import pytest

from mciscript.lexer import tokenize
from mciscript.source import Source


def dump(text: str) -> str:
    tokens, errors = tokenize(Source("t.mci", text))
    assert not errors, [e.message for e in errors]
    parts = []
    for t in tokens:
        if t.kind in ("NUMBER", "STRING", "IDENT"):
            parts.append(f"{t.kind}:{t.value!r}" if t.kind == "STRING" else f"{t.kind}:{t.value:g}" if t.kind == "NUMBER" else f"IDENT:{t.value}")
        else:
            parts.append(t.kind)
    return " ".join(parts)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("servoON", "IDENT:servoON EOF"),
        ("x = 12", "IDENT:x = NUMBER:12 EOF"),
        ("1.5 .5 1e-3 2E+2 12", "NUMBER:1.5 NUMBER:0.5 NUMBER:0.001 NUMBER:200 NUMBER:12 EOF"),
        ("-3", "- NUMBER:3 EOF"),
        ('"a\\n\\t\\"\\\\b"', "STRING:'a\\n\\t\"\\\\b' EOF"),
        ("a -> b, c", "IDENT:a -> IDENT:b , IDENT:c EOF"),
        ("== != <= >= < > = + - * / % . ;", "== != <= >= < > = + - * / % . ; EOF"),
        ("while true { break }", "while true { break } EOF"),
        ("def return if elif else repeat for in continue try and or not false with print wait sync assert include",
         "def return if elif else repeat for in continue try and or not false with print wait sync assert include EOF"),
        ("a # comment\nb", "IDENT:a NEWLINE IDENT:b EOF"),
        ("a\n\n\n b", "IDENT:a NEWLINE IDENT:b EOF"),
        ("\n\na", "IDENT:a EOF"),
        ("f(1,\n 2)\n[3,\n4]", "IDENT:f ( NUMBER:1 , NUMBER:2 ) NEWLINE [ NUMBER:3 , NUMBER:4 ] EOF"),
        ("{\n}", "{ NEWLINE } EOF"),
        ("movePTPJointAbs [0, -45]", "IDENT:movePTPJointAbs [ NUMBER:0 , - NUMBER:45 ] EOF"),
        ("_x9 X_", "IDENT:_x9 IDENT:X_ EOF"),
        ("a\r\nb", "IDENT:a NEWLINE IDENT:b EOF"),
        ("p.x l[0].y", "IDENT:p . IDENT:x IDENT:l [ NUMBER:0 ] . IDENT:y EOF"),
    ],
)
def test_tokens(text, expected):
    assert dump(text) == expected


@pytest.mark.parametrize(
    "text, message, column",
    [
        ("x = 'a'", "strings are written with double quotes", 5),
        ('x = "abc', "unterminated string", 5),
        ('x = "a\\qb"', "unknown escape '\\q'", 7),
        ("x = 12abc", "malformed number '12abc'", 5),
        ("x = 1.2.3", "malformed number '1.2.3'", 5),
        ("x = 1e+", "malformed number '1e+'", 5),
        ("x = 2E-3x", "malformed number '2E-3x'", 5),
        ("x = 3 @ 4", "unexpected character '@'", 7),
        ("x = $", "unexpected character '$'", 5),
        ("x = \x00", "unexpected character", 5),
    ],
)
def test_lexical_errors(text, message, column):
    tokens, errors = tokenize(Source("t.mci", text))
    assert len(errors) == 1
    assert message in errors[0].message
    assert errors[0].source.line_col(errors[0].start) == (1, column)


def test_token_spans_point_into_the_source():
    text = "servoON\nsetSpeedJoint 50"
    tokens, _ = tokenize(Source("t.mci", text))
    assert [(text[t.start:t.end]) for t in tokens[:-1]] == ["servoON", "\n", "setSpeedJoint", "50"]
