"""The robot's robustness sweep: scenarios x conditions x seeds, the success rate and
each failure's cause (issue 19).

    python -m bench.robustness [--runs 40] [--jobs 2] [--seeds 0,1] [--time-limit 400]
        [--scenarios paper_labcot,two_small] [--conditions yaw,noise]

Each run is the full PyBullet hierarchy (``robot.pybullet_run``) on one scenario
under one condition, a scenario's own ``[conditions]`` and person replaced as the
condition says: ``plain``, ``yaw`` (stacks turned up to 45 degrees), ``light`` (a
slanted light, less ambient), ``noise`` (pixel noise sigma 8), ``dim`` (half
brightness), ``shadows``, ``random_person`` (3 random moves in the first minute)
and ``hand`` (a hand over each side table for 4 s while the towers go up).
Runs are ordered so that the first ``--runs`` cover every condition and
scenario evenly; ``--jobs`` run at once, each in its own process. A run fails if
its goal is not reached: the cause is its ``stalled:`` line, the time limit, or
the error it raised. The same arguments give the same runs (every run is seeded).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robot.blocks import Edit  # noqa: E402
from robot.scenario import Conditions, Light, Scenario, load_scenario  # noqa: E402

SCENARIOS = (
    "paper_labcot",
    "two_small",
    "independent_sides",
    "shared_start",
    "independent_crossed",
    "buried_eight",
    "five_high",
    "shared_shuffle",
    "hand_pass",
    "sussman",
)
CONDITIONS = ("plain", "yaw", "light", "noise", "dim", "shadows", "random_person", "hand")


def with_condition(scenario: Scenario, condition: str) -> Scenario:
    """``scenario`` under ``condition`` (see the module's docstring)."""
    plain = Conditions()
    if condition == "plain":
        return replace(scenario, conditions=plain)
    if condition == "yaw":
        return replace(scenario, conditions=replace(plain, yaw=0.785))
    if condition == "light":
        light = Light((1.0, 0.6, 1.5), 0.45, 0.55)
        return replace(scenario, conditions=replace(plain, light=light))
    if condition == "noise":
        return replace(scenario, conditions=replace(plain, pixel_noise=8.0))
    if condition == "dim":
        return replace(scenario, conditions=replace(plain, brightness=0.5))
    if condition == "shadows":
        return replace(scenario, conditions=replace(plain, shadows=True))
    if condition == "random_person":
        edits = tuple(
            Edit(t, "random", "", None, "random person", seed=900 + k)
            for k, t in enumerate((2.0, 5.0, 8.0))
        )
        return replace(scenario, conditions=plain, edits=scenario.edits + edits)
    if condition == "hand":
        hands = tuple(
            Edit(t, "hand", "", table, "a hand over the table", duration=4.0)
            for t, table in ((1.5, "right_table"), (3.0, "left_table"))
        )
        edits = tuple(sorted(scenario.edits + hands, key=lambda e: e.time))
        return replace(scenario, conditions=plain, edits=edits)
    raise ValueError(f"unknown condition {condition!r} (known: {', '.join(CONDITIONS)})")


@dataclass(frozen=True)
class Outcome:
    scenario: str
    condition: str
    seed: int
    reached: bool
    sim_time: float
    wall_time: float
    cause: str


def run_one(case: tuple[str, str, int, float]) -> Outcome:
    """One run of the sweep (in a worker process)."""
    from robot.pybullet_run import Demo, simulate_pybullet
    from trlang.program import load_program

    name, condition, seed, limit = case
    t0 = time.perf_counter()
    try:
        scenario = with_condition(load_scenario(name), condition)
        program = load_program(scenario.program())
        with Demo(program, scenario, seed=seed) as demo:
            result = simulate_pybullet(demo, time_limit=limit)
    except Exception as exc:  # a crash is a failure with its cause, not the end of the sweep
        wall = time.perf_counter() - t0
        return Outcome(name, condition, seed, False, 0.0, wall, f"error: {exc!r}")
    cause = "" if result.reached else (result.stalled or f"time limit {limit:g} s")
    return Outcome(name, condition, seed, result.reached, result.sim_time, result.wall_time, cause)


def cases(
    scenarios: list[str], conditions: list[str], seeds: list[int], runs: int, limit: float
) -> list[tuple[str, str, int, float]]:
    """The first ``runs`` of scenarios x conditions x seeds, conditions varying fastest,
    then scenarios, so that a short sweep still sees every condition."""
    out = []
    rounds = range(len(scenarios))
    for seed, q, r in itertools.product(seeds, rounds, range(len(conditions))):
        out.append((scenarios[(q + r) % len(scenarios)], conditions[r], seed, limit))
    return out[:runs]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seeds", default="0,1")
    parser.add_argument("--time-limit", type=float, default=400.0)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--conditions", default=",".join(CONDITIONS))
    args = parser.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        parser.error(f"--seeds must be whole numbers separated by commas: {args.seeds!r}")
    conditions = [c for c in args.conditions.split(",") if c]
    for c in conditions:
        if c not in CONDITIONS:
            parser.error(f"unknown condition {c!r} (known: {', '.join(CONDITIONS)})")
    scenarios = [s for s in args.scenarios.split(",") if s]
    for s in scenarios:
        try:
            load_scenario(s)
        except ValueError as exc:
            parser.error(str(exc))
    if args.runs < 1 or args.jobs < 1:
        parser.error("--runs and --jobs must be at least 1")
    todo = cases(scenarios, conditions, seeds, args.runs, args.time_limit)
    print(f"{len(todo)} runs, {args.jobs} at a time, time limit {args.time_limit:g} s")
    outcomes: list[Outcome] = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for o in pool.map(run_one, todo):
            outcomes.append(o)
            verdict = "reached" if o.reached else "FAILED"
            print(
                f"  {o.scenario:20} {o.condition:14} seed {o.seed}: {verdict} "
                f"{o.sim_time:7.1f} s sim, {o.wall_time:6.1f} s wall"
                + (f": {o.cause}" if o.cause else ""),
                flush=True,
            )
    ok = sum(o.reached for o in outcomes)
    print(f"\nsuccess: {ok}/{len(outcomes)} ({100.0 * ok / len(outcomes):.0f}%)")
    print(f"{'condition':14} runs reached")
    for c in conditions:
        mine = [o for o in outcomes if o.condition == c]
        if mine:
            print(f"{c:14} {len(mine):4} {sum(o.reached for o in mine):7}")
    failures = [o for o in outcomes if not o.reached]
    if failures:
        print("failures:")
        for o in failures:
            print(f"  {o.scenario} / {o.condition} / seed {o.seed}: {o.cause}")
    return 0 if ok == len(outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
