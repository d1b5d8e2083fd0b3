"""Interpreter semantics: values, operators, scope, procedures, control flow, try/rc, and run-time errors."""

from __future__ import annotations

import pytest

from mciscript.errors import MciError
from tests.helpers import run


def out(text: str) -> list[str]:
    return run(text).splitlines()


def runtime_error(text: str) -> tuple[int, int, str]:
    with pytest.raises(MciError) as info:
        run(text)
    e = info.value
    return (*e.source.line_col(e.start), e.message)


@pytest.mark.parametrize(
    "expr, printed",
    [
        ("1 + 2 * 3", "7"),
        ("(1 + 2) * 3", "9"),
        ("7 % 3", "1"),
        ("-7 % 3", "2"),
        ("10 / 4", "2.5"),
        ("1 / 3", "0.333"),
        ("2 / 3", "0.667"),
        ("-0.0001", "0"),
        ("0.1 + 0.2", "0.3"),
        ("1e20", "1e+20"),
        ("1e15 - 1", "999999999999999"),
        ("1 < 2 and 2 < 3", "true"),
        ("not 1 == 1 or true", "true"),
        ("1 != 2", "true"),
        ("[1, 2] == [1, 2]", "true"),
        ("[1, 2] == [1, 2, 3]", "false"),
        ("1 == true", "false"),
        ('"a" + "b"', "ab"),
        ('"abc" < "abd"', "true"),
        ("[1, 2, 3] + [10, 20, 30]", "[11, 22, 33]"),
        ("[1, 2] - [1, 1]", "[0, 1]"),
        ("[1, 2] * 3", "[3, 6]"),
        ("2 * [1, 2]", "[2, 4]"),
        ("[3, 6] / 3", "[1, 2]"),
        ("-[1, -2]", "[-1, 2]"),
        ("len([1, 2, 3])", "3"),
        ('len("hello")', "5"),
        ("range(3)", "[0, 1, 2]"),
        ("range(1, 7, 2)", "[1, 3, 5]"),
        ("range(3, 0, -1)", "[3, 2, 1]"),
        ("min(3, 1, 2)", "1"),
        ("max([3, 1, 2])", "3"),
        ("abs(-2.5)", "2.5"),
        ("round(2.5)", "2"),
        ("round(3.5)", "4"),
        ("round(1.23456, 2)", "1.23"),
        ("sqrt(16)", "4"),
        ("sin(30)", "0.5"),
        ("cos(60)", "0.5"),
        ("tan(45)", "1"),
        ("asin(1)", "90"),
        ("acos(0)", "90"),
        ("atan2(1, 1)", "45"),
        ('str(1.5) + "mm"', "1.5mm"),
        ("str([1, 2])", "[1, 2]"),
        ('["a", 1]', '["a", 1]'),
        ("OK", "OK"),
        ("VALUE_ERR.id", "-3"),
        ("NOT_IMPLEMENTED.id", "-6"),
        ("free", "free"),
        ("limit(-700, 700)", "limit(-700, 700)"),
        ("limit(1, 2).upper", "2"),
        ("speed(250, 90)", "speed(250, 90)"),
        ("speed(250, 90) with rotation = 45", "speed(250, 45)"),
        ("limit(0, 1) with lower = -1", "limit(-1, 1)"),
        ("pose(400, 0, 300, 180, 0, 0)", "pose(400, 0, 300, 180, 0, 0, elbow=free, flag=0)"),
        ("pose(400, 0, 300, 180, 0, 0, elbow = 0, flag = 0)", "pose(400, 0, 300, 180, 0, 0, elbow=0, flag=0)"),
        ("pose(1, 2, 3, 10, 20, 30).yaw", "30"),
        ("pose(1, 2, 3, 10, 20, 30).elbow", "free"),
        ("pose(1, 2, 3, 0, 0, 0, flag = 5).structFlag", "5"),
        ("pose(1, 2, 3, 0, 0, 0) with elbow = 30", "pose(1, 2, 3, 0, 0, 0, elbow=30, flag=0)"),
        ("pose(1, 2, 3, 0, 0, 0) with z = 10, yaw = 90", "pose(1, 2, 10, 0, 0, 90, elbow=free, flag=0)"),
        ("frame(1, 2, 3, 10, 20, 30)", "frame(1, 2, 3, 10, 20, 30)"),
        ("frame(0, 0, 0, 190, 0, 0)", "frame(0, 0, 0, -170, 0, 0)"),
        ("frame(0, 0, 0, 0, 0, -180)", "frame(0, 0, 0, 0, 0, 180)"),
        ("frame(0, 0, 0, 0, 100, 0)", "frame(0, 0, 0, 180, 80, 180)"),
        ("frame(10, 0, 0, 0, 0, 90) * frame(10, 0, 0, 0, 0, 0)", "frame(10, 10, 0, 0, 0, 90)"),
        ("frame(1, 2, 3, 10, 20, 30) * inv(frame(1, 2, 3, 10, 20, 30))", "frame(0, 0, 0, 0, 0, 0)"),
        ("inv(frame(100, 0, 0, 0, 0, 90))", "frame(0, 100, 0, 0, 0, -90)"),
        ("frame(0, 0, 100, 0, 0, 0) * pose(10, 0, 0, 0, 0, 0, elbow = 5)", "pose(10, 0, 100, 0, 0, 0, elbow=5, flag=0)"),
        ("frame(1, 2, 3, 0, 0, 0)[1][3]", "2"),
        ("HgMatrix([[1, 0, 0, 5], [0, 1, 0, 6], [0, 0, 1, 7]])", "frame(5, 6, 7, 0, 0, 0)"),
        ("CarPosWithElbow(frame(1, 2, 3, 0, 0, 0), 10, 2)", "pose(1, 2, 3, 0, 0, 0, elbow=10, flag=2)"),
        ("CarPosWithElbow(frame(1, 2, 3, 0, 0, 0), free, 0).carPos", "frame(1, 2, 3, 0, 0, 0)"),
    ],
)
def test_expressions(expr, printed):
    assert out(f"print {expr}") == [printed]


