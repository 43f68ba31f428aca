"""Rendering only what is needed (issue 20), each shortcut against what it replaces:
a wrist camera renders only when its controller asks and its scene has moved, the
mind's eye steps only while something in it changed, and ``should_see`` reads each
block once. The pictures of a run: H.264 video, the rule in full, a status line."""

from __future__ import annotations

import io
import math

import cv2
import numpy as np
import pytest

from robot import camera, labels, scene, vision
from robot.belief import ControllerBelief
from robot.controller import Look, Mark, Move, needs_image
from robot.kinematics import ArmModel
from robot.spatial import MindsEye, _segments_hit_boxes, support_of
from robot.world import RENDER_TOLERANCE, CameraCommand, JointCommand, World

HOME = (*scene.TABLES["left_table"].centre, scene.TABLE_TOP + 0.30)


@pytest.fixture(scope="module")
def world_at_home():
    """A world with the left arm still over its table, three blocks under its camera."""
    world = World()
    cx, cy = scene.TABLES["left_table"].centre
    for i, label in enumerate("abc"):
        world.add_block(label, (cx - 0.06 + 0.06 * i, cy + 0.03, scene.level_z(1)), 0.2 * i)
    world.add_block("z", (0.5, -0.42, scene.level_z(1)))  # on the right table: out of view
    model = ArmModel(scene.ARM_BASES["left"])
    world.apply([JointCommand("left", model.ik(HOME, 0.0))])
    model.close()
    for _ in range(40):
        world.advance()
    yield world
    world.close()


def test_a_camera_renders_again_only_when_its_scene_moved(world_at_home) -> None:
    world = world_at_home
    first = world.frame("left").image
    rendered = world.renders
    world.advance()
    again = world.frame("left").image
    assert again is first and world.renders == rendered  # nothing moved: the same image
    world.move_block("z", (0.52, -0.40, scene.level_z(1)))  # out of this camera's view
    world.advance()
    assert world.frame("left").image is first and world.renders == rendered
    world.move_block("b", (0.50, 0.50, scene.level_z(1)), 0.3)  # in view, clear of a and c
    world.advance()
    moved = world.frame("left").image
    assert world.renders == rendered + 1 and not np.array_equal(moved, first)
    # what it shows is what a new render shows
    world._last_image.clear()
    assert np.array_equal(world.frame("left").image, moved)


def test_a_move_within_the_render_tolerance_reuses_an_image_vision_cannot_tell_apart(
    world_at_home,
) -> None:
    """``RENDER_TOLERANCE``: a block in view moved by less than it leaves the image as it
    was (the arm's settling, microns, had been a sixth of the demo's renders); a fresh
    render there finds the same blocks within a tenth of a millimetre."""
    world = world_at_home
    spec = world.spec
    pose = world.hand_camera("left")
    first = world.frame("left").image
    rendered = world.renders
    (x, y, z), yaw = world.block_pose("c")
    body = world.blocks["c"]
    quat = world.sim.getBasePositionAndOrientation(body)[1]  # (as it rests, tilt and all)
    step = 0.8 * RENDER_TOLERANCE
    world.sim.resetBasePositionAndOrientation(body, (x + step, y, z), quat)
    assert world.frame("left").image is first and world.renders == rendered
    world._last_image.clear()
    fresh = world.frame("left").image
    cached = {d.label: d for d in vision.detect(first, spec, pose)}
    found = {d.label: d for d in vision.detect(fresh, spec, pose)}
    assert set(found) == set(cached) == {"a", "b", "c"}
    for label, d in found.items():
        assert math.dist(d.position, cached[label].position) < 1e-4
        assert abs(d.yaw - cached[label].yaw) < math.radians(0.1)
    world.move_block("c", (x + 3 * RENDER_TOLERANCE, y, z), yaw)  # beyond it: a new render
    before = world.renders
    world.frame("left")
    assert world.renders == before + 1
    world.move_block("c", (x, y, z), yaw)


