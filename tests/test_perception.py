"""Active perception and safe motion in the spatial node (issue 19, items 1 and 4).

A block seen above the table with nothing believed under it is evidence of blocks
below: the mind's eye holds the gap as unknown (the TR node is told nothing of
that stack), and the spatial node takes the block off to look under it. The arms
travel over the highest stack believed in, and over any stack while a table is
still unsurveyed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot import grasp, scene, vision
from robot.camera import CameraSpec
from robot.controller import GRASP_OFFSET, TRAVEL_Z
from robot.kinematics import ArmModel
from robot.spatial import (
    ARMS,
    CLEARANCE,
    FINGER_ROOM,
    MISS_LIMIT,
    SAFE_Z,
    SPOT_GAP,
    SURVEY_Z,
    TIGHT_GAP,
    Job,
    MindsEye,
    _obstacles,
    _peek_putdown,
    _peeks_to_start,
    free_spot,
    lost_blocks,
    support_of,
)
from tests.test_spatial import _eye, _rig, _run

RIGHT = scene.TABLES["right_table"].centre
SHARED = scene.TABLES["shared_table"].centre


@pytest.fixture
def eye():
    eye = MindsEye(survey=False)
    yield eye
    eye.close()


def test_a_block_seen_on_an_unknown_support_is_not_told_until_its_support_is(eye) -> None:
    x, y = RIGHT
    eye.place("x", (x, y, scene.level_z(3)), 0.0)
    eye.place("b", (x + 0.1, y, scene.level_z(1)), 0.0)
    assert eye.anchored == {"x"}
    assert eye.facts() == [("on", "b", "right_table")]  # not on(x, right_table)
    eye.place("y", (x, y, scene.level_z(2)), 0.0)
    assert eye.facts() == [("on", "b", "right_table")]  # y's support is unknown too
    eye.place("z", (x, y, scene.level_z(1)), 0.0)
    eye.step()
    assert not eye.anchored
    assert eye.facts() == [
        ("on", "b", "right_table"),
        ("on", "x", "y"),
        ("on", "y", "z"),
        ("on", "z", "right_table"),
    ]


def test_a_peek_goes_to_the_arm_of_the_stacks_table(eye) -> None:
    x, y = RIGHT
    eye.place("x", (x, y, scene.level_z(3)), 0.0)
    peeks = _peeks_to_start(eye)
    assert list(peeks) == ["right"]
    job = peeks["right"]
    assert job.command == ("peek", "right", "x")
    assert job.goal is not None and job.goal[0] == "pickup"
    assert job.goal[3] == pytest.approx(scene.level_z(3), abs=0.005)


def test_a_shared_stack_is_peeked_by_the_arm_with_the_emptier_table(eye) -> None:
    x, y = SHARED
    lx, ly = scene.TABLES["left_table"].centre
    eye.place("a", (lx, ly, scene.level_z(1)), 0.0)
    eye.place("s", (x, y, scene.level_z(4)), 0.0)
    assert list(_peeks_to_start(eye)) == ["right"]


def test_travel_height_clears_the_highest_believed_stack(eye) -> None:
    assert eye.travel_height() == TRAVEL_Z
    x, y = SHARED
    for level, label in enumerate("abcdef", start=1):
        eye.place(label, (x, y, scene.level_z(level)), 0.0)
    top = scene.level_z(6) + scene.BLOCK_SIZE / 2
    assert eye.travel_height() == pytest.approx(top + CLEARANCE, abs=0.005)
    assert eye.travel_height() > TRAVEL_Z
    surveying = MindsEye(survey=True)
    try:
        assert surveying.travel_height() == SAFE_Z > top
    finally:
        surveying.close()


def test_a_put_down_spot_keeps_off_a_stack_not_yet_known(eye) -> None:
    x, y = RIGHT
    column = (x, y, scene.level_z(3))
    spot = free_spot(eye, "right_table", avoid=(column,))
    assert spot is not None
    assert math.hypot(spot[0] - x, spot[1] - y) >= SPOT_GAP
    assert free_spot(eye, "right_table")[:2] == pytest.approx(RIGHT)  # (the centre, else)


def test_a_put_down_spot_leaves_the_hand_room_at_its_yaw(eye) -> None:
    """five_high with yawed stacks, seed 2: j put at the right table's centre, then i
    (hand yaw 0.37) taken off the rest of its stack. The spot first chosen, 11.6 cm
    from the stack, left the 21 cm hand no yaw clear of both; lowered there, the hand
    swept the three blocks under i to the floor."""
    x, y = RIGHT
    eye.place("j", (x, y, scene.level_z(1)), 0.0)
    column = (0.427, -0.402, scene.level_z(4) + scene.BLOCK_SIZE / 2)
    spot = free_spot(eye, "right_table", skip=("i",), avoid=(column,), yaw=0.367, strict=True)
    assert spot is not None
    at = (spot[0], spot[1], scene.level_z(1) - GRASP_OFFSET)
    obstacles = [*_obstacles(eye, ("i",)), column]
    assert grasp.clearance(spot[2], at, obstacles) >= 0.0  # at the yaw it is put down at


def test_a_put_down_on_a_full_table_passes_over_lone_blocks_not_stacks(eye) -> None:
    """one_two_towers: six blocks on the one arm's table; no spot left the 21 cm hand
    clear of every block, and the program's put-down was refused until the stall. The
    hand's underside passes 9 mm over a lone block: a spot clear of the stacks will do."""
    layout = {
        "a": (0.44, 0.48, scene.level_z(1)),
        "b": (0.44, 0.48, scene.level_z(2)),
        "c": (0.525, 0.379, scene.level_z(1)),
        "d": (0.566, 0.474, scene.level_z(1)),
        "f": (0.417, 0.333, scene.level_z(1)),
    }
    for label, pos in layout.items():
        eye.place(label, pos, 0.0)
    eye.step(200)
    assert free_spot(eye, "left_table", skip=("e",), yaw=0.2, strict=True) is None
    spot = free_spot(eye, "left_table", skip=("e",), yaw=0.2)
    assert spot is not None
    x, y, hand = spot
    assert min(math.hypot(x - bx, y - by) for bx, by, _ in layout.values()) >= TIGHT_GAP
    at = (x, y, scene.level_z(1) - GRASP_OFFSET)
    stack = [(0.44, 0.48, scene.level_z(2) + scene.BLOCK_SIZE / 2)]
    assert grasp.clearance(hand, at, stack) >= FINGER_ROOM
    lone_top = scene.level_z(1) + scene.BLOCK_SIZE / 2
    assert at[2] + grasp.HAND_BOTTOM - lone_top > 0.008  # the hand's underside over them