def test_print_separates_values_by_one_space_and_prints_an_empty_line():
    assert out('print "a", 1, true\nprint') == ["a 1 true", ""]


def test_procedures_have_local_scope_and_read_globals():
    program = """
g = 10
def f(a) {
    b = a + g
    return b
}
f 5 -> r
print r, f(1)
b = 1
print b
"""
    assert out(program) == ["15 11", "1"]


def test_recursion():
    program = """
def fact(n) {
    if n <= 1 { return 1 }
    return n * fact(n - 1)
}
print fact(10)
"""
    assert out(program) == ["3628800"]


def test_a_procedure_without_return_value_gives_ok():
    assert out("def f() { x = 1 }\nf -> r\nprint r, rc") == ["OK OK"]


def test_try_sets_rc_and_goes_on():
    program = """
try setSpeedJoint 150
print rc.id
print rc.comment
print rc == VALUE_ERR, rc == OK
setSpeedJoint 20
print rc
"""
    assert out(program) == ["-3", "speed ratio 150 is outside 1..100", "true false", "OK"]


def test_a_procedure_returning_a_non_ok_code_aborts_unless_tried():
    program = """
def careful(r) {
    try setSpeedJoint r
    return rc
}
try careful 500
print rc.name
careful 500
print "not reached"
"""
    line, col, message = runtime_error(program)
    assert (line, message.split(":")[0]) == (8, "procedure careful returned VALUE_ERR")
    assert "speed ratio 500 is outside 1..100" in message


def test_command_outputs_bind_only_on_ok():
    program = """
getSoftLimitCartesian -> x, y, z
print x, z.upper
getMinAccelTimeJoint -> t
print t
"""
    assert out(program) == ["limit(-855, 855) 1190", "0.1"]


def test_loops_and_branches():
    program = """
for i in range(6) {
    if i == 1 { continue }
    elif i == 4 { break }
    else { print i }
}
n = 0
repeat 3 { n = n + 1 }
while true { n = n * 2; if n > 20 { break } }
print n
"""
    assert out(program) == ["0", "2", "3", "24"]


def test_return_from_inside_loops():
    program = """
def first_over(l, v) {
    for x in l {
        while true { if x > v { return x }; break }
    }
    return -1
}
print first_over([1, 5, 9], 4), first_over([1], 4)
"""
    assert out(program) == ["5 -1"]


def test_values_are_immutable():
    program = """
a = [1, 2]
b = a
a = a + [1, 1]
print a, b
p = pose(1, 2, 3, 0, 0, 0)
q = p with x = 9
print p.x, q.x
"""
    assert out(program) == ["[2, 3] [1, 2]", "1 9"]


