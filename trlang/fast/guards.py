"""The fast engine's guards: the AST compiled again, for speed.

``trlang.compiler`` says what a guard means; this compiles the same AST into
closures that also record what they read (for incremental evaluation) and
ask the relation cache, with their hot parts written as generated code
(``trlang.fast.codegen``). They must answer as the meaning's closures do;
the differential tests hold them to it.

A guard is compiled once into a tree of closures over an *env*, the list of a
rule's variable slots (procedure parameters first, holding their values; the
other slots hold fresh ``Var`` objects). Each compiled goal is either
*deterministic*, ``test(ctx, env, trail) -> bool``, or a generator function
``solve(ctx, env, trail)`` that yields once per proof and undoes its own
bindings between proofs. ``ctx`` is the running agent's evaluation context
(its belief store, clock and tasks), so one compiled program serves any
number of agents.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

from trlang import ast, limits
from trlang.compiler import (
    ARITH_OPS,
    BUILTINS,
    apply_op,
    constant_value,
    evaluate,
    ground_value,
    guard_vars,
    search_too_large,
    sized,
    sized_term,
    sized_terms,
    term_vars,
    type_call,
)
from trlang.errors import TRRuntimeError
from trlang.fast.codegen import (
    CodeLimit,
    Emit,
    RuleCode,
    call_emit,
    exists_emit,
    fact_emit,
    fuse,
    fuse_attempt,
    fuse_build,
    fuse_choose,
    fuse_relation,
    match_emit,
    negation_emit,
    relation_emit,
    relation_profile,
    type_emit,
)
from trlang.fast.reads import NOW_READ, TASKS_READ
from trlang.limits import MAX_INT_BITS
from trlang.runtime.store import fact_key
from trlang.symbols import BELIEF, FACT, PERCEPT, PROC, REL, Symbols
from trlang.terms import (
    CONS,
    NIL,
    String,
    Term,
    Var,
    deref,
    ground_or_none,
    is_ground,
    make_list,
    measure,
    resolve_all,
    small_size,
    undo,
    unify,
)

Env = list
Builder = Callable[[Env], object]
Solve = Callable[..., Iterator[None]]
Test = Callable[..., bool]


# ---------------------------------------------------------------- slots


class Slots:
    """Assigns each named variable of a rule or clause a env index, and
    follows, through a guard's conjunction, which slots are sure to hold a
    ground value there (a procedure's parameters, and whatever a fact, a type
    or a unification with a ground term has bound): calls on those need no
    groundness check at run time, and a fact call on them is a plain lookup."""

    def __init__(self, params: list[str] | None = None) -> None:
        self.index: dict[str, int] = {}
        for name in params or []:
            self.slot(name)
        self.n_params = len(self.index)
        self.ground: set[int] = set(range(self.n_params))  # procedure calls are ground
        # the slots that hold a value as it is, never a ``Var`` (no deref needed)
        self.valued: set[int] = set(range(self.n_params))
        # for matching a variable's first occurrence by assignment (see
        # ``fresh_slots``): the variables met so far, whether a goal with more
        # than one solution came before (a retry of what follows it), and how
        # deep inside ``not`` / ``forall`` the compiler is
        self.seen: set[str] = set(params or [])
        self.retry = False
        self.nested = 0
        # a rule's guard (a procedure's parameters given), not a relation's clause
        self.in_rule = params is not None

    def slot(self, name: str) -> int:
        if name not in self.index:
            self.index[name] = len(self.index)
        return self.index[name]

    def __len__(self) -> int:
        return len(self.index)


def known_ground(node: ast.TermNode, slots: Slots) -> bool:
    """Whether the term ``node`` builds is sure to be ground (and variable-free)."""
    if isinstance(node, ast.Var):
        i = slots.index.get(node.name)
        return i is not None and i in slots.ground
    if isinstance(node, ast.Compound):
        return all(known_ground(a, slots) for a in node.args)
    if isinstance(node, ast.ListTerm):
        return all(known_ground(a, slots) for a in node.items) and (
            node.tail is None or known_ground(node.tail, slots)
        )
    return True  # atoms, numbers, strings


def fresh_slots(node: ast.TermNode, slots: Slots) -> set[int]:
    """The slots of the variables of ``node`` that occur here first, where
    matching may assign them (a env's slot holds its own fresh variable
    there, which nothing else has seen, so binding it through the trail is
    not needed): outside ``not`` and ``forall``, and before any goal that
    could make what follows run again."""
    if slots.retry or slots.nested:
        return set()
    return {slots.slot(n) for n in term_vars(node, []) if n not in slots.seen}


def mark_ground(node: ast.TermNode, slots: Slots) -> None:
    """Once the goal succeeded, every variable of ``node`` holds a ground value."""
    for name in term_vars(node, []):
        slots.ground.add(slots.slot(name))


def new_env(n_slots: int, params: tuple = ()) -> Env:
    env: Env = list(params)
    if n_slots > len(env):
        env += [Var() for _ in range(n_slots - len(env))]
    return env


# ---------------------------------------------------------------- terms


def compile_term(node: ast.TermNode, slots: Slots) -> Builder:
    """A closure building the run-time term for ``node`` from a env."""
    ok, value = constant_value(node)
    if ok:
        return lambda f: value
    if isinstance(node, ast.Var):
        if node.name == "_":
            return lambda f: Var("_")
        i = slots.slot(node.name)
        if i in slots.valued:
            return lambda f: f[i]
        return lambda f: deref(f[i])  # so that built terms hold no bound variables
    if isinstance(node, ast.Compound):
        name = node.functor
        parts = [compile_term(a, slots) for a in node.args]
        if len(parts) == 1:
            (p0,) = parts
            return lambda f: (name, p0(f))
        if len(parts) == 2:
            p0, p1 = parts
            return lambda f: (name, p0(f), p1(f))
        return lambda f: (name, *[p(f) for p in parts])
    if isinstance(node, ast.ListTerm):
        items = [compile_term(a, slots) for a in node.items]
        tail = compile_term(node.tail, slots) if node.tail is not None else (lambda f: NIL)

        def build_list(f: Env) -> object:
            result = tail(f)
            for item in reversed(items):
                result = (CONS, item(f), result)
            return result

        return build_list
    raise AssertionError(f"not a term: {node!r}")


# ---------------------------------------------------------------- arithmetic


_INLINE_OPS = {"+": operator.add, "-": operator.sub, "*": operator.mul}


def _inline_op(fn: Callable, op: str, p0: Callable, p1: Callable) -> Callable[[Env], int | float]:
    """``apply_op`` of ``+``, ``-`` or ``*`` inline: an integer too large, or
    a float overflow, is an error as the meaning has it (which then says
    what and where: the fast engine hands any error to it)."""

    def value(f: Env) -> int | float:
        try:
            result = fn(p0(f), p1(f))
        except OverflowError:
            raise TRRuntimeError(f"the result of {op} is too large for a number") from None
        if type(result) is int and result.bit_length() > MAX_INT_BITS:
            return sized(result, op)
        return result

    return value


def compile_expr(node: ast.TermNode, slots: Slots) -> Callable[[Env], int | float]:
    """A closure evaluating an arithmetic expression from a env."""
    if isinstance(node, ast.Num):
        value = node.value
        return lambda f: value
    if isinstance(node, ast.Var) and node.name != "_":
        i = slots.slot(node.name)
        return lambda f: evaluate(f[i])
    if isinstance(node, ast.Compound) and node.functor in ARITH_OPS:
        op = node.functor
        parts = [compile_expr(a, slots) for a in node.args]
        if len(parts) == 2:
            p0, p1 = parts
            if op in _INLINE_OPS:  # (the meaning's apply_op, without its call)
                return _inline_op(_INLINE_OPS[op], op, p0, p1)
            return lambda f: apply_op(op, [p0(f), p1(f)])
        return lambda f: apply_op(op, [p(f) for p in parts])
    build = compile_term(node, slots)
    return lambda f: evaluate(build(f))


# ---------------------------------------------------------------- goals


def _no_test(ctx, env: Env, trail: list) -> bool:
    raise AssertionError("a goal that is not deterministic has no test")


def _no_solve(ctx, env: Env, trail: list) -> Iterator[None]:
    raise AssertionError("a deterministic goal is tested, not solved")


@dataclass
class Goal:
    """A compiled guard: ``det`` goals have ``test``, the others ``solve``."""

    det: bool
    test: Test = _no_test
    solve: Solve = _no_solve
    emit: Emit | None = None  # its code, for a fused conjunction (see trlang.fast.codegen)

    def solutions(self, ctx, env: Env, trail: list) -> Iterator[None]:
        if self.det:
            if self.test(ctx, env, trail):
                yield
        else:
            yield from self.solve(ctx, env, trail)

    def holds(self, ctx, env: Env, trail: list) -> bool:
        """Whether the goal has a proof; its bindings are left on the trail."""
        if self.det:
            return self.test(ctx, env, trail)
        for _ in self.solve(ctx, env, trail):
            return True
        return False

    def once(self) -> Test:
        """``holds`` as a plain function (one call fewer where it is hot)."""
        if self.det:
            return self.test
        solve = self.solve

        def holds_once(ctx, f, trail):
            for _ in solve(ctx, f, trail):
                return True
            return False

        return holds_once


TRUE_GOAL = Goal(True, test=lambda ctx, f, t: True)


@dataclass
class Clause:
    """A compiled relation clause: head argument builders, body, slot count."""

    head: list[Builder]
    body: Goal
    n_slots: int


def _no_proof(ctx, call: tuple, trail: list) -> bool:
    return False


def _no_untracked_proof(ctx, trail: list, *args: object) -> bool:
    return False


@dataclass(eq=False)
class CompiledRelation:
    name: str
    arity: int
    clauses: list[Clause] = field(default_factory=list)
    # ``prove(ctx, call, trail)``: whether a ground call ``(key, *args)`` has
    # a proof, by the clauses compiled for ground calls, in one function
    # (``trlang.fast.codegen.fuse_relation``); written by ``settle_inline``
    prove_ground: Callable[..., bool] = _no_proof
    # ``prove_untracked(ctx, trail, *args)``: the same, for an evaluation that
    # records no reads (``trlang.fast.codegen.Source.untracked``)
    prove_untracked: Callable[..., bool] = _no_untracked_proof
    # whether a ground call is proved at once, its answer never kept in the
    # cache: its proof is a chain of lookups (see ``settle_inline``)
    inline: bool = False
    # for each clause: whether it calls a closure, and the relations it calls
    # on ground arguments
    profile: list[tuple[bool, list]] = field(default_factory=list)
    ground: list[tuple] = field(default_factory=list)  # its clauses, for ground calls
    where: str = ""  # the file and line of its first clause, for its code's name


class GuardCompiler:
    """Compiles guards against a symbol table and the relations' registry."""

    def __init__(self, symbols: Symbols, relations: dict[tuple[str, int], CompiledRelation]):
        self.symbols = symbols
        self.relations = relations
        self.where = ""  # the rule or clause being compiled (``file:line name``), for its code
        # whether the relations' provers are written (``settle_inline``): the
        # rules, compiled after, call them as they are
        self.settled = False

    def _fused(
        self, parts: list[Emit], kind: str, emit: Emit, fallback: Callable[[], Goal]
    ) -> Goal:
        """A deterministic goal written as code (``emit`` its code for a
        conjunction that holds it); ``fallback()``, its closures, where
        Python cannot compile that code (it nests too deeply)."""
        try:
            return Goal(True, test=fuse(parts, f"{self.where} {kind}"), emit=emit)
        except (CodeLimit, RecursionError, MemoryError):
            return fallback()

    def relation(self, key: tuple[str, int]) -> CompiledRelation:
        """The registry's entry for ``key``, made empty on first reference (a
        guard or clause may call a relation compiled after it, or itself)."""
        rel = self.relations.get(key)
        if rel is None:
            rel = self.relations[key] = CompiledRelation(*key)
        return rel

    def compile(self, node: ast.GuardNode, slots: Slots, searched: bool = False) -> Goal:
        """A guard's goal. ``searched``: a rule's guard or while condition,
        its search counted as the meaning counts it (``compiler.
        _searched_conjunction``): a call ground but for ``_``s when it is
        called gives its first solution alone, and each later solution of
        one of its goals is a backtrack, held to ``MAX_GUARD_RETRIES``."""
        if isinstance(node, ast.TrueGuard):
            return TRUE_GOAL
        if isinstance(node, ast.AndGuard):
            if not searched:
                return self._conj([self.compile(p, slots) for p in node.parts])
            goals = []
            for part in node.parts:
                test = _as_a_test(part, slots)  # (before the call: it marks what it binds)
                goal = self.compile(part, slots)
                if not goal.det and isinstance(part, ast.CallGuard) and test is not False:
                    goal = _first_if_ground(goal, part, slots, test is True)
                goals.append(goal)
            return self._conj(goals, counted=True, first_part=True)
        if isinstance(node, ast.NotGuard):
            outside = set(slots.ground)  # no binding leaves a negation
            none = self._exists(node.guard, slots, negated=True)
            slots.nested += 1
            inner = self.compile(node.guard, slots)
            slots.nested -= 1
            slots.ground = outside
            closures = lambda: Goal(True, test=_negation(inner))  # noqa: E731
            if none is not None:  # (no such fact: one test, with no loop)
                return self._fused([none], "negation", none, closures)
            code = inner.emit
            if code is not None:
                emit = negation_emit(code)
                return self._fused([emit], "negation", emit, closures)
            return closures()
        if isinstance(node, ast.ForallGuard):
            outside = set(slots.ground)
            slots.nested += 1
            cond = self.compile(node.cond, slots)
            then = self.compile(node.then, slots)
            slots.nested -= 1
            slots.ground = outside
            return Goal(True, test=_forall(cond, then))
        if isinstance(node, ast.CompareGuard):
            goal = self._compare(node, slots)
            terms = [node.left, node.right]
        elif isinstance(node, ast.CallGuard):
            goal = self._call(node, slots)
            terms = [node.term]
        else:
            raise AssertionError(f"not a guard: {node!r}")
        for t in terms:
            slots.seen.update(term_vars(t, []))
        if not goal.det:
            slots.retry = True
        return goal

    def _exists(self, node: ast.GuardNode, slots: Slots, negated: bool = False) -> Emit | None:
        """Code for whether a fact call whose arguments are ``_`` but for at
        most one ground first or second (``on(_, B)``) has a solution."""
        if not isinstance(node, ast.CallGuard) or not isinstance(node.term, ast.Compound):
            return None
        args = node.term.args
        sig = self.symbols.lookup(node.term.functor, len(args))
        if sig is None or sig.kind not in (PERCEPT, BELIEF, FACT):
            return None
        named = [k for k, a in enumerate(args) if not (isinstance(a, ast.Var) and a.name == "_")]
        if len(named) > 1 or (named and (named[0] > 1 or not known_ground(args[named[0]], slots))):
            return None
        if named and len(args) == 1:  # a ground fact call, which needs no index
            return None
        at = named[0] if named else None
        return exists_emit((sig.name, sig.arity), args, at, slots, _same_ground, negated)

    # ------------------------------------------------------------ conjunction

    def _conj(self, goals: list[Goal], counted: bool = False, first_part: bool = False) -> Goal:
        """``G1 & G2 & ...``, its deterministic runs fused; ``counted``: each
        solution of a goal after its first counts a backtrack (``_retried``),
        from 0 where the guard's search starts (``first_part``)."""
        goals = [g for g in goals if g is not TRUE_GOAL]
        if not goals:
            return TRUE_GOAL
        if len(goals) == 1:
            return goals[0]
        if all(g.det for g in goals):
            if any(g.emit for g in goals):
                parts = [g.emit or call_emit(g.test) for g in goals]
                closures = [Goal(True, test=g.test) for g in goals]
                return self._fused(parts, "guard", _emit_all(parts), lambda: self._conj(closures))
            tests = [g.test for g in goals]
            if len(tests) == 2:
                t0, t1 = tests
                return Goal(
                    True, test=lambda ctx, f, trail: t0(ctx, f, trail) and t1(ctx, f, trail)
                )
            if len(tests) == 3:
                t0, t1, t2 = tests
                return Goal(
                    True,
                    test=lambda ctx, f, trail: (
                        t0(ctx, f, trail) and t1(ctx, f, trail) and t2(ctx, f, trail)
                    ),
                )

            def test_all(ctx, f, trail):
                for t in tests:
                    if not t(ctx, f, trail):
                        return False
                return True

            return Goal(True, test=test_all)
        first = goals[0]
        rest = self._conj(goals[1:], counted)
        if counted and not first.det:
            return _counted_conj(first.solve, rest, first_part)
        if counted and first_part and not rest.det:
            ftest, rsolve = first.test, rest.solve

            def solve_dn_searched(ctx, f, trail):
                ctx.guard_retries = 0
                if ftest(ctx, f, trail):
                    yield from rsolve(ctx, f, trail)

            return Goal(False, solve=solve_dn_searched)
        if first.det:
            ftest = first.test
            if rest.det:
                raise AssertionError("unreachable: all-det handled above")
            rsolve = rest.solve

            def solve_dn(ctx, f, trail):
                if ftest(ctx, f, trail):
                    yield from rsolve(ctx, f, trail)

            return Goal(False, solve=solve_dn)
        fsolve = first.solve
        if rest.det:
            rtest = rest.test

            def solve_nd(ctx, f, trail):
                for _ in fsolve(ctx, f, trail):
                    mark = len(trail)
                    if rtest(ctx, f, trail):
                        yield
                    undo(trail, mark)

            return Goal(False, solve=solve_nd)
        rsolve = rest.solve

        def solve_nn(ctx, f, trail):
            for _ in fsolve(ctx, f, trail):
                yield from rsolve(ctx, f, trail)

        return Goal(False, solve=solve_nn)

    # ------------------------------------------------------------ comparisons

    def _compare(self, node: ast.CompareGuard, slots: Slots) -> Goal:
        op = node.op
        if op == "=":
            left_ground = known_ground(node.left, slots)
            right_ground = known_ground(node.right, slots)
            if left_ground != right_ground:  # a ground value against a pattern: match
                value, pattern = (node.left, node.right) if left_ground else (node.right, node.left)
                emit = match_emit(value, pattern, slots, fresh_slots(pattern, slots))
                mark_ground(pattern, slots)
                return self._fused(
                    [emit], "match", emit, lambda: _unifier(node.left, node.right, slots)
                )
            return _unifier(node.left, node.right, slots)
        if op == "\\=":
            left = compile_term(node.left, slots)
            right = compile_term(node.right, slots)

            def not_unifiable(ctx, f, trail):
                mark = len(trail)
                ok = unify(left(f), right(f), trail)
                undo(trail, mark)
                return not ok

            return Goal(True, test=not_unifiable)
        if op == "is":
            left = compile_term(node.left, slots)
            expr = compile_expr(node.right, slots)
            mark_ground(node.left, slots)
            return Goal(True, test=lambda ctx, f, trail: unify(left(f), expr(f), trail))
        lhs = compile_expr(node.left, slots)
        rhs = compile_expr(node.right, slots)
        tests = {
            "<": lambda ctx, f, t: lhs(f) < rhs(f),
            ">": lambda ctx, f, t: lhs(f) > rhs(f),
            "=<": lambda ctx, f, t: lhs(f) <= rhs(f),
            ">=": lambda ctx, f, t: lhs(f) >= rhs(f),
            "=:=": lambda ctx, f, t: lhs(f) == rhs(f),
            "=\\=": lambda ctx, f, t: lhs(f) != rhs(f),
        }
        return Goal(True, test=tests[op])

    # ------------------------------------------------------------ calls

    def _call(self, node: ast.CallGuard, slots: Slots) -> Goal:
        term = node.term
        name = term.name if isinstance(term, ast.Atom) else term.functor
        args = [] if isinstance(term, ast.Atom) else term.args
        ground = all(known_ground(a, slots) for a in args)
        # (in a rule's guard only: in a relation's clause it stays a call, and
        # keeps the relation in the cache, as ``rests_on/2`` of programs/towers.tr
        # needs to be: an inline ``standing/2`` over a whole tower costs more
        # than its cached answers, bench/HISTORY.md)
        exists = None if ground or not slots.in_rule else self._exists(node, slots)
        if exists is not None:  # (``holding(_)``: ``_`` binds nothing, one solution is all)
            builders = [compile_term(a, slots) for a in args]
            fallback = lambda: Goal(False, solve=_fact_call((name, len(args)), builders))  # noqa: E731
            goal = self._fused([exists], "fact", exists, fallback)
        else:
            goal = self._call_goal(name, args, ground, slots)
        key = (name, len(args))
        # what a successful call is sure to have bound to ground values
        sig = self.symbols.lookup(name, len(args))
        if sig is not None and sig.kind in (PERCEPT, BELIEF, FACT):
            bound = args  # facts are ground
        elif (
            (sig is None or sig.kind != REL)
            and len(args) == 1
            and (
                name in self.symbols.types
                or name in ("int", "float", "num", "atom", "string", "term")
            )
        ):
            bound = args
        elif key in (("task", 2), ("now", 1)):
            bound = args
        elif key == ("member", 2) and known_ground(args[1], slots):
            bound = args[:1]
        elif key == ("length", 2) and known_ground(args[0], slots):
            bound = args[1:]
        elif key == ("append", 3) and known_ground(args[2], slots):
            bound = args[:2]
        elif key == ("append", 3) and known_ground(args[0], slots) and known_ground(args[1], slots):
            bound = args[2:]
        else:
            bound = []
        for a in bound:
            mark_ground(a, slots)
        return goal

    def _call_goal(self, name: str, args: list, ground: bool, slots: Slots) -> Goal:
        arity = len(args)
        builders = [compile_term(a, slots) for a in args]
        key = (name, arity)
        sig = self.symbols.lookup(name, arity)
        if sig is not None and sig.kind == REL:
            rel = self.relation(key)
            if ground:
                closures = lambda: Goal(True, test=_ground_relation_test(rel, builders))  # noqa: E731
                if all(self.symbols.float_free(t) for t in sig.arg_types):
                    # the call is a cache key as it is
                    emit = relation_emit(key, args, slots, rel, prove_cached, self.settled)
                    return self._fused([emit], "relation", emit, closures)
                return closures()
            return Goal(False, solve=_relation_call(rel, builders))
        if sig is not None and sig.kind in (PERCEPT, BELIEF, FACT):
            closures = lambda: Goal(False, solve=_fact_call(key, builders))  # noqa: E731
            if ground:
                emit = fact_emit(key, args, slots, _same_ground)
                return self._fused([emit], "fact", emit, closures)
            return closures()
        texpr = None
        if arity == 1 and name in self.symbols.types:
            texpr = self.symbols.types[name]
        elif arity == 1 and name in ("int", "float", "num", "atom", "string", "term"):
            texpr = ast.TypeRef(name)
        if texpr is not None:
            if ground:
                symbols, (b0,) = self.symbols, builders
                closures = lambda: Goal(  # noqa: E731
                    True, test=lambda ctx, f, trail: symbols.has_type(b0(f), texpr)
                )
                size = self.symbols.size(texpr)
                members = self.symbols.members(texpr) if size is not None and size <= 4096 else None
                kinds = {type(m) for m in members} if members is not None else set()
                if members is not None and len(kinds) == 1 and kinds <= {str, int}:
                    emit = type_emit(args[0], slots, frozenset(members), kinds.pop())
                    return self._fused([emit], "type", emit, closures)
                return closures()
            return Goal(False, solve=type_call(self.symbols, texpr, builders[0]))
        builtin = _BUILTINS.get(key)
        if builtin is not None:
            return Goal(False, solve=builtin(*builders))
        raise TRRuntimeError(f"cannot compile a call of {name}/{arity}")


