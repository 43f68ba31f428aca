"""The optimal planner against brute force, known optima and the world itself."""

from __future__ import annotations

import random
import time

import pytest

from bench.optimal import (
    Problem,
    bfs_optimal_moves,
    heuristic,
    optimal_moves,
    optimal_plan,
    random_problem,
    random_problems,
    replay,
)
from bench.plan_quality import naive_program, quality_report
from robot.blocks import GoalTower, goal_reached
from robot.scenario import load_scenario


def problem(kind: str, on: dict[str, str], *goals: tuple[str, str]) -> Problem:
    return Problem(kind, tuple(sorted(on.items())), tuple(GoalTower(tuple(b), t) for b, t in goals))


def test_sussman_anomaly_is_three_moves() -> None:
    sussman = Problem.from_scenario(load_scenario("sussman"))
    assert optimal_moves(sussman) == 3 == bfs_optimal_moves(sussman)
    plan = optimal_plan(sussman)
    assert [a for a in plan if a[0] == "putdown"] == [
        ("putdown", "left", "table"),
        ("putdown", "left", "c"),
        ("putdown", "left", "b"),
    ]


def test_reversing_a_tower_of_n_takes_n_moves() -> None:
    for n in range(2, 8):
        blocks = "abcdefg"[:n]
        on = {b: below for b, below in zip(blocks, [*blocks[1:], "table"], strict=True)}
        assert optimal_moves(problem("one_arm", on, (blocks[::-1], "table"))) == n


def test_left_to_right_table_takes_two_moves() -> None:
    p = problem("two_arm", {"a": "left_table"}, ("a", "right_table"))
    assert optimal_moves(p) == 2 == bfs_optimal_moves(p)
    assert [a[2] for a in optimal_plan(p) if a[0] == "putdown"] == ["shared_table", "right_table"]


def test_a_second_arm_can_hold_a_block_and_save_a_move() -> None:
    on = {"x": "y", "y": "z", "z": "shared_table"}
    two = problem("two_arm", on, ("xy", "shared_table"))
    one = problem("one_arm", {"x": "y", "y": "z", "z": "table"}, ("xy", "table"))
    assert optimal_moves(one) == 3 == bfs_optimal_moves(one)
    assert optimal_moves(two) == 2 == bfs_optimal_moves(two)


def _small_problems(seed: int) -> list[Problem]:
    rng = random.Random(seed)
    cases = []
    for kind, sizes in (("one_arm", (3, 4, 5)), ("two_arm", (3, 4))):
        for n in sizes:
            for _ in range(12):
                towers = rng.choice([1, 2])
                cases.append(random_problem(n, towers, kind, rng, spare=rng.choice([0, 0, 1])))
    return cases


@pytest.mark.parametrize("seed", [1, 2])
def test_astar_matches_brute_force_and_heuristic_is_admissible(seed: int) -> None:
    for p in _small_problems(seed):
        best = bfs_optimal_moves(p)
        assert heuristic(p) <= best, p
        assert optimal_moves(p) == best, p


def test_optimal_plans_run_in_the_world() -> None:
    for p in _small_problems(3)[::3] + random_problems(5, 8, 2, "two_arm", seed=4):
        plan = optimal_plan(p)
        world = replay(p, plan)
        assert goal_reached(world, p.goals), p
        assert world.moves == optimal_moves(p)
        assert not [e for e in world.events if e.kind in ("ignored", "failed", "clash")]


def test_problems_with_arms_holding_blocks() -> None:
    p = Problem(
        "two_arm",
        (("a", "left_table"),),
        (GoalTower(("b", "a"), "right_table"),),
        holding=(("left", "b"),),
    )
    assert optimal_moves(p) == bfs_optimal_moves(p) == 4


def test_random_problems_are_reproducible_and_unsolved() -> None:
    assert random_problems(5, 6, 2, "two_arm", seed=9) == random_problems(
        5, 6, 2, "two_arm", seed=9
    )
    for p in random_problems(20, 8, 2, "two_arm", seed=1):
        assert p.blocks() == tuple("abcdefgh") and len(p.goals) == 2
        assert not goal_reached(p.world(), p.goals)
    with pytest.raises(ValueError):
        random_problem(3, towers=4)


def test_fifty_eight_block_problems_are_quick() -> None:
    began = time.perf_counter()
    for kind in ("one_arm", "two_arm"):
        for towers in (1, 2):
            for p in random_problems(50, 8, towers, kind, seed=towers):
                optimal_moves(p)
    assert time.perf_counter() - began < 10.0


def test_plan_quality_report_with_the_baseline() -> None:
    reports = quality_report(naive_program, "two_arm", sizes=[4, 5], per_size=3, seed=1)
    assert [r.name for r in reports] == ["two_arm one tower", "two_arm two towers"]
    for r in reports:
        assert r.count == 6
        assert 1.0 <= r.mean_ratio <= r.worst_ratio
