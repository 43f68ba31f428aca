"""The exact shortest makespans of ``bench.makespan``: checked against a search
with no pruning, carried out in the world (no clash, the goal reached), and
compared with what one can work out by hand."""

from __future__ import annotations

import pytest

from bench.makespan import (
    _Timed,
    brute_makespan,
    makespan_plan,
    optimal_makespan,
    replay_steps,
)
from bench.optimal import Problem, optimal_moves, random_problems
from bench.parallelism import OneArmProblem
from robot.blocks import GoalTower, goal_reached
from robot.scenario import load_scenario


@pytest.mark.parametrize(("n", "towers"), [(3, 1), (4, 1), (4, 2)])
def test_the_pruned_search_matches_brute_force_and_its_bound_is_admissible(
    n: int, towers: int
) -> None:
    for problem in random_problems(4, n, towers, "two_arm", seed=n * 10 + towers):
        best = brute_makespan(problem)
        assert len(makespan_plan(problem)) == best, str(problem)
        space = _Timed(problem)
        assert space.lower_bound(space.start) <= best


@pytest.mark.parametrize("name", ["paper_labcot", "shared_start", "independent_crossed"])
def test_optimal_plans_run_in_the_world_without_clashes(name: str) -> None:
    problem = Problem.from_scenario(load_scenario(name))
    plan = makespan_plan(problem)
    world = replay_steps(problem, plan)
    assert goal_reached(world, problem.goals)
    assert world.clashes == 0
    assert world.time == pytest.approx(len(plan))
    assert not [e for e in world.events if e.kind in ("ignored", "failed", "stopped")]
    # Two arms never make fewer moves than the fewest possible.
    assert sum(1 for step in plan for a in step if a[0] == "putdown") >= optimal_moves(problem)


def test_makespans_worked_out_by_hand() -> None:
    # Each arm builds its own tower from its own table: three moves, in parallel.
    assert optimal_makespan(Problem.from_scenario(load_scenario("independent_sides"))) == 6
    # c must go to the right tower via the shared table (4 actions), and the left
    # arm can take a from the shared table only while the right arm is not there:
    # one second is lost, 5 s in all; one arm reaching everything needs 2 moves.
    small = Problem.from_scenario(load_scenario("two_small"))
    assert optimal_makespan(small) == 5
    alone = OneArmProblem(small.kind, small.on, small.goals, small.holding)
    assert optimal_makespan(alone) == 4
    # The action's duration scales the makespan.
    assert optimal_makespan(small, duration=2.5) == 12.5


def test_blocks_in_hand_at_the_start() -> None:
    # The right arm holds b, whose tower is on the left table: put on the
    # shared table, taken on by the left arm, put down: three steps.
    crossing = Problem(
        "two_arm", (("a", "left_table"),), (GoalTower(("b",), "left_table"),), (("right", "b"),)
    )
    assert optimal_makespan(crossing) == 3 == brute_makespan(crossing)
    # A block in hand in no tower only needs putting down.
    stray = Problem(
        "two_arm", (("a", "left_table"),), (GoalTower(("a",), "left_table"),), (("right", "b"),)
    )
    assert optimal_makespan(stray) == 1 == brute_makespan(stray)
