"""Reading program files: the main file and, transitively, every file it includes.

Paths in `include "x.mci"` are relative to the including file. A missing
file or an include cycle is an error at the include statement; syntax errors
of every file are collected, so that `mci check` reports them all.
"""

from __future__ import annotations

import os

from mciscript import ast
from mciscript.errors import STATIC, SYNTAX, ErrorList, MciError
from mciscript.parser import parse_recovering
from mciscript.source import Source

# The largest program file read, and how deeply includes may nest: documented limits.
MAX_FILE_BYTES = 16 * 1024 * 1024
MAX_INCLUDE_DEPTH = 100


def decode(name: str, data: bytes) -> Source:
    """Program text from bytes; raise ErrorList(syntax error at the bad byte) when not UTF-8."""
    try:
        return Source(name, data.decode("utf-8-sig"))  # a byte-order mark is not part of the program
    except UnicodeDecodeError as e:
        prefix = data[: e.start].decode("utf-8", errors="replace")
        rest = data.decode("utf-8", errors="replace")
        source = Source(name, rest)
        raise ErrorList([MciError(f"the file is not UTF-8 text (byte 0x{data[e.start]:02x})", source, len(prefix), None, SYNTAX)]) from None


def read_source(path: str) -> Source:
    """Read a program file (OSError for the caller to report)."""
    with open(path, "rb") as f:
        data = f.read(MAX_FILE_BYTES + 1)  # bounded: a pipe or /dev/zero has no size to trust
    if len(data) > MAX_FILE_BYTES:
        raise OSError(f"the file is larger than the limit of {MAX_FILE_BYTES} bytes")
    return decode(path, data)


def load_program(source: Source, directory: str) -> tuple[ast.Program, list[MciError]]:
    """Parse a source and every file it includes: the trees of what parsed, and every error found.

    An include that cannot be read is left with `program = None`."""
    loader = _Loader()
    program = loader.load(source, directory, ())
    return program, loader.errors


class _Loader:
    def __init__(self):
        self.errors: list[MciError] = []
        self.parsed: dict[str, ast.Program | None] = {}

    def load(self, source: Source, directory: str, stack: tuple[str, ...]) -> ast.Program:
        """stack: the real paths of the files that include this one, outermost first."""
        program, errors = parse_recovering(source)
        self.errors.extend(errors)
        here = (*stack, os.path.realpath(source.name))
        for node in _includes(program.body):
            self.resolve(node, source, directory, here)
        return program

    def resolve(self, node: ast.Include, source: Source, directory: str, stack: tuple[str, ...]) -> None:
        if "\0" in node.path:  # the operating system cannot take it (found by fuzzing)
            shown = node.path.replace("\0", "\\0")
            self.errors.append(MciError(f"cannot include '{shown}': a file name cannot contain a NUL character",
                                        source, node.start, node.end, STATIC))
            return
        path = os.path.normpath(os.path.join(directory, node.path))
        key = os.path.realpath(path)
        if len(stack) >= MAX_INCLUDE_DEPTH:
            self.errors.append(MciError(f"includes nest more than {MAX_INCLUDE_DEPTH} files deep", source, node.start, node.end, STATIC))
            return
        if key in stack:
            cycle = (*stack[stack.index(key):], key)
            chain = " -> ".join(os.path.basename(p) for p in cycle)
            self.errors.append(MciError(f"include cycle: {chain}", source, node.start, node.end, STATIC))
            return
        if key in self.parsed:  # included before, elsewhere: parse it once
            node.program = self.parsed[key]
            return
        if os.path.isdir(path):
            self.errors.append(MciError(f"cannot include '{node.path}': it is a folder ({path})", source, node.start, node.end, STATIC))
            return
        if os.path.exists(path) and not os.path.isfile(path):  # a FIFO would wait for a writer for ever
            self.errors.append(MciError(f"cannot include '{node.path}': not a regular file ({path})", source, node.start, node.end, STATIC))
            return
        try:
            included = read_source(path)
        except ErrorList as e:
            self.errors.extend(e.errors)
            return
        except OSError as e:
            reason = "no such file" if isinstance(e, FileNotFoundError) else (e.strerror or str(e).split(": ")[-1])
            self.errors.append(MciError(f"cannot include '{node.path}': {reason} ({path})", source, node.start, node.end, STATIC))
            return
        node.program = self.load(included, os.path.dirname(path), stack)
        self.parsed[key] = node.program


def included_files(program: ast.Program) -> list[str]:
    """The paths of every file the program includes, directly or not (each once)."""
    found: dict[str, None] = {}

    def walk(p: ast.Program) -> None:
        for node in _includes(p.body):
            if node.program is not None and node.program.source.name not in found:
                found[node.program.source.name] = None
                walk(node.program)

    walk(program)
    return list(found)


def _includes(body: list[ast.Node]):
    """The include statements at the top level of a file (the checker refuses them elsewhere)."""
    return [node for node in body if type(node) is ast.Include]
