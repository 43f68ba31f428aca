"""Pick and place with real finger grasps: each arm stacks blocks at random yaws three
high, one block is handed from the left arm to the right through the shared table,
and a five-high tower stands still."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from robot import grasp, scene
from robot.rig import Rig
from robot.sequencer import Sequencer, goal_parameters, status_sensing
from robot.world import World
from trlang.runtime.hierarchy import Connection

MAX_SIM_SECONDS = 60.0


def _scenario(seed: int):
    """Blocks, each arm's goals, and the expected end: (label, x, y, level).

    The test plays the node above the controllers (the spatial node, later):
    it knows the layout, so it gives each put-down the hand yaw that keeps the
    hand clear of the towers and blocks nearby, which the camera cannot all
    see past the block in the hand.
    """
    rng = np.random.default_rng(seed)
    letters = list(rng.permutation(list("abcloty")))
    blocks, goals, expect = [], {}, []
    spots = {
        t: scene.scatter(rng, 4 if t == "left_table" else 3, t, min_dist=0.1)
        for t in ("left_table", "right_table")
    }
    shared = scene.scatter(rng, 1, "shared_table")[0]
    standing: dict[tuple[float, float], int] = {}  # spot -> height in blocks, as planned

    def putdown(x: float, y: float, level: int) -> tuple:
        others = [
            (sx, sy, scene.TABLE_TOP + n * scene.BLOCK_SIZE)
            for (sx, sy), n in standing.items()
            if n and (sx, sy) != (x, y)
        ]
        at = (x, y, scene.level_z(level))
        standing[(x, y)] = level
        return ("putdown", x, y, scene.level_z(level), grasp.choose_hand_yaw(0.0, at, others))

    def pickup(x: float, y: float) -> tuple:
        standing[(x, y)] -= 1
        return ("pickup", x, y, scene.level_z(standing[(x, y)] + 1))

    for arm, table in (("left", "left_table"), ("right", "right_table")):
        names = [letters.pop() for _ in spots[table]]
        for name, (x, y) in zip(names, spots[table], strict=True):
            blocks.append(
                (name, (x, y, scene.level_z(1)), float(rng.uniform(-math.pi / 4, math.pi / 4)))
            )
            standing[(x, y)] = 1
        goals[arm] = [("home",)]
    standing[shared] = 0
    for arm, table in (("left", "left_table"), ("right", "right_table")):
        names = [b[0] for b in blocks if scene.TABLES[table].contains(b[1][0], b[1][1])]
        (bx, by) = spots[table][0]
        expect.append((names[0], bx, by, 1))
        for level, (name, (x, y)) in enumerate(
            zip(names[1:3], spots[table][1:3], strict=True), start=2
        ):
            goals[arm] += [pickup(x, y), putdown(bx, by, level)]
            expect.append((name, bx, by, level))
    # Hand-over, first thing for the left arm (its fourth block to the shared table) and
    # last for the right arm, which fetches it once the left arm is home again.
    name = blocks[3][0]
    (x, y) = spots["left_table"][3]
    handover = [pickup(x, y), putdown(*shared, 1), ("home",)]
    goals["left"] = goals["left"][:1] + handover + goals["left"][1:]
    free = spots["right_table"][1]  # emptied by the stacking
    goals["right"] += [
        ("wait", "left", 1 + len(handover)),
        pickup(*shared),
        putdown(*free, 1),
        ("home",),
    ]
    expect.append((name, *free, 1))
    return blocks, goals, expect


def _run(seed: int) -> None:
    blocks, goals, expect = _scenario(seed)
    world = World()
    for name, pos, yaw in blocks:
        world.add_block(name, pos, yaw)
    seq = Sequencer(goals)
    conns = [
        Connection(f"{arm}_controller", seq.name, status_sensing(arm), goal_parameters(arm))
        for arm in goals
    ]
    with Rig(world, [seq], conns) as rig:
        t0 = time.perf_counter()
        while world.time < MAX_SIM_SECONDS:
            rig.update()
            progress = rig.active.node(seq.name).belief
            assert not seq.failed(progress), (
                f"seed {seed}: {seq.failed(progress)} failed at {world.time:.2f}s: {progress}"
            )
            if seq.finished(progress):
                break
        assert seq.finished(progress), (
            f"seed {seed}: not finished in {MAX_SIM_SECONDS}s: {progress}"
        )
        wall = time.perf_counter() - t0
        world.settle(0.5)
        for name, x, y, level in expect:
            (bx, by, bz), _ = world.block_pose(name)
            assert math.hypot(bx - x, by - y) < 0.01, (
                f"seed {seed}: {name} at {bx:.3f},{by:.3f}, not {x:.3f},{y:.3f}"
            )
            assert abs(bz - scene.level_z(level)) < 0.004, (
                f"seed {seed}: {name} at z {bz:.3f}, not level {level}"
            )
        for arm in goals:
            assert not rig.belief(arm).gripper
        n = sum(1 for g in goals["left"] + goals["right"] if g[0] == "putdown")
        print(
            f"\nseed {seed}: {n} pick-and-places in {world.time:.1f} s simulated, {wall:.1f} s wall"
        )


@pytest.mark.parametrize("seed", [0])
def test_stack_three_high_and_hand_over(seed: int) -> None:
    _run(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 11))
def test_stack_three_high_and_hand_over_more_seeds(seed: int) -> None:
    _run(seed)


def test_five_high_tower_does_not_creep() -> None:
    with World() as world:
        x, y = scene.TABLES["shared_table"].centre
        for level in range(1, 6):
            world.add_block("abcde"[level - 1], (x, y, scene.level_z(level) + 0.0005), 0.1 * level)
        world.settle(1.0)
        before = {c: np.asarray(world.block_pose(c)[0]) for c in "abcde"}
        world.settle(10.0)
        drift = max(np.linalg.norm(np.asarray(world.block_pose(c)[0]) - before[c]) for c in "abcde")
        print(f"\nfive-high tower: drift {drift * 1000:.3f} mm over 10 s")
        assert drift < 0.0005


@pytest.mark.parametrize("take", ["remove", "move"])
def test_a_sleeping_stack_falls_when_its_bottom_block_is_taken(take: str) -> None:
    """Blocks at rest fall asleep (``SLEEP_SPEED``); the person's hand taking the bottom
    block must wake the one above, which falls onto the table (without the wake-up in
    ``World``, ``b`` stays in the air)."""
    with World() as world:
        x, y = scene.TABLES["shared_table"].centre
        world.add_block("a", (x, y, scene.level_z(1)))
        world.add_block("b", (x, y, scene.level_z(2) + 0.0005))
        world.settle(3.0)  # past Bullet's two seconds: both asleep
        if take == "remove":
            world.remove_block("a")
        else:
            world.move_block("a", (x + 0.15, y, scene.level_z(1)))
        world.settle(1.0)
        z = world.block_pose("b")[0][2]
        assert abs(z - scene.level_z(1)) < 0.002


def _single_arm(goals: list[tuple], blocks, seconds: float) -> tuple[Rig, Sequencer]:
    world = World()
    for name, pos, yaw in blocks:
        world.add_block(name, pos, yaw)
    seq = Sequencer({"left": goals, "right": []})
    conns = [
        Connection(f"{arm}_controller", seq.name, status_sensing(arm), goal_parameters(arm))
        for arm in ("left", "right")
    ]
    rig = Rig(world, [seq], conns)
    while world.time < seconds:
        rig.update()
        p = rig.active.node(seq.name).belief
        if seq.finished(p) or seq.failed(p):
            break
    return rig, seq


def test_runs_repeat_exactly() -> None:
    """No wall-clock dependence: the same goals on the same world give the same world."""
    x, y = 0.47, 0.45
    goals = [("pickup", x, y, scene.level_z(1))]
    ends = []
    for _ in range(2):
        rig, _ = _single_arm(goals, [("c", (x, y, scene.level_z(1)), 0.5)], 4.0)
        with rig:
            ends.append((rig.world.time, rig.world.block_pose("c"), rig.belief("left").joints))
    assert ends[0] == ends[1]


def test_pickup_of_a_missing_block_fails() -> None:
    rig, seq = _single_arm([("pickup", 0.47, 0.45, scene.level_z(1))], [], 4.0)
    with rig:
        p = rig.active.node(seq.name).belief
        assert seq.failed(p) == ["left"]
        assert not rig.belief("left").gripper


def test_hand_turns_its_long_side_away_from_a_tower() -> None:
    at = (0.5, 0.4, scene.level_z(1))
    tower_along_y = [(0.5, 0.5, scene.TABLE_TOP + 3 * scene.BLOCK_SIZE)]
    yaw = grasp.choose_hand_yaw(0.0, at, tower_along_y)
    # At yaw 0 the fingers' axis (the hand's long side) runs along y, into the tower.
    assert abs(abs(yaw) - math.pi / 2) < 1e-9
    assert grasp.clearance(yaw, at, tower_along_y) > 0
    assert grasp.clearance(0.0, at, tower_along_y) < 0
    assert grasp.choose_hand_yaw(0.3, at, []) == pytest.approx(0.3)
