"""The robot's worlds as Foxglove's well-known messages: 3D scenes, camera images, detections.

Pure functions from a world (or a camera frame) to ``foxglove.messages``; the
recorder (``robot.run_log``) decides when to log them. Every scene is a full
snapshot that first deletes all entities, so a viewer that seeks, or a live
client that joins late, sees the scene as it was at that instant.

Coordinates are the robot's base frame (``robot.scene``: x forward, y left, z
up, metres), frame id ``world``. The symbolic world has no geometry: its
scene is a schematic (tables in a row, stacks of cubes, held blocks over the
arms), so that a symbolic run can be watched in the same panels.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from foxglove import messages as fm

if TYPE_CHECKING:
    from robot.blocks import BlocksWorld
    from robot.camera import CameraPose, CameraSpec
    from robot.sim import Sim
    from robot.spatial import MindsEye
    from robot.vision import Detection
    from robot.world import Frame, World

FRAME = "world"
"""The frame id of every scene entity: the robot's base frame."""

TEXT_SIZE = 0.04
"""Height of a block's letter in the 3D scene, metres."""
JPEG_QUALITY = 80

_TABLE = fm.Color(r=0.55, g=0.52, b=0.48, a=1.0)
_PEDESTAL = fm.Color(r=0.3, g=0.3, b=0.3, a=1.0)
_ARM = fm.Color(r=0.92, g=0.92, b=0.92, a=1.0)
_HAND = fm.Color(r=0.25, g=0.25, b=0.28, a=1.0)
_WHITE = fm.Color(r=1.0, g=1.0, b=1.0, a=1.0)
_BLACK = fm.Color(r=0.0, g=0.0, b=0.0, a=1.0)
_DETECTION = fm.Color(r=0.1, g=1.0, b=0.2, a=1.0)
_LABEL_BG = fm.Color(r=0.0, g=0.0, b=0.0, a=0.6)


def timestamp(time: float) -> fm.Timestamp:
    """A simulated time in seconds as a message timestamp."""
    ns = nanoseconds(time)
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def nanoseconds(time: float) -> int:
    """A simulated time in seconds as the integer nanoseconds of an MCAP ``log_time``."""
    return max(0, round(time * 1e9))


