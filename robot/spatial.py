"""The spatial node: the robot's mind's eye, between the arm controllers and the TR node.

Paper, section 4 ("Spatial Node"). Its belief is a second PyBullet world
(``MindsEye``) holding the tables, the blocks it believes in, where each
camera looks and what each gripper holds. It never reads the real world: only
the controllers' ``ArmReport``s (blocks at full visual persistence, the arm's
commanded pose, gripper, goal status).

- Observation update: a block a camera reports is created, or moved, in the
  mind's eye; a block a camera should see (in its field of view, its top face
  not hidden by another believed block or a held one) but that no camera
  reports for ``MISS_LIMIT`` updates is removed, unless the real camera's
  depth image shows a nearer surface where its top face should be (a hand in
  the way: ``hidden_by_nearer``); any other block is kept (object permanence). The block in a hand is taken out of the physics and
  carried with the hand; the camera's sighting of it is ignored.
  A block seen above the table with nothing believed under it is *anchored*:
  held where seen, its support unknown (a stack seen from above shows only its
  top face).
- Action update: gravity settles what it believes (a block created a little
  high comes to rest on the one below). The physics steps only while something
  in it has changed or still moves: a scene at rest stays as it is.
- Active perception (``peeks``): while an anchored block stands on a table,
  and once no arm is in the middle of a job, an arm that reaches that table
  takes the block off (to a free spot on its own table, else on the stack's,
  where the hand at its yaw clears the stack; on a full table, onto a block it
  believes in), then looks where it was, so that the camera sees the
  block under it: anchored in turn if it too stands on the unknown, until the
  bottom of the stack is seen. The TR node's commands on that table wait
  meanwhile (those on other tables go on).
- Keeping track (``looks``): an arm with no TR command looks at a table it
  reaches that no still, high camera has looked at for ``STALE_AFTER``
  updates (the shared table, which no home overlooks), unless the other arm
  works there; a block missed where a camera looks makes every other table
  stale at once, so that the idle arms look for it there.
- Safe motion: every goal goes with a travel height (``travel_height``), the
  grasp point's height for moving sideways: ``CLEARANCE`` over the highest
  believed top face (at least ``TRAVEL_Z``), and ``SAFE_Z`` while the first
  survey is on, so that the hand never sweeps through a stack; the survey
  itself looks from ``SURVEY_Z``, over any 6-high stack's top face. An arm with
  nothing to do waits and looks from ``look_height`` (``SAFE_Z`` at least), high
  enough for its camera to see the top of a tall stack beside its home pose.
- Task-parameter function and policies: the TR node's durative
  ``pickup(Arm, Block)`` / ``putdown(Arm, Place)`` become a *job* per arm: the
  controller goal computed once from the mind's eye when the command starts
  (the block's position; a clear spot on a table or the top of a block; for
  both, the hand yaw from ``grasp.choose_hand_yaw`` on everything remembered,
  which the camera looking down at the block may not show), then,
  after a put-down, the way home over the arm's own table, where the camera
  refreshes the model. The job goes on while the command stays on.
- Sensing upward (``tr_facts``): the scene abstracted into BLOCKS.md's
  ``on(Block, Place)`` and ``holding(Arm, Block)``. A block not yet identified
  is not told: an anchored block, and whatever stands on it, has no ``on``
  fact until its support is seen (the TR node never hears a wrong
  ``on(top, table)``); the block a peek holds is ``holding(Arm, Block)``. A put-down completes for
  the TR node only when its arm is home again: until then its block is still
  reported held, so the program keeps the tables it holds until that arm is
  clear of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from robot import grasp, scene
from robot.belief import DONE, FAILED
from robot.camera import CameraPose, CameraSpec
from robot.controller import GRASP_OFFSET, TRAVEL_Z, ArmReport
from robot.kinematics import ArmModel
from robot.sim import Sim
from trlang.runtime.hierarchy import Node, Policy

ARMS = ("left", "right")
MISS_LIMIT = 8
"""Updates a block must go unreported while in plain view before it is removed: longer
than the controllers' persistence takes to climb back to 4 after a blink."""
MOVE_TOLERANCE = 0.006
"""A sighting this far (m) from the believed position moves the block in the mind's eye."""
CREATE_LIFT = 0.002
"""Blocks are created this much above where they were seen; gravity brings them down."""
LOOK_HEIGHT = TRAVEL_Z - 0.05
"""Only a camera at least this high (and still) is trusted to say a block is gone."""
STALE_AFTER = 400
"""Updates (20 s) after which a table nothing has looked at is looked at again by an idle
arm that reaches it: the person may have put a block there."""
OCCLUDER_GAP = 0.02
"""A surface this much (m) nearer the camera than a block's top face is in the way."""
BORDER_PX = 6.0
DWELL = 6
"""Updates to stay at a look pose once there, so that what is in view reaches persistence 4."""
SETTLE_STEPS = 12
REST_SPEED = 1e-4
"""Below this speed (m/s; ten times it in rad/s) a believed block is at rest."""
SPOT_GAP = 0.085
"""The least distance (m) between a put-down spot on a table and any believed block."""
TIGHT_GAP = 0.068
"""On a crowded table, the least distance (m) between a put-down spot and a block:
1.8 cm between their sides."""
FINGER_ROOM = 0.005
"""On a crowded table, the least room (m) the fingers need beside the neighbours."""
CLEARANCE = 0.05
"""How far (m) the grasp point travels above the highest believed top face: a block in
the hand hangs 2 cm below it, so 3 cm to spare."""
SAFE_Z = scene.TABLE_TOP + 0.36
"""Travel height while a table is still unknown (the first survey): clear of a 6-high stack."""
SURVEY_Z = scene.TABLE_TOP + 0.42
"""The first survey's look height: high enough for the camera to see the whole top face of
a 6-high stack anywhere on the table (from ``SAFE_Z``, one 7.5 cm off the shared table's
centre touched the image's border, and was never seen: shared_start under pixel noise)."""

Goal = tuple[object, ...]
Command = tuple[str, str, str]


@dataclass(frozen=True)
class Job:
    """One TR command being carried out by one arm: its controller goal and phase.

    Phases: ``act`` (the pick or place), ``home`` (back over the arm's table after a
    put-down), ``retry`` (home after a failed goal, then start again from the refreshed
    model), ``done`` (waiting for the TR node to move on), ``refused`` (the command's
    conditions do not hold in the mind's eye: the arm waits at home).
    """

    command: Command
    goal: Goal | None
    phase: str
    dwell: int = 0
    at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """A peek's block as first seen: where to look once it is off its stack."""


