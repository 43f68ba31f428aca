"""The world node N0: the "real" PyBullet world with tables, blocks, two arms, a person.

The paper takes Baxter itself as the external world node; here a PyBullet
world stands in for it. Its belief state is the ``World`` object, opaque to
every other node: they reach it only through

- the sensing function ``camera_sensing(arm)``, which gives the arm's
  controller one ``Frame`` per update: the arm's joint states and forces (what
  a real arm's drivers publish) and, if the controller asked for one, the
  wrist camera's image, and
- the task parameters it receives, ``JointCommand``, ``GripperCommand`` and
  ``CameraCommand``, which its action update applies before advancing the
  physics by one control period (where the simulated clock moves; nothing
  depends on the wall clock, so a seed fixes a run).

Rendering is most of a run's cost, so a camera renders only when its
controller asks, and a camera whose scene has not moved since its last image
(the same hand pose, every block and occluder where it was) gets that image
again rather than a new render of the same picture.

Blocks are held by the fingers' friction, never glued to the hand.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from robot import camera, panda, scene
from robot.camera import CameraPose, CameraSpec
from robot.sim import Sim
from trlang.runtime.hierarchy import Node, Policy

ARMS: tuple[str, ...] = ("left", "right")
CONTROL_DT = 0.05
"""Simulated seconds per hierarchy update: a 20 Hz control loop and camera."""


@dataclass(frozen=True)
class JointCommand:
    """Target angles for the seven arm joints (position control, the drivers' limits)."""

    arm: str
    positions: tuple[float, ...]


@dataclass(frozen=True)
class GripperCommand:
    """Close (squeeze with the gripper's force) or open the fingers."""

    arm: str
    closed: bool


@dataclass(frozen=True)
class CameraCommand:
    """Whether the arm's wrist camera takes an image for the next frame (``spec``), or not (None)."""

    arm: str
    spec: CameraSpec | None


Command = JointCommand | GripperCommand | CameraCommand


@dataclass(frozen=True, eq=False)
class Frame:
    """What one arm's sensors report at one instant; hashes by identity (it holds an image).

    ``wrist_force`` is the reaction force (N) at the wrist flange, in the
    world frame: the weight of the hand and what it holds, less any push from
    below. ``image`` is None when the controller did not ask for one; ``spec`` is the
    calibration it was taken with.
    """

    arm: str
    time: float
    image: np.ndarray | None = field(repr=False)
    joints: tuple[float, ...]
    fingers: tuple[float, float]
    finger_forces: tuple[float, float]
    joint_torques: tuple[float, ...]
    wrist_force: tuple[float, float, float]
    spec: CameraSpec | None = None
    depth: np.ndarray | None = field(default=None, repr=False)
    """Per pixel, the distance (m) along the camera's axis to the nearest surface."""


class Actor(Protocol):
    """Something that acts on the world between control periods (the person)."""

    def act(self, world: World) -> None: ...


class World:
    """The real world: build it, let an ``Actor`` loose in it, step it, render it."""

    def __init__(
        self,
        *,
        spec: CameraSpec | None = None,
        control_dt: float = CONTROL_DT,
        timestep: float = 1.0 / 240.0,
        actors: Iterable[Actor] = (),
    ) -> None:
        self.spec = spec or CameraSpec()
        self.control_dt = control_dt
        self.substeps = max(1, round(control_dt / timestep))
        self.sim = Sim(timestep)
        scene.configure_physics(self.sim)
        self.floor = scene.add_floor(self.sim)
        self.tables = scene.add_tables(self.sim)
        self.pedestals = scene.add_pedestals(self.sim)
        self.arms: dict[str, int] = {}
        for name in ARMS:
            body = panda.load(self.sim, scene.ARM_BASES[name], light=True)
            self.sim.enableJointForceTorqueSensor(body, panda.WRIST_JOINT, 1)
            self.arms[name] = body
        self.blocks: dict[str, int] = {}
        self.occluders: list[int] = []
        self.light: tuple[tuple[float, float, float], float, float, bool] | None = None
        self.gain = 1.0
        self.pixel_noise = 0.0
        self._noise = np.random.default_rng(0)
        self.actors = list(actors)
        self.time = 0.0
        self.steps = 0
        self._joint_targets = {name: panda.READY for name in ARMS}
        self._closed = {name: False for name in ARMS}
        self._camera: dict[str, CameraSpec | None] = {name: self.spec for name in ARMS}
        """Each wrist camera's order (``CameraCommand``): an image with this spec, or none."""
        self._last_image: dict[
            str, tuple[tuple[float, ...], CameraSpec, np.ndarray, np.ndarray]
        ] = {}
        self.renders = 0
        """Wrist-camera images rendered (not counting the ones given again unchanged)."""
        for name in ARMS:
            self._drive(name)

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- blocks and occluders (for scenarios, the person and tests) -------------------

    def add_block(self, label: str, pos: tuple[float, float, float], yaw: float = 0.0) -> int:
        if label in self.blocks:
            raise ValueError(f"block {label!r} is already in the world")
        body = scene.add_block(self.sim, label, pos, yaw)
        self.sim.changeDynamics(
            body,
            -1,
            activationState=self.sim.ACTIVATION_STATE_ENABLE_SLEEPING,
            sleepThreshold=SLEEP_SPEED,
        )
        self.blocks[label] = body
        self._wake_blocks()
        return body

    def remove_block(self, label: str) -> None:
        self.sim.removeBody(self.blocks.pop(label))
        self._wake_blocks()

    def move_block(self, label: str, pos: tuple[float, float, float], yaw: float = 0.0) -> None:
        body = self.blocks[label]
        quat = self.sim.getQuaternionFromEuler((0.0, 0.0, yaw))
        self.sim.resetBasePositionAndOrientation(body, pos, quat)
        self.sim.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0))
        self._wake_blocks()

    def _wake_blocks(self) -> None:
        """Wake every block after a block appears, vanishes or jumps: a sleeping block
        is woken by a body that touches it, not by the loss of what it rested on."""
        for body in self.blocks.values():
            self.sim.changeDynamics(body, -1, activationState=self.sim.ACTIVATION_STATE_WAKE_UP)

    def block_pose(self, label: str) -> tuple[tuple[float, float, float], float]:
        """Ground truth: a block's centre and yaw (for tests and the person, never a controller)."""
        pos, quat = self.sim.getBasePositionAndOrientation(self.blocks[label])
        return tuple(pos), self.sim.getEulerFromQuaternion(quat)[2]

    def set_camera_conditions(
        self,
        *,
        light: tuple[tuple[float, float, float], float, float, bool] | None = None,
        gain: float = 1.0,
        pixel_noise: float = 0.0,
        seed: int = 0,
    ) -> None:
        """How the wrist cameras see: the light (direction, ambient, diffuse, shadows;
        None for straight above), an image gain, and the sigma of Gaussian pixel noise
        (0 to 255, drawn from ``seed``)."""
        self.light = light
        self.gain = gain
        self.pixel_noise = pixel_noise
        self._noise = np.random.default_rng(seed)

    def add_occluder(
        self,
        pos: tuple[float, float, float],
        half_extents: tuple[float, float, float] = (0.09, 0.04, 0.01),
        rgba: tuple[float, float, float, float] = (0.85, 0.68, 0.58, 1.0),
    ) -> int:
        """A visual-only box (a hand passing by): it hides things from cameras, touches nothing."""
        vis = self.sim.createVisualShape(
            self.sim.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba
        )
        body = self.sim.createMultiBody(0.0, -1, vis, basePosition=pos)
        self.occluders.append(body)
        return body

    def remove_occluder(self, body: int) -> None:
        self.occluders.remove(body)
        self.sim.removeBody(body)

    # -- motors -----------------------------------------------------------------------

    def apply(self, commands: Iterable[Command]) -> None:
        """Set the arms' motor targets; they hold until the next command."""
        for cmd in commands:
            if cmd.arm not in self.arms:
                raise ValueError(f"no arm called {cmd.arm!r}")
            if isinstance(cmd, CameraCommand):
                self._camera[cmd.arm] = cmd.spec
                continue
            if isinstance(cmd, JointCommand):
                self._joint_targets[cmd.arm] = tuple(cmd.positions)
            else:
                self._closed[cmd.arm] = cmd.closed
            self._drive(cmd.arm)

    def _drive(self, arm: str) -> None:
        body = self.arms[arm]
        self.sim.setJointMotorControlArray(
            body,
            list(panda.ARM_JOINTS),
            self.sim.POSITION_CONTROL,
            targetPositions=list(self._joint_targets[arm]),
            forces=list(panda.MAX_FORCE),
            positionGains=[0.3] * 7,
        )
        target = 0.0 if self._closed[arm] else panda.FINGER_OPEN
        self.sim.setJointMotorControlArray(
            body,
            list(panda.FINGER_JOINTS),
            self.sim.POSITION_CONTROL,
            targetPositions=[target, target],
            forces=[panda.FINGER_FORCE] * 2,
            positionGains=[0.2] * 2,
        )

    # -- time ---------------------------------------------------------------------------

    def advance(self) -> None:
        """One control period: the actors act, then the physics runs ``control_dt``."""
        for actor in self.actors:
            actor.act(self)
        self.step(self.substeps)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.sim.stepSimulation()
        self.steps += n
        self.time = self.steps * self.sim.timestep

    def keep_time(self) -> None:
        """The clock of ``advance`` without its physics: for a process that runs
        another node of the hierarchy and needs the world's time (counted as
        ``step`` counts it, so the same to the bit)."""
        self.steps += self.substeps
        self.time = self.steps * self.sim.timestep

    def settle(self, seconds: float) -> None:
        """Let the physics run with the motors as they are (blocks come to rest)."""
        self.step(max(1, round(seconds / self.sim.timestep)))

    # -- sensors ------------------------------------------------------------------------

    def hand_camera(self, arm: str) -> CameraPose:
        state = self.sim.getLinkState(self.arms[arm], panda.HAND_LINK, computeForwardKinematics=1)
        return CameraPose.from_link(state[4], state[5])

    def render(self, arm: str, spec: CameraSpec | None = None) -> np.ndarray:
        """The wrist camera's BGR image (read-only); the arms (and the floor, never looked
        at) left out. The camera's last image again if nothing in its scene has moved;
        its depth image is ``last_depth(arm)``."""
        spec = spec or self.spec
        state = self.sim.getLinkState(self.arms[arm], panda.HAND_LINK, computeForwardKinematics=1)
        pose = CameraPose.from_link(state[4], state[5])
        key = self._scene_key(spec, pose, (*state[4], *state[5]))
        last = self._last_image.get(arm)
        if last is not None and last[1] == spec and _same(last[0], key):
            return last[2]
        hidden = (*self.arms.values(), self.floor)
        depth: list[np.ndarray] = []
        image = camera.render(self.sim, spec, pose, hidden, depth, self.light)
        image.flags.writeable = False
        self._last_image[arm] = (key, spec, image, depth[0])
        self.renders += 1
        return image

    def last_depth(self, arm: str) -> np.ndarray | None:
        """The depth image of the arm's last render (metres along the camera's axis)."""
        last = self._last_image.get(arm)
        return None if last is None else last[3]

    def _shaded(self, image: np.ndarray) -> np.ndarray:
        """The image under the scenario's conditions: its gain, its pixel noise (fresh
        noise each frame, from the world's seed)."""
        if self.gain == 1.0 and self.pixel_noise <= 0.0:
            return image
        shaded = image.astype(np.float32) * self.gain
        if self.pixel_noise > 0.0:
            shaded += self._noise.normal(0.0, self.pixel_noise, image.shape)
        return np.clip(shaded, 0, 255).astype(np.uint8)

    def _scene_key(
        self, spec: CameraSpec, pose: CameraPose, hand: Sequence[float]
    ) -> tuple[float, ...]:
        """What a wrist image depends on: the hand's pose, and the pose of every block and
        occluder that may be in the camera's field of view (no shadows: nothing outside
        it shows)."""
        key = list(hand)
        view = _ViewPyramid(spec, pose)
        for body in (*self.blocks.values(), *self.occluders):
            p, q = self.sim.getBasePositionAndOrientation(body)
            if view.may_reach(p, self._radius(body)):
                key += (body, *p, *q)
        return tuple(key)

    def _radius(self, body: int) -> float:
        """A sphere about the body's origin that holds all of it."""
        lo, hi = self.sim.getAABB(body)
        return 0.5 * math.dist(lo, hi) + 0.01

    def frame(self, arm: str) -> Frame:
        body = self.arms[arm]
        states = self.sim.getJointStates(body, list(panda.ARM_JOINTS))
        fingers = self.sim.getJointStates(body, list(panda.FINGER_JOINTS))
        wrist = self.sim.getJointState(body, panda.WRIST_JOINT)[2]
        link7 = self.sim.getLinkState(body, panda.WRIST_JOINT - 1, computeForwardKinematics=1)
        rot = camera.quat_matrix(link7[5])
        force = rot @ np.asarray(wrist[:3])
        spec = self._camera[arm]
        image = self._shaded(self.render(arm, spec)) if spec else None
        return Frame(
            arm=arm,
            time=self.time,
            image=image,
            depth=self.last_depth(arm) if spec else None,
            joints=tuple(s[0] for s in states),
            fingers=(fingers[0][0], fingers[1][0]),
            finger_forces=(fingers[0][3], fingers[1][3]),
            joint_torques=tuple(s[3] for s in states),
            wrist_force=(float(force[0]), float(force[1]), float(force[2])),
            spec=spec,
        )


