"""Pictures of a run that a person reads at a glance: the world, the mind's eye, the
wrist cameras and the program's state, in one frame.

A frame (``Painter.paint``, 1280x720) has four parts:

- the real world and, beside it, the robot's mind's eye, both seen from behind
  and above the robot (its left arm on the viewer's left), the tables named;
  the blocks are large enough that their letters read, and lettered on every
  face, so a tower's order shows from the side;
- each wrist camera's last image with what OpenCV found in it outlined and
  labelled (dimmed while the arm is in transit and its camera off);
- each task's current rule in full, as written (with ``~>``), what it holds and
  does, and the percepts the TR node is given.

``capture`` takes what a frame shows as plain data (a ``Scene``) and a ``Painter``
draws it from picture-only copies of the two worlds, so that a run's frames are
painted and encoded in a process of their own (``Recording``), on another core while
the run goes on. ``Recorder`` encodes frames as H.264 (yuv420p) in an MP4 with
PyAV, which a browser plays; ``snapshot`` writes one frame to a PNG.
"""

from __future__ import annotations

import functools
import queue
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from robot import camera, panda, scene
from robot.camera import CameraPose, CameraSpec
from robot.sim import Sim
from robot.spatial import ARMS, MindsEye
from robot.vision import Detection
from robot.world import World
from trlang.runtime.agent import Agent
from trlang.terms import format_term

WIDTH, HEIGHT = 1280, 720
VIEW = CameraSpec(560, 350, fov=27.0, near=0.05, far=5.0)
"""The overview camera (the real world and the mind's eye, side by side), each
centred in a half of the frame."""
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


