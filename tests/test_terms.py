"""Terms: unification, canonical printing and the fast ground-term reader."""

import pytest
from hypothesis import given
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
