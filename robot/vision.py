"""Finding labelled blocks in a wrist-camera frame with OpenCV.

The paper's controller "employs OpenCV to find squares representing blocks and
to identify block symbols. The size and location of a square in the image
yields its 3D position relative to the camera." Here:

1. Squares: the top faces' fills are the only saturated colours in the scene
   (tables, block sides, the person's hand are not), so a saturation threshold
   and ``findContours`` give one blob per visible top face; the black edge of
   each face keeps touching blocks apart. A blob counts as a face when it is
   square (its area fills its ``minAreaRect``, the sides are equal) and it does
   not touch the image border (a face half out of view is not "in view").
2. Identity: the face is warped to a small canonical square; its fill hue and
   the letter's mask (the white pixels) are compared with every label's hue
   and glyph (``labels.glyph_mask``) in the four quarter turns. The best label
   must match both well, else the face is left unidentified.
3. Position: the pixel ray through the face's centre meets the plane of the
   top face. Top faces stand at known levels (the table plus whole blocks), so
   the level whose predicted apparent size is nearest the measured size is
   taken, which pins the depth to about a millimetre; a face matching no
   level (a block in the hand, on the floor) gets the depth its size implies.
   Yaw comes from the face's corners on that plane, modulo 90 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from robot import labels, scene
from robot.camera import CameraPose, CameraSpec

FILL_SIZE = scene.BLOCK_SIZE * (1.0 - 2.0 * labels.BORDER)
"""Side of a top face's coloured fill, in metres: what the camera measures."""
PATCH = 24
MIN_SIDE_PX = 9.0
SAT_MIN = 110
MAX_LEVEL = 8
LEVEL_TOLERANCE = 0.12
"""Relative size error up to which a face is snapped to a stack level."""
HUE_TOLERANCE = 4.5
"""OpenCV hue units (0..180) by which a face's fill may differ from its label's."""
GLYPH_MIN = 0.55


@dataclass(frozen=True)
class Detection:
    """One identified top face: block centre in the world frame, yaw mod 90 degrees."""

    label: str
    position: tuple[float, float, float]
    yaw: float
    level: int | None
    """The stack level the face was snapped to (1 = on a table), None if none fitted."""
    pixel: tuple[float, float]
    side_px: float
    score: float
    corners: tuple[tuple[float, float], ...] = ()
    """The face's corners in the image (pixel coordinates, clockwise): its outline."""


def _label_hues() -> np.ndarray:
    bgr = np.array([[labels.label_bgr(c) for c in labels.LABELS]], np.uint8)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[0, :, 0].astype(float)


_HUES = _label_hues()
_GLYPHS = {c: [np.rot90(labels.glyph_mask(c, PATCH), k) for k in range(4)] for c in labels.LABELS}


def _zscore(a: np.ndarray) -> np.ndarray:
    a = a - a.mean()
    n = float(np.linalg.norm(a))
    return a / n if n > 1e-9 else a


_GLYPH_Z = {c: [_zscore(g).ravel() for g in gs] for c, gs in _GLYPHS.items()}