class WorldNode(Node[World, Command, Command, Any]):
    """N0 (Definition 2's distinguished node): its task parameters are motor commands,
    its policy passes them on, its action update applies them and advances time."""

    def __init__(self, world: World, name: str = "world") -> None:
        super().__init__(name)
        self.world = world

    def initial_belief(self) -> World:
        return self.world

    def initial_policy(self) -> Policy[World, Command]:
        return _no_commands

    def select_policy(self, task_parameters: frozenset[Command]) -> Policy[World, Command]:
        commands = frozenset(task_parameters)
        return lambda world: commands

    def action_update(self, actions: frozenset[Command], belief: World) -> World:
        belief.apply(sorted(actions, key=_command_order))
        belief.advance()
        return belief


SAME_POSE = 1e-7
"""Poses (m, quaternion units) closer than this render the same pixels."""
SLEEP_SPEED = 0.01
"""A block slower than this (m/s, and rad/s) for Bullet's two seconds falls asleep until
something touches it: a third of the world's physics had been blocks at rest; a block
still in motion, or one knocked, pushed or landed on, stays awake."""

RENDER_TOLERANCE = 2e-5
"""A wrist image is rendered again only once the hand, or a body in view, has moved more
than this (m, quaternion units) since it was last rendered: 20 um, 1/70 of a pixel at
the tables, a difference vision cannot see; the arm's settling, a few microns for a
second, had been a sixth of the demo's renders."""


