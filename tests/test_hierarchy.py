"""The cognitive hierarchy (paper section 3): validation, update order, Lemmas 1-2."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trlang.errors import TRError
from trlang.runtime.hierarchy import (
    ActiveHierarchy,
    Connection,
    Hierarchy,
    HierarchyError,
    Node,
    Policy,
)

# -- helper nodes ----------------------------------------------------------------------


@dataclass(frozen=True)
class TagPolicy:
    """A policy that acts by naming its node, the task parameters it was selected for
    and the belief it acts on: equal policies are selected by equal task parameters."""

    node: str
    task_parameters: frozenset[Any]

    def __call__(self, belief: Any) -> frozenset[Any]:
        return frozenset({(self.node, self.task_parameters, belief)})


class Probe(Node[Any, Any, Any, Any]):
    """A deterministic node that remembers what it saw and logs every call."""

    def __init__(self, name: str, log: list[tuple[Any, ...]] | None = None) -> None:
        super().__init__(name)
        self.log = log if log is not None else []

    def initial_belief(self) -> Any:
        return (0, frozenset(), frozenset())

    def initial_policy(self) -> Policy[Any, Any]:
        return TagPolicy(self.name, frozenset())

    def select_policy(self, task_parameters: frozenset[Any]) -> Policy[Any, Any]:
        self.log.append(("select", self.name, task_parameters))
        return TagPolicy(self.name, task_parameters)

    def observation_update(self, observations: frozenset[Any], belief: Any) -> Any:
        self.log.append(("observe", self.name, observations))
        count, _, acted = belief
        return (count + 1, observations, acted)

    def action_update(self, actions: frozenset[Any], belief: Any) -> Any:
        self.log.append(("act", self.name, actions))
        count, observed, _ = belief
        return (count, observed, actions)


def sense(lower: str) -> Any:
    """phi: the observation names the node it came from and carries its belief."""
    return lambda belief: frozenset({(lower, belief)})


def command(upper: str) -> Any:
    """psi: the task parameters name the node that sent them and carry its actions."""
    return lambda actions: frozenset({(upper, a) for a in actions})


def link(lower: str, upper: str) -> Connection:
    return Connection(lower, upper, sense(lower), command(upper))


def build(names: list[str], edges: list[tuple[str, str]], world: str = "world") -> Hierarchy:
    log: list[tuple[Any, ...]] = []
    return Hierarchy([Probe(n, log) for n in names], world, [link(lo, up) for lo, up in edges])


# -- validation (Definition 2) ---------------------------------------------------------


@pytest.mark.parametrize(
    ("names", "edges", "expected"),
    [
        (["world", "a"], [("world", "a"), ("ghost", "a")], "unknown node 'ghost'"),
        (["world", "a", "a"], [("world", "a")], "duplicate node name 'a'"),
        (["earth", "a"], [("earth", "a")], "world node 'world' is missing"),
        (["world", "a"], [("world", "a"), ("a", "a")], "self-loop on node 'a'"),
        (["world", "a"], [("world", "a"), ("world", "a")], "world -> a is given twice"),
        (["world", "a"], [("world", "a"), ("a", "world")], "world node 'world' senses 'a'"),
        (
            ["world", "a", "b", "c"],
            [("world", "a"), ("a", "b"), ("b", "c"), ("c", "a")],
            "the sensing graph has a cycle: a -> b -> c -> a",
        ),
        (
            ["world", "a", "lonely", "other"],
            [("world", "a"), ("lonely", "a"), ("other", "a")],
            "unique source of the sensing graph (and the unique sink of the action graph), "
            "but 'lonely', 'other' sense no node",
        ),
        (
            ["world", "a", "island"],
            [("world", "a")],
            "unique sink of the action graph), but 'island' senses no node",
        ),
    ],
    ids=[
        "unknown-node",
        "duplicate-name",
        "world-missing",
        "self-loop",
        "duplicate-connection",
        "world-senses",
        "cycle",
        "not-unique-source",
        "not-unique-sink",
    ],
)
def test_malformed_hierarchy_is_refused(
    names: list[str], edges: list[tuple[str, str]], expected: str
) -> None:
    with pytest.raises(HierarchyError) as info:
        build(names, edges)
    assert expected in str(info.value)
    assert isinstance(info.value, TRError)


def test_cycle_off_the_world_names_only_the_cycle() -> None:
    with pytest.raises(HierarchyError, match=r"cycle: b -> c -> b \(") as info:
        build(["world", "a", "b", "c"], [("world", "a"), ("a", "b"), ("b", "c"), ("c", "b")])
    assert "'a'" not in str(info.value)


def test_non_nodes_and_unnamed_nodes_are_refused() -> None:
    with pytest.raises(HierarchyError, match="is not a Node"):
        Hierarchy([object()], "world")  # type: ignore[list-item]

    class Nameless(Probe):
        def __init__(self) -> None:
            pass

    with pytest.raises(HierarchyError, match="has no name"):
        Hierarchy([Nameless()], "world")


def test_world_alone_is_a_hierarchy() -> None:
    active = build(["world"], []).start()
    active.update()
    assert active.node("world").actions == {("world", frozenset(), (0, frozenset(), frozenset()))}


def test_observers_see_each_nodes_observations_in_sensing_order() -> None:
    """An observer sees what each node is given, before its observation update, and
    changes nothing: the run's beliefs and actions are those of a run without it."""
    edges = [("world", "a"), ("world", "b"), ("a", "c"), ("b", "c")]
    plain = build(["world", "a", "b", "c"], edges).start()
    watched = build(["world", "a", "b", "c"], edges).start()
    seen: list[tuple[str, frozenset[Any], Any]] = []
    watched.observers.append(lambda name, obs: seen.append((name, obs, watched.node(name).belief)))
    for _ in range(2):
        plain.update()
        watched.update()
    assert [name for name, _, _ in seen] == ["a", "b", "c"] * 2
    # (each node's belief is the one before this update's observation update)
    assert [before[0] for _, _, before in seen] == [0, 0, 0, 1, 1, 1]
    last = {name: obs for name, obs, _ in seen[3:]}
    for name in ("a", "b", "c"):
        assert watched.node(name).belief == plain.node(name).belief
        assert watched.node(name).belief[1] == last[name]
        assert watched.node(name).actions == plain.node(name).actions


