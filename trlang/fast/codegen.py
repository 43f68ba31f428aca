"""Generated code: deterministic goals written out as Python functions.

The fast guard compiler (``trlang.fast.guards``) turns each goal into a
closure, whose arguments are built by closures of their own. The commonest
deterministic goals (a fact lookup on ground arguments, a relation test
answered from the cache, ``=`` matching a pattern against a ground value, a
ground value's membership of a small finite type, and the negation of any of
these or of a fact call such as ``on(_, B)``) are instead written out here as
code, with their arguments as plain Python expressions; and a conjunction of
such goals is one function, so that a guard such as ``Bs = [B1, B2 | R] &
tower([B2 | R])`` costs one call, not a dozen. Other parts are called as
their closures. A relation called with ground arguments is one function
too, its clauses inline (``fuse_relation``), and so is trying a rule: its
env, its guard and its values (``fuse_attempt``), or all of a procedure's
rules in turn (``fuse_choose``). Provers and choices are written twice: the
*tracked* form, that records what it reads, for incremental evaluation, and
the *untracked* form, for an evaluation that records nothing
(``Source.untracked``). Where no part is called as a closure, an env's slots
are Python locals.

Each function is named after the rule, procedure or relation it is written
for (with its line), and its source is kept in ``linecache``; ``trc check
--show-code`` prints them. Where Python cannot compile one (``CodeLimit``:
it nests too deeply), the caller leaves that part to closures.

Matching walks the value along the pattern, compares its constants and binds
the pattern's variables to the parts they meet, through the trail, as
unification would: it needs neither the pattern built as a term nor the
general unifier.
"""

from __future__ import annotations

import itertools
import linecache
import re
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

from trlang import ast
from trlang.compiler import constant_value
from trlang.runtime.store import fact_key
from trlang.terms import CONS, NIL, String, Var, deref, resolve, resolve_all, undo, unify

#: writes a part's statements, which do ``Source.fail`` where the part fails
Emit = Callable[["Source"], None]


class Source:
    """A function being written: its lines and the names its code uses."""

    def __init__(self, untracked: bool = False) -> None:
        self.lines: list[str] = []
        self.names: dict[str, object] = {"deref": deref, "unify": unify, "Var": Var, "undo": undo}
        self._count = 0
        self.indent = "    "
        # what a part writes where it fails: leave the function, or (for a
        # clause written inside a relation's prover) its loop
        self.fail = "return False"
        self._hoisted: dict[str, str] = {}
        self._tables: dict[tuple[str, int], str] = {}
        self._table_lines: list[str] = []
        self._facts: set[str] = set()
        # in a function that makes the env itself (``_write_attempt``): the
        # slots a match gave their first value, which need no variable
        self.assigned: set[int] | None = None
        # the untracked form of the code: for an evaluation that records no reads
        # (eager, or full re-evaluation), so it keeps none, and passes a
        # relation call's arguments as they are (``relation_emit``)
        self.untracked = untracked
        # whether the code written may leave a binding on the trail (a
        # relation's prover that never does needs not put it back)
        self.touched = False
        # what the code written calls: parts called as closures (which may
        # search), and the relations called on ground arguments
        self.closures = False
        self.callees: list = []
        # in a relation's prover: the relation, and a clause's ground calls
        # of it (when it is inline: each one line), with their arguments
        self.proving = None
        self.self_calls: list[tuple[str, list[str]]] = []
        # slot ``i`` of the env is the local ``s<i>``, not ``f[i]``: where no
        # part is called as a closure (which takes the env as a list)
        self.env_locals = False
        # values a match took apart into slots given their first value there:
        # (functor, slots) -> the local holding it, which building that term
        # again can take as it is (see ``_shape``)
        self.matched: dict[tuple, str] = {}
        # in a relation's clause: the locals its top level checked to be a
        # compound, with its functor and arity (a loop needs not check again)
        self.compounds: dict[str, tuple[str, int]] | None = None
        # locals known to hold a tuple, whose compound test needs no type test
        self.tuples: set[str] = set()
        # in a clause or rule (``begin``): the slots that are other locals
        # (``give``), and its top level's indentation
        self.aliases: dict[int, str] = {}
        self.top = ""
        self.loops = False  # (see ``_write_relation``)
        self.unpacked = False  # the parameters' locals are set at the function's start

    def line(self, text: str) -> None:
        self.lines.append(self.indent + text)

    def local(self) -> str:
        self._count += 1
        return f"v{self._count}"

    def ctx(self, attribute: str) -> str:
        """A local holding ``ctx.<attribute>`` (``store.tables``, ``reading``,
        ``relation_cache``), read once at the function's start: nothing the
        function calls leaves them changed (``guards.prove_cached`` puts
        ``reading`` back as it found it)."""
        local = self._hoisted.get(attribute)
        if local is None:
            local = self._hoisted[attribute] = "c_" + attribute.replace(".", "_")
        return local

    def table(self, key: tuple[str, int]) -> str:
        """A local holding the store's fact table for ``key``, looked up once
        at the function's start (a table, once made, is never replaced)."""
        local = self._tables.get(key)
        if local is None:
            k, tables = self.name(key), self.ctx("store.tables")
            local = self._tables[key] = f"t_{k}"
            self._table_lines.append(f"    {local} = {tables}[{k}]")
        return local

    def facts(self, key: tuple[str, int]) -> str:
        """A local holding the facts of ``key``'s table (a dict, never replaced)."""
        return self._of_table(key, "facts", "d")

    def numeric(self, key: tuple[str, int]) -> str:
        """A local holding whether ``key``'s table holds a number (which no
        proof changes: facts change between cycles)."""
        return self._of_table(key, "numeric", "n")

    def _of_table(self, key: tuple[str, int], attribute: str, prefix: str) -> str:
        t = self.table(key)
        local = f"{prefix}_{t[2:]}"
        if local not in self._facts:
            self._facts.add(local)
            self._table_lines.append(f"    {local} = {t}.{attribute}")
        return local

    def body(self) -> list[str]:
        """The function's lines, the locals of ``ctx`` and the tables first."""
        hoisted = [f"    {local} = ctx.{a}" for a, local in self._hoisted.items()]
        return hoisted + self._table_lines + self.lines

    def begin(self) -> None:
        """A clause or rule starts here, at the current indentation."""
        self.touched, self.assigned, self.matched, self.aliases = False, set(), {}, {}
        self.top = self.indent

    def slot(self, i: int) -> str:
        """The expression of the env's slot ``i``."""
        if self.env_locals:
            return self.aliases.get(i) or f"s{i}"
        return f"f[{i}]"

    def give(self, i: int, value: str) -> None:
        """Give slot ``i`` (which holds nothing yet) the value of the
        expression ``value``: where the slot is a local and ``value`` a local
        that keeps it (the clause's or rule's top level), the slot is that
        local, with no copy."""
        if self.env_locals and self.indent == self.top and _kept(value):
            self.aliases[i] = value
        else:
            self.line(f"{self.slot(i)} = {value}")

    def name(self, value: object) -> str:
        """A global of the generated code holding ``value``."""
        self._count += 1
        key = f"k{self._count}"
        self.names[key] = value
        return key


