"""The arm controller's belief state, and visual persistence.

The paper's language for each arm node is ``{(blockId, (x, y, z, p)), arm(x,
y, z), gripper, effort}``: the blocks in view with their positions and visual
persistence ``p`` in 0..4, the end-effector's position from the last commanded
pose, whether the gripper holds a block, and the arm's push force. A few
fields are added that the node's own policies need and a node above may read:
the last commanded yaw and joint angles (the rest of "the last commanded
pose"), whether the gripper was commanded closed, whether the arm has reached
its command, the goal being worked on and its status.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from robot import panda
from robot.vision import Detection

PERSISTENCE_MAX = 4
"""A block is reported upwards only at this persistence (the paper's 4)."""

IDLE, BUSY, DONE, FAILED = "idle", "busy", "done", "failed"


@dataclass(frozen=True)
class Sighting:
    """A block believed in view: its centre (m, the robot's frame), yaw mod 90, persistence."""

    label: str
    x: float
    y: float
    z: float
    yaw: float
    persistence: int

    @property
    def position(self) -> tuple[float, float, float]:
        return self.x, self.y, self.z


@dataclass(frozen=True)
class ControllerBelief:
    """One arm controller's belief state (immutable: each update makes a new one)."""

    blocks: tuple[Sighting, ...] = ()
    """The blocks in view, by label (a tuple, so that the belief hashes)."""
    arm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The grasp point's position in the last commanded pose."""
    yaw: float = 0.0
    joints: tuple[float, ...] = panda.READY
    gripper: bool = False
    """The gripper holds a block (its fingers stopped on something when closed)."""
    effort: float = 0.0
    """Push force at the wrist, newtons: positive when the hand presses on something."""
    closed: bool = False
    """The gripper was last commanded closed."""
    settled: bool = False
    """The measured joints have reached the last command."""
    goal: tuple[object, ...] | None = None
    status: str = IDLE
    released: bool = False
    """During a put-down: the block has been let go."""
    attempts: int = 0
    """During a pick-up: grasps tried that closed on nothing."""
    patience: int = 0
    """Updates spent looking for a block that is not (yet) seen."""
    looking: bool = True
    """The last frame had a camera image (the controller asked for one)."""
    skipped: bool = False
    """The camera was asked to skip the next frame while travelling (every other one):
    what it saw last stands until the frame after."""
    depth: np.ndarray | None = field(default=None, compare=False, repr=False)
    """The last frame's depth image (``Frame.depth``), for the node above."""

    def block(self, label: str) -> Sighting | None:
        return next((s for s in self.blocks if s.label == label), None)

    def reported(self) -> tuple[Sighting, ...]:
        """The blocks a node above is told of: those at full persistence."""
        return tuple(s for s in self.blocks if s.persistence >= PERSISTENCE_MAX)

    def with_(self, **changes: object) -> ControllerBelief:
        return replace(self, **changes)


def update_persistence(
    blocks: Iterable[Sighting], detections: Iterable[Detection]
) -> tuple[Sighting, ...]:
    """One frame's worth of visual persistence.

    A block seen goes up by one (to at most 4) and takes the new position; a
    block not seen goes down by one and is forgotten at 0. So a momentary
    occlusion (a hand, a blink, a misread frame) costs a block a little
    persistence but not its place in the belief, while a block gone for four
    frames is gone.
    """
    seen = {d.label: d for d in detections}
    before = {s.label: s for s in blocks}
    out: list[Sighting] = []
    for label in sorted(set(before) | set(seen)):
        old = before.get(label)
        det = seen.get(label)
        if det is not None:
            p = min(PERSISTENCE_MAX, (old.persistence if old else 0) + 1)
            out.append(Sighting(label, *det.position, det.yaw, p))
        elif old is not None and old.persistence > 1:
            out.append(replace(old, persistence=old.persistence - 1))
    return tuple(out)