def _named_args(part: ast.GuardNode) -> list[ast.TermNode]:
    """A call's arguments but its lone ``_``s."""
    if not isinstance(part, ast.CallGuard) or isinstance(part.term, ast.Atom):
        return []
    return [a for a in part.term.args if not (isinstance(a, ast.Var) and a.name == "_")]


def _as_a_test(part: ast.GuardNode, slots: Slots) -> bool | None:
    """Whether a call's arguments are ground but for ``_``s when it is
    called: ``True`` sure to be, ``False`` sure not to be (a variable of them
    occurs first here: nothing before can have bound it), ``None`` if that
    is only known then."""
    named = _named_args(part)
    if all(known_ground(a, slots) for a in named):
        return True
    if any(n not in slots.seen for a in named for n in term_vars(a, [])):
        return False
    return None


def _first_if_ground(goal: Goal, part: ast.CallGuard, slots: Slots, sure: bool) -> Goal:
    """A nondeterministic call of a rule's guard: its first solution alone
    when its arguments are ground but for ``_``s as it is called (``sure``
    to be, or found so then), as the meaning has it (``compiler._first_if_ground``)."""
    if sure:
        return Goal(True, test=goal.once())
    named = [compile_term(a, slots) for a in _named_args(part)]
    solve = goal.solve

    def first_if_ground(ctx, f, trail):
        if all(is_ground(b(f)) for b in named):
            for _ in solve(ctx, f, trail):
                yield
                return
        else:
            yield from solve(ctx, f, trail)

    return Goal(False, solve=first_if_ground)


