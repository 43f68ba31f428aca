"""A scripted person who helps and hinders: adds, removes and moves blocks, waves a hand.

The paper's demonstration has a human putting blocks in place, taking them
off towers, and passing a hand between camera and block. ``Person`` is an
``Actor`` of the world: at each control period it carries out the events
whose time has come, in the order given. Times are simulated seconds.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from robot.world import World


@dataclass(frozen=True)
class AddBlock:
    time: float
    label: str
    position: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class RemoveBlock:
    time: float
    label: str


@dataclass(frozen=True)
class MoveBlock:
    time: float
    label: str
    position: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class PassHand:
    """A hand (a flat skin-coloured box that touches nothing) from ``start`` to ``end``
    in ``duration`` seconds, then gone."""

    time: float
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    duration: float


Event = AddBlock | RemoveBlock | MoveBlock | PassHand


class Person:
    """Carries out ``events`` when their times come; ``log`` records what was done when."""

    def __init__(self, events: Iterable[Event]) -> None:
        self.pending = sorted(events, key=lambda e: e.time)
        self.hands: list[tuple[PassHand, int]] = []
        self.log: list[tuple[float, Event]] = []

    def act(self, world: World) -> None:
        now = world.time + 1e-9
        while self.pending and self.pending[0].time <= now:
            event = self.pending.pop(0)
            self.log.append((world.time, event))
            if isinstance(event, AddBlock):
                world.add_block(event.label, event.position, event.yaw)
            elif isinstance(event, RemoveBlock):
                world.remove_block(event.label)
            elif isinstance(event, MoveBlock):
                world.move_block(event.label, event.position, event.yaw)
            else:
                self.hands.append((event, world.add_occluder(event.start)))
        for event, body in list(self.hands):
            s = (world.time - event.time) / max(event.duration, 1e-9)
            if s >= 1.0 - 1e-9:
                world.remove_occluder(body)
                self.hands.remove((event, body))
                continue
            pos = (1 - s) * np.asarray(event.start) + s * np.asarray(event.end)
            world.sim.resetBasePositionAndOrientation(body, pos.tolist(), (0, 0, 0, 1))
