"""What guards, relations and rules mean: the AST compiled into plain closures.

This module is the meaning of a guard, written once (LANGUAGE.md sections 3
and 4). The reference evaluator (``trlang.runtime.reference``) runs these
closures as they are; the fast engine (``trlang.fast``) compiles the same
AST into generated code that must give the same answers, which the
differential tests hold it to.

A guard compiles to a *solver*, ``solve(ctx, env, trail)``: a generator that
yields once per proof, in the order the contract fixes, with the proof's
bindings made on the variables of ``env`` (each recorded on ``trail``), and
undoes them before it looks for the next. ``env`` is the list of a rule's or
a clause's variable slots: a procedure's parameters first (their values),
then a fresh ``Var`` for each of its own named variables. ``ctx`` is the
running agent: its belief store (``ctx.store``), its clock (``ctx.now``) and
its tasks (``ctx.running_tasks()``). Nothing here keeps a cache or records
what it read.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from trlang import ast, limits
from trlang.checker import misfit
from trlang.errors import Span, TRRuntimeError
from trlang.limits import MAX_INT_BITS, MAX_INT_DIGITS, MAX_LIST_LENGTH, MAX_TERM_SIZE
from trlang.symbols import ACTION, BELIEF, FACT, PERCEPT, PROC, REL, Symbols
from trlang.terms import (
    CONS,
    NIL,
    String,
    Term,
    Var,
    deref,
    format_brief,
    format_term,
    is_ground,
    list_items,
    make_list,
    resolve,
    resolve_all,
    term_size,
    undo,
    unify,
)

Env = list
Builder = Callable[[Env], object]
Solver = Callable[[Any, Env, list], Iterator[None]]
Expr = Callable[[Env], "int | float"]

ARITH_OPS = frozenset({"+", "-", "*", "/", "//", "mod", "abs", "min", "max", "sqrt"})
COMPARE_OPS = frozenset({"<", ">", "=<", ">=", "=:=", "=\\="})
BUILTIN_TYPE_NAMES = frozenset({"int", "float", "num", "atom", "string", "term"})


class Scope:
    """The slots of a rule's or clause's named variables, in order of first
    occurrence (a procedure's parameters first)."""

    def __init__(self, params: list[str] | None = None) -> None:
        self.index: dict[str, int] = {}
        for name in params or []:
            self.slot(name)
        self.n_params = len(self.index)

    def slot(self, name: str) -> int:
        if name not in self.index:
            self.index[name] = len(self.index)
        return self.index[name]

    def __len__(self) -> int:
        return len(self.index)


def new_env(size: int, params: tuple = ()) -> Env:
    """A fresh environment: ``params``, then a new variable in each other slot."""
    env: Env = list(params)
    env += [Var() for _ in range(size - len(env))]
    return env


# ---------------------------------------------------------------- variables


def term_vars(node: ast.TermNode, out: list[str]) -> list[str]:
    """The named variables of a term, in order of first occurrence, after
    those already in ``out``."""
    _collect_vars(node, out, set(out))
    return out


def _collect_vars(node: ast.TermNode, out: list[str], seen: set[str]) -> None:
    # (``seen`` is ``out`` as a set: a guard of thousands of variables is
    # not quadratic)
    if isinstance(node, ast.Var):
        if node.name != "_" and node.name not in seen:
            seen.add(node.name)
            out.append(node.name)
    elif isinstance(node, ast.Compound):
        for a in node.args:
            _collect_vars(a, out, seen)
    elif isinstance(node, ast.ListTerm):
        for a in node.items:
            _collect_vars(a, out, seen)
        if node.tail is not None:
            _collect_vars(node.tail, out, seen)


def guard_vars(node: ast.GuardNode, out: list[str]) -> list[str]:
    """The named variables of a guard outside ``not`` and ``forall``, in order
    of first occurrence: what a rule's *bindings* are the values of."""
    seen = set(out)
    parts = [node]
    while parts:  # (left to right: the parts of a conjunction pushed in reverse)
        part = parts.pop()
        if isinstance(part, ast.AndGuard):
            parts.extend(reversed(part.parts))
        elif isinstance(part, ast.CallGuard):
            _collect_vars(part.term, out, seen)
        elif isinstance(part, ast.CompareGuard):
            _collect_vars(part.left, out, seen)
            _collect_vars(part.right, out, seen)
    return out


def _declare(node: ast.GuardNode | ast.TermNode, scope: Scope) -> None:
    """Give every named variable of a guard or term its slot, in order of
    first occurrence (inside ``not`` and ``forall`` too: a variable first met
    there has a slot of its own, unbound outside)."""
    if isinstance(node, (ast.Var, ast.Compound, ast.ListTerm)):
        for name in term_vars(node, []):
            scope.slot(name)
    elif isinstance(node, ast.AndGuard):
        for part in node.parts:
            _declare(part, scope)
    elif isinstance(node, ast.NotGuard):
        _declare(node.guard, scope)
    elif isinstance(node, ast.ForallGuard):
        _declare(node.cond, scope)
        _declare(node.then, scope)
    elif isinstance(node, ast.CallGuard):
        _declare(node.term, scope)
    elif isinstance(node, ast.CompareGuard):
        _declare(node.left, scope)
        _declare(node.right, scope)


# ---------------------------------------------------------------- terms


def compile_term(node: ast.TermNode, scope: Scope) -> Builder:
    """A closure building the run-time term of ``node`` from an environment."""
    if isinstance(node, ast.Var):
        if node.name == "_":
            return lambda env: Var("_")
        i = scope.slot(node.name)
        return lambda env: env[i]
    if isinstance(node, ast.Atom):
        name = node.name
        return lambda env: name
    if isinstance(node, ast.Num):
        value = node.value
        return lambda env: value
    if isinstance(node, ast.Str):
        string = String(node.value)
        return lambda env: string
    if isinstance(node, ast.Compound):
        functor = node.functor
        parts = [compile_term(a, scope) for a in node.args]
        return lambda env: (functor, *[p(env) for p in parts])
    if isinstance(node, ast.ListTerm):
        items = [compile_term(a, scope) for a in node.items]
        tail = compile_term(node.tail, scope) if node.tail is not None else (lambda env: NIL)
        return lambda env: make_list([item(env) for item in items], tail(env))
    raise AssertionError(f"not a term: {node!r}")


def constant_value(node: ast.TermNode) -> tuple[bool, object]:
    """``(True, value)`` for a ground term node, ``(False, None)`` otherwise."""
    if isinstance(node, ast.Atom):
        return True, node.name
    if isinstance(node, ast.Num):
        return True, node.value
    if isinstance(node, ast.Str):
        return True, String(node.value)
    if isinstance(node, (ast.Compound, ast.ListTerm)):
        parts = node.args if isinstance(node, ast.Compound) else node.items
        if isinstance(node, ast.ListTerm) and node.tail is not None:
            parts = [*parts, node.tail]
        values = []
        for part in parts:
            ok, value = constant_value(part)
            if not ok:
                return False, None
            values.append(value)
        if isinstance(node, ast.Compound):
            return True, (node.functor, *values)
        if node.tail is None:
            return True, make_list(values)
        return True, make_list(values[:-1], values[-1])
    return False, None


def ground_value(t: Term, what: str) -> Term:
    """``resolve(t)``, insisting that the result is ground and no larger than
    ``MAX_TERM_SIZE``."""
    value = resolve(t)
    size = term_size(value)  # (0: a variable in it)
    if size == 0:
        raise TRRuntimeError(f"{what} {format_brief(value)} is not ground")
    if size > MAX_TERM_SIZE:
        raise TRRuntimeError(f"{what} would be a term of more than {MAX_TERM_SIZE} symbols")
    return value


def sized_term(value: Term, what: str) -> Term:
    """A ground term, insisting that it is no larger than ``MAX_TERM_SIZE``."""
    if type(value) is tuple and term_size(value) > MAX_TERM_SIZE:
        raise TRRuntimeError(f"{what} would be a term of more than {MAX_TERM_SIZE} symbols")
    return value


def sized_terms(values: tuple, what: str) -> tuple:
    """``sized_term`` of each of a tuple of ground terms."""
    for value in values:
        sized_term(value, what)
    return values


# ---------------------------------------------------------------- arithmetic


#: the message of arithmetic on an unbound variable, before it is placed
#: (``_placing``) and the variable named
UNBOUND_ARITHMETIC = "arithmetic on an unbound variable"


def evaluate(t: Term) -> int | float:
    """The value of a run-time arithmetic term."""
    t = deref(t)
    tt = type(t)
    if tt is int or tt is float:
        return t
    if tt is tuple and t[0] in ARITH_OPS:
        return apply_op(t[0], [evaluate(a) for a in t[1:]])
    if tt is Var:
        raise TRRuntimeError(UNBOUND_ARITHMETIC)
    raise TRRuntimeError(f"arithmetic on {format_brief(t)}, which is not a number")


def apply_op(op: str, args: list) -> int | float:
    """An arithmetic function of evaluated arguments (LANGUAGE.md section 4)."""
    try:
        if len(args) == 2:
            a, b = args
            if op == "+":
                return sized(a + b, op)
            if op == "-":
                return sized(a - b, op)
            if op == "*":
                return sized(a * b, op)
            if op == "/":
                if type(a) is int and type(b) is int and b != 0 and a % b == 0:
                    return a // b
                return a / b
            if op == "//":
                if type(a) is not int or type(b) is not int:
                    raise TRRuntimeError("'//' needs integers")
                q = abs(a) // abs(b)
                return q if (a >= 0) == (b >= 0) else -q
            if op == "mod":
                if type(a) is not int or type(b) is not int:
                    raise TRRuntimeError("'mod' needs integers")
                return a % b
            if op == "min":
                return min(a, b)
            if op == "max":
                return max(a, b)
        elif len(args) == 1:
            (a,) = args
            if op == "-":
                return -a
            if op == "abs":
                return abs(a)
            if op == "sqrt":
                return math.sqrt(a)
    except ZeroDivisionError:
        raise TRRuntimeError("division by zero") from None
    except OverflowError:
        raise TRRuntimeError(f"the result of {op} is too large for a number") from None
    except ValueError as e:
        raise TRRuntimeError(f"bad arithmetic: {e}") from None
    raise TRRuntimeError(f"unknown arithmetic function {op}/{len(args)}")


def sized(value: int | float, op: str) -> int | float:
    """An integer result held to ``MAX_INT_DIGITS`` (an integer squared each
    cycle would grow past what can be printed)."""
    if type(value) is int and value.bit_length() > MAX_INT_BITS:
        raise TRRuntimeError(f"the result of {op} has more than {MAX_INT_DIGITS} digits")
    return value


def compile_expr(node: ast.TermNode, scope: Scope) -> Expr:
    """A closure evaluating an arithmetic expression from an environment."""
    build = compile_term(node, scope)
    return lambda env: evaluate(build(env))


def compare(op: str, a: int | float, b: int | float) -> bool:
    if op == "<":
        return a < b
    if op == ">":
        return a > b
    if op == "=<":
        return a <= b
    if op == ">=":
        return a >= b
    if op == "=:=":
        return a == b
    return a != b  # "=\\="


def _placing(
    node: ast.CompareGuard, scope: Scope
) -> Callable[[TRRuntimeError, Env], TRRuntimeError]:
    """How to place an arithmetic error at the comparison or ``is`` where it
    arose, naming the variable that was unbound (a runtime error names the
    place, LANGUAGE.md section 7)."""
    names = term_vars(node.right, [] if node.op == "is" else term_vars(node.left, []))
    named = [(name, scope.index[name]) for name in names]

    def place(error: TRRuntimeError, env: Env) -> TRRuntimeError:
        if error.span is None:
            if error.message == UNBOUND_ARITHMETIC:
                unbound = [name for name, slot in named if type(deref(env[slot])) is Var]
                if unbound:
                    error.message = f"arithmetic on the unbound variable {unbound[0]}"
                    error.args = (error.message,)
            error.span = node.span
            error.bindings = tuple(
                (name, format_brief(resolve(env[slot])))
                for name, slot in scope.index.items()
                if slot < len(env) and type(deref(env[slot])) is not Var
            )
        return error

    return place


# ---------------------------------------------------------------- relations


@dataclass(eq=False)
class Clause:
    """A relation clause: its head's argument builders, its body, its size."""

    head: list[Builder]
    body: Solver
    n_slots: int


@dataclass(eq=False)
class Relation:
    """A relation defined by clauses in the program (tried in source order)."""

    name: str
    arity: int
    clauses: list[Clause] = field(default_factory=list)
    accel: Any = None  # the fast engine's forms of it (trlang.fast), when made


def clause_solutions(ctx, rel: Relation, args: list, trail: list) -> Iterator[None]:
    """The solutions of a call of ``rel`` by its clauses, in order."""
    mark = len(trail)
    for clause in rel.clauses:
        env = new_env(clause.n_slots)
        if all(unify(a, h(env), trail) for a, h in zip(args, clause.head, strict=True)):
            yield from clause.body(ctx, env, trail)
        undo(trail, mark)


def relation_holds(ctx, rel: Relation, args: list) -> bool:
    """Whether a call with ground arguments has a proof (it binds nothing)."""
    trail: list[Var] = []
    try:
        for _ in clause_solutions(ctx, rel, args, trail):
            return True
        return False
    finally:
        undo(trail, 0)


# ---------------------------------------------------------------- guards


def _true(ctx, env, trail):
    yield


class GuardCompiler:
    """Compiles guards against a program's symbols and relations."""

    def __init__(self, symbols: Symbols, relations: dict[tuple[str, int], Relation]) -> None:
        self.symbols = symbols
        self.relations = relations

    def relation(self, key: tuple[str, int]) -> Relation:
        """The relation ``key``, made empty at its first mention (a guard may
        call a relation compiled after it, or itself)."""
        rel = self.relations.get(key)
        if rel is None:
            rel = self.relations[key] = Relation(*key)
        return rel

    def compile(self, node: ast.GuardNode, scope: Scope, searched: bool = False) -> Solver:
        """A guard's solver. ``searched``: it is a rule's guard or while
        condition, whose search is held to ``MAX_GUARD_RETRIES``
        (``_searched_conjunction``)."""
        _declare(node, scope)
        if searched and isinstance(node, ast.AndGuard):
            parts = [self._guard(p, scope) for p in node.parts]
            tests = [
                _first_if_ground(solver, part, scope) if isinstance(part, ast.CallGuard) else solver
                for solver, part in zip(parts, node.parts, strict=True)
            ]
            return _searched_conjunction(tests)
        return self._guard(node, scope)

    def _guard(self, node: ast.GuardNode, scope: Scope) -> Solver:
        if isinstance(node, ast.TrueGuard):
            return _true
        if isinstance(node, ast.AndGuard):
            solvers = [self._guard(p, scope) for p in node.parts]
            return _conjunction(solvers)
        if isinstance(node, ast.NotGuard):
            return _negation(self._guard(node.guard, scope))
        if isinstance(node, ast.ForallGuard):
            return _forall(self._guard(node.cond, scope), self._guard(node.then, scope))
        if isinstance(node, ast.CompareGuard):
            return self._compare(node, scope)
        if isinstance(node, ast.CallGuard):
            return self._call(node.term, scope)
        raise AssertionError(f"not a guard: {node!r}")

    def _compare(self, node: ast.CompareGuard, scope: Scope) -> Solver:
        op = node.op
        left = compile_term(node.left, scope)
        right = compile_term(node.right, scope)
        if op == "=":
            return _unifier(left, right)
        if op == "\\=":

            def not_unifiable(ctx, env, trail):
                mark = len(trail)
                unifiable = unify(left(env), right(env), trail)
                undo(trail, mark)
                if not unifiable:
                    yield

            return not_unifiable
        place = _placing(node, scope)
        if op == "is":

            def value(env):
                try:
                    return evaluate(right(env))
                except TRRuntimeError as error:
                    raise place(error, env) from None

            return _unifier(left, value)

        def comparison(ctx, env, trail):
            try:
                holds = compare(op, evaluate(left(env)), evaluate(right(env)))
            except TRRuntimeError as error:
                raise place(error, env) from None
            if holds:
                yield

        return comparison

    def _call(self, term: ast.Atom | ast.Compound, scope: Scope) -> Solver:
        name = term.name if isinstance(term, ast.Atom) else term.functor
        args = [] if isinstance(term, ast.Atom) else term.args
        key = (name, len(args))
        builders = [compile_term(a, scope) for a in args]
        sig = self.symbols.lookup(*key)
        if sig is not None and sig.kind == REL:
            return _relation_call(self.relation(key), builders)
        if sig is not None and sig.kind in (PERCEPT, BELIEF, FACT):
            return _fact_call(key, builders)
        if len(args) == 1 and (name in self.symbols.types or name in BUILTIN_TYPE_NAMES):
            texpr = self.symbols.types.get(name) or ast.TypeRef(name)
            return type_call(self.symbols, texpr, builders[0])
        builtin = BUILTINS.get(key)
        if builtin is not None:
            return builtin(*builders)
        raise TRRuntimeError(f"cannot compile a call of {name}/{len(args)}")


def _conjunction(solvers: list[Solver]) -> Solver:
    """``G1 & G2 & ...``: every proof of the first, then of the rest, depth
    first: a stack of the goals' proofs, not a generator nested in each
    goal's, so a conjunction of thousands of goals costs no Python stack."""
    if not solvers:
        return _true
    if len(solvers) == 1:
        return solvers[0]
    last = len(solvers) - 1

    def conjunction(ctx, env, trail):
        proofs = [solvers[0](ctx, env, trail)]
        while proofs:
            try:
                next(proofs[-1])
            except StopIteration:
                proofs.pop()
                continue
            if len(proofs) > last:
                yield
            else:
                proofs.append(solvers[len(proofs)](ctx, env, trail))

    return conjunction


def _first_if_ground(solver: Solver, part: ast.CallGuard, scope: Scope) -> Solver:
    """A call of a rule's guard whose arguments, when it is called, are
    ground but for lone ``_``s: its first solution, not its others (they bind
    nothing that the guard sees, and would only repeat the rest of its
    search), as a ground call of a relation is a test."""
    term = part.term
    args = [] if isinstance(term, ast.Atom) else term.args
    named = [compile_term(a, scope) for a in args if not (isinstance(a, ast.Var) and a.name == "_")]

    def first_if_ground(ctx, env, trail):
        if all(is_ground(b(env)) for b in named):
            for _ in solver(ctx, env, trail):
                yield
                return
        else:
            yield from solver(ctx, env, trail)

    return first_if_ground


def _searched_conjunction(solvers: list[Solver]) -> Solver:
    """The conjunction of a rule's guard, counting its search: each solution
    of one of its goals after that goal's first (a backtrack into it) counts
    one, and past ``MAX_GUARD_RETRIES`` the guard is an error (read when the
    guard runs: the tests set it low to compare the engines' counts)."""
    last = len(solvers) - 1

    def searched(ctx, env, trail):
        proofs = [solvers[0](ctx, env, trail)]
        tried = [False]
        retries = 0
        while proofs:
            try:
                next(proofs[-1])
            except StopIteration:
                proofs.pop()
                tried.pop()
                continue
            if tried[-1]:
                retries += 1
                if retries > limits.MAX_GUARD_RETRIES:
                    raise TRRuntimeError(search_too_large())
            else:
                tried[-1] = True
            if len(proofs) > last:
                yield
            else:
                proofs.append(solvers[len(proofs)](ctx, env, trail))
                tried.append(False)

    return searched


def search_too_large() -> str:
    """The message of a guard whose search passes ``MAX_GUARD_RETRIES``."""
    return (
        f"the guard's search backtracked more than {limits.MAX_GUARD_RETRIES} times "
        "(a search that grows exponentially?)"
    )


def _negation(inner: Solver) -> Solver:
    """``not G``: a proof exactly when ``G`` has none; it binds nothing."""

    def negation(ctx, env, trail):
        if not holds(inner, ctx, env, trail):
            yield

    return negation


def _forall(cond: Solver, then: Solver) -> Solver:
    """``forall (C => D)``: every proof of ``C`` leaves ``D`` a proof."""

    def for_all(ctx, env, trail):
        mark = len(trail)
        for _ in cond(ctx, env, trail):
            if not holds(then, ctx, env, trail):
                undo(trail, mark)
                return
        undo(trail, mark)
        yield

    return for_all


def holds(solve: Solver, ctx, env: Env, trail: list) -> bool:
    """Whether ``solve`` has a proof; what it bound is undone."""
    mark = len(trail)
    found = False
    for _ in solve(ctx, env, trail):
        found = True
        break
    undo(trail, mark)
    return found


def _unifier(left: Builder, right: Builder) -> Solver:
    def unifies(ctx, env, trail):
        mark = len(trail)
        if unify(left(env), right(env), trail):
            yield
        undo(trail, mark)

    return unifies


def _fact_call(key: tuple[str, int], builders: list[Builder]) -> Solver:
    """The facts of ``key`` that unify with the call, in the store's order
    (static facts in source order, percepts in the order of the last
    sensing update, beliefs in the order remembered)."""
    name, arity = key
    if arity == 0:

        def fact0(ctx, env, trail):
            if name in ctx.store.tables[key].facts:
                yield

        return fact0

    def facts(ctx, env, trail):
        args = [b(env) for b in builders]
        mark = len(trail)
        for fact in tuple(ctx.store.tables[key].facts.values()):
            if all(unify(a, x, trail) for a, x in zip(args, fact[1:], strict=True)):
                yield
            undo(trail, mark)

    return facts


def _relation_call(rel: Relation, builders: list[Builder]) -> Solver:
    """A call of a relation. With ground arguments it is a test: one proof
    at most, however many it has (docs/language.md); with variables, one
    solution per proof of its clauses, in order."""

    def relation(ctx, env, trail):
        try:
            args = [b(env) for b in builders]
            if all(is_ground(a) for a in args):
                # (resolved, a term built on the caller's is measured once:
                # a recursion on a growing term does not walk it at each call)
                if relation_holds(ctx, rel, resolve_all(args)):
                    yield
                return
            yield from clause_solutions(ctx, rel, args, trail)
        except RecursionError:  # (where Python's stack ran out)
            raise RelationTooDeep(rel) from None
        except RelationTooDeep as error:  # (on the way out: the outermost call is named)
            error.name(rel)
            raise

    return relation


class RelationTooDeep(TRRuntimeError):
    """A relation's proof recursed past Python's stack: named by the
    outermost relation call of the recursion (the one the guard made), so
    that the message does not depend on where the stack ran out."""

    def __init__(self, rel: Relation) -> None:
        super().__init__("")
        self.name(rel)

    def name(self, rel: Relation) -> None:
        self.message = (
            f"the relation {rel.name}/{rel.arity} recurses too deeply (an endless recursion?)"
        )
        self.args = (self.message,)


def type_call(symbols: Symbols, texpr: ast.TypeExpr, builder: Builder) -> Solver:
    """A type name as a unary predicate: a test of a bound value, or the
    members of a finite type in declaration order."""

    def type_call(ctx, env, trail):
        value = deref(builder(env))
        if type(value) is not Var:
            if is_ground(value) and symbols.has_type(value, texpr):
                yield
            return
        members = symbols.members(texpr)
        if members is None:
            raise TRRuntimeError("cannot enumerate the members of an infinite type")
        mark = len(trail)
        for member in members:
            unify(value, member, trail)
            yield
            undo(trail, mark)

    return type_call


# ---------------------------------------------------------------- built-in relations


def member_solutions(item: object, lst: object, trail: list) -> Iterator[None]:
    cur = deref(lst)
    mark = len(trail)
    while type(cur) is tuple and cur[0] == CONS:
        if unify(item, cur[1], trail):
            yield
        undo(trail, mark)
        cur = deref(cur[2])


def append_solutions(a: object, b: object, c: object, trail: list) -> Iterator[None]:
    mark = len(trail)
    items = list_items(a)
    if items is not None:
        if unify(make_list(items, b), c, trail):
            yield
        undo(trail, mark)
        return
    whole = list_items(c)
    if whole is None:
        raise TRRuntimeError("append/3 needs its first or third argument to be a list")
    for i in range(len(whole) + 1):
        if unify(a, make_list(whole[:i]), trail) and unify(b, make_list(whole[i:]), trail):
            yield
        undo(trail, mark)


def length_solutions(lst: object, n: object, trail: list) -> Iterator[None]:
    mark = len(trail)
    items = list_items(lst)
    if items is not None:
        if unify(n, len(items), trail):
            yield
        undo(trail, mark)
        return
    count = deref(n)
    if type(count) is not int:
        raise TRRuntimeError("length/2 needs a list or an integer length")
    if count > MAX_LIST_LENGTH:
        raise TRRuntimeError(
            f"length/2 would make a list of more than {MAX_LIST_LENGTH} items (the limit)"
        )
    if count >= 0 and unify(lst, make_list([Var() for _ in range(count)]), trail):
        yield
    undo(trail, mark)


def task_solutions(tasks: list, name: object, call: object, trail: list) -> Iterator[None]:
    mark = len(trail)
    for task_name, task_call in tasks:
        if unify(name, task_name, trail) and unify(call, task_call, trail):
            yield
        undo(trail, mark)


def _member(x: Builder, lst: Builder) -> Solver:
    return lambda ctx, env, trail: member_solutions(x(env), lst(env), trail)


def _append(a: Builder, b: Builder, c: Builder) -> Solver:
    return lambda ctx, env, trail: append_solutions(a(env), b(env), c(env), trail)


def _length(lst: Builder, n: Builder) -> Solver:
    return lambda ctx, env, trail: length_solutions(lst(env), n(env), trail)


def _task(name: Builder, call: Builder) -> Solver:
    return lambda ctx, env, trail: task_solutions(ctx.running_tasks(), name(env), call(env), trail)


def _clock(t: Builder) -> Solver:
    def now(ctx, env, trail):
        mark = len(trail)
        if unify(t(env), ctx.now, trail):
            yield
        undo(trail, mark)

    return now


BUILTINS: dict[tuple[str, int], Callable[..., Solver]] = {
    ("member", 2): _member,
    ("append", 3): _append,
    ("length", 2): _length,
    ("task", 2): _task,
    ("now", 1): _clock,
}


# ---------------------------------------------------------------- rules and procedures


@dataclass(eq=False)
class Update:
    """One update of a rule's ``++`` part."""

    kind: str  # remember, forget, start_task, kill_task, log
    args: list[Builder]
    span: Span


@dataclass(eq=False)
class Rule:
    """One ``Guard ~> Action`` rule of a procedure."""

    proc: str
    index: int  # from 1, as traces print it
    span: Span
    n_params: int
    n_slots: int
    guard: Solver
    binding_slots: tuple[int, ...]  # the guard's named variables outside not/forall
    while_kind: str | None  # None, "or_while" or "commit_while"
    while_cond: Solver | None  # None also for ``commit_while min_time T``
    min_time: Expr | None
    action_kind: str  # "none", "prims", "call" or "timed"
    actions: list[Builder]  # the primitive actions, or the one procedure call
    steps: list[tuple[list[Builder], Expr | None]]  # a timed sequence's steps
    updates: list[Update]
    slot_names: tuple[str, ...] = ()  # the variable of each slot (the fast engine's are the same)
    #: the type tests of the built actions (or procedure call), and of each
    #: timed step's: None where every argument is a constant the checker saw
    check_actions: ActionCheck | None = None
    check_steps: list[ActionCheck | None] = field(default_factory=list)
    accel: Any = None  # the fast engine's forms of it (trlang.fast), when made

    @property
    def line(self) -> int:
        return self.span.line

    @property
    def continues(self) -> bool:
        """Whether, once fired, the rule may go on without its guard holding,
        unless an earlier rule's guard holds (``or_while``, ``min_time``)."""
        return self.while_kind == "or_while" or (
            self.while_kind is None and self.min_time is not None
        )

    def env(self, args: tuple, bindings: tuple | None = None) -> Env:
        """A fresh environment; with ``bindings``, the guard's variables set to them."""
        env = new_env(self.n_slots, args)
        if bindings is not None:
            for slot, value in zip(self.binding_slots, bindings, strict=True):
                env[slot] = value
        return env

    def attempt(self, ctx, args: tuple) -> tuple[list, tuple] | None:
        """The guard's first proof on the procedure's arguments: the values of
        every slot (resolved) and the bindings among them; ``None`` if it has none."""
        env = self.env(args)
        trail: list[Var] = []
        try:
            for _ in self.guard(ctx, env, trail):
                values = resolve_all(env)
                return values, tuple(values[i] for i in self.binding_slots)
            return None
        finally:
            undo(trail, 0)

    def holds_with(self, goal: Solver, ctx, args: tuple, bindings: tuple) -> bool:
        """Whether ``goal`` (the guard, or the while condition) holds with the
        guard's variables set to ``bindings``."""
        return holds(goal, ctx, self.env(args, bindings), [])


@dataclass(eq=False)
class Proc:
    """A procedure: its parameters and its rules in order."""

    name: str
    params: list[str]
    atomic: bool
    rules: list[Rule]
    span: Span
    accel: Any = None  # the fast engine's forms of it (trlang.fast), when made

    @property
    def arity(self) -> int:
        return len(self.params)


def compile_procedure(proc: ast.Proc, gc: GuardCompiler) -> Proc:
    params = [p.name for p in proc.params]
    rules = [compile_rule(proc.name, i + 1, r, params, gc) for i, r in enumerate(proc.rules)]
    return Proc(proc.name, params, proc.atomic, rules, proc.span)


def compile_rule(
    proc: str, index: int, rule: ast.Rule, params: list[str], gc: GuardCompiler
) -> Rule:
    scope = Scope(params)
    guard = gc.compile(rule.guard, scope, searched=True)
    binding_slots = tuple(
        scope.index[n] for n in guard_vars(rule.guard, []) if scope.index[n] >= scope.n_params
    )
    while_cond = (
        gc.compile(rule.while_cond, scope, searched=True) if rule.while_cond is not None else None
    )
    min_time = compile_expr(rule.min_time, scope) if rule.min_time is not None else None
    actions: list[Builder] = []
    steps: list[tuple[list[Builder], Expr | None]] = []
    action = rule.action
    if isinstance(action, ast.NoAction):
        kind = "none"
    elif isinstance(action, ast.ActionList):
        actions = [compile_term(c, scope) for c in action.calls]
        first = action.calls[0]
        name = first.name if isinstance(first, ast.Atom) else first.functor
        arity = 0 if isinstance(first, ast.Atom) else len(first.args)
        sig = gc.symbols.lookup(name, arity)
        kind = "call" if sig is not None and sig.kind == PROC else "prims"
    else:
        kind = "timed"
        for step in action.steps:
            duration = compile_expr(step.duration, scope) if step.duration is not None else None
            steps.append(([compile_term(c, scope) for c in step.actions], duration))
    updates = [
        Update(u.kind, [compile_term(a, scope) for a in u.args], u.span) for u in rule.updates
    ]
    symbols = gc.symbols
    if isinstance(action, ast.ActionList):
        check_actions = action_check(symbols, action.calls, percept_typed(symbols, rule.guard))
        check_steps: list[ActionCheck | None] = []
    else:
        check_actions = None
        check_steps = [
            action_check(symbols, step.actions, percept_typed(symbols, rule.guard))
            for step in getattr(action, "steps", ())  # (a timed sequence)
        ]
    return Rule(
        proc=proc,
        index=index,
        span=rule.span,
        n_params=scope.n_params,
        n_slots=len(scope),
        guard=guard,
        binding_slots=binding_slots,
        while_kind=rule.while_kind,
        while_cond=while_cond,
        min_time=min_time,
        action_kind=kind,
        actions=actions,
        steps=steps,
        updates=updates,
        slot_names=tuple(scope.index),
        check_actions=check_actions,
        check_steps=check_steps,
    )


#: a test that built actions fit their declared types, giving them back
ActionCheck = Callable[[tuple], tuple]


def percept_typed(symbols: Symbols, guard: ast.GuardNode) -> dict[str, ast.TypeExpr]:
    """The variables of a guard's percept calls (outside ``not`` and
    ``forall``), with their arguments' declared types: a percept's facts are
    checked against their types as they arrive, so once the guard holds such
    a variable surely has the type."""
    typed: dict[str, ast.TypeExpr] = {}
    parts = guard.parts if isinstance(guard, ast.AndGuard) else [guard]
    for part in parts:  # (a variable in a percept call that holds has that argument's value)
        if not isinstance(part, ast.CallGuard) or not isinstance(part.term, ast.Compound):
            continue
        sig = symbols.lookup(part.term.functor, len(part.term.args))
        if sig is None or sig.kind != PERCEPT:
            continue
        for arg, texpr in zip(part.term.args, sig.arg_types, strict=True):
            if isinstance(arg, ast.Var) and arg.name != "_":
                typed.setdefault(arg.name, texpr)
    return typed


def _within(symbols: Symbols, inner: ast.TypeExpr, outer: ast.TypeExpr) -> bool:
    """Whether every value of type ``inner`` is of type ``outer`` (where that
    is plain to see: the same type, or finite types one inside the other)."""
    if inner == outer:
        return True
    small, big = symbols.members(inner), symbols.members(outer)
    if small is None or big is None:
        return False
    fits = symbols.type_test(outer)
    return all(fits(m) for m in small)


def action_check(
    symbols: Symbols,
    calls: list[ast.Atom | ast.Compound],
    sure: dict[str, ast.TypeExpr] | None = None,
) -> ActionCheck | None:
    """The run-time type test of a rule's built actions: an action's argument
    computed by the guard may not fit its declared type (``N = 2 + 2`` makes
    the term ``'+'(2, 2)``), and the action is then an error at that
    argument. Constants are left out (the checker has seen them), arguments
    of type ``term``, and variables ``sure`` to be of the type (bound from a
    percept: ``percept_typed``); None when nothing is left to test."""
    tests = []
    for position, call in enumerate(calls):
        args = call.args if isinstance(call, ast.Compound) else []
        sig = symbols.lookup(call.name if isinstance(call, ast.Atom) else call.functor, len(args))
        if sig is None or sig.kind != ACTION:  # (a procedure's parameters are its own affair)
            continue
        checks = [
            (i, texpr, symbols.type_test(texpr), arg.span)
            for i, (arg, texpr) in enumerate(zip(args, sig.arg_types, strict=True), 1)
            if not constant_value(arg)[0]
            and not (isinstance(texpr, ast.TypeRef) and texpr.name == "term")
            and not (
                isinstance(arg, ast.Var)
                and arg.name in (sure or {})
                and _within(symbols, (sure or {})[arg.name], texpr)
            )
        ]
        if checks:
            tests.append((position, sig, checks))
    if not tests:
        return None

    def check(actions: tuple) -> tuple:
        for position, sig, checks in tests:
            term = actions[position]
            for i, texpr, fits, span in checks:
                if not fits(term[i]):
                    raise TRRuntimeError(misfit(sig, i, texpr, format_term(term[i])), span)
        return actions

    return check


def compile_relation(
    key: tuple[str, int], items: list[ast.Clause | ast.Fact], gc: GuardCompiler
) -> Relation:
    rel = gc.relation(key)
    rel.clauses = [_compile_clause(item, gc) for item in items]
    return rel


def _compile_clause(item: ast.Clause | ast.Fact, gc: GuardCompiler) -> Clause:
    scope = Scope()
    head = item.head if isinstance(item, ast.Clause) else item.term
    args = [] if isinstance(head, ast.Atom) else head.args
    builders = [compile_term(a, scope) for a in args]
    body = gc.compile(item.body, scope) if isinstance(item, ast.Clause) else _true
    return Clause(builders, body, len(scope))