def _counted_conj(fsolve: Solve, rest: Goal, first_part: bool) -> Goal:
    """``first & rest`` in a searched guard, the first nondeterministic: its
    solutions after the first are backtracks (``ctx.guard_retries``, set to
    0 here where the search starts: ``first_part``)."""
    if rest.det:
        rtest = rest.test

        def solve_nd(ctx, f, trail):
            if first_part:
                ctx.guard_retries = 0
            tried = False
            for _ in fsolve(ctx, f, trail):
                if tried:
                    _retried(ctx)
                tried = True
                mark = len(trail)
                if rtest(ctx, f, trail):
                    yield
                undo(trail, mark)

        return Goal(False, solve=solve_nd)
    rsolve = rest.solve

    def solve_nn(ctx, f, trail):
        if first_part:
            ctx.guard_retries = 0
        tried = False
        for _ in fsolve(ctx, f, trail):
            if tried:
                _retried(ctx)
            tried = True
            yield from rsolve(ctx, f, trail)

    return Goal(False, solve=solve_nn)


def _retried(ctx) -> None:
    ctx.guard_retries += 1
    if ctx.guard_retries > limits.MAX_GUARD_RETRIES:
        raise TRRuntimeError(search_too_large())


def _unifier(left_node: ast.TermNode, right_node: ast.TermNode, slots: Slots) -> Goal:
    """``=`` by unification, as closures."""
    left = compile_term(left_node, slots)
    right = compile_term(right_node, slots)
    return Goal(True, test=lambda ctx, f, trail: unify(left(f), right(f), trail))