def find_squares(image: np.ndarray) -> list[np.ndarray]:
    """Candidate top faces: for each, four image corners (float32, clockwise)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    mask = ((hsv[:, :, 1] >= SAT_MIN) & (hsv[:, :, 2] >= 50)).astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    h, w = mask.shape
    squares = []
    for contour in contours:
        area = cv2.contourArea(contour)
        if area < MIN_SIDE_PX**2:
            continue
        x, y, bw, bh = cv2.boundingRect(contour)
        if x <= 1 or y <= 1 or x + bw >= w - 1 or y + bh >= h - 1:
            continue
        (cx, cy), (rw, rh), angle = cv2.minAreaRect(contour)
        if min(rw, rh) < MIN_SIDE_PX or max(rw, rh) > 1.2 * min(rw, rh):
            continue
        if area < 0.8 * rw * rh:
            continue
        # The contour runs through the outermost pixels' centres: grow by half a pixel.
        corners = cv2.boxPoints(((cx, cy), (rw + 1.0, rh + 1.0), angle))
        squares.append(_clockwise(corners))
    return squares


def _clockwise(corners: np.ndarray) -> np.ndarray:
    c = corners.mean(axis=0)
    ang = np.arctan2(corners[:, 1] - c[1], corners[:, 0] - c[0])
    return corners[np.argsort(ang)].astype(np.float32)


def identify(image: np.ndarray, corners: np.ndarray) -> tuple[str | None, float]:
    """The label on the face with these image corners, and its match score (None if unsure)."""
    dst = np.array([[0, 0], [PATCH, 0], [PATCH, PATCH], [0, PATCH]], np.float32)
    warp = cv2.getPerspectiveTransform(corners, dst)
    patch = cv2.warpPerspective(image, warp, (PATCH, PATCH), flags=cv2.INTER_LINEAR)
    hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)
    sat = hsv[:, :, 1].astype(float)
    fill = sat >= SAT_MIN
    if fill.sum() < 0.2 * PATCH * PATCH:
        return None, 0.0
    hue = _circular_median(hsv[:, :, 0][fill].astype(float))
    glyph = _zscore(np.clip(1.0 - sat / 255.0, 0.0, 1.0) * (hsv[:, :, 2] / 255.0)).ravel()
    best, best_score, second = None, -math.inf, -math.inf
    for i, label in enumerate(labels.LABELS):
        dh = abs((hue - _HUES[i] + 90.0) % 180.0 - 90.0)
        if dh > HUE_TOLERANCE:
            continue
        corr = max(float(glyph @ g) for g in _GLYPH_Z[label])
        score = corr - 0.05 * dh
        if score > best_score:
            best, best_score, second = label, score, best_score
        elif score > second:
            second = score
    if best is None or best_score < GLYPH_MIN or best_score - second < 0.1:
        return None, max(best_score, 0.0)
    return best, best_score


def _circular_median(hues: np.ndarray) -> float:
    """Median of OpenCV hues (period 180), taken about their circular mean."""
    ang = hues * (2.0 * math.pi / 180.0)
    mean = math.atan2(float(np.sin(ang).mean()), float(np.cos(ang).mean()))
    ref = mean * 180.0 / (2.0 * math.pi)
    return (ref + float(np.median((hues - ref + 90.0) % 180.0 - 90.0))) % 180.0


def locate(
    corners: np.ndarray, spec: CameraSpec, pose: CameraPose
) -> tuple[tuple[float, float, float], float, int | None]:
    """Block centre (world frame), yaw mod 90 and stack level of a face seen at ``corners``."""
    centre_px = corners.mean(axis=0)
    side_px = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
    ray = pose.ray(spec, centre_px[None, 0], centre_px[None, 1])[0]
    axial = float(ray @ pose.forward)  # depth per unit of ray parameter
    best_level, best_err, best_t = None, math.inf, 0.0
    for level in range(1, MAX_LEVEL + 1):
        top = scene.TABLE_TOP + level * scene.BLOCK_SIZE
        if abs(ray[2]) < 1e-9:
            break
        t = (top - pose.eye[2]) / ray[2]
        if t <= 0:
            continue
        predicted = spec.focal * FILL_SIZE / (t * axial)
        err = abs(predicted - side_px) / side_px
        if err < best_err:
            best_level, best_err, best_t = level, err, t
    if best_level is None or best_err > LEVEL_TOLERANCE:
        best_level = None
        best_t = spec.focal * FILL_SIZE / (side_px * axial)
    top_centre = pose.eye + best_t * ray
    rays = pose.ray(spec, corners[:, 0], corners[:, 1])
    depth = top_centre[2] - pose.eye[2]
    pts = pose.eye[None, :] + rays * (depth / rays[:, 2])[:, None]
    edges = np.roll(pts, -1, axis=0) - pts
    four = 4.0 * np.arctan2(edges[:, 1], edges[:, 0])
    yaw = math.atan2(float(np.sin(four).mean()), float(np.cos(four).mean())) / 4.0
    centre = top_centre - np.array([0.0, 0.0, scene.BLOCK_SIZE / 2.0])
    return (float(centre[0]), float(centre[1]), float(centre[2])), scene.yaw_mod_90(yaw), best_level


def detect(image: np.ndarray, spec: CameraSpec, pose: CameraPose) -> list[Detection]:
    """Every identified block top face in ``image``, taken by a camera at ``pose``.

    A label seen twice in one frame (impossible for unique blocks) is dropped:
    one of the two sightings is wrong and the frame cannot say which.
    """
    found: dict[str, Detection] = {}
    doubled: set[str] = set()
    for corners in find_squares(image):
        label, score = identify(image, corners)
        if label is None:
            continue
        position, yaw, level = locate(corners, spec, pose)
        side = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
        c = corners.mean(axis=0)
        outline = tuple((float(u), float(v)) for u, v in corners)
        det = Detection(
            label, position, yaw, level, (float(c[0]), float(c[1])), side, score, outline
        )
        if label in found:
            doubled.add(label)
        found[label] = det
    return [d for k, d in sorted(found.items()) if k not in doubled]
