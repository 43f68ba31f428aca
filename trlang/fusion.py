"""Fusion: deterministic goals written out as generated Python functions.

The compiler turns each goal into a closure, whose arguments are built by
closures of their own. The commonest deterministic goals (a fact lookup on
ground arguments, a relation test answered from the cache, ``=`` matching a
pattern against a ground value) are instead written out here as code, with
their arguments as plain Python expressions; and a conjunction of such goals
is one function, so that a guard such as ``Bs = [B1, B2 | R] & tower([B2 |
R])`` costs one call, not a dozen. Other parts are called as their closures.
A clause called with ground arguments is one function too (``fuse_clause``),
and so is reading a rule's values out of its frame (``fuse_values``).

Matching walks the value along the pattern, compares its constants and binds
the pattern's variables to the parts they meet, through the trail, as
unification would: it needs neither the pattern built as a term nor the
general unifier.
"""

from __future__ import annotations

from collections.abc import Callable

from trlang import ast
from trlang.terms import CONS, NIL, String, Var, deref, resolve, unify

#: writes a part's statements, which ``return False`` where the part fails
Emit = Callable[["Source"], None]


class Source:
    """A function being written: its lines and the names its code uses."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.names: dict[str, object] = {"deref": deref, "unify": unify, "Var": Var}
        self._count = 0

    def line(self, text: str) -> None:
        self.lines.append("    " + text)

    def local(self) -> str:
        self._count += 1
        return f"v{self._count}"

    def name(self, value: object) -> str:
        """A global of the generated code holding ``value``."""
        self._count += 1
        key = f"k{self._count}"
        self.names[key] = value
        return key


def fuse(parts: list[Emit], what: str) -> Callable:
    """``test(ctx, f, trail)``: the parts in order, in one function."""
    src = Source()
    for emit in parts:
        emit(src)
    code = "def fused(ctx, f, trail):\n" + "\n".join(src.lines) + "\n    return True\n"
    namespace = dict(src.names)
    exec(compile(code, f"<fused {what}>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["fused"]


def fuse_clause(
    heads: list[ast.TermNode], slots, n_head: int, n_slots: int, body: Emit, what: str
) -> Callable:
    """``prove(ctx, args, trail) -> bool`` for a clause called with ground
    ``args``: the head matched, its variables assigned straight into a fresh
    frame (slots ``0 .. n_head - 1``), then the body; bindings are left on
    the trail for the caller to undo (``Clause.ground_frame`` and the body)."""
    src = Source()
    locals_ = n_slots - n_head
    src.line(
        f"f = [None] * {n_head}" + (f" + [Var() for _ in range({locals_})]" if locals_ else "")
    )
    assigned: set[int] = set()
    for k, head in enumerate(heads):
        if isinstance(head, ast.Var) and head.name == "_":
            continue
        v = src.local()
        src.line(f"{v} = args[{k}]")
        _match(v, head, slots.slot, slots.plain, src, assigned)
    body(src)
    code = "def prove(ctx, args, trail):\n" + "\n".join(src.lines) + "\n    return True\n"
    namespace = dict(src.names)
    exec(compile(code, f"<fused {what}>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["prove"]


def fuse_values(n_params: int, sure: set[int], n_slots: int, binding_slots: tuple) -> Callable:
    """``values(frame) -> (values, bindings)`` once a rule's guard holds: each
    slot's value (a parameter as it is, a slot sure to be ground dereferenced,
    any other resolved) and the guard's bindings among them."""
    parts = []
    for i in range(n_slots):
        if i < n_params:
            parts.append(f"f[{i}]")
        elif i in sure:
            parts.append(f"deref(f[{i}])")
        else:
            parts.append(f"resolve(f[{i}])")
    bindings = "".join(f"v[{i}], " for i in binding_slots)
    code = f"def values(f):\n    v = [{', '.join(parts)}]\n    return v, ({bindings})\n"
    namespace = {"deref": deref, "resolve": resolve}
    exec(compile(code, "<fused values>", "exec"), namespace)  # noqa: S102 - our own code
    return namespace["values"]


def call_emit(test: Callable) -> Emit:
    """A part that is called as its closure."""

    def emit(src: Source) -> None:
        src.line(f"if not {src.name(test)}(ctx, f, trail): return False")

    return emit


# ---------------------------------------------------------------- terms


