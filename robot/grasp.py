"""Which way to turn the hand over a block: the fingers square to it, the hand clear.

Any yaw square to a block suits the fingers (four of them, two footprints),
but the Panda hand is 21 cm long along the fingers' axis, far wider than a
block: turned the wrong way it sweeps a neighbouring tower over. Of the
candidate yaws the wrist reaches, ``choose_hand_yaw`` takes the one whose
footprint keeps farthest from the obstacles standing as high as the hand's
underside, and sticks to the present yaw unless another is clearly better (a
neighbour that drops out of view, hidden behind a held block, must not turn
the hand back). The controller calls it with the blocks it sees; a node above
(the spatial node) may call it with the blocks it remembers and pass the yaw
in a put-down goal.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from robot import scene

HAND_HALF = (0.104, 0.032)
"""Half-extents of the hand: along the fingers' axis, across it (URDF collision mesh)."""
HAND_BOTTOM = 0.039
"""Height of the hand's underside above the grasp point."""
MIN_YAW = -2.0
"""Below this hand yaw the wrist (joint 7) runs out of travel."""
MARGIN = 0.01
"""Clearance wanted on top of the footprints' (the arm lags its commands a little)."""
STICKY = 0.01
"""How much more clearance (m) another yaw must give to be turned to."""
ENOUGH = 0.03
"""Clearance beyond which a yaw is as good as any."""

Obstacle = tuple[float, float, float]
"""(x, y, top height) of something the hand must not hit."""


def candidates(block_yaw: float) -> list[float]:
    """The hand yaws square to a block turned ``block_yaw`` that the wrist reaches."""
    base = scene.yaw_mod_90(block_yaw)
    return [c for c in (base, base + math.pi / 2, base - math.pi / 2) if c >= MIN_YAW]


def clearance(yaw: float, at: tuple[float, float, float], obstacles: Iterable[Obstacle]) -> float:
    """Gap (m, negative if they overlap) between the hand's footprint at grasp point ``at``
    and the nearest obstacle tall enough to meet it (a block, seen as its circumcircle)."""
    along = np.array([math.sin(yaw), -math.cos(yaw)])
    across = np.array([math.cos(yaw), math.sin(yaw)])
    bottom = at[2] + HAND_BOTTOM
    radius = scene.BLOCK_SIZE / math.sqrt(2) + MARGIN
    worst = ENOUGH
    for x, y, top in obstacles:
        if top < bottom - 0.01:
            continue
        d = np.array([x - at[0], y - at[1]])
        gap = max(abs(d @ along) - HAND_HALF[0], abs(d @ across) - HAND_HALF[1]) - radius
        worst = min(worst, gap)
    return worst


def choose_hand_yaw(
    block_yaw: float,
    at: tuple[float, float, float],
    obstacles: Iterable[Obstacle],
    current: float | None = None,
) -> float:
    """The best hand yaw for a block turned ``block_yaw`` with the grasp point at ``at``.

    Prefers, in order: enough clearance; the candidate nearest ``current``
    (unless another is clearer by ``STICKY``); the least turn from the robot's frame.
    """
    obstacles = list(obstacles)
    options = candidates(block_yaw)
    scored = [(clearance(c, at, obstacles), c) for c in options]
    best = max(s for s, _ in scored)
    if current is not None:
        near = min(options, key=lambda c: abs(wrap(c - current)))
        if dict((c, s) for s, c in scored)[near] >= best - STICKY:
            return near
    good = [c for s, c in scored if s >= best - 1e-9]
    return min(good, key=abs)


def clearest_yaw(
    options: Iterable[float],
    at: tuple[float, float, float],
    obstacles: Iterable[Obstacle],
    current: float,
) -> tuple[float, float]:
    """A hand yaw among ``options`` at grasp point ``at`` and its clearance: of those
    within ``STICKY`` of the clearest, the one that turns the hand least from
    ``current`` (for a put-down spot, whose block may go down at any yaw)."""
    obstacles = list(obstacles)
    scored = [(clearance(c, at, obstacles), c) for c in options]
    best = max(score for score, _ in scored)
    score, yaw = min(
        ((score, c) for score, c in scored if score >= best - STICKY),
        key=lambda sc: abs(wrap(sc[1] - current)),
    )
    return yaw, score


def wrap(angle: float) -> float:
    """``angle`` in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi
