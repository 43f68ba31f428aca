"""A world the REPL can step: ``trc repl PROGRAM --world symbolic|pybullet``.

``WorldSession.open`` builds the same cognitive hierarchy as ``trc run
--world`` (``robot.run`` for the symbolic blocks world, ``robot.pybullet_run``
for the PyBullet robot) and lets a driver advance it a step at a time, move
blocks with the person's hand, and look at the TR node's ``Agent``.

One step is one hierarchy update, cut at a different point from
``ActiveHierarchy.update()``: the session opens with a sensing update (the
program sees the world at the start and chooses its first actions), and each
step is then an action update (the actions go down, the world runs) followed
by a sensing update (the program sees the result). The sequence of node
updates is exactly that of ``simulate`` / ``simulate_pybullet``; only where a
step ends differs, so that between steps the agent's beliefs are those of the
world at ``time``, and its actions are the ones the next step commands.

The symbolic world steps by events, as in ``robot.run``: a step runs the
world to its next completion, person edit or program timer. The PyBullet
world steps by one 50 ms control period.

Lines describing what happens (the program's action changes, the world's
events, the person's edits, the goal reached or lost) go to ``say`` as they
happen, one line each, each starting with ``t=TIME:``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from pathlib import Path

from robot.blocks import BlocksWorld, Edit, GoalTower, goal_reached
from robot.run import WORLD_LABELS, goals_of_tasks, name_tasks, symbolic_hierarchy
from robot.scenario import Scenario, load_scenario
from trlang.program import Program
from trlang.runtime.agent import Agent, CycleOutput
from trlang.runtime.hierarchy import ActiveHierarchy
from trlang.runtime.tr_node import TRNode
from trlang.runtime.trace import Trace
from trlang.terms import format_term

__all__ = ["DEFAULT_SCENARIO", "KINDS", "RUN_LIMIT", "WorldSession", "format_time"]

DEFAULT_SCENARIO = "paper_labcot"
KINDS = ("symbolic", "pybullet")
RUN_LIMIT = 600.0
"""Simulated seconds a ``run`` without a duration goes on at most."""

BY_HAND = "by hand"
"""The note of the person's edits made with ``move``."""

Say = Callable[[str], None]
Stop = Callable[[], bool]


def format_time(time: float) -> str:
    """A clock reading as the REPL shows it: ``2.0``, ``1.05``."""
    time = float(time)
    return f"{time:g}" if time != int(time) else f"{time:.1f}"


def _never() -> bool:
    return False


def format_change(output: CycleOutput) -> str:
    """One cycle's action change, as the REPL prints it."""
    change = [f"stop {a}" for a in output.stop] + [f"start {a}" for a in output.start]
    return f"t={format_time(output.time)}: {', '.join(change)}"


def render_layout(layout: dict[str, str], tables: Sequence[str]) -> str:
    """Per table its stacks, top first: ``left_table: [c,b]  shared_table: -``."""
    above = {place: block for block, place in layout.items()}
    parts = []
    for table in tables:
        stacks = []
        for bottom in sorted(b for b, p in layout.items() if p == table):
            stack = [bottom]
            while stack[-1] in above and len(stack) <= len(layout):
                stack.append(above[stack[-1]])
            stacks.append("[" + ",".join(reversed(stack)) + "]")
        parts.append(f"{table}: {' '.join(stacks) or '-'}")
    return "  ".join(parts)


