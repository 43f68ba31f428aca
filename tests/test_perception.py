"""Active perception and safe motion in the spatial node (issue 19, items 1 and 4).

A block seen above the table with nothing believed under it is evidence of blocks
below: the mind's eye holds the gap as unknown (the TR node is told nothing of
that stack), and the spatial node takes the block off to look under it. The arms
travel over the highest stack believed in, and over any stack while a table is
still unsurveyed.
"""

from __future__ import annotations

import math

import pytest

from robot import scene
from robot.controller import TRAVEL_Z
from robot.spatial import (
    CLEARANCE,
    MISS_LIMIT,
    SAFE_Z,
    SPOT_GAP,
    MindsEye,
    _peeks_to_start,
    free_spot,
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
    assert free_spot(eye, "right_table") == pytest.approx(RIGHT)  # (the centre, else)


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
