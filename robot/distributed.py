"""The symbolic run across processes (``trc run --world symbolic --distributed``).

The plan (``trlang.distributed.plan``) of ``robot.run``'s hierarchy: every
process builds the same two nodes (``symbolic_hierarchy``) and runs one,
the blocks world N0 or the TR node, and the coordinator ends the run with
``robot.run``'s ``StopRule`` on what the nodes say after each update: the
world its clock, its next event, whether the goal holds and whether it is
busy; the program whether it is acting and its next timer. So a lockstep
run makes the same moves as the in-process one, update for update.

Free-running, the world follows the wall clock (``speed`` simulated seconds
a wall second) instead of jumping to its next event.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any

from robot.blocks import BlocksWorld, GoalTower, goal_reached
from robot.run import (
    TIME_LIMIT,
    EventWorldNode,
    StopRule,
    Summary,
    goals_of_tasks,
    name_tasks,
    print_summary,
    symbolic_hierarchy,
    world_said,
)
from robot.scenario import Scenario, load_scenario
from robot.stall import STALL_AFTER, StallWatch, fill_waiting, waiting_template
from trlang.program import Program
from trlang.runtime.hierarchy import ActiveNode, Hierarchy
from trlang.runtime.trace import Trace
from trlang.terms import format_term

Json = dict[str, Any]


class _WallClockWorldNode(EventWorldNode):
    """The blocks world on the wall clock: each update advances it to the
    wall time since its first update, times ``speed``."""

    def __init__(self, world: BlocksWorld, limit: float, speed: float) -> None:
        super().__init__(world, limit)
        self.speed = speed
        self._origin: float | None = None

    def action_update(self, actions: frozenset, belief: BlocksWorld) -> BlocksWorld:
        now = time.monotonic()
        if self._origin is None:
            self._origin = now - belief.time / self.speed
        self.started_at = belief.time
        belief.set_actions(actions, belief.time)
        belief.advance(min(max((now - self._origin) * self.speed, belief.time), self.limit))
        return belief


class LazyTraceFile:
    """A trace listener that opens its file at the first event, so that only
    the process that runs the TR node writes it."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.stream: IO[str] | None = None

    def __call__(self, event: dict[str, Any]) -> None:
        if self.stream is None:
            self.stream = open(self.path, "w", encoding="utf-8")  # noqa: SIM115
        self.stream.write(json.dumps(event) + "\n")

    def close(self) -> None:
        if self.stream is not None:
            self.stream.close()


def trace_to_file(path: str | None) -> tuple[Trace | None, LazyTraceFile | None]:
    """A plan's ``--trace``: the trace to give the TR node and the file it writes
    (opened by the process that runs that node alone), or neither."""
    if not path:
        return None, None
    file = LazyTraceFile(path)
    trace = Trace()
    trace.listeners.append(file)
    return trace, file


