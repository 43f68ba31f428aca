"""The belief store's tables and indexes agree with the facts they hold, after
any sequence of percept edits (the index keeps emptied buckets for a while,
and notes numbers in a cheaper way than by looking at every argument); and
``1`` and ``1.0`` are two facts, as they are two terms."""

from hypothesis import given, settings
from hypothesis import strategies as st

from trlang.runtime.store import SWEEP_SLACK, BeliefStore, _has_number
from trlang.terms import term_key

values = st.sampled_from(["a", "b", "c", "table", 1, 1.0, 2, ("f", "a"), ("f", 1)])
facts = st.one_of(
    st.tuples(st.just("on"), values, values),
    st.tuples(st.just("held"), values),
    st.tuples(st.just("at"), values, values, values),
)
edits = st.lists(
    st.tuples(st.lists(facts, max_size=4), st.lists(facts, max_size=4)), min_size=1, max_size=30
)


@settings(max_examples=300, deadline=None)
@given(st.lists(facts, max_size=6), edits)
def test_the_indexes_hold_exactly_the_facts_of_their_table(snapshot, script) -> None:
    store = BeliefStore()
    store.set_percepts(snapshot)  # (then edits, as the agent protocol sends them)
    model: dict = {term_key(f): f for f in snapshot}  # (the facts as terms: 1 is not 1.0)
    ever_numeric: set = {f[0] for f in snapshot if _has_number(f)}
    for add, remove in script:
        store.edit_percepts(add, remove)
        for fact in remove:
            model.pop(term_key(fact), None)
        for fact in add:
            model.setdefault(term_key(fact), fact)
            if _has_number(fact):
                ever_numeric.add(fact[0])
        assert store.percept_facts() == list(model.values())
        for key, table in store.tables.items():
            held = [f for f in model.values() if (f[0], len(f) - 1) == key]
            assert [term_key(f) for f in table.facts.values()] == [term_key(f) for f in held]
            assert table.numeric == (key[0] in ever_numeric)
            if key[1] < 2:
                continue
            for position, index in ((1, table.by_first), (2, table.by_second)):
                for value in {f[position] for f in held} | set(index):
                    bucket = index.get(value) or {}
                    # (by value: the bucket of 1 holds the facts of 1.0 too)
                    expected = [term_key(f) for f in held if f[position] == value]
                    assert [term_key(f) for f in bucket.values()] == expected
                assert len(index) <= 2 * len(held) + SWEEP_SLACK + 1


def test_a_float_and_the_integer_it_equals_are_two_facts() -> None:
    store = BeliefStore()
    store.set_percepts([("v", 1), ("v", 1.0), ("w", "a", 2)])
    assert [type(f[1]) for f in store.percept_facts()[:2]] == [int, float]
    assert store.is_percept(("v", 1.0)) and not store.is_percept(("v", 2.0))
    store.set_percepts([("v", 1.0), ("w", "a", 2.0)])  # (the integer facts go)
    assert store.all_facts() == [("v", 1.0), ("w", "a", 2.0)]
    assert [type(f[2]) for f in store.tables[("w", 2)].by_first["a"].values()] == [float]
    store.edit_percepts(add=[("v", 1)], remove=[("v", 1.0)])
    assert [type(f[1]) for f in store.all_facts() if f[0] == "v"] == [int]
    assert store.remember(("b", 1)) and store.remember(("b", 1.0))
    assert store.forget(("b", 1.0)) == [("b", 1.0)] and store.is_belief(("b", 1))


def test_emptied_buckets_do_not_pile_up() -> None:
    store = BeliefStore()
    for x in range(1000):  # a value seen once and gone, as a float reading would be
        store.edit_percepts(add=[("at", "robot", x)], remove=[("at", "robot", x - 1)])
    table = store.tables[("at", 2)]
    assert len(table.facts) == 1
    assert len(table.by_second) <= 2 + SWEEP_SLACK
    assert list(table.by_first["robot"].values()) == [("at", "robot", 999)]