def test_unknown_node_lookup_names_the_nodes() -> None:
    active = build(["world", "a"], [("world", "a")]).start()
    with pytest.raises(HierarchyError, match="no node named 'b': nodes are 'world', 'a'"):
        active.node("b")


# -- update order ----------------------------------------------------------------------

DIAMOND_NAMES = ["world", "a", "b", "m", "p", "q"]
# m has two children (a, b) and two parents (p, q); a and b both sense the world.
DIAMOND_EDGES = [
    ("world", "a"),
    ("world", "b"),
    ("a", "m"),
    ("b", "m"),
    ("m", "p"),
    ("m", "q"),
]


def test_diamond_update_order_and_what_each_node_saw() -> None:
    log: list[tuple[Any, ...]] = []
    hierarchy = Hierarchy(
        [Probe(n, log) for n in DIAMOND_NAMES], "world", [link(*e) for e in DIAMOND_EDGES]
    )
    active = hierarchy.start()
    assert active.sensing_order() == ("world", "a", "b", "m", "p", "q")
    assert active.action_order() == ("q", "p", "m", "b", "a", "world")
    s0 = (0, frozenset(), frozenset())
    for name in DIAMOND_NAMES:  # Definition 4: s^0, pi^0, no actions
        q = active.node(name)
        assert (q.belief, q.policy, q.actions) == (s0, TagPolicy(name, frozenset()), frozenset())

    active.update()

    # The sensing update runs bottom-up; the world has no children and is not touched.
    observed = [(who, obs) for kind, who, obs in log if kind == "observe"]
    assert [who for who, _ in observed] == ["a", "b", "m", "p", "q"]
    # The action update runs top-down over every node; top nodes select no policy.
    assert [who for kind, who, _ in log if kind == "act"] == ["q", "p", "m", "b", "a", "world"]
    assert [who for kind, who, _ in log if kind == "select"] == ["m", "b", "a", "world"]

    # What each node saw: a and b the world's initial belief; m the *new* beliefs
    # of a and b (the union of both sensing functions); p and q the new belief of m.
    sa = (1, frozenset({("world", s0)}), frozenset())
    sb = (1, frozenset({("world", s0)}), frozenset())
    sm = (1, frozenset({("a", sa), ("b", sb)}), frozenset())
    sp = (1, frozenset({("m", sm)}), frozenset())
    assert dict(observed) == {
        "a": frozenset({("world", s0)}),
        "b": frozenset({("world", s0)}),
        "m": sm[1],
        "p": sp[1],
        "q": sp[1],
    }

    # Actions: the top nodes keep pi^0 and act on their new belief; m's task
    # parameters are the union of what p and q sent from their *new* actions.
    ap = frozenset({("p", frozenset(), sp)})
    aq = frozenset({("q", frozenset(), sp)})
    assert active.node("p").policy == TagPolicy("p", frozenset())
    assert active.node("p").actions == ap
    tm = frozenset({("p", a) for a in ap} | {("q", a) for a in aq})
    assert ("select", "m", tm) in log
    am = frozenset({("m", tm, sm)})
    assert active.node("m").policy == TagPolicy("m", tm)
    assert active.node("m").actions == am
    # ... and every node's belief is then gamma(a', s).
    assert active.node("m").belief == (1, sm[1], am)
    assert active.node("world").belief == (0, frozenset(), active.node("world").actions)
    assert active.steps == 1


