"""Pictures of a run: the real world beside the robot's mind's eye, the program's state on them.

One frame is two renders from the same viewpoint, in front of the robot and
above (the world with its arms, the mind's eye with the blocks it believes in
and the blocks in hand drawn where the hands are), with each task's current
rule and held resources, and the percepts the TR node is given, written
underneath. ``Recorder`` writes such frames to an MP4 (``cv2.VideoWriter``,
``mp4v``); ``snapshot`` writes one to a PNG.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from robot import camera, scene
from robot.camera import CameraPose, CameraSpec
from robot.spatial import MindsEye
from robot.world import World
from trlang.runtime.agent import Agent
from trlang.terms import format_term

VIEW = CameraSpec(400, 300, fov=50.0)
TEXT_ROWS = 7
ROW = 18


def overview_pose() -> CameraPose:
    """The viewpoint of ``World.overview``: in front of the robot, above the tables."""
    eye = np.array([1.25, 0.0, 1.25])
    target = np.array([0.35, 0.0, scene.TABLE_TOP])
    fwd = (target - eye) / np.linalg.norm(target - eye)
    up = np.array([0.0, 0.0, 1.0]) - fwd * fwd[2]
    return CameraPose(eye, fwd, up / np.linalg.norm(up))


def task_lines(agent: Agent, source: list[str]) -> list[str]:
    """Per task: its deepest call's rule (as written) and the resources it holds."""
    lines = []
    for task in agent.tasks:
        frames = [sf for sf in task.stack if sf.choice is not None]
        if frames:
            sf = frames[-1]
            line = sf.choice.rule.line
            text = " ".join(source[line - 1].split()) if line and line <= len(source) else ""
            rule = f"{format_term(sf.call)} rule {sf.choice.rule.index}: {text}"
        else:
            rule = "-"
        held = ", ".join(format_term(r) for r in task.held) or "nothing"
        lines.append(f"{task.name}: {rule}"[:110])
        lines.append(
            f"    holds {held}; actions {', '.join(map(format_term, task.actions)) or '-'}"
        )
    return lines


def compose(world: World, eye: MindsEye, agent: Agent, source: list[str]) -> np.ndarray:
    """One frame: world | mind's eye, the program's state below."""
    pose = overview_pose()
    real = camera.render(world.sim, VIEW, pose, (world.floor,))
    mind = eye.render(pose, VIEW)
    top = np.hstack([real, mind])
    cv2.putText(top, f"world  t={world.time:6.2f} s", (8, 20), 0, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(top, "mind's eye", (VIEW.width + 8, 20), 0, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    lines = task_lines(agent, source)
    facts = " ".join(format_term(f) for f in eye.facts())
    lines.append(f"percepts: {facts}"[:120])
    panel = np.full((ROW * (TEXT_ROWS + 1), top.shape[1], 3), 255, np.uint8)
    for i, text in enumerate(lines[: TEXT_ROWS + 1]):
        cv2.putText(panel, text, (6, ROW * (i + 1) - 5), 0, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([top, panel])


class Recorder:
    """An MP4 of composed frames; ``close()`` finishes the file."""

    def __init__(self, path: str | Path, fps: float = 10.0) -> None:
        self.path = Path(path)
        self.fps = fps
        self.writer: cv2.VideoWriter | None = None
        self.frames = 0

    def add(self, frame: np.ndarray) -> None:
        if self.writer is None:
            h, w = frame.shape[:2]
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self.writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
            if not self.writer.isOpened():
                raise OSError(f"cannot write video {self.path}")
        self.writer.write(frame)
        self.frames += 1

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None


def snapshot(frame: np.ndarray, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), frame):
        raise OSError(f"cannot write {path}")
