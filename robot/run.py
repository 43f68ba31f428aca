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
from typing import IO, Any

from robot.blocks import BlocksWorld, BlocksWorldNode, GoalTower, WorldEvent, goal_reached
from robot.stall import STALL_AFTER, StallWatch, describe_stall
from trlang.errors import TRError
from trlang.program import Program
from trlang.runtime.agent import Agent
from trlang.runtime.hierarchy import Connection, Hierarchy, Policy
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


CLOCK = "$clock"
"""``'$clock'(T)``: the world's time T, sensed with its percepts by the TR node."""
WAKE = "$wake"
"""``'$wake'(T)``: the TR node's next timer T, sent down to the world with its actions."""


class EventWorldNode(BlocksWorldNode):
    """The blocks world as N0, advancing to the next event instead of by a fixed step.

    Its task parameters are the program's actions and, as ``'$wake'(T)``, the
    earliest time T after now at which the node above may act by itself (its
    next timer), so that a ``min_time`` or a timed sequence runs out on time
    even when the world is quiet. All the two nodes know of each other thus
    goes through their connection, which lets them run in two processes.
    """

    def __init__(self, world: BlocksWorld, limit: float) -> None:
        super().__init__(world, step=1.0)
        self.limit = limit
        self.wake: float | None = None
        self.started_at = world.time
        """The world's time when its last action update began."""

    def select_policy(self, task_parameters: frozenset) -> Policy:
        wakes = [t[1] for t in task_parameters if _is_marker(t, WAKE)]
        self.wake = min(wakes, default=None)
        commanded = frozenset(t for t in task_parameters if not _is_marker(t, WAKE))
        return lambda world: commanded

    def action_update(self, actions: frozenset, belief: BlocksWorld) -> BlocksWorld:
        self.started_at = belief.time
        belief.set_actions(actions, belief.time)
        times = [t for t in (belief.next_event_time(), self.wake) if t is not None]
        target = min(times, default=None)
        if target is not None:
            belief.advance(min(max(target, belief.time), self.limit))
        return belief


def _is_marker(term: object, name: str) -> bool:
    return type(term) is tuple and len(term) == 2 and term[0] == name


def without_markers(observations: Iterable[object]) -> list[object]:
    """The percepts among a TR node's observations: not the world's clock
    (``'$clock'(T)``), which travels with them but is not a fact."""
    return [o for o in observations if not _is_marker(o, CLOCK)]


class _WorldClockTRNode(TRNode):
    """The TR node whose clock is the world's time, sensed as ``'$clock'(T)``,
    and whose task parameters for the world carry its next timer (``'$wake'(T)``)."""

    def __init__(
        self,
        program: Program,
        tasks: Sequence[tuple[str, object]],
        trace: Trace | None,
        report: Callable[[str], None],
        engine: str,
        start: float,
    ) -> None:
        super().__init__(
            program,
            clock=lambda: self.now,
            tasks=tasks,
            trace=trace,
            on_report=as_text(report),
            engine=engine,
        )
        self.now = start
        self.agent: Agent | None = None

    def initial_belief(self) -> Agent:
        self.agent = super().initial_belief()
        return self.agent

    def observation_update(self, observations: frozenset, belief: Agent) -> Agent:
        clock = [o for o in observations if _is_marker(o, CLOCK)]
        if clock:
            self.now = clock[0][1]
        return super().observation_update(observations.difference(clock), belief)

    def task_parameters(self, actions: frozenset) -> frozenset:
        """psi from the program to the world: its actions and its next timer."""
        due = self.agent.next_timer() if self.agent is not None else None
        return frozenset(actions) if due is None else frozenset(actions) | {(WAKE, due)}


@dataclass
class SymbolicHierarchy:
    """The two nodes of a symbolic run, wired (``symbolic_hierarchy``)."""

    hierarchy: Hierarchy
    world_node: EventWorldNode
    tr: _WorldClockTRNode
    sensing: _PerceptFilter


