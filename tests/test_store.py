"""The belief store's tables and indexes agree with the facts they hold, after
any sequence of percept edits (the index keeps emptied buckets for a while,
and notes numbers in a cheaper way than by looking at every argument)."""

from hypothesis import given, settings
from hypothesis import strategies as st

from trlang.runtime.store import SWEEP_SLACK, BeliefStore, _has_number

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
    model: dict = dict.fromkeys(snapshot)
    ever_numeric: set = {f[0] for f in snapshot if _has_number(f)}
    for add, remove in script:
        store.edit_percepts(add, remove)
        for fact in remove:
            model.pop(fact, None)
        for fact in add:
            model.setdefault(fact, None)
            if _has_number(fact):
                ever_numeric.add(fact[0])
        for key, table in store.tables.items():
            held = [f for f in model if (f[0], len(f) - 1) == key]
            assert list(table.facts) == held
            assert table.numeric == (key[0] in ever_numeric)
            if key[1] < 2:
                continue
            for position, index in ((1, table.by_first), (2, table.by_second)):
                for value in {f[position] for f in held} | set(index):
                    bucket = index.get(value) or {}
                    # (a dict: the bucket of 1 holds the facts of 1.0 too)
                    assert set(bucket) == {f for f in held if f[position] == value}
                assert len(index) <= 2 * len(held) + SWEEP_SLACK + 1


def test_emptied_buckets_do_not_pile_up() -> None:
    store = BeliefStore()
    for x in range(1000):  # a value seen once and gone, as a float reading would be
        store.edit_percepts(add=[("at", "robot", x)], remove=[("at", "robot", x - 1)])
    table = store.tables[("at", 2)]
    assert len(table.facts) == 1
    assert len(table.by_second) <= 2 + SWEEP_SLACK
    assert list(table.by_first["robot"]) == [("at", "robot", 999)]