def _emit_all(parts: list[Emit]) -> Emit:
    def emit(src) -> None:
        for part in parts:
            part(src)

    return emit


def _negation(inner: Goal) -> Test:
    def test_not(ctx, f, trail):
        mark = len(trail)
        found = inner.holds(ctx, f, trail)
        undo(trail, mark)
        return not found

    return test_not


def _forall(cond: Goal, then: Goal) -> Test:
    def test_forall(ctx, f, trail):
        mark = len(trail)
        try:
            for _ in cond.solutions(ctx, f, trail):
                inner = len(trail)
                ok = then.holds(ctx, f, trail)
                undo(trail, inner)
                if not ok:
                    return False
            return True
        finally:
            undo(trail, mark)

    return test_forall


def _indexable(t: Term) -> bool:
    tt = type(t)
    if tt is str or tt is int or tt is float or tt is String:
        return True
    return tt is tuple and is_ground(t)


def _fact_call(key: tuple[str, int], builders: list[Builder]) -> Solve:
    """Match against the belief store's facts for ``key``, through the index on
    the first argument, or else the second, when it is bound.

    While the agent evaluates a task, ``ctx.reading`` collects what each call
    looked at (the whole predicate, or one index bucket), so that the task need
    not be evaluated again until one of those changes."""
    name, arity = key
    if arity == 0:

        def solve0(ctx, f, trail):
            table = ctx.store.table(key)
            if ctx.reading is not None:
                ctx.reading.append(table.whole)
            if name in table.facts:
                yield

        return solve0

    def solve_facts(ctx, f, trail):
        table = ctx.store.table(key)
        args = [deref(b(f)) for b in builders]
        first = args[0]
        reading = ctx.reading
        if _indexable(first):
            if reading is not None:
                reading.append(table.first_read(first))
            if arity == 1:
                fact = (name, first)
                if (fact_key(fact) if table.numeric else fact) in table.facts:
                    yield
                return
            candidates = table.by_first.get(first)
            if not candidates:
                return
            # (where facts hold numbers, the bucket of 1 holds 1.0's facts too)
            rest = range(1 if table.numeric else 2, arity + 1)
        elif arity >= 2 and _indexable(args[1]):
            if reading is not None:
                reading.append(table.second_read(args[1]))
            candidates = table.by_second.get(args[1])
            if not candidates:
                return
            rest = range(1, arity + 1) if table.numeric else (1, *range(3, arity + 1))
        else:
            if reading is not None:
                reading.append(table.whole)
            candidates = table.facts
            rest = range(1, arity + 1)
        mark = len(trail)
        for fact in candidates.values():
            for i in rest:
                if not unify(args[i - 1], fact[i], trail):
                    break
            else:
                yield
            undo(trail, mark)

    return solve_facts