def test_a_peek_on_a_full_table_stacks_its_block_on_a_known_one(eye) -> None:
    """five_high with yawed stacks, seed 2: the left table full of the blocks already
    peeked, b was put back where it was, on a, unseen: the same peek again, 20 times
    until the stall. On a full table a peek puts its block on a block it knows."""
    (x0, x1), (y0, y1) = scene.TABLES["left_table"].block_region()
    grid = [(x, y) for x in np.linspace(x0, x1, 3) for y in np.linspace(y0, y1, 3)]
    stack_at = grid.pop(4)  # the centre: the stack being peeked
    for label, (x, y) in zip("cdefghij", grid, strict=True):
        eye.place(label, (float(x), float(y), scene.level_z(1)), 0.0)
    at = (float(stack_at[0]), float(stack_at[1]), scene.level_z(2))
    column = (at[0], at[1], at[2] + scene.BLOCK_SIZE / 2)
    assert free_spot(eye, "left_table", skip=("b",), avoid=(column,)) is None
    job = Job(("peek", "left", "b"), None, "place", at=at)
    goal = _peek_putdown(eye, "left", job)
    assert goal[0] == "putdown"
    assert goal[3] == pytest.approx(scene.level_z(2))  # on a block, not back on the stack
    assert math.hypot(goal[1] - at[0], goal[2] - at[1]) > scene.BLOCK_SIZE
    assert support_of("b", {**eye.positions(), "b": goal[1:4]}) in set("cdefghij")


