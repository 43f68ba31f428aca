"""The tower demonstration on the PyBullet robot: ``trc run ... --world pybullet``.

The hierarchy is the paper's Figure 3, built with the framework: the world node
(PyBullet, two Panda arms, a scripted person), a controller per arm, the
spatial node (the mind's eye) and the TR node running the tower program, one
task per tower. Each ``update()`` is one 50 ms control period of simulated
time; the TR node's clock is the world's. The run stops when the towers stand
in the real world, the program has nothing left to do and the person has no
edit still to come, or at a time limit.

The scenario's person edits are symbolic and timed for the symbolic world,
whose moves take 1 s; a robot's pick-and-place takes several, so their times
are scaled by ``PERSON_SCALE`` (``args.person_scale``) to land at the same
stage of the work.
"""

from __future__ import annotations

import shutil
import sys
import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import IO, Any

import numpy as np

from robot import scene, video
from robot.blocks import TABLE, GoalTower, towers_stand
from robot.controller import report_sensing
from robot.demo_person import ScenarioPerson
from robot.rig import Rig
from robot.run import close_outputs, open_outputs
from robot.scenario import Scenario, ScenarioError, load_scenario
from robot.spatial import (
    ARMS,
    MindsEye,
    SpatialNode,
    arm_goals,
    lost_blocks,
    support_of,
    tr_facts,
    why_not,
)
from robot.stall import STALL_AFTER, StallWatch, describe_stall
from robot.world import World
from trlang.errors import TRError
from trlang.program import Program
from trlang.runtime.agent import Agent
from trlang.runtime.hierarchy import Connection
from trlang.runtime.tr_node import TRNode, as_text
from trlang.runtime.trace import Trace
from trlang.terms import format_term

__all__ = ["Demo", "DemoResult", "build_world", "real_layout", "run_pybullet", "simulate_pybullet"]

TIME_LIMIT = 600.0
PERSON_SCALE = 6.0
"""Simulated seconds of the robot per second of the scenario's (symbolic) script."""
DEFAULT_SCENARIO = "paper_labcot"
PROGRESS_EVERY = 10.0
"""Simulated seconds between progress lines."""


ONE_ARM_TABLE = "left_table"
"""The one-arm world (BLOCKS.md: arm ``left``, one table ``table``) on the robot: the
left arm and its own table; the right arm stays at home."""


def on_the_robot(scenario: Scenario) -> Scenario:
    """The scenario in the robot's tables: a one-arm world's ``table`` is ``left_table``."""
    if scenario.kind.name != "one_arm":
        return scenario

    def rename(place: str | None) -> str | None:
        return ONE_ARM_TABLE if place == TABLE else place

    return replace(
        scenario,
        on={b: str(rename(p)) for b, p in scenario.on.items()},
        goals=tuple(GoalTower(g.blocks, ONE_ARM_TABLE) for g in scenario.goals),
        edits=tuple(replace(e, place=rename(e.place)) for e in scenario.edits),
    )


def one_arm_facts(eye: MindsEye) -> frozenset:
    """phi_{spatial,tr} for the one-arm world: the left arm and its table, as ``table``."""
    out = set()
    for fact in eye.facts():
        if fact[0] == "on" and fact[2] in scene.TABLES:
            if fact[2] == ONE_ARM_TABLE:
                out.add(("on", fact[1], TABLE))
        elif fact[0] == "on" or fact[1] == "left":
            out.add(fact)
    return frozenset(out)


def told_facts(eye: MindsEye, one_arm: bool) -> frozenset:
    """What the spatial node tells the TR node: the one-arm world's facts, or BLOCKS.md's."""
    return one_arm_facts(eye) if one_arm else tr_facts(eye)


def goal_lost(eye: MindsEye, scenario: Scenario, one_arm: bool) -> str | None:
    """What the mind's eye knows of the goal's blocks the TR node is not told of, for a
    stall's report (``spatial.lost_blocks``)."""
    wanted = [label for tower in scenario.goals for label in tower.blocks]
    return lost_blocks(eye, wanted, told_facts(eye, one_arm))


def one_arm_commands(actions: frozenset) -> frozenset:
    """psi_{tr,spatial} for the one-arm world: ``table`` is the left arm's own table."""
    return frozenset(
        (a[0], a[1], ONE_ARM_TABLE if a[2] == TABLE else a[2])
        if isinstance(a, tuple) and len(a) == 3
        else a
        for a in actions
    )


