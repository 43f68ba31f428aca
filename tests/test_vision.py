"""Vision on rendered frames: every block at rest in full view is found, with its own
label, within 5 mm; none gets a wrong label. At full size from 0.30-0.36 m, and at the
smaller sizes a camera near the tables takes (``controller.image_spec``) from as near
as it takes them."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from robot import camera, labels, scene, vision
from robot.camera import CameraPose, CameraSpec
from robot.sim import Sim

SPEC = CameraSpec()
HEIGHTS = (0.30, 0.36)  # camera above the table top, as at home and while approaching


def _random_scene(sim: Sim, rng: np.random.Generator) -> dict[int, tuple[str, np.ndarray, float]]:
    """Blocks on all three tables at random spots and yaws, some in stacks of 2 or 3."""
    letters = list(rng.permutation(list(labels.LABELS)))
    bodies = {}
    for table in scene.TABLES:
        for x, y in scene.scatter(rng, 4, table, min_dist=0.09):
            for level in range(1, int(rng.choice([1, 1, 2, 3])) + 1):
                label = letters.pop()
                yaw = float(rng.uniform(-math.pi, math.pi))
                pos = (x + rng.normal(0, 0.002), y + rng.normal(0, 0.002), scene.level_z(level))
                body = scene.add_block(sim, label, pos, yaw)
                bodies[body] = (label, np.asarray(pos), yaw)
    for _ in range(240):  # come to rest
        sim.stepSimulation()
    out = {}
    for body, (label, _, _) in bodies.items():
        pos, quat = sim.getBasePositionAndOrientation(body)
        out[body] = (label, np.asarray(pos), sim.getEulerFromQuaternion(quat)[2])
    return out


def _in_full_view(
    sim: Sim,
    spec: CameraSpec,
    pose: CameraPose,
    body: int,
    pos: np.ndarray,
    yaw: float,
    seg: np.ndarray,
) -> bool:
    """Whether the block's whole top face is in the image and unoccluded."""
    h = scene.BLOCK_SIZE / 2 * 0.9
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [
        pos + np.array([c * dx - s * dy, s * dx + c * dy, scene.BLOCK_SIZE / 2])
        for dx, dy in ((-h, -h), (h, -h), (h, h), (-h, h))
    ]
    px = pose.project(spec, np.array(corners))
    if np.any(px < 3) or np.any(px[:, 0] > spec.width - 4) or np.any(px[:, 1] > spec.height - 4):
        return False
    import cv2

    poly = np.zeros(seg.shape, np.uint8)
    cv2.fillConvexPoly(poly, np.round(px).astype(np.int32), 1)
    inside = poly.astype(bool)
    return bool(np.all(seg[inside] == body))


def _camera_poses(
    rng: np.random.Generator, heights: tuple[float, ...] = HEIGHTS
) -> list[CameraPose]:
    poses = []
    for table in scene.TABLES.values():
        for height in heights:
            eye = (
                np.array([*table.centre, scene.TABLE_TOP + height])
                + np.r_[rng.normal(0, 0.02, 2), 0]
            )
            yaw = rng.uniform(-0.6, 0.6)
            poses.append(
                CameraPose(
                    eye, np.array([0.0, 0.0, -1.0]), np.array([math.cos(yaw), math.sin(yaw), 0.0])
                )
            )
    return poses


SIZES = {
    # (image size, camera heights over the table tops, blocks found in full view at least)
    "full": (SPEC, HEIGHTS, 10),
    "three quarters": (CameraSpec(240, 180), (0.25, 0.30), 6),
    "half": (CameraSpec(160, 120), (0.18, 0.20), 2),
}


@pytest.mark.parametrize("size", list(SIZES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_block_in_full_view_is_found_right(seed: int, size: str) -> None:
    spec, heights, least = SIZES[size]
    rng = np.random.default_rng(seed)
    with Sim() as sim:
        scene.configure_physics(sim)
        scene.add_tables(sim)
        truth = _random_scene(sim, rng)
        by_label = {label: (body, pos, yaw) for body, (label, pos, yaw) in truth.items()}
        found = errors = 0
        detect_time = []
        for pose in _camera_poses(rng, heights):
            image = camera.render(sim, spec, pose)
            _, _, _, _, seg = sim.getCameraImage(
                spec.width,
                spec.height,
                pose.view_matrix(sim),
                spec.projection(sim),
                renderer=sim.ER_TINY_RENDERER,
                shadow=0,
            )
            seg = np.reshape(np.asarray(seg), (spec.height, spec.width))
            t0 = time.perf_counter()
            detections = vision.detect(image, spec, pose)
            detect_time.append(time.perf_counter() - t0)
            seen = {d.label: d for d in detections}
            for d in detections:
                assert d.label in by_label, f"seed {seed}: saw {d.label!r}, which is not there"
                _, pos, yaw = by_label[d.label]
                err = np.linalg.norm(np.asarray(d.position) - pos)
                assert err < 0.005, f"seed {seed}: {d.label} off by {err * 1000:.1f} mm"
                assert abs(scene.yaw_mod_90(d.yaw - yaw)) < math.radians(3)
                errors = max(errors, err)
            for body, (label, pos, yaw) in truth.items():
                if _in_full_view(sim, spec, pose, body, pos, yaw, seg):
                    assert label in seen, f"seed {seed}: {label} in full view at {pos} not found"
                    found += 1
        assert found >= least
        print(
            f"\nseed {seed}: {found} blocks in full view found, worst error {errors * 1000:.2f} mm, "
            f"detection {np.mean(detect_time) * 1000:.2f} ms/frame at {spec.width}x{spec.height}"
        )


def test_square_and_label_templates_are_distinct() -> None:
    """No two labels look alike to the matcher: each template matches itself best, by a margin."""
    import cv2

    for label in labels.LABELS:
        face = labels.face_image(label, 96)
        edge = round(96 * labels.BORDER)
        image = cv2.copyMakeBorder(face, 20, 20, 20, 20, cv2.BORDER_CONSTANT, value=(150, 150, 150))
        corners = np.array(
            [
                [20 + edge, 20 + edge],
                [116 - edge, 20 + edge],
                [116 - edge, 116 - edge],
                [20 + edge, 116 - edge],
            ],
            np.float32,
        )
        for k in range(4):
            got, score = vision.identify(
                np.ascontiguousarray(np.rot90(image, k)), _rot_corners(corners, k, image.shape[0])
            )
            assert got == label, f"{label} turned {90 * k} degrees read as {got} ({score:.2f})"


def _rot_corners(corners: np.ndarray, k: int, size: int) -> np.ndarray:
    out = corners.copy()
    for _ in range(k):  # np.rot90 turns (x, y) into (y, size - 1 - x)
        out = np.stack([out[:, 1], size - 1 - out[:, 0]], axis=1)
    return vision._clockwise(out)
