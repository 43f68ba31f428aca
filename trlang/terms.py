"""Run-time terms, unification and the canonical printed form.

Terms are plain Python values so that the belief store can hash, index and
compare them cheaply:

- an atom is a ``str`` (``'left'``, ``'[]'`` for the empty list);
- a number is an ``int`` or ``float``;
- a string is a ``String``;
- a compound ``f(a, b)`` is the tuple ``('f', 'a', 'b')``; a list cell
  ``[H | T]`` is ``('.', H, T)``, and no other term is a tuple that starts
  with ``'.'`` (both readers refuse ``'.'`` with other than two arguments),
  so generated code knows a list cell by its functor alone;
- a logic variable is a ``Var``, bound by setting ``Var.ref`` and undone
  through a trail (a list of the variables bound since a choice point).

Facts in the belief store are always ground, so they are ordinary hashable
tuples and atoms.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Iterator
from typing import Any

from trlang.errors import TermSyntaxError
from trlang.limits import MAX_TERM_DEPTH, digits_problem, ensure_recursion_limit

NIL = "[]"
CONS = "."

_UNBOUND = object()


class Var:
    """A logic variable. ``ref`` is the bound value, or the unbound marker."""

    __slots__ = ("name", "ref")

    def __init__(self, name: str = "_") -> None:
        self.name = name
        self.ref = _UNBOUND

    def __repr__(self) -> str:
        if self.ref is _UNBOUND:
            return f"Var({self.name})"
        return f"Var({self.name}={self.ref!r})"


class String:
    """A double-quoted string, distinct from an atom of the same text."""

    __slots__ = ("value",)

    def __init__(self, value: str) -> None:
        self.value = value

    def __eq__(self, other: object) -> bool:
        return isinstance(other, String) and other.value == self.value

    def __hash__(self) -> int:
        return hash(("String", self.value))

    def __repr__(self) -> str:
        return f"String({self.value!r})"


#: a run-time term: ``str | int | float | String | tuple | Var`` (a tuple's
#: parts are terms too); typed as ``Any``, since a tuple's shape is not a type
Term = Any


def is_unbound(t: Term) -> bool:
    return type(t) is Var and t.ref is _UNBOUND


def deref(t: Term) -> Term:
    while type(t) is Var:
        r = t.ref
        if r is _UNBOUND:
            return t
        t = r
    return t


def bind(v: Var, value: Term, trail: list[Var]) -> None:
    v.ref = value
    trail.append(v)


def undo(trail: list[Var], mark: int) -> None:
    if len(trail) > mark:
        for v in trail[mark:]:
            v.ref = _UNBOUND
        del trail[mark:]


def unify(a: Term, b: Term, trail: list[Var]) -> bool:
    """Unify ``a`` and ``b``, recording bindings on ``trail``; no occurs check
    (as in Prolog). On failure the caller undoes the trail to its mark."""
    a = deref(a)
    b = deref(b)
    if a is b:
        return True
    ta = type(a)
    tb = type(b)
    if ta is Var:
        a.ref = b
        trail.append(a)
        return True
    if tb is Var:
        b.ref = a
        trail.append(b)
        return True
    if ta is tuple:
        if tb is not tuple or len(a) != len(b) or a[0] != b[0]:
            return False
        for x, y in zip(a[1:], b[1:], strict=True):
            if not unify(x, y, trail):
                return False
        return True
    if ta is bool or tb is bool:
        return False
    if ta is str or tb is str:
        return a == b and ta is tb
    # numbers: 1 and 1.0 are different terms, as in Prolog
    return ta is tb and a == b


def resolve(t: Term) -> Term:
    """The term with every bound variable replaced by its value (list tails
    iteratively, so that long lists do not exhaust Python's stack; a subterm
    shared within the term copied once)."""
    t = deref(t)
    if type(t) is not tuple or no_vars(t):
        return t
    return _resolve(t, {})


def _resolve(t: Term, copied: dict[int, Term]) -> Term:
    t = deref(t)
    if type(t) is not tuple:
        return t
    done = copied.get(id(t))
    if done is not None:
        return done
    if no_vars(t):
        copied[id(t)] = t
        return t
    first = t
    if t[0] == CONS and len(t) == 3:
        items = []
        while type(t) is tuple and len(t) == 3 and t[0] == CONS:
            items.append(_resolve(t[1], copied))
            t = deref(t[2])
        out = make_list(items, _resolve(t, copied))
    else:
        out = tuple([t[0], *[_resolve(x, copied) for x in t[1:]]])
    copied[id(first)] = out
    return out


def resolve_all(terms: Iterable[Term]) -> list[Term]:
    """``[resolve(t) for t in terms]``, walking each chain of bound variables
    once: the variables of ``X0 = X1 & X1 = X2 & ...`` are a chain, and
    resolving each of them on its own would take time quadratic in its length."""
    ends: dict[int, Term] = {}  # id of a variable on a chain walked: its value
    out = []
    for t in terms:
        if type(t) is not Var or type(t.ref) is not Var or t.ref.ref is _UNBOUND:
            out.append(resolve(t))  # (no chain: most variables)
            continue
        path = []
        while type(t) is Var:
            known = ends.get(id(t), _UNBOUND)
            if known is not _UNBOUND:
                t = known
                break
            r = t.ref
            if r is _UNBOUND:
                break
            path.append(t)
            t = r
        else:
            t = resolve(t)
        for v in path:
            ends[id(v)] = t
        out.append(t)
    return out


def no_vars(t: tuple) -> bool:
    """Whether a compound term holds no variable at all (bound or not): then
    it is its own resolved, ground form and need not be copied."""
    kept = _MEASURED.get(id(t))
    if kept is not None and kept[0] is t:
        return True
    small = small_size(t, False)
    return small > 0 if small >= 0 else measure(t) is not None


def ground_or_none(t: Term) -> Term:
    """``resolve(t)`` if that is ground, else ``None``."""
    t = deref(t)
    tt = type(t)
    if tt is Var:
        return None
    if tt is not tuple:
        return t
    if no_vars(t):
        return t
    if t[0] == CONS and len(t) == 3:
        items = []
        while type(t) is tuple and len(t) == 3 and t[0] == CONS:
            item = ground_or_none(t[1])
            if item is None:
                return None
            items.append(item)
            t = deref(t[2])
        tail = ground_or_none(t)
        return None if tail is None else make_list(items, tail)
    out = [t[0]]
    for x in t[1:]:
        x = ground_or_none(x)
        if x is None:
            return None
        out.append(x)
    return tuple(out)


def is_ground(t: Term) -> bool:
    """Whether a term holds no unbound variable."""
    t = deref(t)
    tt = type(t)
    if tt is not tuple:
        return tt is not Var
    kept = _MEASURED.get(id(t))
    if kept is not None and kept[0] is t:
        return True
    small = small_size(t, True)
    return small > 0 if small >= 0 else measure(t, through_vars=True) is not None


def has_float(t: Term) -> bool:
    """Whether a term (or a tuple of terms) holds a float anywhere (a list's
    tail iteratively)."""
    while True:
        tt = type(t)
        if tt is float:
            return True
        if tt is not tuple:
            return tt is Var and t.ref is not _UNBOUND and has_float(t.ref)
        if not t:
            return False
        kept = _MEASURED.get(id(t))
        if kept is not None and kept[0] is t:
            return kept[3]
        for x in t[:-1]:
            tx = type(x)
            if tx is float or ((tx is tuple or tx is Var) and has_float(x)):
                return True
        t = t[-1]


_FLOAT = ("float",)  # (in a key, marks a float: no term is this tuple's value paired with it)
_VAR = ("var",)  # (in a key, marks an unbound variable, numbered by first occurrence)


def has_var(t: Term) -> bool:
    """Whether a term (or a tuple of terms) holds an unbound variable."""
    t = deref(t)
    while type(t) is tuple:
        if not t:
            return False
        kept = _MEASURED.get(id(t))
        if kept is not None and kept[0] is t:
            return False
        for x in t[:-1]:
            x = deref(x)
            if type(x) is Var or (type(x) is tuple and has_var(x)):
                return True
        t = deref(t[-1])
    return type(t) is Var


def term_key(t: Term, holes: dict | None = None) -> Term:
    """A dictionary key for a term: equal keys exactly for the same terms,
    up to the names of their unbound variables (numbered by first occurrence
    in ``holes``). Python's ``==`` takes ``1`` for ``1.0``; terms do not. A
    ground term without a float is its own key."""
    t = deref(t)
    if type(t) is Var:
        holes = {} if holes is None else holes
        return (_VAR, holes.setdefault(t, len(holes)))
    if holes is None and not has_float(t) and not has_var(t):
        return t
    if type(t) is float:
        return (_FLOAT, t)
    if type(t) is not tuple:
        return t
    holes = {} if holes is None else holes
    if len(t) == 3 and t[0] == CONS:  # (a list along its tail without recursion: lists are long)
        items = []
        while type(t) is tuple and len(t) == 3 and t[0] == CONS:
            items.append(term_key(t[1], holes))
            t = deref(t[2])
        key = term_key(t, holes)
        for item in reversed(items):
            key = (CONS, item, key)
        return key
    return tuple([term_key(x, holes) for x in t])


def ground_key(t: Term) -> Term:
    """``term_key`` of a ground term (no variable to look for)."""
    return t if not has_float(t) else term_key(t)


def identical(a: Term, b: Term) -> bool:
    """Whether two terms (or tuples of them) are the same: ``1`` and ``1.0``
    are not, and unbound variables count only by where they are (a rule's
    bindings ``f(_)`` and ``f(_)`` from two proofs are the same)."""
    if a != b:
        return has_var(a) and has_var(b) and term_key(a) == term_key(b)
    if not has_float(a) and not has_float(b):
        return True
    return term_key(a) == term_key(b)


def equal_exactly(a: Term, b: Term) -> bool:
    """``identical`` for terms that hold no float (a float-free program's)."""
    return a == b or (has_var(a) and has_var(b) and term_key(a) == term_key(b))


def make_list(items: Iterable[Term], tail: Term = NIL) -> Term:
    result = tail
    for item in reversed(list(items)):
        result = (CONS, item, result)
    return result


def list_items(t: Term) -> list[Term] | None:
    """The items of a proper list, or ``None`` if ``t`` is not one."""
    items = []
    t = deref(t)
    while type(t) is tuple and len(t) == 3 and t[0] == CONS:
        items.append(t[1])
        t = deref(t[2])
    if t == NIL and type(t) is str:
        return items
    return None


def key_of(fact: Term) -> tuple[str, int]:
    """``(name, arity)`` of a fact (an atom or a compound), as the belief store keys it."""
    return (fact[0], len(fact) - 1) if type(fact) is tuple else (fact, 0)


def functor_of(t: Term) -> tuple[str, int] | None:
    """``(name, arity)`` of an atom or compound, ``None`` otherwise."""
    t = deref(t)
    if type(t) is tuple:
        return t[0], len(t) - 1
    if type(t) is str:
        return t, 0
    return None


# ---------------------------------------------------------------- what a term holds, measured once

#: a compound term of at least this many nodes, once measured, keeps its
#: measure (``_MEASURED``): smaller ones cost less to walk again than to look up
MEASURE_KEPT = 64
#: measures kept at most; past it they are all dropped (terms are remeasured)
MEASURES_KEPT_MOST = 4096

#: id of a compound term that holds no variable at all (bound or not), so
#: that what it holds never changes: ``(the term, size, depth, floats)``
#: (the term itself, so that its id is not reused while it is kept)
_MEASURED: dict[int, tuple[tuple, int, int, bool]] = {}


def measure(t: tuple, through_vars: bool = False) -> tuple[int, int, bool] | None:
    """``(size, depth, floats)`` of a compound term: its nodes as a tree (each
    functor, list cell, atom, number and string one), how deep it nests as it
    is written (a list's items one level in), whether it holds a float; or
    ``None`` if it holds a variable (with ``through_vars``, an unbound one).

    The walk visits a subterm shared within the term once, and takes the
    measure kept of a large subterm that holds no variable, so that a term
    built of its own copies (``f(X, X)``, again and again) costs its
    distinct subterms, not its size, and a term built on one measured before
    (``f(X, 2)`` for a term ``X`` measured) costs its new part alone. Without
    recursion: terms built at run time may nest deeper than Python's stack."""
    kept = _MEASURED.get(id(t))
    if kept is not None and kept[0] is t:
        return kept[1], kept[2], kept[3]
    done: dict[int, tuple[int, int, bool, bool]] = {}  # id: size, depth, floats, pure
    stack = [t]
    while stack:
        node = stack[-1]
        if id(node) in done:
            stack.pop()
            continue
        waiting = False
        for x in node[1:]:
            tx = type(x)
            if tx is Var:
                if not through_vars or x.ref is _UNBOUND:
                    return None
                x = deref(x)
                if type(x) is Var:
                    return None
                tx = type(x)
            if tx is tuple and id(x) not in done:
                kept = _MEASURED.get(id(x))
                if kept is not None and kept[0] is x:
                    done[id(x)] = (kept[1], kept[2], kept[3], True)
                else:
                    stack.append(x)
                    waiting = True
        if waiting:
            continue
        stack.pop()
        size, depth, floats, pure = 1, 1, False, True
        cell = node[0] == CONS and len(node) == 3
        for i, x in enumerate(node):
            if i == 0:
                continue
            if type(x) is Var:
                pure = False
                x = deref(x)
            tx = type(x)
            if tx is tuple:
                s, d, f, p = done[id(x)]
                size += s
                floats = floats or f
                pure = pure and p
                # (a list's tail is the same list: no deeper)
                d = d if cell and i == 2 else d + 1
            else:
                size += 1
                floats = floats or tx is float
                d = 0 if cell and i == 2 else 1
            if d > depth:
                depth = d
        done[id(node)] = (size, depth, floats, pure)
        if pure and size >= MEASURE_KEPT:
            if len(_MEASURED) >= MEASURES_KEPT_MOST:
                _MEASURED.clear()
            _MEASURED[id(node)] = (node, size, depth, floats)
    size, depth, floats, _pure = done[id(t)]
    return size, depth, floats


def small_size(t: tuple, through_vars: bool) -> int:
    """A small term's size if it holds no variable (with ``through_vars``, no
    unbound one), ``0`` if it does, ``-1`` once it has more than
    ``MEASURE_KEPT`` nodes (then ``measure`` it, a walk that minds sharing)."""
    size = 0
    stack = [t]
    while stack:
        u = stack.pop()
        size += len(u)  # (its functor and its arguments: a compound one is counted as itself)
        if size > MEASURE_KEPT:
            return -1
        for x in u[1:]:
            tx = type(x)
            if tx is Var:
                if not through_vars:
                    return 0
                x = deref(x)
                tx = type(x)
                if tx is Var:
                    return 0
            if tx is tuple:
                size -= 1
                stack.append(x)
    return size


def term_size(t: Term) -> int:
    """A ground term's nodes as a tree (``measure``): a term built of its own
    copies is as large as it is written, however little memory it takes;
    ``0`` if the term holds an unbound variable."""
    t = deref(t)
    if type(t) is not tuple:
        return 0 if type(t) is Var else 1
    kept = _MEASURED.get(id(t))
    if kept is not None and kept[0] is t:
        return kept[1]
    small = small_size(t, True)
    if small > 0:
        return small
    measured = measure(t, through_vars=True)
    return 0 if measured is None else measured[0]


def nests_deeper(t: Term, limit: int = MAX_TERM_DEPTH) -> bool:
    """Whether a ground term nests deeper than ``limit`` as it is written."""
    t = deref(t)
    if type(t) is not tuple:
        return False
    measured = measure(t, through_vars=True)
    return measured is not None and measured[1] > limit


# ---------------------------------------------------------------- canonical printing

_PLAIN_ATOM = re.compile(r"[a-z][A-Za-z0-9_]*\Z")
_KEYWORDS = frozenset(
    "type proc atomic percept belief action rel resource task not forall true is "
    "or_while commit_while min_time mod".split()
)


def format_atom(name: str) -> str:
    if name == NIL:
        return name
    if _PLAIN_ATOM.match(name) and name not in _KEYWORDS:
        return name
    return "'" + name.replace("\\", "\\\\").replace("'", "\\'") + "'"


def format_number(n: int | float) -> str:
    if type(n) is float:
        if n != n or n in (float("inf"), float("-inf")):
            return repr(n)
        text = repr(n)
        return text
    return str(n)


def format_term(t: Term) -> str:
    """The canonical form: ``f(a, [b, c])``, a space after each comma, atoms
    quoted only where needed."""
    t = deref(t)
    tt = type(t)
    if tt is str:
        return format_atom(t)
    if tt is int or tt is float:
        return format_number(t)
    if tt is String:
        return '"' + t.value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if tt is Var:
        return "_" if t.name == "_" else t.name
    if tt is tuple:
        if t[0] == CONS and len(t) == 3:
            parts = []
            cur: object = t
            while type(cur) is tuple and len(cur) == 3 and cur[0] == CONS:
                parts.append(format_term(cur[1]))
                cur = deref(cur[2])
            if cur == NIL and type(cur) is str:
                return "[" + ", ".join(parts) + "]"
            return "[" + ", ".join(parts) + " | " + format_term(cur) + "]"
        return format_atom(t[0]) + "(" + ", ".join(format_term(a) for a in t[1:]) + ")"
    return repr(t)


#: characters of a term shown in a message (``format_brief``)
BRIEF = 300


def format_brief(t: Term, most: int = BRIEF) -> str:
    """``format_term`` for a message: a term longer than ``most`` characters
    cut there, with ``...`` (a message names a call, it need not spell out a
    term of a million symbols). Only the part shown is printed."""
    out: list[str] = []
    length = 0
    for piece in _pieces(t):
        out.append(piece)
        length += len(piece)
        if length > most:
            return "".join(out)[:most] + "..."
    return "".join(out)


def _pieces(t: Term) -> Iterator[str]:
    """The canonical form of a term, piece by piece (without recursion)."""
    todo: list[object] = [t]
    while todo:
        item = todo.pop()
        if type(item) is _Text:
            yield item.text
            continue
        item = deref(item)
        if type(item) is not tuple:
            yield format_term(item)
        elif item[0] == CONS and len(item) == 3:
            items = []
            cur: object = item
            while type(cur) is tuple and len(cur) == 3 and cur[0] == CONS:
                items.append(cur[1])
                cur = deref(cur[2])
            tail = [] if cur == NIL and type(cur) is str else [_Text(" | "), cur]
            todo.append(_Text("]"))
            todo.extend(reversed(tail))
            todo.extend(reversed(_between(items)))
            yield "["
        else:
            todo.append(_Text(")"))
            todo.extend(reversed(_between(list(item[1:]))))
            yield format_atom(item[0]) + "("


class _Text:
    """Punctuation among the terms that ``_pieces`` has still to print."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


def _between(items: list) -> list:
    out: list = []
    for i, x in enumerate(items):
        if i:
            out.append(_Text(", "))
        out.append(x)
    return out


# ---------------------------------------------------------------- a fast reader for ground terms

_TOKEN = re.compile(
    r"""\s*(?:
      (?P<num>-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)
    | (?P<atom>[a-z][A-Za-z0-9_]*)
    | (?P<qatom>'(?:[^'\\]|\\.)*')
    | (?P<str>"(?:[^"\\]|\\.)*")
    | (?P<var>[A-Z_][A-Za-z0-9_]*)
    | (?P<punct>[()\[\],|])
    )""",
    re.VERBOSE,
)


def _unescape(body: str) -> str:
    return re.sub(r"\\(.)", r"\1", body)


def cons_arity_problem(arity: int) -> str:
    """What is wrong with ``'.'`` of ``arity`` arguments (the list cell's
    functor takes two: ``'.'(H, T)`` is ``[H | T]``)."""
    return f"'.' names the list cell ('.'(H, T) is [H | T]) and takes 2 arguments, not {arity}"


def parse_term(text: str, allow_vars: bool = False) -> Term:
    """Read one term (by default ground) without the full grammar: percepts
    arrive many times a second and must not cost a Lark parse each.

    Raises ``TermSyntaxError`` with a column on bad input. With ``allow_vars``,
    variables become fresh ``Var`` objects (``_`` fresh at each occurrence,
    named ones shared)."""
    ensure_recursion_limit()
    tokens: list[tuple[str, str, int]] = []
    pos = 0
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            if text[pos:].strip() == "":
                break
            col = pos + 1 + (len(text[pos:]) - len(text[pos:].lstrip()))
            raise TermSyntaxError(f"column {col}: unexpected character {text[col - 1]!r}")
        kind = m.lastgroup
        assert kind is not None
        tokens.append((kind, m.group(kind), m.start(kind) + 1))
        pos = m.end()
    variables: dict[str, Var] = {}
    index = 0

    def peek() -> tuple[str, str, int] | None:
        return tokens[index] if index < len(tokens) else None

    def fail(message: str) -> TermSyntaxError:
        tok = peek()
        where = f"column {tok[2]}" if tok else "end of text"
        return TermSyntaxError(f"{where}: {message}")

    def expect(punct: str) -> None:
        nonlocal index
        tok = peek()
        if tok is None or tok[0] != "punct" or tok[1] != punct:
            raise fail(f"expected '{punct}'")
        index += 1

    def term(depth: int = 1) -> Term:
        nonlocal index
        tok = peek()
        if tok is None:
            raise fail("expected a term")
        if depth > MAX_TERM_DEPTH:
            raise fail(f"the term nests more than {MAX_TERM_DEPTH} deep")
        kind, value, _col = tok
        index += 1
        if kind == "num":
            if any(c in value for c in ".eE"):
                number = float(value)
                if number == math.inf:
                    index -= 1
                    raise fail(f"the number {value} is too large for a float")
                return number
            problem = digits_problem(value)
            if problem is not None:
                index -= 1
                raise fail(problem)
            return int(value)
        if kind == "str":
            return String(_unescape(value[1:-1]))
        if kind == "var":
            if not allow_vars:
                index -= 1
                raise fail(f"a fact must be ground, but {value} is a variable")
            if value == "_":
                return Var("_")
            return variables.setdefault(value, Var(value))
        if kind in ("atom", "qatom"):
            name = value if kind == "atom" else _unescape(value[1:-1])
            nxt = peek()
            # no space allowed between a functor and its '('
            if (
                nxt is not None
                and nxt[1] == "("
                and nxt[0] == "punct"
                and nxt[2] == _col + len(value)
            ):
                index += 1
                args = [term(depth + 1)]
                while True:
                    nxt = peek()
                    if nxt is not None and nxt[1] == ",":
                        index += 1
                        args.append(term(depth + 1))
                        continue
                    break
                expect(")")
                if name == CONS and len(args) != 2:
                    raise TermSyntaxError(f"column {_col}: {cons_arity_problem(len(args))}")
                return (name, *args)
            return name
        if kind == "punct" and value == "[":
            nxt = peek()
            if nxt is not None and nxt[1] == "]":
                index += 1
                return NIL
            items = [term(depth + 1)]
            tail: Term = NIL
            while True:
                nxt = peek()
                if nxt is not None and nxt[1] == ",":
                    index += 1
                    items.append(term(depth + 1))
                    continue
                break
            nxt = peek()
            if nxt is not None and nxt[1] == "|":
                index += 1
                tail = term(depth + 1)
            expect("]")
            return make_list(items, tail)
        index -= 1
        raise fail(f"unexpected '{value}'")

    result = term()
    if index != len(tokens):
        raise fail("unexpected text after the term")
    return result