def build_world(scenario: Scenario, seed: int = 0) -> World:
    """The real world in the scenario's initial layout: each stack at a random spot
    of its table, turned by up to the scenario's ``conditions.yaw`` (seeded), its
    cameras as the conditions say."""
    scenario = on_the_robot(scenario)
    if scenario.holding:
        raise ScenarioError(f"{scenario.name}: the PyBullet robot starts with empty hands")
    rng = np.random.default_rng(seed)
    conditions = scenario.conditions
    world = World()
    light = conditions.light
    world.set_camera_conditions(
        light=(light.direction, light.ambient, light.diffuse, conditions.shadows),
        gain=conditions.brightness,
        pixel_noise=conditions.pixel_noise,
        seed=seed + 2000,
    )
    stacks: dict[str, list[list[str]]] = {}
    bottoms = [b for b, p in scenario.on.items() if p in scene.TABLES]
    for bottom in sorted(bottoms):
        stack = [bottom]
        while True:
            above = [b for b, p in scenario.on.items() if p == stack[-1]]
            if not above:
                break
            stack.append(above[0])
        stacks.setdefault(scenario.on[bottom], []).append(stack)
    for table in sorted(stacks):
        spots = scene.scatter(rng, len(stacks[table]), table, min_dist=0.1)
        for (x, y), stack in zip(spots, stacks[table], strict=True):
            yaw = float(rng.uniform(-conditions.yaw, conditions.yaw))
            for level, label in enumerate(stack, start=1):
                world.add_block(label, (x, y, scene.level_z(level) + 0.0005), yaw)
    world.settle(0.3)
    return world


def real_layout(world: World) -> dict[str, str]:
    """Ground truth, abstracted as the spatial node abstracts its scene: block -> place
    (blocks in a hand or falling are left out)."""
    positions = {b: world.block_pose(b)[0] for b in sorted(world.blocks)}
    layout = {b: support_of(b, positions) for b in positions}
    return {b: p for b, p in layout.items() if p is not None}


def real_goal_reached(world: World, goals: Sequence[GoalTower]) -> bool:
    """BLOCKS.md's finished state in the real world: the towers stand alone, no block held."""
    layout = real_layout(world)
    return len(layout) == len(world.blocks) and towers_stand(layout, goals)