def test_tie_break_is_the_order_nodes_were_given() -> None:
    reordered = ["world", "b", "a", "m", "q", "p"]
    hierarchy = build(reordered, DIAMOND_EDGES)
    assert hierarchy.sensing_order() == ("world", "b", "a", "m", "q", "p")
    assert hierarchy.action_order() == ("p", "q", "m", "a", "b", "world")
    # A node given before its children still comes after them.
    assert build(["q", "m", "world", "a", "b", "p"], DIAMOND_EDGES).sensing_order() == (
        "world",
        "a",
        "b",
        "m",
        "q",
        "p",
    )


def test_invalid_explicit_orders_are_refused() -> None:
    active = build(DIAMOND_NAMES, DIAMOND_EDGES).start()
    with pytest.raises(HierarchyError, match="updates 'm' before its child 'b'"):
        active.sensing_update(["world", "a", "m", "b", "p", "q"])
    with pytest.raises(HierarchyError, match="updates 'm' before its parent 'q'"):
        active.action_update(["p", "m", "q", "b", "a", "world"])
    with pytest.raises(HierarchyError, match="must list every node once"):
        active.sensing_update(["world", "a", "b", "m", "p"])


def test_default_select_policy() -> None:
    node = Probe("x")
    assert Node.select_policy(node, frozenset()) == node.initial_policy()  # lambda({}) = pi^0
    with pytest.raises(HierarchyError, match="'x' received task parameters {'go'}"):
        Node.select_policy(node, frozenset({"go"}))


def test_bad_sensing_result_names_the_connection() -> None:
    log: list[tuple[Any, ...]] = []
    hierarchy = Hierarchy(
        [Probe("world", log), Probe("a", log)],
        "world",
        [Connection("world", "a", lambda s: None)],  # type: ignore[arg-type, return-value]
    )
    with pytest.raises(HierarchyError, match="sensing function world -> a returned None"):
        hierarchy.start().update()


