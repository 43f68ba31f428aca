"""Parallelism of ``programs/towers.tr``: makespan with two arms against one.

    python -m bench.parallelism [--person] [SCENARIO ...]

For each two-arm scenario, the makespan (simulated time to finish the towers)

- with both arms, as the program normally runs, and
- with one arm doing everything: the same program, whose ``reaches`` facts
  are changed so that the left arm reaches all three tables and the right
  arm none, in a world whose one arm reaches all three tables;

their ratio (the speed-up of the second arm), and the two-arm run's
*parallel efficiency*: the busy time of both arms over twice the makespan
(1.0 when both arms work all the time). Beside them, the exact optimum
makespans of ``bench.makespan`` for both worlds (every action one second)
and the best ratio they allow.

The one-arm variant is the fair baseline for "one arm doing everything": with
the real reach (left and shared tables only) one arm cannot build a tower on
the right table at all, and a variant that merely serialises the two arms
would still pay for handovers that one arm with full reach does not need. So
the one arm here also saves moves: a block crossing from one side table to
the other takes it one move, the two arms two (via the shared table), each
of which uses the shared table twice, one arm at a time. Where every block
must cross (``independent_crossed``) or the towers need few moves
(``two_small``), even the best two-arm plan is slower than one arm with full
reach: the "best" column says what any program could reach.

The person is left out by default (``--person`` adds the scenario's edits to
both runs): scripted edits at fixed times hit the two runs at different
stages and make the times incomparable.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from bench.makespan import optimal_makespan
from bench.optimal import Problem
from robot.blocks import LEFT_TABLE, RIGHT_TABLE, SHARED_TABLE, BlocksWorld, WorldKind
from robot.run import name_tasks, simulate
from robot.scenario import Scenario, load_scenario, scenario_names
from trlang.program import Program, compile_source, load_program

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "towers.tr"

ONE_ARM_ALL = WorldKind(
    "one_arm_three_tables",
    (LEFT_TABLE, SHARED_TABLE, RIGHT_TABLE),
    (("left", frozenset({LEFT_TABLE, SHARED_TABLE, RIGHT_TABLE})),),
)
"""A world whose one arm, ``left``, reaches all three tables."""


class OneArmProblem(Problem):
    """A problem posed in ``ONE_ARM_ALL``, for the one-arm optimum."""

    @property
    def world_kind(self) -> WorldKind:
        return ONE_ARM_ALL


_TWO_ARM_REACH = (
    "reaches(left, left_table)",
    "reaches(left, shared_table)",
    "reaches(right, right_table)",
    "reaches(right, shared_table)",
)
_ONE_ARM_REACH = (
    "reaches(left, left_table)",
    "reaches(left, shared_table)",
    "reaches(left, right_table)",
    "",
)


def one_arm_variant(source: str) -> str:
    """``towers.tr`` with the left arm reaching every table and the right arm none.

    Raises ``ValueError`` if the program no longer states its reach as the
    four ``reaches`` facts this replaces (so the benchmark cannot silently
    measure the unchanged program)."""
    lines = source.splitlines()
    stripped = [line.strip() for line in lines]
    for fact, new in zip(_TWO_ARM_REACH, _ONE_ARM_REACH, strict=True):
        if stripped.count(fact) != 1:
            raise ValueError(f"expected the fact {fact!r} once on a line of its own")
        k = stripped.index(fact)
        lines[k] = new
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Timing:
    """One run: its makespan, moves, and how much the arms worked."""

    time: float
    moves: int
    busy: float  # arm-seconds of work, both arms together
    overlap: float  # share of the run with both arms busy
    clashes: int

    @property
    def efficiency(self) -> float:
        """Busy time of both arms over twice the makespan."""
        return self.busy / (2 * self.time) if self.time else 0.0


def _intervals(world: BlocksWorld) -> dict[str, list[tuple[float, float]]]:
    """Per arm, the [start, end) of every action that ran (completed or stopped)."""
    open_: dict[str, float] = {}
    spans: dict[str, list[tuple[float, float]]] = {}
    for event in world.events:
        if event.kind not in ("start", "done", "stopped"):
            continue
        arm = event.text.split("(", 1)[1].split(",", 1)[0].strip()
        if event.kind == "start":
            open_[arm] = event.time
        elif arm in open_:
            spans.setdefault(arm, []).append((open_.pop(arm), event.time))
    return spans


def both_busy(spans: dict[str, list[tuple[float, float]]]) -> float:
    """Seconds during which the left and the right arm were both at work."""
    total = 0.0
    for a0, a1 in spans.get("left", []):
        for b0, b1 in spans.get("right", []):
            total += max(0.0, min(a1, b1) - max(a0, b0))
    return total


def timing(program: Program, scenario: Scenario, world: BlocksWorld) -> Timing:
    result = simulate(program, world, name_tasks(scenario.tasks()), scenario.goals)
    if not result.reached:
        raise RuntimeError(f"{scenario.name}: the goal was not reached ({world.render()})")
    spans = _intervals(world)
    work = sum(b - a for arm in spans.values() for a, b in arm)
    length = result.time or 1.0
    return Timing(result.time, world.moves, work, both_busy(spans) / length, world.clashes)


def compare(name: str, person: bool = False) -> tuple[Timing, Timing]:
    """(two arms, one arm doing everything) on a two-arm scenario."""
    scenario = load_scenario(name)
    two = load_program(PROGRAM)
    one = compile_source(one_arm_variant(PROGRAM.read_text(encoding="utf-8")), str(PROGRAM))
    both = timing(two, scenario, scenario.make_world(person))
    alone_world = BlocksWorld(
        ONE_ARM_ALL,
        scenario.on,
        scenario.holding,
        duration=scenario.duration,
        edits=scenario.edits if person else (),
    )
    alone = timing(one, scenario, alone_world)
    return both, alone


def two_arm_scenarios() -> list[str]:
    return [n for n in scenario_names() if load_scenario(n).kind.name == "two_arm"]


@dataclass(frozen=True)
class Optimum:
    """The exact shortest makespans of a scenario (its person left out)."""

    two_arms: float
    one_arm: float

    @property
    def best_ratio(self) -> float:
        return self.one_arm / self.two_arms


def optimum(name: str) -> Optimum:
    scenario = load_scenario(name)
    problem = Problem.from_scenario(scenario)
    alone = OneArmProblem(problem.kind, problem.on, problem.goals, problem.holding)
    return Optimum(
        optimal_makespan(problem, scenario.duration),
        optimal_makespan(alone, scenario.duration),
    )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--person", action="store_true", help="include the scripted person")
    parser.add_argument("scenarios", nargs="*", help="two-arm scenarios (default: all)")
    args = parser.parse_args(argv)
    names = args.scenarios or two_arm_scenarios()
    print(
        f"{'scenario':<20} {'two arms':>13} {'one arm':>13} {'ratio':>6} {'effic.':>6} "
        f"{'overlap':>7} | {'optimum: two':>12} {'one':>6} {'best':>6}"
    )
    for name in names:
        both, alone = compare(name, args.person)
        best = optimum(name)
        print(
            f"{name:<20} {both.time:6.1f} s {both.moves:2d} mv {alone.time:6.1f} s "
            f"{alone.moves:2d} mv {alone.time / both.time:5.2f}x {both.efficiency:6.0%} "
            f"{both.overlap:7.0%} | {best.two_arms:10.1f} s {best.one_arm:4.1f} s "
            f"{best.best_ratio:5.2f}x" + (f"  CLASHES {both.clashes}" if both.clashes else "")
        )
    print(
        "(two arms: programs/towers.tr; one arm: the same program and world with the left "
        "arm reaching all three tables and no right arm; ratio: one-arm makespan over "
        "two-arm makespan; effic.: busy time of both arms over twice the makespan; "
        "optimum: bench.makespan, without the person)"
    )


if __name__ == "__main__":
    main()
