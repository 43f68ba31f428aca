"""One run of the PyBullet demonstration with the time of its parts: the probe that
``bench/bench_demo.py`` runs on this checkout and on an older one.

    PYTHONPATH=CHECKOUT python bench/demo_profile.py OUT.json [--scenario S] [--seed N]
        [--time-limit T] [--record FILE.mp4]

It runs ``robot.pybullet_run.run_pybullet`` (quiet) as ``trc run programs/towers.tr
--world pybullet`` does, with a timer around each function the breakdown names
(found by name, so that an older checkout, which lacks some, is timed as well),
and writes a JSON object: simulated and wall time of the run itself (not the
setting up), the seconds and calls of each part, the frames rendered, and the
commands the spatial node carried out in order (arm, pickup or putdown, what).
Only the code imported from ``PYTHONPATH`` runs: this file uses nothing of its own
checkout.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import io
import json
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

PARTS: list[tuple[str, str, str, str]] = [
    # (part of the breakdown, module, class or "", function)
    ("wrist camera rendering", "robot.world", "World", "render"),
    ("physics of the world", "robot.world", "World", "step"),
    ("OpenCV detection", "robot.vision", "", "detect"),
    ("the mind's eye's physics", "robot.spatial", "MindsEye", "step"),
    ("should_see in the spatial node", "robot.spatial", "", "should_see"),
    ("should_see in the spatial node", "robot.spatial", "Sight", "__init__"),
    ("should_see in the spatial node", "robot.spatial", "Sight", "should_see"),
    ("inverse kinematics", "robot.kinematics", "ArmModel", "ik"),
    ("the TR program", "trlang.runtime.tr_node", "TRNode", "observation_update"),
    ("the TR program", "trlang.runtime.tr_node", "TRNode", "action_update"),
    # (what the run pays for its video: composing and encoding it in the run's own
    # process before, capturing the scene and queueing it for the recording's since)
    ("composing and encoding the video", "robot.pybullet_run", "", "compose"),
    ("composing and encoding the video", "robot.pybullet_run", "", "capture"),
    ("composing and encoding the video", "robot.video", "", "compose"),
    ("composing and encoding the video", "robot.video", "Recorder", "add"),
    ("composing and encoding the video", "robot.video", "Recorder", "close"),
    ("composing and encoding the video", "robot.video", "Recording", "add"),
]


class Timers:
    """Seconds and calls per part; a call inside another timed call counts once, in
    the outer part (the video's overview render is the video's, not the cameras')."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self.depth = 0

    def wrap(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            if self.depth:
                return fn(*args, **kwargs)
            self.depth += 1
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - t0
                self.calls[part] = self.calls.get(part, 0) + 1
                self.depth -= 1

        return timed


def install(timers: Timers) -> None:
    for part, module_name, cls, name in PARTS:
        module = importlib.import_module(module_name)
        owner = getattr(module, cls, None) if cls else module
        fn = getattr(owner, name, None) if owner is not None else None
        if fn is None:
            continue
        setattr(owner, name, timers.wrap(part, fn))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--scenario", default="paper_labcot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=400.0)
    parser.add_argument("--record", default=None)
    args = parser.parse_args(argv)

    from robot import pybullet_run, spatial
    from trlang.program import load_program

    timers = Timers()
    install(timers)
    commands: list[list[Any]] = []
    show_job = spatial._show_job

    def noting(arm: str, job: Any) -> str:
        commands.append(list(job.command))
        return show_job(arm, job)

    spatial._show_job = noting
    run: dict[str, Any] = {}
    simulate = pybullet_run.simulate_pybullet

    def timed_simulate(demo: Any, **kwargs: Any) -> Any:
        result = simulate(demo, **kwargs)
        run.update(
            sim=result.sim_time,
            wall=result.wall_time,
            updates=result.updates,
            moves=result.moves,
            reached=result.reached,
            renders=getattr(demo.world, "renders", None),
            mind_steps=getattr(demo.eye, "steps", None),
        )
        return result

    pybullet_run.simulate_pybullet = timed_simulate
    finish = [0.0]  # waiting for the recording's process to write its last frames
    recording = getattr(importlib.import_module("robot.video"), "Recording", None)
    if recording is not None:
        close = recording.close

        def timed_close(self: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return close(self)
            finally:
                finish[0] += time.perf_counter() - t0

        recording.close = timed_close
    program = load_program("programs/towers.tr")
    options = types.SimpleNamespace(
        scenario=args.scenario,
        seed=args.seed,
        record=args.record,
        snapshot=None,
        quiet=True,
        person_scale=None,
        time_limit=args.time_limit,
        engine="fast",
    )
    with contextlib.redirect_stdout(io.StringIO()):
        code = pybullet_run.run_pybullet(program, None, options)
    parts = {p: [timers.seconds[p], timers.calls[p]] for p in timers.seconds}
    if finish[0]:  # the run is over when its video is written
        run["wall"] += finish[0]
        parts["composing and encoding the video"][0] += finish[0]
    run.update(exit=code, parts=parts, commands=commands)
    Path(args.out).write_text(json.dumps(run, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