@pytest.mark.parametrize(
    "program, line, col, message",
    [
        ("x = 1 / 0", 1, 7, "division by zero"),
        ("x = 5 % 0", 1, 7, "modulo by zero"),
        ("x = [1, 2] + [1]", 1, 12, "'+' needs lists of the same length, got 2 and 1 elements"),
        ('x = "a" + 1', 1, 9, "'+' joins two strings, not a string and a number"),
        ("x = [1, 2][2]", 1, 12, "index 2 is out of range (valid: 0..1)"),
        ("x = [1, 2][0.5]", 1, 12, "an index must be a whole number, not 0.5"),
        ("x = 1\nif x { }", 2, 4, "the condition of 'if' must be true or false, not a number"),
        ("x = 1\nwhile x { }", 2, 7, "the condition of 'while' must be true or false, not a number"),
        ("x = 1 and true", 1, 5, "'and' needs true or false on both sides, not a number"),
        ("x = sqrt(-1)", 1, 10, "sqrt of a negative number (-1)"),
        ("x = asin(2)", 1, 10, "asin takes a number from -1 to 1, not 2"),
        ("x = pose(1, 2, 3, 0, 0, 0).lower", 1, 28, "a CarPosWithElbow has no field 'lower'"),
        ("x = 1\ny = x.x", 2, 7, "a number has no fields"),
        ("x = 1 < \"a\"", 1, 7, "'<' compares two numbers or two strings, not a number and a string"),
        ("assert 1 == 2", 1, 1, "assertion failed: 1 == 2"),
        ('assert false, "custom"', 1, 1, "assertion failed: custom"),
        ("setSpeedJoint 150", 1, 1, "setSpeedJoint returned VALUE_ERR: speed ratio 150 is outside 1..100"),
        ("x = \"a\"\nsetSpeedJoint x", 2, 1, "setSpeedJoint returned VALUE_ERR: spdRatio must be a whole number, not a string"),
        ("setSpeedJoint 50.5", 1, 1, "spdRatio must be a whole number, not 50.5"),
        ("movePTPJointAbs [0, 0, 0, 0, 0, 0, 0]", 1, 1, "movePTPJointAbs returned NOT_SV_ON_ERR: servo is off"),
        ("wait -1", 1, 6, "wait takes a time in seconds (a number from 0 up), not -1"),
        ("repeat 1.5 { }", 1, 8, "repeat takes a whole number of times from 0 up, not 1.5"),
        ("def f(n) { return f(n + 1) }\nx = f(0)", 1, 19, "procedure calls nested more than 1000 deep"),
        ("x = range(0.5)", 1, 11, "range takes whole numbers, not 0.5"),
        ("x = range(1, 2, 1e-300)", 1, 17, "range takes whole numbers, not 1e-300"),
        ("x = pose(1, 2, 3, 0, 0, 0, flag = -1)", 1, 35, "a structFlag is a whole number from 0 to 4294967295, not -1"),
        ("x = frame(1, 2, 3, 0, 0, \"a\")", 1, 26, "frame: yaw must be a number, not a string"),
    ],
)
def test_runtime_errors(program, line, col, message):
    got = runtime_error(program)
    assert got[:2] == (line, col), got
    assert message in got[2], got


def test_a_global_is_readable_from_a_procedure_defined_before_it_is_set():
    assert out("def f() { return y }\ny = 7\nprint f()") == ["7"]


def test_a_local_read_before_assignment_is_an_error_at_the_read():
    program = "def f() {\n print y\n y = 2\n}\nf"
    assert runtime_error(program) == (2, 8, "variable 'y' is not set yet")
    shadowing = "y = 1\ndef f() {\n print y\n y = 2\n}\nf"
    assert runtime_error(shadowing) == (
        3, 8, "variable 'y' is local to procedure 'f' (which assigns it) and is not set yet; "
              "a procedure reads globals but cannot change them")


def test_trace_prints_one_line_per_call_with_time_line_and_result():
    program = "servoON\nwait 0.25\ntry setSpeedJoint 150\ngetState -> s\n"
    lines = run(program, trace=True).splitlines()
    assert lines == [
        "[  0.000] L1 servoON -> OK",
        "[  0.000] L2 wait 0.25",
        '[  0.250] L3 setSpeedJoint 150 -> VALUE_ERR "speed ratio 150 is outside 1..100"',
        "[  0.250] L4 getState -> OK",
    ]


