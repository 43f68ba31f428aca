"""What recording for Foxglove costs: the paper's demonstration with and without ``--mcap``.

    python -m bench.bench_mcap [--scenario paper_labcot] [--seed 0] [--rounds 2]
        [--symbolic-repeat 200] [--keep FILE.mcap]

Runs the PyBullet demonstration in one process, side by side (without a
recording, then with one, ``--rounds`` times, through the same ``robot.run_log`` recorder that
``trc run --mcap`` uses), and prints each wall time, their ratio, the time
spent in the recorder's own callbacks during the recorded run (its cost, free
of the drift between two runs on a shared machine), the file's size and
messages per topic, and that the two runs did the same (recording is an
observer: the same moves at the same simulated time). Then the same for the
symbolic world, whose run is short, repeated.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robot.pybullet_run import Demo, DemoResult, simulate_pybullet
from robot.run import name_tasks, simulate
from robot.run_log import ROBOT_ONLY, TOPICS, PybulletRecorder, RunLog, SymbolicRecorder
from robot.scenario import Scenario, load_scenario
from trlang.program import Program, load_program
from trlang.runtime.trace import Trace


class Stopwatch:
    """Wall seconds spent in the wrapped callbacks: the recorder's own share of a run,
    which a loaded machine's drift between two runs does not blur."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any) -> Any:
            start = time.perf_counter()
            try:
                return fn(*args)
            finally:
                self.seconds += time.perf_counter() - start

        return timed


def robot_run(
    program: Program,
    scenario: Scenario,
    seed: int,
    limit: float,
    path: Path | None,
    stopwatch: Stopwatch | None = None,
) -> tuple[DemoResult, RunLog | None]:
    """One PyBullet run, recorded to ``path`` if given (the trace is on in both, as
    ``trc run`` has it on for its progress output, even with ``--quiet``); the
    recorder's callbacks timed by ``stopwatch``."""
    log = RunLog(path) if path is not None else None
    trace = Trace()
    trace.listeners.append(lambda event: None)  # (trc run's progress output listens)
    with Demo(program, scenario, seed=seed, trace=trace) as demo:
        recorder = None
        if log is not None:
            recorder = PybulletRecorder(log, demo)
            if stopwatch is not None:
                for name in ("observe", "camera", "trace_event", "update"):
                    setattr(recorder, name, stopwatch.wrap(getattr(recorder, name)))
            recorder.attach()
        on_update = recorder.update if recorder is not None else None
        result = simulate_pybullet(demo, time_limit=limit, on_update=on_update)
        if recorder is not None:
            recorder.finish()
    if log is not None:
        log.close()
    return result, log


def symbolic_runs(program: Program, scenario: Scenario, repeat: int, record: bool) -> float:
    """Wall seconds of ``repeat`` symbolic runs, each recorded to a fresh file if asked."""
    tasks = name_tasks(scenario.tasks())
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        for k in range(repeat):
            world = scenario.make_world()
            trace = Trace()
            trace.listeners.append(lambda event: None)  # (as trc run's progress output)
            if record:
                log = RunLog(Path(tmp) / f"run{k}.mcap", topics=SYMBOLIC)
                recorder = SymbolicRecorder(log, world)
                trace.listeners.append(recorder.trace_event)
                simulate(
                    program,
                    world,
                    tasks,
                    scenario.goals,
                    trace=trace,
                    on_update=recorder.update,
                    observers=[recorder.observe],
                )
                recorder.finish()
                log.close()
            else:
                simulate(program, world, tasks, scenario.goals, trace=trace)
        return time.perf_counter() - start


SYMBOLIC = [t for t in TOPICS if t not in ROBOT_ONLY]
"""The topics a symbolic recording has (``trc run --world symbolic --mcap``)."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_labcot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=400.0)
    parser.add_argument("--symbolic-repeat", type=int, default=200)
    parser.add_argument("--keep", metavar="FILE.mcap", help="keep the recording here")
    parser.add_argument(
        "--rounds", type=int, default=2, help="runs without and with, alternated (default 2)"
    )
    args = parser.parse_args(argv)
    program = load_program("programs/towers.tr")
    scenario = load_scenario(args.scenario)

    plains: list[DemoResult] = []
    recordeds: list[DemoResult] = []
    stopwatch = Stopwatch()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "demo.mcap"
        for _ in range(args.rounds):  # (alternated: a shared machine's load drifts)
            plains.append(robot_run(program, scenario, args.seed, args.time_limit, None)[0])
            recorded, log = robot_run(
                program, scenario, args.seed, args.time_limit, path, stopwatch
            )
            recordeds.append(recorded)
        assert log is not None
        size = path.stat().st_size
    print(f"{scenario.name} on the PyBullet robot (seed {args.seed}), side by side:")
    for plain, recorded in zip(plains, recordeds, strict=True):
        for name, r in (("without --mcap", plain), ("with --mcap", recorded)):
            print(
                f"  {name:15} wall {r.wall_time:7.1f} s, simulated {r.sim_time:6.2f} s, "
                f"{r.updates} updates ({1000 * r.wall_time / r.updates:.1f} ms each), "
                f"{r.moves} moves, goal {'reached' if r.reached else 'NOT reached'}"
            )
    without = sum(r.wall_time for r in plains)
    within = sum(r.wall_time for r in recordeds)
    updates = sum(r.updates for r in recordeds)
    print(f"  ratio (with / without, {args.rounds} round(s)): {within / without:.3f}")
    print(
        f"  in the recorder's callbacks: {stopwatch.seconds:.1f} s of the recorded runs' "
        f"{within:.1f} s ({100 * stopwatch.seconds / within:.1f}%, "
        f"{1000 * stopwatch.seconds / updates:.2f} ms an update)"
    )
    outcomes = {(r.sim_time, r.moves, tuple(sorted(r.layout.items()))) for r in plains + recordeds}
    same = len(outcomes) == 1
    print(f"  the same run every time: {'yes' if same else 'NO'}")
    print(f"  recording: {size / 1e6:.1f} MB, {sum(log.counts.values())} messages:")
    for topic, n in log.counts.items():
        print(f"    {topic:26} {n:6}")

    n = args.symbolic_repeat
    bare = symbolic_runs(program, scenario, n, record=False)
    kept = symbolic_runs(program, scenario, n, record=True)
    print(f"{scenario.name} in the symbolic world, {n} runs each:")
    print(f"  without --mcap {1000 * bare / n:7.2f} ms a run")
    print(f"  with --mcap    {1000 * kept / n:7.2f} ms a run (ratio {kept / bare:.2f})")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