def symbolic_hierarchy(
    program: Program,
    world: BlocksWorld,
    tasks: Sequence[tuple[str, object]] | None,
    *,
    trace: Trace | None = None,
    report: Callable[[str], None] | None = None,
    engine: str = "fast",
    time_limit: float = TIME_LIMIT,
) -> SymbolicHierarchy:
    """The paper's hierarchy on the symbolic world: the world N0 under the TR node.

    phi is the world's percepts (less those the program cannot take) and its
    clock; psi is the program's actions and its next timer.
    """
    report = report or (lambda message: None)
    sensing = _PerceptFilter(program, report)
    tr = _WorldClockTRNode(program, tasks, trace, report, engine, world.time)  # type: ignore[arg-type]
    world_node = EventWorldNode(world, time_limit)

    def percepts_and_clock(world: BlocksWorld) -> frozenset:
        return sensing(world) | {(CLOCK, world.time)}

    hierarchy = Hierarchy(
        [world_node, tr],
        world="world",
        connections=[
            Connection(
                "world", "tr", sensing=percepts_and_clock, task_parameters=tr.task_parameters
            )
        ],
    )
    return SymbolicHierarchy(hierarchy, world_node, tr, sensing)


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
    observers: Sequence[Callable[[str, frozenset], None]] = (),
    stall_after: float = STALL_AFTER,
) -> RunResult:
    """Run ``program`` with ``tasks`` on ``world`` (mutated in place) until the
    ``goals`` hold and all is quiet, or ``time_limit`` simulated seconds.

    ``on_update`` is called after every hierarchy update (for progress output);
    ``observers`` see each node's observations (``ActiveHierarchy.observers``).
    """
    built = symbolic_hierarchy(
        program, world, tasks, trace=trace, report=report, engine=engine, time_limit=time_limit
    )
    active = built.hierarchy.start()
    active.observers.extend(observers)
    agent: Agent = active.node("tr").belief
    rule = StopRule(time_limit)
    watch = StallWatch(world.time, stall_after)
    seen_events = 0
    person_edits = 0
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
        person_edits += sum(e.kind == "person" for e in new_events)
        watch.observe(world.time, state, person_edits)
        running = bool(world.running()) or bool(world.pending_edits())
        if rule.done(
            before=before,
            time=world.time,
            next_event=world.next_event_time(),
            next_timer=agent.next_timer(),
            reached=lambda: goal_reached(world, goals),
            quiet=not agent.actions and not running,
        ):
            break
        if watch.stalled(
            world.time,
            reached=goal_reached(world, goals),
            edits_to_come=bool(world.pending_edits()),
        ):
            stalled = describe_stall(agent, watch.quiet_for(world.time), explain)
            break
    world.set_actions(frozenset(), world.time)
    reached = goal_reached(world, goals)
    if stalled is None and not reached and world.time < time_limit:
        # (the stop rule found that nothing can change any more)
        stalled = describe_stall(
            agent, f"at {world.time:.2f} s nothing can change any more", explain
        )
    return RunResult(
        world,
        agent,
        reached,
        rule.quiet,
        world.time,
        active.steps,
        built.sensing.rejected,
        stalled,
    )


def _why_not_done(world: BlocksWorld, action: object) -> str | None:
    """The world's last word on ``action``: why it ignored it, if it did."""
    return world_said(((e.kind, e.text) for e in world.events), format_term(action))


def world_said(events: Iterable[tuple[str, str]], action: str) -> str | None:
    """Why the world ignored or failed the action whose text is ``action``,
    from its events (kind and text, in order), if it did: the last such word."""
    head = action + ": "
    said = None
    for kind, text in events:
        if kind in ("ignored", "failed") and text.startswith(head):
            said = f"the world {kind} it: {text[len(head) :]}"
    return said


