"""The syntax tree of a program. Every node carries its span: start and end offsets into its source.

`dump(node)` gives a compact s-expression of a tree, which the parser tests
compare against.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from mciscript.source import Source


@dataclass(slots=True, eq=False)
class Node:
    start: int
    end: int


# ---- expressions -------------------------------------------------------------


@dataclass(slots=True, eq=False)
class Number(Node):
    value: float


@dataclass(slots=True, eq=False)
class String(Node):
    value: str


@dataclass(slots=True, eq=False)
class Bool(Node):
    value: bool


@dataclass(slots=True, eq=False)
class Name(Node):
    name: str


@dataclass(slots=True, eq=False)
class ListExpr(Node):
    items: list[Node]


@dataclass(slots=True, eq=False)
class Unary(Node):
    op: str  # "-" or "not"
    operand: Node


@dataclass(slots=True, eq=False)
class Binary(Node):
    op: str  # "or" "and" "==" "!=" "<" "<=" ">" ">=" "+" "-" "*" "/" "%"
    left: Node
    right: Node
    op_start: int  # where the operator is, for errors


@dataclass(slots=True, eq=False)
class Field(Node):
    obj: Node
    name: str
    name_start: int


@dataclass(slots=True, eq=False)
class Index(Node):
    obj: Node
    index: Node


@dataclass(slots=True, eq=False)
class Keyword(Node):
    """A named argument `name = value` in a call."""

    name: str
    value: Node


@dataclass(slots=True, eq=False)
class Call(Node):
    func: Node
    args: list[Node]
    keywords: list[Keyword]


@dataclass(slots=True, eq=False)
class With(Node):
    obj: Node
    updates: list[Keyword]


# ---- statements --------------------------------------------------------------


@dataclass(slots=True, eq=False)
class Assign(Node):
    name: str
    value: Node


@dataclass(slots=True, eq=False)
class Target(Node):
    name: str


@dataclass(slots=True, eq=False)
class CallStmt(Node):
    name: str
    args: list[Node]
    targets: list[Target]
    tried: bool


@dataclass(slots=True, eq=False)
class Print(Node):
    values: list[Node]
    echo: bool = False  # the REPL's echo of a bare expression: shown as it would be written (strings quoted)


@dataclass(slots=True, eq=False)
class Wait(Node):
    seconds: Node


@dataclass(slots=True, eq=False)
class Sync(Node):
    timeout: Node | None
    tried: bool


@dataclass(slots=True, eq=False)
class Assert(Node):
    condition: Node
    message: Node | None


@dataclass(slots=True, eq=False)
class Include(Node):
    path: str
    program: Program | None = None  # filled in when the file is loaded


@dataclass(slots=True, eq=False)
class Return(Node):
    value: Node | None


@dataclass(slots=True, eq=False)
class Break(Node):
    pass


@dataclass(slots=True, eq=False)
class Continue(Node):
    pass


@dataclass(slots=True, eq=False)
class If(Node):
    branches: list[tuple[Node, list[Node]]]  # (condition, body) for if and each elif
    orelse: list[Node] | None


@dataclass(slots=True, eq=False)
class While(Node):
    condition: Node
    body: list[Node]


@dataclass(slots=True, eq=False)
class Repeat(Node):
    count: Node
    body: list[Node]


@dataclass(slots=True, eq=False)
class For(Node):
    var: Target
    iterable: Node
    body: list[Node]


@dataclass(slots=True, eq=False)
class Param(Node):
    name: str


@dataclass(slots=True, eq=False)
class Def(Node):
    name: str
    name_start: int
    params: list[Param]
    body: list[Node]


@dataclass(slots=True, eq=False)
class Program:
    source: Source
    body: list[Node]
    # Names that statements dropped for a syntax error would have bound: the
    # checker does not call them unknown, so one mistake is reported once.
    broken_names: frozenset[str] = frozenset()
    broken_procedures: frozenset[str] = frozenset()


# ---- dump ----------------------------------------------------------------------

_SKIP = {"start", "end", "op_start", "name_start", "program", "tried", "source", "echo"}


def dump(node: object) -> str:
    """A compact s-expression of a tree: `(call movePTPJointAbs (list 0 (- 45)))`."""
    if isinstance(node, Program):
        return " ".join(dump(s) for s in node.body)
    if isinstance(node, list):
        return "[" + " ".join(dump(n) for n in node) + "]"
    if isinstance(node, tuple):
        return "(" + " ".join(dump(n) for n in node) + ")"
    if node is None:
        return "_"
    if isinstance(node, float):
        return str(int(node)) if node.is_integer() and abs(node) < 1e15 else repr(node)
    if isinstance(node, str):
        return node
    if isinstance(node, bool):
        return "true" if node else "false"
    if isinstance(node, Number):
        return dump(node.value)
    if isinstance(node, Bool):
        return "true" if node.value else "false"
    if isinstance(node, String):
        return '"' + node.value + '"'
    if isinstance(node, (Name, Target, Param)):
        return node.name
    head = type(node).__name__.lower()
    if getattr(node, "tried", False):
        head = "try-" + head
    parts = [dump(getattr(node, f.name)) for f in fields(node) if f.name not in _SKIP]
    return "(" + " ".join([head, *parts]) + ")"
