"""The world node N0: the "real" PyBullet world with tables, blocks, two arms, a person.

The paper takes Baxter itself as the external world node; here a PyBullet
world stands in for it. Its belief state is the ``World`` object, opaque to
every other node: they reach it only through

- the sensing function ``camera_sensing(arm)``, which gives the arm's
  controller one ``Frame`` per update: the wrist camera's image and the arm's
  joint states and forces (what a real arm's drivers publish), and
- the task parameters it receives, ``JointCommand`` and ``GripperCommand``,
  which its action update applies before advancing the physics by one
  control period (where the simulated clock moves; nothing depends on the
  wall clock, so a seed fixes a run).

Blocks are held by the fingers' friction, never glued to the hand.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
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


Command = JointCommand | GripperCommand


@dataclass(frozen=True, eq=False)
class Frame:
    """What one arm's sensors report at one instant; hashes by identity (it holds an image).

    ``wrist_force`` is the reaction force (N) at the wrist flange, in the
    world frame: the weight of the hand and what it holds, less any push from
    below.
    """

    arm: str
    time: float
    image: np.ndarray = field(repr=False)
    joints: tuple[float, ...]
    fingers: tuple[float, float]
    finger_forces: tuple[float, float]
    joint_torques: tuple[float, ...]
    wrist_force: tuple[float, float, float]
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
            body = panda.load(self.sim, scene.ARM_BASES[name])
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
        self.blocks[label] = scene.add_block(self.sim, label, pos, yaw)
        return self.blocks[label]

    def remove_block(self, label: str) -> None:
        self.sim.removeBody(self.blocks.pop(label))

    def move_block(self, label: str, pos: tuple[float, float, float], yaw: float = 0.0) -> None:
        body = self.blocks[label]
        quat = self.sim.getQuaternionFromEuler((0.0, 0.0, yaw))
        self.sim.resetBasePositionAndOrientation(body, pos, quat)
        self.sim.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0))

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

    def settle(self, seconds: float) -> None:
        """Let the physics run with the motors as they are (blocks come to rest)."""
        self.step(max(1, round(seconds / self.sim.timestep)))

    # -- sensors ------------------------------------------------------------------------

    def hand_camera(self, arm: str) -> CameraPose:
        state = self.sim.getLinkState(self.arms[arm], panda.HAND_LINK, computeForwardKinematics=1)
        return CameraPose.from_link(state[4], state[5])

    def render(self, arm: str) -> np.ndarray:
        """The wrist camera's BGR image; the arms (and the floor, never looked at) left out."""
        hidden = (*self.arms.values(), self.floor)
        return camera.render(self.sim, self.spec, self.hand_camera(arm), hidden)

    def frame(self, arm: str) -> Frame:
        body = self.arms[arm]
        states = self.sim.getJointStates(body, list(panda.ARM_JOINTS))
        fingers = self.sim.getJointStates(body, list(panda.FINGER_JOINTS))
        wrist = self.sim.getJointState(body, panda.WRIST_JOINT)[2]
        link7 = self.sim.getLinkState(body, panda.WRIST_JOINT - 1, computeForwardKinematics=1)
        rot = camera.quat_matrix(link7[5])
        force = rot @ np.asarray(wrist[:3])
        hidden = (*self.arms.values(), self.floor)
        depth: list[np.ndarray] = []
        pose = self.hand_camera(arm)
        image = camera.render(self.sim, self.spec, pose, hidden, depth, self.light)
        if self.gain != 1.0 or self.pixel_noise > 0.0:
            shaded = image.astype(np.float32) * self.gain
            if self.pixel_noise > 0.0:
                shaded += self._noise.normal(0.0, self.pixel_noise, image.shape)
            image = np.clip(shaded, 0, 255).astype(np.uint8)
        return Frame(
            arm=arm,
            time=self.time,
            image=image,
            depth=depth[0],
            joints=tuple(s[0] for s in states),
            fingers=(fingers[0][0], fingers[1][0]),
            finger_forces=(fingers[0][3], fingers[1][3]),
            joint_torques=tuple(s[3] for s in states),
            wrist_force=(float(force[0]), float(force[1]), float(force[2])),
        )

    def overview(self, width: int = 640, height: int = 480) -> np.ndarray:
        """A picture of the whole scene, arms included, from in front of the robot, above."""
        eye = np.array([1.25, 0.0, 1.25])
        target = np.array([0.35, 0.0, scene.TABLE_TOP])
        fwd = (target - eye) / np.linalg.norm(target - eye)
        up = np.array([0.0, 0.0, 1.0]) - fwd * fwd[2]
        pose = CameraPose(eye, fwd, up / np.linalg.norm(up))
        return camera.render(self.sim, CameraSpec(width, height, fov=50.0), pose)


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
