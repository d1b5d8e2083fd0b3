"""Benchmark: parse + check of a generated 10,000-line program, against CPython's ast.parse.

Prints lines per second for mciscript (lex alone, parse, parse + check) and
the ratio of parse + check to `ast.parse` of an equivalent Python program,
both measured in this run (the machines are shared and noisy: compare the
ratio, not the seconds). Then the cost of files far past the nesting limit
(LINES unclosed blocks, one per line, and LINES open parentheses on one line):
each must stay a located syntax error in time proportional to its length,
printed as a ratio to parse + check of the well-formed program of as many lines.
Usage: python bench/parse_check.py [LINES] [REPEATS]
"""

from __future__ import annotations

import ast
import sys

from timing import median_time  # bench/timing.py (the script's folder is on sys.path)

from mciscript.checker import check
from mciscript.lexer import tokenize
from mciscript.parser import parse, parse_recovering
from mciscript.source import Source

# One block of mciscript and the same statements in Python (10 lines each).
MCI_BLOCK = """\
home = [0, -45, 0, -135, 0, 90, 45]
setSpeedJoint 50
movePTPJointAbs home + [0, 0, 0, 10, 0, 0, 0]
p = pose(500, 0, 120, 180, 0, 0)
if p.z > 100 and not done {
    try moveLinearCartesianAbs p with z = p.z + 100
}
getFeedbackPosJoint -> q
x = (q[0] + 2.5) * 3 - 1
print "joint 1:", x, rc
"""
PY_BLOCK = """\
home = [0, -45, 0, -135, 0, 90, 45]
setSpeedJoint(50)
movePTPJointAbs(add(home, [0, 0, 0, 10, 0, 0, 0]))
p = pose(500, 0, 120, 180, 0, 0)
if p.z > 100 and not done:
    rc = moveLinearCartesianAbs(replace(p, z=p.z + 100))

q = getFeedbackPosJoint()
x = (q[0] + 2.5) * 3 - 1
print("joint 1:", x, rc)
"""


def main() -> None:
    lines = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    blocks = lines // 10
    mci_text = "done = false\n" + MCI_BLOCK * blocks
    py_text = "done = False\n" + PY_BLOCK * blocks
    n = mci_text.count("\n")

    def lex():
        tokenize(Source("bench.mci", mci_text))

    def parse_only():
        parse(Source("bench.mci", mci_text))

    def parse_and_check():
        program = parse(Source("bench.mci", mci_text))
        _, errors = check(program)
        assert not errors, errors[0].format()

    def python():
        ast.parse(py_text)

    t_py = median_time(repeats, python)
    t_lex = median_time(repeats, lex)
    t_parse = median_time(repeats, parse_only)
    t_check = median_time(repeats, parse_and_check)
    t_py2 = median_time(repeats, python)  # again, to see the noise
    t_py = min(t_py, t_py2)
    print(f"program: {n} lines of mciscript, {py_text.count(chr(10))} lines of Python (median of {repeats})")
    print(f"  CPython ast.parse      {t_py * 1e3:8.1f} ms  {n / t_py:10,.0f} lines/s")
    print(f"  mciscript lex          {t_lex * 1e3:8.1f} ms  {n / t_lex:10,.0f} lines/s")
    print(f"  mciscript parse        {t_parse * 1e3:8.1f} ms  {n / t_parse:10,.0f} lines/s")
    print(f"  mciscript parse+check  {t_check * 1e3:8.1f} ms  {n / t_check:10,.0f} lines/s")
    print(f"ratio parse+check / ast.parse: {t_check / t_py:.2f}x (target <= 2x)")
    print_broken_files(lines, repeats, t_check * n / lines)


def print_broken_files(lines: int, repeats: int, t_good: float) -> None:
    """Files far past the nesting limit of 400 levels, against a well-formed file of as many lines."""
    broken = {
        f"{lines} unclosed blocks, one per line": "if true {\n    x = 1\n" * (lines // 2),
        f"{lines} unclosed blocks on one line": "if true { " * lines,
        f"{lines} open parentheses on one line": "x = " + "abs(" * lines + "\n",
    }
    print(f"far past the nesting limit (parse with recovery; ratio to parse+check of {lines} good lines, {t_good * 1e3:.1f} ms):")
    for name, text in broken.items():
        def parse_broken():
            _, errors = parse_recovering(Source("broken.mci", text))
            assert errors

        t = median_time(repeats, parse_broken)
        print(f"  {name:40} {t * 1e3:8.1f} ms  {t / t_good:6.2f}x")


if __name__ == "__main__":
    main()