def term_expr(node: ast.TermNode, slots, src: Source) -> str:
    """A Python expression building the term ``node`` from the frame ``f``
    (as ``compiler.compile_term`` does). ``slots``: the ``compiler.Slots``
    of the rule or clause, whose variables all have their slots by now."""
    slot, plain = slots.slot, slots.plain
    if isinstance(node, ast.Var):
        if node.name == "_":
            return "Var('_')"
        i = slot(node.name)
        return f"f[{i}]" if i in plain else f"deref(f[{i}])"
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
    (and the answer) that ``compiler._fact_call`` would give."""
    name, arity = key

    def emit(src: Source) -> None:
        exprs = [term_expr(a, slots, src) for a in args]
        k = src.name(key)
        r, t = src.local(), src.local()
        src.line(f"{t} = ctx.store.tables.get({k}) or ctx.store.table({k})")
        src.line(f"{r} = ctx.reading")
        if arity == 0:
            src.line(f"if {r} is not None: {r}.append({t}.whole)")
            src.line(f"if {name!r} not in {t}.facts: return False")
            return
        first, q, s = src.local(), src.local(), src.local()
        src.line(f"{first} = {exprs[0]}")
        src.line(
            f"if {r} is not None: {r}.append({t}.first_names.get({first}) or {t}.first_read({first}))"
        )
        src.line(f"{q} = ({name!r}, {', '.join([first, *exprs[1:]])})")
        src.line(f"{s} = {t}.facts.get({q})")
        src.line(
            f"if {s} is None or ({t}.numeric and not {src.name(same)}({s}, {q})): return False"
        )

    return emit


def relation_emit(key: tuple[str, int], args: list[ast.TermNode], slots, slow: Callable) -> Emit:
    """A relation call on ground arguments whose types hold no float: the
    cache's answer inline, else ``slow`` (``compiler._ground_relation_test``)."""

    def emit(src: Source) -> None:
        exprs = [term_expr(a, slots, src) for a in args]
        c, h, r = src.local(), src.local(), src.local()
        src.line(f"{c} = ctx.relation_cache")
        src.line(f"{h} = None if {c} is None else {c}.get(({src.name(key)}, {', '.join(exprs)}))")
        src.line(f"if {h} is not None:")
        src.line(f"    {r} = ctx.reading")
        src.line(f"    if {r} is not None: {r}.append({h}[1])")
        src.line(f"    if not {h}[0]: return False")
        src.line(f"elif not {src.name(slow)}(ctx, f, trail): return False")

    return emit


def match_emit(value: ast.TermNode, pattern: ast.TermNode, slots) -> Emit:
    """``=`` of a ground value and a pattern, variables bound through the trail."""

    def emit(src: Source) -> None:
        v = src.local()
        src.line(f"{v} = {term_expr(value, slots, src)}")
        _match(v, pattern, slots.slot, slots.plain, src)

    return emit


def _match(
    v: str, node: ast.TermNode, slot, plain: set[int], src: Source, assign: set[int] | None = None
) -> None:
    """Match the value in the local ``v`` against ``node``. With ``assign``
    (the slots given a value so far), a variable's first occurrence is
    assigned into the frame, which holds nothing there yet."""
    if isinstance(node, ast.Var):
        if node.name == "_":
            return
        i = slot(node.name)
        if assign is not None and i not in assign:
            assign.add(i)
            src.line(f"f[{i}] = {v}")
            return
        if i in plain:
            src.line(f"if not unify(f[{i}], {v}, trail): return False")
            return
        x = src.local()
        src.line(f"{x} = deref(f[{i}])")
        src.line(f"if type({x}) is Var:")
        src.line(f"    {x}.ref = {v}")
        src.line(f"    trail.append({x})")
        src.line(f"elif not unify({x}, {v}, trail): return False")
        return
    if isinstance(node, ast.Atom):
        src.line(f"if not ({v} == {node.name!r} and type({v}) is str): return False")
        return
    if isinstance(node, (ast.Num, ast.Str)):
        const = node.value if isinstance(node, ast.Num) else String(node.value)
        src.line(
            f"if not ({v} == {src.name(const)} and type({v}) is {src.name(type(const))}): "
            "return False"
        )
        return
    if isinstance(node, ast.ListTerm):
        tail = node.tail if node.tail is not None else ast.Atom(NIL)
        for item in reversed(node.items):
            tail = ast.Compound(CONS, [item, tail])
        _match(v, tail, slot, plain, src, assign)
        return
    if isinstance(node, ast.Compound):
        n = len(node.args) + 1
        src.line(
            f"if not (type({v}) is tuple and len({v}) == {n} and {v}[0] == {node.functor!r}): "
            "return False"
        )
        for k, arg in enumerate(node.args, 1):
            if isinstance(arg, ast.Var) and arg.name == "_":
                continue
            part = src.local()
            src.line(f"{part} = {v}[{k}]")
            _match(part, arg, slot, plain, src, assign)
        return
    raise AssertionError(f"not a term: {node!r}")