class WorldSession:
    """A world and the TR program on top of it, stepped by a driver (the REPL).

    Use ``WorldSession.open``; the subclasses are the two worlds.
    """

    kind = ""
    run_limit = RUN_LIMIT
    """The longest ``run()`` without a time (what the REPL says it stopped after)."""
    scenario: Scenario
    tasks: list[tuple[str, object]]
    goals: tuple[GoalTower, ...]
    tr: TRNode
    active: ActiveHierarchy
    program: Program

    def __init__(self) -> None:
        self.backlog: list[str] = []
        """Lines said before a driver set ``say`` (those of the opening sensing update)."""
        self.say: Say = self.backlog.append
        self.updates = 0
        """Steps taken (each one hierarchy update)."""
        self._outputs_seen = 0
        self._was_reached = False

    @staticmethod
    def open(
        program: Program,
        kind: str,
        scenario: str | Path | Scenario | None = None,
        tasks: Sequence[tuple[str, object]] | None = None,
        *,
        trace: Trace | None = None,
        report: Callable[[str], None] | None = None,
        person: bool = True,
        seed: int = 0,
        engine: str = "fast",
    ) -> WorldSession:
        """The session of ``program`` on world ``kind`` (``symbolic`` or ``pybullet``)
        in ``scenario`` (a ``Scenario``, a file or a shipped scenario's name;
        default ``paper_labcot``) with ``tasks`` (default: the scenario's, one per
        goal tower). ``person`` false leaves out the scenario's scripted person.
        Raises ``ScenarioError`` for a bad scenario, ``ValueError`` for a bad kind."""
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario or DEFAULT_SCENARIO)
        if kind == "symbolic":
            return SymbolicSession(program, scenario, tasks, trace, report, person, engine)
        if kind == "pybullet":
            return PyBulletSession(program, scenario, tasks, trace, report, person, seed, engine)
        raise ValueError(f"no world {kind!r} (the worlds are {', '.join(KINDS)})")

    # ------------------------------------------------------------ what every world has

    @property
    def agent(self) -> Agent:
        """The TR node's belief: the running program, whose store the REPL queries."""
        return self.active.node(self.tr.name).belief

    @property
    def time(self) -> float:
        raise NotImplementedError

    def reached(self) -> bool:
        """Whether the scenario's goal (the tasks' towers) holds in the world now."""
        raise NotImplementedError

    def finished(self) -> bool:
        """The goal holds and nothing more will happen by itself."""
        raise NotImplementedError

    def describe(self) -> str:
        """The world's layout, in one or two lines."""
        raise NotImplementedError

    def move(self, block: str, place: str) -> str:
        """The person's hand: move ``block`` onto ``place`` now, if that is legal;
        one line saying what happened. The program sees it at the next sensing
        update (``sense()``, or the next step)."""
        raise NotImplementedError

    @staticmethod
    def moved(line: str) -> bool:
        """Whether ``move`` said that the block moved."""
        return ": person: moved " in line

    def sense(self) -> None:
        """A sensing update at the current instant, where the world allows one."""

    def close(self) -> None:
        """Free the world's resources (the PyBullet clients)."""

    def _update(self) -> bool:
        """One step; whether anything changed."""
        raise NotImplementedError

    def header(self) -> list[str]:
        """What the session runs: scenario, goal, tasks, the scripted person."""
        s = self.scenario
        lines = [f"{self.kind} world, scenario {s.name}: {' '.join(s.description.split())}"]
        lines.append(f"goal: {'; '.join(str(g) for g in self.goals)}")
        lines.append(f"tasks: {', '.join(f'{n} = {format_term(c)}' for n, c in self.tasks)}")
        lines.extend(f"person: {e}" for e in self.person_script())
        expected = s.program()
        if Path(self.program.file).name != Path(expected).name:
            lines.append(f"note: scenario {s.name} is a {s.kind.name} world, for {expected}")
        return lines

    def person_script(self) -> list[str]:
        """The scripted person's edits still to come."""
        return []

    def goal_text(self) -> str:
        state = "reached" if self.reached() else "not reached"
        return f"goal {state}: {'; '.join(str(g) for g in self.goals)}"

    # ------------------------------------------------------------ stepping

    def step(self, n: int = 1, should_stop: Stop = _never) -> int:
        """Up to ``n`` steps, fewer if nothing changes any more or ``should_stop()``
        says so (checked before each step); the number of steps in which
        something changed (a step that changes nothing ends it and is not counted)."""
        taken = 0
        while taken < n and not should_stop():
            if not self._update():
                break
            taken += 1
        return taken

    def run(self, seconds: float | None = None, should_stop: Stop = _never) -> bool:
        """Advance the simulated time by ``seconds``, or (``None``) until the goal
        holds and all is quiet, nothing can change any more, or ``RUN_LIMIT``
        seconds. Returns false if ``should_stop()`` stopped it (checked before
        each step: Ctrl-C in the REPL)."""
        start = self.time
        end = start + (RUN_LIMIT if seconds is None else seconds)
        while self.time < end - 1e-9:
            if should_stop():
                return False
            if seconds is None and self.finished():
                break
            if not self._step_until(end):
                if seconds is not None:
                    self._idle_until(end)
                break
        return True

    def _step_until(self, end: float) -> bool:
        return self._update()

    def _idle_until(self, end: float) -> None:
        """Nothing will happen: let the clock stand at ``end``."""

    # ------------------------------------------------------------ the lines said

    def _say_outputs(self) -> None:
        new = self.tr.outputs[self._outputs_seen :]
        self._outputs_seen = len(self.tr.outputs)
        for output in new:
            self.say(format_change(output))

    def _say_goal(self) -> None:
        now = self.reached()
        if now != self._was_reached:
            self._was_reached = now
            verb = "reached" if now else "no longer holds"
            self.say(f"t={format_time(self.time)}: goal {verb}")


