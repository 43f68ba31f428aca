"""Plan quality of a tower program: moves used relative to the optimum of ``bench.optimal``.

Plug a program in as ``run_program(problem) -> moves``: build
``problem.world()``, start ``problem.tasks()`` with the tower program, run to
the goal and return ``world.moves`` (completed putdowns). ``quality_report``
gives, for a one-tower and a two-tower set of random problems, the mean and
the worst ratio of the program's moves to the optimum.

``tr_program(kind)`` is the real thing: ``programs/tower.tr`` (one arm; two
towers are two ``make_tower`` tasks sharing the arm) or ``programs/towers.tr``
(two arms, three tables), each run in the same two-node cognitive hierarchy
as ``trc run --world symbolic`` (``robot.run.simulate``).

The baseline is ``naive_program``: a reactive policy of percepts -> actions,
one arm at a time, that moves a block to its final position whenever one can
go there, and otherwise ferries goal blocks to their towers' tables and
unstacks misplaced blocks onto tables. It runs through the same kind of
hierarchy (a policy node over ``BlocksWorldNode``), so the comparison is like
for like.

    python -m bench.plan_quality [--kind one_arm|two_arm|both] [--per-size N] [--seed S]
    python -m bench.plan_quality --baseline        # the naive baseline's figures too
    python -m bench.plan_quality --scenario paper_labcot     # a baseline run, with events
    python -m bench.plan_quality --kind two_arm --makespan-blocks 8   # makespans up to 8 blocks

For the two-arm world it also gives the makespan (the simulated time to the
goal, every action one second) over the exact optimum of ``bench.makespan``,
beside the optimum move count: on problems of at most ``--makespan-blocks``
blocks (7 by default; the exact search takes minutes at 8).

The optimum of the two-arm world may keep a block in one hand while the other
arm works and use it to save a move (it picks up two blocks in a row, then
puts them down in the best order). ``programs/towers.tr`` does so at times
too (it lifts the block that goes on one on its way, and holds a block while
the other arm clears its place), so ``one_at_a_time_moves``, the best plan of
whole moves, no longer bounds it from below and is not reported for it.
"""

from __future__ import annotations

import argparse
import heapq
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from bench.makespan import optimal_makespan
from bench.optimal import _HELD, Problem, _Space, optimal_moves, random_problems
from robot.blocks import (
    KINDS,
    SHARED_TABLE,
    BlocksWorld,
    BlocksWorldNode,
    GoalTower,
    WorldKind,
    goal_reached,
    world_connection,
)
from robot.scenario import program_for
from trlang.runtime.hierarchy import Hierarchy, Node, Policy

__all__ = [
    "QualityReport",
    "evaluate",
    "format_reports",
    "naive_policy",
    "naive_program",
    "one_at_a_time_moves",
    "problem_sets",
    "quality_report",
    "run_reactive",
    "tr_makespan",
    "tr_program",
]

RunProgram = Callable[[Problem], float]
ReactivePolicy = Callable[[frozenset], frozenset]


@dataclass(frozen=True)
class QualityReport:
    """How one program did on one set of problems."""

    name: str
    count: int
    mean_ratio: float
    worst_ratio: float
    worst: Problem | None
    mean_optimal: float
    unit: str = "moves"

    def __str__(self) -> str:
        return (
            f"{self.name:<22} {self.count:3d} problems  optimum {self.mean_optimal:5.2f} "
            f"{self.unit:<5}  ratio mean {self.mean_ratio:.3f}  worst {self.worst_ratio:.3f}"
        )


def problem_sets(
    kind: str = "one_arm", sizes: Iterable[int] = range(4, 9), per_size: int = 5, seed: int = 0
) -> dict[str, list[Problem]]:
    """Reproducible random sets: ``"<kind> one tower"`` and ``"<kind> two towers"``,
    ``per_size`` problems for each number of blocks."""
    sets: dict[str, list[Problem]] = {}
    for towers, label in ((1, "one tower"), (2, "two towers")):
        sets[f"{kind} {label}"] = [
            p
            for n in sizes
            for p in random_problems(per_size, n, towers, kind, seed=seed * 1000 + n * 10 + towers)
        ]
    return sets