def _kept(value: str) -> bool:
    """Whether the expression ``value`` is a local, or a part of one
    (``v3[2]``), which no code changes."""
    name, _, index = value.partition("[")
    return name.isidentifier() and (not index or index[:-1].isdigit() and index[-1] == "]")


def fuse(parts: list[Emit], what: str) -> Callable:
    """``test(ctx, f, trail)``: the parts in order, in one function."""
    src = Source()
    for emit in parts:
        emit(src)
    src.line("return True")
    return _define(src, "test(ctx, f, trail)", what)


#: levels a relation's loop goes round before it hands its call to the
#: meaning's closures (``RecursionError``): an endless recursion must end as
#: the reference's does, and a long one be answered as it answers it (the
#: reference recurses a few Python frames a level, under a limit of 10,000)
LOOP_LIMIT = 1000

#: slots of a rule past which its values are resolved together
#: (``resolve_all``: one walk along each chain of bound variables, where
#: ``X0 = X1 & X1 = X2 & ...`` resolved slot by slot is quadratic), not
#: one by one (cheaper for the few slots of most rules)
RESOLVED_ONE_BY_ONE = 32


def _write_relation(
    clauses: list[tuple],
    rel,
    untracked: bool,
    profile: list | None,
    env_locals: bool,
    loop: bool = False,
) -> Source:
    """The body of ``fuse_relation``'s function; ``src.closures`` set if a
    clause calls a closure, ``src.loops`` if the last clause ends in a call
    of the relation itself that can be a loop: written again with ``loop``,
    that clause is the loop's last part, left by ``return False`` where it
    fails."""
    src = Source(untracked)
    src.env_locals = env_locals
    src.proving = rel
    src.line("mark = len(trail)")
    touched = closures = False
    # an argument that every clause's head takes apart as the same compound
    # is checked once, before the clauses (and where the loop goes round)
    common: dict[int, tuple[str, int]] = {}
    for k in range(rel.arity):
        principals = {_principal(heads[k]) for heads, *_ in clauses}
        if len(principals) == 1:
            (principal,) = principals
            if principal is not None:
                common[k] = principal
    arg = (lambda k: f"a{k}") if untracked else (lambda k: f"call[{k + 1}]")
    checks = [
        f"if not {_is_compound(arg(k), functor, arity)}: return False"
        for k, (functor, arity) in common.items()
    ]
    # (and the common compounds' arguments taken out once, for every clause)
    parts = {k: [f"c{k}_{j}" for j in range(1, arity + 1)] for k, (_, arity) in common.items()}
    src.lines += [  # (unpacked: the check said it is a compound of this arity)
        f"    c{k}_0, {', '.join(names)}, = {arg(k)}" for k, names in parts.items()
    ]
    split = _split_part(clauses, common, parts) if loop else None
    first = len(src.lines)
    for number, (heads, slots, n_head, n_slots, body) in enumerate(clauses, 1):
        last = loop and number == len(clauses)
        if last:  # (the loop's last part: its failure is the relation's)
            if split is not None:  # the clauses before it, only where it cannot hold
                src.lines[first:] = [
                    f"    if {split}.__class__ is not tuple:",
                    *("    " + x for x in src.lines[first:]),
                    "        return False",
                ]
                src.tuples = {split}
            src.fail = "return False"
        else:
            src.fail = "break"
            src.line("while True:")
            src.indent = "        "
        at = len(src.lines)
        src.line("")  # (the env, written below: which slots need a variable)
        assigned: set[int] = set()
        src.begin()
        src.closures, src.callees, src.self_calls = False, [], []
        src.compounds = {}
        for k, head in enumerate(heads):
            if isinstance(head, ast.Var) and head.name == "_":
                continue
            if untracked:  # (an argument is a local already)
                v = arg(k)
            else:
                v = src.local()
                src.line(f"{v} = {arg(k)}")
            _match(v, head, slots.slot, slots.valued, src, assigned, parts=parts.get(k))
        body(src)
        calls = src.self_calls
        if number == len(clauses) and calls and calls[-1][0] is src.lines[-1] and not src.touched:
            # the last clause ends in a call of the relation itself: a loop,
            # with that call's arguments, rather than a call (a list's length
            # in Python frames otherwise)
            src.loops = True
            if last:
                exprs = calls[-1][1]
                again = (
                    f"{', '.join(f'a{k}' for k in range(len(heads)))} = {', '.join(exprs)}"
                    if untracked
                    else f"call = ({src.name((rel.name, rel.arity))}, {', '.join(exprs)})"
                )
                src.lines[-1:] = [src.indent + again]
                # (an argument this clause took apart as the common compound needs no check)
                compounds = src.compounds or {}
                if any(compounds.get(exprs[k]) != common[k] for k in common):
                    src.lines += [src.indent + x for x in checks]
        elif last:  # (written the same way as before it was known to loop)
            raise AssertionError(f"the last clause of {rel.name}/{rel.arity} does not loop")
        given = src.assigned or set()
        src.assigned = None
        own = [i for i in range(n_head, n_slots) if i not in given]  # need a variable
        if env_locals:
            src.lines[at] = f"{src.indent}" + "; ".join(f"s{i} = Var()" for i in own)
            if not own:
                del src.lines[at]
        else:
            slot_values = ", ".join("Var()" if i in own else "None" for i in range(n_head, n_slots))
            src.lines[at] = f"{src.indent}f = [None] * {n_head}" + (
                f" + [{slot_values}]" if slot_values else ""
            )
        if last:
            break
        undo_line = "if len(trail) > mark: undo(trail, mark)"
        if src.touched:
            src.line(undo_line)
        src.line("return True")
        src.indent = "    "
        if src.touched:
            src.line(undo_line)
        touched = touched or src.touched
        closures = closures or src.closures
        if profile is not None:
            profile.append((src.closures, src.callees))
    if not touched:  # no clause binds through the trail
        del src.lines[0]
    checks = ["    " + x for x in checks]
    if loop:  # (bounded: past the bound, the closures of the meaning say what it is)
        rounds = src.name(range(LOOP_LIMIT))
        src.lines = checks + [f"    for _ in {rounds}:"] + ["    " + x for x in src.lines]
        src.line(f"raise RecursionError('{rel.name}/{rel.arity} loops past {LOOP_LIMIT} levels')")
    else:
        src.lines = checks + src.lines
        src.line("return False")
    src.closures = closures
    return src


