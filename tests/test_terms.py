"""Terms: unification, canonical printing and the fast ground-term reader."""

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from trlang.errors import TermSyntaxError
from trlang.terms import (
    NIL,
    String,
    Var,
    format_term,
    is_ground,
    list_items,
    make_list,
    parse_term,
    resolve,
    undo,
    unify,
)


def test_unify_binds_and_undo_restores() -> None:
    x, y = Var("X"), Var("Y")
    trail: list = []
    assert unify(("f", x, "b"), ("f", "a", y), trail)
    assert resolve(("f", x, y)) == ("f", "a", "b")
    undo(trail, 0)
    assert not is_ground(("f", x, y))


def test_unify_fails_on_clash_and_arity() -> None:
    trail: list = []
    assert not unify(("f", "a"), ("f", "b"), trail)
    assert not unify(("f", "a"), ("f", "a", "a"), trail)
    assert not unify(("f", "a"), ("g", "a"), trail)
    assert not unify("a", String("a"), trail)
    assert not unify(1, 1.0, trail)  # different terms, as in Prolog
    assert unify(1, 1, trail)


def test_unify_shares_variables() -> None:
    x, y = Var("X"), Var("Y")
    trail: list = []
    assert unify(x, y, trail)
    assert unify(y, "c", trail)
    assert resolve(x) == "c"


def test_lists_unify_head_and_tail() -> None:
    h, t = Var("H"), Var("T")
    trail: list = []
    assert unify((".", h, t), make_list(["a", "b", "c"]), trail)
    assert resolve(h) == "a"
    assert list_items(resolve(t)) == ["b", "c"]


@pytest.mark.parametrize(
    ("term", "text"),
    [
        (("f", "a", make_list(["b", "c"])), "f(a, [b, c])"),
        (NIL, "[]"),
        (make_list(["a"], Var("T")), "[a | T]"),
        ("Block A", "'Block A'"),
        ("it's", "'it\\'s'"),
        ("not", "'not'"),  # a keyword must be quoted to be an atom
        ("aB_1", "aB_1"),
        (String('say "hi"'), '"say \\"hi\\""'),
        (("move", -2), "move(-2)"),
        (("at", 0.25, 1e-3), "at(0.25, 0.001)"),
    ],
)
def test_canonical_printing(term: object, text: str) -> None:
    assert format_term(term) == text


@pytest.mark.parametrize(
    "text",
    ["on(a, b)", "holding(left, b)", "f([a, b | c])", "'Block A'", 'g("s", -3, 2.5)', "[]", "p"],
)
def test_parse_term_round_trips(text: str) -> None:
    assert format_term(parse_term(text)) == text


def test_the_list_cell_may_be_written_as_a_compound() -> None:
    assert parse_term("'.'(a, '.'(b, []))") == parse_term("[a, b]")


def test_parse_term_tolerates_layout() -> None:
    assert parse_term("on( a ,b )") == ("on", "a", "b")


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("on(a, b", "end of text"),
        ("on(a,, b)", "column 6"),
        ("on(X, b)", "column 4"),  # facts are ground
        ("on(a, b) x", "column 10"),
        ("on (a, b)", "column 4"),  # no space between a functor and its '('
        ("", "end of text"),
        ("on(a, $)", "column 7"),
        ("f(b, '.'(a, b, c))", "column 6: '.' names the list cell"),  # only '.'/2
    ],
)
def test_parse_term_errors_say_where(text: str, where: str) -> None:
    with pytest.raises(TermSyntaxError, match=where):
        parse_term(text)


atoms = st.from_regex(r"[a-z][a-z0-9_]{0,5}", fullmatch=True)
leaves = st.one_of(atoms, st.integers(-1000, 1000), st.text(max_size=4).map(String))
terms = st.recursive(
    leaves,
    lambda kids: st.one_of(
        st.tuples(atoms, kids).map(tuple),
        st.tuples(atoms, kids, kids).map(tuple),
        st.lists(kids, max_size=3).map(make_list),
    ),
    max_leaves=10,
)


@given(terms)
def test_print_then_read_is_identity(term: object) -> None:
    assert parse_term(format_term(term)) == term


def test_the_key_of_a_long_list_of_variables_does_not_recurse_along_it() -> None:
    # (a guard's length(L, 5000) binds such a list; comparing a rule's bindings
    # keyed it one Python frame or two a cell, past the recursion limit)
    from trlang.terms import Var, make_list, term_key

    items = [Var() for _ in range(8_000)]
    key = term_key(make_list(items))
    assert key[0] == "." and key[1] == (("var",), 0) and term_key(make_list(items)) == key


# ---------------------------------------------------------------- measures that mind sharing