def _same_ground(a: Term, b: Term) -> bool:
    """Two ground terms equal as terms (``==`` takes 1 for 1.0, which unification does not)."""
    return unify(a, b, [])


def _ground_relation_test(rel: CompiledRelation, builders: list[Builder]) -> Test:
    """A relation call whose arguments are sure to be ground, but may hold a
    float (the generated code of ``trlang.fast.codegen.relation_emit`` does the
    others): a test, answered from the cache where the call is a key."""
    key = (rel.name, rel.arity)

    def test_rel(ctx, f, trail):
        args = [b(f) for b in builders]
        if rel.inline:  # no cache to ask (see settle_inline)
            if ctx.reading is None:
                return rel.prove_untracked(ctx, trail, *args)
            return rel.prove_ground(ctx, (key, *args), trail)
        found = _call_key(key, args)  # None: a float in the arguments
        if ctx.relation_cache is None or found is None:
            return rel.prove_ground(ctx, (key, *args), trail)
        return ask_cached(ctx, rel, found[0], trail)

    return test_rel


def ask_cached(ctx, rel: CompiledRelation, call: tuple, trail: list) -> bool:
    """A ground call answered from the cache (its token read), or else proved
    and kept (``prove_cached``). The generated code of
    ``trlang.fast.codegen.relation_emit`` does the same inline."""
    hit = ctx.relation_cache.get(call)
    if hit is None:
        return prove_cached(ctx, rel, call, trail)
    if ctx.reading is not None:
        ctx.reading.append(hit[1])
    return hit[0]


def prove_cached(ctx, rel: CompiledRelation, call: tuple, trail: list) -> bool:
    """A ground call not in the cache: a test (it binds nothing, and one proof
    is as good as any). Its answer is kept in ``ctx.relation_cache`` with
    what it read, until one of those reads changes; so a recursive relation
    over a tower re-proves only the part that changed."""
    outer = ctx.reading
    reads: list[int] = []
    ctx.reading = reads
    try:
        found = rel.prove_ground(ctx, call, trail)
    finally:
        ctx.reading = outer
    token = ctx.remember_relation(call, found, reads)
    if outer is not None:
        outer.append(token)  # what reads the answer reads its token, not all it read
    return found


