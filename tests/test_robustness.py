"""No input, however malformed, makes mciscript raise a Python exception or print a traceback.

Hypothesis builds programs from the language's own tokens (and raw text); each
is checked and run (with a step budget), and must end with exit code 0, 1 or 3
and, when it fails, a located `error:` message.
"""

from __future__ import annotations

import io
import os
import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mciscript.cli import main
from mciscript.commands import COMMANDS

TOKENS = [
    "servoON", "setSpeedJoint", "movePTPJointAbs", "getSoftLimitCartesian", "getState", "pause", "resume",
    "x", "y", "f", "pose", "frame", "limit", "len", "range", "inv", "round", "str", "rc", "OK", "free",
    "def", "return", "if", "elif", "else", "while", "repeat", "for", "in", "break", "continue", "try",
    "and", "or", "not", "true", "false", "with", "print", "wait", "sync", "assert", "include",
    "0", "1", "-1", "2.5", "1e308", ".5", "150", "\"s\"", "\"a\\n\"",
    "(", ")", "[", "]", "{", "}", ",", ";", ".", "->", "=", "==", "!=", "<", "<=", ">", ">=",
    "+", "-", "*", "/", "%", "\n", " ", "#", "'", "@", "\\",
] + list(COMMANDS)[:10]


def run_text(tmp_path, text: str) -> tuple[int, str]:
    path = os.path.join(tmp_path, "fuzz.mci")
    with open(path, "w", encoding="utf-8", errors="surrogatepass") as f:
        f.write(text)
    results = []
    for argv in (["check", path], ["run", "--backend", "kinematic", "--step-budget", "2000", path]):
        out, err = io.StringIO(), io.StringIO()
        code = main(argv, out, err)
        results.append((code, err.getvalue()))
    return results


def assert_clean(results):
    for code, err in results:
        assert code in (0, 1, 3), err
        # At the start of a line: an error message quotes the program's line indented, and the
        # program may say "internal error" itself (hypothesis wrote one that did).
        assert not re.search(r"^(Traceback \(most recent call last\)|internal error: )", err, re.M), err
        if code != 0:
            assert "error: " in err, err


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.sampled_from(TOKENS), max_size=40))
def test_token_soup_never_crashes(tmp_path, tokens):
    assert_clean(run_text(str(tmp_path), " ".join(tokens)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.text(max_size=200))
def test_random_text_never_crashes(tmp_path, text):
    assert_clean(run_text(str(tmp_path), text.replace("\x00", "\x01")))


EXPRESSIONS = st.recursive(
    st.sampled_from(["1", "0", "-2.5", "x", '"s"', "true", "[1, 2]", "[]", "pose(1, 2, 3, 0, 0, 0)",
                     "frame(0, 0, 0, 0, 90, 0)", "limit(1, 2)", "speed(1, 2)", "rc", "free", "OK", "1e308"]),
    lambda inner: st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "%", "==", "<", "and", "or"]), inner).map(
            lambda t: f"({t[0]} {t[1]} {t[2]})"),
        inner.map(lambda e: f"-{e}"),
        inner.map(lambda e: f"not {e}"),
        st.tuples(inner, st.sampled_from(["x", "y", "z", "yaw", "elbow", "lower", "id", "carPos"])).map(
            lambda t: f"{t[0]}.{t[1]}"),
        st.tuples(inner, inner).map(lambda t: f"{t[0]}[{t[1]}]"),
        st.tuples(st.sampled_from(["len", "round", "str", "inv", "abs", "sqrt", "range", "min"]), inner).map(
            lambda t: f"{t[0]}({t[1]})"),
        st.tuples(inner, st.sampled_from(["x", "z", "roll", "elbow", "flag", "lower"]), inner).map(
            lambda t: f"({t[0]} with {t[1]} = {t[2]})"),
        st.lists(inner, max_size=3).map(lambda l: "[" + ", ".join(l) + "]"),
    ),
    max_leaves=8,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(["print", "x =", "setSpeedJoint", "movePTPJointAbs", "wait",
                                            "assert", "setBaseOffset", "setSoftLimitJoint", "repeat"]),
                          EXPRESSIONS), min_size=1, max_size=5))
def test_well_formed_programs_with_random_values_never_crash(tmp_path, statements):
    lines = ["servoON", "x = 1"]
    for head, expr in statements:
        if head == "repeat":
            lines.append(f"repeat {expr} {{ x = x }}")
        else:
            lines.append(f"try {head} {expr}" if head[0].islower() and head not in ("print", "x =", "wait", "assert") else f"{head} {expr}")
    assert_clean(run_text(str(tmp_path), "\n".join(lines)))
