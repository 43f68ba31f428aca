"""The PyBullet robot across processes (``trc run --world pybullet --distributed``).

The plan (``trlang.distributed.plan``) of ``robot.pybullet_run``'s hierarchy:
the world (the simulator, with the person), the two arm controllers, the
spatial node (the mind's eye) and the TR node, each in a process of its own.
Every process builds the same ``Demo`` from the program, the scenario and the
seed, and runs one node of it; what crosses between them is carried by a
``ValueWire`` of the robot's messages: the world's frames (joint states and the
wrist cameras' colour and depth images), the controllers' motor commands and
reports, the spatial node's goals, and the terms between the spatial node and
the program. The coordinator ends the run as ``simulate_pybullet`` does, on what
the nodes say after each update: the goal reached with the program at rest and
the person done, the time limit, or a stall (``robot.stall``).

The TR node's clock is the world's: in its own process the world's physics does
not run, so its clock is kept there by counting the world's steps (``World.
keep_time``), as the world itself counts them: the same time, to the bit, at
every update.
"""

from __future__ import annotations

import sys
import time as wallclock
from collections.abc import Mapping, Sequence
from typing import IO, Any

from robot.belief import Sighting
from robot.camera import CameraSpec
from robot.controller import ArmReport
from robot.distributed import plan_identity, trace_to_file, world_clock
from robot.pybullet_run import (
    PERSON_SCALE,
    TIME_LIMIT,
    Demo,
    DemoResult,
    goal_lost,
    real_goal_reached,
    real_layout,
    write_summary,
)
from robot.scenario import Scenario, load_scenario
from robot.spatial import ARMS, why_not
from robot.stall import STALL_AFTER, StallWatch, fill_waiting, waiting_template
from robot.world import CameraCommand, Frame, GripperCommand, JointCommand
from trlang.distributed.values import ValueWire
from trlang.program import Program
from trlang.runtime.hierarchy import ActiveNode, Hierarchy
from trlang.terms import format_term, parse_term

Json = dict[str, Any]

#: the nodes, bottom up
NODES = ("world", *(f"{arm}_controller" for arm in ARMS), "spatial", "tr")

#: what crosses the robot's connections
WIRE = ValueWire(
    [Frame, CameraSpec, JointCommand, GripperCommand, CameraCommand, ArmReport, Sighting]
)