class _ViewPyramid:
    """A camera's view pyramid in plain floats, made once a frame: every block is tested
    against it every frame."""

    def __init__(self, spec: CameraSpec, pose: CameraPose) -> None:
        self.eye, self.forward, self.right, self.up = (
            v.tolist() for v in (pose.eye, pose.forward, pose.right, pose.up)
        )
        self.tan_v = math.tan(math.radians(spec.fov) / 2)
        self.tan_u = self.tan_v * spec.aspect
        self.slant_u, self.slant_v = math.hypot(1, self.tan_u), math.hypot(1, self.tan_v)

    def may_reach(self, point: Sequence[float], radius: float) -> bool:
        """Whether a sphere about ``point`` may reach into the pyramid."""
        e, f, r, u = self.eye, self.forward, self.right, self.up
        dx, dy, dz = point[0] - e[0], point[1] - e[1], point[2] - e[2]
        z = dx * f[0] + dy * f[1] + dz * f[2]
        if z < -radius:
            return False
        x = abs(dx * r[0] + dy * r[1] + dz * r[2])
        y = abs(dx * u[0] + dy * u[1] + dz * u[2])
        return x <= z * self.tan_u + radius * self.slant_u and (
            y <= z * self.tan_v + radius * self.slant_v
        )


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return len(a) == len(b) and all(
        abs(x - y) <= RENDER_TOLERANCE for x, y in zip(a, b, strict=True)
    )


def _no_commands(world: World) -> frozenset[Command]:
    return frozenset()


def _command_order(cmd: Command) -> tuple[str, str]:
    """A fixed order to apply commands in, so that runs repeat exactly."""
    return cmd.arm, type(cmd).__name__


def camera_sensing(arm: str) -> Callable[[World], frozenset[Frame]]:
    """phi_{0,arm}: the world's state as the arm's sensors report it."""

    def sense(world: World) -> frozenset[Frame]:
        return frozenset({world.frame(arm)})

    sense.__name__ = f"camera_sensing_{arm}"
    return sense
