"""The Franka Panda arm as this project uses it: indices, limits, loading.

One place for the facts about the URDF that the world (which moves the arm)
and the kinematic model (which plans for it) must agree on.
"""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path

import pybullet_data

from robot.sim import Sim

URDF = "franka_panda/panda.urdf"
ARM_JOINTS: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6)
FINGER_JOINTS: tuple[int, int] = (9, 10)
HAND_LINK = 8
"""The hand; the wrist camera is fixed to it, looking along its +z (towards the fingers)."""
EE_LINK = 11
"""``panda_grasptarget``: the point between the fingertips that grasps are aimed at."""
WRIST_JOINT = 7
"""The fixed joint between link 7 and the hand flange: its reaction force is the wrist sensor."""

LOWER = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
UPPER = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)
MAX_FORCE = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
READY = (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, math.pi / 4)
"""A comfortable top-down pose: the rest pose IK is pulled towards."""

FINGER_OPEN = 0.035
"""Each finger's opening when open: 7 cm between the fingers, 1 cm clear of a block's sides."""
FINGER_FORCE = 40.0
FINGER_FRICTION = 1.2
HAND_MASS = 1.01
"""Hand and fingers (URDF), what the wrist force sensor carries when the hand is empty."""


LINK_RGBA = (0.93, 0.93, 0.91, 1.0)
JOINT_RGBA = (0.22, 0.22, 0.24, 1.0)
"""The colours of a Panda drawn with its light meshes: white links, dark hand and fingers."""


@functools.cache
def light_urdf() -> str:
    """The Panda's URDF with its collision meshes (about 3,500 triangles an arm) drawn in
    place of its visual ones (about 130,000): the same arm to the physics, and an
    overview with both arms in it renders in a fraction of the time."""
    from robot.labels import cache_dir

    data = Path(pybullet_data.getDataPath()) / "franka_panda"
    text = (data / "panda.urdf").read_text()
    text = text.replace("package://meshes/visual/", "package://meshes/collision/")
    text = text.replace("package://meshes/", f"{data.as_posix()}/meshes/")
    path = cache_dir() / "panda_light.urdf"
    if not path.exists() or path.read_text() != text:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)
    return str(path)


def load(
    sim: Sim, base: tuple[float, float, float], yaw: float = 0.0, *, light: bool = False
) -> int:
    """A fixed-base Panda at ``base`` in the READY pose, fingers open; ``light``: drawn
    with its collision meshes (``light_urdf``), for a world whose pictures show it."""
    body = sim.loadURDF(
        light_urdf() if light else URDF,
        basePosition=base,
        baseOrientation=sim.getQuaternionFromEuler((0.0, 0.0, yaw)),
        useFixedBase=True,
        flags=sim.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT,
    )
    for j, q in zip(ARM_JOINTS, READY, strict=True):
        sim.resetJointState(body, j, q)
    for j in FINGER_JOINTS:
        sim.resetJointState(body, j, FINGER_OPEN)
        sim.changeDynamics(body, j, lateralFriction=FINGER_FRICTION, spinningFriction=0.01)
    if light:
        for link in range(-1, sim.getNumJoints(body)):
            rgba = JOINT_RGBA if link >= HAND_LINK - 1 else LINK_RGBA
            sim.changeVisualShape(body, link, rgbaColor=rgba)
    # The real Panda's fingers are geared together (the URDF's mimic, which PyBullet
    # ignores): without this a held block slides off-centre whenever the hand accelerates.
    gear = sim.createConstraint(
        body,
        FINGER_JOINTS[0],
        body,
        FINGER_JOINTS[1],
        sim.JOINT_GEAR,
        (1, 0, 0),
        (0, 0, 0),
        (0, 0, 0),
    )
    sim.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50)
    return body
