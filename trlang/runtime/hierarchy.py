"""The cognitive hierarchy of the paper's section 3 (Definitions 1-9).

A ``Node`` (Definition 1) models the world and generates behaviour in its own
language; a ``Hierarchy`` (Definition 2) wires nodes together with
``Connection`` pairs <phi, psi>, sensing passed up and task parameters passed
down, and is checked on construction so a wiring mistake fails at start-up
rather than mid-run.  ``Hierarchy.start()`` gives the initial
``ActiveHierarchy`` (Definition 4), whose ``update()`` is one time step:
``ActionUpdate(SensingUpdate(X))`` (Definition 9).

Words used here: node ``j`` is a *parent* of node ``i`` (and ``i`` a *child*
of ``j``) when a connection has ``lower=i, upper=j``; the sensing graph has an
edge i -> j (``j`` senses ``i``), the action graph the edge j -> i.

The update order is a topological order of the sensing graph that breaks ties
by the order the nodes were given (and its reverse for actions), so runs are
reproducible; Lemmas 1-2 say any valid order gives the same result, which
``sensing_update(order=...)`` / ``action_update(order=...)`` let a test check.
"""

from __future__ import annotations

import heapq
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Generic, TypeVar

from trlang.errors import TRError

__all__ = [
    "ActiveHierarchy",
    "ActiveNode",
    "Connection",
    "Hierarchy",
    "HierarchyError",
    "Node",
    "Policy",
]

S = TypeVar("S")  # belief states
A = TypeVar("A")  # actions
T = TypeVar("T")  # task parameters
O = TypeVar("O")  # noqa: E741 - observations; the paper's letter

Policy = Callable[[S], frozenset[A]]
"""pi : S -> 2^A (Definition 1): what to do given the current belief."""


class HierarchyError(TRError):
    """A hierarchy is malformed (Definition 2) or was driven in a way it forbids."""


class Node(ABC, Generic[S, A, T, O]):
    """A cognitive node N = (L, Pi, lambda, tau, gamma, s^0, pi^0) (Definition 1).

    Subclass it and implement ``initial_belief`` and ``initial_policy``; the
    other operators have defaults so that a node only writes what it uses.
    ``name`` must be unique in a hierarchy: pass it to ``__init__`` or set it
    as a class or instance attribute.
    """

    name: str

    def __init__(self, name: str | None = None) -> None:
        if name is not None:
            self.name = name

    @abstractmethod
    def initial_belief(self) -> S:
        """s^0, the belief the node starts with."""

    @abstractmethod
    def initial_policy(self) -> Policy[S, A]:
        """pi^0, the policy used until a parent sends task parameters."""

    def select_policy(self, task_parameters: frozenset[T]) -> Policy[S, A]:
        """lambda: the policy for the task parameters sent by the parents.

        Definition 1 requires lambda({}) = pi^0, which is the default.  A node
        that receives task parameters must override this; the default refuses
        them rather than silently ignoring a parent's command.
        """
        if not task_parameters:
            return self.initial_policy()
        raise HierarchyError(
            f"node {self.name!r} received task parameters {_show_set(task_parameters)} "
            f"but {type(self).__name__} does not override select_policy"
        )

    def observation_update(self, observations: frozenset[O], belief: S) -> S:
        """tau: revise the belief with the observations of the children.

        The default keeps the belief, like the paper's gamma_2 does for actions.
        """
        return belief

    def action_update(self, actions: frozenset[A], belief: S) -> S:
        """gamma: the expected belief after the node's own actions (default: unchanged)."""
        return belief

    def __repr__(self) -> str:
        return f"{type(self).__name__}({getattr(self, 'name', '?')!r})"


def _no_observations(belief: Any) -> frozenset[Any]:
    return frozenset()


def _no_task_parameters(actions: frozenset[Any]) -> frozenset[Any]:
    return frozenset()


@dataclass(frozen=True)
class Connection:
    """The pair <phi_{i,j}, psi_{j,i}> linking ``lower`` N_i to ``upper`` N_j (Definition 2).

    ``sensing`` (phi) maps the lower node's belief to observations for the
    upper node; ``task_parameters`` (psi) maps the upper node's actions to task
    parameters for the lower node.  Either defaults to the empty set, which the
    paper notes is how to link nodes by sensing only or by actions only.
    """

    lower: str
    upper: str
    sensing: Callable[[Any], frozenset[Any]] = _no_observations
    task_parameters: Callable[[frozenset[Any]], frozenset[Any]] = _no_task_parameters

    def __str__(self) -> str:
        return f"{self.lower} -> {self.upper}"


AnyNode = Node[Any, Any, Any, Any]