def _relation_call(rel: CompiledRelation, builders: list[Builder]) -> Solve:
    """Clauses in source order, one generator frame per level of recursion
    (as deep relations need). When the agent keeps a cache, a call whose
    arguments turn out to be ground is a test (``ask_cached``), and one
    with variables is answered from its table (``_answers``)."""
    key = (rel.name, rel.arity)

    def solve_rel(ctx, f, trail):
        args = [b(f) for b in builders]
        cache = ctx.relation_cache
        if cache is not None:
            keyed = _call_key(key, args)
            if keyed is not None:
                call, ground = keyed
                if ground:
                    if ask_cached(ctx, rel, call, trail):
                        yield
                    return
                answers = _answers(ctx, rel, call, args, trail)
                if answers is not None:
                    mark = len(trail)
                    for answer in answers:
                        for a, v in zip(args, answer, strict=True):
                            if not unify(a, v, trail):
                                break
                        else:
                            yield
                        undo(trail, mark)
                    return
        yield from _clause_solutions(ctx, rel, args, trail)

    return solve_rel


def _clause_solutions(ctx, rel: CompiledRelation, args: list, trail: list) -> Iterator[None]:
    """The solutions of a call by its clauses, in order. (Each generator level
    counts against Python's recursion limit, so a clause's body is entered
    without the ``Goal.solutions`` wrapper.)"""
    mark = len(trail)
    for clause in rel.clauses:
        cf = new_env(clause.n_slots)
        for arg, head in zip(args, clause.head, strict=True):
            if not unify(arg, head(cf), trail):
                break
        else:
            body = clause.body
            if body.det:
                if body.test(ctx, cf, trail):
                    yield
            else:
                yield from body.solve(ctx, cf, trail)
        undo(trail, mark)


#: answers a table keeps at most (more, and the call is answered by its clauses)
MAX_ANSWERS = 256
#: tables being filled inside one another at most (deeper calls use the clauses)
MAX_TABLE_DEPTH = 16

_HOLE = object()  # marks a variable of the call in a table's key


def _answers(ctx, rel: CompiledRelation, call: tuple, args: list, trail: list) -> tuple | None:
    """Every answer of a call with variables, each as its arguments resolved,
    in the clauses' order: its *table*, kept in ``ctx.relation_cache`` with
    what it read until one of those reads changes, so that many tasks asking
    the same question (``goal_on(X, S)`` over every task's tower) have it
    worked out once. ``None`` where a table would not give exactly what the
    clauses give: an answer that is not ground, too many answers, a call
    already being tabled (a left recursion), or an error on the way (which the
    clauses, asked lazily, might never reach)."""
    cache = ctx.relation_cache
    hit = cache.get(call)
    if hit is not None:
        kept = hit[0]
        if ctx.reading is not None and kept is not None:
            ctx.reading.append(hit[1])
        return kept
    filling = ctx.tables_filling
    if len(filling) >= MAX_TABLE_DEPTH or call in filling:
        return None
    filling.add(call)
    outer, ctx.reading = ctx.reading, []
    mark = len(trail)
    answers: list = []
    complete = True
    try:
        for _ in _clause_solutions(ctx, rel, args, trail):
            answer = tuple([ground_or_none(a) for a in args])
            if None in answer or len(answers) >= MAX_ANSWERS:
                complete = False
                break
            answers.append(answer)
    except TRRuntimeError:  # (too deep a recursion is not retried: it would recurse again)
        complete = False
    finally:
        undo(trail, mark)
        reads, ctx.reading = ctx.reading, outer
        filling.discard(call)
    if not complete:
        ctx.remember_relation(call, None, ())  # (until the cache is emptied)
        return None
    table = tuple(answers)
    token = ctx.remember_relation(call, table, reads)
    if outer is not None:
        outer.append(token)
    return table


def _call_key(key: tuple[str, int], args: list) -> tuple[tuple, bool] | None:
    """``((key, *args), ground)``: the arguments resolved, each unbound
    variable replaced by a hole numbered by first occurrence; ``None`` if a
    float is in them (``1 == 1.0`` would make two different calls one key)."""
    holes: dict[Var, tuple] = {}
    out: list[Term] = [key]
    for a in args:
        a = _key_term(a, holes)
        if a is None:
            return None
        out.append(a)
    return tuple(out), not holes


#: nodes of a call's arguments past which the call is not kept in the cache
#: (its key would cost a walk of them at every call: the clauses are asked)
KEY_SIZE_MOST = 10_000


def _key_term(t: Term, holes: dict) -> object:
    t = deref(t)
    tt = type(t)
    if tt is tuple:
        small = small_size(t, False)
        if small < 0:  # (large: measured, once, minding shared subterms)
            measured = measure(t)
            if measured is not None:
                size, _depth, floats = measured
                return None if floats or size > KEY_SIZE_MOST else t
    if tt is Var:
        hole = holes.get(t)
        if hole is None:
            hole = holes[t] = (_HOLE, len(holes))
        return hole
    if tt is float:
        return None
    if tt is not tuple:
        return t
    if t[0] == CONS and len(t) == 3:  # a list: its tail iteratively
        items = []
        while type(t) is tuple and len(t) == 3 and t[0] == CONS:
            item = _key_term(t[1], holes)
            if item is None:
                return None
            items.append(item)
            t = deref(t[2])
        tail = _key_term(t, holes)
        return None if tail is None else make_list(items, tail)
    out = [t[0]]
    for x in t[1:]:
        x = _key_term(x, holes)
        if x is None:
            return None
        out.append(x)
    return tuple(out)


# ---------------------------------------------------------------- built-in relations


def _recorded(read: int, meaning: Callable[..., Solve]) -> Callable[..., Solve]:
    """The meaning's built-in that reads the clock or the tasks, with its read
    recorded for incremental evaluation."""

    def make(*builders: Builder) -> Solve:
        solve = meaning(*builders)

        def recorded(ctx, f, trail):
            if ctx.reading is not None:
                ctx.reading.append(read)
            return solve(ctx, f, trail)

        return recorded

    return make


_BUILTINS: dict[tuple[str, int], Callable[..., Solve]] = {
    **BUILTINS,
    ("task", 2): _recorded(TASKS_READ, BUILTINS[("task", 2)]),
    ("now", 1): _recorded(NOW_READ, BUILTINS[("now", 1)]),
}


# ---------------------------------------------------------------- procedures