def _naive(t: object) -> tuple[int, int, bool, bool, bool]:
    """size, depth, floats, whether it holds a variable (bound or not), and
    whether it is ground: by walking the term as a tree, the definitions
    that ``terms.measure`` and its users must agree with."""
    if type(t) is Var:
        if t.ref is _unbound():
            return 0, 0, False, True, False
        size, depth, floats, _var, ground = _naive(t.ref)
        return size, depth, floats, True, ground
    if type(t) is not tuple:
        return 1, 0, type(t) is float, False, True
    size, depth, floats, var, ground = 1, 1, False, False, True
    for i, x in enumerate(t[1:], 1):
        s, d, f, v, g = _naive(x)
        tail = t[0] == "." and len(t) == 3 and i == 2
        size, floats, var, ground = size + s, floats or f, var or v, ground and g
        bound = x
        while type(bound) is Var and bound.ref is not _unbound():  # (a chain of bindings)
            bound = bound.ref
        if type(bound) is not tuple:
            d = 0 if tail else 1
        else:
            d = d if tail else d + 1
        depth = max(depth, d)
    return size, depth, floats, var, ground


def _unbound() -> object:
    from trlang import terms

    return terms._UNBOUND


@st.composite
def shared_terms(draw) -> object:
    """A term built of its own parts, as a program builds one: each step a
    leaf, a variable (bound to an earlier part, or not) or a compound or list
    cell over earlier parts, so that subterms are shared (``f(X, X)``)."""
    parts: list[object] = []
    for _ in range(draw(st.integers(1, 14))):
        kind = draw(st.sampled_from(["leaf", "var", "compound", "cell", "compound"]))
        if kind == "leaf" or not parts:
            parts.append(draw(st.one_of(atoms, st.integers(-9, 9), st.floats(-2, 2))))
        elif kind == "var":
            v = Var("V")
            if draw(st.booleans()):
                v.ref = draw(st.sampled_from(parts))
            parts.append(v)
        elif kind == "cell":
            parts.append((".", draw(st.sampled_from(parts)), draw(st.sampled_from(parts))))
        else:
            args = draw(st.lists(st.sampled_from(parts), min_size=1, max_size=3))
            parts.append((draw(atoms), *args))
    return parts[-1]


def _chained() -> object:
    """``a([0 | 0])`` through a variable bound to a variable bound to the list cell
    (a case the tree walk here once got wrong: the cell's depth counts)."""
    inner, outer = Var("V"), Var("V")
    inner.ref = (".", 0, 0)
    outer.ref = inner
    return ("a", outer)


@given(shared_terms(), st.integers(1, 12))
@example(_chained(), 1)
def test_measures_of_shared_terms_are_those_of_the_tree(term: object, limit: int) -> None:
    from trlang import terms

    kept_from = terms.MEASURE_KEPT
    try:
        for terms.MEASURE_KEPT in (kept_from, 1):  # (1: every compound measured, and kept)
            terms._MEASURED.clear()
            _agrees_with_the_tree(term, limit)
    finally:
        terms.MEASURE_KEPT = kept_from


def _agrees_with_the_tree(term: object, limit: int) -> None:
    from trlang.terms import has_float, has_var, measure, nests_deeper, no_vars, term_size

    size, depth, floats, var, ground = _naive(term)
    for _ in range(2):  # (the second time, from the measures kept)
        if type(term) is tuple:
            assert no_vars(term) == (not var)
            kept = measure(term)
            assert kept == (None if var else (size, depth, floats))
            through = measure(term, through_vars=True)
            assert through == (None if not ground else (size, depth, floats))
        assert is_ground(term) == ground
        assert has_var(term) == (not ground)
        if ground:
            assert term_size(term) == size
            assert has_float(term) == floats
            assert nests_deeper(term, limit) == (depth > limit)
            assert resolve(term) == _resolved(term)
        else:
            assert term_size(term) == 0


def _resolved(t: object) -> object:
    while type(t) is Var:
        t = t.ref
    if type(t) is tuple:
        return (t[0], *[_resolved(x) for x in t[1:]])
    return t


@given(shared_terms(), st.integers(1, 60))
def test_a_brief_form_is_the_canonical_one_cut_short(term: object, most: int) -> None:
    from trlang.terms import format_brief

    full = format_term(term)
    assert format_brief(term, 10**6) == full
    brief = format_brief(term, most)
    assert brief == full if len(full) <= most else brief == full[:most] + "..."


def test_a_term_doubled_forty_times_is_measured_in_its_forty_parts() -> None:
    from trlang.terms import measure, term_size

    t: object = "z"
    for _ in range(40):
        t = ("f", t, t)
    assert measure(t) == (2**41 - 1, 40, False)
    assert term_size(("g", t, 1.5)) == 2**41 + 1
