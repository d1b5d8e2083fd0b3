"""The parser: tokens to a syntax tree, by recursive descent.

Each parse function's docstring quotes the rule of grammar/mciscript.ebnf that
it implements (tests/test_grammar.py checks both ways). Binary operators are
parsed by precedence climbing in one function. On a syntax error the parser
records it and skips to the next statement boundary, so that one run reports
every syntax error of a file.
"""

from __future__ import annotations

from mciscript import ast
from mciscript.errors import SYNTAX, ErrorList, MciError, deep_recursion
from mciscript.lexer import Token, tokenize
from mciscript.source import Source

# How deeply expressions and blocks may nest (a documented limit, LANGUAGE.md).
MAX_NESTING = 400

# Binary operators: precedence, loosest first. `not` sits between `and` and
# the comparisons; comparisons do not chain.
_BINARY_PRECEDENCE = {
    "or": 1,
    "and": 2,
    "==": 4, "!=": 4, "<": 4, "<=": 4, ">": 4, ">=": 4,
    "+": 5, "-": 5,
    "*": 6, "/": 6, "%": 6,
}
_NOT_PRECEDENCE = 3
_COMPARISON_PRECEDENCE = 4

_EXPRESSION_STARTS = frozenset({"NUMBER", "STRING", "IDENT", "true", "false", "(", "[", "-", "not"})
_SEPARATORS = frozenset({"NEWLINE", ";"})
_STATEMENT_BOUNDARIES = frozenset({"NEWLINE", ";", "{", "}"})
_POSTFIX_STARTS = frozenset({".", "[", "(", "with"})


class _Abandon(Exception):
    """Raised after a syntax error is recorded, to unwind to the statement loop."""