def plan_identity(program: Program, world: list[object], tasks: object, time_limit: float) -> str:
    """What every process of a run must agree on, as a short hash: the program, the
    world's description, the tasks and the time limit."""
    text = json.dumps([program.source, world, tasks, time_limit], default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def world_clock(statuses: Mapping[str, Json]) -> float | None:
    """A plan's clock: the world node's simulated time, once it has said it."""
    time = statuses.get("world", {}).get("time")
    return float(time) if isinstance(time, int | float) else None


class SymbolicPlan:
    """``robot.run``'s hierarchy as a ``HierarchyPlan``: nodes ``world`` and ``tr``."""

    def __init__(
        self,
        program: Program,
        scenario: Scenario,
        tasks: Sequence[tuple[str, object]] | None = None,
        *,
        engine: str = "fast",
        trace: str | None = None,
        time_limit: float = TIME_LIMIT,
        speed: float = 10.0,
        report: Callable[[str], None] | None = None,
        stall_after: float = STALL_AFTER,
    ) -> None:
        self.program = program
        self.scenario = scenario
        self.tasks = list(tasks) if tasks is not None else name_tasks(scenario.tasks())
        one_arm = scenario.kind.name == "one_arm"
        self.goals: tuple[GoalTower, ...] = goals_of_tasks(self.tasks, one_arm) or scenario.goals
        self.engine = engine
        self.trace_path = trace
        self.time_limit = time_limit
        self.speed = speed
        self._report = report
        self.rule = StopRule(time_limit)
        self.stall_after = stall_after
        self._watch: StallWatch | None = None
        self._stalled_for: str | None = None

    @classmethod
    def from_args(
        cls, program: Program, tasks: list[tuple[str, object]] | None, args: Any
    ) -> SymbolicPlan:
        """The plan of ``trc run``/``trc node`` arguments (raises ``ScenarioError``)."""
        return cls(
            program,
            load_scenario(args.scenario),
            tasks,
            engine=getattr(args, "engine", "fast"),
            trace=getattr(args, "trace", None),
            speed=getattr(args, "speed", 10.0),
            time_limit=float(getattr(args, "time_limit", None) or TIME_LIMIT),
        )

    # -- every process ----------------------------------------------------------------

    def identity(self) -> str:
        s = self.scenario
        world = [s.name, s.kind.name, sorted(s.on.items()), sorted(s.holding.items())]
        world += [repr(s.goals), repr(s.edits), s.duration]
        tasks = [[name, format_term(call)] for name, call in self.tasks]
        return plan_identity(self.program, world, tasks, self.time_limit)

    def build(self, free_running: bool) -> Hierarchy:
        self.world = self.scenario.make_world()
        self._start = self.world.time  # (the stall watch counts from here, as in one process)
        trace, self._trace_file = trace_to_file(self.trace_path)
        built = symbolic_hierarchy(
            self.program,
            self.world,
            self.tasks,
            trace=trace,
            report=self._report or self._say,
            engine=self.engine,
            time_limit=self.time_limit,
        )
        if free_running:
            # The same wiring, the world node on the wall clock instead.
            wall = _WallClockWorldNode(self.world, self.time_limit, self.speed)
            built = type(built)(
                Hierarchy([wall, built.tr], world="world", connections=built.hierarchy.connections),
                wall,
                built.tr,
                built.sensing,
            )
        self.built = built
        return built.hierarchy

    def _say(self, message: str) -> None:
        print(f"[{self.world.time:7.2f}] {message}", file=sys.stderr, flush=True)

    def status(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        if name == "world":
            world: BlocksWorld = node.belief
            return {
                "time": world.time,
                "start": self._start,
                "before": self.built.world_node.started_at,
                "next_event": world.next_event_time(),
                "reached": goal_reached(world, self.goals),
                "busy": bool(world.running()) or bool(world.pending_edits()),
                "edits_to_come": bool(world.pending_edits()),
                "person": sum(e.kind == "person" for e in world.events),
                "percepts": sorted(format_term(p) for p in world.percepts()),
            }
        agent = node.belief
        return {
            "acting": bool(agent.actions),
            "next_timer": agent.next_timer(),
            "actions": sorted(format_term(a) for a in agent.actions),
        }

    def finish(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        if name == "world":
            world: BlocksWorld = node.belief
            world.set_actions(frozenset(), world.time)
            return {
                "time": world.time,
                "reached": goal_reached(world, self.goals),
                "final": world.render(),
                "moves": world.moves,
                "pickups": world.pickups,
                "clashes": world.clashes,
                "events": [[e.time, e.kind, e.text] for e in world.events],
                "rejected": list(self.built.sensing.rejected),
            }
        if self._trace_file is not None:
            self._trace_file.close()
        agent = node.belief
        return {
            "cycles": agent.cycle_no,
            "tasks": agent.describe_tasks() if agent.tasks else "",
            "task_errors": agent.task_errors,
            "waiting": waiting_template(agent),
        }

    # -- the coordinator --------------------------------------------------------------

    def finished(self, step: int, statuses: Mapping[str, Json]) -> bool:
        """``robot.run.run_symbolic``'s loop, on the nodes' statuses after
        update ``step``: the stop rule, then the stall watch."""
        world, tr = statuses["world"], statuses["tr"]
        if self._watch is None:
            self._watch = StallWatch(world["start"], self.stall_after)
        state = frozenset(tr["actions"]) | frozenset(world["percepts"])
        self._watch.observe(world["time"], state, world["person"])
        if self.rule.done(
            before=world["before"],
            time=world["time"],
            next_event=world["next_event"],
            next_timer=tr["next_timer"],
            reached=lambda: bool(world["reached"]),
            quiet=not tr["acting"] and not world["busy"],
        ):
            return True
        if self._watch.stalled(
            world["time"], reached=world["reached"], edits_to_come=world["edits_to_come"]
        ):
            self._stalled_for = self._watch.quiet_for(world["time"])
            return True
        return False

    def clock(self, statuses: Mapping[str, Json]) -> float | None:
        return world_clock(statuses)

    def summarise(self, finals: Mapping[str, Json], steps: int, out: IO[str]) -> int:
        world, tr = finals["world"], finals["tr"]
        kinds = [e[1] for e in world["events"]]
        stalled = None
        reason = self._stalled_for
        if reason is None and not world["reached"] and world["time"] < self.time_limit:
            reason = f"at {world['time']:.2f} s nothing can change any more"
        if reason is not None:
            events = world["events"]
            said = [(kind, text) for _time, kind, text in events]
            waiting = fill_waiting(tr["waiting"], lambda action: world_said(said, action))
            stalled = f"stalled: {reason}, without the goal: {waiting}"
        summary = Summary(
            stalled=stalled,
            reached=world["reached"],
            time=world["time"],
            final=world["final"],
            moves=world["moves"],
            pickups=world["pickups"],
            updates=steps,
            cycles=tr["cycles"],
            person=kinds.count("person"),
            person_skipped=kinds.count("person_skipped"),
            clashes=world["clashes"],
            ignored=kinds.count("ignored"),
            rejected=len(world["rejected"]),
            tasks=tr["tasks"],
        )
        print_summary(summary, self.scenario.name, out)
        return 0 if summary.reached else 1
