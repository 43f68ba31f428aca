"""What a distributed run needs to know of a hierarchy, beyond the hierarchy.

Every process of a run builds the same ``Hierarchy`` from the same plan (so
each node finds its connections' functions, phi for the node below, psi
for the node above, in its own process) and runs only its own node. The
coordinator, which runs no node, decides when the run ends from what the
nodes say after each update (``status``) and what they say at the end
(``final``): those are small JSON objects, the only view it has of the
nodes' beliefs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import IO, Any, Protocol

from trlang.errors import TRError
from trlang.runtime.hierarchy import ActiveNode, Hierarchy

Json = dict[str, Any]


class NodeFault(TRError):
    """A node died, stopped answering or failed: the run cannot go on.

    ``nodes`` names the nodes at fault; ``step`` is the last update every
    node finished and ``time`` the plan's clock then (simulated seconds in
    lockstep, ``None`` if the plan has no clock).
    """

    def __init__(
        self, message: str, nodes: tuple[str, ...], step: int, time: float | None = None
    ) -> None:
        super().__init__(message)
        self.nodes = nodes
        self.step = step
        self.time = time


class HierarchyPlan(Protocol):
    """A hierarchy that runs across processes (``trc run --distributed``).

    A plan may also have, and the runner uses where it does: ``wire``, the
    encoding of its connections' values (default ``wire.TERMS``, sets of
    terms; ``values.ValueWire`` for other values); ``node_names()``, its
    nodes' names without building them (the coordinator runs none); and
    ``runs(name, free_running)``, told which node this process runs once the
    hierarchy is built (``robot.pybullet_distributed``: the TR node keeps the
    world's clock)."""

    def build(self, free_running: bool) -> Hierarchy:
        """The hierarchy; the same nodes and connections in every process.
        ``free_running`` says the nodes update on the wall clock."""
        ...

    def identity(self) -> str:
        """What every process of a run must agree on (a digest of the program,
        the world and the tasks): a node whose plan says otherwise is refused."""
        ...

    def status(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        """What node ``name`` says after each of its updates."""
        ...

    def finished(self, step: int, statuses: Mapping[str, Json]) -> bool:
        """The coordinator, after update ``step`` of every node: is the run done?"""
        ...

    def clock(self, statuses: Mapping[str, Json]) -> float | None:
        """The run's time (simulated seconds) in these statuses, if it has one."""
        ...

    def finish(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        """What node ``name`` says when the run stops (it may stop its actions here)."""
        ...

    def summarise(self, finals: Mapping[str, Json], steps: int, out: IO[str]) -> int:
        """The coordinator, at the end: print the run's summary; the exit status."""
        ...