def test_include_runs_another_file_here(tmp_path):
    (tmp_path / "_lib.mci").write_text('def twice(x) { return 2 * x }\nlimit_x = 5\nprint "lib"\n')
    main = tmp_path / "main.mci"
    main.write_text('print "before"\ninclude "_lib.mci"\nprint twice(limit_x)\n')
    from mciscript.cli import main as mci
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    assert mci(["run", str(main)], stdout, stderr) == 0, stderr.getvalue()
    assert stdout.getvalue().splitlines() == ["before", "lib", "10"]


@pytest.mark.parametrize(
    "program, message",
    [
        ("print frame(0, 0, 0, 1e999, 0, 0)", "frame: roll must be a finite angle, not inf"),
        ("x = 1e308 * 10\nprint pose(0, 0, 0, x, 0, 0)", "pose: roll must be a finite angle, not inf"),
        ("print pose(0, 0, 0, 0, 0, 0) with yaw = 1e999", "field 'yaw' must be a finite angle, not inf"),
        ("print range(1e19)", "range of 1e+19 numbers is more than the limit of 10,000,000"),
        ("print range(-1e308, 1e308)", "range of more than 1e+308 numbers is more than the limit of 10,000,000"),
        ("print range(12345678)", "range of 12,345,678 numbers is more than the limit of 10,000,000"),
        ("print range(-1e300, 0, 1e299)", "range of 10 numbers"),
    ],
)
def test_extreme_numbers_give_located_errors(program, message):
    if "range of 10 numbers" in message:  # a valid range with huge bounds
        assert out(program) == ["[-1e+300, -9e+299, -8e+299, -7e+299, -6e+299, -5e+299, -4e+299, -3e+299, -2e+299, -1e+299]"]
        return
    assert message in runtime_error(program)[2]


def test_arithmetic_on_infinity_follows_ieee():
    assert out("x = 1e308 * 10\nprint x % 3, x - x, -x, x == x") == ["nan nan -inf true"]


def test_equality_of_a_value_with_itself_is_fast_on_shared_structure():
    assert out("x = []\nrepeat 60 { x = [x, x] }\nprint x == x") == ["true"]


def test_a_list_too_deep_to_show_is_an_error_at_the_call_that_shows_it():
    program = "x = []\nrepeat 40000 { x = [x] }\nprint 1\nprint str(x)\n"
    assert runtime_error(program) == (4, 11, "str: the list is nested too deeply to show")


def test_a_multi_line_assert_prints_its_condition_on_one_line():
    assert runtime_error("x = 1\nassert (x ==\n   2)")[2] == "assertion failed: x == 2"


def test_a_huge_ulong_is_refused_with_a_short_comment():
    assert out("try setSpeedJoint 1e300\nprint rc") == ['VALUE_ERR "spdRatio must be a whole number from 0 to 4294967295, not 1e+300"']


@pytest.mark.parametrize(
    "program, message",
    [
        ('x = [1, "a"] * 2', "'*' works element-wise on lists of numbers only, and this list holds a string"),
        ("x = 2 * [[1], 2]", "'*' works element-wise on lists of numbers only, and this list holds a list"),
        ('x = [1, "a"] / 2', "'/' works element-wise on lists of numbers only, and this list holds a string"),
        ('x = [1, 2] * "a"', "'*' cannot multiply a list by a string"),
    ],
)
def test_a_list_that_is_not_all_numbers_is_named_as_such_by_an_element_wise_operator(program, message):
    assert message in runtime_error(program)[2]


@pytest.mark.parametrize("value, why", [
    ("range(2000000)", "the list is too large to print (more than 1,000,000 elements, nested ones counted)"),
    ("deep", "the list is nested too deeply to show"),
])
def test_an_assert_whose_message_cannot_be_shown_still_fails_with_its_condition(value, why):
    program = f"deep = [1]\nrepeat 100000 {{\n    deep = [deep]\n}}\nassert 1 > 2, {value}\n"
    assert runtime_error(program) == (5, 1, f"assertion failed: 1 > 2; its message cannot be shown: {why}")


def test_printing_a_list_nested_too_deeply_is_an_error_that_says_so():
    program = "deep = [1]\nrepeat 100000 {\n    deep = [deep]\n}\nprint deep\n"
    assert runtime_error(program) == (5, 1, "the list is nested too deeply to show")