class Parser:
    def __init__(self, source: Source):
        self.source = source
        self.tokens, self.errors = tokenize(source)
        self.i = 0
        self.tok: Token = self.tokens[0]
        self.depth = 0  # nesting of expressions and blocks
        self.open = 0  # brackets and blocks open at the current token
        self.broken_names: set[str] = set()
        self.broken_procedures: set[str] = set()
        self._noted: tuple[int, int, bool] | None = None  # the last statement noted as broken (first, last, saw '->')
        # False while parsing the value of a `with` field: a following `with` applies to the
        # whole record (`p with z = 1 with x = 2`), not to the value.
        self.with_allowed = True

    # ---- token helpers -----------------------------------------------------------

    def advance(self) -> Token:
        tok = self.tok
        self.i += 1
        self.tok = self.tokens[self.i] if self.i < len(self.tokens) else self.tokens[-1]
        return tok

    def peek(self, n: int = 1) -> Token:
        j = self.i + n
        return self.tokens[j] if j < len(self.tokens) else self.tokens[-1]

    def expect(self, kind: str, what: str | None = None) -> Token:
        if self.tok.kind != kind:
            self.fail(f"expected {what or repr(kind)}, found {describe(self.tok)}")
        return self.advance()

    def fail(self, message: str, start: int | None = None, end: int | None = None, at_eof: bool | None = None):
        tok = self.tok
        if tok.kind == "ERROR" and start is None:
            raise _Abandon  # the lexer has reported this token
        if at_eof is None:
            at_eof = tok.kind == "EOF" and self.open > 0 and start is None
        if start is None:
            start, end = tok.start, tok.end
        self.errors.append(MciError(message, self.source, start, end, SYNTAX, at_eof=at_eof))
        raise _Abandon

    def nest(self):
        self.depth += 1
        if self.depth > MAX_NESTING:
            self.fail(f"nested too deeply (more than {MAX_NESTING} levels of expressions or blocks)")

    def synchronize(self, inside_brackets: bool = False):
        """Skip to the end of the broken statement: a separator or a '}' at this block's level.
        Inside an unclosed bracket the lexer gives no NEWLINE, so a token that begins a new
        line ends the broken statement too."""
        braces = 0
        text = self.source.text
        while self.tok.kind != "EOF":
            kind = self.tok.kind
            if kind == "{":
                braces += 1
            elif kind == "}":
                if braces == 0:
                    return
                braces -= 1
            elif kind in _SEPARATORS and braces == 0:
                return
            previous = self.advance()
            if inside_brackets and braces == 0 and "\n" in text[previous.end:self.tok.start]:
                return  # the token begins a line after the error's

    # ---- program and statements --------------------------------------------------

    def parse_program(self) -> ast.Program:
        """program = statements EOF ;"""
        body = self.parse_statements(in_block=False)
        if self.tok.kind != "EOF":  # a stray '}' at top level
            self.errors.append(MciError(f"unexpected {describe(self.tok)}", self.source, self.tok.start, self.tok.end, SYNTAX))
        return ast.Program(self.source, body, frozenset(self.broken_names), frozenset(self.broken_procedures))

    def parse_statements(self, in_block: bool) -> list[ast.Node]:
        """statements = { separator } [ statement { separator { separator } statement } { separator } ] ;
        separator = NEWLINE | ";" ;"""
        body: list[ast.Node] = []
        while True:
            while self.tok.kind in _SEPARATORS:
                self.advance()
            kind = self.tok.kind
            if kind == "EOF" or kind == "}":
                if kind == "}" and not in_block:
                    self.errors.append(MciError("unexpected '}' with no block open", self.source, self.tok.start, self.tok.end, SYNTAX))
                    self.advance()
                    continue
                return body
            depth, open_, first = self.depth, self.open, self.i
            try:
                body.append(self.parse_statement())
                kind = self.tok.kind
                if kind not in _SEPARATORS and kind != "EOF" and not (kind == "}" and in_block):
                    self.fail(f"expected the end of the statement (a new line or ';'), found {describe(self.tok)}")
            except _Abandon:
                inside_brackets = self.open > open_
                self.depth, self.open = depth, open_
                self.synchronize(inside_brackets)
                self.note_broken_statement(first, self.i)

    def note_broken_statement(self, first: int, last: int):
        """Remember the names a statement dropped for a syntax error would have bound.

        Statements abandoned one inside the other (an error deep in nested blocks) are noted
        innermost first; each outer one skips the tokens of the one noted just before it, so
        that a file of thousands of unclosed blocks is not scanned once per level."""
        tokens = self.tokens
        if tokens[first].kind == "def" and tokens[first + 1].kind == "IDENT":
            self.broken_procedures.add(tokens[first + 1].value)
            self._noted = (first, last, False)
            return
        last = min(last, len(tokens) - 1)
        inner = self._noted
        if inner is not None and first <= inner[0] and inner[1] <= last:
            after_arrow = self._note_names(first, inner[0], False, first)
            after_arrow = self._note_names(inner[1], last, after_arrow or inner[2], first)
        else:
            after_arrow = self._note_names(first, last, False, first)
        self._noted = (first, last, after_arrow)

    def _note_names(self, lo: int, hi: int, after_arrow: bool, first: int) -> bool:
        """Note the names bound in tokens[lo:hi] of a statement starting at `first`; returns
        whether a '->' (whose targets follow) has been seen."""
        tokens = self.tokens
        for i in range(lo, hi):
            tok, nxt = tokens[i], tokens[i + 1]
            after_arrow = after_arrow or tok.kind == "->"
            starts_statement = i == first or tokens[i - 1].kind in _STATEMENT_BOUNDARIES
            if tok.kind == "IDENT" and nxt.kind == "=" and starts_statement:
                self.broken_names.add(tok.value)
            elif nxt.kind == "IDENT" and (tok.kind in ("->", "for") or (tok.kind == "," and after_arrow)):
                self.broken_names.add(nxt.value)
        return after_arrow

    def parse_block(self) -> list[ast.Node]:
        """block = "{" statements "}" ;"""
        if self.tok.kind != "{":
            self.fail(f"expected '{{' to open a block, found {describe(self.tok)}")
        opening = self.advance()
        self.nest()
        self.open += 1
        body = self.parse_statements(in_block=True)
        self.open -= 1
        self.depth -= 1
        if self.tok.kind == "EOF":  # point at the '{' that is never closed; the REPL asks for more
            self.fail("this block is never closed: expected '}' before the end of the file",
                      opening.start, opening.end, at_eof=True)
        if self.tok.kind != "}":
            self.fail(f"expected '}}' to close the block opened at line {self.source.line_col(opening.start)[0]}, found {describe(self.tok)}")
        self.advance()
        return body

    def parse_statement(self) -> ast.Node:
        """statement = def_stmt | if_stmt | while_stmt | repeat_stmt | for_stmt
              | try_stmt | print_stmt | wait_stmt | sync_stmt | assert_stmt
              | include_stmt | return_stmt | break_stmt | continue_stmt
              | assign_stmt | call_stmt ;"""
        kind = self.tok.kind
        method = _STATEMENT_PARSERS.get(kind)
        if method is not None:
            return method(self)
        if kind == "IDENT":
            if self.peek().kind == "=":
                return self.parse_assign_stmt()
            return self.parse_call_stmt(tried=False)
        if kind in ("elif", "else"):
            self.fail(f"'{kind}' without an 'if' before it")
        self.fail(f"expected a statement, found {describe(self.tok)}")

    def parse_def_stmt(self) -> ast.Def:
        """def_stmt = "def" IDENT "(" [ IDENT { "," IDENT } ] ")" block ;"""
        start = self.advance().start
        name = self.expect("IDENT", "the procedure's name")
        self.expect("(", "'(' and the parameter names")
        self.open += 1
        params: list[ast.Param] = []
        if self.tok.kind != ")":
            while True:
                p = self.expect("IDENT", "a parameter name")
                params.append(ast.Param(p.start, p.end, p.value))
                if self.tok.kind != ",":
                    break
                self.advance()
        self.expect(")", "',' or ')' after a parameter")
        self.open -= 1
        body = self.parse_block()
        return ast.Def(start, self.tokens[self.i - 1].end, name.value, name.start, params, body)

    def parse_if_stmt(self) -> ast.If:
        """if_stmt = "if" expr block { "elif" expr block } [ "else" block ] ;"""
        start = self.advance().start
        branches = [(self.parse_expr(), self.parse_block())]
        orelse = None
        while True:
            kind = self._kind_after_newlines()
            if kind == "elif":
                self._skip_newlines()
                self.advance()
                branches.append((self.parse_expr(), self.parse_block()))
            elif kind == "else":
                self._skip_newlines()
                self.advance()
                orelse = self.parse_block()
                break
            else:
                break
        return ast.If(start, self.tokens[self.i - 1].end, branches, orelse)

    def _kind_after_newlines(self) -> str:
        j = self.i
        while self.tokens[j].kind == "NEWLINE":
            j += 1
        return self.tokens[j].kind

    def _skip_newlines(self):
        while self.tok.kind == "NEWLINE":
            self.advance()

    def parse_while_stmt(self) -> ast.While:
        """while_stmt = "while" expr block ;"""
        start = self.advance().start
        cond = self.parse_expr()
        body = self.parse_block()
        return ast.While(start, self.tokens[self.i - 1].end, cond, body)

    def parse_repeat_stmt(self) -> ast.Repeat:
        """repeat_stmt = "repeat" expr block ;"""
        start = self.advance().start
        count = self.parse_expr()
        body = self.parse_block()
        return ast.Repeat(start, self.tokens[self.i - 1].end, count, body)

    def parse_for_stmt(self) -> ast.For:
        """for_stmt = "for" IDENT "in" expr block ;"""
        start = self.advance().start
        var = self.expect("IDENT", "the loop variable's name")
        self.expect("in", "'in'")
        iterable = self.parse_expr()
        body = self.parse_block()
        return ast.For(start, self.tokens[self.i - 1].end, ast.Target(var.start, var.end, var.value), iterable, body)

    def parse_try_stmt(self) -> ast.Node:
        """try_stmt = "try" ( sync_stmt | call_stmt ) ;"""
        start = self.advance().start
        if self.tok.kind == "sync":
            node = self.parse_sync_stmt(tried=True)
        elif self.tok.kind == "IDENT" and self.peek().kind != "=":
            node = self.parse_call_stmt(tried=True)
        else:
            self.fail(f"'try' goes before a command, a procedure call or 'sync', found {describe(self.tok)}")
        node.start = start
        return node

    def parse_print_stmt(self) -> ast.Print:
        """print_stmt = "print" [ expr { "," expr } ] ;"""
        start = self.advance().start
        values = self.parse_expr_list() if self.tok.kind in _EXPRESSION_STARTS else []
        return ast.Print(start, self.tokens[self.i - 1].end, values)

    def parse_wait_stmt(self) -> ast.Wait:
        """wait_stmt = "wait" expr ;"""
        start = self.advance().start
        if self.tok.kind not in _EXPRESSION_STARTS:
            self.fail(f"'wait' needs the time to wait, in seconds, found {describe(self.tok)}")
        seconds = self.parse_expr()
        return ast.Wait(start, seconds.end, seconds)

    def parse_sync_stmt(self, tried: bool = False) -> ast.Sync:
        """sync_stmt = "sync" [ expr ] ;"""
        start = self.advance().start
        timeout = self.parse_expr() if self.tok.kind in _EXPRESSION_STARTS else None
        return ast.Sync(start, self.tokens[self.i - 1].end, timeout, tried)

    def parse_assert_stmt(self) -> ast.Assert:
        """assert_stmt = "assert" expr [ "," expr ] ;"""
        start = self.advance().start
        cond = self.parse_expr()
        message = None
        if self.tok.kind == ",":
            self.advance()
            message = self.parse_expr()
        return ast.Assert(start, self.tokens[self.i - 1].end, cond, message)

    def parse_include_stmt(self) -> ast.Include:
        """include_stmt = "include" STRING ;"""
        start = self.advance().start
        path = self.expect("STRING", 'the file to include, as a string: include "file.mci"')
        return ast.Include(start, path.end, path.value)

    def parse_return_stmt(self) -> ast.Return:
        """return_stmt = "return" [ expr ] ;"""
        start = self.advance().start
        value = self.parse_expr() if self.tok.kind in _EXPRESSION_STARTS else None
        return ast.Return(start, self.tokens[self.i - 1].end, value)

    def parse_break_stmt(self) -> ast.Break:
        """break_stmt = "break" ;"""
        tok = self.advance()
        return ast.Break(tok.start, tok.end)

    def parse_continue_stmt(self) -> ast.Continue:
        """continue_stmt = "continue" ;"""
        tok = self.advance()
        return ast.Continue(tok.start, tok.end)

    def parse_assign_stmt(self) -> ast.Assign:
        """assign_stmt = IDENT "=" expr ;"""
        name = self.advance()
        self.advance()
        if self.tok.kind not in _EXPRESSION_STARTS:
            self.fail(f"expected a value after '=', found {describe(self.tok)}")
        value = self.parse_expr()
        return ast.Assign(name.start, value.end, name.value, value)

    def parse_call_stmt(self, tried: bool = False) -> ast.CallStmt:
        """call_stmt = IDENT [ expr { "," expr } ] [ "->" IDENT { "," IDENT } ] ;"""
        name = self.advance()
        args = self.parse_expr_list() if self.tok.kind in _EXPRESSION_STARTS else []
        targets: list[ast.Target] = []
        if self.tok.kind == "->":
            self.advance()
            while True:
                t = self.expect("IDENT", "a variable name after '->'")
                targets.append(ast.Target(t.start, t.end, t.value))
                if self.tok.kind != ",":
                    break
                self.advance()
        return ast.CallStmt(name.start, self.tokens[self.i - 1].end, name.value, args, targets, tried)

    def parse_expr_list(self) -> list[ast.Node]:
        values = [self.parse_expr()]
        while self.tok.kind == ",":
            self.advance()
            values.append(self.parse_expr())
        return values

    # ---- expressions ---------------------------------------------------------------

    def parse_expr(self, min_prec: int = 1) -> ast.Node:
        """expr = or_expr ;
        or_expr = and_expr { "or" and_expr } ;
        and_expr = not_expr { "and" not_expr } ;
        not_expr = "not" not_expr | comparison ;
        comparison = sum [ ( "==" | "!=" | "<" | "<=" | ">" | ">=" ) sum ] ;
        sum = product { ( "+" | "-" ) product } ;
        product = unary { ( "*" | "/" | "%" ) unary } ;"""
        self.nest()
        if self.tok.kind == "not" and min_prec <= _NOT_PRECEDENCE:
            tok = self.advance()
            operand = self.parse_expr(_NOT_PRECEDENCE)
            left: ast.Node = ast.Unary(tok.start, operand.end, "not", operand)
        else:
            left = self.parse_unary()
        precedence = _BINARY_PRECEDENCE
        chained = 0
        while True:
            op = self.tok.kind
            prec = precedence.get(op)
            if prec is None or prec < min_prec:
                break
            op_tok = self.advance()
            self.nest()  # the tree grows one level deeper with each operator of a chain
            chained += 1
            right = self.parse_expr(prec + 1)
            if prec == _COMPARISON_PRECEDENCE and precedence.get(self.tok.kind) == _COMPARISON_PRECEDENCE:
                self.fail("comparisons cannot be chained: write 'a < b and b < c'")
            left = ast.Binary(left.start, right.end, op, left, right, op_tok.start)
        self.depth -= 1 + chained
        return left

    def parse_unary(self) -> ast.Node:
        """unary = "-" unary | postfix ;"""
        if self.tok.kind != "-":
            return self.parse_postfix()
        tok = self.advance()
        self.nest()
        operand = self.parse_unary()
        self.depth -= 1
        if type(operand) is ast.Number:  # fold -3 into a literal
            return ast.Number(tok.start, operand.end, -operand.value)
        return ast.Unary(tok.start, operand.end, "-", operand)

    def parse_postfix(self) -> ast.Node:
        """postfix = primary { "." IDENT | "[" expr "]" | "(" [ arguments ] ")" | with_clause } ;"""
        node = self.parse_primary()
        depth = self.depth
        while True:
            kind = self.tok.kind
            if kind in _POSTFIX_STARTS:
                self.nest()  # each postfix operation nests the tree one level deeper
            if kind == ".":
                self.advance()
                name = self.expect("IDENT", "a field name after '.'")
                node = ast.Field(node.start, name.end, node, name.value, name.start)
            elif kind == "[":
                self.advance()
                self.open += 1
                index = self.parse_expr()
                self.expect("]", "']' after the index")
                self.open -= 1
                node = ast.Index(node.start, self.tokens[self.i - 1].end, node, index)
            elif kind == "(":
                node = self.parse_arguments(node)
            elif kind == "with" and self.with_allowed:
                node = self.parse_with_clause(node)
            else:
                self.depth = depth
                return node

    def parse_with_clause(self, obj: ast.Node) -> ast.With:
        """with_clause = "with" field_update { "," field_update } ;"""
        self.advance()
        updates = [self.parse_field_update()]
        while self.tok.kind == "," and self.peek().kind == "IDENT" and self.peek(2).kind == "=":
            self.advance()
            updates.append(self.parse_field_update())
        return ast.With(obj.start, updates[-1].end, obj, updates)

    def parse_field_update(self) -> ast.Keyword:
        """field_update = IDENT "=" expr ;"""
        name = self.expect("IDENT", "a field name after 'with'")
        self.expect("=", f"'=' after the field name '{name.value}'")
        saved, self.with_allowed = self.with_allowed, False
        value = self.parse_expr()
        self.with_allowed = saved
        return ast.Keyword(name.start, value.end, name.value, value)

    def parse_arguments(self, func: ast.Node) -> ast.Call:
        """arguments = argument { "," argument } [ "," ] ;"""
        self.advance()
        self.open += 1
        saved, self.with_allowed = self.with_allowed, True
        args: list[ast.Node] = []
        keywords: list[ast.Keyword] = []
        while self.tok.kind != ")":
            arg = self.parse_argument()
            if isinstance(arg, ast.Keyword):
                keywords.append(arg)
            elif keywords:
                self.fail("a positional argument cannot follow a named one", arg.start, arg.end)
            else:
                args.append(arg)
            if self.tok.kind != ",":
                break
            self.advance()
        self.expect(")", "',' or ')' in the argument list")
        self.open -= 1
        self.with_allowed = saved
        return ast.Call(func.start, self.tokens[self.i - 1].end, func, args, keywords)

    def parse_argument(self) -> ast.Node:
        """argument = [ IDENT "=" ] expr ;"""
        if self.tok.kind == "IDENT" and self.peek().kind == "=":
            name = self.advance()
            self.advance()
            value = self.parse_expr()
            return ast.Keyword(name.start, value.end, name.value, value)
        return self.parse_expr()

    def parse_primary(self) -> ast.Node:
        """primary = NUMBER | STRING | "true" | "false" | IDENT | "(" expr ")" | list ;"""
        tok = self.tok
        kind = tok.kind
        if kind == "NUMBER":
            self.advance()
            return ast.Number(tok.start, tok.end, tok.value)
        if kind == "IDENT":
            self.advance()
            return ast.Name(tok.start, tok.end, tok.value)
        if kind == "STRING":
            self.advance()
            return ast.String(tok.start, tok.end, tok.value)
        if kind == "true" or kind == "false":
            self.advance()
            return ast.Bool(tok.start, tok.end, kind == "true")
        if kind == "[":
            return self.parse_list()
        if kind == "(":
            opening = self.advance()
            if self.tok.kind == ")":
                self.fail("empty parentheses: call commands and procedures without them "
                          "('servoON', 'name arg, arg'); functions take their arguments inside: f(x)")
            self.open += 1
            saved, self.with_allowed = self.with_allowed, True
            inner = self.parse_expr()
            self.with_allowed = saved
            if self.tok.kind == ",":
                self.fail(
                    "a value in parentheses cannot hold a list of values: call commands and procedures "
                    "as 'name arg, arg' without parentheses, or write a list as [a, b]"
                )
            self.expect(")", f"')' to close the '(' at line {self.source.line_col(opening.start)[0]}")
            self.open -= 1
            return inner
        self.fail(f"expected a value, found {describe(tok)}")

    def parse_list(self) -> ast.ListExpr:
        """list = "[" [ expr { "," expr } [ "," ] ] "]" ;"""
        start = self.advance().start
        self.open += 1
        saved, self.with_allowed = self.with_allowed, True
        items: list[ast.Node] = []
        while self.tok.kind != "]":
            items.append(self.parse_expr())
            if self.tok.kind != ",":
                break
            self.advance()
        self.expect("]", f"',' or ']' in the list opened at line {self.source.line_col(start)[0]}")
        self.open -= 1
        self.with_allowed = saved
        return ast.ListExpr(start, self.tokens[self.i - 1].end, items)