class MindsEye:
    """The spatial node's belief: a PyBullet world of what the robot believes, plus
    the arms' last reports and the jobs in hand. Mutable, like the paper's Gazebo."""

    def __init__(self, spec: CameraSpec | None = None, survey: bool = True) -> None:
        self.spec = spec or CameraSpec()
        self.sim = Sim()
        scene.configure_physics(self.sim)
        self.floor = scene.add_floor(self.sim)
        self.tables = scene.add_tables(self.sim)
        self.blocks: dict[str, int] = {}
        self.anchored: set[str] = set()
        """Blocks seen standing above the table on something not (yet) believed in: held
        where seen (static) rather than dropped by gravity, and not told to the TR node
        (nor anything on them) until their support is seen: the gap under them is
        unknown, and the spatial node looks into it (``peeks``)."""
        self.peeks: dict[str, Job | None] = {arm: None for arm in ARMS}
        """Active perception in hand per arm: taking an anchored block off its unknown
        support, to a free spot, so that the camera sees what is under it."""
        self.peeked = 0
        """Blocks moved to see under them (not the TR node's moves)."""
        self.looked: dict[str, int] = {name: 0 for name in scene.TABLES}
        """Per table, the update at which a still, high camera last looked at it (a block
        lost from view sets the others' back, so that idle arms look for it there)."""
        self.looks: dict[str, Job | None] = {arm: None for arm in ARMS}
        self.fallen: set[str] = set()
        """Blocks seen on the floor (on no table), reported once each."""
        """An idle arm's look at a table (``STALE_AFTER``)."""
        self.held: dict[str, str | None] = {arm: None for arm in ARMS}
        self.ghosts: dict[str, int] = {}
        """A collision-free copy of each held block, carried with its hand (to be drawn)."""
        self.pending: dict[str, str | None] = {arm: None for arm in ARMS}
        """A block put down whose job is not finished: still reported held."""
        self.reports: dict[str, ArmReport | None] = {arm: None for arm in ARMS}
        self.cameras: dict[str, CameraPose | None] = {arm: None for arm in ARMS}
        self.jobs: dict[str, Job | None] = {arm: None for arm in ARMS}
        self.misses: dict[str, int] = {}
        self.survey: dict[str, tuple[tuple[float, float], ...]] = {arm: () for arm in ARMS}
        if survey:  # every table is looked at, still, before any block is put on one:
            # each arm's own, and the shared table (no arm's home) by the left arm
            for arm in ARMS:
                self.survey[arm] = (scene.TABLES[scene.HOME_TABLE[arm]].centre,)
            self.survey["left"] += (scene.TABLES["shared_table"].centre,)
        self.events: list[str] = []
        """Creations, removals and job changes, for progress output (the runner drains it)."""
        self.updates = 0
        self.pickups = 0
        self.moves = 0
        """Put-downs completed (their arm home again): the symbolic world's ``moves``."""
        self.failures = 0
        self.restless = False
        """Something changed in the physics, or still moves: the next ``step`` runs it."""
        self.steps = 0
        """Physics steps taken (the action updates that found the scene at rest take none)."""
        self.sightlines: tuple[tuple, dict[tuple[str, str], bool]] | None = None
        """The scene ``Sight`` last answered for, and its answers (``should_see``)."""

    def close(self) -> None:
        self.sim.close()

    # -- blocks --------------------------------------------------------------------------

    def pose(self, label: str) -> tuple[tuple[float, float, float], float]:
        pos, quat = self.sim.getBasePositionAndOrientation(self.blocks[label])
        return (pos[0], pos[1], pos[2]), self.sim.getEulerFromQuaternion(quat)[2]

    def positions(self) -> dict[str, tuple[float, float, float]]:
        """Every block the mind's eye holds in its physics (not the held ones), by label."""
        return {label: self.pose(label)[0] for label in sorted(self.blocks)}

    def add(
        self, label: str, pos: tuple[float, float, float], yaw: float, *, seen: bool = False
    ) -> None:
        """Believe in ``label`` at ``pos``; a block ``seen`` there with nothing believed
        under it is anchored (see ``anchored``)."""
        static = seen and self._unsupported(label, pos)
        mass = 0.0 if static else scene.BLOCK_MASS
        self.blocks[label] = scene.add_block(self.sim, label, pos, yaw, mass=mass)
        self.restless = True
        self.misses[label] = 0
        if static:
            self.anchored.add(label)

    def _unsupported(self, label: str, pos: tuple[float, float, float]) -> bool:
        positions = {**self.positions(), label: pos}
        return support_of(label, positions) is None and pos[2] > scene.level_z(1) + 0.02

    def place(self, label: str, pos: tuple[float, float, float], yaw: float) -> None:
        """A camera saw ``label`` at ``pos``: create it, or move it there."""
        if label in self.blocks:
            self.remove(label)
        self.add(label, pos, yaw, seen=True)
        self.unanchor()

    def unanchor(self) -> None:
        """Give gravity back to anchored blocks whose support is now believed in."""
        for label in sorted(self.anchored):
            pos, yaw = self.pose(label)
            if not self._unsupported(label, pos):
                self.remove(label)
                self.add(label, pos, yaw)

    def move(self, label: str, pos: tuple[float, float, float], yaw: float) -> None:
        body = self.blocks[label]
        quat = self.sim.getQuaternionFromEuler((0.0, 0.0, yaw))
        self.sim.resetBasePositionAndOrientation(body, pos, quat)
        self.sim.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0))
        self.restless = True

    def remove(self, label: str) -> None:
        self.sim.removeBody(self.blocks.pop(label))
        self.restless = True
        self.misses.pop(label, None)
        self.anchored.discard(label)

    def grab(self, arm: str, label: str) -> None:
        """``label`` is now in ``arm``'s hand: out of the physics, a ghost in the hand."""
        yaw = self.pose(label)[1] if label in self.blocks else 0.0
        if label in self.blocks:
            self.remove(label)
        ghost = scene.add_block(self.sim, label, (0.0, 0.0, -1.0), yaw, mass=0.0)
        self.sim.setCollisionFilterGroupMask(ghost, -1, 0, 0)
        self.ghosts[arm] = ghost
        self.held[arm] = label
        self.pickups += 1

    def release(self, arm: str, report: ArmReport) -> str | None:
        """The hand let go: the block reappears under it, for gravity to settle."""
        label = self.held[arm]
        self.held[arm] = None
        if arm in self.ghosts:
            self.sim.removeBody(self.ghosts.pop(arm))
        if label is not None:
            x, y, z = report.position
            self.add(label, (x, y, z + GRASP_OFFSET + CREATE_LIFT), report.yaw)
            self.unanchor()
        return label

    def carry(self, arm: str, report: ArmReport) -> None:
        if arm in self.ghosts:
            x, y, z = report.position
            quat = self.sim.getQuaternionFromEuler((0.0, 0.0, report.yaw))
            self.sim.resetBasePositionAndOrientation(
                self.ghosts[arm], (x, y, z + GRASP_OFFSET), quat
            )

    def step(self, n: int = SETTLE_STEPS) -> None:
        """Let gravity act for ``n`` steps, if a block was added, moved or removed or
        still moves since it last came to rest (a scene at rest stays as it is)."""
        if not self.restless:
            return
        for _ in range(n):
            self.sim.stepSimulation()
        self.steps += n
        self.restless = any(self._moving(body) for body in self.blocks.values())

    def _moving(self, body: int) -> bool:
        linear, angular = self.sim.getBaseVelocity(body)
        return max(map(abs, linear)) > REST_SPEED or max(map(abs, angular)) > 10 * REST_SPEED

    # -- the symbolic view ---------------------------------------------------------------

    def layout(self) -> dict[str, str]:
        """Block -> what it stands on (a block right under it, or a table), for every
        block in the physics that stands on something known: an anchored block, and
        whatever stands on it, is left out (its support is not identified yet)."""
        positions = self.positions()
        out = {}
        for label in positions:
            place = support_of(label, positions)
            if place is not None:
                out[label] = place
        for label in sorted(out):
            below, seen = label, set()
            while below in out and below not in seen:
                seen.add(below)
                below = out[below]
            if below not in scene.TABLES:
                del out[label]
        return out

    def travel_height(self) -> float:
        """The grasp point's height for moving sideways: over the highest believed top
        face with ``CLEARANCE`` to spare, and at ``SAFE_Z`` while a table is unsurveyed."""
        if any(self.survey.values()):
            return SAFE_Z
        tops = [z + scene.BLOCK_SIZE / 2 for _, _, z in self.positions().values()]
        return max([TRAVEL_Z, *(top + CLEARANCE for top in tops)])

    def look_height(self) -> float:
        """An idle arm's height: ``SAFE_Z`` at least, so that its camera sees the top of
        the tallest stack it believes in, and a block put on it since (a person's): from
        the travel height the top of a three-block tower beside the home pose is out of
        the camera's view (shared_start with yawed stacks, seed 2: the person put g on a
        finished tower, unseen, and the run stalled)."""
        return max(SAFE_Z, self.travel_height())

    def reported_held(self) -> dict[str, str]:
        """Arm -> the block the TR node is told it holds."""
        out = {}
        for arm in ARMS:
            label = self.held[arm] or self.pending[arm]
            if label is not None:
                out[arm] = label
        return out

    def facts(self) -> list[tuple[str, str, str]]:
        """BLOCKS.md's snapshot: ``on`` for each block not held, in label order, then
        ``holding`` per arm."""
        held = self.reported_held()
        layout = self.layout()
        out: list[tuple[str, str, str]] = []
        for label in sorted(layout):
            if label not in held.values():
                out.append(("on", label, layout[label]))
        out += [("holding", arm, held[arm]) for arm in sorted(held)]
        return out


