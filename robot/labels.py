"""The blocks' label textures and their cube mesh, made at run time with OpenCV.

A block's top face is a black-edged square of the label's own colour with the
letter in white; each side is a pale tint of that colour with the letter in
dark grey, so that a person sees a tower's order from the side. The vision
module finds the saturated squares (the black edge keeps two touching blocks
apart; the sides' tint is far below its saturation threshold), reads the
colour and the letter's shape, and so needs exactly the glyphs drawn here:
``glyph_mask`` is the template it matches against.

PyBullet's ``GEOM_BOX`` visual maps a texture over all faces in a way that
shows only part of it, so the cube is a small OBJ with per-face UVs: the top
face gets the label half of a two-part texture atlas, the sides the other half.
Files go to a cache directory, written atomically, one per label.
"""

from __future__ import annotations

import colorsys
import functools
import os
import string
import tempfile
from pathlib import Path

import cv2
import numpy as np

LABELS: str = string.ascii_lowercase
"""Every label a block may carry (BLOCKS.md: the letters ``a`` to ``z``)."""

FACE_PX = 128
"""Texture pixels along the top face's side."""

BORDER = 0.08
"""Width of the black edge, as a fraction of the face's side."""

SIDE_TINT = 0.22
"""How much of the label's colour a side's pale ground has (the rest is light grey):
its saturation stays near half the vision's threshold."""
SIDE_INK = (55, 55, 55)

# The paper's blocks first, so that they get the most distinct hues.
_HUE_ORDER = "albtco" + "".join(c for c in LABELS if c not in "albtco")
_GOLDEN = 0.6180339887498949
CACHE_VERSION = "3"


def label_hue(label: str) -> float:
    """The label's hue in [0, 1): a golden-ratio sequence keeps neighbours far apart."""
    return (_HUE_ORDER.index(label) * _GOLDEN) % 1.0


def label_bgr(label: str) -> tuple[int, int, int]:
    """The fill colour of the label's top face, fully saturated."""
    r, g, b = colorsys.hsv_to_rgb(label_hue(label), 1.0, 0.85)
    return int(round(b * 255)), int(round(g * 255)), int(round(r * 255))


GLYPH_BOX = 0.55
"""The letter's ink fits a square this fraction of the face, centred: clear of the fill's edge."""


def _glyph_layer(label: str, size: int) -> np.ndarray:
    """The letter alone, white on black, its ink box centred on a ``size`` square."""
    big = np.zeros((200, 200), np.uint8)
    cv2.putText(big, label, (40, 140), cv2.FONT_HERSHEY_SIMPLEX, 3.0, 255, 9, cv2.LINE_AA)
    ys, xs = np.nonzero(big)
    ink = big[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]
    box = GLYPH_BOX * size
    scale = box / max(ink.shape)
    h, w = max(1, round(ink.shape[0] * scale)), max(1, round(ink.shape[1] * scale))
    small = cv2.resize(ink, (w, h), interpolation=cv2.INTER_AREA)
    img = np.zeros((size, size), np.uint8)
    top, left = (size - h) // 2, (size - w) // 2
    img[top : top + h, left : left + w] = small
    return img


def face_image(label: str, size: int = FACE_PX) -> np.ndarray:
    """The top face as a BGR image, row 0 at the face's far (+y) edge."""
    img = np.zeros((size, size, 3), np.uint8)
    edge = round(size * BORDER)
    img[edge : size - edge, edge : size - edge] = label_bgr(label)
    glyph = _glyph_layer(label, size)
    alpha = (glyph.astype(np.float32) / 255.0)[..., None]
    return (img * (1.0 - alpha) + 255.0 * alpha).astype(np.uint8)


def side_image(label: str, size: int = FACE_PX) -> np.ndarray:
    """A side face as a BGR image: the letter in dark grey on a pale tint of the label's
    colour, with a thin grey edge, row 0 at the top."""
    fill = np.array(label_bgr(label), float) * SIDE_TINT + 215.0 * (1.0 - SIDE_TINT)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = (150, 150, 150)
    edge = max(1, round(size * BORDER / 2))
    img[edge : size - edge, edge : size - edge] = np.round(fill).astype(np.uint8)
    alpha = (_glyph_layer(label, size).astype(np.float32) / 255.0)[..., None]
    ink = np.array(SIDE_INK, np.float32)
    return (img * (1.0 - alpha) + ink * alpha).astype(np.uint8)