def evaluate(
    run_program: RunProgram,
    problems: Sequence[Problem],
    name: str,
    optimum: Callable[[Problem], float] = optimal_moves,
    unit: str = "moves",
) -> QualityReport:
    """Mean and worst ratio of ``run_program``'s moves to the optimum over ``problems``.

    ``run_program`` must run to the goal; fewer moves than the optimum raises
    ``ValueError`` (the run did not finish, or counted something else).
    ``optimum`` may be ``one_at_a_time_moves`` instead of ``optimal_moves``, or,
    with ``tr_makespan`` and ``unit="s"``, ``optimal_makespan``.
    """
    ratios = []
    optima = []
    worst: Problem | None = None
    for problem in problems:
        best = optimum(problem)
        moves = run_program(problem)
        if moves < best:
            raise ValueError(
                f"{moves} {unit} is below the optimum {best}: the run cannot have reached "
                f"the goal of {problem} (or it counts {unit} differently from the optimum)"
            )
        ratio = moves / best
        if not ratios or ratio > max(ratios):
            worst = problem
        ratios.append(ratio)
        optima.append(best)
    count = len(ratios)
    return QualityReport(
        name,
        count,
        sum(ratios) / count if count else math.nan,
        max(ratios, default=math.nan),
        worst,
        sum(optima) / count if count else math.nan,
        unit,
    )


def quality_report(
    run_program: RunProgram,
    kind: str = "one_arm",
    sizes: Iterable[int] = range(4, 9),
    per_size: int = 5,
    seed: int = 0,
    optimum: Callable[[Problem], float] = optimal_moves,
    unit: str = "moves",
) -> list[QualityReport]:
    """``evaluate`` on each set of ``problem_sets``."""
    return [
        evaluate(run_program, problems, name, optimum, unit)
        for name, problems in problem_sets(kind, sizes, per_size, seed).items()
    ]


def format_reports(reports: Iterable[QualityReport]) -> str:
    lines = []
    for report in reports:
        lines.append(str(report))
        if report.worst is not None and report.worst_ratio > 1:
            lines.append(f"    worst: {report.worst}")
    return "\n".join(lines)


# ---------------------------------------------------------------- driving a reactive policy


class _PolicyNode(Node[frozenset, object, object, object]):
    """A top node whose belief is the latest percept set and whose policy is ``policy``."""

    def __init__(self, policy: ReactivePolicy, name: str = "policy") -> None:
        super().__init__(name)
        self.policy = policy

    def initial_belief(self) -> frozenset:
        return frozenset()

    def initial_policy(self) -> Policy:
        return self.policy

    def observation_update(self, observations: frozenset, belief: frozenset) -> frozenset:
        return observations


def run_reactive(
    world: BlocksWorld,
    policy: ReactivePolicy,
    goals: Sequence[GoalTower],
    step: float = 0.1,
    max_time: float = 1000.0,
) -> BlocksWorld:
    """Run ``policy`` (percepts -> actions) on ``world`` in a hierarchy until the goal
    holds or ``max_time`` passes; the world, in its final state."""
    hierarchy = Hierarchy(
        [BlocksWorldNode(world, step), _PolicyNode(policy)],
        world="world",
        connections=[world_connection("policy")],
    )
    active = hierarchy.start()
    while not goal_reached(world, goals) and world.time < max_time:
        active.update()
    world.set_actions(frozenset(), world.time)
    return world


class _View:
    """A percept snapshot decoded: places, arms' blocks and well-placed blocks."""

    def __init__(self, kind: WorldKind, goals: Sequence[GoalTower], percepts: Iterable) -> None:
        self.kind = kind
        self.on = {p[1]: p[2] for p in percepts if p[0] == "on"}
        self.held = {p[1]: p[2] for p in percepts if p[0] == "holding"}
        self.support = {b: s for g in goals for b, s in g.supports().items()}
        self.goal_table = {b: g.table for g in goals for b in g.blocks}
        self.covered = set(self.on.values())

    def table_of(self, block: str) -> str:
        while not self.kind.is_table(block):
            block = self.on[block]
        return block

    def placed(self, block: str) -> bool:
        support = self.support.get(block)
        if support is None or self.on.get(block) != support:
            return False
        return self.kind.is_table(support) or self.placed(support)

    def final_spot(self, block: str) -> str | None:
        """Where ``block`` would be in its final position, if that place is ready."""
        support = self.support.get(block)
        if support is None:
            return None
        if self.kind.is_table(support):
            return support
        return support if self.placed(support) and support not in self.covered else None

    def arm_for(self, tables: Iterable[str]) -> str | None:
        need = set(tables)
        return next((a for a in self.kind.arms if need <= self.kind.reachable(a)), None)


