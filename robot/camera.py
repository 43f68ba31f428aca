"""The wrist camera: its calibration, where it sits on the hand, and rendering.

``CameraSpec`` is the camera's calibration, known alike to the world (which
renders with it) and to the controller (which reasons back from pixels to
metres); both derive the pinhole intrinsics from the same PyBullet projection.
The camera's pose is the hand link's pose: it sits in the palm between the
fingers, looking along the hand's +z, image-up along the hand's +x. Renders are
TinyRenderer, no shadows, light from straight above, so that every top face
has one shade whatever its place in the image.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from robot.sim import Sim


@dataclass(frozen=True)
class CameraSpec:
    """Image size, vertical field of view (degrees) and clipping planes."""

    width: int = 320
    height: int = 240
    fov: float = 60.0
    near: float = 0.01
    far: float = 2.0

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels: fx = fy)."""
        return (self.height / 2.0) / math.tan(math.radians(self.fov) / 2.0)

    @property
    def principal(self) -> tuple[float, float]:
        """The optical centre in pixel-index coordinates (pixel (i, j) centred at (i, j)).

        Measured against TinyRenderer: its rows come out one pixel above the
        ideal pinhole's, its columns where expected.
        """
        return self.width / 2.0, self.height / 2.0 - 1.0

    def projection(self, sim: Sim) -> list[float]:
        return sim.computeProjectionMatrixFOV(self.fov, self.aspect, self.near, self.far)


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is and where it looks, in the world frame."""

    eye: np.ndarray
    forward: np.ndarray
    up: np.ndarray

    @functools.cached_property
    def right(self) -> np.ndarray:
        f, u = self.forward, self.up
        return np.array(
            [f[1] * u[2] - f[2] * u[1], f[2] * u[0] - f[0] * u[2], f[0] * u[1] - f[1] * u[0]]
        )

    @staticmethod
    def from_link(pos: Sequence[float], quat: Sequence[float]) -> CameraPose:
        """The camera of a hand link at ``pos`` turned by quaternion ``quat`` (x, y, z, w)."""
        rot = quat_matrix(quat)
        return CameraPose(np.asarray(pos, float), rot[:, 2].copy(), rot[:, 0].copy())

    def view_matrix(self, sim: Sim) -> list[float]:
        target = self.eye + self.forward
        return sim.computeViewMatrix(self.eye.tolist(), target.tolist(), self.up.tolist())

    def ray(self, spec: CameraSpec, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """World directions (N, 3) of the rays through pixel coordinates ``u``, ``v``
        (column and row, continuous, pixel (i, j) centred at (i, j))."""
        cx, cy = spec.principal
        x = (np.asarray(u, float) - cx) / spec.focal
        y = (cy - np.asarray(v, float)) / spec.focal
        return (
            self.forward[None, :] + x[:, None] * self.right[None, :] + y[:, None] * self.up[None, :]
        )

    def project(self, spec: CameraSpec, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) of world points (N, 3) in front of the camera."""
        d = np.asarray(points, float) - self.eye[None, :]
        z = d @ self.forward
        cx, cy = spec.principal
        u = cx + spec.focal * (d @ self.right) / z
        v = cy - spec.focal * (d @ self.up) / z
        return np.stack([u, v], axis=1)


def quat_matrix(quat: Sequence[float]) -> np.ndarray:
    """The 3x3 rotation matrix of a quaternion (x, y, z, w)."""
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def render(
    sim: Sim,
    spec: CameraSpec,
    pose: CameraPose,
    hidden: Iterable[int] = (),
    depth_out: list[np.ndarray] | None = None,
    light: tuple[tuple[float, float, float], float, float, bool] | None = None,
) -> np.ndarray:
    """A BGR uint8 image of ``sim`` seen by the camera, the ``hidden`` bodies left out.

    Hiding the arms (alpha 0 on every link for the render) is what makes the
    wrist cameras fast: TinyRenderer skips invisible shapes, and the Panda
    meshes are most of the scene's triangles. With ``depth_out``, the depth of
    each pixel along the camera's axis (metres) is appended to it: what a depth
    camera beside the colour one measures, by which a nearer surface in the way
    (a hand) tells occlusion from absence. ``light`` is (direction, ambient,
    diffuse, shadows) if not the default light from straight above.
    """
    direction, ambient, diffuse, shadows = light or ((0.0, 0.0, 1.0), 0.6, 0.4, False)
    restore = []
    for body in hidden:
        for shape in sim.getVisualShapeData(body):
            restore.append((body, shape[1], shape[7]))
            sim.changeVisualShape(body, shape[1], rgbaColor=(0, 0, 0, 0))
    try:
        _, _, rgba, depth, _ = sim.getCameraImage(
            spec.width,
            spec.height,
            viewMatrix=pose.view_matrix(sim),
            projectionMatrix=spec.projection(sim),
            renderer=sim.ER_TINY_RENDERER,
            shadow=int(shadows),
            lightDirection=direction,
            lightAmbientCoeff=ambient,
            lightDiffuseCoeff=diffuse,
            lightSpecularCoeff=0.0,
            flags=sim.ER_NO_SEGMENTATION_MASK,
        )
    finally:
        for body, link, colour in restore:
            sim.changeVisualShape(body, link, rgbaColor=colour)
    img = np.reshape(np.asarray(rgba, np.uint8), (spec.height, spec.width, 4))
    if depth_out is not None:
        buffer = np.reshape(np.asarray(depth, np.float32), (spec.height, spec.width))
        near, far = spec.near, spec.far
        depth_out.append(far * near / (far - (far - near) * buffer))
    return cv2.cvtColor(img, cv2.COLOR_RGBA2BGR)