@functools.cache
def glyph_mask(label: str, size: int) -> np.ndarray:
    """The letter as a float mask in [0, 1] on the face's inner square (the edge cut off),
    resampled to ``size`` pixels: the template the vision module correlates with."""
    big = _glyph_layer(label, FACE_PX).astype(np.float32) / 255.0
    edge = round(FACE_PX * BORDER)
    inner = big[edge : FACE_PX - edge, edge : FACE_PX - edge]
    return cv2.resize(inner, (size, size), interpolation=cv2.INTER_AREA)


def cache_dir() -> Path:
    """Where textures and meshes are written (once per machine and version)."""
    path = Path(tempfile.gettempdir()) / f"trlang-robot-{CACHE_VERSION}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _write_atomically(path: Path, data: bytes) -> None:
    if path.exists():
        return
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def texture_path(label: str) -> str:
    """A PNG atlas: the label's top face on the left half, its sides on the right."""
    path = cache_dir() / f"block_{label}.png"
    if not path.exists():
        atlas = np.zeros((FACE_PX, 2 * FACE_PX, 3), np.uint8)
        atlas[:, :FACE_PX] = face_image(label)
        atlas[:, FACE_PX:] = side_image(label)
        ok, png = cv2.imencode(".png", atlas)
        if not ok:
            raise RuntimeError(f"cannot encode the texture of block {label!r}")
        _write_atomically(path, png.tobytes())
    return str(path)


def cube_mesh_path(size: float) -> str:
    """An OBJ cube of side ``size`` centred on its origin, UV-mapped for the atlas."""
    path = cache_dir() / f"cube_{size:.4f}.obj"
    if not path.exists():
        _write_atomically(path, _cube_obj(size).encode())
    return str(path)


def _cube_obj(size: float) -> str:
    h = size / 2.0
    # (normal, four corners counter-clockwise seen from outside)
    faces = [
        ((0, 0, 1), [(-h, -h, h), (h, -h, h), (h, h, h), (-h, h, h)]),
        ((0, 0, -1), [(-h, h, -h), (h, h, -h), (h, -h, -h), (-h, -h, -h)]),
        ((1, 0, 0), [(h, -h, -h), (h, h, -h), (h, h, h), (h, -h, h)]),
        ((-1, 0, 0), [(-h, h, -h), (-h, -h, -h), (-h, -h, h), (-h, h, h)]),
        ((0, 1, 0), [(h, h, -h), (-h, h, -h), (-h, h, h), (h, h, h)]),
        ((0, -1, 0), [(-h, -h, -h), (h, -h, -h), (h, -h, h), (-h, -h, h)]),
    ]
    lines = ["# labelled cube: top face -> left half of the texture, sides -> right half v3"]
    top_uv = [(0.0, 0.0), (0.5, 0.0), (0.5, 1.0), (0.0, 1.0)]
    side_uv = [(0.5, 0.0), (1.0, 0.0), (1.0, 1.0), (0.5, 1.0)]  # upright seen from outside
    v = vt = 0
    for n, corners in faces:
        uvs = top_uv if n == (0, 0, 1) else side_uv
        lines.append(f"vn {n[0]} {n[1]} {n[2]}")
        for (x, y, z), (s, t) in zip(corners, uvs, strict=True):
            lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
            lines.append(f"vt {s:.4f} {t:.4f}")
        vn = len([ln for ln in lines if ln.startswith("vn ")])
        idx = [f"{v + i + 1}/{vt + i + 1}/{vn}" for i in range(4)]
        lines.append(f"f {idx[0]} {idx[1]} {idx[2]}")
        lines.append(f"f {idx[0]} {idx[2]} {idx[3]}")
        v += 4
        vt += 4
    return "\n".join(lines) + "\n"