@dataclass
class CompiledRule:
    """A rule's fast forms: its guard tried in one function (``attempt``),
    its guard and while condition as goals that record their reads, and
    its actions or call built in one function. (Everything else about the
    rule is its meaning's, ``compiler.Rule``.)"""

    # ``attempt(ctx, args, trail)``: the rule tried on its procedure's
    # arguments: ``(values, bindings)`` if the guard holds, else ``None``
    # (the bindings are left on the trail for the caller to undo)
    attempt: Callable[..., tuple[list, tuple] | None]
    code: RuleCode  # what ``attempt`` is written from
    guard: Goal
    while_cond: Goal | None
    n_slots: int
    binding_slots: tuple[int, ...]
    # the tuple of ground primitive actions, or the ground call (checked
    # where that is not sure); ``None`` for a rule of another kind
    prims: Callable[[Env], tuple] | None
    call: Builder | None

    def env(self, params: tuple, bindings: tuple | None = None) -> Env:
        """A fresh env; with ``bindings``, the guard's variables preset to them."""
        env = new_env(self.n_slots, params)
        if bindings is not None:
            for slot, value in zip(self.binding_slots, bindings, strict=True):
                env[slot] = value
        return env


@dataclass
class CompiledProc:
    name: str
    params: list[str]
    rules: list[CompiledRule]
    # ``choose(ctx, args, start, marks)``: its rules from ``start`` on in one
    # function (``trlang.fast.codegen.fuse_choose``); ``None`` where a rule can go
    # on without its guard holding (``or_while``, ``min_time``, ``commit_while``)
    # or Python cannot compile it
    choose: Callable[..., tuple | None] | None = None
    # ``choose_untracked(ctx, args)``: the same from the first rule, for an
    # evaluation that records no reads (``trlang.fast.codegen.Source.untracked``)
    choose_untracked: Callable[..., tuple | None] | None = None

    @property
    def arity(self) -> int:
        return len(self.params)


#: what generated code cannot be compiled from (the part is then left to closures)
TOO_DEEP = (CodeLimit, RecursionError, MemoryError)


def compile_procedure(
    proc: ast.Proc, gc: GuardCompiler, symbols: Symbols, slot_names: list[tuple[str, ...]]
) -> CompiledProc:
    """The fast forms of a procedure; ``slot_names``: each rule's variables in
    the order of the meaning's slots (``compiler.Rule.slot_names``), which
    this compiler's slots follow, so that a rule's values are laid out alike."""
    params = [p.name for p in proc.params]
    rules = [
        compile_rule(proc.name, i + 1, r, params, gc, symbols, names)
        for i, (r, names) in enumerate(zip(proc.rules, slot_names, strict=True))
    ]
    choose = choose_untracked = None
    if all(r.while_kind is None and r.min_time is None for r in proc.rules):
        where = f"{proc.span.file}:{proc.span.line} procedure {proc.name}"
        try:
            choose = fuse_choose([r.code for r in rules], where)
            choose_untracked = fuse_choose([r.code for r in rules], where, untracked=True)
        except TOO_DEEP:  # (rule by rule, each its own code)
            choose = choose_untracked = None
    return CompiledProc(proc.name, params, rules, choose, choose_untracked)


def compile_rule(
    proc: str,
    index: int,
    rule: ast.Rule,
    params: list[str],
    gc: GuardCompiler,
    symbols: Symbols,
    slot_names: tuple[str, ...],
) -> CompiledRule:
    where = gc.where = f"{rule.span.file}:{rule.span.line} {proc} rule {index}"
    slots = Slots(params)
    for name in slot_names:
        slots.slot(name)
    guard = gc.compile(rule.guard, slots, searched=True)
    sure = set(slots.ground)  # the slots sure to be ground once the guard holds

    def sure_ground(node: ast.TermNode) -> bool:
        inside, slots.ground = slots.ground, sure
        try:
            return known_ground(node, slots)
        finally:
            slots.ground = inside

    def built(nodes: Sequence[ast.TermNode], as_tuple: bool) -> Callable:
        """The term of the node, or the tuple of the nodes' terms, in one
        function where Python can compile it, else by closures."""
        try:
            return fuse_build(nodes, slots, as_tuple, f"{where} action")
        except TOO_DEEP:
            builders = [compile_term(n, slots) for n in nodes]
            if as_tuple:
                return lambda values: tuple([b(values) for b in builders])
            return builders[0]

    def action_term(node: ast.TermNode, what: str) -> Builder:
        """The builder of an action term (over the resolved env), checking
        that it is ground unless that is sure."""
        if constant_value(node)[0]:
            return compile_term(node, slots)
        build = built([node], False)
        if sure_ground(node):  # (ground: held to its size alone)
            return lambda values: sized_term(build(values), what)
        return lambda values: ground_value(build(values), what)

    def actions_builder(calls: Sequence[ast.TermNode]) -> Callable:
        """The tuple of a rule's actions: built once if they are constants,
        in one function if they are sure to be ground."""
        if not all(constant_value(c)[0] for c in calls) and all(sure_ground(c) for c in calls):
            build = built(calls, True)
            return lambda values: sized_terms(build(values), "the action")
        return _actions_builder(calls, [action_term(c, "the action") for c in calls])

    bound = [n for n in guard_vars(rule.guard, []) if slots.index[n] >= slots.n_params]
    binding_slots = tuple(slots.index[n] for n in bound)
    while_cond = (
        gc.compile(rule.while_cond, slots, searched=True) if rule.while_cond is not None else None
    )
    if rule.min_time is not None:
        compile_expr(rule.min_time, slots)  # (its variables' slots, as the meaning has them)
    prims: Callable[[Env], tuple] | None = None
    call: Builder | None = None
    action = rule.action
    if isinstance(action, ast.ActionList):
        calls = action.calls
        first = calls[0]
        fname = first.name if isinstance(first, ast.Atom) else first.functor
        farity = 0 if isinstance(first, ast.Atom) else len(first.args)
        sig = symbols.lookup(fname, farity)
        if sig is not None and sig.kind == PROC:
            call = action_term(first, "the procedure call")
        else:
            prims = actions_builder(calls)
    elif isinstance(action, ast.TimedSequence):  # (built by the meaning: slots alike only)
        for step in action.steps:
            for c in step.actions:
                compile_term(c, slots)
            if step.duration is not None:
                compile_expr(step.duration, slots)
    for u in rule.updates:
        for a in u.args:
            compile_term(a, slots)
    assert tuple(slots.index) == slot_names, "a rule's slots laid out unlike its meaning's"
    code = RuleCode(slots.n_params, len(slots), _code_of(guard), frozenset(sure), binding_slots)
    try:
        attempt = fuse_attempt(code, where)
    except TOO_DEEP:
        attempt = _closure_attempt(guard, len(slots), binding_slots)
    return CompiledRule(
        attempt=attempt,
        code=code,
        guard=guard,
        while_cond=while_cond,
        n_slots=len(slots),
        binding_slots=binding_slots,
        prims=prims,
        call=call,
    )