def test_a_camera_asked_for_no_image_gives_none(world_at_home) -> None:
    world = world_at_home
    world.apply([CameraCommand("left", None)])
    rendered = world.renders
    frame = world.frame("left")
    assert frame.image is None and frame.spec is None and world.renders == rendered
    assert len(frame.joints) == 7  # the arm's sensors still report
    world.apply([CameraCommand("left", world.spec)])
    assert world.frame("left").image is not None


def _belief(**changes) -> ControllerBelief:
    return ControllerBelief(arm=HOME, yaw=0.0).with_(**changes)


def _move_to(position) -> frozenset:
    return frozenset({Move(position, 0.0, (0.0,) * 7), Mark(None, "busy")})


def test_a_controller_looks_unless_it_moves_with_a_block_in_its_hand() -> None:
    x, y, z = HOME
    still = _move_to(HOME)
    away = _move_to((x, y - 0.05, z))
    carrying = _belief(gripper=True, closed=True)
    assert needs_image(("home",), _belief(), still)  # at a look pose
    assert needs_image(("home",), _belief(), frozenset({Mark(("home",), "done")}))
    assert needs_image(("home",), carrying, still)
    assert needs_image(("home",), _belief(), away)  # empty-handed over the tables
    pick = ("pickup", x, y - 0.3, scene.level_z(1))
    assert needs_image(pick, _belief(), away)  # on its way to it, and servoing
    assert not needs_image(pick, carrying, away)  # lifting it
    assert not needs_image(pick, _belief(closed=True), away)  # closing on it
    assert needs_image(pick, carrying, still)  # lifted, holding still
    place = ("putdown", x + 0.01, y, scene.level_z(2), 0.0)
    assert not needs_image(place, carrying, away)  # taking it there, lowering it
    assert needs_image(place[:4], carrying, away)  # the hand's yaw from what is in view
    assert needs_image(place, _belief(released=True), away)  # let go: backing off


def test_a_controller_in_transit_is_blind_and_says_so() -> None:
    from robot.controller import ControllerNode
    from robot.world import Frame

    node = ControllerNode("left")
    try:
        b = _belief()
        seen = vision.Detection("a", (0.5, 0.4, scene.level_z(1)), 0.0, 1, (1.0, 1.0), 30.0, 1.0)
        b = b.with_(blocks=tuple(_sight(seen, p) for p in (4,)))
        blind = Frame("left", 1.0, None, b.joints, (0.02, 0.02), (0, 0), (0,) * 7, (0, 0, -10))
        after = node.observation_update(frozenset({blind}), b)
        assert not after.looking
        assert [s.persistence for s in after.blocks] == [3]  # fades as if out of view
        assert not after.reported()
        actions = node.select_policy(frozenset({("home",)}))(after)
        assert any(isinstance(a, Look) for a in actions)
    finally:
        node.close()


def test_a_travelling_camera_takes_every_other_frame_and_what_it_saw_stands() -> None:
    """Moving high with its hand empty, the controller asks for every other image; on
    the frame between, its sightings stay as they were (a blind carry fades them)."""
    from robot.controller import ControllerNode
    from robot.world import Frame

    node = ControllerNode("left")
    try:
        seen = vision.Detection("a", (0.5, 0.4, scene.level_z(1)), 0.0, 1, (1.0, 1.0), 30.0, 1.0)
        b = node.initial_belief().with_(blocks=(_sight(seen, 4),))
        x, y, z = b.arm
        policy = node.select_policy(frozenset({("look", x, y - 0.3)}))
        looks = []
        for _ in range(4):
            actions = policy(b)
            (look,) = [a for a in actions if isinstance(a, Look)]
            looks.append(look)
            b = node.action_update(actions, b)
            if look.spec is None:  # the skipped frame: no image
                frame = Frame("left", 1.0, None, b.joints, (0.04, 0.04), (0, 0), (0,) * 7, (0,) * 3)
                after = node.observation_update(frozenset({frame}), b)
                assert after.blocks == b.blocks and after.looking and after.reported()
                b = after
        assert [look.spec is None for look in looks] == [True, False, True, False]
        assert all(look.hold for look in looks if look.spec is None)
        assert all(look.spec == node.spec for look in looks if look.spec is not None)
    finally:
        node.close()


