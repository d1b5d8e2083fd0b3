"""Parser tests: source text to a compact AST dump, and syntax errors with their positions."""

from __future__ import annotations

import pytest

from mciscript.ast import dump
from mciscript.errors import ErrorList
from mciscript.parser import MAX_NESTING, parse, parse_recovering
from mciscript.source import Source


def tree(text: str) -> str:
    return dump(parse(Source("t.mci", text)))


@pytest.mark.parametrize(
    "text, expected",
    [
        ("servoON", "(callstmt servoON [] [])"),
        ("setSpeedJoint 50", "(callstmt setSpeedJoint [50] [])"),
        ("movePTPJointAbs [0, -45, 0]", "(callstmt movePTPJointAbs [(listexpr [0 -45 0])] [])"),
        ("getSoftLimitCartesian -> x, y, z", "(callstmt getSoftLimitCartesian [] [x y z])"),
        ("try setSpeedJoint 150", "(try-callstmt setSpeedJoint [150] [])"),
        ("try sync 2", "(try-sync 2)"),
        ("sync", "(sync _)"),
        ("f 1, 2 -> r", "(callstmt f [1 2] [r])"),
        ("x = 1 + 2 * 3", "(assign x (binary + 1 (binary * 2 3)))"),
        ("x = (1 + 2) * 3", "(assign x (binary * (binary + 1 2) 3))"),
        ("x = 1 - 2 - 3", "(assign x (binary - (binary - 1 2) 3))"),
        ("x = -a.b", "(assign x (unary - (field a b)))"),
        ("x = - -3", "(assign x 3)"),
        ("x = a or b and not c == d", "(assign x (binary or a (binary and b (unary not (binary == c d)))))"),
        ("x = a % b / c", "(assign x (binary / (binary % a b) c))"),
        ("x = m[0][3]", "(assign x (index (index m 0) 3))"),
        ("x = pose(1, 2, 3, 0, 0, 0, elbow = 10, flag = 1)",
         "(assign x (call pose [1 2 3 0 0 0] [(keyword elbow 10) (keyword flag 1)]))"),
        ("x = p with z = p.z + 100, yaw = 0",
         "(assign x (with p [(keyword z (binary + (field p z) 100)) (keyword yaw 0)]))"),
        ("movePTPCartesianAbs p with z = 1, q", "(callstmt movePTPCartesianAbs [(with p [(keyword z 1)]) q] [])"),
        ('print "a", 1, [true, false]', '(print ["a" 1 (listexpr [true false])])'),
        ("print", "(print [])"),
        ("wait 0.5", "(wait 0.5)"),
        ('assert x == 1, "one"', '(assert (binary == x 1) "one")'),
        ('include "lib.mci"', "(include lib.mci)"),
        ("if a { print 1 } elif b { print 2 } else { print 3 }",
         "(if [(a [(print [1])]) (b [(print [2])])] [(print [3])])"),
        ("if a {\n print 1\n}\nelse {\n print 2\n}", "(if [(a [(print [1])])] [(print [2])])"),
        ("while i < 3 { i = i + 1 }", "(while (binary < i 3) [(assign i (binary + i 1))])"),
        ("repeat 3 { continue }", "(repeat 3 [(continue)])"),
        ("for q in [1, 2] { break }", "(for q (listexpr [1 2]) [(break)])"),
        ("def f(a, b) { return a + b }", "(def f [a b] [(return (binary + a b))])"),
        ("def g() { return }", "(def g [] [(return _)])"),
        ("a = 1; b = 2", "(assign a 1) (assign b 2)"),
        ("x = [\n 1,\n 2,\n]", "(assign x (listexpr [1 2]))"),
        ("x = f(\n 1,\n)", "(assign x (call f [1] []))"),
        ("movePTPJointAbs(home)", "(callstmt movePTPJointAbs [home] [])"),
        ("x = a == b", "(assign x (binary == a b))"),
    ],
)
def test_ast(text, expected):
    assert tree(text) == expected


def errors_of(text: str) -> list[tuple[int, int, str]]:
    with pytest.raises(ErrorList) as info:
        parse(Source("t.mci", text))
    return [(*e.source.line_col(e.start), e.message) for e in info.value.errors]


