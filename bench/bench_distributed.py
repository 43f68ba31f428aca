"""The hierarchy in one process and over Zenoh on the loopback, side by side.

    python -m bench.bench_distributed [--updates 300] [--repeat 3] [--robot]

1. The latency of one hierarchy update (Definition 9) of a two-node
   hierarchy that does nothing but pass a fact up and one down, so that
   only the update's own cost is measured: ``ActiveHierarchy.update()`` in
   process, and in lockstep over Zenoh (the coordinator's ``go``, the
   world's sensing, the top node's task parameters and both statuses).
2. The same latency on the symbolic paper scenario's hierarchy (the world and
   the TR program of ``trc run --world symbolic``), the first update apart
   (it makes the agent and compiles its program).
3. The wall time of the symbolic paper scenario, ``trc run`` against
   ``trc run --distributed``, each a whole command (Python's start-up and
   the program's loading included), alternated ``--repeat`` times.
4. With ``--robot``: the PyBullet demo (the paper's scenario on the robot),
   ``trc run --world pybullet`` against the same with ``--distributed`` (five
   processes: the world, two controllers, the spatial node, the TR node),
   once each, and whether their summaries agree but for the wall time.

Each distributed run starts in a fresh process (a process must not fork its
nodes once it has opened a Zenoh session), as ``trc run --distributed`` does.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from trlang.runtime.hierarchy import ActiveNode, Connection, Hierarchy, Node  # noqa: E402

SCENARIO = ["programs/towers.tr", "--world", "symbolic", "--scenario", "paper_labcot", "--quiet"]


class _Counter(Node[int, object, object, object]):
    """The world of the echo hierarchy: its belief counts the updates."""

    def initial_belief(self) -> int:
        return 0

    def initial_policy(self) -> Any:
        return lambda belief: frozenset()

    def select_policy(self, task_parameters: frozenset) -> Any:
        return lambda belief: frozenset(task_parameters)

    def action_update(self, actions: frozenset, belief: int) -> int:
        return belief + 1


class _Echo(Node[int, object, object, object]):
    """The top node: it senses the count and commands it back."""

    def initial_belief(self) -> int:
        return 0

    def initial_policy(self) -> Any:
        return lambda belief: frozenset({("seen", belief)})

    def observation_update(self, observations: frozenset, belief: int) -> int:
        return max((o[1] for o in observations), default=belief)


class EchoPlan:
    """The echo hierarchy as a ``HierarchyPlan``: it runs ``updates`` updates."""

    def __init__(self, updates: int) -> None:
        self.updates = updates

    def build(self, free_running: bool) -> Hierarchy:
        return Hierarchy(
            [_Counter("world"), _Echo("top")],
            world="world",
            connections=[
                Connection(
                    "world",
                    "top",
                    sensing=lambda n: frozenset({("count", n)}),
                    task_parameters=lambda actions: frozenset(actions),
                )
            ],
        )

    def identity(self) -> str:
        return f"echo {self.updates}"

    def status(self, name: str, node: ActiveNode) -> dict:
        return {"belief": node.belief}

    def finished(self, step: int, statuses: Mapping[str, dict]) -> bool:
        return step + 1 >= self.updates

    def clock(self, statuses: Mapping[str, dict]) -> float | None:
        return None

    def finish(self, name: str, node: ActiveNode) -> dict:
        return {"belief": node.belief}

    def summarise(self, finals: Mapping[str, dict], steps: int, out: IO[str]) -> int:
        return 0


def _median_ms(times: list[float]) -> float:
    return 1000 * statistics.median(times)


def _gaps(stamps: list[float]) -> list[float]:
    return [b - a for a, b in zip(stamps, stamps[1:], strict=False)]


def in_process_echo(updates: int) -> float:
    active = EchoPlan(updates).build(False).start()
    times = []
    for _ in range(updates):
        t = time.perf_counter()
        active.update()
        times.append(time.perf_counter() - t)
    assert active.node("world").belief == updates
    return _median_ms(times)


def in_process_scenario() -> tuple[float, int]:
    from robot.run import name_tasks, simulate
    from robot.scenario import load_scenario
    from trlang.program import load_program

    program = load_program("programs/towers.tr")
    scenario = load_scenario("paper_labcot")
    world = scenario.make_world()
    stamps = [time.perf_counter()]
    simulate(
        program,
        world,
        name_tasks(scenario.tasks()),
        scenario.goals,
        on_update=lambda world, agent: stamps.append(time.perf_counter()),
    )
    return _median_ms(_gaps(stamps)[1:]), world.moves


def worker(kind: str, updates: int) -> dict:
    """One distributed run in this (fresh) process: the gaps between its updates."""
    from trlang.distributed.launch import LocalRun

    if kind == "echo":
        plan: Any = EchoPlan(updates)
    else:
        from robot.distributed import SymbolicPlan
        from robot.scenario import load_scenario
        from trlang.program import load_program

        plan = SymbolicPlan(load_program("programs/towers.tr"), load_scenario("paper_labcot"))
    stamps: list[float] = []
    with LocalRun(plan) as run:
        stamps.append(time.perf_counter())
        finals = run.run(lambda step, statuses: stamps.append(time.perf_counter()))
    moves = finals["world"].get("moves")
    return {"gaps": _gaps(stamps), "moves": moves}


def _run_worker(kind: str, updates: int) -> dict:
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "bench.bench_distributed",
            "--worker",
            kind,
            "--updates",
            str(updates),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
        check=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def _trc_run(args: list[str], timeout: float) -> tuple[float, subprocess.CompletedProcess]:
    """``trc run ARGS`` as a whole command: its wall time, and what it did."""
    t = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "trlang.cli", "run", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
    )
    return time.perf_counter() - t, done


def _wall(*extra: str) -> float:
    wall, done = _trc_run([*SCENARIO, *extra], 600)
    if done.returncode != 0 or "goal REACHED" not in done.stdout:
        raise SystemExit(f"trc run {' '.join(extra)} failed: {done.stderr}")
    return wall


ROBOT = ["programs/towers.tr", "--world", "pybullet", "--quiet"]


def _robot(*extra: str) -> tuple[float, list[str]]:
    """The PyBullet demo's wall time as a whole command, and its summary
    without the wall-time line."""
    wall, done = _trc_run([*ROBOT, *extra], 1800)
    if done.returncode not in (0, 1):
        raise SystemExit(f"trc run --world pybullet {' '.join(extra)} failed: {done.stderr}")
    return wall, [line for line in done.stdout.splitlines() if "wall " not in line]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--robot", action="store_true", help="also the PyBullet demo both ways")
    parser.add_argument("--worker", choices=["echo", "scenario"], help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.worker, args.updates)))
        return 0

    print("one hierarchy update (median), in process vs over Zenoh in lockstep on the loopback:")
    local = in_process_echo(args.updates)
    echo = _run_worker("echo", args.updates)
    zenoh = _median_ms(echo["gaps"][1:])
    print(
        f"  echo hierarchy ({args.updates} updates):  in process {local:8.3f} ms   "
        f"over Zenoh {zenoh:7.2f} ms   ({zenoh / local:,.0f}x)"
    )
    local_s, moves = in_process_scenario()
    scenario = _run_worker("scenario", args.updates)
    zenoh_s = _median_ms(scenario["gaps"][1:])
    print(
        f"  paper scenario, symbolic (after the first): in process {local_s:6.2f} ms   "
        f"over Zenoh {zenoh_s:7.2f} ms   ({zenoh_s / local_s:.1f}x); "
        f"moves {moves} vs {scenario['moves']}"
    )

    print(f"the symbolic paper scenario, the whole command (best and median of {args.repeat}):")
    alone, apart = [], []
    for _ in range(args.repeat):
        alone.append(_wall())
        apart.append(_wall("--distributed"))
    ratio = statistics.median(apart) / statistics.median(alone)
    print(f"  trc run                {min(alone):6.2f} s  {statistics.median(alone):6.2f} s")
    print(f"  trc run --distributed  {min(apart):6.2f} s  {statistics.median(apart):6.2f} s")
    print(f"  distributed / in process: {ratio:.2f}x (target: at most 3x)")
    if args.robot:
        print("the PyBullet demo, the whole command, once each:")
        alone_s, alone_summary = _robot()
        apart_s, apart_summary = _robot("--distributed")
        same = "the same summary" if alone_summary == apart_summary else "DIFFERENT summaries"
        print(f"  trc run --world pybullet                {alone_s:7.1f} s")
        print(f"  trc run --world pybullet --distributed  {apart_s:7.1f} s")
        print(f"  distributed / in process: {apart_s / alone_s:.2f}x; {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
