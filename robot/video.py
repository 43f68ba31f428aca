"""Pictures of a run that a person reads at a glance: the world, the mind's eye, the
wrist cameras and the program's state, in one frame.

A frame (``compose``, 1280x720) has four parts:

- the real world and, beside it, the robot's mind's eye, both seen from behind
  and above the robot (its left arm on the viewer's left), the tables named;
  the blocks are large enough that their letters read, and lettered on every
  face, so a tower's order shows from the side;
- each wrist camera's last image with what OpenCV found in it outlined and
  labelled (dimmed while the arm is in transit and its camera off);
- each task's current rule in full, as written (with ``~>``), what it holds and
  does, and the percepts the TR node is given.

``Recorder`` encodes frames as H.264 (yuv420p) in an MP4 with PyAV, which a
browser plays; ``snapshot`` writes one frame to a PNG.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from robot import camera, scene
from robot.camera import CameraPose, CameraSpec
from robot.spatial import ARMS, MindsEye
from robot.vision import Detection
from robot.world import World
from trlang.runtime.agent import Agent
from trlang.terms import format_term

WIDTH, HEIGHT = 1280, 720
VIEW = CameraSpec(560, 350, fov=27.0, near=0.05, far=5.0)
"""The overview camera (the real world and the mind's eye, side by side): as large as
keeps recording under a quarter more wall time, each centred in a half of the frame."""
SLOT = (640, 400)
HEADER = 26
WRIST_ROW = 240
FONT = cv2.FONT_HERSHEY_COMPLEX_SMALL
"""A font whose ``~`` is plain to see (a rule is written ``~>``)."""
TEXT_SCALE = 0.7
LINE = 19
INK = (20, 20, 20)
OUTLINE = (0, 230, 0)


@dataclass(frozen=True)
class WristView:
    """What one wrist camera shows: its last image, what was found in it, and whether
    it is looking now (a controller in transit leaves its camera off)."""

    image: np.ndarray | None
    detections: Sequence[Detection] = ()
    looking: bool = True


def overview_pose() -> CameraPose:
    """Behind the robot and above it, looking over its shoulders at the three tables:
    the robot's left (+y) is on the viewer's left."""
    eye = np.array([-0.15, 0.0, 1.95])
    target = np.array([0.50, 0.0, scene.TABLE_TOP])
    fwd = (target - eye) / np.linalg.norm(target - eye)
    up = np.array([0.0, 0.0, 1.0]) - fwd * fwd[2]
    return CameraPose(eye, fwd, up / np.linalg.norm(up))


def rule_text(rule: Any, source: Sequence[str]) -> str:
    """A compiled rule as written in ``source``, on one line, comments dropped."""
    span = rule.span
    if not span.line or span.line > len(source):
        return ""
    last = min(span.end_line or span.line, len(source))
    parts = []
    for n in range(span.line, last + 1):
        text = source[n - 1]
        if n == last and span.end_col:
            text = text[: span.end_col - 1]
        if n == span.line:
            text = text[span.col - 1 :]
        parts.append(text.split("#")[0])
    return " ".join(" ".join(parts).split())


def task_lines(agent: Agent, source: Sequence[str]) -> list[str]:
    """Per task: its deepest call and that call's rule in full, then what it holds and does."""
    lines = []
    for task in agent.tasks:
        frames = [sf for sf in task.stack if sf.choice is not None]
        if frames:
            sf = frames[-1]
            rule = sf.choice.rule
            lines.append(
                f"{task.name}: {format_term(sf.call)} rule {rule.index}: {rule_text(rule, source)}"
            )
        else:
            lines.append(f"{task.name}: -")
        held = ", ".join(format_term(r) for r in task.held) or "nothing"
        doing = ", ".join(map(format_term, task.actions)) or "nothing"
        lines.append(f"    holds {held}; does {doing}")
    return lines


def status_rules(agent: Agent) -> str:
    """Each task's current rule, short: ``task: call#rule``."""
    out = []
    for task in agent.tasks:
        frames = [sf for sf in task.stack if sf.choice is not None]
        if frames:
            sf = frames[-1]
            out.append(f"{task.name}: {format_term(sf.call)} #{sf.choice.rule.index}")
        else:
            out.append(f"{task.name}: -")
    return "; ".join(out)


def compose(
    world: World,
    eye: MindsEye,
    agent: Agent,
    source: Sequence[str],
    wrists: Mapping[str, WristView] | None = None,
) -> np.ndarray:
    """One 1280x720 BGR frame of the run as it is now."""
    pose = overview_pose()
    real = camera.render(world.sim, VIEW, pose, (world.floor,)).copy()
    mind = eye.render(pose, VIEW).copy()
    for img in (real, mind):
        _name_tables(img, pose)
    frame = np.full((HEIGHT, WIDTH, 3), 255, np.uint8)
    _text(frame, f"real world   t = {world.time:7.2f} s", (8, 18), 0.55)
    _text(frame, "mind's eye (what the robot believes)", (SLOT[0] + 8, 18), 0.55)
    dx, dy = (SLOT[0] - VIEW.width) // 2, HEADER + (SLOT[1] - VIEW.height) // 2
    frame[dy : dy + VIEW.height, dx : dx + VIEW.width] = real
    frame[dy : dy + VIEW.height, SLOT[0] + dx : SLOT[0] + dx + VIEW.width] = mind
    top = HEADER + SLOT[1]
    wrists = wrists or {}
    for i, arm in enumerate(ARMS):
        panel = _wrist_panel(arm, wrists.get(arm))
        frame[top : top + WRIST_ROW, 320 * i : 320 * (i + 1)] = panel
    lines = task_lines(agent, source)
    y = top + 16
    for line in lines:
        for piece in _wrap(line, WIDTH - 660, indent="        "):
            if y > top + WRIST_ROW - 4:
                break
            _text(frame, piece, (652, y))
            y += LINE
    facts = " ".join(format_term(f) for f in eye.facts())
    y = top + WRIST_ROW + 17
    for piece in _wrap(f"percepts: {facts}", WIDTH - 16, indent="    "):
        if y > HEIGHT - 4:
            break
        _text(frame, piece, (8, y))
        y += LINE
    return frame


def _name_tables(img: np.ndarray, pose: CameraPose) -> None:
    """Each table's name on its near side, where the viewer's eye meets it."""
    for table in scene.TABLES.values():
        x = table.centre[0] - table.size[0] / 2
        point = np.array([[x, table.centre[1], scene.TABLE_TOP - 0.05]])
        u, v = pose.project(VIEW, point)[0]
        name = table.name.replace("_", " ")
        (w, h), _ = cv2.getTextSize(name, FONT, 0.5, 1)
        org = (int(u - w / 2), int(v + h / 2))
        cv2.rectangle(
            img, (org[0] - 3, org[1] - h - 4), (org[0] + w + 3, org[1] + 5), (255,) * 3, -1
        )
        cv2.putText(img, name, org, FONT, 0.5, INK, 1, cv2.LINE_AA)


def _wrist_panel(arm: str, view: WristView | None) -> np.ndarray:
    """A 320x240 panel: the camera's image, its detections outlined and labelled."""
    panel = np.full((WRIST_ROW, 320, 3), 235, np.uint8)
    if view is not None and view.image is not None:
        image = view.image
        if image.shape[:2] != (WRIST_ROW, 320):
            sx, sy = 320 / image.shape[1], WRIST_ROW / image.shape[0]
            image = cv2.resize(image, (320, WRIST_ROW), interpolation=cv2.INTER_NEAREST)
        else:
            sx = sy = 1.0
        panel[:] = image
        for d in view.detections:
            pts = np.array([[u * sx, v * sy] for u, v in d.corners], np.int32)
            if len(pts):
                cv2.polylines(panel, [pts], True, OUTLINE, 2, cv2.LINE_AA)
            u, v = d.pixel[0] * sx, d.pixel[1] * sy
            _boxed(panel, d.label, (int(u + d.side_px * sx / 2 + 4), int(v + 5)), 0.6)
        if not view.looking:
            panel[:] = (panel * 0.45 + 140).astype(np.uint8)
            _boxed(panel, "camera off: in transit", (70, 126), 0.5)
    title = f"{arm} wrist camera" + (
        f": {len(view.detections)} found" if view is not None and view.looking else ""
    )
    _boxed(panel, title, (6, 18), 0.5)
    panel[:, -1] = 255
    return panel


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float = TEXT_SCALE) -> None:
    cv2.putText(img, text, org, FONT, scale, INK, 1, cv2.LINE_AA)


