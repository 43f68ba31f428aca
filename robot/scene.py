"""Tables and blocks: the geometry every world of the robot builds the same way.

The real world (``world.World``) and the spatial node's mind's eye both call
these functions, so a block at (x, y, z) means the same in each. Frame: the
robot's base frame, x forward, y to the robot's left, z up (the paper's
"torso frame"), metres; the floor is z = 0 and every table top is at
``TABLE_TOP``. The arms stand on pedestals at the tables' height, between the
tables and the robot's base.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from robot import labels
from robot.sim import Sim

if TYPE_CHECKING:
    import numpy as np

BLOCK_SIZE = 0.05
BLOCK_MASS = 0.1
TABLE_TOP = 0.40
TABLE_THICKNESS = 0.04
BLOCK_FRICTION = 0.8
TABLE_RGBA = (0.55, 0.52, 0.48, 1.0)


@dataclass(frozen=True)
class Table:
    """A rectangular table top; blocks may stand ``margin`` inside its edges."""

    name: str
    centre: tuple[float, float]
    size: tuple[float, float]
    margin: float = 0.04

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies over the table, at least ``margin`` inside its edges."""
        cx, cy = self.centre
        hx, hy = self.size[0] / 2 - margin, self.size[1] / 2 - margin
        return abs(x - cx) <= hx and abs(y - cy) <= hy

    def block_region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((x_min, x_max), (y_min, y_max)) where a block's centre may be."""
        cx, cy = self.centre
        hx, hy = self.size[0] / 2 - self.margin, self.size[1] / 2 - self.margin
        return (cx - hx, cx + hx), (cy - hy, cy + hy)


TABLES: dict[str, Table] = {
    "left_table": Table("left_table", (0.50, 0.42), (0.26, 0.26)),
    "shared_table": Table("shared_table", (0.50, 0.0), (0.26, 0.26)),
    "right_table": Table("right_table", (0.50, -0.42), (0.26, 0.26)),
}

ARM_BASES: dict[str, tuple[float, float, float]] = {
    "left": (0.0, 0.21, TABLE_TOP),
    "right": (0.0, -0.21, TABLE_TOP),
}
"""Each arm's base position; both face +x."""

REACH: dict[str, tuple[str, ...]] = {
    "left": ("left_table", "shared_table"),
    "right": ("right_table", "shared_table"),
}
"""The tables each arm reaches (BLOCKS.md)."""

HOME_TABLE: dict[str, str] = {"left": "left_table", "right": "right_table"}


def level_z(level: int) -> float:
    """Height of the centre of a block ``level`` blocks up (1 = on the table)."""
    return TABLE_TOP + (level - 0.5) * BLOCK_SIZE


def table_at(x: float, y: float) -> Table | None:
    """The table under (x, y), if any."""
    for table in TABLES.values():
        if table.contains(x, y):
            return table
    return None


def configure_physics(sim: Sim) -> None:
    """Solver settings under which a 5-high tower stands still (see tests/test_pick_place.py)."""
    sim.setPhysicsEngineParameter(
        numSolverIterations=80,
        deterministicOverlappingPairs=1,
        enableConeFriction=1,
    )


def add_floor(sim: Sim) -> int:
    return sim.loadURDF("plane.urdf", useFixedBase=True)


def add_tables(sim: Sim) -> dict[str, int]:
    """The three tables as static boxes; returns name -> body id."""
    bodies = {}
    height = TABLE_TOP
    for table in TABLES.values():
        half = (table.size[0] / 2, table.size[1] / 2, height / 2)
        col = sim.createCollisionShape(sim.GEOM_BOX, halfExtents=half)
        vis = sim.createVisualShape(sim.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA)
        body = sim.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=(table.centre[0], table.centre[1], height / 2),
        )
        sim.changeDynamics(body, -1, lateralFriction=BLOCK_FRICTION)
        bodies[table.name] = body
    return bodies


def add_pedestals(sim: Sim) -> list[int]:
    """The arms' stands, for the look of it and so that nothing falls through them."""
    bodies = []
    half = (0.08, 0.08, TABLE_TOP / 2)
    for x, y, _ in ARM_BASES.values():
        col = sim.createCollisionShape(sim.GEOM_BOX, halfExtents=half)
        vis = sim.createVisualShape(sim.GEOM_BOX, halfExtents=half, rgbaColor=(0.3, 0.3, 0.3, 1))
        bodies.append(sim.createMultiBody(0.0, col, vis, basePosition=(x - 0.02, y, TABLE_TOP / 2)))
    return bodies


def add_block(
    sim: Sim,
    label: str,
    pos: tuple[float, float, float],
    yaw: float = 0.0,
    *,
    mass: float = BLOCK_MASS,
) -> int:
    """A labelled cube with its centre at ``pos``, turned ``yaw`` radians about z.

    ``frictionAnchor`` and zero restitution are what keep stacks from creeping.
    """
    if label not in labels.LABELS:
        raise ValueError(f"a block's label is a lower-case letter, not {label!r}")
    half = BLOCK_SIZE / 2
    col = sim.createCollisionShape(sim.GEOM_BOX, halfExtents=(half, half, half))
    vis = sim.createVisualShape(
        sim.GEOM_MESH, fileName=labels.cube_mesh_path(BLOCK_SIZE), meshScale=(1, 1, 1)
    )
    body = sim.createMultiBody(
        baseMass=mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=pos,
        baseOrientation=sim.getQuaternionFromEuler((0.0, 0.0, yaw)),
    )
    path = labels.texture_path(label)
    if path not in sim.textures:
        sim.textures[path] = sim.loadTexture(path)
    texture = sim.textures[path]
    sim.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=(1, 1, 1, 1))
    sim.changeDynamics(
        body,
        -1,
        lateralFriction=BLOCK_FRICTION,
        spinningFriction=0.001,
        rollingFriction=0.0,
        restitution=0.0,
        frictionAnchor=1,
    )
    return body


def yaw_mod_90(yaw: float) -> float:
    """A square's yaw folded into [-pi/4, pi/4)."""
    q = math.pi / 2
    return (yaw + q / 2) % q - q / 2


def scatter(
    rng: np.random.Generator,
    count: int,
    table: str,
    *,
    min_dist: float = 0.085,
    avoid: tuple[tuple[float, float], ...] = (),
) -> list[tuple[float, float]]:
    """``count`` random spots on ``table``, each ``min_dist`` from the others and from
    ``avoid`` (so that blocks at any yaw stand free)."""
    (x0, x1), (y0, y1) = TABLES[table].block_region()
    for _restart in range(200):  # a greedy layout can paint itself into a corner: start over
        spots: list[tuple[float, float]] = []
        taken = list(avoid)
        for _ in range(count):
            for _attempt in range(200):
                p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
                if all(math.dist(p, q) >= min_dist for q in taken):
                    break
            else:
                break
            spots.append(p)
            taken.append(p)
        if len(spots) == count:
            return spots
    raise ValueError(f"cannot fit {count} blocks {min_dist} m apart on {table}")