class Demo:
    """The five-node hierarchy on a scenario; ``update()`` is one control period."""

    def __init__(
        self,
        program: Program,
        scenario: Scenario,
        tasks: Sequence[tuple[str, object]] | None = None,
        *,
        seed: int = 0,
        person: bool = True,
        person_scale: float = PERSON_SCALE,
        trace: Trace | None = None,
        report: Callable[[str], None] | None = None,
        engine: str = "fast",
    ) -> None:
        from robot.run import name_tasks

        self.tasks = list(tasks) if tasks is not None else name_tasks(scenario.tasks())
        self.one_arm = scenario.kind.name == "one_arm"
        scenario = on_the_robot(scenario)
        self.scenario = scenario
        self.world = build_world(scenario, seed)
        # a one-arm world has one table: a random person's move to another would take
        # the block out of the program's world (sussman with a random person, seed 4)
        tables = (ONE_ARM_TABLE,) if self.one_arm else tuple(scene.TABLES)
        edits = scenario.edits if person else ()
        self.person = ScenarioPerson(edits, seed, person_scale, tables=tables)
        self.world.actors.append(self.person)
        self.spatial = SpatialNode(self.world.spec)
        self.tr = TRNode(
            program,
            clock=lambda: self.world.time,
            tasks=self.tasks,
            trace=trace,
            on_report=as_text(report),
            engine=engine,
        )
        connections = [
            Connection(f"{arm}_controller", self.spatial.name, report_sensing(arm), arm_goals(arm))
            for arm in ARMS
        ]
        if self.one_arm:
            up = Connection(self.spatial.name, self.tr.name, one_arm_facts, one_arm_commands)
        else:
            up = Connection(self.spatial.name, self.tr.name, tr_facts, frozenset)
        connections.append(up)
        self.rig = Rig(self.world, [self.spatial, self.tr], connections)
        self.start_time = self.world.time

    @property
    def eye(self) -> MindsEye:
        return self.rig.active.node(self.spatial.name).belief

    @property
    def agent(self) -> Agent:
        return self.rig.active.node(self.tr.name).belief

    def update(self) -> None:
        self.rig.update()

    def reached(self) -> bool:
        return real_goal_reached(self.world, self.scenario.goals)

    def finished(self) -> bool:
        """The towers stand, the program rests and the person is done."""
        person = self.person.pending or self.person.hands
        return not self.agent.actions and not person and self.reached()

    def close(self) -> None:
        self.spatial.close()
        self.rig.close()

    def __enter__(self) -> Demo:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class DemoResult:
    reached: bool
    sim_time: float
    wall_time: float
    updates: int
    moves: int
    pickups: int
    failures: int
    interventions: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    layout: dict[str, str] = field(default_factory=dict)
    stalled: str | None = None
    """The ``stalled:`` line if the run stalled (``robot.stall``), else None."""

    @property
    def ratio(self) -> float:
        """Simulated seconds per wall second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")


def simulate_pybullet(
    demo: Demo,
    *,
    time_limit: float = TIME_LIMIT,
    on_update: Callable[[Demo], None] | None = None,
    stall_after: float = STALL_AFTER,
) -> DemoResult:
    """Run ``demo`` until it has finished, ``time_limit`` simulated seconds, or a stall
    (``robot.stall``: the program's percepts and actions unchanged and the person idle
    for a minute)."""
    t0 = wallclock.perf_counter()
    watch = StallWatch(demo.start_time, stall_after)
    stalled: str | None = None
    while demo.world.time < time_limit:
        demo.update()
        if on_update is not None:
            on_update(demo)
        if demo.finished():
            break
        now = demo.world.time
        state = frozenset(demo.agent.actions) | frozenset(demo.eye.facts())
        watch.observe(now, state, len(demo.person.log))
        to_come = bool(demo.person.pending or demo.person.hands)
        if watch.stalled(now, reached=demo.reached(), edits_to_come=to_come):
            explain = partial(why_not, demo.eye)
            lost = goal_lost(demo.eye, demo.scenario, demo.one_arm)
            reason = watch.quiet_for(now) + (f"; {lost}" if lost else "")
            stalled = describe_stall(demo.agent, reason, explain)
            break
    wall = wallclock.perf_counter() - t0
    eye = demo.eye
    log = demo.person.log
    return DemoResult(
        reached=demo.reached(),
        sim_time=demo.world.time - demo.start_time,
        wall_time=wall,
        updates=demo.rig.active.steps,
        moves=eye.moves,
        pickups=eye.pickups,
        failures=eye.failures,
        interventions=[f"[{i.time:7.2f}] {i.text}" for i in log if i.applied],
        skipped=[f"[{i.time:7.2f}] {i.text}" for i in log if not i.applied],
        layout=real_layout(demo.world),
        stalled=stalled,
    )


# ---------------------------------------------------------------- trc run --world pybullet


class _Progress:
    """Progress output: rules firing and resource waits (from the trace), the spatial
    node's events, the person's interventions, and a status line (simulated and wall
    time, moves, each task's rule): on a terminal one line kept up to date in place,
    otherwise written every ``PROGRESS_EVERY`` simulated seconds. Quiet: nothing."""

    def __init__(self, program: Program, out: IO[str], quiet: bool) -> None:
        self.out = out
        self.quiet = quiet
        self.program = program
        self.seen_person = 0
        self.next_line = 0.0
        self.time = 0.0
        self.live = not quiet and out.isatty()
        self.shown = 0
        """Width of the status line now on the terminal (0: none)."""
        self.wall0 = wallclock.perf_counter()
        self.next_redraw = 0.0

    def trace_event(self, event: dict[str, Any]) -> None:
        kind = event["event"]
        when = f"[{event['time']:7.2f}]"
        if kind in ("fired", "refired"):
            args = event.get("args") or []
            call = f"{event['proc']}({', '.join(args)})" if args else event["proc"]
            line = event.get("line")
            text = self.program.rule_text(line)
            verb = "fires" if kind == "fired" else "re-fires"
            self.write(f"{when} {event['task']}: {call} {verb} rule {event['rule']}: {text}")
        elif kind in ("wait", "acquire"):
            verb = "waits for" if kind == "wait" else "acquires"
            self.write(f"{when} {event['task']}: {verb} {', '.join(event['resources'])}")
        elif kind in ("task_start", "task_end"):
            self.write(f"{when} {kind.replace('_', ' ')} {event['task']}: {event['call']}")

    def write(self, text: str) -> None:
        if not self.quiet:
            self.clear()
            self.out.write(text + "\n")

    def clear(self) -> None:
        """Take the live status line off the terminal (before other output)."""
        if self.shown:
            self.out.write("\r" + " " * self.shown + "\r")
            self.shown = 0

    def status(self, demo: Demo) -> str:
        wall = wallclock.perf_counter() - self.wall0
        ratio = demo.world.time / wall if wall > 0 else 0.0
        return (
            f"[{demo.world.time:7.2f}] status: {wall:6.1f} s wall ({ratio:.1f}x), "
            f"{demo.eye.moves} moves; {video.status_rules(demo.agent)}"
        )

    def update(self, demo: Demo) -> list[str]:
        """Write what happened this update; returns the person's new interventions."""
        now = demo.world.time
        for text in demo.eye.events:
            self.write(f"[{now:7.2f}] {text}")
        demo.eye.events.clear()
        new = demo.person.log[self.seen_person :]
        self.seen_person = len(demo.person.log)
        for i in new:
            self.write(f"[{i.time:7.2f}] person{'' if i.applied else ' (skipped)'}: {i.text}")
        if self.quiet:
            return [i.text for i in new]
        if now >= self.next_line:
            self.next_line = now + PROGRESS_EVERY
            facts = " ".join(format_term(f) for f in demo.eye.facts())
            self.write(f"[{now:7.2f}] progress: {demo.eye.moves} moves; believes {facts}")
            if not self.live:
                self.write(self.status(demo))
        wall = wallclock.perf_counter()
        if self.live and wall >= self.next_redraw:
            self.next_redraw = wall + 0.25
            width = shutil.get_terminal_size().columns - 1
            line = self.status(demo)[:width]
            self.clear()
            self.out.write(line)
            self.shown = len(line)
        self.out.flush()
        return [i.text for i in new]


def wrist_views(demo: Demo) -> dict[str, video.WristView]:
    """Each wrist camera's last image and detections, and whether it looks now."""
    views = {}
    for arm, controller in demo.rig.controllers.items():
        seen = controller.last_seen
        looking = demo.rig.belief(arm).looking
        if seen is None:
            views[arm] = video.WristView(None, (), looking)
        else:
            views[arm] = video.WristView(seen[0], tuple(seen[1]), looking)
    return views


def capture(demo: Demo) -> video.Scene:
    """What the run's picture shows now (``video.capture``)."""
    return video.capture(demo.world, demo.eye, demo.agent, wrist_views(demo))


RECORD_EVERY = 20
"""Hierarchy updates (of 50 ms) per video frame: one a simulated second. Each is
painted and encoded in the recording's own process (``video.Recording``), which keeps
up with the run on a second core (``bench/bench_demo.py``: +8% wall time)."""
VIDEO_FPS = 6.0
"""The video's frame rate: it plays at 6 times the simulated speed."""


def run_pybullet(program: Program, tasks: list[tuple[str, object]] | None, args: Any) -> int:
    """``trc run PROGRAM --world pybullet [--scenario S] [--seed N] [--record FILE.mp4]
    [--snapshot DIR] [--trace FILE] [--mcap FILE.mcap] [--foxglove] [--quiet]``: the
    tower demonstration on the PyBullet robot.

    Prints progress (rules firing, the mind's eye's changes, the person's
    interventions, and a status line: kept up to date on a terminal, else every
    10 simulated seconds) unless quiet, then a summary; ``--trace`` writes the TR
    node's events as JSON lines, ``--mcap`` and ``--foxglove`` record the run for
    Foxglove (``robot.run_log``), ``--record`` writes an H.264 MP4 of the run's
    pictures, one every ``RECORD_EVERY`` updates, painted in the recording's own
    process (``video.Recording``). The run ends at
    ``--time-limit`` simulated seconds, or with a ``stalled:`` line once it stalls
    (``robot.stall``). Returns 0 if the goal was reached, 1 if not (stalled or out
    of time), 2 if the run could not start.
    """
    out, err = sys.stdout, sys.stderr
    try:
        scenario = load_scenario(getattr(args, "scenario", None) or DEFAULT_SCENARIO)
    except ScenarioError as e:
        print(f"trc run: {e}", file=err)
        return 2
    progress = _Progress(program, out, bool(getattr(args, "quiet", False)))
    trace = Trace()
    trace.listeners.append(progress.trace_event)
    try:
        log, trace_file = open_outputs(args, trace, robot=True)
    except TRError as e:
        print(f"trc run: {e}", file=err)
        return 2
    try:
        return _run(program, scenario, tasks, args, progress, trace, log)
    finally:
        close_outputs(log, trace_file)


def _run(
    program: Program,
    scenario: Scenario,
    tasks: list[tuple[str, object]] | None,
    args: Any,
    progress: _Progress,
    trace: Trace,
    log: Any,
) -> int:
    out, err = sys.stdout, sys.stderr
    quiet = progress.quiet
    seed = int(getattr(args, "seed", None) or 0)
    scale = float(getattr(args, "person_scale", None) or PERSON_SCALE)
    limit = float(getattr(args, "time_limit", None) or TIME_LIMIT)
    record = getattr(args, "record", None)
    snap_dir = getattr(args, "snapshot", None)
    try:
        demo = Demo(
            program,
            scenario,
            tasks,
            seed=seed,
            person_scale=scale,
            trace=trace,
            report=lambda m: print(f"[{progress.time:7.2f}] {m}", file=err),
            engine=getattr(args, "engine", "fast"),
        )
    except ScenarioError as e:
        print(f"trc run: {e}", file=err)
        return 2
    shots = 0

    def on_update(d: Demo) -> None:
        nonlocal shots
        progress.time = d.world.time
        if recorder_log is not None:
            recorder_log.update(d)  # (before the progress output drains the mind's eye's events)
        new = progress.update(d)
        frame = record is not None and d.rig.active.steps % RECORD_EVERY == 0
        png = None
        if snap_dir and new:
            shots += 1
            png = Path(snap_dir) / f"intervention_{shots:02d}_{d.world.time:06.2f}.png"
        if recording is not None and (frame or png):
            recording.add(capture(d), frame=frame, png=png)

    try:
        if snap_dir:
            Path(snap_dir).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        demo.close()
        print(f"trc run: cannot write snapshots in {snap_dir}: {e.strerror}", file=err)
        return 2
    try:
        recording = video.Recording(record, VIDEO_FPS) if record or snap_dir else None
    except OSError as e:
        demo.close()
        print(f"trc run: {e}", file=err)
        return 2
    frames, recording_failed = 0, False
    with demo:
        recorder_log = None
        if log is not None:
            from robot.run_log import PybulletRecorder

            recorder_log = PybulletRecorder(log, demo, drained=True)  # (by progress.update)
            recorder_log.attach()
            if log.url is not None:
                print(f"foxglove: serving live on {log.url}", file=err, flush=True)
        if not quiet:
            out.write(
                f"{scenario.name} on the PyBullet robot (seed {seed}): {scenario.description}\n"
            )
            out.write(f"goal: {'; '.join(str(g) for g in scenario.goals)}\n")
            out.write(f"tasks: {', '.join(f'{n} = {format_term(c)}' for n, c in demo.tasks)}\n")
            out.write(demo.rig.hierarchy.describe() + "\n")
        progress.wall0 = wallclock.perf_counter()  # the status line times the run itself
        try:
            result = simulate_pybullet(demo, time_limit=limit, on_update=on_update)
        finally:
            progress.clear()
            if recording is not None:
                try:
                    frames = recording.close()
                except OSError as e:
                    print(f"trc run: the recording failed: {e}", file=err)
                    recording_failed = True
            if recorder_log is not None:
                recorder_log.finish()
        write_summary(result, scenario.name, demo.agent.cycle_no, demo.agent.describe_tasks(), out)
        if record is not None:
            out.write(f"  video: {record} ({frames} frames)\n")
        if snap_dir:
            out.write(f"  snapshots: {shots} in {snap_dir}\n")
        if log is not None and log.path is not None:
            out.write(f"  mcap: {log.path} ({sum(log.counts.values())} messages)\n")
    if recording_failed:
        return 2
    return 0 if result.reached else 1


def write_summary(
    result: DemoResult,
    name: str,
    cycles: int,
    tasks: str,
    out: IO[str],
    processes: int | None = None,
) -> None:
    """The run's summary: in one process, or (``processes``) in a distributed run,
    whose coordinator knows the run from the nodes' last words alone."""
    verdict = "REACHED" if result.reached else "NOT reached"
    out.write(f"\n{name}: goal {verdict} at {result.sim_time:.2f} s simulated\n")
    stacks = " ".join(f"on({b}, {p})" for b, p in sorted(result.layout.items()))
    out.write(f"  final (real world): {stacks}\n")
    out.write(
        f"  {result.moves} moves ({result.pickups} pickups), {result.failures} failed "
        f"controller goals, {result.updates} hierarchy updates, {cycles} program cycles\n"
    )
    apart = f" ({processes} processes)" if processes else ""
    out.write(
        f"  wall {result.wall_time:.1f} s, {result.ratio:.2f} simulated seconds per wall "
        f"second{apart}\n"
    )
    out.write(
        f"  person: {len(result.interventions)} interventions handled, "
        f"{len(result.skipped)} skipped (illegal when due)\n"
    )
    if not result.reached:
        out.write("  tasks at the end:\n")
        for line in tasks.splitlines():
            out.write(f"    {line}\n")
        if result.stalled:
            out.write(result.stalled + "\n")
        else:
            out.write(f"time limit: {result.sim_time:.2f} s simulated, without the goal\n")