def _closure_attempt(guard: Goal, n_slots: int, binding_slots: tuple[int, ...]) -> Callable:
    """``fuse_attempt``'s function, by the guard's closures."""

    def attempt(ctx, args, trail):
        env = new_env(n_slots, args)
        if not guard.holds(ctx, env, trail):
            return None
        values = resolve_all(env)
        return values, tuple(values[i] for i in binding_slots)

    return attempt


def _actions_builder(calls: Sequence[ast.TermNode], builders: list[Builder]) -> Callable:
    """The tuple of a rule's actions: built once if they are constants."""
    consts = [constant_value(c) for c in calls]
    if all(ok for ok, _ in consts):
        actions = tuple(value for _, value in consts)
        return lambda f: actions
    if len(builders) == 1:
        (build,) = builders
        return lambda f: (build(f),)
    return lambda f: tuple([b(f) for b in builders])


def compile_relation(
    key: tuple[str, int], clauses: list[ast.Clause | ast.Fact], gc: GuardCompiler
) -> CompiledRelation:
    rel = gc.relation(key)
    if clauses:
        rel.where = f"{clauses[0].span.file}:{clauses[0].span.line}"
    rel.clauses = [_compile_clause(item, gc, key) for item in clauses]
    rel.ground = [_ground_clause(item, gc, key) for item in clauses]
    try:
        rel.profile = relation_profile(rel.ground, rel)  # (its provers: see settle_inline)
    except TOO_DEEP:  # (its code is not written: it counts as calling closures)
        rel.profile = [(True, []) for _ in clauses]
    return rel


def _what(rel: CompiledRelation) -> str:
    return f"{rel.where} relation {rel.name}/{rel.arity}"


def settle_inline(relations: dict[tuple[str, int], CompiledRelation]) -> None:
    """Which relations are *inline*, proved at once and never kept in the
    relation cache (see ``fusion.relation_emit``): those whose
    clauses are lookups and tests in generated code (no part that searches,
    as a call with unbound arguments does), calling only such relations, and
    each clause at most one relation that can call it back. Such a proof
    costs at most a few steps per part of its arguments (``ordered`` over a
    list: one lookup a block), less than the cache's keys, which are built and
    hashed whole at every level. Any other relation may search, or branch
    its recursion, and its answers are kept."""
    calls = {rel: {c for _, callees in rel.profile for c in callees} for rel in relations.values()}
    reach: dict[CompiledRelation, set] = {}
    for rel in calls:  # the relations each one can call, at any depth
        seen, work = set(), list(calls[rel])
        while work:
            r = work.pop()
            if r not in seen:
                seen.add(r)
                work.extend(calls.get(r, ()))
        reach[rel] = seen
    inline = {
        rel
        for rel in calls
        if not any(closures for closures, _ in rel.profile)
        and all(sum(rel in reach[c] for c in callees) <= 1 for _, callees in rel.profile)
    }
    changed = True
    while changed:  # and all they call is inline too
        changed = False
        for rel in list(inline):
            if not calls[rel] <= inline:
                inline.discard(rel)
                changed = True
    for rel in calls:
        rel.inline = rel in inline
    for rel in calls:  # (written now: each knows which of the relations it calls are inline)
        try:
            rel.prove_ground = fuse_relation(rel.ground, rel, _what(rel))
            rel.prove_untracked = fuse_relation(rel.ground, rel, _what(rel), untracked=True)
        except TOO_DEEP:  # (its clauses' closures, which record their reads)
            rel.prove_ground, rel.prove_untracked = _closure_provers(rel)


def _closure_provers(rel: CompiledRelation) -> tuple[Callable, Callable]:
    """``prove_ground`` and ``prove_untracked`` by the relation's closures
    (where Python cannot compile its code): the trail left as it was."""

    def prove(ctx, call, trail):
        mark = len(trail)
        try:
            for _ in _clause_solutions(ctx, rel, list(call[1:]), trail):
                return True
            return False
        finally:
            undo(trail, mark)

    def prove_untracked(ctx, trail, *args):
        return prove(ctx, (None, *args), trail)

    return prove, prove_untracked


def _compile_clause(item: ast.Clause | ast.Fact, gc: GuardCompiler, key: tuple) -> Clause:
    gc.where = f"{item.span.file}:{item.span.line} {key[0]}/{key[1]} clause"
    slots = Slots()
    head = item.head if isinstance(item, ast.Clause) else item.term
    args = [] if isinstance(head, ast.Atom) else head.args
    builders = [compile_term(a, slots) for a in args]
    slots.seen.update(term_vars(ast.Compound("head", args), []))
    body = gc.compile(item.body, slots) if isinstance(item, ast.Clause) else TRUE_GOAL
    return Clause(builders, body, len(slots))


def _ground_clause(item: ast.Clause | ast.Fact, gc: GuardCompiler, key: tuple) -> tuple:
    """A clause compiled for a ground call (every head variable ground), as
    ``trlang.fast.codegen.fuse_relation`` takes it."""
    gc.where = f"{item.span.file}:{item.span.line} {key[0]}/{key[1]} clause"
    slots = Slots()
    head = item.head if isinstance(item, ast.Clause) else item.term
    args = [] if isinstance(head, ast.Atom) else head.args
    for name in term_vars(ast.Compound("head", args), []):  # slots 0 .. n_head - 1
        slots.slot(name)
    n_head = len(slots)
    slots.ground = set(range(n_head))  # matched against ground arguments
    slots.valued = set(range(n_head))  # and given their values straight
    slots.seen = set(slots.index)
    body = gc.compile(item.body, slots) if isinstance(item, ast.Clause) else TRUE_GOAL
    return args, slots, n_head, len(slots), _code_of(body)


def _code_of(goal: Goal) -> Emit:
    """A goal as generated code: its own, or a call of its closure."""
    if goal is TRUE_GOAL:
        return _emit_all([])
    if goal.emit is not None:
        return goal.emit
    return call_emit(goal.once())
