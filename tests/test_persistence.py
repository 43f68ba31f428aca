"""Visual persistence: a hand passing in front of the camera for a moment does not
take a block out of the controller's belief; a block gone for longer is forgotten."""

from __future__ import annotations

import math

import pytest

from robot import scene
from robot.belief import PERSISTENCE_MAX
from robot.controller import report_sensing
from robot.person import AddBlock, MoveBlock, PassHand, Person, RemoveBlock
from robot.rig import Rig
from robot.sequencer import Sequencer, goal_parameters, status_sensing
from robot.world import World
from trlang.runtime.hierarchy import Connection

X, Y = 0.52, 0.40  # on the left table, in view of the left camera at home
T0 = 1.2  # by then the left arm is home and has looked for a while


def _rig(events) -> Rig:
    world = World(actors=[Person(events)])
    world.add_block("a", (X, Y, scene.level_z(1)), 0.3)
    seq = Sequencer({"left": [("home",)], "right": []})
    conns = [
        Connection(f"{arm}_controller", seq.name, status_sensing(arm), goal_parameters(arm))
        for arm in ("left", "right")
    ]
    return Rig(world, [seq], conns)


def _persistence_until(rig: Rig, until: float) -> list[tuple[float, int]]:
    """(time, persistence of block a) after each update, 0 when not in the belief."""
    trace = []
    while rig.world.time < until - 1e-9:
        rig.update()
        s = rig.belief("left").block("a")
        trace.append((rig.world.time, s.persistence if s else 0))
    return trace


def test_only_blocks_at_full_persistence_are_reported() -> None:
    with _rig([_hand(T0, 0.1)]) as rig:
        _persistence_until(rig, T0 + 0.1)
        b = rig.belief("left")
        assert 0 < b.block("a").persistence < PERSISTENCE_MAX
        (report,) = report_sensing("left")(b)
        assert report.blocks == ()


def _hand(start: float, duration: float) -> PassHand:
    over = (X, Y, scene.TABLE_TOP + 0.15)
    return PassHand(start, over, over, duration)


def test_block_is_seen_and_reported_at_full_persistence() -> None:
    with _rig([]) as rig:
        trace = _persistence_until(rig, T0)
        assert trace[-1][1] == PERSISTENCE_MAX
        (report,) = report_sensing("left")(rig.belief("left"))
        (seen,) = report.blocks
        assert seen.label == "a"
        assert abs(seen.x - X) < 0.003 and abs(seen.y - Y) < 0.003
        assert abs(seen.z - scene.level_z(1)) < 0.003


@pytest.mark.parametrize("duration", [0.05, 0.10, 0.15])
def test_hand_passing_for_a_moment_keeps_the_block(duration: float) -> None:
    with _rig([_hand(T0, duration)]) as rig:
        trace = _persistence_until(rig, T0 + 1.0)
        during = [p for t, p in trace if T0 <= t <= T0 + duration + 0.1]
        assert min(during) < PERSISTENCE_MAX, "the hand should have hidden the block"
        assert min(p for t, p in trace if t >= T0 - 0.5) >= 1, "the block left the belief"
        assert trace[-1][1] == PERSISTENCE_MAX


def test_hand_held_longer_than_a_blink_removes_then_returns_the_block() -> None:
    with _rig([_hand(T0, 0.5)]) as rig:
        trace = _persistence_until(rig, T0 + 1.2)
        assert any(p == 0 for t, p in trace if T0 < t < T0 + 0.55)
        assert trace[-1][1] == PERSISTENCE_MAX


def test_removed_block_is_forgotten() -> None:
    with _rig([RemoveBlock(T0, "a")]) as rig:
        trace = _persistence_until(rig, T0 + 0.6)
        gone = [t for t, p in trace if t > T0 and p == 0]
        assert gone, "a block removed should leave the belief"
        # The first frame without it is rendered one period after the removal, and
        # each frame costs one unit of persistence: 4 frames later it is gone.
        assert gone[0] <= T0 + (PERSISTENCE_MAX + 1) * rig.world.control_dt + 1e-6
        assert all(p == 0 for t, p in trace if t >= gone[0])


def test_block_put_down_or_moved_by_the_person_is_seen_where_it_is() -> None:
    there = (X - 0.06, Y + 0.05, scene.level_z(1))
    events = [
        AddBlock(T0, "t", there, 0.5),
        MoveBlock(T0 + 0.5, "a", (X + 0.05, Y - 0.05, scene.level_z(1))),
    ]
    with _rig(events) as rig:
        trace = _persistence_until(rig, T0 + 0.45)
        t = rig.belief("left").block("t")
        assert t is not None and t.persistence == PERSISTENCE_MAX
        assert math.dist(t.position, there) < 0.003
        _persistence_until(rig, T0 + 0.8)
        a = rig.belief("left").block("a")
        assert math.dist(a.position, (X + 0.05, Y - 0.05, scene.level_z(1))) < 0.003
        assert [p for _, p in trace][-1] == PERSISTENCE_MAX