def _pose(position: Sequence[float], quaternion: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> fm.Pose:
    x, y, z = position
    qx, qy, qz, qw = quaternion
    return fm.Pose(
        position=fm.Vector3(x=float(x), y=float(y), z=float(z)),
        orientation=fm.Quaternion(x=float(qx), y=float(qy), z=float(qz), w=float(qw)),
    )


def _yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def _box(
    position: Sequence[float], size: Sequence[float], color: fm.Color, quaternion=None
) -> fm.CubePrimitive:
    sx, sy, sz = size
    return fm.CubePrimitive(
        pose=_pose(position, quaternion or (0.0, 0.0, 0.0, 1.0)),
        size=fm.Vector3(x=float(sx), y=float(sy), z=float(sz)),
        color=color,
    )


def label_color(label: str) -> fm.Color:
    """A block's colour: its top face's fill (``robot.labels``), as the cameras see it."""
    from robot.labels import label_hue  # (cv2 and numpy: the PyBullet world's)

    r, g, b = colorsys.hsv_to_rgb(label_hue(label), 1.0, 0.85)
    return fm.Color(r=r, g=g, b=b, a=1.0)


def block_entity(
    label: str,
    position: Sequence[float],
    quaternion: Sequence[float],
    size: float,
    time: float,
    color: fm.Color,
    prefix: str = "block",
) -> fm.SceneEntity:
    """A block as a cube at its pose with its letter floating just above it."""
    x, y, z = position
    letter = fm.TextPrimitive(
        pose=_pose((x, y, z + 0.6 * size + TEXT_SIZE / 2)),
        billboard=True,
        font_size=TEXT_SIZE,
        color=_WHITE,
        text=label.upper(),
    )
    return fm.SceneEntity(
        timestamp=timestamp(time),
        frame_id=FRAME,
        id=f"{prefix}_{label}",
        cubes=[_box(position, (size, size, size), color, quaternion)],
        texts=[letter],
        metadata=[fm.KeyValuePair(key="label", value=label)],
    )


def _snapshot(entities: list[fm.SceneEntity], time: float) -> fm.SceneUpdate:
    clear = fm.SceneEntityDeletion(timestamp=timestamp(time), type=fm.SceneEntityDeletionType.All)
    return fm.SceneUpdate(deletions=[clear], entities=entities)


# ---------------------------------------------------------------- the PyBullet worlds


def _furniture(time: float, pedestals: bool) -> list[fm.SceneEntity]:
    from robot import scene

    entities = []
    for table in scene.TABLES.values():
        (cx, cy), (sx, sy) = table.centre, table.size
        box = _box((cx, cy, scene.TABLE_TOP / 2), (sx, sy, scene.TABLE_TOP), _TABLE)
        label = fm.TextPrimitive(
            pose=_pose((cx - sx / 2 + 0.02, cy, scene.TABLE_TOP + 0.01)),
            billboard=True,
            font_size=0.03,
            color=_BLACK,
            text=table.name,
        )
        entities.append(
            fm.SceneEntity(
                timestamp=timestamp(time),
                frame_id=FRAME,
                id=table.name,
                cubes=[box],
                texts=[label],
            )
        )
    if pedestals:
        half = scene.TABLE_TOP / 2
        cubes = [
            _box((x - 0.02, y, half), (0.16, 0.16, scene.TABLE_TOP), _PEDESTAL)
            for x, y, _ in scene.ARM_BASES.values()
        ]
        entities.append(
            fm.SceneEntity(timestamp=timestamp(time), frame_id=FRAME, id="pedestals", cubes=cubes)
        )
    return entities


def _offset(position: Sequence[float], quaternion: Sequence[float], local: Sequence[float]):
    """``position`` moved by ``local`` expressed in the frame turned by ``quaternion``."""
    from robot.camera import quat_matrix

    rot = quat_matrix(quaternion)
    return tuple(float(p + d) for p, d in zip(position, rot @ list(local), strict=True))


def _arm_entity(sim: Sim, arm: str, body: int, time: float) -> fm.SceneEntity:
    """One arm: its links' origins as a thick line from the base, the hand and the two
    fingers as boxes at their poses (so that a grip is visible)."""
    from robot import panda

    base = sim.getBasePositionAndOrientation(body)[0]
    links = sim.getLinkStates(body, list(range(12)), computeForwardKinematics=1)
    chain = [base] + [links[i][4] for i in (*panda.ARM_JOINTS, panda.HAND_LINK)]
    line = fm.LinePrimitive(
        type=fm.LinePrimitiveLineType.LineStrip,
        thickness=0.05,
        points=[fm.Point3(x=p[0], y=p[1], z=p[2]) for p in chain],
        color=_ARM,
    )
    hand_pos, hand_quat = links[panda.HAND_LINK][4], links[panda.HAND_LINK][5]
    cubes = [_box(_offset(hand_pos, hand_quat, (0, 0, 0.03)), (0.05, 0.2, 0.06), _HAND, hand_quat)]
    for finger in panda.FINGER_JOINTS:
        pos, quat = links[finger][4], links[finger][5]
        cubes.append(_box(_offset(pos, quat, (0, 0, 0.025)), (0.02, 0.018, 0.05), _HAND, quat))
    return fm.SceneEntity(
        timestamp=timestamp(time),
        frame_id=FRAME,
        id=f"{arm}_arm",
        lines=[line],
        cubes=cubes,
    )


def world_scene(world: World) -> fm.SceneUpdate:
    """The real world now: tables, pedestals, every block at its pose, both arms."""
    from robot import scene

    time = world.time
    entities = _furniture(time, pedestals=True)
    for label in sorted(world.blocks):
        pos, quat = world.sim.getBasePositionAndOrientation(world.blocks[label])
        entities.append(block_entity(label, pos, quat, scene.BLOCK_SIZE, time, label_color(label)))
    for arm in sorted(world.arms):
        entities.append(_arm_entity(world.sim, arm, world.arms[arm], time))
    return _snapshot(entities, time)


def minds_eye_scene(eye: MindsEye, time: float) -> fm.SceneUpdate:
    """The spatial node's mind's eye: the blocks it believes in where it believes them,
    and each held block in its hand (``held_<label>``)."""
    from robot import scene

    entities = _furniture(time, pedestals=False)
    for label in sorted(eye.blocks):
        pos, quat = eye.sim.getBasePositionAndOrientation(eye.blocks[label])
        entities.append(block_entity(label, pos, quat, scene.BLOCK_SIZE, time, label_color(label)))
    for arm in sorted(eye.ghosts):
        label = eye.held.get(arm)
        if label is None:
            continue
        pos, quat = eye.sim.getBasePositionAndOrientation(eye.ghosts[arm])
        entities.append(
            block_entity(
                label, pos, quat, scene.BLOCK_SIZE, time, label_color(label), prefix="held"
            )
        )
    return _snapshot(entities, time)


def camera_image(frame: Frame, quality: int = JPEG_QUALITY) -> fm.CompressedImage:
    """A wrist camera's frame as a JPEG, frame id ``<arm>_camera``."""
    import cv2

    ok, data = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"cannot encode the {frame.arm} camera's image as JPEG")
    return fm.CompressedImage(
        timestamp=timestamp(frame.time),
        frame_id=f"{frame.arm}_camera",
        data=data.tobytes(),
        format="jpeg",
    )


