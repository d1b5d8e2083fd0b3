"""The interpreter: runs a checked program against a controller and a clock.

It walks the syntax tree once, turning every node into a Python closure, and
then runs the closures (a closure-compiling tree walker: no bytecode, and the
tree's structure is the program's structure). Statements return None, or a
signal for break, continue and return. The interpreter talks to the arm only
through the controller's MCI methods (mciscript.controller.protocol), to time
only through the clock, and to the user only through the output stream it is
given.
"""

from __future__ import annotations

import math
from typing import Callable, TextIO

from mciscript import ast
from mciscript import values as V
from mciscript.builtins import BUILTINS, CONSTANTS, ArgError
from mciscript.checker import Resolution
from mciscript.commands import COMMANDS
from mciscript.controller.clock import TimeLimitReached
from mciscript.errors import BACKEND, RUNTIME, BackendError, MciError, deep_recursion, visible
from mciscript.marshal import MarshalError, from_mci, to_mci
from mciscript.mcitypes import OK, RID_OK, VALUE_ERR, HgMatrix, ReturnId
from mciscript.source import Source

# How deeply procedure calls may nest, and the longest single wait: documented limits.
MAX_CALL_DEPTH = 1000
MAX_WAIT = 3600.0  # s
# Under --step-budget, work on long lists counts too: a step for each this many elements that a
# built-in, an operator or print goes through (a loop of range(10000000) is slow, not endless).
ELEMENTS_PER_STEP = 10_000

_BREAK = "break"
_CONTINUE = "continue"
_RETURN = "return"
_RETURN_SLOT = "\0return"  # the key of a procedure's return value in its locals

Env = dict
Expr = Callable[[Env], object]
Stmt = Callable[[Env], object]


class Abort(MciError):
    """A run-time abort (a failed call, assertion or type error): exit code 1."""


class _Context:
    """What compiling one body needs: its source and, in a procedure, its local names."""

    __slots__ = ("source", "local_names", "procedure")

    def __init__(self, source: Source, local_names: frozenset[str] | None, procedure: str = ""):
        self.source = source
        self.local_names = local_names
        self.procedure = procedure


