"""The lexer: program text to tokens, driven by one compiled regular expression.

A token is (kind, value, start, end). Its kind is "NUMBER", "STRING", "IDENT",
"NEWLINE", "EOF", "ERROR" (bad text, already reported), a keyword ("while")
or an operator ("->"). A newline inside
( ) or [ ] is white space (LANGUAGE.md §2); runs of newlines give one
NEWLINE. Lexical errors (a stray character, an unterminated string, a bad
escape, a malformed number) are collected, and the bad text becomes one ERROR
token, so that the parser skips its statement quietly and still sees the rest
of the file.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from mciscript.errors import SYNTAX, MciError
from mciscript.source import Source

KEYWORDS = frozenset(
    "def return if elif else while repeat for in break continue try "
    "and or not true false with print wait sync assert include".split()
)


class Token(NamedTuple):
    kind: str
    value: object
    start: int
    end: int


_TOKEN_RE = re.compile(
    r"""
    (?P<space>[ \t\r\f\v]+)
  | (?P<comment>\#[^\n]*)
  | (?P<newline>\n)
  | (?P<number>(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][+-]?\d+)?)(?![A-Za-z0-9_.])
  | (?P<badnumber>(?:\d|\.\d)[A-Za-z0-9_.]*(?:(?<=[eE])[+-][A-Za-z0-9_.]*)?)  # (with an exponent's sign: 1e+)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<string>"[^"\\\n]*+(?:\\[^\n][^"\\\n]*+)*+")
  | (?P<badstring>"[^"\\\n]*+(?:\\[^\n][^"\\\n]*+)*+\\?)
  | (?P<singlequoted>'[^'\n]*'?)
  | (?P<op>->|==|!=|<=|>=|[-+*/%<>=()\[\]{},.;])
  | (?P<other>.)
    """,
    re.VERBOSE | re.DOTALL,
)

_ESCAPES = {"n": "\n", "t": "\t", '"': '"', "\\": "\\"}
_ESCAPE_RE = re.compile(r"\\(.)", re.DOTALL)
_OPENERS = {"(": 1, "[": 1, ")": -1, "]": -1}


def tokenize(source: Source) -> tuple[list[Token], list[MciError]]:
    """All tokens of a source, ending with EOF, and the lexical errors found."""
    text = source.text
    tokens: list[Token] = []
    errors: list[MciError] = []
    append = tokens.append
    depth = 0
    last_kind = "NEWLINE"  # no NEWLINE token at the very start
    for m in _TOKEN_RE.finditer(text):
        group = m.lastgroup
        if group == "space" or group == "comment":
            continue
        start, end = m.span()
        if group == "name":
            value = m.group()
            kind = value if value in KEYWORDS else "IDENT"
            append(Token(kind, value, start, end))
        elif group == "op":
            kind = m.group()
            if kind in _OPENERS:
                depth = max(0, depth + _OPENERS[kind])
            append(Token(kind, kind, start, end))
        elif group == "newline":
            if depth or last_kind == "NEWLINE":
                continue
            kind = "NEWLINE"
            append(Token(kind, "\n", start, end))
        elif group == "number":
            kind = "NUMBER"
            append(Token(kind, float(m.group()), start, end))
        elif group == "string":
            kind = "STRING"
            append(Token(kind, _unescape(m.group()[1:-1], source, start + 1, errors), start, end))
        else:
            errors.append(_lexical_error(group, m.group(), source, start, end))
            kind = "ERROR"  # the parser stops at it without a second message
            append(Token(kind, m.group(), start, end))
        last_kind = kind
    tokens.append(Token("EOF", None, len(text), len(text)))
    return tokens, errors


def _unescape(body: str, source: Source, offset: int, errors: list[MciError]) -> str:
    if "\\" not in body:
        return body

    def replace(m: re.Match) -> str:
        ch = m.group(1)
        if ch in _ESCAPES:
            return _ESCAPES[ch]
        errors.append(
            MciError(
                f"unknown escape '\\{ch}' in a string (use \\n \\t \\\" or \\\\)",
                source, offset + m.start(), offset + m.end(), SYNTAX,
            )
        )
        return ch

    return _ESCAPE_RE.sub(replace, body)


def _lexical_error(group: str | None, text: str, source: Source, start: int, end: int) -> MciError:
    if group == "badnumber":
        message = f"malformed number '{text}'"
    elif group == "badstring":
        message = "unterminated string: a string must end with \" on the same line"
    elif group == "singlequoted":
        message = "strings are written with double quotes: \"text\""
    elif not text.isprintable() or text.isspace():
        message = f"unexpected character U+{ord(text):04X}"
    else:
        message = f"unexpected character '{text}'"
    return MciError(message, source, start, end, SYNTAX)
