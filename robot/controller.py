"""The arm controller nodes: each sees through its wrist camera and moves its arm.

Per the paper's section 4, a controller's observation update turns the world's
``Frame`` (image, joint states, forces) into its belief (``belief.py``): OpenCV
finds and identifies the blocks in view and their persistence goes up or down;
the gripper state and the push force come from the finger and wrist sensors.
It never reads the simulator's ground truth: only what a ``Frame`` carries and
its own kinematic model (``kinematics.ArmModel``).

Its task parameters are quantitative goals from the node above:

- ``("home",)``: go to the home pose over its own table (and look).
- ``("travel", z)``, beside any goal: the grasp point's height for moving
  sideways (``TRAVEL_Z`` if none is given). The node above knows the scene
  and sets it over the highest stack it believes in, so that the hand never
  sweeps through a stack; home and look poses are at that height too.
- ``("look", x, y)`` or ``("look", x, y, z)``: go to travel height (or ``z``,
  if higher) over (x, y), the hand square to the robot, and hold still there
  (a survey, so that the node above learns a table no arm's home overlooks).
- ``("pickup", x, y, z)`` or ``("pickup", x, y, z, hand_yaw)``: pick up the
  block whose centre is about there, by visual servoing: centre it under the
  camera, turn the hand to its yaw (any yaw: the paper's grasp failed on
  blocks not square to the robot, ours turns), descend, close, lift. With a
  yaw, the hand takes the grasp square to the block as seen that is nearest
  it (the node above, which remembers the neighbours the camera may miss,
  chose it clear of them); without, it chooses from the blocks in view.
- ``("putdown", x, y, z)`` or ``("putdown", x, y, z, hand_yaw)``: bring the
  held block's centre above (x, y, z), lower slowly until the wrist's effort
  shows contact, let go, back off. Without a yaw the hand turns (by a quarter
  turn, if need be) to clear the blocks it sees (``grasp.choose_hand_yaw``);
  a node that remembers more of the scene than the camera shows past the held
  block should pass the yaw.

Each policy is reactive, like a TR procedure: every update it looks at the
belief and picks the first rule that applies, so a slip or a nudge is simply
met by the rule that now applies. Its actions are a ``Move`` (the next pose,
rate-limited, with the IK solution), a ``Grip`` and a ``Mark`` (the goal's
progress, which the action update writes into the belief, where a node above
reads ``status``: idle, busy, done or failed) and a ``Look`` (whether the next
frame should carry a camera image). ``motor_commands`` turns ``Move``, ``Grip``
and ``Look`` into the world's commands.

Rendering is the run's main cost, so a controller asks for an image only where
its policy or the node above uses one (``needs_image``): not while it moves
with a block in its hand, from lifting it to letting it go. Then it is blind: its
sightings fade as if nothing were in view (``update_persistence``), and its
report says it is not looking, so that the node above does not take what it
is not told of as gone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np

from robot import grasp, panda, scene, vision
from robot.belief import (
    BUSY,
    DONE,
    FAILED,
    IDLE,
    ControllerBelief,
    Sighting,
    update_persistence,
)
from robot.camera import CameraPose, CameraSpec
from robot.kinematics import ArmModel
from robot.vision import Detection
from robot.world import (
    CONTROL_DT,
    RENDER_TOLERANCE,
    SAME_POSE,
    CameraCommand,
    Command,
    Frame,
    GripperCommand,
    JointCommand,
)
from trlang.runtime.hierarchy import HierarchyError, Node, Policy

TRAVEL_Z = scene.TABLE_TOP + 0.30
"""Grasp-point height for moving between places (clears a 5-high tower with a block in hand)."""
SPEED = 0.40
DESCEND = 0.25
LIFT = 0.30
APPROACH = 0.08
"""Speed over the last few centimetres of a grasp."""
CONTACT_SPEED = 0.02
"""Speed while feeling for contact in a put-down."""
YAW_RATE = 2.0
GRASP_OFFSET = 0.005
"""The grasp point goes this far below a block's centre: the fingertips just past the middle."""
SERVO_TOLERANCE = 0.002
YAW_TOLERANCE = math.radians(2.0)
SEE_RADIUS = 0.04
"""A sighting this near a pick-up goal (in x, y) is taken to be the goal's block."""
CONTACT_FORCE = 2.5
"""Push (N) at which a put-down block is taken to rest on what is below it."""
FEEL_FROM = 0.015
FEEL_DEPTH = 0.02
RETREAT = 0.08
SETTLED_RAD = 0.004
HOLD_WIDTH = (0.04, 0.06)
"""Finger opening (both fingers) that means a block is between them."""
GRASP_WAIT = 8
LOOK_WAIT = 10
MAX_ATTEMPTS = 2
GRAVITY = 9.81
CHOOSE_ABOVE = 0.08
"""Above this height over its goal the hand picks which way to turn; below, it keeps it."""
FULL_SIZE_FROM = 0.40
"""A camera at least this far (m) above the table tops takes its image at full size; a
nearer one at the fraction of it (in quarters, half at least) in which a block covers as
many pixels as at full size from here, the travel height (``image_spec``). Vision finds
blocks in them as exactly (tests/test_vision.py: half size from 0.18-0.20 m within
0.5 mm and 1.5 degrees, three quarters from 0.25-0.30 m within 0.6 mm and 1.7 degrees;
full size from 0.42 m within 0.5 mm and 3.0 degrees), and a render costs by its pixels."""