def test_describe_prints_a_tree() -> None:
    hierarchy = build(DIAMOND_NAMES, DIAMOND_EDGES)
    assert str(hierarchy) == "\n".join(
        [
            "hierarchy, world 'world':",
            "  p",
            "  └── m",
            "      ├── a",
            "      │   └── world",
            "      └── b",
            "          └── world",
            "  q",
            "  └── m (see above)",
        ]
    )
    active = hierarchy.start()
    text = active.describe()
    assert text.startswith("active hierarchy after 0 updates, world 'world':")
    assert "m: belief=(0, frozenset(), frozenset()) actions={}" in text


# -- Lemmas 1-2: every valid order gives the same update -------------------------------


@st.composite
def dag_hierarchies(draw: st.DrawFn) -> tuple[list[str], list[tuple[str, str]]]:
    """A random hierarchy: node i senses a non-empty subset of the nodes before it,
    so the sensing graph is a DAG whose unique source is the world n0."""
    size = draw(st.integers(2, 7))
    names = [f"n{i}" for i in range(size)]
    edges = []
    for i in range(1, size):
        children = draw(st.sets(st.integers(0, i - 1), min_size=1))
        edges += [(names[c], names[i]) for c in sorted(children)]
    given_order = draw(st.permutations(names))  # also vary the tie-break
    return list(given_order), edges


def topological(hierarchy: Hierarchy, priority: list[str], kind: str) -> list[str]:
    """The topological order of the sensing (or action) graph that prefers ``priority``."""
    first = hierarchy.children if kind == "sensing" else hierarchy.parents
    order: list[str] = []
    while len(order) < len(priority):
        order.append(
            next(n for n in priority if n not in order and all(c in order for c in first(n)))
        )
    return order


def canon(value: Any) -> Any:
    """A form of ``value`` whose repr does not depend on set iteration order."""
    if isinstance(value, frozenset | set):
        return ("set", tuple(sorted(repr(canon(v)) for v in value)))
    if isinstance(value, tuple):
        return tuple(canon(v) for v in value)
    return value


def digest(*parts: Any) -> str:
    return hashlib.sha1(repr(canon(parts)).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class DigestPolicy:
    node: str
    task_parameters: frozenset[Any]

    def __call__(self, belief: str) -> frozenset[str]:
        return frozenset({digest(self.node, self.task_parameters, belief)})


class Mixer(Node[str, str, Any, Any]):
    """A deterministic node whose belief digests everything it observed and did.

    Digests keep the values small: nesting the raw observations (as ``Probe``
    does) grows exponentially with the number of paths through the DAG.
    """

    def initial_belief(self) -> str:
        return digest(self.name, "s0")

    def initial_policy(self) -> Policy[str, str]:
        return DigestPolicy(self.name, frozenset())

    def select_policy(self, task_parameters: frozenset[Any]) -> Policy[str, str]:
        return DigestPolicy(self.name, task_parameters)

    def observation_update(self, observations: frozenset[Any], belief: str) -> str:
        return digest(self.name, "observe", belief, observations)

    def action_update(self, actions: frozenset[str], belief: str) -> str:
        return digest(self.name, "act", belief, actions)


def snapshot(active: ActiveHierarchy) -> dict[str, tuple[Any, Any, Any]]:
    return {name: (q.belief, q.policy, q.actions) for name, q in active.nodes.items()}


@settings(max_examples=200, deadline=None)
@given(dag_hierarchies(), st.data())
def test_any_valid_order_gives_the_same_update(
    shape: tuple[list[str], list[tuple[str, str]]], data: st.DataObject
) -> None:
    names, edges = shape
    hierarchy = Hierarchy([Mixer(n) for n in names], "n0", [link(lo, up) for lo, up in edges])
    reference, other = hierarchy.start(), hierarchy.start()
    for _ in range(data.draw(st.integers(1, 3), label="steps")):
        sensing = topological(hierarchy, data.draw(st.permutations(names)), "sensing")
        action = topological(hierarchy, data.draw(st.permutations(names)), "action")
        reference.update()
        other.update(sensing_order=sensing, action_order=action)
        assert snapshot(other) == snapshot(reference)
