"""Run a tower program on a simulated world: what ``trc run --world`` does.

    trc run programs/towers.tr --world symbolic --scenario robot/scenarios/paper_labcot.toml
    trc run programs/tower.tr --world symbolic --scenario sussman --quiet

The run is the paper's cognitive hierarchy with two nodes: the symbolic
blocks world as N0 (``robot.blocks``) and the TR program on top
(``TRNode``), wired by the framework (``trlang.runtime.hierarchy``). Each
``update()`` is one hierarchy step: the program senses the world's percept
snapshot at the world's clock, and its actions go down to the world.

The world node steps by events rather than by a fixed time step: after
applying the program's actions it advances straight to the next thing that
can change anything, the next completion of an action, the next person edit
or the next timer of the program. Nothing happens in between (the symbolic
world is exact), so the run is both fast and exact to the instant; a fixed
step would only add updates in which nothing changes, and round event times
to the step.

The run stops when the goal holds and everything is quiet: no action
commanded or running and no person edit still to come (so that a scripted
hindrance after the towers first stand is still seen and repaired), or at a
time limit, or when it is stalled (``robot.stall``): without the goal, nothing
can change any more, or the program's percepts and actions have not changed
and the person has not acted for a minute of simulated time with no edit
still to come. A
stall is an error: the run ends with a ``stalled:`` line naming what each
task waits for. ``simulate`` is the same loop as a library call, which the tests
and benchmarks use; ``run_world`` adds the progress output and the summary.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from robot.blocks import BlocksWorld, BlocksWorldNode, GoalTower, WorldEvent, goal_reached
from robot.stall import STALL_AFTER, StallWatch, describe_stall
from trlang.program import Program
from trlang.runtime.agent import Agent
from trlang.runtime.hierarchy import Connection, Hierarchy
from trlang.runtime.tr_node import TRNode, as_text
from trlang.runtime.trace import Trace, json_writer
from trlang.terms import format_term, list_items

__all__ = [
    "RunResult",
    "goals_of_tasks",
    "name_tasks",
    "run_world",
    "simulate",
]

TIME_LIMIT = 600.0
"""Simulated seconds after which a run gives up (a tower program that has not
finished by then is stuck: the largest scenarios need well under a minute)."""


# ---------------------------------------------------------------- the hierarchy


class _EventWorldNode(BlocksWorldNode):
    """The blocks world as N0, advancing to the next event instead of by a fixed step.

    ``wake`` gives the earliest time after now at which the node above may
    act by itself (its next timer), so that a ``min_time`` or a timed
    sequence runs out on time even when the world is quiet.
    """

    def __init__(self, world: BlocksWorld, wake: Callable[[], float | None], limit: float) -> None:
        super().__init__(world, step=1.0)
        self.wake = wake
        self.limit = limit

    def action_update(self, actions: frozenset, belief: BlocksWorld) -> BlocksWorld:
        belief.set_actions(actions, belief.time)
        times = [t for t in (belief.next_event_time(), self.wake()) if t is not None]
        target = min(times, default=None)
        if target is not None:
            belief.advance(min(max(target, belief.time), self.limit))
        return belief


class _PerceptFilter:
    """The sensing function phi from the world to the TR node.

    The world's snapshot, less any fact the program cannot take: a fact
    naming a block outside the program's ``block`` type, say, which the
    world knows but the program was not written for. Each such name (or a
    fact wrong in another way) is reported once, the first time it is seen,
    and its facts are left out, so the run goes on with the blocks the
    program knows (the paper's program stopped at an unknown block label).
    """

    def __init__(self, program: Program, report: Callable[[str], None]) -> None:
        self.program = program
        self.report = report
        self._verdict: dict[object, bool] = {}
        self._reported: set[object] = set()
        self.rejected: list[str] = []
        """What was reported, one line per unknown name or bad fact."""

    def __call__(self, world: BlocksWorld) -> frozenset:
        kept = []
        for fact in world.percepts():
            ok = self._verdict.get(fact)
            if ok is None:
                ok = self._check(fact, world.time)
                self._verdict[fact] = ok
            if ok:
                kept.append(fact)
        return frozenset(kept)

    def _check(self, fact: object, time: float) -> bool:
        problem = self.program.check_percept(fact)
        if problem is None:
            return True
        culprits = self._unfit_arguments(fact) or [fact]
        for culprit in culprits:
            if culprit in self._reported:
                continue
            self._reported.add(culprit)
            if culprit is fact:
                text = f"percept {format_term(fact)}: {problem}"
            else:
                text = f"{format_term(culprit)} (in {format_term(fact)}): {problem}"
            self.rejected.append(text)
            self.report(f"unknown to the program, ignored from {time:.2f} s on: {text}")
        return False

    def _unfit_arguments(self, fact: object) -> list[object]:
        """The arguments of ``fact`` that do not fit the percept's declared types."""
        if not isinstance(fact, tuple):
            return []
        sig = self.program.symbols.lookup(fact[0], len(fact) - 1)
        if sig is None:
            return []
        symbols = self.program.symbols
        return [
            arg
            for arg, texpr in zip(fact[1:], sig.arg_types, strict=True)
            if not symbols.has_type(arg, texpr)
        ]


# ---------------------------------------------------------------- tasks and goals


def name_tasks(calls: Iterable[object]) -> list[tuple[str, object]]:
    """Name the scenario's task calls by their towers' blocks (``lab`` for
    ``build([l, a, b], right_table)``), as the paper names LAB and COT."""
    named: list[tuple[str, object]] = []
    for k, call in enumerate(calls, start=1):
        name = f"task{k}"
        if isinstance(call, tuple) and len(call) >= 2:
            try:
                name = "".join(format_term(b) for b in list_items(call[1])) or name
            except (TypeError, ValueError):
                pass
        if any(name == n for n, _ in named):
            name = f"{name}{k}"
        named.append((name, call))
    return named


def goals_of_tasks(
    tasks: Iterable[tuple[str, object]], one_arm: bool
) -> tuple[GoalTower, ...] | None:
    """The goal towers the tasks build, or ``None`` if a task is not a tower call
    (``build(Blocks, Table)``, or ``make_tower(Blocks)`` in the one-arm world)."""
    goals = []
    for _, call in tasks:
        if not isinstance(call, tuple):
            return None
        try:
            if call[0] == "build" and len(call) == 3 and isinstance(call[2], str):
                goals.append(GoalTower(tuple(list_items(call[1])), call[2]))
            elif call[0] == "make_tower" and len(call) == 2 and one_arm:
                goals.append(GoalTower(tuple(list_items(call[1])), "table"))
            else:
                return None
        except (TypeError, ValueError):
            return None
    return tuple(goals)


# ---------------------------------------------------------------- the loop


@dataclass
class RunResult:
    """What a run did: the world at the end and the counts the summary reports."""

    world: BlocksWorld
    agent: Agent
    reached: bool
    quiet: bool
    time: float
    updates: int
    rejected: list[str] = field(default_factory=list)
    stalled: str | None = None
    """The ``stalled:`` line if the run stalled (``robot.stall``), else None."""

    @property
    def moves(self) -> int:
        return self.world.moves

    def count(self, kind: str) -> int:
        """How many world events of ``kind`` (``person``, ``ignored``, ``clash``, ...)."""
        return sum(1 for e in self.world.events if e.kind == kind)


def simulate(
    program: Program,
    world: BlocksWorld,
    tasks: Sequence[tuple[str, object]],
    goals: Sequence[GoalTower],
    *,
    time_limit: float = TIME_LIMIT,
    trace: Trace | None = None,
    report: Callable[[str], None] | None = None,
    on_update: Callable[[BlocksWorld, Agent], None] | None = None,
    engine: str = "fast",
    stall_after: float = STALL_AFTER,
) -> RunResult:
    """Run ``program`` with ``tasks`` on ``world`` (mutated in place) until the
    ``goals`` hold and all is quiet, or ``time_limit`` simulated seconds.

    ``on_update`` is called after every hierarchy update (for progress output).
    """
    report = report or (lambda message: None)
    sensing = _PerceptFilter(program, report)
    agent: Agent | None = None  # the TR node's belief, once the hierarchy is started

    def wake() -> float | None:
        return agent.next_timer() if agent is not None else None

    tr = TRNode(
        program,
        clock=lambda: world.time,
        tasks=tasks,
        trace=trace,
        on_report=as_text(report),
        engine=engine,
    )
    hierarchy = Hierarchy(
        [_EventWorldNode(world, wake, time_limit), tr],
        world="world",
        connections=[Connection("world", "tr", sensing=sensing, task_parameters=frozenset)],
    )
    active = hierarchy.start()
    agent = active.node("tr").belief
    watch = StallWatch(world.time, stall_after)
    seen_events = 0
    reached = quiet = False
    stalled: str | None = None

    def explain(action: object) -> str | None:
        return _why_not_done(world, action)

    while True:
        before = world.time
        active.update()
        if on_update is not None:
            on_update(world, agent)
        new_events = world.events[seen_events:]
        seen_events = len(world.events)
        state = frozenset(agent.actions) | frozenset(world.percepts())
        watch.observe(world.time, state, any(e.kind == "person" for e in new_events))
        reached = goal_reached(world, goals)
        quiet = not agent.actions and not world.running() and not world.pending_edits()
        if reached and quiet:
            break
        if world.time >= time_limit:
            break
        if watch.stalled(world.time, reached=reached, edits_to_come=bool(world.pending_edits())):
            stalled = describe_stall(agent, watch.quiet_for(world.time), explain)
            break
        if world.time == before and world.next_event_time() is None and agent.next_timer() is None:
            # Nothing can change any more: the world is idle and the program has
            # sensed it (a second update at the same instant changes nothing).
            active.update()
            if on_update is not None:
                on_update(world, agent)
            if world.time == before and world.next_event_time() is None:
                reached = goal_reached(world, goals)
                if not reached:
                    reason = f"at {world.time:.2f} s nothing can change any more"
                    stalled = describe_stall(agent, reason, explain)
                break
    world.set_actions(frozenset(), world.time)
    return RunResult(
        world, agent, reached, quiet, world.time, active.steps, sensing.rejected, stalled
    )


def _why_not_done(world: BlocksWorld, action: object) -> str | None:
    """The world's last word on ``action``: why it ignored it, if it did."""
    text = format_term(action) + ": "
    for event in reversed(world.events):
        if event.kind in ("ignored", "failed") and event.text.startswith(text):
            return f"the world {event.kind} it: {event.text[len(text) :]}"
    return None


# ---------------------------------------------------------------- trc run --world


class _Progress:
    """The progress lines of a run.

    For the program: one line per task and cycle with the rules it fired,
    from the highest procedure whose rule changed down to the deepest (each
    ``proc(args) #rule``), ending with the deepest rule's source text; and
    its resource waits and acquisitions. For the world: actions started,
    done, stopped or ignored, the person's edits, clashes, and the tables
    after every change.
    """

    def __init__(self, program: Program, out: IO[str]) -> None:
        self.out = out
        self.lines = program.source.splitlines()
        self.seen_world = 0
        self._chain: list[dict] = []

    def _rule_text(self, line: int | None) -> str:
        if not line or line > len(self.lines):
            return ""
        return " ".join(self.lines[line - 1].split())

    def trace_event(self, event: dict) -> None:
        kind = event["event"]
        if kind in ("fired", "refired"):
            if self._chain and (
                self._chain[-1]["cycle"] != event["cycle"]
                or self._chain[-1]["task"] != event["task"]
            ):
                self._flush_chain()
            self._chain.append(event)
            return
        self._flush_chain()
        when = f"[{event['time']:7.2f}]"
        if kind in ("wait", "acquire"):
            verb = "waits for" if kind == "wait" else "acquires"
            self.out.write(
                f"{when} {event['task']}: {verb} {', '.join(event['resources'])} "
                f"for {_call(event)}\n"
            )
        elif kind in ("task_start", "task_end"):
            extra = ""
            if kind == "task_end":
                error = f": {event['error']}" if "error" in event else ""
                extra = f" ({event.get('reason', '')}{error})"
            what = kind.replace("_", " ")
            self.out.write(f"{when} {what} {event['task']}: {event['call']}{extra}\n")

    def _flush_chain(self) -> None:
        if not self._chain:
            return
        first, last = self._chain[0], self._chain[-1]
        steps = " > ".join(f"{_call(e)} #{e['rule']}" for e in self._chain)
        text = self._rule_text(last.get("line"))
        self.out.write(f"[{first['time']:7.2f}] {first['task']}: {steps}: {text}\n")
        self._chain = []

    def world_events(self, world: BlocksWorld) -> None:
        """Print the world's new events, then its tables if a block moved."""
        self._flush_chain()
        new = world.events[self.seen_world :]
        for event in new:
            self.out.write(_show_world_event(event) + "\n")
        self.seen_world = len(world.events)
        if any(e.kind in ("done", "person") for e in new):
            self.out.write(f"[{world.time:7.2f}] world: {world.render()}\n")


def _call(event: dict) -> str:
    args = event.get("args") or []
    return f"{event['proc']}({', '.join(args)})" if args else event["proc"]


#: how each kind of world event is shown in progress output
WORLD_LABELS = {
    "start": "world: started",
    "done": "world: done",
    "stopped": "world: stopped",
    "ignored": "world: IGNORED",
    "failed": "world: FAILED",
    "clash": "world: CLASH",
    "person": "person:",
    "person_skipped": "person (skipped):",
}


def _show_world_event(event: WorldEvent) -> str:
    return f"[{event.time:7.2f}] {WORLD_LABELS.get(event.kind, event.kind + ':')} {event.text}"


def run_world(program: Program, tasks: list[tuple[str, object]] | None, args) -> int:
    """``trc run PROGRAM --world symbolic --scenario FILE [--task ...] [--quiet] [--trace FILE]``.

    ``FILE`` is a scenario file or the name of a shipped one (``paper_labcot``).
    The tasks are the scenario's (one per goal tower, named by its blocks:
    ``lab``, ``cot``) unless ``--task`` gives others; the goal is then the
    towers those tasks build. Progress goes to standard output as the run
    goes (unless ``--quiet``), then a summary; ``--trace`` writes every
    program event as a JSON line. The symbolic world is deterministic, so
    ``--seed`` changes nothing here (the PyBullet world uses it).

    The run ends at ``--time-limit`` simulated seconds (default 600), or
    earlier with a ``stalled:`` line if it stalls (``robot.stall``).
    Exit status 0 if the goal was reached, 1 if not (stalled or out of time),
    2 if the run could not start (no such world or scenario).
    """
    out = sys.stdout
    err = sys.stderr
    if args.world == "pybullet":
        from robot.pybullet_run import run_pybullet  # loads PyBullet only when asked for

        return run_pybullet(program, tasks, args)
    from robot.scenario import ScenarioError, load_scenario

    if not getattr(args, "scenario", None):
        print("trc run: --world symbolic needs --scenario FILE (or a scenario name)", file=err)
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as e:
        print(f"trc run: {e}", file=err)
        return 2
    if tasks is None:
        tasks = name_tasks(scenario.tasks())
    goals = goals_of_tasks(tasks, scenario.kind.name == "one_arm") or scenario.goals
    expected = Path(scenario.program()).name
    if Path(program.file).name != expected:
        print(
            f"trc run: note: scenario {scenario.name} is a {scenario.kind.name} world, "
            f"for {scenario.program()}",
            file=err,
        )

    quiet = bool(getattr(args, "quiet", False))
    trace = Trace()
    progress = _Progress(program, out)
    if not quiet:
        trace.listeners.append(progress.trace_event)
    trace_file = None
    if getattr(args, "trace", None):
        trace_file = open(args.trace, "w", encoding="utf-8")  # noqa: SIM115
        trace.listeners.append(json_writer(trace_file))

    def report(message: str) -> None:
        print(f"[{world.time:7.2f}] {message}", file=err, flush=True)

    world = scenario.make_world()
    if not quiet:
        out.write(f"{scenario.name}: {scenario.description}\n")
        out.write(f"goal: {'; '.join(str(g) for g in goals)}\n")
        out.write(f"tasks: {', '.join(f'{n} = {format_term(c)}' for n, c in tasks)}\n")
        out.write(f"[{0.0:7.2f}] world: {world.render()}\n")

    def on_update(world: BlocksWorld, agent: Agent) -> None:
        if not quiet:
            progress.world_events(world)
            out.flush()

    try:
        result = simulate(
            program,
            world,
            tasks,
            goals,
            trace=trace,
            report=report,
            on_update=on_update,
            engine=getattr(args, "engine", "fast"),
            time_limit=getattr(args, "time_limit", None) or TIME_LIMIT,
        )
    finally:
        if trace_file is not None:
            trace_file.close()
    if not quiet:
        progress.world_events(result.world)
    _summary(result, scenario.name, out)
    return 0 if result.reached else 1


def _summary(result: RunResult, name: str, out: IO[str]) -> None:
    world = result.world
    verdict = "REACHED" if result.reached else "NOT reached"
    out.write(f"\n{name}: goal {verdict} at {result.time:.2f} s simulated\n")
    out.write(f"  final: {world.render()}\n")
    out.write(
        f"  {world.moves} moves ({world.pickups} pickups), {result.updates} hierarchy updates, "
        f"{result.agent.cycle_no} program cycles\n"
    )
    handled = result.count("person")
    skipped = result.count("person_skipped")
    out.write(
        f"  person: {handled} intervention{'s' if handled != 1 else ''} handled"
        + (f", {skipped} skipped (illegal when due)" if skipped else "")
        + "\n"
    )
    out.write(
        f"  {world.clashes} clash{'es' if world.clashes != 1 else ''}, "
        f"{result.count('ignored')} ignored command{'s' if result.count('ignored') != 1 else ''}"
        + (f", {len(result.rejected)} unknown percept(s) ignored" if result.rejected else "")
        + "\n"
    )
    if not result.reached and result.agent.tasks:
        out.write("  tasks at the end:\n")
        for line in result.agent.describe_tasks().splitlines():
            out.write(f"    {line}\n")
    if result.stalled:
        out.write(result.stalled + "\n")
    elif not result.reached:
        out.write(f"time limit: {result.time:.2f} s simulated, without the goal\n")