class PybulletPlan:
    """``robot.pybullet_run.Demo``'s hierarchy as a ``HierarchyPlan``."""

    wire = WIRE

    def __init__(
        self,
        program: Program,
        scenario: Scenario,
        tasks: Sequence[tuple[str, object]] | None = None,
        *,
        seed: int = 0,
        person_scale: float = PERSON_SCALE,
        engine: str = "fast",
        trace: str | None = None,
        time_limit: float = TIME_LIMIT,
        stall_after: float = STALL_AFTER,
    ) -> None:
        self.program = program
        self.scenario = scenario
        self.tasks = list(tasks) if tasks is not None else None
        self.seed = seed
        self.person_scale = person_scale
        self.engine = engine
        self.trace_path = trace
        self.time_limit = time_limit
        self.stall_after = stall_after
        self.demo: Demo | None = None
        # the coordinator's view of the run
        self._watch: StallWatch | None = None
        self._stalled_for: str | None = None
        self._started = wallclock.perf_counter()

    @classmethod
    def from_args(
        cls, program: Program, tasks: list[tuple[str, object]] | None, args: Any
    ) -> PybulletPlan:
        """The plan of ``trc run``/``trc node`` arguments (raises ``ScenarioError``)."""
        from robot.pybullet_run import DEFAULT_SCENARIO

        return cls(
            program,
            load_scenario(getattr(args, "scenario", None) or DEFAULT_SCENARIO),
            tasks,
            seed=int(getattr(args, "seed", None) or 0),
            person_scale=float(getattr(args, "person_scale", None) or PERSON_SCALE),
            engine=getattr(args, "engine", "fast"),
            trace=getattr(args, "trace", None),
            time_limit=float(getattr(args, "time_limit", None) or TIME_LIMIT),
        )

    # -- every process ----------------------------------------------------------------

    def node_names(self) -> list[str]:
        """The nodes, without building them (the coordinator runs none)."""
        return list(NODES)

    def identity(self) -> str:
        s = self.scenario
        world = [s.name, s.kind.name, sorted(s.on.items()), repr(s.goals), repr(s.edits)]
        world += [repr(s.conditions), self.seed, self.person_scale]
        tasks = [[n, format_term(c)] for n, c in self.tasks] if self.tasks is not None else None
        return plan_identity(self.program, world, tasks, self.time_limit)

    def build(self, free_running: bool) -> Hierarchy:
        trace, self._trace_file = trace_to_file(self.trace_path)
        self.demo = Demo(
            self.program,
            self.scenario,
            self.tasks,
            seed=self.seed,
            person_scale=self.person_scale,
            trace=trace,
            report=self._say,
            engine=self.engine,
        )
        return self.demo.rig.hierarchy

    def runs(self, name: str, free_running: bool) -> None:
        """This process runs node ``name``: the TR node keeps the world's clock
        (after each of its updates the world's physics has run one control
        period elsewhere)."""
        demo = self._demo()
        if name != demo.tr.name:
            return
        tr, world = demo.tr, demo.world
        act = tr.action_update

        def action_update(actions: frozenset, belief: Any) -> Any:
            out = act(actions, belief)
            world.keep_time()
            return out

        tr.action_update = action_update  # type: ignore[method-assign]

    def _demo(self) -> Demo:
        if self.demo is None:
            raise RuntimeError("the plan's hierarchy is not built")
        return self.demo

    def _say(self, message: str) -> None:
        now = self.demo.world.time if self.demo is not None else 0.0
        print(f"[{now:7.2f}] {message}", file=sys.stderr, flush=True)

    def status(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        demo = self._demo()
        if name == "world":
            person = demo.person
            return {
                "time": demo.world.time,
                "start": demo.start_time,
                "reached": real_goal_reached(demo.world, demo.scenario.goals),
                "person_log": len(person.log),
                "person_busy": bool(person.pending or person.hands),
            }
        if name == "spatial":
            eye = node.belief
            return {"facts": sorted(format_term(f) for f in eye.facts())}
        if name == "tr":
            agent = node.belief
            return {"actions": sorted(format_term(a) for a in agent.actions)}
        return {}

    def finish(self, name: str, node: ActiveNode[Any, Any, Any, Any]) -> Json:
        demo = self._demo()
        if name == "world":
            log = demo.person.log
            return {
                "time": demo.world.time,
                "start": demo.start_time,
                "reached": real_goal_reached(demo.world, demo.scenario.goals),
                "layout": real_layout(demo.world),
                "interventions": [f"[{i.time:7.2f}] {i.text}" for i in log if i.applied],
                "skipped": [f"[{i.time:7.2f}] {i.text}" for i in log if not i.applied],
            }
        if name == "spatial":
            eye = node.belief
            return {
                "moves": eye.moves,
                "pickups": eye.pickups,
                "failures": eye.failures,
                "jobs": _jobs(eye),
                "lost": goal_lost(eye, demo.scenario, demo.one_arm),
            }
        if name == "tr":
            if self._trace_file is not None:
                self._trace_file.close()
            agent = node.belief
            return {
                "cycles": agent.cycle_no,
                "actions": sorted(format_term(a) for a in agent.actions),
                "tasks": agent.describe_tasks() if agent.tasks else "",
                "waiting": waiting_template(agent),
            }
        return {}

    # -- the coordinator --------------------------------------------------------------

    def finished(self, step: int, statuses: Mapping[str, Json]) -> bool:
        """``simulate_pybullet``'s loop, on the nodes' statuses after update ``step``."""
        world, facts = statuses["world"], statuses["spatial"]["facts"]
        actions = statuses["tr"]["actions"]
        now = world["time"]
        if not actions and not world["person_busy"] and world["reached"]:
            return True
        if self._watch is None:
            self._watch = StallWatch(world["start"], self.stall_after)
        self._watch.observe(now, frozenset(actions) | frozenset(facts), world["person_log"])
        if self._watch.stalled(now, reached=world["reached"], edits_to_come=world["person_busy"]):
            self._stalled_for = self._watch.quiet_for(now)
            return True
        return now >= self.time_limit

    def clock(self, statuses: Mapping[str, Json]) -> float | None:
        return world_clock(statuses)

    def summarise(self, finals: Mapping[str, Json], steps: int, out: IO[str]) -> int:
        world, eye, tr = finals["world"], finals["spatial"], finals["tr"]
        stalled = None
        if self._stalled_for is not None:
            waiting = fill_waiting(tr["waiting"], lambda text: _why_not(text, eye["jobs"]))
            lost = f"; {eye['lost']}" if eye.get("lost") else ""
            stalled = f"stalled: {self._stalled_for}{lost}, without the goal: {waiting}"
        result = DemoResult(
            reached=world["reached"],
            sim_time=world["time"] - world["start"],
            wall_time=wallclock.perf_counter() - self._started,
            updates=steps,
            moves=eye["moves"],
            pickups=eye["pickups"],
            failures=eye["failures"],
            interventions=world["interventions"],
            skipped=world["skipped"],
            layout=world["layout"],
            stalled=stalled,
        )
        write_summary(result, self.scenario.name, tr["cycles"], tr["tasks"], out, len(NODES))
        return 0 if result.reached else 1


def _jobs(eye: Any) -> dict[str, str | None]:
    """Why the spatial node does not carry out each action it was asked for."""
    out: dict[str, str | None] = {}
    for arm in ARMS:
        job = eye.jobs[arm]
        if job is not None:
            command = job.command
            out[format_term(command)] = why_not(eye, command)
    return out


def _why_not(text: str, jobs: Mapping[str, str | None]) -> str | None:
    """``robot.spatial.why_not`` of an action's text, from the spatial node's
    last word on its jobs (``_jobs``)."""
    action = parse_term(text)
    if not (isinstance(action, tuple) and len(action) == 3 and action[1] in ARMS):
        return None
    return jobs[text] if text in jobs else "not started by the spatial node"