def support_of(label: str, positions: Mapping[str, tuple[float, float, float]]) -> str | None:
    """What the block at ``positions[label]`` stands on, from block centres alone:
    the block whose top is at its bottom and under its centre, else the table under it
    if it stands on the table top. Used on the mind's eye and, by tests and the runner,
    on the real world's ground truth."""
    x, y, z = positions[label]
    best, best_dz = None, 0.02
    for other, (ox, oy, oz) in positions.items():
        if other == label:
            continue
        if abs(ox - x) < 0.6 * scene.BLOCK_SIZE and abs(oy - y) < 0.6 * scene.BLOCK_SIZE:
            dz = abs(z - oz - scene.BLOCK_SIZE)
            if dz < best_dz:
                best, best_dz = other, dz
    if best is not None:
        return best
    table = scene.table_at(x, y)
    if table is not None and abs(z - scene.level_z(1)) < 0.015:
        return table.name
    return None


# -- seeing --------------------------------------------------------------------------------


def _top_points(pos: tuple[float, float, float], yaw: float, inset: float) -> np.ndarray:
    """The centre and four corners (``inset`` of the half-side in) of a block's top face."""
    h = scene.BLOCK_SIZE / 2
    c, s = math.cos(yaw), math.sin(yaw)
    pts = [(0.0, 0.0)] + [(sx * h * inset, sy * h * inset) for sx in (-1, 1) for sy in (-1, 1)]
    return np.array([(pos[0] + c * a - s * b, pos[1] + s * a + c * b, pos[2] + h) for a, b in pts])


