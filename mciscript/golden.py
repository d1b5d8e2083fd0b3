"""Golden-output tests (LANGUAGE.md §8): a program states its expected output in comments.

    print 1 + 1            # expect: 2
    # expect error: VALUE_ERR
    # expect exit: 1
    # mci: --trace --robot xarm6     (on the first lines: options for `mci run`)

A NAME.out file beside NAME.mci holds the whole expected stdout instead of
`# expect:` lines; `--update` rewrites it from a real run. Each program runs
in-process through `mci run`, from its own folder, so that error locations
read `NAME.mci:LINE:COL` wherever the tests are started from. Files whose
name starts with `_` are libraries for `include` and are not run.

A program that cannot be tested as written (an unreadable file or .out file,
a malformed expectation, an option a golden test refuses) is a failure of that
program alone: the runner goes on with the next one.
"""

from __future__ import annotations

import contextlib
import difflib
import io
import os
import re
import shlex
import stat
from dataclasses import dataclass, field
from typing import TextIO

from mciscript.loader import MAX_FILE_BYTES

# Matched against a line's comment (the text from a '#' outside a string literal).
_EXPECT = re.compile(r"#\s*expect:\s?(.*)$")
_EXPECT_ERROR = re.compile(r"#\s*expect error:\s?(.*?)\s*$")
_EXPECT_EXIT = re.compile(r"#\s*expect exit:\s*(.*?)\s*$")
_OPTIONS = re.compile(r"^\s*#\s*mci:\s?(.*?)\s*$")

# `mci run` options a golden test refuses, with the reason (their argparse names).
_REFUSED_OPTIONS = {
    "gui": "it needs a display and paces the run to the wall clock",
    "realtime": "it paces the run to the wall clock, so the run is slow and its times vary",
    "record": "a golden test writes no files; it compares stdout, stderr and the exit code",
    "plot": "a golden test writes no files; it compares stdout, stderr and the exit code",
    "snapshot": "a golden test writes no files; it compares stdout, stderr and the exit code",
    "movie": "a golden test writes no files; it compares stdout, stderr and the exit code",
}


class ExpectationError(Exception):
    """A golden program cannot be tested as written: its file, its .out file, an expectation or an option."""


@dataclass
class Expectation:
    stdout: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    exit_code: int | None = None
    options: list[str] = field(default_factory=list)
    out_file: str | None = None

    @property
    def expected_exit(self) -> int:
        if self.exit_code is not None:
            return self.exit_code
        return 1 if self.errors else 0


@dataclass
class Result:
    path: str
    passed: bool
    problems: list[str]
    stdout: str
    stderr: str
    exit_code: int


def read_expectation(path: str) -> Expectation:
    lines = read_text(path, encoding="utf-8-sig").split("\n")  # a byte-order mark, as `mci run` reads it
    exp = Expectation()
    exit_line = None
    in_header = True
    for number, line in enumerate(lines, start=1):
        line = line.rstrip("\r")
        stripped = line.strip()
        if in_header:
            m = _OPTIONS.match(line)
            if m:
                try:
                    exp.options.extend(shlex.split(m.group(1)))
                except ValueError as e:
                    raise ExpectationError(f"line {number}: the '# mci:' options cannot be read: {e}") from None
                continue
            if stripped and not stripped.startswith("#"):
                in_header = False
        line = comment_of(line)
        if not line:
            continue
        m = _EXPECT_ERROR.search(line)
        if m:
            exp.errors.append(_error_text(m.group(1), number))
            continue
        m = _EXPECT_EXIT.search(line)
        if m:
            if exit_line is not None:
                raise ExpectationError(f"line {number}: a second '# expect exit:' (the first is on line {exit_line})")
            exp.exit_code, exit_line = _exit_code(m.group(1), number), number
            continue
        m = _EXPECT.search(line)
        if m:
            exp.stdout.append(m.group(1))
    out = os.path.splitext(path)[0] + ".out"
    if os.path.lexists(out):  # a dangling link too: reading it says what is wrong
        exp.out_file = out
    return exp


def _error_text(text: str, number: int) -> str:
    if not text:  # every stderr contains the empty text: the test would pass for any error
        raise ExpectationError(f"line {number}: '# expect error:' needs the text to find in stderr")
    return text


def _exit_code(text: str, number: int) -> int:
    if not re.fullmatch(r"\d{1,3}", text) or int(text) > 255:
        shown = text if len(text) <= 20 else text[:20] + "..."
        raise ExpectationError(f"line {number}: '# expect exit: {shown}' can never match: "
                               "an exit code is a whole number 0..255")
    return int(text)


def comment_of(line: str) -> str:
    """The comment of a program line: from the first '#' that is not inside a string."""
    in_string = escaped = False
    for i, ch in enumerate(line):
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch == "#":
            return line[i:]
    return ""


