"""The arm's own kinematic model: inverse kinematics and forward kinematics.

The paper's controllers "rely on Baxter's inverse kinematic function"; ours is
PyBullet's IK on a Panda standing alone in a private physics client, built from
the same URDF and base pose as the real arm. It holds no blocks and never
steps, so nothing it computes can leak the world's ground truth: it knows the
arm and nothing else. Forward kinematics of measured joint angles gives the
wrist camera's pose, as a real robot's does from its encoders.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pybullet

from robot import panda
from robot.camera import CameraPose
from robot.sim import Sim

Joints = tuple[float, ...]


def down_orientation(yaw: float) -> tuple[float, float, float, float]:
    """The hand pointing straight down, turned ``yaw`` about the vertical (quaternion)."""
    return pybullet.getQuaternionFromEuler((math.pi, 0.0, yaw))


class ArmModel:
    """IK and FK for one arm at ``base``; ``close()`` frees its physics client."""

    def __init__(self, base: tuple[float, float, float]) -> None:
        self.sim = Sim()
        self.base = base
        self.body = panda.load(self.sim, base)
        n = self.sim.getNumJoints(self.body)
        self._movable = [j for j in range(n) if self.sim.getJointInfo(self.body, j)[2] != 4]
        lower, upper, rest = [], [], []
        for j in self._movable:
            info = self.sim.getJointInfo(self.body, j)
            lower.append(info[8])
            upper.append(info[9])
            k = panda.ARM_JOINTS.index(j) if j in panda.ARM_JOINTS else -1
            rest.append(panda.READY[k] if k >= 0 else panda.FINGER_OPEN)
        self._lower, self._upper, self._rest = lower, upper, rest
        self._ranges = [u - lo for lo, u in zip(lower, upper, strict=True)]

    def close(self) -> None:
        self.sim.close()

    def _set(self, joints: Sequence[float]) -> None:
        if len(joints) != len(panda.ARM_JOINTS):
            raise ValueError(f"{len(joints)} joint angles for {len(panda.ARM_JOINTS)} joints")
        self.sim.resetJointStatesMultiDof(
            self.body, list(panda.ARM_JOINTS), [[q] for q in joints], [[0.0]] * len(joints)
        )

    def ik(
        self,
        position: Sequence[float],
        yaw: float,
        seed: Sequence[float] = panda.READY,
        *,
        iterations: int = 3,
    ) -> Joints:
        """Joint angles that put the grasp point at ``position`` with the hand down at ``yaw``.

        Seeded at ``seed`` (the last command) so that successive targets give
        nearby solutions, and refined a few rounds from its own answer.
        """
        self._set(seed)
        orn = down_orientation(yaw)
        q: list[float] = list(seed)
        for round_ in range(iterations):
            # The first round pulls towards the rest pose (null space); later rounds
            # only polish the answer, which the null-space pull would spoil.
            extra = (
                dict(
                    lowerLimits=self._lower,
                    upperLimits=self._upper,
                    jointRanges=self._ranges,
                    restPoses=self._rest,
                )
                if round_ == 0
                else {}
            )
            sol = self.sim.calculateInverseKinematics(
                self.body,
                panda.EE_LINK,
                list(position),
                orn,
                maxNumIterations=100,
                residualThreshold=1e-5,
                **extra,
            )
            q = [
                min(max(a, lo), hi)
                for a, lo, hi in zip(sol[:7], panda.LOWER, panda.UPPER, strict=True)
            ]
            self._set(q)
            if np.linalg.norm(self.grasp_point(q) - np.asarray(position)) < 2e-4:
                break
        return tuple(q)

    def grasp_point(self, joints: Sequence[float]) -> np.ndarray:
        """Where the grasp point is for these joint angles."""
        self._set(joints)
        state = self.sim.getLinkState(self.body, panda.EE_LINK, computeForwardKinematics=1)
        return np.asarray(state[4])

    def hand(self, joints: Sequence[float]) -> tuple[np.ndarray, tuple[float, ...]]:
        """The hand link's position and orientation quaternion for these joint angles."""
        self._set(joints)
        state = self.sim.getLinkState(self.body, panda.HAND_LINK, computeForwardKinematics=1)
        return np.asarray(state[4]), tuple(state[5])

    def camera(self, joints: Sequence[float]) -> CameraPose:
        """The wrist camera's pose for these joint angles."""
        pos, quat = self.hand(joints)
        return CameraPose.from_link(pos, quat)
