"""Wiring: the world node, the two controllers and whatever sits above them.

``Rig`` builds the lower part of the paper's Figure 3 (Baxter, the two arm
controllers) as a ``trlang.runtime.hierarchy.Hierarchy``, with the nodes above
(the spatial node, or a ``Sequencer`` in tests) passed in with their
connections to the controllers.
"""

from __future__ import annotations

from collections.abc import Iterable

from robot.belief import ControllerBelief
from robot.controller import ControllerNode, motor_commands
from robot.world import ARMS, World, WorldNode, camera_sensing
from trlang.runtime.hierarchy import ActiveHierarchy, Connection, Hierarchy, Node


class Rig:
    """A world with a controller per arm, plus ``upper`` nodes; ``close()`` frees every client."""

    def __init__(
        self,
        world: World,
        upper: Iterable[Node] = (),
        upper_connections: Iterable[Connection] = (),
    ) -> None:
        self.world = world
        self.world_node = WorldNode(world)
        self.controllers = {
            arm: ControllerNode(arm, spec=world.spec, dt=world.control_dt) for arm in ARMS
        }
        connections = [
            Connection(
                lower=self.world_node.name,
                upper=c.name,
                sensing=camera_sensing(arm),
                task_parameters=motor_commands(arm),
            )
            for arm, c in self.controllers.items()
        ]
        nodes = [self.world_node, *self.controllers.values(), *upper]
        self.hierarchy = Hierarchy(nodes, self.world_node.name, [*connections, *upper_connections])
        self.active: ActiveHierarchy = self.hierarchy.start()

    def controller_name(self, arm: str) -> str:
        return self.controllers[arm].name

    def belief(self, arm: str) -> ControllerBelief:
        """The current belief of ``arm``'s controller."""
        return self.active.node(self.controllers[arm].name).belief

    def update(self, n: int = 1) -> None:
        for _ in range(n):
            self.active.update()

    def close(self) -> None:
        for c in self.controllers.values():
            c.close()
        self.world.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
