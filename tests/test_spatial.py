"""The spatial node's object permanence, on the real controllers and cameras.

Each test builds the world, both controllers and the spatial node (no TR node:
the tests play it, commanding the spatial node as the TR node would) and
checks what the mind's eye believes.
"""

from __future__ import annotations

import math

from robot import scene
from robot.controller import report_sensing
from robot.rig import Rig
from robot.spatial import ARMS, MISS_LIMIT, MindsEye, SpatialNode, arm_goals, support_of
from robot.world import World
from trlang.runtime.hierarchy import Connection, Node, Policy

LEFT = scene.TABLES["left_table"].centre


class Commander(Node[None, tuple, None, object]):
    """Stands in for the TR node: sends ``commands`` (mutable) each update."""

    def __init__(self) -> None:
        super().__init__("tr")
        self.commands: set[tuple] = set()

    def initial_belief(self) -> None:
        return None

    def initial_policy(self) -> Policy:
        return lambda _: frozenset(self.commands)


def _rig(
    blocks: list[tuple[str, tuple[float, float, float]]],
) -> tuple[Rig, SpatialNode, Commander]:
    world = World()
    for label, pos in blocks:
        world.add_block(label, pos, 0.0)
    world.settle(0.2)
    spatial = SpatialNode(world.spec)
    tr = Commander()
    conns = [
        Connection(f"{arm}_controller", spatial.name, report_sensing(arm), arm_goals(arm))
        for arm in ARMS
    ]
    conns.append(Connection(spatial.name, tr.name, lambda eye: frozenset(), frozenset))
    return Rig(world, [spatial, tr], conns), spatial, tr


def _run(rig: Rig, seconds: float, until=None) -> None:
    end = rig.world.time + seconds
    while rig.world.time < end:
        rig.update()
        if until is not None and until(_eye(rig)):
            return


def _eye(rig: Rig) -> MindsEye:
    return rig.active.node("spatial").belief


def _done(arm: str):
    def check(eye: MindsEye) -> bool:
        job = eye.jobs[arm]
        return job is not None and job.phase == "done"

    return check


def test_support_of_reads_stacks_from_centres() -> None:
    x, y = LEFT
    pos = {"a": (x, y, scene.level_z(1)), "b": (x, y, scene.level_z(2)), "c": (x, y, 0.9)}
    assert support_of("a", pos) == "left_table"
    assert support_of("b", pos) == "a"
    assert support_of("c", pos) is None


def test_blocks_seen_are_believed_and_an_out_of_view_block_is_kept() -> None:
    """The right camera never looks at the left table: a, seen only from the left,
    stays believed while the left arm is away over the shared table."""
    x, y = LEFT
    rig, spatial, tr = _rig([("a", (x, y, scene.level_z(1)))])
    with rig:
        try:
            _run(rig, 3.0, until=lambda eye: not any(eye.survey.values()))
            _run(rig, 1.5)
            eye = _eye(rig)
            assert "a" in eye.blocks
            assert eye.facts() == [("on", "a", "left_table")]
            assert math.dist(eye.pose("a")[0], rig.world.block_pose("a")[0]) < 0.01
        finally:
            spatial.close()


def test_block_covered_by_a_put_down_stays_and_a_removed_one_goes() -> None:
    """Put b on a: a, hidden under b, is kept; the person then removes b in view of the
    left camera at home, and b disappears from the mind's eye once its persistence drops."""
    x, y = LEFT
    rig, spatial, tr = _rig(
        [("a", (x - 0.05, y, scene.level_z(1))), ("b", (x + 0.06, y + 0.02, scene.level_z(1)))]
    )
    with rig:
        try:
            _run(rig, 3.0, until=lambda eye: not any(eye.survey.values()))
            _run(rig, 1.0)
            assert _eye(rig).facts() == [("on", "a", "left_table"), ("on", "b", "left_table")]
            tr.commands = {("pickup", "left", "b")}
            _run(rig, 15.0, until=lambda eye: eye.held["left"] == "b")
            assert _eye(rig).facts() == [("on", "a", "left_table"), ("holding", "left", "b")]
            tr.commands = {("putdown", "left", "a")}
            _run(rig, 20.0, until=_done("left"))
            eye = _eye(rig)
            assert eye.facts() == [("on", "a", "left_table"), ("on", "b", "a")]
            assert eye.reports["left"].goal == ("home",)
            for label in ("a", "b"):  # the mind's eye agrees with the world
                assert math.dist(eye.pose(label)[0], rig.world.block_pose(label)[0]) < 0.01
            tr.commands = set()
            _run(rig, 1.0)
            assert "a" in _eye(rig).blocks  # occluded by b, kept
            rig.world.remove_block("b")
            _run(rig, 0.05 * (MISS_LIMIT + 6))
            eye = _eye(rig)
            assert "b" not in eye.blocks
            assert eye.facts() == [("on", "a", "left_table")]
        finally:
            spatial.close()


def test_block_removed_out_of_view_is_kept() -> None:
    """Object permanence: a block taken away where no camera looks stays believed."""
    x, y = scene.TABLES["shared_table"].centre
    rig, spatial, tr = _rig([("c", (x, y, scene.level_z(1)))])
    with rig:
        try:
            _run(rig, 4.0, until=lambda eye: not any(eye.survey.values()))
            assert "c" in _eye(rig).blocks
            _run(rig, 2.0)  # both arms home now: neither sees the shared table
            rig.world.remove_block("c")
            _run(rig, 1.0)
            assert _eye(rig).facts() == [("on", "c", "shared_table")]
        finally:
            spatial.close()