def _split_part(clauses: list[tuple], common: dict, parts: dict) -> str | None:
    """In a relation whose last clause loops, the local of a part of a
    common compound that is a constant (no tuple) in every clause before the
    last, and a compound in the last: the loop goes round where it is a
    tuple, which the clauses before cannot match (``ordered``: the base
    clause ``[B]`` has ``[]`` where the loop has ``[B2 | Bs]``; so a level
    tests whether it is a tuple, not whether it is ``[]`` and then a tuple)."""
    for k in common:
        for j, local in enumerate(parts[k]):
            kinds = [_part_kind(heads[k], j) for heads, *_ in clauses]
            if kinds[-1] == "compound" and all(kind == "constant" for kind in kinds[:-1]):
                return local
    return None


def _part_kind(head: ast.TermNode, j: int) -> str | None:
    """Whether argument ``j`` of a compound (or list) pattern is a constant
    that no tuple matches, a compound pattern, or something else (None)."""
    if isinstance(head, ast.ListTerm):
        if j == 0:
            arg = head.items[0]
        elif len(head.items) > 1:
            arg = ast.ListTerm(head.items[1:], head.tail)
        else:
            arg = head.tail if head.tail is not None else ast.Atom(NIL)
    elif isinstance(head, ast.Compound):
        arg = head.args[j]
    else:
        return None
    if isinstance(arg, (ast.Atom, ast.Num, ast.Str)):
        return "constant"
    if isinstance(arg, ast.Compound) or (isinstance(arg, ast.ListTerm) and arg.items):
        return "compound"
    return None


def relation_profile(clauses: list[tuple], rel) -> list[tuple[bool, list]]:
    """For each clause of a relation's ground prover: whether it calls a
    closure, and the relations it calls on ground arguments (what
    ``guards.settle_inline`` decides by, before the provers are written)."""
    profile: list[tuple[bool, list]] = []
    _write_relation(clauses, rel, False, profile, env_locals=False)
    return profile