def _boxed(img: np.ndarray, text: str, org: tuple[int, int], scale: float) -> None:
    (w, h), _ = cv2.getTextSize(text, FONT, scale, 1)
    x, y = org
    cv2.rectangle(img, (x - 3, y - h - 4), (x + w + 3, y + 5), (255, 255, 255), -1)
    cv2.putText(img, text, (x, y), FONT, scale, INK, 1, cv2.LINE_AA)


@functools.cache
def _width(text: str) -> int:
    """The width in pixels of ``text`` in the panel's font; the widths of a line's
    words and spaces add up to a little more than the line's (never less)."""
    return int(cv2.getTextSize(text, FONT, TEXT_SCALE, 1)[0][0])


def _wrap(text: str, width_px: int, indent: str = "") -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width_px`` in the panel's font."""
    lines: list[str] = []
    current, used = "", 0
    space = _width(" ")
    for word in text.split(" "):
        if current and used + space + _width(word) > width_px:
            lines.append(current)
            current, used = indent + word, _width(indent) + _width(word)
        elif current:
            current, used = f"{current} {word}", used + space + _width(word)
        else:
            current, used = word, _width(word)
    if current:
        lines.append(current)
    return lines


class Recorder:
    """An H.264 MP4 (yuv420p, ``avc1``: what browsers play) of composed frames, with
    PyAV; ``close()`` finishes the file."""

    def __init__(self, path: str | Path, fps: float = 10.0) -> None:
        self.path = Path(path)
        self.fps = fps
        self.frames = 0
        self._container: Any = None
        self._stream: Any = None

    def add(self, frame: np.ndarray) -> None:
        import av

        if self._container is None:
            h, w = frame.shape[:2]
            try:
                self._container = av.open(
                    str(self.path), mode="w", options={"movflags": "faststart"}
                )
            except (OSError, av.error.FFmpegError) as e:
                raise OSError(f"cannot write video {self.path}: {e}") from None
            stream = self._container.add_stream("libx264", rate=round(self.fps))
            stream.width, stream.height = w - w % 2, h - h % 2
            stream.pix_fmt = "yuv420p"
            stream.options = {"preset": "superfast", "crf": "23"}
            self._stream = stream
        picture = av.VideoFrame.from_ndarray(
            np.ascontiguousarray(frame[: self._stream.height, : self._stream.width]),
            format="bgr24",
        )
        for packet in self._stream.encode(picture):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        if self._container is not None:
            for packet in self._stream.encode():
                self._container.mux(packet)
            self._container.close()
            self._container = None


def snapshot(frame: np.ndarray, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), frame):
        raise OSError(f"cannot write {path}")