def test_a_stall_names_the_goal_blocks_the_tr_node_is_not_told_of(eye) -> None:
    x, y = RIGHT
    eye.place("g", (0.1, 0.35, scene.BLOCK_SIZE / 2), 0.0)
    eye.fallen.add("g")
    eye.place("x", (x, y, scene.level_z(3)), 0.0)  # on something not yet seen
    eye.place("j", (x + 0.1, y, scene.level_z(1)), 0.0)
    assert lost_blocks(eye, ["j"]) is None
    assert lost_blocks(eye, ["f", "g", "h", "j", "x"]) == (
        "the mind's eye has g on the floor, where no arm reaches; x on something not yet "
        "identified; f, h in no camera's view"
    )
    told = [fact for fact in eye.facts() if fact[1] != "j"]  # (a one-arm world's percepts)
    assert lost_blocks(eye, ["j"], told) == (
        "the mind's eye has j on a table the program does not know"
    )


@pytest.mark.parametrize("arm", ARMS)
def test_the_first_survey_sees_a_six_high_stack_anywhere_on_the_table(arm) -> None:
    """shared_start under pixel noise, seed 3: looking from ``SAFE_Z``, the top face of
    the 6-high stack 7.5 cm off the shared table's centre touched the image's border
    (a face half out of view is not in view) and was never seen: the run stalled."""
    spec = CameraSpec()
    model = ArmModel(scene.ARM_BASES[arm])
    try:
        tables = [scene.HOME_TABLE[arm]] + (["shared_table"] if arm == "left" else [])
        for name in tables:
            cx, cy = scene.TABLES[name].centre
            joints = model.ik((cx, cy, SURVEY_Z), 0.0)
            assert np.linalg.norm(model.grasp_point(joints) - (cx, cy, SURVEY_Z)) < 0.005
            camera = model.camera(joints)
            (x0, x1), (y0, y1) = scene.TABLES[name].block_region()
            h = scene.BLOCK_SIZE / 2
            top = scene.level_z(6) + h
            for x, y in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
                face = [(x + dx, y + dy, top) for dx in (-h, h) for dy in (-h, h)]
                u, v = camera.project(spec, np.array(face)).T
                margin = 2.0  # vision drops a face whose blob touches the border
                assert margin < u.min() and u.max() < spec.width - margin, (name, x, y)
                assert margin < v.min() and v.max() < spec.height - margin, (name, x, y)
            bottom = [(cx - h, cy, scene.TABLE_TOP + 2 * h), (cx + h, cy, scene.TABLE_TOP + 2 * h)]
            u, v = camera.project(spec, np.array(bottom)).T
            side = math.hypot(u[1] - u[0], v[1] - v[0])
            assert side > 1.5 * vision.MIN_SIDE_PX  # a face on the table, still large enough
    finally:
        model.close()


def test_the_robot_looks_under_a_stack_before_telling_the_tr_node() -> None:
    """A 2-high stack on the right table, seen from above: its top alone is visible.
    With no command from the TR node, the right arm takes the top block off until the
    bottom one is seen; the mind's eye then holds both, each where it really is, and
    the facts never said a block stood on the table when it did not. (The same goes on
    down a taller stack: the slow tests run 3-, 5- and 6-high ones.)"""
    x, y = RIGHT
    rig, spatial, _ = _rig([("z", (x, y, scene.level_z(1))), ("x", (x, y, scene.level_z(2)))])
    wrong: list[str] = []

    def record(eye: MindsEye) -> bool:
        real = {b: rig.world.block_pose(b)[0] for b in rig.world.blocks}
        for fact in eye.facts():
            if fact[0] == "on" and support_of(fact[1], real) not in (None, fact[2]):
                wrong.append(f"{rig.world.time:.2f}: told {fact}")
        return set(eye.blocks) == {"x", "z"} and not any(eye.peeks.values())

    with rig:
        try:
            _run(rig, 30.0, until=record)
            eye = _eye(rig)
            assert set(eye.blocks) == {"x", "z"}
            assert eye.peeked == 1
            for label in "xz":
                assert math.dist(eye.pose(label)[0], rig.world.block_pose(label)[0]) < 0.01
            assert wrong == []
            assert eye.facts() == [("on", "x", "right_table"), ("on", "z", "right_table")]
        finally:
            spatial.close()