def fuse_relation(clauses: list[tuple], rel, what: str, untracked: bool = False) -> Callable:
    """``prove(ctx, call, trail) -> bool`` for a relation called with ground
    arguments (``call`` is ``(key, *args)``): its clauses in order, in one
    function, each a loop left where it fails. A clause is ``(heads, slots,
    n_head, n_slots, body)``: the head matched, its variables assigned straight
    into a fresh env (slots ``0 .. n_head - 1``; locals where no part is a
    closure), then the body, whose own variables a match meets first are
    assigned too (as in ``_write_attempt``). Where the last clause ends in a
    call of an inline relation's own (``ordered([B2 | Bs])``), the function
    loops with that call's arguments instead. The trail is left as it was.

    With ``untracked``, ``prove_untracked(ctx, trail, *args)``: the same proof in
    the untracked form (see ``Source.untracked``)."""
    src = _write_relation(clauses, rel, untracked, None, env_locals=False)
    if not src.closures:  # (then no part takes the env as a list)
        src = _write_relation(clauses, rel, untracked, None, env_locals=True)
        if src.loops:
            src = _write_relation(clauses, rel, untracked, None, env_locals=True, loop=True)
    if untracked:
        params = "".join(f", a{k}" for k in range(rel.arity))
        return _define(src, f"prove_untracked(ctx, trail{params})", what)
    return _define(src, "prove(ctx, call, trail)", what)


@dataclass(frozen=True)
class RuleCode:
    """What a rule's generated code is written from: its env's size (the
    procedure's parameters, then the rule's own variables), its guard's code,
    the slots sure to be ground once the guard holds, and the guard's bindings."""

    n_params: int
    n_slots: int
    guard: Emit
    sure: frozenset[int]
    binding_slots: tuple[int, ...]


def _write_attempt(rule: RuleCode, src: Source, found: str, undo_first: bool = False) -> None:
    """A fresh env, the guard (``src.fail`` where it fails), then ``return``
    ``found`` followed by the values and bindings (see ``fuse_attempt``), the
    trail undone first if ``undo_first`` (and the guard may bind through
    it: ``src.touched`` says so afterwards). The env's slots are locals
    (``Source.env_locals``) unless the guard calls a closure."""
    start, closures = len(src.lines), src.closures
    src.closures = src.touched = False
    _write_attempt_as(rule, src, found, undo_first, env_locals=False)
    if not src.closures:
        del src.lines[start:]
        src.touched = False
        _write_attempt_as(rule, src, found, undo_first, env_locals=True)
    src.closures = closures or src.closures


def _write_attempt_as(
    rule: RuleCode, src: Source, found: str, undo_first: bool, env_locals: bool
) -> None:
    own = range(rule.n_params, rule.n_slots)
    src.env_locals = env_locals
    if env_locals and rule.n_params and not src.unpacked:
        src.line(f"{', '.join(f's{i}' for i in range(rule.n_params))}, = args")
    src.line("f = args")
    at = len(src.lines) - 1
    touched = src.touched
    src.begin()
    src.touched = touched
    rule.guard(src)
    assigned, src.assigned = src.assigned or set(), None
    if env_locals:
        fresh = [f"s{i} = Var()" for i in own if i not in assigned]
        if fresh:
            src.lines[at] = src.indent + "; ".join(fresh)
        else:
            del src.lines[at]
    elif own:
        new = ", ".join("None" if i in assigned else "Var()" for i in own)
        src.lines[at] = f"{src.indent}f = [*args, {new}]"
    parts = []
    for i in range(rule.n_slots):
        if i < rule.n_params or i in assigned:
            parts.append(src.slot(i))
        elif rule.n_slots > RESOLVED_ONE_BY_ONE:
            parts.append(src.slot(i))
        elif i in rule.sure:
            parts.append(f"deref({src.slot(i)})")
        else:
            parts.append(f"resolve({src.slot(i)})")
    src.env_locals = False
    if rule.n_slots > RESOLVED_ONE_BY_ONE:
        src.line(f"v = resolve_all([{', '.join(parts)}])")
    else:
        src.line(f"v = [{', '.join(parts)}]")
    if undo_first and src.touched:
        src.line("if trail: undo(trail, 0)")
    src.line(f"return {found}v, ({''.join(f'v[{i}], ' for i in rule.binding_slots)})")


def fuse_attempt(rule: RuleCode, what: str = "rule") -> Callable:
    """``attempt(ctx, args, trail) -> (values, bindings) | None``: a rule
    tried on its procedure's arguments, in one function: a fresh env (the
    arguments, then a variable for each of the rule's own), the guard, and,
    if it holds, each slot's value (a parameter as it is, a slot sure to be
    ground dereferenced, any other resolved) and the guard's bindings among
    them. Bindings are left on the trail for the caller to undo."""
    src = Source()
    src.names["resolve"] = resolve
    src.names["resolve_all"] = resolve_all
    src.fail = "return None"
    _write_attempt(rule, src, "")
    return _define(src, "attempt(ctx, args, trail)", what)