# ---------------------------------------------------------------- the symbolic world


class SymbolicSession(WorldSession):
    """``robot.run``'s two-node hierarchy: the event-stepped blocks world under the TR node."""

    kind = "symbolic"

    def __init__(
        self,
        program: Program,
        scenario: Scenario,
        tasks: Sequence[tuple[str, object]] | None,
        trace: Trace | None,
        report: Callable[[str], None] | None,
        person: bool,
        engine: str = "fast",
    ) -> None:
        super().__init__()
        self.program = program
        self.scenario = scenario
        self.tasks = list(tasks) if tasks is not None else name_tasks(scenario.tasks())
        one_arm = scenario.kind.name == "one_arm"
        self.goals = goals_of_tasks(self.tasks, one_arm) or scenario.goals
        self.world: BlocksWorld = scenario.make_world(person=person)
        built = symbolic_hierarchy(
            program,
            self.world,
            self.tasks,
            trace=trace,
            report=report,
            engine=engine,
            time_limit=math.inf,
        )
        self.sensing = built.sensing
        self.tr = built.tr
        self.world_node = built.world_node
        hierarchy = built.hierarchy
        self.active = hierarchy.start()
        self._events_seen = 0
        self._hidden: set[int] = set()  # ids of the events of ``move``: it says them itself
        self.active.sensing_update()
        self._say_new()

    @property
    def time(self) -> float:
        return self.world.time

    def reached(self) -> bool:
        return goal_reached(self.world, self.goals)

    def finished(self) -> bool:
        quiet = not self.agent.actions and not self.world.running()
        return quiet and not self.world.pending_edits() and self.reached()

    def person_script(self) -> list[str]:
        return [str(e) + (f" ({e.note})" if e.note else "") for e in self.world.pending_edits()]

    def describe(self) -> str:
        world = self.world
        running = ", ".join(format_term(a) for a in world.running().values())
        due = world.next_event_time()
        second = [f"running: {running or 'nothing'}"]
        if due is not None:
            second.append(f"next world event at t={format_time(due)}")
        if world.pending_edits():
            second.append(f"person: {world.pending_edits()[0]} next")
        return world.render() + "\n" + "; ".join(second)

    def move(self, block: str, place: str) -> str:
        world = self.world
        seen = len(world.events)
        edit = Edit(world.time, "move", block, place, BY_HAND)
        world.schedule([edit])
        world.advance(world.time)  # applies the edit now (and retries waiting commands)
        mine = next(
            (e for e in world.events[seen:] if e.kind in ("person", "person_skipped")), None
        )
        if mine is not None:
            self._hidden.add(id(mine))  # the returned line says it
        when = f"t={format_time(world.time)}: person:"
        if mine is not None and mine.kind == "person":
            return f"{when} moved {block} onto {place}"
        problem = mine.text.removeprefix(f"{edit} ({BY_HAND}): ") if mine else "not applied"
        return f"{when} cannot move {block} onto {place}: {problem}"

    def sense(self) -> None:
        self.active.sensing_update()
        self._say_new()

    def _update(self) -> bool:
        before = (self.world.time, len(self.world.events), len(self.tr.outputs))
        self.active.action_update()
        self._say_world()  # before the sensing update's cycles (and their trace lines)
        self.active.sensing_update()
        self.updates += 1
        after = (self.world.time, len(self.world.events), len(self.tr.outputs))
        self._say_new()
        return after != before

    def _step_until(self, end: float) -> bool:
        self.world_node.limit = end
        try:
            return self._update()
        finally:
            self.world_node.limit = math.inf

    def _idle_until(self, end: float) -> None:
        self.world.advance(end)
        self.active.sensing_update()
        self._say_new()

    def _say_new(self) -> None:
        self._say_world()
        self._say_outputs()
        self._say_goal()

    def _say_world(self) -> None:
        world = self.world
        new = world.events[self._events_seen :]
        self._events_seen = len(world.events)
        for event in new:
            if id(event) in self._hidden:
                self._hidden.discard(id(event))
                continue
            label = WORLD_LABELS.get(event.kind, event.kind + ":")
            self.say(f"t={format_time(event.time)}: {label} {event.text}")
        if any(e.kind in ("done", "person") for e in new):
            self.say(f"t={format_time(world.time)}: layout: {world.render()}")