def task_lines(agent: Agent) -> list[str]:
    """Per task: its deepest call and that call's rule in full, then what it holds and does."""
    lines = []
    for task in agent.tasks:
        frames = [sf for sf in task.stack if sf.choice is not None]
        if frames:
            sf = frames[-1]
            rule = sf.choice.rule
            lines.append(
                f"{task.name}: {format_term(sf.call)} rule {rule.index}: "
                f"{agent.program.rule_text(rule.line)}"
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


Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


@dataclass(frozen=True)
class Scene:
    """All a frame shows, as plain data (``capture``): what a ``Painter``, in this
    process or in the recording's own (``Recording``), draws without the run's worlds."""

    time: float
    blocks: tuple[tuple[str, Pose], ...]
    """The real world's blocks: label and pose."""
    arms: tuple[tuple[str, tuple[float, ...]], ...]
    """Each arm's joint angles (``panda.ARM_JOINTS`` then ``FINGER_JOINTS``)."""
    occluders: tuple[tuple[Pose, tuple[float, ...], tuple[float, ...]], ...]
    """The person's hands passing: pose, half extents, colour."""
    believed: tuple[tuple[str, Pose], ...]
    """The mind's eye's blocks, held ones (in their hands) included."""
    wrists: Mapping[str, WristView]
    tasks: tuple[str, ...]
    percepts: str


def capture(
    world: World,
    eye: MindsEye,
    agent: Agent,
    wrists: Mapping[str, WristView] | None = None,
) -> Scene:
    """The run as it is now, for a frame (``Painter.paint``)."""
    sim = world.sim
    joints = (*panda.ARM_JOINTS, *panda.FINGER_JOINTS)

    def pose(body: int, of: Any = sim) -> Pose:
        p, q = of.getBasePositionAndOrientation(body)
        return tuple(p), tuple(q)

    occluders = []
    for body in world.occluders:
        shape = sim.getVisualShapeData(body)[0]
        occluders.append((pose(body), tuple(0.5 * d for d in shape[3]), tuple(shape[7])))
    believed = [(label, pose(body, eye.sim)) for label, body in eye.blocks.items()]
    believed += [
        (label, pose(eye.ghosts[arm], eye.sim))
        for arm, label in eye.held.items()
        if label is not None and arm in eye.ghosts
    ]
    return Scene(
        time=world.time,
        blocks=tuple((label, pose(body)) for label, body in world.blocks.items()),
        arms=tuple(
            (name, tuple(state[0] for state in sim.getJointStates(body, list(joints))))
            for name, body in world.arms.items()
        ),
        occluders=tuple(occluders),
        believed=tuple(believed),
        wrists=dict(wrists or {}),
        tasks=tuple(task_lines(agent)),
        percepts=" ".join(format_term(f) for f in eye.facts()),
    )


class Painter:
    """Draws ``Scene``s: a picture-only copy of the real world (tables, pedestals, the
    arms, blocks) and of the mind's eye, posed as the scene says and never stepped,
    rendered from ``overview_pose``. ``close()`` frees them."""

    def __init__(self) -> None:
        self.world = Sim()
        self.floors = {"world": scene.add_floor(self.world)}
        scene.add_tables(self.world)
        scene.add_pedestals(self.world)
        self.arms = {
            name: panda.load(self.world, scene.ARM_BASES[name], light=True) for name in ARMS
        }
        self.mind = Sim()
        self.floors["mind"] = scene.add_floor(self.mind)
        scene.add_tables(self.mind)
        self._blocks: dict[Sim, dict[str, int]] = {self.world: {}, self.mind: {}}
        self._occluders: list[int] = []
        self._occluder_shapes: dict[tuple[tuple[float, ...], tuple[float, ...]], int] = {}
        self._mind_picture: tuple[tuple[Any, ...], np.ndarray] | None = None

    def close(self) -> None:
        self.world.close()
        self.mind.close()

    def _pose_blocks(self, sim: Sim, blocks: Sequence[tuple[str, Pose]]) -> None:
        """Each block where the scene has it (a label is a block: in the mind's eye a held
        block is out of the physics, drawn in its hand only)."""
        bodies = self._blocks[sim]
        wanted = dict(blocks)
        for label in [label for label in bodies if label not in wanted]:
            sim.removeBody(bodies.pop(label))
        for label, (pos, quat) in wanted.items():
            if label not in bodies:
                bodies[label] = scene.add_block(sim, label, pos, mass=0.0)
                sim.setCollisionFilterGroupMask(bodies[label], -1, 0, 0)
            sim.resetBasePositionAndOrientation(bodies[label], pos, quat)

    def paint(self, shown: Scene) -> np.ndarray:
        """One 1280x720 BGR frame of ``shown``."""
        world = self.world
        self._pose_blocks(world, shown.blocks)
        joints = [*panda.ARM_JOINTS, *panda.FINGER_JOINTS]
        for name, angles in shown.arms:
            world.resetJointStatesMultiDof(self.arms[name], joints, [[a] for a in angles])
        for body in self._occluders:
            world.removeBody(body)
        self._occluders = []
        for (pos, quat), half, rgba in shown.occluders:
            vis = self._occluder_shapes.get((half, rgba))
            if vis is None:
                vis = world.createVisualShape(world.GEOM_BOX, halfExtents=half, rgbaColor=rgba)
                self._occluder_shapes[half, rgba] = vis
            self._occluders.append(world.createMultiBody(0.0, -1, vis, pos, quat))
        pose = overview_pose()
        real = camera.render(world, VIEW, pose, (self.floors["world"],))
        key = tuple(shown.believed)
        if self._mind_picture is None or self._mind_picture[0] != key:
            self._pose_blocks(self.mind, shown.believed)
            self._mind_picture = (key, camera.render(self.mind, VIEW, pose, (self.floors["mind"],)))
        mind = self._mind_picture[1].copy()
        for img in (real, mind):
            _name_tables(img, pose)
        return _layout(shown, real, mind)


def _layout(shown: Scene, real: np.ndarray, mind: np.ndarray) -> np.ndarray:
    frame = np.full((HEIGHT, WIDTH, 3), 255, np.uint8)
    _text(frame, f"real world   t = {shown.time:7.2f} s", (8, 18), 0.55)
    _text(frame, "mind's eye (what the robot believes)", (SLOT[0] + 8, 18), 0.55)
    dx, dy = (SLOT[0] - VIEW.width) // 2, HEADER + (SLOT[1] - VIEW.height) // 2
    frame[dy : dy + VIEW.height, dx : dx + VIEW.width] = real
    frame[dy : dy + VIEW.height, SLOT[0] + dx : SLOT[0] + dx + VIEW.width] = mind
    top = HEADER + SLOT[1]
    for i, arm in enumerate(ARMS):
        panel = _wrist_panel(arm, shown.wrists.get(arm))
        frame[top : top + WRIST_ROW, 320 * i : 320 * (i + 1)] = panel
    y = top + 16
    for line in shown.tasks:
        for piece in _wrap(line, WIDTH - 660, indent="        "):
            if y > top + WRIST_ROW - 4:
                break
            _text(frame, piece, (652, y))
            y += LINE
    y = top + WRIST_ROW + 17
    for piece in _wrap(f"percepts: {shown.percepts}", WIDTH - 16, indent="    "):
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


class Recording:
    """A run's video and snapshots, painted and encoded in a process of their own, so
    that the run goes on meanwhile (on a second core, recording costs the run only
    ``capture``). ``add`` queues a scene for the video, a PNG, or both; ``close()``
    waits for the last frame to be written and returns the video's frame count."""

    QUEUE = 16
    """Scenes waiting at most: a run faster than its painter waits for it."""

    def __init__(self, video: str | Path | None, fps: float) -> None:
        import multiprocessing

        self.video = Path(video) if video is not None else None
        self.frames = 0
        if self.video is not None:
            try:
                self.video.open("wb").close()
            except OSError as e:
                raise OSError(f"cannot write video {self.video}: {e.strerror}") from None
        context = multiprocessing.get_context("spawn")
        self._queue: Any = context.Queue(self.QUEUE)
        self._errors: Any = context.Queue()
        self._process: Any = context.Process(
            target=_paint_and_encode,
            args=(self._queue, self._errors, self.video, fps),
            name="trc-recording",
            daemon=True,
        )
        self._process.start()

    def add(self, shown: Scene, *, frame: bool = True, png: str | Path | None = None) -> None:
        self._queue.put((shown, frame, None if png is None else str(png)))
        self.frames += int(frame and self.video is not None)

    def close(self) -> int:
        if self._process is not None:
            self._queue.put(None)
            self._process.join()
            self._process = None
            try:
                error = self._errors.get(timeout=0.5)
            except queue.Empty:
                return self.frames
            raise OSError(error)
        return self.frames


def _paint_and_encode(scenes: Any, errors: Any, video: Path | None, fps: float) -> None:
    """The recording process: paint each scene queued, encode it, write its PNG."""
    painter = Painter()
    recorder = Recorder(video, fps) if video is not None else None
    ended = False
    try:
        while (item := scenes.get()) is not None:
            shown, frame, png = item
            picture = painter.paint(shown)
            if frame and recorder is not None:
                recorder.add(picture)
            if png is not None:
                snapshot(picture, png)
        ended = True
        if recorder is not None:
            recorder.close()
    except Exception as e:  # told to the run when it closes the recording
        errors.put(str(e))
        while not ended and scenes.get() is not None:  # (the run's puts go through)
            pass
    finally:
        painter.close()


def snapshot(frame: np.ndarray, path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), frame):
        raise OSError(f"cannot write {path}")
