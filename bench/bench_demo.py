"""The paper's demonstration on the PyBullet robot: wall time, simulated time, and the
same scenario's moves and time in the symbolic world.

    python bench/bench_demo.py [--scenario paper_labcot] [--seed 0]

The PyBullet run is the full Figure 3 hierarchy (world, two controllers with
their cameras and OpenCV, the spatial node, the TR node); the symbolic run is
``robot.run.simulate`` on the same scenario (1 s per pickup or putdown, the
person at the scenario's own times; the robot's person runs ``PERSON_SCALE``
times slower, at the same stage of the work).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robot.pybullet_run import PERSON_SCALE, Demo, simulate_pybullet  # noqa: E402
from robot.run import name_tasks, simulate  # noqa: E402
from robot.scenario import load_scenario  # noqa: E402
from trlang.program import load_program  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_labcot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=400.0)
    args = parser.parse_args(argv)
    program = load_program("programs/towers.tr")
    scenario = load_scenario(args.scenario)

    with Demo(program, scenario, seed=args.seed) as demo:
        robot = simulate_pybullet(demo, time_limit=args.time_limit)
    print(f"{scenario.name} on the PyBullet robot (seed {args.seed}):")
    print(f"  goal {'reached' if robot.reached else 'NOT reached'}")
    print(f"  simulated {robot.sim_time:8.2f} s")
    print(f"  wall      {robot.wall_time:8.2f} s")
    print(f"  ratio     {robot.ratio:8.2f} simulated s per wall s")
    print(
        f"  {robot.updates} hierarchy updates, {1000 * robot.wall_time / robot.updates:.1f} ms each"
    )
    print(
        f"  {robot.moves} moves ({robot.pickups} pickups), {robot.failures} failed controller "
        f"goals, person {len(robot.interventions)} applied / {len(robot.skipped)} skipped "
        f"(times x{PERSON_SCALE:g})"
    )

    tasks = name_tasks(scenario.tasks())
    world = scenario.make_world()
    t0 = time.perf_counter()
    sym = simulate(program, world, tasks, scenario.goals)
    wall = time.perf_counter() - t0
    person = sym.count("person")
    print(f"{scenario.name} in the symbolic world:")
    print(f"  goal {'reached' if sym.reached else 'NOT reached'}")
    print(f"  simulated {sym.time:8.2f} s, wall {wall:.3f} s")
    print(f"  {sym.moves} moves, person {person} applied / {sym.count('person_skipped')} skipped")
    print("robot vs symbolic:")
    print(f"  moves {robot.moves} vs {sym.moves}")
    if sym.time > 0:
        print(
            f"  simulated time {robot.sim_time:.2f} s vs {sym.time:.2f} s "
            f"({robot.sim_time / sym.time:.1f}x)"
        )
    return 0 if robot.reached and sym.reached else 1


if __name__ == "__main__":
    sys.exit(main())