def test_a_hand_over_a_block_is_occlusion_not_absence() -> None:
    """A hand held between the right camera and a block for 2 s (many times the
    updates after which a block in plain view that is not seen is removed): the depth
    image shows it nearer than the block, so the block stays believed; once the hand
    is gone, a block the person takes away is removed as before."""
    x, y = RIGHT
    rig, spatial, _ = _rig([("k", (x, y, scene.level_z(1)))])
    with rig:
        try:
            _run(rig, 4.0, until=lambda eye: not any(eye.survey.values()))
            _run(rig, 1.0)
            assert "k" in _eye(rig).blocks
            hand = rig.world.add_occluder((x, y, scene.TABLE_TOP + 0.15))
            _run(rig, 2.0)
            eye = _eye(rig)
            assert "k" in eye.blocks, "occluded by the hand, yet removed"
            assert eye.facts() == [("on", "k", "right_table")]
            rig.world.remove_occluder(hand)
            rig.world.remove_block("k")
            _run(rig, 0.05 * (MISS_LIMIT + 6))
            assert "k" not in _eye(rig).blocks
        finally:
            spatial.close()


def test_a_block_moved_to_and_within_the_shared_table_is_found_again(monkeypatch) -> None:
    """Keeping track (item 2): a block the person takes from the left table to the
    shared table, which no arm's home overlooks, is missed at the left table, so an idle
    arm looks for it at the others; and a table nothing has looked at for a while is
    looked at again, so a block moved within the shared table is found where it went."""
    import robot.spatial

    monkeypatch.setattr(robot.spatial, "STALE_AFTER", 80)
    lx, ly = scene.TABLES["left_table"].centre
    sx, sy = SHARED
    rig, spatial, _ = _rig([("k", (lx, ly, scene.level_z(1)))])
    with rig:
        try:
            _run(rig, 4.0, until=lambda eye: not any(eye.survey.values()))
            _run(rig, 2.0)
            assert _eye(rig).facts() == [("on", "k", "left_table")]
            rig.world.move_block("k", (sx + 0.05, sy, scene.level_z(1) + 0.001), 0.0)
            _run(rig, 8.0, until=lambda eye: eye.facts() == [("on", "k", "shared_table")])
            eye = _eye(rig)
            assert eye.facts() == [("on", "k", "shared_table")]
            assert math.dist(eye.pose("k")[0], rig.world.block_pose("k")[0]) < 0.01
            _run(rig, 3.0, until=lambda eye: not any(eye.looks.values()))
            rig.world.move_block("k", (sx - 0.05, sy - 0.04, scene.level_z(1) + 0.001), 0.0)

            def found(eye: MindsEye) -> bool:
                return math.dist(eye.pose("k")[0], rig.world.block_pose("k")[0]) < 0.01

            _run(rig, 12.0, until=lambda eye: "k" in eye.blocks and found(eye))
            assert "k" in _eye(rig).blocks and found(_eye(rig))
        finally:
            spatial.close()


def test_a_block_knocked_to_the_floor_is_noticed_and_not_told() -> None:
    """A block that falls off the left table is seen where it lies, on the floor: the
    mind's eye follows it there, says so, and tells the TR node nothing of it (the
    floor is no table, and no arm reaches it)."""
    lx, ly = scene.TABLES["left_table"].centre
    rig, spatial, _ = _rig([("k", (lx, ly, scene.level_z(1))), ("m", (lx - 0.06, ly, 0.43))])
    with rig:
        try:
            _run(rig, 4.0, until=lambda eye: not any(eye.survey.values()))
            _run(rig, 1.0)
            assert _eye(rig).facts() == [("on", "k", "left_table"), ("on", "m", "left_table")]
            floor = (lx, ly - 0.21, scene.BLOCK_SIZE / 2 + 0.001)  # (between two tables)
            rig.world.move_block("k", floor, 0.0)
            _run(rig, 3.0, until=lambda eye: "k" in eye.fallen)
            eye = _eye(rig)
            assert "k" in eye.fallen
            assert eye.facts() == [("on", "m", "left_table")]
            assert eye.pose("k")[0][2] < scene.TABLE_TOP
        finally:
            spatial.close()