class StopRule:
    """When a symbolic run ends, from what the world and the program say after
    each update (the same rule in process and across processes).

    It ends when the goal holds and all is quiet (nothing commanded or
    running, no person edit to come), at the time limit, or when nothing can
    change any more: an update left the world's clock where it was with no
    event or timer due, and one more update (for the program to sense the
    idle world) changed nothing either.
    """

    def __init__(self, time_limit: float) -> None:
        self.time_limit = time_limit
        self.quiet = False
        self._probing: float | None = None

    def done(
        self,
        *,
        before: float,
        time: float,
        next_event: float | None,
        next_timer: float | None,
        reached: Callable[[], bool],
        quiet: bool,
    ) -> bool:
        if self._probing is not None:
            probing, self._probing = self._probing, None
            return time == probing and next_event is None
        self.quiet = quiet
        if quiet and reached():
            return True
        if time >= self.time_limit:
            return True
        if time == before and next_event is None and next_timer is None:
            self._probing = before
        return False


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
        self.program = program
        self.seen_world = 0
        self._chain: list[dict] = []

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
        text = self.program.rule_text(last.get("line"))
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


FOXGLOVE_EXTRA = "pip install 'trlang[foxglove]'"


def open_run_log(args: Any, robot: bool) -> Any:
    """The ``robot.run_log.RunLog`` that ``--mcap FILE`` and ``--foxglove`` ask for
    (``None`` if neither). Raises ``TRError`` with a message for the user if it
    cannot start (the file, the port) or foxglove-sdk is not installed."""
    path = getattr(args, "mcap", None)
    serve = bool(getattr(args, "foxglove", False))
    if path is None and not serve:
        return None
    try:
        from robot import run_log
    except ImportError as e:
        raise TRError(f"--mcap and --foxglove need foxglove-sdk: {FOXGLOVE_EXTRA} ({e})") from e
    topics = run_log.TOPICS if robot else [t for t in run_log.TOPICS if t not in run_log.ROBOT_ONLY]
    port = getattr(args, "foxglove_port", None)
    return run_log.RunLog(
        path, serve=serve, port=run_log.DEFAULT_PORT if port is None else port, topics=topics
    )


def open_outputs(args: Any, trace: Trace, robot: bool) -> tuple[Any, IO[str] | None]:
    """What a world run writes besides its progress: the run log (``open_run_log``)
    and the ``--trace FILE``, whose writer joins ``trace``'s listeners. Raises
    ``TRError`` with a message for the user if either cannot be opened (and leaves
    nothing open)."""
    log = open_run_log(args, robot=robot)
    path = getattr(args, "trace", None)
    try:
        trace_file = open(path, "w", encoding="utf-8") if path else None  # noqa: SIM115
    except OSError as e:
        close_outputs(log, None)
        raise TRError(f"cannot write {path}: {e.strerror}") from None
    if trace_file is not None:
        trace.listeners.append(json_writer(trace_file))
    return log, trace_file


def close_outputs(log: Any, trace_file: IO[str] | None) -> None:
    """Close what ``open_outputs`` opened."""
    if trace_file is not None:
        trace_file.close()
    if log is not None:
        log.close()