def read_text(path: str, encoding: str = "utf-8") -> str:
    """A program or .out file's text, read with the loader's size limit; ExpectationError says what is wrong."""
    require_regular_file(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ExpectationError(f"cannot read {path}: {e.strerror or e}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ExpectationError(f"{path} is larger than the limit of {MAX_FILE_BYTES} bytes")
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as e:
        raise ExpectationError(f"{path} is not UTF-8 text (byte 0x{data[e.start]:02x})") from None


def require_regular_file(path: str) -> None:
    """Refuse a folder, and a FIFO or device: reading one could block forever or never end."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ExpectationError(f"cannot read {path}: no such file") from None
    except OSError as e:
        raise ExpectationError(f"cannot read {path}: {e.strerror or e}") from None
    if stat.S_ISDIR(mode):
        raise ExpectationError(f"{path} is a folder")
    if not stat.S_ISREG(mode):
        raise ExpectationError(f"{path} is not a regular file")


def check_options(options: list[str], name: str) -> None:
    """Refuse '# mci:' options that name a program file, or that a golden test cannot use (_REFUSED_OPTIONS).

    name: the program's file name, which the runner passes to `mci run` after the options."""
    parsed, extras = _parse_run_options(options, name)
    if parsed is None:
        return  # --help, --version or a usage error: the run itself reports it
    if parsed.file != name or name in extras:
        named = parsed.file if parsed.file != name else name
        raise ExpectationError(f"the '# mci:' options may not name a program file ({named}): "
                               f"`mci test` runs {name} itself")
    for option, reason in _REFUSED_OPTIONS.items():
        if getattr(parsed, option, None):
            raise ExpectationError(f"the '# mci:' option --{option} cannot be used in a golden test: {reason}")


def _parse_run_options(options: list[str], name: str):
    """The namespace and the unrecognised words of `mci run OPTIONS NAME`, as `mci run` reads them
    (abbreviations and --opt=value included); (None, []) when they cannot be parsed."""
    from mciscript.cli import UsageError, _Exit, build_parser

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # --help and --version print
            parsed, extras = build_parser().parse_known_args(["run", *options, name])
    except (UsageError, _Exit):
        return None, []
    return parsed, extras


@contextlib.contextmanager
def _in_directory(path: str):
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


def run_program(path: str, options: list[str]) -> tuple[int, str, str]:
    """Run one program through `mci run` in-process, from its own folder."""
    from mciscript.cli import main

    out, err = io.StringIO(), io.StringIO()
    folder, name = os.path.split(os.path.abspath(path))
    with _in_directory(folder):
        code = main(["run", *options, name], stdout=out, stderr=err)
    return code, out.getvalue(), err.getvalue()


def run_golden(path: str, update: bool = False) -> Result:
    try:
        exp = read_expectation(path)
        check_options(exp.options, os.path.basename(path))
        expected = exp.stdout if exp.out_file is None else _read_out_file(exp.out_file, update)
    except ExpectationError as e:
        return Result(path, False, [str(e)], "", "", -1)
    code, stdout, stderr = run_program(path, exp.options)
    problems: list[str] = []
    if exp.out_file is not None and update:
        problems.extend(_rewrite_out_file(exp.out_file, stdout))
        expected = stdout.splitlines()
    label = "# expect: lines" if exp.out_file is None else os.path.basename(exp.out_file)
    actual = stdout.splitlines()
    if actual != expected:
        diff = difflib.unified_diff(expected, actual, f"expected ({label})", "actual stdout", lineterm="")
        problems.append("stdout differs:\n" + "\n".join(diff))
    if code != exp.expected_exit:
        problems.append(f"exit code {code}, expected {exp.expected_exit}")
    for text in exp.errors:
        if text not in stderr:
            problems.append(f"stderr does not contain: {text}")
    if problems and stderr:
        problems.append("stderr:\n" + stderr.rstrip())
    return Result(path, not problems, problems, stdout, stderr, code)


def _read_out_file(out_file: str, update: bool) -> list[str]:
    """The expected stdout lines of a .out file. With --update the file is only checked to be one
    that can be rewritten (writing to a FIFO would block) and the run's stdout is expected."""
    if update:
        require_regular_file(out_file)
        return []
    return read_text(out_file).splitlines()


def _rewrite_out_file(out_file: str, stdout: str) -> list[str]:
    """Write the run's stdout to the .out file: no problems, or the one saying why it cannot be written."""
    try:
        with open(out_file, "w", encoding="utf-8") as f:
            f.write(stdout)
    except OSError as e:
        return [f"cannot write {out_file}: {e.strerror or e}"]
    return []


def find_programs(paths: list[str]) -> list[str]:
    found: list[str] = []
    for path in paths:
        if os.path.isdir(path):
            for folder, dirs, files in os.walk(path):
                dirs.sort()
                found.extend(os.path.join(folder, f) for f in sorted(files) if _is_test_program(f))
        else:
            found.append(path)
    return found


def _is_test_program(filename: str) -> bool:
    return filename.endswith(".mci") and not filename.startswith("_")


def run_tests(paths: list[str], update: bool, verbose: bool, stdout: TextIO) -> int:
    """`mci test`: one line per program, the problems of each failure, then 'N passed, N failed'."""
    from mciscript.cli import UsageError

    missing = [p for p in paths if not os.path.exists(p)]
    if missing:
        raise UsageError(f"mci: no such file or folder: {missing[0]}")
    programs = find_programs(paths)
    if not programs:  # (a wrong folder would pass with nothing tested)
        raise UsageError(f"mci: no programs to test in {', '.join(paths)} (.mci files whose name does not start with _)")
    passed = failed = 0
    for path in programs:
        result = run_golden(path, update=update)
        if result.passed:
            passed += 1
            stdout.write(f"PASS {path}\n")
        else:
            failed += 1
            stdout.write(f"FAIL {path}\n")
            for problem in result.problems:
                stdout.write(_indent(problem if verbose else _shorten(problem)) + "\n")
    stdout.write(f"{passed} passed, {failed} failed\n")
    return 1 if failed else 0


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.split("\n"))


def _shorten(text: str, limit: int = 40) -> str:
    lines = text.split("\n")
    if len(lines) <= limit:
        return text
    return "\n".join(lines[:limit] + [f"... ({len(lines) - limit} more lines; use --verbose)"])