def fuse_choose(rules: list[RuleCode], what: str, untracked: bool = False) -> Callable:
    """``choose(ctx, args, start, marks) -> (index, values, bindings) | None``:
    a procedure's rules from ``start`` on (0-based), each tried as
    ``fuse_attempt`` does, in one function; the first whose guard holds is
    the answer, its bindings undone. With ``marks``, where the reads of each
    rule tried begin in ``ctx.reading`` is appended to it. (For procedures
    none of whose rules can go on without its guard holding.) With
    ``untracked``, ``choose_untracked(ctx, args)``: from the first rule on, in the
    untracked form (see ``Source.untracked``)."""
    src = Source(untracked)
    src.names["resolve"] = resolve
    src.names["resolve_all"] = resolve_all
    src.line("trail = []")
    n_params = rules[0].n_params if rules else 0
    if n_params:  # (once: no rule gives a parameter's local another value)
        src.line(f"{', '.join(f's{i}' for i in range(n_params))}, = args")
        src.unpacked = True
    for k, rule in enumerate(rules):
        src.indent = "    "
        if not untracked:
            src.line(f"if start <= {k}:")
            src.indent = "        "
            src.line(f"if marks is not None: marks.append(len({src.ctx('reading')}))")
        outer = src.indent
        src.line("while True:")
        src.indent = outer + "    "
        src.fail = "break"
        _write_attempt(rule, src, f"{k}, ", undo_first=True)
        src.indent = outer
        if src.touched:
            src.line("if trail: undo(trail, 0)")
    src.indent = "    "
    src.line("return None")
    if untracked:
        return _define(src, "choose_untracked(ctx, args)", what)
    return _define(src, "choose(ctx, args, start, marks)", what)


class CodeLimit(Exception):
    """Python cannot compile the code written for a part (it nests too deeply
    for its compiler): the part is evaluated by its closures instead."""


#: generated functions whose source ``linecache`` keeps, oldest first (a
#: bound on memory: a process may compile thousands of programs)
_REGISTERED: deque[str] = deque()
KEPT_SOURCES = 20_000
_serial = itertools.count(1)
#: where ``collect_code`` gathers what is written, while it runs
_collected: list[tuple[str, str]] | None = None


@contextmanager
def collect_code() -> Iterator[list[tuple[str, str]]]:
    """Gather ``(where, source)`` of every function written in the block
    (``trc check --show-code``)."""
    global _collected
    outer, _collected = _collected, []
    try:
        yield _collected
    finally:
        _collected = outer


def _define(src: Source, signature: str, what: str) -> Callable:
    """The function ``signature`` whose body ``src`` holds, for ``what``
    (``"FILE:LINE name"``: the rule, procedure or relation it is written
    for), named after it and its source kept in ``linecache``, so that a
    traceback through it shows where it comes from and what it does."""
    kind, _, params = signature.partition("(")
    place, _, part = what.partition(" ")
    line = place.rpartition(":")[2]
    name = _identifier(f"{part} {kind}") + (f"_line{line}" if line.isdigit() else "")
    constants = [
        f"# {key} = {_shown(value)}"
        for key, value in src.names.items()
        if key[0] == "k" and key[1:].isdigit()
    ]
    code = "\n".join([*constants, f"def {name}({params}:", *src.body()]) + "\n"
    filename = f"<trlang {what} #{next(_serial)}>"
    try:
        compiled = compile(code, filename, "exec")
    except (SyntaxError, MemoryError, RecursionError) as e:
        raise CodeLimit(f"{what}: {e}") from None
    namespace = dict(src.names)
    exec(compiled, namespace)  # noqa: S102 - our own code
    linecache.cache[filename] = (len(code), None, code.splitlines(True), filename)
    _REGISTERED.append(filename)
    if len(_REGISTERED) > KEPT_SOURCES:
        linecache.cache.pop(_REGISTERED.popleft(), None)
    if _collected is not None:
        _collected.append((what, code))
    function = namespace[name]
    assert callable(function)
    return function


def _shown(value: object) -> str:
    name, arity = getattr(value, "name", None), getattr(value, "arity", None)
    if isinstance(name, str) and isinstance(arity, int):  # (a relation)
        return f"<relation {name}/{arity}>"
    if callable(value) and hasattr(value, "__name__"):
        return f"<function {value.__name__}>"
    text = repr(value)
    return text if len(text) <= 100 else text[:97] + "..."


def _identifier(text: str) -> str:
    """``text`` as a Python name: each run of other characters one ``_``."""
    name = re.sub(r"\W+", "_", text).strip("_")
    return name if name.isidentifier() else f"f_{name}"


def fuse_build(
    nodes: Sequence[ast.TermNode], slots, as_tuple: bool, what: str = "term"
) -> Callable:
    """``build(f)``: the term of the one node, or (``as_tuple``) the tuple
    of the nodes' terms, from the env ``f``, as ``guards.compile_term``
    builds them, in one function (a rule's actions are built each time it
    fires). Its env is a rule's values (``_write_attempt_as``), each slot
    dereferenced already."""
    src = Source()
    src.assigned = set(range(len(slots)))  # (a slot's value needs no deref)
    exprs = [term_expr(n, slots, src) for n in nodes]
    src.line(f"return ({''.join(e + ', ' for e in exprs)})" if as_tuple else f"return {exprs[0]}")
    return _define(src, "build(f)", what)


