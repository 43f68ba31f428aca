"""A scenario's person in the PyBullet world: its symbolic edits carried out on real blocks.

A scenario (``robot/scenario.py``) scripts the person symbolically: ``move o to
left_table at 1``. In the PyBullet world that has to become a position: a free
spot on the table (drawn from the run's seed), or the top of the named block.
Like the symbolic world, an edit applies only if legal when due (the block
clear and not engaged by an arm, the place a table or a clear, unengaged
block), else it is skipped and logged. The person may look at the real
world's ground truth: it is a person, not part of the robot.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from robot import panda, scene
from robot.blocks import Edit, random_move
from robot.spatial import support_of
from robot.world import World

HAND_HEIGHT = 0.22
"""How high (m) over the table top a passing hand is held: under the cameras (at least
0.3 m up), over a 4-high stack."""
ENGAGE_RADIUS = 0.10
"""A hand this near a block (in x, y) and low is working on it: the person keeps off."""


@dataclass(frozen=True)
class Intervention:
    time: float
    edit: Edit
    applied: bool
    text: str


class ScenarioPerson:
    """An ``Actor`` of ``World`` that carries out scenario ``edits`` at ``scale`` times
    their scripted times (the robot's moves take longer than the symbolic world's)."""

    def __init__(
        self,
        edits: Iterable[Edit],
        seed: int = 0,
        scale: float = 1.0,
        tables: Iterable[str] = tuple(scene.TABLES),
    ) -> None:
        self.pending = sorted(edits, key=lambda e: e.time)
        self.tables = tuple(tables)
        """The tables of the program's world: where a random move may put a block."""
        self.scale = scale
        self.rng = np.random.default_rng(seed + 1000)
        self.log: list[Intervention] = []
        self.hands: list[tuple[float, int]] = []
        """Hands held over a table: until when, and the occluder's body."""

    def next_time(self) -> float | None:
        return self.pending[0].time * self.scale if self.pending else None

    def act(self, world: World) -> None:
        for until, body in list(self.hands):
            if world.time + 1e-9 >= until:
                world.remove_occluder(body)
                self.hands.remove((until, body))
        while self.pending and self.pending[0].time * self.scale <= world.time + 1e-9:
            edit = self.pending.pop(0)
            if edit.op == "random":
                edit = self._draw(world, edit)
            problem = self._apply(world, edit)
            note = f" ({edit.note})" if edit.note else ""
            text = f"{edit}{note}" + (f": skipped, {problem}" if problem else "")
            self.log.append(Intervention(world.time, edit, problem is None, text))

    def _draw(self, world: World, edit: Edit) -> Edit:
        """A random edit made a legal move now (or left random: then it is skipped)."""
        positions = {b: world.block_pose(b)[0] for b in sorted(world.blocks)}
        layout = {b: support_of(b, positions) for b in positions}
        on = {b: p for b, p in layout.items() if p is not None}
        untouchable = [b for b in on if self._untouchable(world, b, positions)]
        move = random_move(edit.seed, on, self.tables, untouchable)
        if move is None:
            return edit
        return Edit(edit.time, "move", move[0], move[1], edit.note or "random")

    def _apply(self, world: World, edit: Edit) -> str | None:
        if edit.op == "random":
            return "no legal move"
        if edit.op == "hand":
            if edit.place not in scene.TABLES:
                return f"{edit.place} is not a table"
            x, y = scene.TABLES[edit.place].centre
            body = world.add_occluder((x, y, scene.TABLE_TOP + HAND_HEIGHT))
            self.hands.append((world.time + edit.duration, body))
            return None
        positions = {b: world.block_pose(b)[0] for b in sorted(world.blocks)}
        if edit.op == "add":
            if edit.block in positions:
                return f"{edit.block} is already in the world"
        else:
            problem = self._untouchable(world, edit.block, positions)
            if problem:
                return problem
        if edit.op == "remove":
            world.remove_block(edit.block)
            return None
        place = edit.place
        yaw = float(self.rng.uniform(-0.3, 0.3))
        if place in scene.TABLES:
            avoid = tuple((x, y) for b, (x, y, _) in positions.items() if b != edit.block)
            try:
                x, y = scene.scatter(self.rng, 1, place, min_dist=0.1, avoid=avoid)[0]
            except ValueError:
                return f"no room on {place}"
            pos = (x, y, scene.level_z(1) + 0.001)
        else:
            if place == edit.block:
                return f"{place} is the block itself"
            problem = self._untouchable(world, place, positions)
            if problem:
                return problem
            px, py, pz = positions[place]
            pos = (px, py, pz + scene.BLOCK_SIZE + 0.001)
            yaw = world.block_pose(place)[1]
        if edit.op == "add":
            world.add_block(edit.block, pos, yaw)
        else:
            world.move_block(edit.block, pos, yaw)
        return None

    def _untouchable(
        self, world: World, block: str, positions: dict[str, tuple[float, float, float]]
    ) -> str | None:
        """Why the person must leave ``block`` alone now (None if it may be touched)."""
        if block not in positions:
            return f"there is no block {block}"
        if support_of(block, positions) is None:
            return f"{block} is in a hand"
        above = [b for b in positions if b != block and support_of(b, positions) == block]
        if above:
            return f"{block} is not clear ({above[0]} is on it)"
        x, y, _ = positions[block]
        for arm, body in world.arms.items():
            hx, hy, hz = world.sim.getLinkState(body, panda.EE_LINK)[4]
            if math.hypot(hx - x, hy - y) < ENGAGE_RADIUS and hz < scene.TABLE_TOP + 0.25:
                return f"{block} is engaged by the {arm} arm"
        return None