def naive_policy(kind: WorldKind, goals: Sequence[GoalTower]) -> ReactivePolicy:
    """The baseline: one action at a time, by the first rule that applies.

    1. An arm holding a block puts it in its final position if ready and in
       reach, else on the reachable table nearest its goal table (a block in no
       goal goes to the arm's first table).
    2. A clear block whose final position is ready goes there.
    3. A clear goal block on the wrong table is ferried one table nearer.
    4. A clear block on another block and not in its final position is lifted.
    """

    def policy(percepts: frozenset) -> frozenset:
        view = _View(kind, goals, percepts)
        for arm, block in sorted(view.held.items()):
            spot = view.final_spot(block)
            if spot is None or view.table_of(spot) not in kind.reachable(arm):
                goal_table = view.goal_table.get(block)
                reach = kind.reachable(arm)
                if goal_table in reach:
                    spot = goal_table
                elif goal_table is not None and SHARED_TABLE in reach:
                    spot = SHARED_TABLE
                else:
                    spot = sorted(reach)[0]
            return frozenset({("putdown", arm, spot)})
        free = sorted(b for b in view.on if b not in view.covered and not view.placed(b))
        for block in free:
            spot = view.final_spot(block)
            if spot is not None and spot != view.on[block]:
                arm = view.arm_for({view.table_of(block), view.table_of(spot)})
                if arm is not None:
                    return frozenset({("pickup", arm, block)})
        for block in free:
            goal_table = view.goal_table.get(block)
            here = view.table_of(block)
            if goal_table is not None and goal_table != here:
                arm = view.arm_for({here, goal_table}) or view.arm_for({here, SHARED_TABLE})
                if arm is not None:
                    return frozenset({("pickup", arm, block)})
        for block in free:
            if not kind.is_table(view.on[block]):
                arm = view.arm_for({view.table_of(block)})
                if arm is not None:
                    return frozenset({("pickup", arm, block)})
        return frozenset()

    return policy


def naive_program(problem: Problem) -> int:
    """The baseline's moves on ``problem``; raises ``RuntimeError`` if it fails."""
    world = problem.world()
    run_reactive(world, naive_policy(problem.world_kind, problem.goals), problem.goals, 0.5)
    if not goal_reached(world, problem.goals):
        raise RuntimeError(f"the naive policy did not solve {problem}")
    return world.moves


# ---------------------------------------------------------------- one block in hand at a time


class _OneAtATime(_Space):
    """The optimal planner's search space, less the plans that hold two blocks at once.

    A pickup is allowed only while both hands are empty, so every pickup is
    followed by its own putdown before the next pickup: the plans made of
    whole moves, as the tower programs make them. The pruning of
    ``bench.optimal`` is kept (its three facts hold for such plans too);
    ``tests/test_towers.py`` checks the optimum against a brute-force search
    restricted in the same way, on small problems.
    """

    def successors(self, st: tuple[int, ...]):
        held = [(_HELD - p, x) for x, p in enumerate(st) if p <= _HELD]
        if not held:
            yield from super().successors(st)
            return
        _, above, must, table = self.analyse(st)
        for arm, block in held:
            spot = self.final_spot(block, arm, st, above, must, table)
            if spot is not None:
                yield self._putdown(st, arm, block, spot)
                return
        for arm, block in held:
            for t in sorted(self.reach[arm], reverse=True):
                yield self._putdown(st, arm, block, t)


def one_at_a_time_moves(problem: Problem) -> int:
    """The fewest moves (putdowns) that reach the goal when each pickup is followed
    by its putdown before any other pickup (no block kept in one hand while the
    other arm works). The same as ``optimal_moves`` in the one-arm world."""
    space = _OneAtATime(problem)
    start = space.start
    best = {start: 0}
    heap = [(space.analyse(start)[0], 0, 0, start)]
    tick = 0
    while heap:
        _, cost, _, st = heapq.heappop(heap)
        if cost != best[st]:
            continue  # a stale entry
        if space.analyse(st)[0] == 0:
            return cost
        for _action, step, nxt in space.successors(st):
            new = cost + step
            if new < best.get(nxt, 1 << 30):
                best[nxt] = new
                tick += 1
                heapq.heappush(heap, (new + space.analyse(nxt)[0], new, tick, nxt))
    raise ValueError(f"no plan for {problem}")