def call_emit(test: Callable) -> Emit:
    """A part that is called as its closure."""

    def emit(src: Source) -> None:
        src.touched = src.closures = True
        src.line(f"if not {src.name(test)}(ctx, f, trail): {src.fail}")

    return emit


# ---------------------------------------------------------------- terms


def term_expr(node: ast.TermNode, slots, src: Source) -> str:
    """A Python expression building the term ``node`` from the env ``f``
    (as ``guards.compile_term`` does). ``slots``: the ``guards.Slots``
    of the rule or clause, whose variables all have their slots by now."""
    slot, valued = slots.slot, slots.valued
    if isinstance(node, (ast.Compound, ast.ListTerm)):
        ok, value = constant_value(node)
        if ok:  # built once, here
            return src.name(value)
        shape = _shape(node, slot)
        if shape is not None and shape in src.matched:  # the very value taken apart
            return src.matched[shape]
    if isinstance(node, ast.Var):
        if node.name == "_":
            return "Var('_')"
        i = slot(node.name)
        if i in valued or (src.assigned is not None and i in src.assigned):
            return src.slot(i)
        return f"deref({src.slot(i)})"
    if isinstance(node, ast.Atom):
        return repr(node.name)
    if isinstance(node, ast.Num):
        return src.name(node.value)
    if isinstance(node, ast.Str):
        return src.name(String(node.value))
    if isinstance(node, ast.Compound):
        args = [term_expr(a, slots, src) for a in node.args]
        return f"({node.functor!r}, {', '.join(args)})"
    if isinstance(node, ast.ListTerm):
        out = term_expr(node.tail, slots, src) if node.tail is not None else repr(NIL)
        for item in reversed(node.items):
            out = f"({CONS!r}, {term_expr(item, slots, src)}, {out})"
        return out
    raise AssertionError(f"not a term: {node!r}")


# ---------------------------------------------------------------- parts


def fact_emit(key: tuple[str, int], args: list[ast.TermNode], slots, same: Callable) -> Emit:
    """A fact call on ground arguments: one dictionary lookup, with the read
    (and the answer) that ``guards._fact_call`` would give."""
    name, arity = key

    def emit(src: Source) -> None:
        exprs = [term_expr(a, slots, src) for a in args]
        if arity == 0:
            t = _table_read(src, key, None, None)
            src.line(f"if {name!r} not in {t}.facts: {src.fail}")
            return
        first = exprs[0]
        if not first.isidentifier():  # (worked out once: the read and the key use it)
            first = src.local()
            src.line(f"{first} = {exprs[0]}")
        _table_read(src, key, "first", first)
        fact = f"({name!r}, {', '.join([first, *exprs[1:]])})"
        facts, numeric = src.facts(key), src.numeric(key)
        # (in a table that holds numbers, ``==`` takes 1.0 for 1: a lookup
        # goes by the fact's key, store.fact_key; in any other, by the fact)
        src.line(f"if {numeric}:")
        src.line(f"    if {src.name(fact_key)}({fact}) not in {facts}: {src.fail}")
        src.line(f"elif {fact} not in {facts}: {src.fail}")

    return emit


def _table_read(src: Source, key: tuple[str, int], which: str | None, value: str | None) -> str:
    """Write the lookup of ``key``'s fact table and the read a call on it
    records (as ``guards._fact_call`` does): the bucket of ``value`` in the
    index ``which`` (``"first"`` or ``"second"``), or with no index the whole
    table. The table's local."""
    t = src.table(key)
    if src.untracked:
        return t
    r = src.ctx("reading")
    if which is None:
        src.line(f"if {r} is not None: {r}.append({t}.whole)")
    else:
        read = f"{t}.{which}_names[{value}]"
        src.line(f"if {r} is not None: {r}.append({read})")
    return t


def exists_emit(
    key: tuple[str, int],
    args: list[ast.TermNode],
    at: int | None,
    slots,
    same: Callable,
    negated: bool = False,
) -> Emit:
    """Whether some fact matches a call whose arguments are all ``_`` but
    the one at index ``at`` (0 or 1; ``None``: none), which is ground, as in
    ``on(_, B)``: a look at that argument's index bucket (or at the table),
    with the read that ``guards._fact_call`` would record for the call.
    For a negation, which needs no more than whether there is a solution
    (``negated``: the test that there is none, as one line)."""

    def emit(src: Source) -> None:
        if at is None:
            t = _table_read(src, key, None, None)
            src.line(f"if {'' if negated else 'not '}{t}.facts: {src.fail}")
            return
        which, i = ("first", 1) if at == 0 else ("second", 2)
        v, b = term_expr(args[at], slots, src), src.local()
        if not v.isidentifier():  # (worked out once: the read and the look use it)
            value, v = v, src.local()
            src.line(f"{v} = {value}")
        t = _table_read(src, key, which, v)
        src.line(f"{b} = {t}.by_{which}.get({v})")
        # (in a table that holds numbers, the bucket of 1 holds 1.0's facts too)
        same_name = src.name(same)
        some = (
            f"{b} and (not {src.numeric(key)} or any({same_name}(x[{i}], {v}) "
            f"for x in {b}.values()))"
        )
        src.line(f"if {some if negated else f'not ({some})'}: {src.fail}")

    return emit