def test_a_camera_near_the_tables_asks_for_a_smaller_image() -> None:
    """``image_spec``: full size from 0.3 m over the table tops up, three quarters
    nearer, half within 0.2 m; a controller low over its table asks for the small one."""
    from robot.camera import CameraSpec
    from robot.controller import ControllerNode, image_spec

    spec = CameraSpec()
    sizes = [image_spec(spec, h) for h in (0.10, 0.20, 0.21, 0.30, 0.31, 0.45)]
    assert [(s.width, s.height) for s in sizes] == [
        (160, 120), (160, 120), (240, 180), (240, 180), (320, 240), (320, 240)
    ]  # fmt: skip
    assert all(s.fov == spec.fov for s in sizes)
    node = ControllerNode("left")
    try:
        x, y = scene.TABLES["left_table"].centre
        low = (x, y, scene.TABLE_TOP + 0.04)
        b = node.initial_belief().with_(arm=low, joints=node.model.ik(low, 0.0))
        actions = node.select_policy(frozenset({("home",)}))(b)
        (look,) = [a for a in actions if isinstance(a, Look)]
        assert look.spec is not None and (look.spec.width, look.spec.height) == (160, 120)
    finally:
        node.close()


def _sight(d: vision.Detection, p: int):
    from robot.belief import Sighting

    return Sighting(d.label, *d.position, d.yaw, p)


def test_the_minds_eye_steps_only_while_something_changed() -> None:
    eye = MindsEye()
    try:
        eye.step()
        assert eye.steps == 0  # empty and at rest
        eye.add("a", (0.5, 0.42, scene.level_z(1) + 0.002), 0.0)
        eye.add("b", (0.5, 0.42, scene.level_z(2) + 0.004), 0.0)
        updates = 0
        while eye.restless:
            eye.step()
            updates += 1
            assert updates < 200, "never came to rest"
        assert eye.steps > 0 and support_of("b", eye.positions()) == "a"
        at_rest = eye.positions()
        eye.step()
        assert eye.positions() == at_rest and eye.steps == 12 * updates
        eye.move("b", (0.5, 0.35, scene.level_z(1) + 0.002), 0.0)
        eye.step()
        assert eye.steps == 12 * (updates + 1)
    finally:
        eye.close()


def _segment_hits_box(p, q, lo, hi) -> bool:
    """The slab test one segment and one box at a time: what ``should_see`` did before."""
    d = q - p
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if p[k] < lo[k] or p[k] > hi[k]:
                return False
            continue
        a, b = (lo[k] - p[k]) / d[k], (hi[k] - p[k]) / d[k]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
        if t0 > t1:
            return False
    return True


def test_sightlines_at_once_agree_with_one_at_a_time() -> None:
    rng = np.random.default_rng(7)
    hits = 0
    for i in range(600):
        p = rng.uniform(-1, 1, 3)
        q = rng.uniform(-1, 1, (5, 3))
        if i % 3 == 0:
            q[:, i % 2] = p[i % 2]  # parallel to a slab
        lo = rng.uniform(-1, 0.5, (3, 3))
        hi = lo + rng.uniform(0.0, 0.8, (3, 3))
        one_at_a_time = any(
            _segment_hits_box(p, t, a, b) for t in q for a, b in zip(lo, hi, strict=True)
        )
        assert _segments_hit_boxes(p, q, lo, hi) == one_at_a_time
        hits += one_at_a_time
    assert 60 < hits < 540  # both answers were tried


def test_block_sides_are_lettered_but_never_seen_as_a_top_face() -> None:
    for label in labels.LABELS:
        side = cv2.cvtColor(labels.side_image(label), cv2.COLOR_BGR2HSV)
        assert side[:, :, 1].max() < 0.6 * vision.SAT_MIN
    ink = labels.side_image("a") < 100
    assert 0.03 < ink.all(axis=2).mean() < 0.4  # the letter is there