# ---------------------------------------------------------------- the TR programs


def _tr_run(kind: str, time_limit: float) -> Callable[[Problem], BlocksWorld]:
    """Run the tower program of a world kind on a problem: the world at the end;
    raises ``RuntimeError`` if the run does not reach the goal or the arms clash."""
    from robot.run import name_tasks, simulate
    from trlang.program import load_program

    program = load_program(Path(__file__).resolve().parents[1] / program_for(KINDS[kind]))

    def run(problem: Problem) -> BlocksWorld:
        world = problem.world()
        result = simulate(
            program, world, name_tasks(problem.tasks()), problem.goals, time_limit=time_limit
        )
        if not result.reached:
            raise RuntimeError(f"{program.file} did not solve {problem}: {world.render()}")
        if world.clashes:
            raise RuntimeError(f"{program.file} made the arms clash on {problem}")
        return world

    return run


def tr_program(kind: str, time_limit: float = 600.0) -> RunProgram:
    """``run_program`` for the tower program of a world kind (``one_arm`` or
    ``two_arm``): its moves on a problem; raises ``RuntimeError`` if the run
    does not reach the goal or the arms clash."""
    run = _tr_run(kind, time_limit)
    return lambda problem: run(problem).moves


def tr_makespan(kind: str, time_limit: float = 600.0) -> RunProgram:
    """As ``tr_program``, but the run's makespan: the simulated time to the goal."""
    run = _tr_run(kind, time_limit)
    return lambda problem: run(problem).time


def _show_scenario(name: str, step: float) -> None:
    from robot.scenario import load_scenario

    scenario = load_scenario(name)
    world = scenario.make_world()
    print(f"{scenario.name}: {scenario.description}")
    print(f"[   0.00] start: {world.render()}")
    run_reactive(world, naive_policy(scenario.kind, scenario.goals), scenario.goals, step)
    for event in world.events:
        print(event)
    best = optimal_moves(Problem.from_scenario(scenario))
    print(
        f"goal {'reached' if scenario.is_goal(world) else 'NOT reached'} at {world.time:.2f} s: "
        f"{world.render()}\n{world.moves} moves (optimum without the person {best}), "
        f"{world.clashes} clashes"
    )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=["one_arm", "two_arm", "both"], default="both")
    parser.add_argument("--per-size", type=int, default=20, help="problems per number of blocks")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", action="store_true", help="also the naive baseline")
    parser.add_argument("--scenario", help="run the baseline on one scenario and show its events")
    parser.add_argument("--step", type=float, default=0.1)
    parser.add_argument(
        "--makespan-blocks",
        type=int,
        default=7,
        help="largest problems whose two-arm makespan is compared with the exact optimum",
    )
    args = parser.parse_args(argv)
    if args.scenario:
        _show_scenario(args.scenario, args.step)
        return
    kinds = ["one_arm", "two_arm"] if args.kind == "both" else [args.kind]
    sizes = range(4, 9)
    print(
        f"moves / optimal moves, random problems of {sizes.start}-{sizes.stop - 1} blocks, "
        f"{args.per_size} per size, seed {args.seed}"
    )
    for kind in kinds:
        print(f"\n{program_for(KINDS[kind])}:")
        run = tr_program(kind)
        print(format_reports(quality_report(run, kind, sizes, args.per_size, args.seed)))
        if kind == "two_arm":
            small = range(sizes.start, min(sizes.stop, args.makespan_blocks + 1))
            print(
                f"  makespan / optimal makespan (bench.makespan), problems of "
                f"{small.start}-{small.stop - 1} blocks:"
            )
            reports = quality_report(
                tr_makespan(kind),
                kind,
                small,
                args.per_size,
                args.seed,
                optimum=optimal_makespan,
                unit="s",
            )
            print(format_reports(reports))
    if args.baseline:
        print("\nnaive baseline (build when possible, else ferry or unstack to a table):")
        for kind in kinds:
            reports = quality_report(naive_program, kind, sizes, args.per_size, args.seed)
            print(format_reports(reports))


if __name__ == "__main__":
    main()
