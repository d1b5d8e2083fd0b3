"""The one error type of mciscript, and how an error is shown to the user.

Every error a user can cause (syntax, static check, run time, backend) is an
MciError with a message and, where it has one, a place in a source. It is
printed as LANGUAGE.md §6 says:

    FILE:LINE:COL: error: MESSAGE
        the source line
        ^
"""

from __future__ import annotations

import contextlib
import sys
import unicodedata

from mciscript.source import Source

# Exit codes (LANGUAGE.md §6).
EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_USAGE = 2
EXIT_STATIC = 3
EXIT_BACKEND = 4
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # SIGTERM: 128 + 15

SYNTAX = "syntax"
STATIC = "static"
RUNTIME = "runtime"
BACKEND = "backend"

_EXIT_BY_KIND = {SYNTAX: EXIT_STATIC, STATIC: EXIT_STATIC, RUNTIME: EXIT_RUNTIME, BACKEND: EXIT_BACKEND}


class MciError(Exception):
    """An error with a message and an optional place (source, start offset, end offset)."""

    def __init__(
        self,
        message: str,
        source: Source | None = None,
        start: int = 0,
        end: int | None = None,
        kind: str = RUNTIME,
        at_eof: bool = False,
    ):
        super().__init__(message)
        self.message = message
        self.source = source
        self.start = start
        self.end = start + 1 if end is None else end
        self.kind = kind
        # A syntax error at the end of input while a bracket or block is open:
        # the REPL reads another line instead of reporting it.
        self.at_eof = at_eof

    @property
    def exit_code(self) -> int:
        return _EXIT_BY_KIND[self.kind]

    def location(self) -> str:
        if self.source is None:
            return ""
        line, col = self.source.line_col(self.start)
        return f"{self.source.name}:{line}:{col}"

    def format(self) -> str:
        """The error as the user sees it: located header, source line, caret."""
        message = visible(self.message, keep="\n\t")  # (it may quote the program's strings)
        if self.source is None:
            return f"error: {message}"
        line, col = self.source.line_col(self.start)
        text = visible(self.source.line_text(line))
        caret_pad = "".join("\t" if ch == "\t" else " " for ch in text[: col - 1])
        return f"{visible(self.source.name)}:{line}:{col}: error: {message}\n    {text}\n    {caret_pad}^"

    def __str__(self) -> str:
        return self.format()


def visible(text: str, keep: str = "\t") -> str:
    """A source line (or a message, a file name) safe to show on a terminal, one character for one
    so that the caret still points right: control characters but those in keep as their Unicode
    pictures (ESC as U+241B), other characters that do not print (bidirectional overrides, C1
    controls) as U+FFFD."""
    if text.isprintable():
        return text
    return "".join(_shown(ch, keep) for ch in text)


def _shown(ch: str, keep: str) -> str:
    if ch.isprintable() or ch in keep or unicodedata.category(ch) == "Zs":  # (a no-break or ideographic space)
        return ch
    if ord(ch) < 0x20:
        return chr(0x2400 + ord(ch))
    return "\u2421" if ch == "\x7f" else "\ufffd"


class BackendError(Exception):
    """What moves the arm failed: it would not start, or stopped working (exit code 4).
    Raised by backends and the robot model; every layer above may catch it."""


class ErrorList(Exception):
    """Several errors of one pass (the parser and the checker report them all)."""

    def __init__(self, errors: list[MciError]):
        super().__init__(f"{len(errors)} errors")
        self.errors = errors

    @property
    def exit_code(self) -> int:
        return EXIT_STATIC


# Python frames that nesting up to the documented limits needs (parser, compiler, interpreter).
RECURSION_LIMIT = 30_000


@contextlib.contextmanager
def deep_recursion():
    """Raise Python's recursion limit for a deeply nested program, and restore it after."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, RECURSION_LIMIT))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)