# ---------------------------------------------------------------- the PyBullet robot


class PyBulletSession(WorldSession):
    """``robot.pybullet_run``'s five-node hierarchy; a step is one 50 ms control period."""

    kind = "pybullet"

    def __init__(
        self,
        program: Program,
        scenario: Scenario,
        tasks: Sequence[tuple[str, object]] | None,
        trace: Trace | None,
        report: Callable[[str], None] | None,
        person: bool,
        seed: int,
        engine: str = "fast",
    ) -> None:
        from robot.pybullet_run import Demo  # loads PyBullet only when asked for

        super().__init__()
        self.program = program
        self.scenario = scenario
        self.demo = Demo(
            program,
            scenario,
            tasks,
            seed=seed,
            person=person,
            trace=trace,
            report=report,
            engine=engine,
        )
        self.tasks = self.demo.tasks
        self.goals = scenario.goals
        self.tr = self.demo.tr
        self.active = self.demo.rig.active
        self._eye_seen = 0
        self._person_seen = 0
        self.active.sensing_update()
        self._say_new()

    @property
    def time(self) -> float:
        return self.demo.world.time

    def reached(self) -> bool:
        return self.demo.reached()

    def finished(self) -> bool:
        return self.demo.finished()

    def person_script(self) -> list[str]:
        person = self.demo.person
        return [
            f"{e.op} {e.block}"
            + (f" to {e.place}" if e.place else "")
            + f" at {format_time(e.time * person.scale)}"
            for e in person.pending
        ]

    def describe(self) -> str:
        from robot.pybullet_run import real_layout

        world = self.demo.world
        layout = real_layout(world)
        tables = self.scenario.kind.tables
        loose = sorted(set(world.blocks) - set(layout))
        first = "real world: " + render_layout(layout, tables)
        if loose:
            first += f"  in a hand or falling: {', '.join(loose)}"
        eye = self.demo.eye
        believed = render_layout(eye.layout(), tables)
        held = [f"{arm} holds {b}" for arm, b in sorted(eye.held.items()) if b]
        return first + "\nmind's eye: " + "  ".join([believed, *held])

    def move(self, block: str, place: str) -> str:
        demo = self.demo
        person = demo.person
        now = demo.world.time
        edit = Edit(now / person.scale, "move", block, place, BY_HAND)
        bisect.insort(person.pending, edit, key=lambda e: e.time)
        seen = len(person.log)
        person.act(demo.world)  # applies the edit now, if legal
        self._say_new(skip=edit)
        mine = next((i for i in person.log[seen:] if i.edit is edit), None)
        when = f"t={format_time(round(now, 6))}: person:"
        if mine is not None and mine.applied:
            return f"{when} moved {block} onto {place} (the robot sees it when a camera looks)"
        prefix = f"{edit} ({BY_HAND}): skipped, "
        problem = mine.text.removeprefix(prefix) if mine else "not applied"
        return f"{when} cannot move {block} onto {place}: {problem}"

    def close(self) -> None:
        self.demo.close()

    def _update(self) -> bool:
        self.active.action_update()
        self._say_new()
        self.active.sensing_update()
        self.updates += 1
        self._say_new()
        return True

    def _say_new(self, skip: Edit | None = None) -> None:
        now = format_time(round(self.time, 6))
        eye = self.demo.eye
        for text in eye.events[self._eye_seen :]:
            self.say(f"t={now}: {text}")
        self._eye_seen = len(eye.events)
        log = self.demo.person.log
        for i in log[self._person_seen :]:
            if i.edit is skip:
                continue
            self.say(f"t={format_time(round(i.time, 6))}: person: {i.text}")
        self._person_seen = len(log)
        self._say_outputs()
        self._say_goal()