class Hierarchy:
    """A cognitive hierarchy H = (N, N_0, F) (Definition 2), validated on construction.

    Raises ``HierarchyError`` if a node is unnamed or named twice, the world
    node is missing, a connection names an unknown node, links a node to
    itself or repeats a pair, the sensing graph has a cycle, or N_0 is not the
    unique source of the sensing graph (equivalently the unique sink of the
    action graph).
    """

    def __init__(
        self, nodes: Iterable[AnyNode], world: str, connections: Iterable[Connection] = ()
    ) -> None:
        self.nodes: tuple[AnyNode, ...] = tuple(nodes)
        self.world: str = world
        self.connections: tuple[Connection, ...] = tuple(connections)
        self._by_name: dict[str, AnyNode] = {}
        self._below: dict[str, list[Connection]] = {}  # name -> connections it senses through
        self._above: dict[str, list[Connection]] = {}  # name -> connections it is commanded through
        self._validate()
        self._sensing_order = self._topological_order()

    # -- validation (Definition 2) -------------------------------------------------

    def _validate(self) -> None:
        for node in self.nodes:
            if not isinstance(node, Node):
                raise HierarchyError(f"{node!r} is not a Node")
            name = getattr(node, "name", None)
            if not isinstance(name, str) or not name:
                raise HierarchyError(f"node {node!r} has no name (set Node.name to a string)")
            if name in self._by_name:
                raise HierarchyError(f"duplicate node name {name!r}: node names must be unique")
            self._by_name[name] = node
            self._below[name] = []
            self._above[name] = []
        if self.world not in self._by_name:
            raise HierarchyError(
                f"the world node {self.world!r} is missing: nodes are {_show_names(self._by_name)}"
            )
        seen: set[tuple[str, str]] = set()
        for conn in self.connections:
            for end in (conn.lower, conn.upper):
                if end not in self._by_name:
                    raise HierarchyError(
                        f"connection {conn} names unknown node {end!r}: "
                        f"nodes are {_show_names(self._by_name)}"
                    )
            if conn.lower == conn.upper:
                raise HierarchyError(f"connection {conn} is a self-loop on node {conn.lower!r}")
            if (conn.lower, conn.upper) in seen:
                raise HierarchyError(f"connection {conn} is given twice")
            seen.add((conn.lower, conn.upper))
            self._below[conn.upper].append(conn)
            self._above[conn.lower].append(conn)
        if self._below[self.world]:
            conn = self._below[self.world][0]
            raise HierarchyError(
                f"the world node {self.world!r} senses {conn.lower!r} (connection {conn}): "
                "N0 must be the unique source of the sensing graph, never an upper node"
            )
        cycle = self._find_cycle()
        if cycle:
            raise HierarchyError(
                "the sensing graph has a cycle: "
                + " -> ".join(cycle + [cycle[0]])
                + " (a node may only sense nodes below it)"
            )
        # Every connection carries both phi and psi, so the action graph is exactly
        # the converse of the sensing graph: its sinks are the sensing graph's sources,
        # and one check covers both clauses of Definition 2.
        sources = [n for n in self._by_name if n != self.world and not self._below[n]]
        if sources:
            raise HierarchyError(
                f"the world node {self.world!r} must be the unique source of the sensing graph "
                f"(and the unique sink of the action graph), but {_show_names(sources)} "
                f"{'senses' if len(sources) == 1 else 'sense'} no node below: "
                "connect each to a lower node"
            )

    def _find_cycle(self) -> list[str]:
        """The nodes on one cycle of the sensing graph, bottom-up, or [] if it is a DAG."""
        remaining = set(self._by_name) - set(self._kahn())
        if not remaining:
            return []
        # Each node Kahn could not order has a child it could not order either, so
        # walking down through such children must come back to a node on a cycle.
        walk: list[str] = []
        name = next(n for n in self._by_name if n in remaining)
        while name not in walk:
            walk.append(name)
            name = next(c.lower for c in self._below[name] if c.lower in remaining)
        cycle = walk[walk.index(name) :]
        cycle.reverse()  # walked top-down; report in the sensing direction
        order = list(self._by_name)
        first = min(range(len(cycle)), key=lambda i: order.index(cycle[i]))
        return cycle[first:] + cycle[:first]  # start at the node given first

    def _kahn(self) -> list[str]:
        """Kahn's algorithm on the sensing graph, ties broken by the order nodes were given."""
        index = {name: i for i, name in enumerate(self._by_name)}
        pending = {name: len(self._below[name]) for name in self._by_name}
        ready = [index[name] for name, count in pending.items() if count == 0]
        heapq.heapify(ready)
        names = list(self._by_name)
        order: list[str] = []
        while ready:
            name = names[heapq.heappop(ready)]
            order.append(name)
            for conn in self._above[name]:
                pending[conn.upper] -= 1
                if pending[conn.upper] == 0:
                    heapq.heappush(ready, index[conn.upper])
        return order

    def _topological_order(self) -> tuple[str, ...]:
        return tuple(self._kahn())

    # -- introspection ------------------------------------------------------------

    def node(self, name: str) -> AnyNode:
        """The node called ``name``."""
        try:
            return self._by_name[name]
        except KeyError:
            raise HierarchyError(
                f"no node named {name!r}: nodes are {_show_names(self._by_name)}"
            ) from None

    def children(self, name: str) -> tuple[str, ...]:
        """The nodes ``name`` senses (its lower neighbours), in connection order."""
        self.node(name)
        return tuple(c.lower for c in self._below[name])

    def parents(self, name: str) -> tuple[str, ...]:
        """The nodes that send ``name`` task parameters (its upper neighbours)."""
        self.node(name)
        return tuple(c.upper for c in self._above[name])

    def connections_below(self, name: str) -> tuple[Connection, ...]:
        """The connections ``name`` senses through (``upper == name``), in connection order."""
        self.node(name)
        return tuple(self._below[name])

    def connections_above(self, name: str) -> tuple[Connection, ...]:
        """The connections ``name`` is commanded through (``lower == name``), in connection order."""
        self.node(name)
        return tuple(self._above[name])

    def sensing_order(self) -> tuple[str, ...]:
        """The order of the sensing update (Definition 6): the world first, children before parents."""
        return self._sensing_order

    def action_order(self) -> tuple[str, ...]:
        """The order of the action update (Definition 8): the reverse of the sensing order."""
        return self._sensing_order[::-1]

    def start(self) -> ActiveHierarchy:
        """The initial active hierarchy (Definition 4): s^0, pi^0 and no actions in every node."""
        return ActiveHierarchy(self)

    def check_order(self, order: Sequence[str], kind: str) -> tuple[str, ...]:
        """Check that ``order`` is a valid ``"sensing"`` or ``"action"`` update order.

        A sensing order (Definition 6) puts every node after its children, an
        action order (Definition 8) every node after its parents.
        """
        if kind not in ("sensing", "action"):
            raise ValueError(f"kind must be 'sensing' or 'action', not {kind!r}")
        order = tuple(order)
        if len(order) != len(self._by_name) or set(order) != set(self._by_name):
            raise HierarchyError(
                f"a {kind} order must list every node once: got {list(order)}, "
                f"nodes are {_show_names(self._by_name)}"
            )
        done: set[str] = set()
        for name in order:
            first = self.children(name) if kind == "sensing" else self.parents(name)
            late = [n for n in first if n not in done]
            if late:
                relation = "child" if kind == "sensing" else "parent"
                raise HierarchyError(
                    f"the {kind} order updates {name!r} before its {relation} {late[0]!r}"
                )
            done.add(name)
        return order

    def describe(self, label: Callable[[str], str] | None = None) -> str:
        """The hierarchy as a tree from the top nodes down to the world.

        A node reached twice (a node with two parents) is expanded once and
        marked ``(see above)`` afterwards.  ``label`` renders a node's line.
        """
        label = label or (lambda name: name)
        tops = [n for n in self._by_name if not self._above[n]]
        lines = [f"hierarchy, world {self.world!r}:"]
        expanded: set[str] = set()

        def walk(name: str, prefix: str, branch: str, child_prefix: str) -> None:
            if name in expanded and self._below[name]:
                lines.append(f"{prefix}{branch}{name} (see above)")
                return
            lines.append(f"{prefix}{branch}{label(name)}")
            expanded.add(name)
            kids = self.children(name)
            for i, kid in enumerate(kids):
                last = i == len(kids) - 1
                walk(
                    kid,
                    prefix + child_prefix,
                    "└── " if last else "├── ",
                    "    " if last else "│   ",
                )

        for top in tops:
            walk(top, "  ", "", "")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.describe()

    def __repr__(self) -> str:
        return (
            f"Hierarchy(nodes={[n.name for n in self.nodes]}, world={self.world!r}, "
            f"connections={[str(c) for c in self.connections]})"
        )


