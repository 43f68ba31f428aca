"""One-way matching, compiled: a term pattern against a ground value.

Unifying a ground value with a pattern needs neither the pattern built as a
term nor the general unifier: walk the value along the pattern, compare its
constants, and bind the pattern's variables (through the trail, as
unification would) to the parts they meet. The compiler uses this for ``=``
with one side sure to be ground; ``trlang.fusion`` writes the same matching
out as code, and for the head of a clause called with ground arguments
assigns the variables straight into a fresh frame.
"""

from __future__ import annotations

from collections.abc import Callable

from trlang import ast
from trlang.terms import CONS, NIL, String, Var, deref, unify

#: ``match(value, frame, trail) -> bool``; ``value`` is ground
Matcher = Callable[[object, list, list], bool]


def compile_match(node: ast.TermNode, slot: Callable[[str], int]) -> Matcher:
    """A matcher for the pattern ``node``. ``slot`` gives a variable's frame
    index; every variable is bound through the trail (or, already bound,
    unified)."""
    if isinstance(node, ast.Var):
        if node.name == "_":
            return _anything
        i = slot(node.name)

        def bind_slot(v, f, trail):
            cur = deref(f[i])
            if type(cur) is Var:
                cur.ref = v
                trail.append(cur)
                return True
            return unify(cur, v, trail)

        return bind_slot
    if isinstance(node, ast.Atom):
        return _constant(node.name, str)
    if isinstance(node, ast.Num):
        return _constant(node.value, type(node.value))
    if isinstance(node, ast.Str):
        return _constant(String(node.value), String)
    if isinstance(node, ast.Compound):
        return _compound(node.functor, [compile_match(a, slot) for a in node.args])
    if isinstance(node, ast.ListTerm):
        parts = [compile_match(a, slot) for a in node.items]
        tail = compile_match(node.tail, slot) if node.tail is not None else _constant(NIL, str)
        for head in reversed(parts):
            tail = _compound(CONS, [head, tail])
        return tail
    raise AssertionError(f"not a term: {node!r}")


def _anything(v, f, trail) -> bool:
    return True


def _constant(c: object, kind: type) -> Matcher:
    # the type too: 1 and 1.0 are different terms, and so are an atom and a string
    def match_constant(v, f, trail):
        return v == c and type(v) is kind

    return match_constant


def _compound(functor: str, args: list[Matcher]) -> Matcher:
    size = len(args) + 1
    if size == 2:
        (m1,) = args

        def match1(v, f, trail):
            return type(v) is tuple and len(v) == 2 and v[0] == functor and m1(v[1], f, trail)

        return match1
    if size == 3:
        m1, m2 = args

        def match2(v, f, trail):
            return (
                type(v) is tuple
                and len(v) == 3
                and v[0] == functor
                and m1(v[1], f, trail)
                and m2(v[2], f, trail)
            )

        return match2

    def match_n(v, f, trail):
        if type(v) is not tuple or len(v) != size or v[0] != functor:
            return False
        for i, m in enumerate(args, 1):
            if not m(v[i], f, trail):
                return False
        return True

    return match_n