def _segments_hit_boxes(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether any segment p-q[i] passes through any box [lo[j], hi[j]] (slab method;
    ``q`` is (N, 3), ``lo`` and ``hi`` (M, 3))."""
    if len(lo) == 0:
        return False
    d = (q - p)[:, None, :]  # (N, 1, 3)
    flat = np.abs(d) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lo[None, :, :] - p) / d
        b = (hi[None, :, :] - p) / d
    outside = flat & ((p < lo) | (p > hi))[None, :, :]  # parallel to a slab and out of it
    near = np.where(flat, -np.inf, np.minimum(a, b)).max(axis=2, initial=0.0)
    far = np.where(flat, np.inf, np.maximum(a, b)).min(axis=2, initial=1.0)
    return bool(np.any((near <= far) & ~outside.any(axis=2)))


class Sight:
    """``should_see`` for many blocks in one observation update: each believed block's
    pose and box are read once, not once per block it might hide; and the answers of
    the last update again while neither the cameras nor any block have moved."""

    def __init__(self, eye: MindsEye) -> None:
        self.eye = eye
        self.poses = {label: eye.pose(label) for label in eye.blocks}
        self.boxes = {label: eye.sim.getAABB(body) for label, body in eye.blocks.items()}
        self.ghost_boxes = [eye.sim.getAABB(g) for g in eye.ghosts.values()]
        cameras = tuple(
            None if c is None else (*c.eye, *c.forward, *c.up) for c in eye.cameras.values()
        )
        scene_now = (cameras, tuple(self.poses.items()), tuple(self.boxes.items()))
        key = (*scene_now, tuple(self.ghost_boxes))
        last = eye.sightlines
        self.answers: dict[tuple[str, str], bool] = (
            last[1] if last is not None and last[0] == key else {}
        )
        eye.sightlines = (key, self.answers)

    def should_see(self, arm: str, label: str) -> bool:
        """Whether ``arm``'s camera, still and high, must see ``label``'s top face whole:
        inside the image clear of its border (vision ignores faces that touch it) and no
        other believed block, held ones included, between the camera and any of it."""
        if len(self.eye.blocks) != len(self.poses):  # a block removed since: ask afresh
            self.answers = {}
            self.eye.sightlines = None
        known = self.answers.get((arm, label))
        if known is None:
            known = self.answers[arm, label] = self._should_see(arm, label)
        return known

    def _should_see(self, arm: str, label: str) -> bool:
        eye = self.eye
        cam = eye.cameras[arm]
        if cam is None or label not in eye.blocks:
            return False
        pos, yaw = self.poses[label]
        corners = _top_points(pos, yaw, 1.0)
        if np.any((corners - cam.eye) @ cam.forward <= 0.0):
            return False
        uv = cam.project(eye.spec, corners)
        w, h = eye.spec.width, eye.spec.height
        if uv[:, 0].min() < BORDER_PX or uv[:, 0].max() > w - 1 - BORDER_PX:
            return False
        if uv[:, 1].min() < BORDER_PX or uv[:, 1].max() > h - 1 - BORDER_PX:
            return False
        boxes = [self.boxes[other] for other in eye.blocks if other != label]
        boxes += self.ghost_boxes
        if not boxes:
            return True
        lo = np.array([b[0] for b in boxes], float)
        hi = np.array([b[1] for b in boxes], float)
        targets = _top_points(pos, yaw, 0.7) + np.array([0.0, 0.0, 0.001])
        return not _segments_hit_boxes(cam.eye, targets, lo, hi)


def should_see(eye: MindsEye, arm: str, label: str) -> bool:
    """``Sight.should_see`` for one block."""
    return Sight(eye).should_see(arm, label)


def hidden_by_nearer(eye: MindsEye, arm: str, label: str) -> bool:
    """Whether ``arm``'s real camera shows a surface nearer than ``label``'s top face
    where the face should be (a hand between camera and block, say), by its depth image:
    then not seeing the block says nothing about it. Without a depth image, False."""
    cam, report = eye.cameras[arm], eye.reports[arm]
    depth = report.depth if report is not None else None
    if cam is None or depth is None or label not in eye.blocks:
        return False
    if depth.shape != (eye.spec.height, eye.spec.width):
        return False  # a near camera's smaller image: never one of the high cameras here
    pos, yaw = eye.pose(label)
    points = _top_points(pos, yaw, 0.7)
    expected = (points - cam.eye) @ cam.forward
    uv = np.rint(cam.project(eye.spec, points)).astype(int)
    h, w = depth.shape
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    if not inside.any():
        return False
    measured = depth[uv[inside, 1], uv[inside, 0]]
    nearer = measured < expected[inside] - OCCLUDER_GAP
    return bool(nearer.sum() * 2 > inside.sum())


# -- choosing places -----------------------------------------------------------------------


def _obstacles(eye: MindsEye, skip: tuple[str, ...]) -> list[grasp.Obstacle]:
    return [
        (x, y, z + scene.BLOCK_SIZE / 2)
        for label, (x, y, z) in eye.positions().items()
        if label not in skip
    ]


def free_spot(
    eye: MindsEye,
    table: str,
    skip: tuple[str, ...] = (),
    avoid: tuple[tuple[float, float, float], ...] = (),
    *,
    yaw: float = 0.0,
    strict: bool = False,
) -> tuple[float, float, float] | None:
    """A clear spot on ``table`` for a block held with the hand at ``yaw``, and the hand
    yaw to put it down at: the grid point farthest from the believed blocks and the
    ``avoid`` points (top faces of stacks not fully known), where a hand yaw keeps the
    hand clear of them, ties to the table's centre. The yaw is square to ``yaw`` (the
    block turns least), else square to the robot (a block may stand on a table at any
    yaw, and a crowded table's blocks are mostly square to it). On a crowded table, a
    finer grid and ``TIGHT_GAP``, the fingers ``FINGER_ROOM`` clear. Unless ``strict``,
    then a spot far enough from the blocks where no yaw clears the hand (the hand may
    brush a single block; a peek must not brush a stack it cannot see), then a tight
    spot whose hand clears every stack, passing over lone blocks (one_two_towers: six
    blocks on the one arm's table left no other, and the put-down was refused for
    ever). None if full."""
    (x0, x1), (y0, y1) = scene.TABLES[table].block_region()
    cx, cy = scene.TABLES[table].centre
    at_z = scene.level_z(1) - GRASP_OFFSET
    obstacles = _obstacles(eye, skip) + list(avoid)
    # The hand's underside, at a put-down on the table, passes 9 mm over a lone block.
    stacks = [o for o in obstacles if o[2] > scene.TABLE_TOP + scene.BLOCK_SIZE + 0.005]
    yaws = grasp.candidates(yaw) + grasp.candidates(0.0)
    # (least gap to a block, grid points a side, room the hand needs, what it must clear)
    passes: list[tuple[float, int, float | None, list[grasp.Obstacle]]] = [
        (SPOT_GAP, 7, 0.0, obstacles),
        (TIGHT_GAP, 13, FINGER_ROOM, obstacles),
    ]
    if not strict:
        passes += [(SPOT_GAP, 7, None, obstacles), (TIGHT_GAP, 13, FINGER_ROOM, stacks)]
    for least_gap, points, room, clear_of in passes:
        best, best_score = None, None
        for x in np.linspace(x0, x1, points):
            for y in np.linspace(y0, y1, points):
                gap = min((math.hypot(x - ox, y - oy) for ox, oy, _ in obstacles), default=1.0)
                if gap < least_gap:
                    continue
                at = (float(x), float(y), at_z)
                hand, clear = grasp.clearest_yaw(yaws, at, clear_of, yaw)
                if room is not None and clear < room:
                    continue
                score = (round(min(gap, 0.12) + min(clear, 0.0), 4), -math.hypot(x - cx, y - cy))
                if best_score is None or score > best_score:
                    best, best_score = (float(x), float(y), hand), score
        if best is not None:
            return best
    return None


def table_under(eye: MindsEye, label: str) -> str | None:
    """The table the stack holding ``label`` stands on."""
    layout = eye.layout()
    seen = set()
    while label not in scene.TABLES and label not in seen:
        seen.add(label)
        place = layout.get(label)
        if place is None:
            return None
        label = place
    return label if label in scene.TABLES else None


def pickup_goal(eye: MindsEye, label: str, current: float) -> Goal:
    """The controller goal that picks ``label`` up, with the hand's yaw clear of
    every block remembered beside it, which the camera, looking down at the block,
    may not show (a stack in shadow); ``current``: the hand's yaw now."""
    (x, y, z), block_yaw = eye.pose(label)
    at = (x, y, z - GRASP_OFFSET)
    yaw = grasp.choose_hand_yaw(block_yaw, at, _obstacles(eye, (label,)), current)
    return ("pickup", x, y, z, yaw)


def task_goal(eye: MindsEye, arm: str, command: Command) -> Goal | None:
    """The controller goal for a TR command, or None if its conditions do not hold
    in the mind's eye (BLOCKS.md: then the action does nothing)."""
    kind, _, target = command
    report = eye.reports[arm]
    current = report.yaw if report else 0.0
    if kind == "pickup":
        if eye.held[arm] or eye.pending[arm] or target not in eye.blocks:
            return None
        if any(place == target for _, _, place in eye.facts() if _ == "on"):
            return None
        if table_under(eye, target) not in scene.REACH[arm]:
            return None
        return pickup_goal(eye, target, current)
    if kind == "putdown":
        held = eye.held[arm]
        if held is None:
            return None
        if target in scene.TABLES:
            if target not in scene.REACH[arm]:
                return None
            spot = free_spot(eye, target, skip=(held,), yaw=current)
            if spot is None:
                return None
            x, y, hand_yaw = spot
            return ("putdown", x, y, scene.level_z(1), hand_yaw)
        else:
            if target not in eye.blocks or table_under(eye, target) not in scene.REACH[arm]:
                return None
            if any(place == target for _, _, place in eye.facts() if _ == "on"):
                return None
            (x, y, below_z), block_yaw = eye.pose(target)
            z = below_z + scene.BLOCK_SIZE
        at = (x, y, z - GRASP_OFFSET)
        yaw = grasp.choose_hand_yaw(block_yaw, at, _obstacles(eye, (held, target)), current)
        return ("putdown", x, y, z, yaw)
    return None


def why_not(eye: MindsEye, action: object) -> str | None:
    """Why the spatial node is not carrying out the TR node's ``action`` (for a stall's
    report), or None if it is, or has done it."""
    if not (isinstance(action, tuple) and len(action) == 3 and action[1] in ARMS):
        return None
    kind, arm, target = (str(part) for part in action)
    job = eye.jobs[arm]
    if job is None or job.command != (kind, arm, target):
        return "not started by the spatial node"
    if job.phase != "refused":
        return None if job.phase == "done" else f"the {arm} arm is at its {job.phase} phase"
    believed = set(eye.blocks) | set(scene.TABLES)
    if kind == "pickup":
        if eye.held[arm] or eye.pending[arm]:
            why = f"the {arm} hand is not empty"
        elif target not in eye.blocks:
            why = f"{target} is not in the mind's eye"
        elif table_under(eye, target) not in scene.REACH[arm]:
            why = f"{target} is on no table the {arm} arm reaches"
        else:
            why = f"{target} is not clear"
    elif eye.held[arm] is None:
        why = f"the {arm} hand holds nothing"
    elif target not in believed:
        why = f"{target} is not in the mind's eye"
    elif target in scene.TABLES and target in scene.REACH[arm]:
        why = f"no free spot on {target}"
    elif target in scene.TABLES or table_under(eye, target) not in scene.REACH[arm]:
        why = f"{target} is not reached by the {arm} arm"
    else:
        why = f"{target} is not clear"
    return f"refused by the spatial node: {why}"


# -- the node ------------------------------------------------------------------------------


class SpatialNode(Node[MindsEye, tuple, Command, ArmReport]):
    """The mind's eye as a node: reports from the controllers in, facts up, goals down."""

    def __init__(
        self, spec: CameraSpec | None = None, name: str = "spatial", survey: bool = True
    ) -> None:
        super().__init__(name)
        self.spec = spec or CameraSpec()
        self.survey = survey
        self.models = {arm: ArmModel(scene.ARM_BASES[arm]) for arm in ARMS}
        self.eye: MindsEye | None = None

    def close(self) -> None:
        for model in self.models.values():
            model.close()
        if self.eye is not None:
            self.eye.close()

    def initial_belief(self) -> MindsEye:
        self.eye = MindsEye(self.spec, survey=self.survey)
        return self.eye

    def initial_policy(self) -> Policy[MindsEye, tuple]:
        return partial(self._policy, {})

    def select_policy(self, task_parameters: frozenset[Command]) -> Policy[MindsEye, tuple]:
        commands: dict[str, Command] = {}
        for term in sorted(task_parameters, key=repr):
            if isinstance(term, tuple) and len(term) == 3 and term[1] in ARMS:
                commands.setdefault(str(term[1]), (str(term[0]), str(term[1]), str(term[2])))
        return partial(self._policy, commands)

    # -- observation update ----------------------------------------------------------------

    def observation_update(self, observations: frozenset[ArmReport], eye: MindsEye) -> MindsEye:
        reports = {r.arm: r for r in observations if isinstance(r, ArmReport)}
        for arm in ARMS:
            r = reports.get(arm)
            if r is None:
                continue
            eye.reports[arm] = r
            high = r.settled and r.looking and r.position[2] >= LOOK_HEIGHT and r.joints
            eye.cameras[arm] = self.models[arm].camera(r.joints) if high else None
            self._grip(eye, arm, r)
            eye.carry(arm, r)
        held = {label for label in eye.held.values() if label}
        held |= {job.command[2] for job in map(partial(_pick_job, eye), ARMS) if job}
        sighted: set[str] = set()
        for arm in ARMS:
            r = reports.get(arm)
            for s in r.blocks if r else ():
                if s.label in held or s.label in sighted:
                    continue
                sighted.add(s.label)
                pos = (s.x, s.y, s.z + CREATE_LIFT)
                if s.label not in eye.blocks:
                    eye.place(s.label, pos, s.yaw)
                    eye.events.append(f"mind's eye: {s.label} seen by the {arm} camera, created")
                elif math.dist(eye.pose(s.label)[0], s.position) > MOVE_TOLERANCE:
                    eye.place(s.label, pos, s.yaw)
                eye.misses[s.label] = 0
                fallen = s.z < scene.TABLE_TOP
                if fallen and s.label not in eye.fallen:
                    eye.events.append(
                        f"mind's eye: {s.label} lies on the floor, on no table: no arm "
                        f"reaches it, and the TR node is not told of it"
                    )
                if fallen:
                    eye.fallen.add(s.label)
                else:
                    eye.fallen.discard(s.label)
        unseen = sorted(set(eye.blocks) - sighted - held)
        sight = Sight(eye) if unseen and any(eye.cameras.values()) else None
        for label in unseen:
            looking = [a for a in ARMS if sight is not None and sight.should_see(a, label)]
            if looking and all(hidden_by_nearer(eye, arm, label) for arm in looking):
                continue  # occluded (a hand in the way): neither seen nor missed
            if looking:
                eye.misses[label] = eye.misses.get(label, 0) + 1
                if eye.misses[label] >= MISS_LIMIT:
                    x, y, _ = eye.pose(label)[0]
                    gone_from = scene.table_at(x, y)
                    for name in eye.looked:  # look for it at the other tables
                        if gone_from is None or name != gone_from.name:
                            eye.looked[name] = -STALE_AFTER
                    eye.remove(label)
                    eye.events.append(f"mind's eye: {label} not where a camera looks, removed")
            else:
                eye.misses[label] = 0
        for arm in ARMS:
            r = reports.get(arm)
            if eye.cameras[arm] is not None and r is not None:
                table = scene.table_at(r.position[0], r.position[1])
                if table is not None:
                    eye.looked[table.name] = eye.updates
        eye.updates += 1
        return eye

    def _grip(self, eye: MindsEye, arm: str, r: ArmReport) -> None:
        """Follow the gripper: a block taken (the one the job picks, else the nearest),
        or let go (a put-down's block stays reported held until its job ends)."""
        if r.gripper and eye.held[arm] is None:
            job = _pick_job(eye, arm)
            if job is not None:
                # The fingers may touch the block for a moment and slip: the block is
                # taken only when the controller's pick is done, lifted with it.
                if r.goal == job.goal and r.status == DONE and job.command[2] in eye.blocks:
                    eye.grab(arm, job.command[2])
                return
            label = _nearest(eye, r.position)
            if label is not None:
                eye.grab(arm, label)
        elif not r.gripper and eye.held[arm] is not None:
            label = eye.release(arm, r)
            job = eye.jobs[arm]
            if job and job.command[0] == "putdown" and job.phase == "act":
                eye.pending[arm] = label

    # -- policy ----------------------------------------------------------------------------

    def _policy(self, commands: Mapping[str, Command], eye: MindsEye) -> frozenset[tuple]:
        out: set[tuple] = {("goal", arm, ("travel", _travel(eye, arm, commands))) for arm in ARMS}
        if any(eye.survey.values()):
            for arm in ARMS:
                out |= self._survey(eye, arm)
            return frozenset(out)
        peeks = dict(eye.peeks)
        if not any(peeks.values()) and all(_arm_idle(eye, arm) for arm in ARMS):
            peeks.update(_peeks_to_start(eye))
        looks = {arm: eye.looks[arm] if commands.get(arm) is None else None for arm in ARMS}
        for arm in ARMS:
            if peeks[arm] is None and commands.get(arm) is None and looks[arm] is None:
                looks[arm] = _look_to_start(eye, arm, commands, {**peeks, **looks})
        out |= {("look", arm, None) for arm in ARMS if looks[arm] is None and eye.looks[arm]}
        peeked = {_peek_table(eye, job) for job in (*peeks.values(), *looks.values()) if job}
        for arm in ARMS:
            job = peeks[arm]
            if job is not None:
                out |= self._peek(eye, arm, job)
                continue
            look = looks[arm]
            if look is not None:
                out |= self._look(eye, arm, look)
                continue
            cmd = commands.get(arm)
            if cmd is not None and peeked & _command_tables(eye, cmd):
                out.add(("goal", arm, ("home",)))  # the TR command waits for the look
                continue
            out |= self._arm_policy(eye, arm, cmd)
        return frozenset(out)

    def _look(self, eye: MindsEye, arm: str, job: Job) -> set[tuple]:
        """An idle arm looks at a table (still, for ``DWELL`` updates), then is done."""
        r = eye.reports[arm]
        if r is not None and r.goal == job.goal and r.status == DONE:
            if job.dwell >= DWELL:
                return {("look", arm, None), ("goal", arm, ("home",))}
            job = replace(job, dwell=job.dwell + 1)
        return {("look", arm, job), ("goal", arm, job.goal)}

    def _peek(self, eye: MindsEye, arm: str, job: Job) -> set[tuple]:
        """Active perception: take the anchored block off (``act``), put it on a free
        spot (``place``), then look where it was (``look``) so that the camera sees what
        is under it; a block seen there without support starts the next peek."""
        r = eye.reports[arm]
        status = r.status if r is not None and r.goal == job.goal else None
        if job.phase == "act" and status == DONE:
            job = replace(job, goal=_peek_putdown(eye, arm, job), phase="place")
        elif (job.phase == "act" and status == FAILED) or (
            job.phase == "place" and status in (DONE, FAILED)
        ):
            job = replace(job, goal=("look", job.at[0], job.at[1]), phase="look", dwell=0)
        elif job.phase == "look" and status == DONE:
            if job.dwell >= DWELL:
                return {("peek", arm, None), ("goal", arm, job.goal)}
            job = replace(job, dwell=job.dwell + 1)
        return {("peek", arm, job), ("goal", arm, job.goal)}

    def _survey(self, eye: MindsEye, arm: str) -> set[tuple]:
        r = eye.reports[arm]
        if not eye.survey[arm]:
            return {("goal", arm, ("home",))}
        x, y = eye.survey[arm][0]
        goal = ("look", x, y, SURVEY_Z)
        dwell = eye.jobs[arm].dwell if eye.jobs[arm] else 0
        if r is not None and r.goal == goal and r.status == DONE:
            if dwell >= DWELL:
                return {("survey_done", arm), ("job", arm, None)}
            return {
                ("goal", arm, goal),
                ("job", arm, Job(("look", arm, ""), goal, "act", dwell + 1)),
            }
        return {("goal", arm, goal)}

    def _arm_policy(self, eye: MindsEye, arm: str, cmd: Command | None) -> set[tuple]:
        job = eye.jobs[arm]
        r = eye.reports[arm]
        out: set[tuple] = set()
        if job is not None and job.command != cmd:
            if eye.pending[arm]:
                out.add(("flush", arm))
            job = None
        if cmd is None:
            return out | {("goal", arm, ("home",)), ("job", arm, None)}
        if job is None or job.phase == "refused":
            goal = task_goal(eye, arm, cmd)
            job = Job(cmd, goal, "act" if goal else "refused")
        if job.phase == "refused":
            return out | {("goal", arm, ("home",)), ("job", arm, job)}
        status = r.status if r is not None and r.goal == job.goal else None
        if job.phase == "act":
            if status == DONE:
                job = replace(job, phase="done" if cmd[0] == "pickup" else "home")
            elif status == FAILED:
                job = replace(job, phase="retry")
                out.add(("failed", arm, cmd))
        if job.phase == "act":
            return out | {("goal", arm, job.goal), ("job", arm, job)}
        if job.phase in ("home", "retry"):
            home = r is not None and r.goal == ("home",) and r.status == DONE
            if home and job.dwell >= DWELL:
                if eye.pending[arm]:
                    out.add(("flush", arm))
                job = None if job.phase == "retry" else replace(job, phase="done")
                return out | {("job", arm, job), ("goal", arm, ("home",))}
            job = replace(job, dwell=job.dwell + 1) if home else job
            return out | {("goal", arm, ("home",)), ("job", arm, job)}
        return out | {("job", arm, job)}  # done: hold still until the TR node moves on

    # -- action update ---------------------------------------------------------------------

    def action_update(self, actions: frozenset[tuple], eye: MindsEye) -> MindsEye:
        for a in sorted(actions, key=repr):
            if a[0] == "job":
                old = eye.jobs[a[1]]
                eye.jobs[a[1]] = a[2]
                if (
                    a[2] is not None
                    and a[2].phase == "done"
                    and (old is None or old.phase != "done")
                ):
                    if a[2].command[0] == "putdown":
                        eye.moves += 1
                if a[2] is not None and (old is None or old.command != a[2].command):
                    if a[2].command[0] != "look":
                        eye.events.append(f"spatial: {_show_job(a[1], a[2])}")
            elif a[0] == "peek":
                old = eye.peeks[a[1]]
                eye.peeks[a[1]] = a[2]
                if old is None and a[2] is not None:
                    eye.events.append(
                        f"spatial: {a[2].command[2]} stands on something unseen: the {a[1]} "
                        f"arm takes it off to look under it"
                    )
                elif old is not None and old.phase == "place" and a[2] and a[2].phase == "look":
                    eye.peeked += 1
            elif a[0] == "look":
                eye.looks[a[1]] = a[2]
            elif a[0] == "flush":
                eye.pending[a[1]] = None
            elif a[0] == "survey_done":
                eye.survey[a[1]] = eye.survey[a[1]][1:]
            elif a[0] == "failed":
                eye.failures += 1
                eye.events.append(f"spatial: {a[1]} arm failed {a[2][0]} of {a[2][2]}: retrying")
        eye.step()
        return eye


def _show_job(arm: str, job: Job) -> str:
    kind, _, target = job.command
    if job.goal is None:
        return f"{kind}({arm}, {target}) refused: its conditions do not hold in the mind's eye"
    xyz = ", ".join(f"{float(v):.3f}" for v in job.goal[1:4])
    yaw = f", hand yaw {float(job.goal[4]):+.2f}" if len(job.goal) > 4 else ""
    return f"{kind}({arm}, {target}) -> {job.goal[0]} at ({xyz}){yaw}"


def _pick_job(eye: MindsEye, arm: str) -> Job | None:
    """The job (the TR node's pick-up or a peek) whose pick ``arm`` is in the middle
    of (its camera sees the block rise with it), if any."""
    peek = eye.peeks[arm]
    if peek is not None and peek.phase == "act":
        return peek
    job = eye.jobs[arm]
    if job is not None and job.command[0] == "pickup" and job.phase == "act":
        return job
    return None


def _travel(eye: MindsEye, arm: str, commands: Mapping[str, Command]) -> float:
    """The arm's travel height: ``travel_height``, or, for an arm with nothing to do
    (at home, or keeping track of a table), ``look_height``."""
    idle = commands.get(arm) is None and _arm_idle(eye, arm) and eye.peeks[arm] is None
    return eye.look_height() if idle else eye.travel_height()


def _arm_idle(eye: MindsEye, arm: str) -> bool:
    """Whether ``arm`` is free for a peek: empty-handed and no TR job under way."""
    job = eye.jobs[arm]
    busy = job is not None and job.phase not in ("done", "refused")
    return eye.held[arm] is None and eye.pending[arm] is None and not busy


def _peeks_to_start(eye: MindsEye) -> dict[str, Job]:
    """A peek for each table with an anchored block (its highest first), by an arm that
    reaches it (its own table's arm first), one per arm and per table."""
    started: dict[str, Job] = {}
    tables: set[str] = set()
    by_height = sorted(eye.anchored, key=lambda label: (-eye.pose(label)[0][2], label))
    for label in by_height:
        (x, y, z), _ = eye.pose(label)
        table = scene.table_at(x, y)
        if table is None or table.name in tables:
            continue
        arms = [a for a in ARMS if table.name in scene.REACH[a] and a not in started]
        arms.sort(key=lambda a: (scene.HOME_TABLE[a] != table.name, _crowd(eye, a)))
        if not arms:
            continue
        arm = arms[0]
        tables.add(table.name)
        report = eye.reports[arm]
        goal = pickup_goal(eye, label, report.yaw if report else 0.0)
        started[arm] = Job(("peek", arm, label), goal, "act", at=(x, y, z))
    return started


def _look_to_start(
    eye: MindsEye, arm: str, commands: Mapping[str, Command], busy: Mapping[str, Job | None]
) -> Job | None:
    """A look by idle ``arm`` at a table it reaches that nothing has looked at for
    ``STALE_AFTER`` updates (the stalest first), unless the other arm works there."""
    if not _arm_idle(eye, arm):
        return None
    stale = [
        name
        for name in scene.REACH[arm]
        if eye.updates - eye.looked[name] > STALE_AFTER and name != scene.HOME_TABLE[arm]
    ]
    for name in sorted(stale, key=lambda t: (eye.looked[t], t)):
        in_use = False
        for other in (a for a in ARMS if a != arm):
            job, elsewhere = eye.jobs[other], busy.get(other)
            cmds = [c for c in (commands.get(other), job.command if job else None) if c]
            in_use |= any(name in _command_tables(eye, c) for c in cmds)
            in_use |= elsewhere is not None and _peek_table(eye, elsewhere) == name
        if not in_use:
            x, y = scene.TABLES[name].centre
            z = scene.level_z(1)
            return Job(("look", arm, name), ("look", x, y), "act", at=(x, y, z))
    return None


def _crowd(eye: MindsEye, arm: str) -> int:
    """How many believed blocks stand on ``arm``'s own table."""
    home = scene.TABLES[scene.HOME_TABLE[arm]]
    return sum(1 for x, y, _ in eye.positions().values() if home.contains(x, y))


def _peek_table(eye: MindsEye, job: Job) -> str | None:
    table = scene.table_at(job.at[0], job.at[1])
    return table.name if table else None


def _command_tables(eye: MindsEye, cmd: Command) -> set[str | None]:
    """The tables a TR command works on (as far as the mind's eye knows)."""
    target = cmd[2]
    return {target if target in scene.TABLES else table_under(eye, target)}


def _peek_putdown(eye: MindsEye, arm: str, job: Job) -> Goal:
    """Where a peek puts its block, the hand clear of the stack (whose blocks below are
    not believed in yet) and of every block believed: a free spot on the arm's own
    table, else on the stack's table, else on top of a block believed in on one of
    them (a crowded table: putting it back would start the same peek again, for
    ever), else as near clear as may be, else back where it was. (The arm's own
    table first: a stack on the shared table, which both arms need, would crowd it;
    no other table, where the other arm may be at work.)"""
    label = job.command[2]
    r = eye.reports[arm]
    current = r.yaw if r is not None else 0.0
    column = (job.at[0], job.at[1], job.at[2] + scene.BLOCK_SIZE / 2)
    obstacles = [*_obstacles(eye, (label,)), column]
    tables = [t for t in dict.fromkeys((scene.HOME_TABLE[arm], _peek_table(eye, job))) if t]

    def spot(strict: bool) -> Goal | None:
        for table in tables:
            found = free_spot(
                eye, table, skip=(label,), avoid=(column,), yaw=current, strict=strict
            )
            if found is not None:
                return ("putdown", found[0], found[1], scene.level_z(1), found[2])
        return None

    clear = spot(strict=True)
    if clear is not None:
        return clear
    top = _clear_top(eye, label, tables, obstacles, current)
    if top is None:
        near_clear = spot(strict=False)
        if near_clear is not None:
            return near_clear
        top = job.at
    x, y, z = top
    at = (x, y, z - GRASP_OFFSET)
    yaw = grasp.choose_hand_yaw(current, at, obstacles, current)
    return ("putdown", x, y, z, yaw)


def _clear_top(
    eye: MindsEye,
    label: str,
    tables: list[str],
    obstacles: list[grasp.Obstacle],
    yaw: float,
) -> tuple[float, float, float] | None:
    """The lowest top face, on ``tables``, of a block believed in and clear (nothing on
    it), where a hand yaw square to it clears every other block: where to stack
    ``label`` for the time being."""
    layout = eye.layout()
    under = set(layout.values())
    best, best_key = None, None
    for below in sorted(layout):
        if below == label or below in under:
            continue
        (bx, by, bz), _ = eye.pose(below)
        table = scene.table_at(bx, by)
        if table is None or table.name not in tables:
            continue
        z = bz + scene.BLOCK_SIZE
        at = (bx, by, z - GRASP_OFFSET)
        others = [o for o in obstacles if math.hypot(o[0] - bx, o[1] - by) > 1e-3]
        clear = max(grasp.clearance(c, at, others) for c in grasp.candidates(yaw))
        if clear < 0.0:
            continue
        key = (round(z, 3), -clear, below)
        if best_key is None or key < best_key:
            best, best_key = (bx, by, z), key
    return best


def _nearest(eye: MindsEye, at: tuple[float, float, float]) -> str | None:
    best, best_d = None, 0.04
    for label, pos in eye.positions().items():
        d = math.dist(pos, (at[0], at[1], at[2] + GRASP_OFFSET))
        if d < best_d:
            best, best_d = label, d
    return best


def lost_blocks(
    eye: MindsEye, wanted: Iterable[str], told: Iterable[tuple] | None = None
) -> str | None:
    """What the mind's eye knows of the ``wanted`` blocks (a goal's) that the TR node is
    not ``told`` of (by default ``eye.facts()``), for a stall's report: on the floor,
    where no arm reaches; standing on something not yet identified; on a table of no
    arm of the program's world (a one-arm world's); in no camera's view since the start
    (or lost). None if the TR node is told of them all."""
    facts = eye.facts() if told is None else told
    named = {str(fact[1]) for fact in facts if fact[0] == "on"}
    named |= {str(fact[2]) for fact in facts if fact[0] == "holding"}
    missing = [label for label in sorted(set(wanted)) if label not in named]
    kinds = {
        "on the floor, where no arm reaches": [b for b in missing if b in eye.fallen],
        "on something not yet identified": [b for b in missing if b in eye.anchored],
        "in no camera's view": [b for b in missing if b not in eye.blocks],
    }
    known = {b for labels in kinds.values() for b in labels}
    kinds["on a table the program does not know"] = [b for b in missing if b not in known]
    parts = [f"{', '.join(labels)} {kind}" for kind, labels in kinds.items() if labels]
    return "the mind's eye has " + "; ".join(parts) if parts else None


def tr_facts(eye: MindsEye) -> frozenset:
    """phi_{spatial,tr}: the mind's eye as BLOCKS.md's percepts."""
    return frozenset(eye.facts())


def arm_goals(arm: str) -> Callable[[frozenset[tuple]], frozenset[Goal]]:
    """psi_{spatial,arm controller}: the goal the spatial node sends this arm."""

    def goals(actions: frozenset[tuple]) -> frozenset[Goal]:
        return frozenset(a[2] for a in actions if a[0] == "goal" and a[1] == arm)

    goals.__name__ = f"arm_goals_{arm}"
    return goals