@dataclass(eq=False)
class ActiveNode(Generic[S, A, T, O]):
    """An active cognitive node Q = (N, s, pi, a) (Definition 3); updated in place."""

    node: Node[S, A, T, O]
    belief: S
    policy: Policy[S, A]
    actions: frozenset[A] = frozenset()

    @property
    def name(self) -> str:
        return self.node.name


class ActiveHierarchy:
    """An active cognitive hierarchy X = (H, Q) (Definition 4), advanced by ``update()``."""

    def __init__(self, hierarchy: Hierarchy) -> None:
        self.hierarchy = hierarchy
        self._active: dict[str, ActiveNode[Any, Any, Any, Any]] = {
            n.name: ActiveNode(n, n.initial_belief(), n.initial_policy()) for n in hierarchy.nodes
        }
        self.steps = 0
        """How many ``update()`` calls have completed."""
        self.observers: list[Callable[[str, frozenset[Any]], None]] = []
        """Called with each node's name and observations in a sensing update, before
        the node's observation update: a recorder sees what crosses a connection
        (a camera's frame, a TR node's percepts) without changing what runs."""

    @property
    def nodes(self) -> Mapping[str, ActiveNode[Any, Any, Any, Any]]:
        """Every active node by name (read-only view)."""
        return MappingProxyType(self._active)

    def node(self, name: str) -> ActiveNode[Any, Any, Any, Any]:
        """The active node called ``name``: its ``belief``, ``policy`` and ``actions``."""
        self.hierarchy.node(name)
        return self._active[name]

    def sensing_order(self) -> tuple[str, ...]:
        """The order ``update()`` senses in (see ``Hierarchy.sensing_order``)."""
        return self.hierarchy.sensing_order()

    def action_order(self) -> tuple[str, ...]:
        """The order ``update()`` acts in (see ``Hierarchy.action_order``)."""
        return self.hierarchy.action_order()

    def sensing_update(self, order: Sequence[str] | None = None) -> None:
        """SensingUpdate(X) (Definitions 5-6), in place.

        Each node with children replaces its belief by tau(O, s), O being the
        union of its children's sensing functions on their (already updated)
        beliefs; a node with no children, such as the world, is left as it is.
        """
        h = self.hierarchy
        names = h.sensing_order() if order is None else h.check_order(order, "sensing")
        for name in names:
            below = h._below[name]
            if not below:
                continue
            q = self._active[name]
            observations = frozenset().union(
                *(
                    _as_set(c.sensing(self._active[c.lower].belief), f"sensing function {c}")
                    for c in below
                )
            )
            for observe in self.observers:
                observe(name, observations)
            q.belief = q.node.observation_update(observations, q.belief)

    def action_update(self, order: Sequence[str] | None = None) -> None:
        """ActionUpdate(X) (Definitions 7-8), in place.

        Top-down, each node selects pi' = lambda(T), T the union of its parents'
        task-parameter functions on their new actions (a node with no parents
        keeps its policy), then acts a' = pi'(s) and expects s' = gamma(a', s).
        """
        h = self.hierarchy
        names = h.action_order() if order is None else h.check_order(order, "action")
        for name in names:
            q = self._active[name]
            above = h._above[name]
            if above:
                task_parameters = frozenset().union(
                    *(
                        _as_set(
                            c.task_parameters(self._active[c.upper].actions),
                            f"task-parameter function of {c}",
                        )
                        for c in above
                    )
                )
                q.policy = q.node.select_policy(task_parameters)
            q.actions = frozenset(_as_set(q.policy(q.belief), f"policy of node {name!r}"))
            q.belief = q.node.action_update(q.actions, q.belief)

    def update(
        self, sensing_order: Sequence[str] | None = None, action_order: Sequence[str] | None = None
    ) -> None:
        """One time step, Update(X) = ActionUpdate(SensingUpdate(X)) (Definition 9), in place."""
        self.sensing_update(sensing_order)
        self.action_update(action_order)
        self.steps += 1

    def describe(self) -> str:
        """The hierarchy tree with each node's current belief and actions."""

        def label(name: str) -> str:
            q = self._active[name]
            return f"{name}: belief={_short(q.belief)} actions={_show_set(q.actions)}"

        head = f"active hierarchy after {self.steps} update{'s' if self.steps != 1 else ''}, "
        return head + self.hierarchy.describe(label).removeprefix("hierarchy, ")

    def __str__(self) -> str:
        return self.describe()


def _as_set(value: Any, what: str) -> frozenset[Any] | set[Any]:
    """Refuse a non-set result early, naming the function that produced it."""
    if not isinstance(value, frozenset | set):
        raise HierarchyError(f"{what} returned {value!r}, expected a frozenset")
    return value


def _show_names(names: Iterable[str]) -> str:
    return ", ".join(repr(n) for n in names)


def _show_set(values: Iterable[Any]) -> str:
    return "{" + ", ".join(sorted(repr(v) for v in values)) + "}"


def _short(value: Any, width: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."