@pytest.mark.parametrize(
    "text, line, col, message",
    [
        ("x = ", 1, 5, "expected a value after '=', found the end of the file"),
        ("x = 1 +", 1, 8, "expected a value, found the end of the file"),
        ("if x print 1", 1, 6, "expected '{' to open a block, found the keyword 'print'"),
        ("while true {\n print 1\n", 1, 12, "this block is never closed: expected '}' before the end of the file"),
        ("x = (1, 2)", 1, 7, "a value in parentheses cannot hold a list of values"),
        ("x = a < b < c", 1, 11, "comparisons cannot be chained"),
        ("f(1, 2)", 1, 4, "a value in parentheses cannot hold a list of values"),
        ("x = [1 2]", 1, 8, "expected ',' or ']' in the list opened at line 1, found the number 2"),
        ("servoON()", 1, 9, "empty parentheses: call commands and procedures without them"),
        ("print (1\nx = 2\nprint y", 2, 1, "expected ')' to close the '(' at line 1, found the name 'x'"),
        ("print 1 2", 1, 9, "expected the end of the statement (a new line or ';'), found the number 2"),
        ("else { }", 1, 1, "'else' without an 'if' before it"),
        ("}", 1, 1, "unexpected '}' with no block open"),
        ("def (a) { }", 1, 5, "expected the procedure's name, found '('"),
        ("def f(a b) { }", 1, 9, "expected ',' or ')' after a parameter, found the name 'b'"),
        ("for 1 in x { }", 1, 5, "expected the loop variable's name, found the number 1"),
        ("for q of x { }", 1, 7, "expected 'in', found the name 'of'"),
        ("include lib", 1, 9, "expected the file to include, as a string"),
        ("try x = 1", 1, 5, "'try' goes before a command, a procedure call or 'sync'"),
        ("getState -> 1", 1, 13, "expected a variable name after '->', found the number 1"),
        ("x = f(a = 1, 2)", 1, 14, "a positional argument cannot follow a named one"),
        ("x = p.+", 1, 7, "expected a field name after '.'"),
        ("wait", 1, 5, "'wait' needs the time to wait, in seconds"),
        ("x = p with 3", 1, 12, "expected a field name after 'with'"),
        ("= 3", 1, 1, "expected a statement, found '='"),
    ],
)
def test_syntax_errors(text, line, col, message):
    errors = errors_of(text)
    assert errors[0][:2] == (line, col), errors
    assert message in errors[0][2]


def test_every_syntax_error_of_a_file_is_reported():
    text = "x = \nprint 1 2\nif { }\ny = (1, 2)\nservoON\nz = ]\n"
    lines = [line for line, _, _ in errors_of(text)]
    assert lines == [1, 2, 3, 4, 6]


def test_an_unclosed_bracket_does_not_hide_the_next_lines():
    text = "print (1\nx = 2\nprint [3,\nprint 4 4\n"
    lines = [line for line, _, _ in errors_of(text)]
    assert lines == [2, 4]


def test_a_chain_of_with_applies_to_the_record():
    assert tree("x = p with z = 10 with x = 5") == "(assign x (with (with p [(keyword z 10)]) [(keyword x 5)]))"
    assert tree("x = p with z = (q with x = 1).z") == "(assign x (with p [(keyword z (field (with q [(keyword x 1)]) z))]))"


def test_long_flat_chains_count_as_nesting():
    errors = errors_of("x = " + " + ".join(["1"] * (MAX_NESTING + 10)))
    assert "nested too deeply" in errors[0][2]
    assert tree("x = " + " + ".join(["1"] * 100)).startswith("(assign x (binary +")


def test_a_broken_block_does_not_hide_the_next_statements():
    text = "def f() {\n x = = 1\n}\nprint (\n"
    lines = [line for line, _, _ in errors_of(text)]
    assert lines == [2, 5]


def test_nesting_has_a_clean_limit():
    deep = "x = " + "(" * (MAX_NESTING + 5) + "1" + ")" * (MAX_NESTING + 5)
    errors = errors_of(deep)
    assert "nested too deeply" in errors[0][2]
    ok = "x = " + "(" * 100 + "1" + ")" * 100
    assert tree(ok) == "(assign x 1)"


def test_an_open_bracket_at_the_end_is_marked_incomplete():
    for text in ("x = [1,", "def f() {", "print (1 +", "if a {\n print 1"):
        with pytest.raises(ErrorList) as info:
            parse(Source("<stdin>", text))
        assert info.value.errors[-1].at_eof, text
    with pytest.raises(ErrorList) as info:
        parse(Source("<stdin>", "x = "))
    assert not info.value.errors[0].at_eof


def _broken_names(text: str) -> frozenset[str]:
    program, errors = parse_recovering(Source("t.mci", text))
    assert errors
    return program.broken_names


def test_names_bound_in_nested_blocks_that_are_never_closed_are_all_noted():
    text = "if true {\n    a = 1\n    for i in [1] {\n        try getState -> s\n        b = 2\n        while true {\n"
    assert _broken_names(text) >= {"a", "i", "s", "b"}
    levels = 2 * MAX_NESTING  # past the nesting limit: the deepest statements are dropped one by one
    deep = "".join(f"if true {{\n    v{k} = 1\n" for k in range(levels))
    assert _broken_names(deep) == {f"v{k}" for k in range(levels)}