def negation_emit(inner: Emit) -> Emit:
    """``not G`` for a goal written as code: ``G`` run with its failure
    leaving a loop, its bindings undone, and the negation failing if it held."""

    def emit(src: Source) -> None:
        held, mark = src.local(), src.local()
        at = len(src.lines)
        src.line(f"{held} = False")
        src.line("while True:")
        fail, indent, touched = src.fail, src.indent, src.touched
        src.fail, src.indent, src.touched = "break", indent + "    ", False
        inner(src)
        src.line(f"{held} = True")
        src.line("break")
        binds = src.touched
        src.fail, src.indent, src.touched = fail, indent, touched  # (undone here)
        if binds:
            src.lines.insert(at, f"{indent}{mark} = len(trail)")
            src.line(f"if len(trail) > {mark}: undo(trail, {mark})")
        src.line(f"if {held}: {src.fail}")

    return emit


def type_emit(value: ast.TermNode, slots, members: frozenset, kind: type) -> Emit:
    """A ground value's membership of a finite type whose members are all
    atoms (``kind`` str) or all integers (``kind`` int)."""

    def emit(src: Source) -> None:
        v = src.local()
        src.line(f"{v} = {term_expr(value, slots, src)}")
        src.line(
            f"if not (type({v}) is {src.name(kind)} and {v} in {src.name(members)}): {src.fail}"
        )

    return emit


def relation_emit(
    key: tuple[str, int], args: list[ast.TermNode], slots, rel, miss: Callable, final: bool
) -> Emit:
    """A relation call on ground arguments whose types hold no float (so the
    call is a cache key as it is): the cache's answer inline, else
    ``miss(ctx, rel, call, trail)`` (``guards.prove_cached``), or with no
    cache the relation's prover. A relation whose proof is a chain of lookups
    (``rel.inline``, see ``guards.settle_inline``) is proved straight away,
    what it reads recorded as any guard's reads are: asking the cache would
    cost more than the proof. In the untracked form no read is recorded.
    ``final``: the relations' provers are written (the code is a rule's),
    so the code calls them as they are, not through the relation."""

    def emit(src: Source) -> None:
        parts = [term_expr(a, slots, src) for a in args]
        exprs = ", ".join(parts)
        k = src.name(rel)
        src.callees.append(rel)
        untracked = src.name(rel.prove_untracked) if final else f"{k}.prove_untracked"
        ground = src.name(rel.prove_ground) if final else f"{k}.prove_ground"
        if rel.inline:  # proved at once (its reads, if any, recorded as they are made)
            if src.untracked:
                src.line(f"if not {untracked}(ctx, trail, {exprs}): {src.fail}")
            else:
                call = f"({src.name(key)}, {exprs})"
                src.line(f"if not {ground}(ctx, {call}, trail): {src.fail}")
            if rel is src.proving:  # (the very line: a clause that ends in it may loop)
                src.self_calls.append((src.lines[-1], parts))
            return
        q, h, c = src.local(), src.local(), src.ctx("relation_cache")
        call = f"({src.name(key)}, {exprs})"
        if src.untracked:
            src.line(f"if {c} is None:")
            src.line(f"    if not {untracked}(ctx, trail, {exprs}): {src.fail}")
            src.line("else:")
            src.line(f"    {q} = {call}")
        else:
            src.line(f"{q} = {call}")
            src.line(f"if {c} is None:")
            src.line(f"    if not {ground}(ctx, {q}, trail): {src.fail}")
            src.line("else:")
        src.line(f"    {h} = {c}.get({q})")
        src.line(f"    if {h} is None:")
        src.line(f"        if not {src.name(miss)}(ctx, {k}, {q}, trail): {src.fail}")
        if src.untracked:
            src.line(f"    elif not {h}[0]: {src.fail}")
        else:
            r = src.ctx("reading")
            src.line("    else:")
            src.line(f"        if {r} is not None: {r}.append({h}[1])")
            src.line(f"        if not {h}[0]: {src.fail}")

    return emit


def match_emit(value: ast.TermNode, pattern: ast.TermNode, slots, fresh: set[int]) -> Emit:
    """``=`` of a ground value and a pattern, variables bound through the
    trail; those in ``fresh`` (``guards.fresh_slots``) are assigned."""

    def emit(src: Source) -> None:
        v = term_expr(value, slots, src)
        if not v.isidentifier():  # (a local already is matched as it is)
            expr, v = v, src.local()
            src.line(f"{v} = {expr}")
        _match(v, pattern, slots.slot, slots.valued, src, fresh=set(fresh))

    return emit