Goal = tuple[object, ...]


@dataclass(frozen=True)
class Move:
    """Command the grasp point to ``position`` with the hand down at ``yaw``; ``joints`` solve it."""

    position: tuple[float, float, float]
    yaw: float
    joints: tuple[float, ...]


@dataclass(frozen=True)
class Grip:
    closed: bool


@dataclass(frozen=True)
class Mark:
    """The progress of ``goal``, kept in the belief by the action update."""

    goal: Goal | None
    status: str
    released: bool = False
    attempts: int = 0
    patience: int = 0


@dataclass(frozen=True)
class Look:
    """Ask for a wrist-camera image in the next frame (taken with ``spec``), or for none:
    blind (``hold`` false: what was seen fades) or a frame skipped (``hold``: it stands)."""

    spec: CameraSpec | None
    hold: bool = False


Action = Move | Grip | Mark | Look


class ControllerNode(Node[ControllerBelief, Action, Goal, Frame]):
    """The controller of arm ``arm`` (``left`` or ``right``); ``close()`` frees its IK model."""

    def __init__(
        self,
        arm: str,
        name: str | None = None,
        *,
        spec: CameraSpec | None = None,
        dt: float = CONTROL_DT,
    ) -> None:
        super().__init__(name or f"{arm}_controller")
        self.arm = arm
        self.spec = spec or CameraSpec()
        self.dt = dt
        self.model = ArmModel(scene.ARM_BASES[arm])
        self.home = scene.TABLES[scene.HOME_TABLE[arm]].centre
        self.detection_listeners: list[Callable[[Frame, CameraPose, list[Detection]], None]] = []
        """Called with each frame, the camera pose it was seen from and what vision found
        in it (a recorder shows them without running vision again); they change nothing."""
        self._last_seen: tuple[np.ndarray, tuple[float, ...], list[Detection]] | None = None
        """The last image detected in, its camera pose and what was found: an image given
        again unchanged (``World.render``) from the same pose needs no second detection."""

    def close(self) -> None:
        self.model.close()

    # -- Definition 1 ---------------------------------------------------------------

    def initial_belief(self) -> ControllerBelief:
        pos = self.model.grasp_point(panda.READY)
        return ControllerBelief(arm=(float(pos[0]), float(pos[1]), float(pos[2])), yaw=0.0)

    def initial_policy(self) -> Policy[ControllerBelief, Action]:
        return partial(self._looking, _idle_goal, None, TRAVEL_Z)

    def select_policy(self, task_parameters: frozenset[Goal]) -> Policy[ControllerBelief, Action]:
        heights = [float(str(g[1])) for g in task_parameters if len(g) == 2 and g[0] == "travel"]
        goals = [g for g in task_parameters if not (len(g) == 2 and g[0] == "travel")]
        if not goals:
            return self.initial_policy()
        if len(goals) > 1:
            raise HierarchyError(f"{self.name} got {len(goals)} goals at once: {sorted(goals)}")
        travel = max(heights, default=TRAVEL_Z)
        (goal,) = goals
        kind = goal[0] if goal else None
        policy = {
            "home": self._home,
            "look": self._look,
            "pickup": self._pickup,
            "putdown": self._putdown,
        }.get(kind)
        if policy is None:
            raise HierarchyError(f"{self.name}: unknown goal {goal!r}")
        return partial(self._looking, policy, tuple(goal), travel)

    def _looking(
        self,
        policy: Callable[[Goal, float, ControllerBelief], frozenset[Action]],
        goal: Goal | None,
        travel: float,
        b: ControllerBelief,
    ) -> frozenset[Action]:
        """The policy's actions and a ``Look``: an image next frame if ``needs_image``,
        its size by how near the camera will then be to the tables (``image_spec``)."""
        actions = policy(goal, travel, b)
        if not needs_image(goal, b, actions):
            return actions | {Look(None)}
        move = next((a for a in actions if isinstance(a, Move)), None)
        camera = self.model.camera(move.joints if move else b.joints)
        spec = image_spec(self.spec, camera.eye[2] - scene.TABLE_TOP)
        if spec == self.spec and not b.skipped and _travels(goal, b, move):
            return actions | {Look(None, hold=True)}
        return actions | {Look(spec)}

    def observation_update(
        self, observations: frozenset[Frame], belief: ControllerBelief
    ) -> ControllerBelief:
        frames = [o for o in observations if isinstance(o, Frame) and o.arm == self.arm]
        if not frames:
            return belief
        f = max(frames, key=lambda fr: fr.time)
        if f.image is None and belief.skipped:
            blocks, looking, depth = belief.blocks, belief.looking, belief.depth
        else:
            blocks = update_persistence(belief.blocks, self._detect(f))
            looking, depth = f.image is not None, f.depth
        width = f.fingers[0] + f.fingers[1]
        holding = belief.closed and HOLD_WIDTH[0] <= width <= HOLD_WIDTH[1]
        load = (panda.HAND_MASS + (scene.BLOCK_MASS if holding else 0.0)) * GRAVITY
        settled = (
            max(abs(a - b) for a, b in zip(f.joints, belief.joints, strict=True)) < SETTLED_RAD
        )
        return belief.with_(
            blocks=blocks,
            gripper=holding,
            effort=load - f.wrist_force[2],
            settled=settled,
            looking=looking,
            depth=depth,
        )

    @property
    def last_seen(self) -> tuple[np.ndarray, list[Detection]] | None:
        """The last image detected in and what was found in it (for pictures of a run)."""
        return None if self._last_seen is None else (self._last_seen[0], self._last_seen[2])

    def _detect(self, f: Frame) -> list[Detection]:
        """The blocks in the frame's image (none without one)."""
        if f.image is None:
            return []
        pose = self.model.camera(f.joints)
        key = (*pose.eye, *pose.forward, *pose.up)
        last = self._last_seen
        if (
            last is not None
            and last[0] is f.image
            and all(abs(a - b) <= 4 * RENDER_TOLERANCE for a, b in zip(last[1], key, strict=True))
        ):  # (the world's image again: the camera's axes turn up to twice its quaternion)
            found = last[2]
        else:
            found = vision.detect(f.image, f.spec or self.spec, pose)
            self._last_seen = (f.image, key, found)
        for listener in self.detection_listeners:
            listener(f, pose, found)
        return found

    def action_update(
        self, actions: frozenset[Action], belief: ControllerBelief
    ) -> ControllerBelief:
        changes: dict[str, object] = {}
        for a in actions:
            if isinstance(a, Move):
                changes.update(arm=a.position, yaw=a.yaw, joints=a.joints)
            elif isinstance(a, Grip):
                changes.update(closed=a.closed)
            elif isinstance(a, Look):
                changes.update(skipped=a.hold)
            elif isinstance(a, Mark):
                changes.update(
                    goal=a.goal,
                    status=a.status,
                    released=a.released,
                    attempts=a.attempts,
                    patience=a.patience,
                )
        return belief.with_(**changes)

    # -- motion -----------------------------------------------------------------------

    def _move(
        self,
        b: ControllerBelief,
        target: tuple[float, float, float],
        yaw: float,
        speed: float,
        travel: float,
    ) -> Move:
        """One control period's step towards ``target``: straight up to ``travel``
        height before going sideways, sideways at that height, then straight down."""
        cur = np.asarray(b.arm)
        tgt = np.asarray(target, float)
        lateral = float(np.linalg.norm(tgt[:2] - cur[:2]))
        if lateral > 0.03 and cur[2] < travel - 1e-3:
            via = np.array([cur[0], cur[1], travel])
        elif lateral > 0.03:
            via = np.array([tgt[0], tgt[1], max(travel, tgt[2])])
        else:
            via = tgt
        step = via - cur
        dist = float(np.linalg.norm(step))
        limit = speed * self.dt
        nxt = via if dist <= limit else cur + step * (limit / dist)
        dyaw = grasp.wrap(yaw - b.yaw)
        ymax = YAW_RATE * self.dt
        new_yaw = b.yaw + max(-ymax, min(ymax, dyaw))
        pos = (float(nxt[0]), float(nxt[1]), float(nxt[2]))
        return Move(pos, new_yaw, self.model.ik(pos, new_yaw, b.joints))

    # -- policies ---------------------------------------------------------------------

    def _home(self, goal: Goal, travel: float, b: ControllerBelief) -> frozenset[Action]:
        home = (self.home[0], self.home[1], travel)
        if _at(b, home, 0.0) and b.settled:
            return frozenset({Mark(goal, DONE)})
        return frozenset({self._move(b, home, 0.0, SPEED, travel), Mark(goal, BUSY)})

    def _look(self, goal: Goal, travel: float, b: ControllerBelief) -> frozenset[Action]:
        if len(goal) < 3:
            raise HierarchyError(f"goal {goal!r} needs a position (x, y)")
        z = max(travel, float(goal[3])) if len(goal) > 3 else travel
        at = (float(goal[1]), float(goal[2]), z)
        if _at(b, at, 0.0) and b.settled:
            return frozenset({Mark(goal, DONE)})
        return frozenset({self._move(b, at, 0.0, SPEED, travel), Mark(goal, BUSY)})

    def _pickup(self, goal: Goal, travel: float, b: ControllerBelief) -> frozenset[Action]:
        target = _point(goal)
        if b.goal != goal:
            b = b.with_(released=False, attempts=0, patience=0, status=BUSY)
        if b.status in (DONE, FAILED):
            return frozenset({Mark(goal, b.status, attempts=b.attempts)})
        mark = partial(Mark, goal, BUSY, attempts=b.attempts)
        if b.gripper:  # got it: lift straight up
            up = (b.arm[0], b.arm[1], travel)
            if _at(b, up, b.yaw) and b.settled:
                return frozenset({Grip(True), Mark(goal, DONE, attempts=b.attempts)})
            return frozenset({self._move(b, up, b.yaw, LIFT, travel), Grip(True), mark()})
        if b.closed:  # closing, or closed on nothing
            if b.patience < GRASP_WAIT:
                return frozenset({Grip(True), mark(patience=b.patience + 1)})
            attempts = b.attempts + 1
            status = FAILED if attempts >= MAX_ATTEMPTS else BUSY
            return frozenset({Grip(False), Mark(goal, status, attempts=attempts)})
        seen = _nearest(b, target)
        if seen is None:  # look from above the goal
            look = (target[0], target[1], travel)
            if _at(b, look, b.yaw) and b.settled:
                if b.patience >= LOOK_WAIT:
                    return frozenset({Mark(goal, FAILED, attempts=b.attempts)})
                return frozenset({mark(patience=b.patience + 1)})
            return frozenset({self._move(b, look, b.yaw, SPEED, travel), Grip(False), mark()})
        grip_at = (seen.x, seen.y, seen.z - GRASP_OFFSET)
        height = b.arm[2] - grip_at[2]
        keep = height < CHOOSE_ABOVE
        if len(goal) > 4 and not keep:  # (the node above chose the side to grasp)
            preferred = float(goal[4])  # type: ignore[arg-type]
            yaw = min(grasp.candidates(seen.yaw), key=lambda c: abs(grasp.wrap(c - preferred)))
        else:
            yaw = _hand_yaw(b, grip_at, seen.yaw, keep=keep, skip=seen.label)
        off = math.hypot(seen.x - b.arm[0], seen.y - b.arm[1])
        twist = abs(grasp.wrap(yaw - b.yaw))
        if off < SERVO_TOLERANCE and twist < YAW_TOLERANCE and abs(height) < 1e-3 and b.settled:
            return frozenset({Grip(True), mark()})
        if off > 0.01:  # centre it first, then descend
            aim = (seen.x, seen.y, b.arm[2])
        else:
            aim = grip_at
        speed = DESCEND if height > 0.03 else APPROACH
        return frozenset({self._move(b, aim, yaw, speed, travel), Grip(False), mark()})

    def _putdown(self, goal: Goal, travel: float, b: ControllerBelief) -> frozenset[Action]:
        target = _point(goal)
        yaw = float(goal[4]) if len(goal) > 4 else None
        if b.goal != goal:
            b = b.with_(released=False, attempts=0, patience=0, status=BUSY)
        if b.status in (DONE, FAILED):
            return frozenset({Mark(goal, b.status, released=b.released)})
        if b.released:  # let go: back off upwards
            up = (b.arm[0], b.arm[1], target[2] + RETREAT)
            if _at(b, up, b.yaw) and b.settled and not b.gripper:
                return frozenset({Grip(False), Mark(goal, DONE, released=True)})
            return frozenset(
                {
                    self._move(b, up, b.yaw, DESCEND, travel),
                    Grip(False),
                    Mark(goal, BUSY, released=True),
                }
            )
        if not b.gripper:
            return frozenset({Mark(goal, FAILED)})
        # The held block's centre is GRASP_OFFSET above the grasp point.
        z_rest = target[2] - GRASP_OFFSET
        if b.effort > CONTACT_FORCE and b.arm[2] < z_rest + FEEL_FROM + 1e-3:
            return frozenset({Grip(False), Mark(goal, BUSY, released=True)})
        hover = (target[0], target[1], z_rest + FEEL_FROM)
        if yaw is not None:
            hand_yaw = yaw
        else:
            keep = b.arm[2] - hover[2] < CHOOSE_ABOVE
            hand_yaw = _hand_yaw(b, hover, b.yaw, keep=keep, skip=_held(b))
        if not _at(b, hover, hand_yaw, 1e-3) and b.arm[2] > hover[2] + 1e-4:
            move = self._move(b, hover, hand_yaw, SPEED, travel)
            return frozenset({move, Grip(True), Mark(goal, BUSY)})
        bottom = (target[0], target[1], z_rest - FEEL_DEPTH)
        if b.arm[2] <= bottom[2] + 1e-4 and b.settled:  # felt nothing: no support there
            return frozenset({Grip(True), Mark(goal, FAILED)})
        return frozenset(
            {self._move(b, bottom, hand_yaw, CONTACT_SPEED, travel), Grip(True), Mark(goal, BUSY)}
        )