def test_rule_text_is_the_whole_rule_as_written() -> None:
    from trlang.program import load_program

    program = load_program("programs/towers.tr")
    source = program.source.splitlines()
    rules = [r for proc in program.procs.values() for r in proc.rules]
    long = [r for r in rules if r.span.end_line > r.span.line]
    assert long, "towers.tr has a rule over several lines"
    for rule in rules:
        text = program.rule_text(rule.line)
        assert "~>" in text and "#" not in text and "\n" not in text
    text = program.rule_text(long[0].line)
    last = source[long[0].span.end_line - 1].split("#")[0].strip()
    assert text.endswith(" ".join(last.split())) and len(text) > 60
    # a comment after a rule on its last line is not part of it; a line where no
    # rule starts is given alone, without its comment
    commented = next(r for r in rules if "#" in source[r.span.end_line - 1])
    assert "#" not in program.rule_text(commented.line)
    assert program.rule_text(1) == "" and program.rule_text(len(source) + 1) == ""


def test_the_painter_draws_the_world_as_a_render_of_the_world_itself(world_at_home) -> None:
    """``video.Painter`` draws a ``capture``d scene from its own copies of the worlds (so
    that the recording's process can): pixel for pixel the world's own picture, arms,
    blocks and a person's hand included."""
    from robot import video

    world = world_at_home
    hand = world.add_occluder((0.45, 0.35, 0.62))
    eye = MindsEye()
    painter = video.Painter()
    try:
        eye.place("a", (0.5, -0.4, scene.level_z(1)), 0.3)

        class NoTasks:
            tasks: list = []

        shown = video.capture(world, eye, NoTasks(), {})
        assert {label for label, _ in shown.believed} == {"a"}
        pose = video.overview_pose()
        painter.paint(shown)
        real = camera.render(painter.world, video.VIEW, pose, (painter.floors["world"],))
        truth = camera.render(world.sim, video.VIEW, pose, (world.floor,))
        assert np.array_equal(real, truth)
        mind = camera.render(painter.mind, video.VIEW, pose, (painter.floors["mind"],))
        assert np.array_equal(mind, camera.render(eye.sim, video.VIEW, pose, (eye.floor,)))
    finally:
        painter.close()
        eye.close()
        world.remove_occluder(hand)


def test_a_recorded_video_is_h264_a_browser_plays(tmp_path) -> None:
    av = pytest.importorskip("av")
    from robot.video import Recorder

    path = tmp_path / "v.mp4"
    recorder = Recorder(path, fps=10)
    for i in range(12):
        frame = np.full((720, 1280, 3), 40 + 15 * i, np.uint8)
        cv2.putText(frame, str(i), (600, 400), 0, 4, (0, 0, 255), 6)
        recorder.add(frame)
    recorder.close()
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert stream.codec_context.codec_tag == "avc1"
        assert stream.codec_context.pix_fmt == "yuv420p"
        decoded = [f.to_ndarray(format="bgr24") for f in container.decode(stream)]
    assert len(decoded) == 12 and decoded[0].shape == (720, 1280, 3)
    assert abs(float(decoded[5].mean()) - float(decoded[0].mean())) > 40  # frames differ


def test_status_line_stays_on_one_terminal_line_and_quiet_says_nothing() -> None:
    from robot.pybullet_run import _Progress
    from trlang.program import load_program

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    program = load_program("programs/towers.tr")
    term = Terminal()
    progress = _Progress(program, term, quiet=False)
    progress.shown = len("a status line")
    term.write("a status line")
    progress.write("[   1.00] an event")
    assert term.getvalue().endswith("\r" + " " * 13 + "\r[   1.00] an event\n")
    quiet = io.StringIO()
    silent = _Progress(program, quiet, quiet=True)
    silent.write("anything")
    silent.clear()
    assert quiet.getvalue() == "" and not silent.live
    assert math.isfinite(progress.wall0)