class Interpreter:
    def __init__(self, controller, clock, output: TextIO, trace: bool = False, step_budget: int | None = None,
                 on_call=None):
        self.controller = controller
        self.on_call = on_call  # on_call(command, line, result) after every MCI command (for recording)
        self.clock = clock
        self.output = output
        self.trace = trace
        self.globals: Env = {}
        self.procedures: dict[str, Procedure] = {}
        self.rc: ReturnId = RID_OK
        self.depth = 0
        self.steps = 0
        self.step_budget = step_budget if step_budget is not None else math.inf
        self.where: tuple[Source, int] | None = None  # the statement running now, for interrupts
        self.last_command: tuple[Source, int] | None = None  # the last MCI command of this run
        self._compiled_includes: dict[int, Stmt] = {}

    # ---- entry points --------------------------------------------------------------------

    def run(self, program: ast.Program, resolution: Resolution) -> None:
        """Run a checked program (or one REPL input) in the interpreter's global scope."""
        with deep_recursion():
            try:
                self.define_procedures(resolution)
                body = self.compile_body(program.body, _Context(program.source, None))
                self.last_command = None
                body(self.globals)
                # What comes after the end (the queued motion finishing) is the last command's doing.
                self.where = self.last_command or self.where
            except RecursionError as e:
                raise self.too_deep(e) from None

    def define_procedures(self, resolution: Resolution) -> None:
        for name, node in resolution.procedures.items():
            existing = self.procedures.get(name)
            if existing is not None and existing.node is node:
                continue
            proc = Procedure(name, node, resolution.proc_sources[name], resolution.locals[name])
            self.procedures[name] = proc
        for proc in self.procedures.values():
            if proc.body is None:
                proc.body = self.compile_body(proc.node.body, _Context(proc.source, proc.local_names, proc.name))

    def too_deep(self, e: RecursionError) -> Abort:
        """A located error for a program that nests deeper than Python's stack allows:
        the innermost node being compiled or run, found in the traceback's closures."""
        message = "the program nests too deeply for the interpreter (deep recursion in nested expressions or blocks)"
        tb, found = e.__traceback__, None
        while tb is not None:
            local = tb.tb_frame.f_locals
            node, ctx = local.get("node"), local.get("ctx")
            if isinstance(node, ast.Node) and isinstance(ctx, _Context):
                found = (ctx, node)
            tb = tb.tb_next
        if found is not None:
            return self.error(found[0], found[1], message)
        source, start = self.where if self.where else (None, 0)
        return Abort(message, source, start, None, RUNTIME)

    def location_text(self) -> str:
        if self.where is None:
            return ""
        source, start = self.where
        line, _ = source.line_col(start)
        return f"{visible(source.name)}:{line}"  # (a file name with control characters shown harmlessly)

    # ---- errors ---------------------------------------------------------------------------------

    @staticmethod
    def error(ctx: _Context, node_or_start, message: str, end: int | None = None) -> Abort:
        if isinstance(node_or_start, int):
            return Abort(message, ctx.source, node_or_start, end, RUNTIME)
        return Abort(message, ctx.source, node_or_start.start, node_or_start.end, RUNTIME)

    # ---- statements -------------------------------------------------------------------------------

    def compile_body(self, body: list[ast.Node], ctx: _Context) -> Stmt:
        """The statements of a block, each marking itself as the one running now (self.where) first,
        so that Ctrl-C names the statement it stopped, also after a call or a wait elsewhere."""
        compiled = ((self.compile_stmt(node, ctx), (ctx.source, node.start)) for node in body)
        stmts = tuple((f, where) for f, where in compiled if f is not None)
        if not stmts:
            return lambda env: None
        if len(stmts) == 1:
            (stmt, where), = stmts

            def run_one(env):
                self.where = where
                return stmt(env)

            return run_one

        def run_body(env):
            for stmt, where in stmts:
                self.where = where
                signal = stmt(env)
                if signal is not None:
                    return signal
            return None

        return run_body

    def compile_stmt(self, node: ast.Node, ctx: _Context) -> Stmt | None:
        return getattr(self, "stmt_" + type(node).__name__)(node, ctx)

    def stmt_Def(self, node: ast.Def, ctx: _Context):
        return None  # procedures are defined before the program runs

    def stmt_Assign(self, node: ast.Assign, ctx: _Context):
        value = self.compile_expr(node.value, ctx)
        name = node.name  # in a procedure every assigned name is local, so env is the right scope

        def assign(env):
            env[name] = value(env)

        return assign

    def stmt_Print(self, node: ast.Print, ctx: _Context):
        parts = tuple(self.compile_expr(v, ctx) for v in node.values)
        write = self.output.write
        fmt = V.repr_value if node.echo else V.format_value

        def print_(env):
            try:
                values = [p(env) for p in parts]
                self.charge(ctx, node, *values)
                text = " ".join([fmt(v) for v in values])
            except V.OpError as e:
                raise self.error(ctx, node, str(e)) from None
            write(text + "\n")

        return print_

    def stmt_Wait(self, node: ast.Wait, ctx: _Context):
        seconds = self.compile_expr(node.seconds, ctx)
        clock, where = self.clock, (ctx.source, node.start)

        def wait(env):
            t = seconds(env)
            if type(t) is not float or not (0.0 <= t < math.inf):
                shown = V.format_value(t) if type(t) is float else V.a_type_name(t)
                raise self.error(ctx, node.seconds, f"wait takes a time in seconds (a number from 0 up), not {shown}")
            if t > MAX_WAIT:
                raise self.error(ctx, node.seconds, f"wait {V.format_number(t)} is longer than the limit of {V.format_number(MAX_WAIT)} s")
            self.where = where
            self.trace_line(node, ctx, f"wait {V.format_number(t)}")
            try:
                clock.wait(t)
            except TimeLimitReached as e:
                raise self.error(ctx, node, str(e)) from None

        return wait

    def stmt_Sync(self, node: ast.Sync, ctx: _Context):
        timeout = self.compile_expr(node.timeout, ctx) if node.timeout is not None else None
        clock, tried, where = self.clock, node.tried, (ctx.source, node.start)

        def sync(env):
            limit = None
            if timeout is not None:
                limit = timeout(env)
                if type(limit) is not float or not (0.0 <= limit < math.inf):
                    shown = V.format_value(limit) if type(limit) is float else V.a_type_name(limit)
                    raise self.error(ctx, node.timeout, f"the timeout of sync is a number of seconds from 0 up, not {shown}")
                limit = min(limit, MAX_WAIT)
            self.where = where
            try:
                rid = clock.sync(limit)
            except TimeLimitReached as e:
                raise self.error(ctx, node, str(e)) from None
            self.rc = rid
            self.trace_line(node, ctx, "sync" + (f" {V.format_number(limit)}" if limit is not None else ""), rid)
            if rid.id != OK and not tried:
                raise self.error(ctx, node, f"sync returned {_result_text(rid)}")

        return sync

    def stmt_Assert(self, node: ast.Assert, ctx: _Context):
        condition = self.compile_expr(node.condition, ctx)
        message = self.compile_expr(node.message, ctx) if node.message is not None else None
        text = " ".join(ctx.source.text[node.condition.start:node.condition.end].split())

        def assert_(env):
            ok = condition(env)
            if ok is True:
                return
            if ok is not False:
                raise self.error(ctx, node.condition, f"assert needs a condition (true or false), not {V.a_type_name(ok)}")
            detail = text
            if message is not None:
                try:
                    detail = V.format_value(message(env))
                except V.OpError as e:  # (a list too large or too deep to show)
                    detail = f"{text}; its message cannot be shown: {e}"
            raise self.error(ctx, node, f"assertion failed: {detail}")

        return assert_

    def stmt_Include(self, node: ast.Include, ctx: _Context):
        program = node.program
        key = id(program)
        body = self._compiled_includes.get(key)
        if body is None:
            body = self.compile_body(program.body, _Context(program.source, None))
            self._compiled_includes[key] = body
        return body

    def stmt_Return(self, node: ast.Return, ctx: _Context):
        value = self.compile_expr(node.value, ctx) if node.value is not None else None

        def return_(env):
            env[_RETURN_SLOT] = value(env) if value is not None else RID_OK
            return _RETURN

        return return_

    def stmt_Break(self, node: ast.Break, ctx: _Context):
        return lambda env: _BREAK

    def stmt_Continue(self, node: ast.Continue, ctx: _Context):
        return lambda env: _CONTINUE

    def stmt_If(self, node: ast.If, ctx: _Context):
        branches = tuple(
            (self.compile_condition(c, ctx, "the condition of 'if'" if i == 0 else "the condition of 'elif'"), self.compile_body(b, ctx))
            for i, (c, b) in enumerate(node.branches)
        )
        orelse = self.compile_body(node.orelse, ctx) if node.orelse is not None else None

        def if_(env):
            for condition, body in branches:
                if condition(env):
                    return body(env)
            if orelse is not None:
                return orelse(env)
            return None

        return if_

    def compile_condition(self, node: ast.Node, ctx: _Context, what: str) -> Expr:
        value = self.compile_expr(node, ctx)

        def condition(env):
            v = value(env)
            if v is True or v is False:
                return v
            raise self.error(ctx, node, f"{what} must be true or false, not {V.a_type_name(v)}")

        return condition

    def charge(self, ctx: _Context, node: ast.Node, *values):
        """Count the list elements in `values` against the step budget (ELEMENTS_PER_STEP)."""
        if self.step_budget == math.inf:
            return
        work = sum(len(v) for v in values if type(v) is tuple)
        if work >= ELEMENTS_PER_STEP:
            self.steps += work // ELEMENTS_PER_STEP
            if self.steps > self.step_budget:
                raise self._list_budget_error(ctx, node)

    def _list_budget_error(self, ctx: _Context, node: ast.Node) -> MciError:
        return self.error(ctx, node, f"the step budget of {self.step_budget} loop iterations and calls is used up "
                                     f"(long lists count too: a step per {ELEMENTS_PER_STEP:,} elements)")

    def _lists_equal(self, ctx: _Context, node: ast.Node, a: tuple, b: tuple) -> bool:
        """a == b for two lists, the elements compared (nested ones as often as they are) counted
        against the step budget as charge counts them: a list holding another twice at each
        level is quick to build and exponentially long to compare."""
        budget = self.step_budget
        # (the most elements that leave the steps within the budget)
        limit = math.inf if budget == math.inf else (budget - self.steps + 1) * ELEMENTS_PER_STEP - 1
        try:
            same, work = V.lists_equal(a, b, limit)
        except V.TooMuchWork:
            self.steps = budget + 1
            raise self._list_budget_error(ctx, node) from None
        if budget != math.inf:
            self.steps += work // ELEMENTS_PER_STEP
        return same

    def _loop_step(self, where):
        self.where = where
        self.steps += 1
        if self.steps > self.step_budget:
            source, start = where
            raise Abort(f"the step budget of {self.step_budget} loop iterations and calls is used up", source, start, None, RUNTIME)

    def stmt_While(self, node: ast.While, ctx: _Context):
        condition = self.compile_condition(node.condition, ctx, "the condition of 'while'")
        body = self.compile_body(node.body, ctx)
        where, step = (ctx.source, node.start), self._loop_step

        def while_(env):
            while condition(env):
                step(where)
                signal = body(env)
                if signal is not None:
                    if signal is _BREAK:
                        break
                    if signal is _RETURN:
                        return signal
            return None

        return while_

    def stmt_Repeat(self, node: ast.Repeat, ctx: _Context):
        count = self.compile_expr(node.count, ctx)
        body = self.compile_body(node.body, ctx)
        where, step = (ctx.source, node.start), self._loop_step

        def repeat(env):
            n = count(env)
            if type(n) is not float or not n.is_integer() or n < 0:
                shown = V.format_value(n) if type(n) is float else V.a_type_name(n)
                raise self.error(ctx, node.count, f"repeat takes a whole number of times from 0 up, not {shown}")
            for _ in range(int(n)):
                step(where)
                signal = body(env)
                if signal is not None:
                    if signal is _BREAK:
                        break
                    if signal is _RETURN:
                        return signal
            return None

        return repeat

    def stmt_For(self, node: ast.For, ctx: _Context):
        iterable = self.compile_expr(node.iterable, ctx)
        body = self.compile_body(node.body, ctx)
        name = node.var.name
        where, step = (ctx.source, node.start), self._loop_step

        def for_(env):
            items = iterable(env)
            if type(items) is not tuple:
                raise self.error(ctx, node.iterable, f"'for' goes over a list, not {V.a_type_name(items)}")
            for item in items:
                step(where)
                env[name] = item
                signal = body(env)
                if signal is not None:
                    if signal is _BREAK:
                        break
                    if signal is _RETURN:
                        return signal
            return None

        return for_

    def stmt_CallStmt(self, node: ast.CallStmt, ctx: _Context):
        args = tuple(self.compile_expr(a, ctx) for a in node.args)
        targets = tuple(t.name for t in node.targets)
        if node.name in COMMANDS:
            return self.compile_command(node, ctx, args, targets)
        return self.compile_procedure_call(node, ctx, args, targets)

    def compile_command(self, node: ast.CallStmt, ctx: _Context, args: tuple, targets: tuple):
        command = COMMANDS[node.name]
        method = getattr(self.controller, command.name)
        inputs = tuple((p.type, p.name) for p in command.inputs)
        out_types = tuple(p.type for p in command.outputs)
        tried, where = node.tried, (ctx.source, node.start)
        line = ctx.source.line_col(node.start)[0]

        def call(env):
            values = [a(env) for a in args]
            self.where = self.last_command = where
            converted = []
            rid = None
            for value, (mci_type, name) in zip(values, inputs):
                try:
                    converted.append(to_mci(value, mci_type, name))
                except MarshalError as e:
                    rid = ReturnId(VALUE_ERR, str(e))
                    break
            outs = ()
            if rid is None:
                try:
                    result = method(*converted)
                except BackendError as e:
                    raise MciError(f"{command.name}: {e}", ctx.source, node.start, node.end, BACKEND) from None
                if out_types:
                    rid, outs = result[0], result[1:]
                else:
                    rid = result
            self.rc = rid
            if self.on_call is not None:
                self.on_call(command.name, line, rid)
            if self.trace:
                self.trace_line(node, ctx, _call_text(command.name, values), rid)
            if rid.id == OK:
                for name, value, mci_type in zip(targets, outs, out_types):
                    env[name] = from_mci(value, mci_type)
            elif not tried:
                raise self.error(ctx, node, f"{command.name} returned {_result_text(rid)}")

        return call

    def compile_procedure_call(self, node: ast.CallStmt, ctx: _Context, args: tuple, targets: tuple):
        name = node.name
        tried, where = node.tried, (ctx.source, node.start)
        target = targets[0] if targets else None

        def call(env):
            values = [a(env) for a in args]
            self.where = where
            result = self.invoke(name, values, ctx, node)
            rid = result if type(result) is ReturnId else RID_OK
            self.rc = rid
            if self.trace:
                self.trace_line(node, ctx, _call_text(name, values), rid)
            if target is not None:
                env[target] = result
            if rid.id != OK and not tried:
                raise self.error(ctx, node, f"procedure {name} returned {_result_text(rid)}")

        return call

    def invoke(self, name: str, values: list, ctx: _Context, node: ast.Node) -> object:
        proc = self.procedures[name]
        if self.depth >= MAX_CALL_DEPTH:
            raise self.error(ctx, node, f"procedure calls nested more than {MAX_CALL_DEPTH} deep (endless recursion?)")
        self.steps += 1
        if self.steps > self.step_budget:
            raise self.error(ctx, node, f"the step budget of {self.step_budget} loop iterations and calls is used up")
        env = dict(zip(proc.params, values))
        caller = self.where
        self.depth += 1
        try:
            signal = proc.body(env)
        finally:
            self.depth -= 1
        self.where = caller  # back in the caller's statement (an error or Ctrl-C inside keeps the inner one)
        return env[_RETURN_SLOT] if signal is _RETURN else RID_OK

    def trace_line(self, node: ast.Node, ctx: _Context, text: str, rid: ReturnId | None = None) -> None:
        if not self.trace:
            return
        line = ctx.source.line_col(node.start)[0]
        result = f" -> {V.repr_value(rid)}" if rid is not None else ""
        self.output.write(f"[{self.clock.now():7.3f}] L{line} {text}{result}\n")

    # ---- expressions ----------------------------------------------------------------------------------

    def compile_expr(self, node: ast.Node, ctx: _Context) -> Expr:
        return getattr(self, "expr_" + type(node).__name__)(node, ctx)

    def expr_Number(self, node: ast.Number, ctx: _Context):
        value = node.value
        return lambda env: value

    expr_String = expr_Bool = expr_Number

    def expr_ListExpr(self, node: ast.ListExpr, ctx: _Context):
        items = tuple(self.compile_expr(i, ctx) for i in node.items)
        if all(type(i) in (ast.Number, ast.String, ast.Bool) for i in node.items):
            constant = tuple(i.value for i in node.items)
            return lambda env: constant
        return lambda env: tuple([f(env) for f in items])

    def expr_Name(self, node: ast.Name, ctx: _Context):
        name = node.name
        if name == "rc":
            return lambda env: self.rc
        if name in CONSTANTS:
            value = CONSTANTS[name]
            return lambda env: value
        local = ctx.local_names is not None and name in ctx.local_names
        g = self.globals

        def not_set():
            if local and name in g:
                return self.error(ctx, node, f"variable '{name}' is local to procedure '{ctx.procedure}' (which assigns it) "
                                             "and is not set yet; a procedure reads globals but cannot change them")
            return self.error(ctx, node, f"variable '{name}' is not set yet")

        if local or ctx.local_names is None:
            def read(env):
                try:
                    return env[name]
                except KeyError:
                    raise not_set() from None
        else:
            def read(env):
                try:
                    return g[name]
                except KeyError:
                    raise not_set() from None
        return read

    def expr_Unary(self, node: ast.Unary, ctx: _Context):
        operand = self.compile_expr(node.operand, ctx)
        if node.op == "not":
            def not_(env):
                v = operand(env)
                if v is True:
                    return False
                if v is False:
                    return True
                raise self.error(ctx, node, f"'not' needs true or false, not {V.a_type_name(v)}")
            return not_

        def negate(env):
            v = operand(env)
            if type(v) is float:
                return -v
            try:
                result = V.negate(v)
            except V.OpError as e:
                raise self.error(ctx, node, str(e)) from None
            self.charge(ctx, node, result)
            return result

        return negate

    def expr_Binary(self, node: ast.Binary, ctx: _Context):
        op = node.op
        left = self.compile_expr(node.left, ctx)
        right = self.compile_expr(node.right, ctx)
        if op in ("and", "or"):
            return self.compile_logic(node, ctx, left, right)
        if op in ("==", "!="):
            equal, lists_equal, negated = V.equal, self._lists_equal, op == "!="

            def equality(env):
                a, b = left(env), right(env)
                same = lists_equal(ctx, node, a, b) if type(a) is tuple and type(b) is tuple else equal(a, b)
                return same is not negated

            return equality
        op_start = node.op_start

        def fail(e: V.OpError):
            return self.error(ctx, op_start, str(e), op_start + len(op))

        charge = self.charge

        if op in ("<", "<=", ">", ">="):
            compare = V.compare
            fast = {"<": float.__lt__, "<=": float.__le__, ">": float.__gt__, ">=": float.__ge__}[op]

            def comparison(env):
                a, b = left(env), right(env)
                if type(a) is float and type(b) is float:
                    return fast(a, b)
                try:
                    return compare(op, a, b)
                except V.OpError as e:
                    raise fail(e) from None

            return comparison
        slow = V.BINARY_OPERATORS[op]
        if op == "+":
            def add(env):
                a, b = left(env), right(env)
                if type(a) is float and type(b) is float:
                    return a + b
                try:
                    result = slow(a, b)
                except V.OpError as e:
                    raise fail(e) from None
                charge(ctx, node, result)
                return result
            return add
        if op == "-":
            def sub(env):
                a, b = left(env), right(env)
                if type(a) is float and type(b) is float:
                    return a - b
                try:
                    result = slow(a, b)
                except V.OpError as e:
                    raise fail(e) from None
                charge(ctx, node, result)
                return result
            return sub
        if op == "*":
            def mul(env):
                a, b = left(env), right(env)
                if type(a) is float and type(b) is float:
                    return a * b
                try:
                    result = slow(a, b)
                except V.OpError as e:
                    raise fail(e) from None
                charge(ctx, node, result)
                return result
            return mul

        def arithmetic(env):  # / and %, whose zero checks live in the slow path
            try:
                result = slow(left(env), right(env))
            except V.OpError as e:
                raise fail(e) from None
            charge(ctx, node, result)
            return result

        return arithmetic

    def compile_logic(self, node: ast.Binary, ctx: _Context, left: Expr, right: Expr) -> Expr:
        op = node.op
        is_and = op == "and"

        def check(v, side: ast.Node):
            if v is True or v is False:
                return v
            raise self.error(ctx, side, f"'{op}' needs true or false on both sides, not {V.a_type_name(v)}")

        def logic(env):
            a = left(env)
            if a is not True and a is not False:
                check(a, node.left)
            if a is not is_and:  # and: False decides; or: True decides
                return a
            b = right(env)
            if b is not True and b is not False:
                check(b, node.right)
            return b

        return logic

    def expr_Field(self, node: ast.Field, ctx: _Context):
        obj = self.compile_expr(node.obj, ctx)
        name = node.name
        get = V.get_field

        def field(env):
            try:
                return get(obj(env), name)
            except V.OpError as e:
                raise self.error(ctx, node.name_start, str(e), node.end) from None

        return field

    def expr_Index(self, node: ast.Index, ctx: _Context):
        obj = self.compile_expr(node.obj, ctx)
        index = self.compile_expr(node.index, ctx)

        def subscript(env):
            container, i = obj(env), index(env)
            if type(container) is HgMatrix:
                container = container.rows
            elif type(container) not in (tuple, str):
                raise self.error(ctx, node.obj, f"only lists, strings and HgMatrix values can be indexed, not {V.a_type_name(container)}")
            if type(i) is not float or not i.is_integer():
                shown = V.format_value(i) if type(i) is float else V.a_type_name(i)
                raise self.error(ctx, node.index, f"an index must be a whole number, not {shown}")
            n = len(container)
            if not 0 <= i < n:
                valid = f"0..{n - 1}" if n else "none: it is empty"
                raise self.error(ctx, node.index, f"index {V.format_number(i)} is out of range (valid: {valid})")
            return container[int(i)]

        return subscript

    def expr_With(self, node: ast.With, ctx: _Context):
        obj = self.compile_expr(node.obj, ctx)
        updates = tuple((u.name, self.compile_expr(u.value, ctx)) for u in node.updates)

        def with_(env):
            value = obj(env)
            try:
                return V.with_fields(value, [(name, f(env)) for name, f in updates])
            except V.OpError as e:
                raise self.error(ctx, node, str(e)) from None

        return with_

    def expr_Call(self, node: ast.Call, ctx: _Context):
        name = node.func.name
        args = tuple(self.compile_expr(a, ctx) for a in node.args)
        keywords = tuple((k.name, self.compile_expr(k.value, ctx)) for k in node.keywords)
        builtin = BUILTINS.get(name)
        if builtin is None:
            def call_procedure(env):
                return self.invoke(name, [a(env) for a in args], ctx, node)
            return call_procedure
        function = builtin.function

        def call_builtin(env):
            values = tuple([a(env) for a in args])
            kwargs = {k: f(env) for k, f in keywords} if keywords else {}
            self.charge(ctx, node, *values)
            try:
                result = function(values, kwargs)
            except ArgError as e:
                message = e.message if e.message.startswith(name + " ") else f"{name}: {e.message}"
                raise self.error(ctx, self._arg_node(node, e), message) from None
            self.charge(ctx, node, result)
            return result

        return call_builtin

    @staticmethod
    def _arg_node(node: ast.Call, e: ArgError) -> ast.Node:
        if e.keyword is not None:
            for k in node.keywords:
                if k.name == e.keyword:
                    return k.value
        if 0 <= e.index < len(node.args):
            return node.args[e.index]
        return node


class Procedure:
    __slots__ = ("name", "node", "source", "local_names", "params", "body")

    def __init__(self, name: str, node: ast.Def, source: Source, local_names: frozenset[str]):
        self.name = name
        self.node = node
        self.source = source
        self.local_names = local_names
        self.params = tuple(p.name for p in node.params)
        self.body: Stmt | None = None


def _result_text(rid: ReturnId) -> str:
    return f"{rid.name}: {rid.comment}" if rid.comment else rid.name


def _call_text(name: str, values: list) -> str:
    if not values:
        return name
    try:
        text = ", ".join(V.repr_value(v) for v in values)
    except V.OpError:
        text = "(an argument too large to show)"
    return name + " " + (text if len(text) <= 2000 else text[:2000] + " ...")