def _idle_goal(goal: Goal | None, travel: float, b: ControllerBelief) -> frozenset[Action]:
    return frozenset({Mark(None, IDLE)})


def needs_image(goal: Goal | None, b: ControllerBelief, actions: frozenset[Action]) -> bool:
    """Whether the frame after ``actions`` should carry a camera image.

    Yes when the arm holds still (a look pose: home, a survey, over a block, the
    gripper closing), when its hand is empty (servoing onto a block, watching a
    put-down as it backs off, passing over the tables, whose blocks the node above
    learns of from what it sees), and all through a put-down whose hand yaw is
    chosen from what is in view. Moving with a block in the hand (lifting it,
    taking it to its spot, lowering it) the camera is off: the policy does not look
    then, and the node above does not use what is seen of a held block.
    """
    move = next((a for a in actions if isinstance(a, Move)), None)
    if not _moves(move, b):
        return True
    if goal and goal[0] == "putdown" and len(goal) == 4:
        return True
    return not b.gripper and not (b.closed and goal is not None and goal[0] == "pickup")


def image_spec(spec: CameraSpec, height: float) -> CameraSpec:
    """``spec`` for a camera ``height`` (m) above the table tops: scaled in quarters, half
    at least, so that a block covers as many pixels as at full size from ``FULL_SIZE_FROM``."""
    quarters = min(4, max(2, math.ceil(4 * height / FULL_SIZE_FROM - 1e-9)))
    if quarters == 4:
        return spec
    return replace(spec, width=spec.width * quarters // 4, height=spec.height * quarters // 4)


def _moves(move: Move | None, b: ControllerBelief) -> bool:
    """Whether ``move`` takes the hand anywhere from its last command."""
    return move is not None and (
        math.dist(move.position, b.arm) > SAME_POSE or abs(grasp.wrap(move.yaw - b.yaw)) > SAME_POSE
    )


def _travels(goal: Goal | None, b: ControllerBelief, move: Move | None) -> bool:
    """Whether the arm moves with its hand empty and open on a goal other than a
    put-down: then a high camera (one that takes full-size images, ``_looking`` asks
    only then) takes every other frame (10 per second), which still overlap by more
    than nine tenths at the arm's speed, and what it saw stands between them. Still,
    near the tables (servoing), closing or watching a put-down it takes every frame."""
    if b.gripper or b.closed or (goal is not None and goal[0] == "putdown"):
        return False
    return _moves(move, b)


def _point(goal: Goal) -> tuple[float, float, float]:
    if len(goal) < 4:
        raise HierarchyError(f"goal {goal!r} needs a position (x, y, z)")
    return float(goal[1]), float(goal[2]), float(goal[3])


def _at(
    b: ControllerBelief, point: tuple[float, float, float], yaw: float, tol: float = 1e-4
) -> bool:
    """Whether the last command is ``point`` (within ``tol``) at ``yaw``."""
    d = math.dist(b.arm, point)
    return d <= tol and abs(grasp.wrap(yaw - b.yaw)) < 1e-3


def _nearest(b: ControllerBelief, target: tuple[float, float, float]) -> Sighting | None:
    best, best_d = None, SEE_RADIUS
    for s in b.blocks:
        d = math.hypot(s.x - target[0], s.y - target[1])
        if d < best_d and abs(s.z - target[2]) < 0.03:
            best, best_d = s, d
    return best


def _hand_yaw(
    b: ControllerBelief,
    at: tuple[float, float, float],
    block_yaw: float,
    *,
    keep: bool,
    skip: str | None,
) -> float:
    """The hand's yaw for a block turned ``block_yaw`` with the grasp point at ``at``:
    clear of the other blocks in view (``grasp.choose_hand_yaw``) while high above
    the goal; low over it (``keep``), where the neighbours may be out of view, the
    candidate nearest the present yaw."""
    if keep:
        return min(grasp.candidates(block_yaw), key=lambda c: abs(grasp.wrap(c - b.yaw)))
    obstacles = [(s.x, s.y, s.z + scene.BLOCK_SIZE / 2) for s in b.blocks if s.label != skip]
    return grasp.choose_hand_yaw(block_yaw, at, obstacles, current=b.yaw)


def _held(b: ControllerBelief) -> str | None:
    """The label of the block in the hand, which the camera sees right below it."""
    if not b.gripper:
        return None
    for s in b.blocks:
        if math.hypot(s.x - b.arm[0], s.y - b.arm[1]) < 0.02 and abs(s.z - b.arm[2]) < 0.03:
            return s.label
    return None


def motor_commands(arm: str) -> Callable[[frozenset[Action]], frozenset[Command]]:
    """psi_{arm,0}: a controller's actions as the world's motor commands."""

    def commands(actions: frozenset[Action]) -> frozenset[Command]:
        out: set[Command] = set()
        for a in actions:
            if isinstance(a, Move):
                out.add(JointCommand(arm, a.joints))
            elif isinstance(a, Grip):
                out.add(GripperCommand(arm, a.closed))
            elif isinstance(a, Look):
                out.add(CameraCommand(arm, a.spec))
        return frozenset(out)

    commands.__name__ = f"motor_commands_{arm}"
    return commands


@dataclass(frozen=True)
class ArmReport:
    """What a controller tells the node above: the paper's message to the spatial node
    (blocks at full persistence only, arm position, gripper, effort) and its goal's status."""

    arm: str
    blocks: tuple[Sighting, ...]
    position: tuple[float, float, float]
    yaw: float
    gripper: bool
    effort: float
    goal: Goal | None
    status: str
    joints: tuple[float, ...] = ()
    """The last commanded joint angles: with ``settled``, where the camera looks."""
    settled: bool = False
    looking: bool = True
    """The blocks reported come from a camera looking now (not from before a blind move)."""
    depth: np.ndarray | None = field(default=None, compare=False, repr=False)
    """The camera's depth image: what is nearer than a block that is not seen."""


def report_sensing(arm: str) -> Callable[[ControllerBelief], frozenset[ArmReport]]:
    """phi_{arm controller, above}: the controller's belief as an ``ArmReport``."""

    def sense(b: ControllerBelief) -> frozenset[ArmReport]:
        report = ArmReport(
            arm,
            b.reported(),
            b.arm,
            b.yaw,
            b.gripper,
            b.effort,
            b.goal,
            b.status,
            b.joints,
            b.settled,
            b.looking,
            b.depth,
        )
        return frozenset({report})

    sense.__name__ = f"report_sensing_{arm}"
    return sense