_STATEMENT_PARSERS = {
    "def": Parser.parse_def_stmt,
    "if": Parser.parse_if_stmt,
    "while": Parser.parse_while_stmt,
    "repeat": Parser.parse_repeat_stmt,
    "for": Parser.parse_for_stmt,
    "try": Parser.parse_try_stmt,
    "print": Parser.parse_print_stmt,
    "wait": Parser.parse_wait_stmt,
    "sync": Parser.parse_sync_stmt,
    "assert": Parser.parse_assert_stmt,
    "include": Parser.parse_include_stmt,
    "return": Parser.parse_return_stmt,
    "break": Parser.parse_break_stmt,
    "continue": Parser.parse_continue_stmt,
}


def describe(tok: Token) -> str:
    """A token as an error message names it."""
    kind = tok.kind
    if kind == "EOF":
        return "the end of the file"
    if kind == "NEWLINE":
        return "the end of the line"
    if kind == "IDENT":
        return f"the name '{tok.value}'"
    if kind == "NUMBER":
        return f"the number {tok.value:g}"
    if kind == "STRING":
        return "a string"
    if kind.isalpha():
        return f"the keyword '{kind}'"
    return f"'{kind}'"


def parse_recovering(source: Source) -> tuple[ast.Program, list[MciError]]:
    """Parse a whole source: the tree of the statements that parsed, and every syntax error found."""
    parser = Parser(source)
    with deep_recursion():
        program = parser.parse_program()
    parser.errors.sort(key=lambda e: e.start)
    return program, parser.errors


def parse_echo(source: Source) -> ast.Program | None:
    """The REPL's echo: a source that is one expression and nothing else (`p`, `q[1] + 2`) as a
    program that prints its value; None when the source is anything else."""
    parser = Parser(source)
    while parser.tok.kind in _SEPARATORS:
        parser.advance()
    if parser.errors or parser.tok.kind == "EOF":
        return None
    try:
        with deep_recursion():
            expr = parser.parse_expr()
    except (_Abandon, RecursionError):
        return None
    while parser.tok.kind in _SEPARATORS:
        parser.advance()
    if parser.errors or parser.tok.kind != "EOF":
        return None
    return ast.Program(source, [ast.Print(expr.start, expr.end, [expr], echo=True)])


def parse(source: Source) -> ast.Program:
    """Parse a whole source; raise ErrorList with every syntax error found."""
    program, errors = parse_recovering(source)
    if errors:
        raise ErrorList(errors)
    return program