def _match(
    v: str,
    node: ast.TermNode,
    slot,
    valued: set[int],
    src: Source,
    assign: set[int] | None = None,
    fresh: set[int] | None = None,
    parts: list[str] | None = None,
) -> None:
    """Match the value in the local ``v`` against ``node`` (``parts``: a
    compound whose functor and arity the caller has checked, and the locals
    holding its arguments). With ``assign``
    (the slots given a value so far), a variable's first occurrence is
    assigned into the env, which holds nothing there yet. The first
    occurrence of a slot in ``fresh`` is assigned too, over the slot's own
    fresh variable (or checked against the value a env was given for it)."""
    if isinstance(node, ast.Var):
        if node.name == "_":
            return
        i = slot(node.name)
        if assign is not None and i not in assign:
            assign.add(i)
            src.give(i, v)
            return
        if fresh and i in fresh:
            fresh.discard(i)
            if src.assigned is not None:  # the env's own slot: nothing there yet
                src.assigned.add(i)
                src.give(i, v)
                return
            at = src.slot(i)
            x = src.local()
            src.touched = True
            src.line(f"{x} = {at}")
            src.line(f"if type({x}) is Var: {at} = {v}")
            src.line(f"elif not unify({x}, {v}, trail): {src.fail}")
            return
        at = src.slot(i)
        src.touched = True
        if i in valued:
            src.line(f"if not unify({at}, {v}, trail): {src.fail}")
            return
        x = src.local()
        src.line(f"{x} = deref({at})")
        src.line(f"if type({x}) is Var:")
        src.line(f"    {x}.ref = {v}")
        src.line(f"    trail.append({x})")
        src.line(f"elif not unify({x}, {v}, trail): {src.fail}")
        return
    if isinstance(node, ast.Atom):
        # (only an atom equals a str: not a number, a String, a tuple or a Var)
        src.line(f"if {v} != {node.name!r}: {src.fail}")
        return
    if isinstance(node, (ast.Num, ast.Str)):
        const = node.value if isinstance(node, ast.Num) else String(node.value)
        src.line(
            f"if not ({v} == {src.name(const)} and type({v}) is {src.name(type(const))}): "
            + src.fail
        )
        return
    if isinstance(node, ast.ListTerm):
        tail = node.tail if node.tail is not None else ast.Atom(NIL)
        for item in reversed(node.items):
            tail = ast.Compound(CONS, [item, tail])
        _match(v, tail, slot, valued, src, assign, fresh, parts)
        return
    if isinstance(node, ast.Compound):
        if parts is None:
            test = _is_compound(v, node.functor, len(node.args), v in src.tuples)
            src.line(f"if not {test}: {src.fail}")
        if src.compounds is not None and src.indent == src.top:  # (a clause's top level)
            src.compounds[v] = (node.functor, len(node.args))
        given = set(assign or ()) | (src.assigned or set())
        for k, arg in enumerate(node.args, 1):
            if isinstance(arg, ast.Var) and arg.name == "_":
                continue
            if parts is not None:
                part = parts[k - 1]
            elif isinstance(arg, (ast.Var, ast.Atom)):  # (used where it is met: no local)
                part = f"{v}[{k}]"
            else:
                part = src.local()
                src.line(f"{part} = {v}[{k}]")
            _match(part, arg, slot, valued, src, assign, fresh)
        shape = _shape(node, slot)
        new = set(assign or ()) | (src.assigned or set())
        if shape is not None and all(i in new and i not in given for i in shape[1]):
            src.matched[shape] = v  # its slots hold its parts, just as they are
        return
    raise AssertionError(f"not a term: {node!r}")


def _is_compound(v: str, functor: str, arity: int, a_tuple: bool = False) -> str:
    """The test that the value in ``v`` (``a_tuple``: known to be a tuple)
    is a compound ``functor/arity``."""
    # (``__class__`` is a little quicker than calling ``type``; no term overrides it)
    is_tuple = "" if a_tuple else f"{v}.__class__ is tuple and "
    if functor == CONS and arity == 2:  # (no other term's tuple starts with '.': see trlang.terms)
        return f"({is_tuple}{v}[0] == {CONS!r})"
    return f"({is_tuple}len({v}) == {arity + 1} and {v}[0] == {functor!r})"


def _principal(node: ast.TermNode) -> tuple[str, int] | None:
    """The functor and arity of a compound or non-empty list pattern."""
    if isinstance(node, ast.ListTerm):
        return (CONS, 2) if node.items else None
    if isinstance(node, ast.Compound):
        return node.functor, len(node.args)
    return None


def _shape(node: ast.TermNode, slot) -> tuple | None:
    """``(functor, slots)`` of a term all of whose arguments are distinct
    named variables (``f(X, Y)``, ``[H | T]``), else ``None``."""
    if isinstance(node, ast.ListTerm):
        if len(node.items) != 1 or node.tail is None:
            return None
        node = ast.Compound(CONS, [node.items[0], node.tail])
    if not isinstance(node, ast.Compound):
        return None
    names = [a.name for a in node.args if isinstance(a, ast.Var) and a.name != "_"]
    if len(names) != len(node.args):
        return None
    slots = tuple(slot(name) for name in names)
    return (node.functor, slots) if len(set(slots)) == len(slots) else None