def detection_annotations(
    detections: Iterable[Detection], spec: CameraSpec, pose: CameraPose, time: float
) -> fm.ImageAnnotations:
    """Each detection as its top face's outline, projected into the image from where
    vision placed the block (so a wrong position shows as a misdrawn square), and its
    label with the stack level it was snapped to."""
    import numpy as np

    from robot import scene

    stamp = timestamp(time)
    detections = list(detections)
    if not detections:
        return fm.ImageAnnotations()
    half = scene.BLOCK_SIZE / 2
    square = ((-half, -half), (half, -half), (half, half), (-half, half))
    corners = []
    for d in detections:
        x, y, z = d.position
        c, s = math.cos(d.yaw), math.sin(d.yaw)
        corners += [(x + c * dx - s * dy, y + s * dx + c * dy, z + half) for dx, dy in square]
    pixels = pose.project(spec, np.array(corners)).tolist()  # (one projection for all)
    outlines, texts = [], []
    for k, d in enumerate(detections):
        face = pixels[4 * k : 4 * k + 4]
        outlines.append(
            fm.PointsAnnotation(
                timestamp=stamp,
                type=fm.PointsAnnotationType.LineLoop,
                points=[fm.Point2(x=u, y=v) for u, v in face],
                outline_color=_DETECTION,
                thickness=2.0,
            )
        )
        level = "?" if d.level is None else str(d.level)
        u, v = min(p[0] for p in face), min(p[1] for p in face) - 14.0  # (above the face)
        texts.append(
            fm.TextAnnotation(
                timestamp=stamp,
                position=fm.Point2(x=u, y=max(0.0, v)),
                text=f"{d.label.upper()} L{level}",
                font_size=12.0,
                text_color=_DETECTION,
                background_color=_LABEL_BG,
            )
        )
    return fm.ImageAnnotations(points=outlines, texts=texts)


# ---------------------------------------------------------------- the symbolic world

SYMBOLIC_TABLE = (0.3, 0.3, 0.4)
"""Size of a table in the symbolic world's schematic scene, metres."""
SYMBOLIC_BLOCK = 0.06
SYMBOLIC_GAP = 0.4
"""Distance between table centres along y."""


def symbolic_scene(world: BlocksWorld) -> fm.SceneUpdate:
    """The symbolic world as a schematic: its tables in a row (the first on the
    left), each stack a column of cubes on its table, a held block above its arm,
    an arm's running action written over it."""
    time = world.time
    tables = world.kind.tables
    sx, sy, sz = SYMBOLIC_TABLE
    centre = {t: (0.5, SYMBOLIC_GAP * ((len(tables) - 1) / 2 - i)) for i, t in enumerate(tables)}
    entities = []
    for table, (cx, cy) in centre.items():
        label = fm.TextPrimitive(
            pose=_pose((cx - sx / 2, cy, sz + 0.02)),
            billboard=True,
            font_size=0.035,
            color=_BLACK,
            text=table,
        )
        entities.append(
            fm.SceneEntity(
                timestamp=timestamp(time),
                frame_id=FRAME,
                id=table,
                cubes=[_box((cx, cy, sz / 2), (sx, sy, sz), _TABLE)],
                texts=[label],
            )
        )
    step = SYMBOLIC_BLOCK * 1.4
    for table, stacks in world.stacks().items():
        cx, cy = centre[table]
        for k, stack in enumerate(stacks):
            y = cy + step * ((len(stacks) - 1) / 2 - k)
            for level, label in enumerate(reversed(stack)):  # (stacks are top first)
                z = sz + SYMBOLIC_BLOCK * (level + 0.5)
                entities.append(
                    block_entity(
                        label,
                        (cx, y, z),
                        (0.0, 0.0, 0.0, 1.0),
                        SYMBOLIC_BLOCK,
                        time,
                        _symbolic_color(label),
                    )
                )
    arms = world.kind.arms
    running = world.running()
    for i, arm in enumerate(arms):
        y = SYMBOLIC_GAP * ((len(arms) - 1) / 2 - i) * (len(tables) - 1) / max(1, len(arms))
        hand = (0.1, y, sz + 0.35)
        texts = [
            fm.TextPrimitive(
                pose=_pose((hand[0], y, hand[2] + 0.08)),
                billboard=True,
                font_size=0.03,
                color=_BLACK,
                text=f"{arm}: {_running_text(running.get(arm))}",
            )
        ]
        entities.append(
            fm.SceneEntity(
                timestamp=timestamp(time),
                frame_id=FRAME,
                id=f"{arm}_arm",
                cubes=[_box(hand, (0.05, 0.12, 0.04), _HAND)],
                texts=texts,
            )
        )
        held = world.holding(arm)
        if held is not None:
            below = (hand[0], y, hand[2] - 0.02 - SYMBOLIC_BLOCK / 2)
            entities.append(
                block_entity(
                    held,
                    below,
                    (0.0, 0.0, 0.0, 1.0),
                    SYMBOLIC_BLOCK,
                    time,
                    _symbolic_color(held),
                    prefix="held",
                )
            )
    return _snapshot(entities, time)


def _running_text(action: object) -> str:
    if action is None:
        return "idle"
    from trlang.terms import format_term

    return format_term(action)


def _symbolic_color(label: str) -> fm.Color:
    """A hue per letter (the symbolic world does not need the robot's labels module)."""
    hue = ((ord(label[0]) - ord("a")) * 0.6180339887498949) % 1.0 if label else 0.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.8, 0.85)
    return fm.Color(r=r, g=g, b=b, a=1.0)