def run_world(program: Program, tasks: list[tuple[str, object]] | None, args) -> int:
    """``trc run PROGRAM --world symbolic --scenario FILE [--task ...] [--quiet] [--trace FILE]
    [--mcap FILE.mcap] [--foxglove]``.

    ``FILE`` is a scenario file or the name of a shipped one (``paper_labcot``).
    The tasks are the scenario's (one per goal tower, named by its blocks:
    ``lab``, ``cot``) unless ``--task`` gives others; the goal is then the
    towers those tasks build. Progress goes to standard output as the run
    goes (unless ``--quiet``), then a summary; ``--trace`` writes every
    program event as a JSON line; ``--mcap`` and ``--foxglove`` record the run
    for Foxglove (``robot.run_log``). The symbolic world is deterministic, so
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
    try:
        log, trace_file = open_outputs(args, trace, robot=False)
    except TRError as e:
        print(f"trc run: {e}", file=err)
        return 2

    def report(message: str) -> None:
        print(f"[{world.time:7.2f}] {message}", file=err, flush=True)

    world = scenario.make_world()
    recorder = None
    if log is not None:
        from robot.run_log import SymbolicRecorder

        recorder = SymbolicRecorder(log, world)
        trace.listeners.append(recorder.trace_event)
        recorder.update(world, None)
        if log.url is not None:
            print(f"foxglove: serving live on {log.url}", file=err, flush=True)
    if not quiet:
        out.write(f"{scenario.name}: {scenario.description}\n")
        out.write(f"goal: {'; '.join(str(g) for g in goals)}\n")
        out.write(f"tasks: {', '.join(f'{n} = {format_term(c)}' for n, c in tasks)}\n")
        out.write(f"[{0.0:7.2f}] world: {world.render()}\n")

    def on_update(world: BlocksWorld, agent: Agent) -> None:
        if recorder is not None:
            recorder.update(world, agent)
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
            observers=[recorder.observe] if recorder is not None else [],
            time_limit=getattr(args, "time_limit", None) or TIME_LIMIT,
        )
        if recorder is not None:
            recorder.update(result.world, result.agent)  # (the actions stopped at the end)
            recorder.finish()
    finally:
        close_outputs(log, trace_file)
    if not quiet:
        progress.world_events(result.world)
    print_summary(result, scenario.name, out)
    if log is not None and log.path is not None:
        out.write(f"  mcap: {log.path} ({sum(log.counts.values())} messages)\n")
    return 0 if result.reached else 1


@dataclass
class Summary:
    """What a run's summary says (in process from a ``RunResult``, across
    processes from the nodes' final words)."""

    reached: bool
    time: float
    final: str
    moves: int
    pickups: int
    updates: int
    cycles: int
    person: int
    person_skipped: int
    clashes: int
    ignored: int
    rejected: int
    tasks: str
    """The program's tasks at the end (``Agent.describe_tasks``), '' if none."""
    stalled: str | None = None
    """The ``stalled:`` line (``robot.stall``), in process and across processes."""

    @classmethod
    def of(cls, result: RunResult) -> Summary:
        world = result.world
        return cls(
            reached=result.reached,
            time=result.time,
            final=world.render(),
            moves=world.moves,
            pickups=world.pickups,
            updates=result.updates,
            cycles=result.agent.cycle_no,
            person=result.count("person"),
            person_skipped=result.count("person_skipped"),
            clashes=world.clashes,
            ignored=result.count("ignored"),
            rejected=len(result.rejected),
            tasks=result.agent.describe_tasks() if result.agent.tasks else "",
            stalled=result.stalled,
        )


def print_summary(result: RunResult | Summary, name: str, out: IO[str]) -> None:
    s = result if isinstance(result, Summary) else Summary.of(result)
    verdict = "REACHED" if s.reached else "NOT reached"
    out.write(f"\n{name}: goal {verdict} at {s.time:.2f} s simulated\n")
    out.write(f"  final: {s.final}\n")
    out.write(
        f"  {s.moves} moves ({s.pickups} pickups), {s.updates} hierarchy updates, "
        f"{s.cycles} program cycles\n"
    )
    out.write(
        f"  person: {s.person} intervention{'s' if s.person != 1 else ''} handled"
        + (f", {s.person_skipped} skipped (illegal when due)" if s.person_skipped else "")
        + "\n"
    )
    out.write(
        f"  {s.clashes} clash{'es' if s.clashes != 1 else ''}, "
        f"{s.ignored} ignored command{'s' if s.ignored != 1 else ''}"
        + (f", {s.rejected} unknown percept(s) ignored" if s.rejected else "")
        + "\n"
    )
    if not s.reached and s.tasks:
        out.write("  tasks at the end:\n")
        for line in s.tasks.splitlines():
            out.write(f"    {line}\n")
    if s.stalled:
        out.write(s.stalled + "\n")
    elif not s.reached:
        out.write(f"time limit: {s.time:.2f} s simulated, without the goal\n")
