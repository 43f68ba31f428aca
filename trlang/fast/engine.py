"""``FastAgent``: the reference evaluator with the speed-ups of ``trlang.fast``.

It is ``ReferenceAgent``, whose walk, scheduling, updates and trace it keeps;
what it changes is how a frame's rule is chosen, which tasks a cycle
evaluates, and how the action diff is worked out:

- a frame's choice comes from generated code (``guards``, ``codegen``): one
  function for a procedure's rules where none can go on without its guard;
- with incremental evaluation (the default), a task is evaluated only if
  something it read changed, a timer of its ran out, or the resource queue
  moved while it waits (``incremental``); in it, a frame whose reads did not
  change keeps its choice; relation answers are cached (``relations``);
- a task whose reads change every cycle is evaluated eagerly (``eager``);
- a plain program whose tasks are all evaluated in full takes a shorter
  cycle (``plain``);
- actions are counted, not unioned (``actions``).

A task not evaluated would have continued in every frame; with ``continued``
tracing the engine writes those events as the reference does. An error in
generated code is looked at again with the meaning's closures, which place
it at its rule (and decide what it is).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import cast

from trlang.errors import Report, TRRuntimeError
from trlang.fast import accelerate
from trlang.fast import reads as read_names
from trlang.fast.actions import ActionTally
from trlang.fast.eager import EagerPolicy
from trlang.fast.incremental import ReadIndex, Timers, first_changed_rule, kept
from trlang.fast.plain import cycle_plain, is_plain
from trlang.fast.reads import NOW_READ, TASKS_READ
from trlang.fast.relations import RelationCache
from trlang.program import Program
from trlang.runtime.agent import CycleOutput, action_text
from trlang.runtime.reference import (
    CONTINUED,
    Asker,
    Choice,
    Frame,
    ReferenceAgent,
    Task,
)
from trlang.runtime.trace import Trace
from trlang.terms import equal_exactly, identical, undo


@dataclass(eq=False, slots=True)
class FastFrame(Frame):
    # what the rules tried by the last choice read, in rule order up to the
    # chosen one, and where each rule's reads begin in it (``marks`` None:
    # the choice cannot be kept: it was made untracked)
    reads: list = field(default_factory=list)
    marks: list[int] | None = None
    readset: frozenset | None = None  # ``reads`` as a set, made when first needed


@dataclass(eq=False, slots=True)
class FastTask(Task):
    # the reads the index lists it under: those of its current frames and
    # maybe some of earlier ones (see ``ReadIndex.record``)
    indexed: set = field(default_factory=set)
    grown: int = 0  # reads listed since its listing was last made exact
    deadline: float | None = None  # the earliest timer of its stack
    seen_version: int = -1  # the resource queue's version it last saw
    # the eager policy's state (``trlang.fast.eager``)
    streak: int = 0
    last_cycle: int = -1
    eager_until: int = 0
    eager_span: int = 0
    probing: bool = False
    quiet: int = 0


def _start_order(task: Task) -> int:
    return task.order


class FastAgent(ReferenceAgent):
    """A running program, fast. ``incremental=False`` evaluates every task
    every cycle (no reads recorded, no relation cache); ``plain_lane=False``
    keeps plain programs on the general cycle; ``eager`` tunes when tasks go
    eager. Every setting gives the same outputs and traces."""

    tasks: list[FastTask]  # type: ignore[assignment]  # (its tasks are FastTasks)

    def __init__(
        self,
        program: Program,
        tasks: Iterable[tuple[str, object]] | None = None,
        trace: Trace | None = None,
        on_report: Callable[[Report], None] | None = None,
        engine: str = "fast",
        *,
        incremental: bool = True,
        plain_lane: bool = True,
        eager: EagerPolicy | None = None,
    ) -> None:
        accelerate(program)
        super().__init__(program, tasks, trace, on_report)
        self.incremental = incremental
        self.cache = RelationCache() if incremental else None
        # what the generated code reads: the cache's answers, the reads being
        # recorded (None: untracked), the calls whose tables are being filled
        self.relation_cache = self.cache.answers if self.cache is not None else None
        self.reading: list | None = None
        self.tables_filling: set[tuple] = set()
        self.store.tracking = incremental
        self.index = ReadIndex()
        self.timers = Timers()
        self.eager = eager if eager is not None else EagerPolicy()
        self.tally = ActionTally(program.float_free)
        if program.float_free:  # (then ``==`` is identity of ground terms, and in C)
            self._identical = equal_exactly
        self._has_timers = any(
            r.min_time is not None or r.action_kind == "timed"
            for proc in program.procs.values()
            for r in proc.rules
        )
        self._plain = plain_lane and is_plain(program)
        self._exact = program.float_free  # (``==`` is identity of its terms)
        self._eager_plain = self.eager if incremental else None  # (the plain lane's)
        self._renames = read_names.renames
        self._fresh: list[FastTask] = []  # started, not yet evaluated
        # tasks to evaluate in the next cycle, whatever changes: those that
        # fired a commit_while rule, whose condition decides from then on
        # and was not looked at (nor its reads recorded) as it fired
        self._recheck: set[FastTask] = set()
        self._changed: set = set()  # this cycle's changes (the reads they affect)
        self._forced: set[FastTask] = set()  # this cycle's tasks whose every frame is chosen afresh
        self._read_dirty: set[FastTask] = set()  # this cycle's tasks evaluated for what they read
        self._force = True  # the task being evaluated is one of them
        self._rechosen = 0  # frames of the task being evaluated that chose again
        self._moved = False  # a frame of the task being evaluated changed its choice
        self._last_time: float | None = None
        self._tasks_changed = False
        self._by_name: dict[str, FastTask] = {}
        self._updating: list[Task] = []  # tasks with updates to run this cycle
        self._evaluating = False

    def remember_relation(self, call: tuple, found: object, reads: list) -> int:
        """(For the relation cache's users in ``guards``: see ``RelationCache.remember``.)"""
        cache = self.cache
        assert cache is not None, "a relation answer kept with no cache"
        if self.store.changes is None:  # (changes matter again: see plain.cycle_plain)
            self.store.changes = set()
        return cache.remember(call, found, reads)

    # ------------------------------------------------------------ driving

    def sense_facts(
        self,
        time: float,
        percepts: Iterable[object] | None = None,
        add: Iterable[object] = (),
        remove: Iterable[object] = (),
    ) -> list[CycleOutput]:
        if not self.started or not self._no_timer_due():
            return super().sense_facts(time, percepts, add, remove)
        # (``ReferenceAgent.sense_facts`` where no timer can be due: the update's cycle)
        time = float(time)
        if time > self.now:
            self.now = time
        if percepts is not None:
            changed = self.store.set_percepts(percepts)
        else:
            changed = self.store.edit_percepts(add, remove)
        if changed:
            self._due = True
        elif not self._due:
            return []
        return self._settle([])

    def advance(self, time: float) -> list[CycleOutput]:
        if self.started and self._no_timer_due():
            self.now = max(self.now, float(time))
            return []
        return super().advance(time)

    def _no_timer_due(self) -> bool:
        """Whether no timer is pending (which the reference would look for)."""
        return not self._has_timers or (self.incremental and not self.timers.timed)

    def next_timer(self) -> float | None:
        if self.incremental:  # (every task's next timer is kept up to date)
            return self.timers.next(self.now) if self.timers.timed else None
        return super().next_timer()

    # ------------------------------------------------------------ tasks

    def _new_task(self, name: str, call: object, order: int, stack: list[Frame]) -> Task:
        return FastTask(name, call, order, stack)

    def _frame(self, proc, call: object) -> Frame:
        return FastFrame(proc, call, tuple(call[1:]) if type(call) is tuple else ())

    def start_task(self, name: str, call: object, by: Asker = None) -> Task | None:
        task = cast(FastTask | None, super().start_task(name, call, by))
        if task is not None:
            self._by_name[name] = task
            self._fresh.append(task)
            self._tasks_changed = True
            self.eager.through = 0
        return task

    def _end_task(self, task: Task, reason: str, error: TRRuntimeError | None = None) -> None:
        if self._evaluating and self._cycle_tasks is None:  # (task/2 sees the cycle's start)
            self._cycle_tasks = self.running_tasks()
        if task.actions:
            self.tally.retally(task, task.actions, ())
        super()._end_task(task, reason, error)
        del self._by_name[task.name]
        self.index.unindex(task)
        self.timers.timed.discard(task)
        self.eager.forget(task)
        self._recheck.discard(task)
        if task in self._fresh:
            self._fresh.remove(task)
        self._tasks_changed = True

    # ------------------------------------------------------------ the cycle

    def cycle(self) -> CycleOutput | None:
        if self._plain and (
            not self.incremental
            or (
                (
                    self.eager.through > self.cycle_no
                    or self.eager.all_eager(self.tasks, self.cycle_no)
                )
                and not self._fresh
                and self._renames == read_names.renames
            )
        ):
            return cycle_plain(self)
        self.cycle_no += 1
        if self._released:
            self._released = set()
        changed = self.store.take_changes()
        if self._last_time != self.now:
            changed.add(NOW_READ)
            self._last_time = self.now
        if self._tasks_changed:
            changed.add(TASKS_READ)
            self._tasks_changed = False
        resources = self.resources
        version = resources.version
        cache = self.cache
        if cache is not None:  # (incremental evaluation)
            if self._renames != read_names.renames:  # old read names mean nothing now
                self._renames = read_names.renames
                self._forget_reads()
            if cache.answers and not cache.invalidate(changed):
                self._forget_reads()
            self._changed = changed
            dirty = self._dirty(changed)
        else:
            dirty = set(self.tasks)
        self._evaluating = True
        if self.trace.continued:
            for task in cast(list[FastTask], self._evaluation_order()):
                if task.ended:
                    continue
                if task in dirty or self._queue_moved(task):
                    self._evaluate(task)
                else:  # (what walking it would have written)
                    for frame in task.stack:
                        if frame.choice is not None:
                            self._emit_rule(CONTINUED, task, frame, frame.choice)
        elif not resources.holder and not resources.queue:  # no resource in play
            for task in sorted(dirty, key=_start_order) if len(dirty) > 1 else dirty:
                if not task.ended:
                    self._evaluate(task)
        else:  # those that hold resources, the queue, the others (``_evaluation_order``)
            queued = [self._by_name[name] for name in resources.queue]
            holding = {t for t in dirty if any(f.held for f in t.stack)}
            waiting = set(queued)
            for task in sorted(holding, key=_start_order):
                self._evaluate(task)
            for task in queued:  # (a release earlier in this cycle may admit them)
                if not task.ended and (task in dirty or self._queue_moved(task)):
                    self._evaluate(task)
            for task in sorted(dirty - holding - waiting, key=_start_order):
                if not task.ended:
                    self._evaluate(task)
        self._evaluating, self._cycle_tasks = False, None
        output = self._diff_actions() if self.tally.moved else None
        if self._updating:
            self._run_updates()
        if resources.version != version and (
            (self._released and resources.wanted(self._released)) or self._admissible()
        ):
            self._due = True
        return output

    def _queue_moved(self, task: FastTask) -> bool:
        """Whether a waiting task sees the resource queue changed since it
        last looked (so its admission must be looked at again)."""
        return self.resources.is_waiting(task.name) and task.seen_version != self.resources.version

    def _dirty(self, changed: set) -> set[FastTask]:
        """The tasks to evaluate: those started or with a timer run out
        (*forced*: every frame chosen afresh), the eager ones, those that
        read something that changed (which choose again only where it did),
        and those that fired a ``commit_while`` rule in the last cycle."""
        forced: set[FastTask] = set(self._fresh)
        self._fresh = []
        if self.timers.timed:
            forced.update(self.timers.due(self.now))
        dirty = forced | self.eager.tasks | self.index.touched(changed)
        if self._recheck:
            dirty |= self._recheck
            self._recheck = set()
        self._forced = forced
        self._read_dirty = dirty
        return dirty

    def _forget_reads(self) -> None:
        """Empty the relation cache and have every task chosen afresh: what was
        recorded of their reads can no longer be trusted."""
        if self.cache is not None:
            self.cache.clear()
        self._fresh.extend(t for t in self.tasks if t not in self._fresh)

    def _evaluate(self, task: FastTask, walk=None) -> None:  # type: ignore[override]
        before = task.actions
        if not self.incremental:
            super()._evaluate(task, walk)
            if not task.ended and task.actions is not before:
                self._retally(task, before)
            return
        eager, afresh = self.eager.is_eager(task, self.cycle_no)
        reads: list[int] = []
        if eager:
            self._moved = False
        else:
            self.reading = reads
            self._force = afresh or task in self._forced
            self._rechosen = 0
        try:
            super()._evaluate(task, walk)
        finally:
            self.reading = None
        if task.ended:
            return
        if task.actions is not before:
            self._retally(task, before)
        task.seen_version = self.resources.version
        if self._has_timers:
            self.timers.note(task, self.now)
        if eager:
            self.eager.after_eager(task, self._moved, self.cycle_no)
            return
        self.index.record(task, reads, self._rechosen == 0 and task in self._read_dirty)
        if self.eager.after_incremental(task, self._rechosen >= len(task.stack), self.cycle_no):
            self.index.unindex(task)

    def _fail_plain(self, task: Task, error: TRRuntimeError) -> None:
        """A task's evaluation in the plain lane failed (``plain.walk_plain``):
        an error of generated code (or too deep a recursion) is looked at
        again by the meaning, which says what it is and places it at its
        rule; the task ends."""
        try:
            if self._walking is not None:
                ReferenceAgent._choose(self, task, self._walking)
        except TRRuntimeError as placed:
            error = placed
        self._fail(task, self._walking, error)

    def _retally(self, task: Task, before: tuple) -> None:
        if not self._identical(task.actions, before):
            self.tally.retally(task, before, task.actions)

    # ------------------------------------------------------------ choosing a rule

    def _choose(self, task: Task, frame: FastFrame) -> tuple[Choice, str] | None:  # type: ignore[override]
        reading = self.reading
        if reading is None:  # untracked: an eager task, or full evaluation
            found = self._choose_untracked(task, frame)
        else:
            found = self._choose_tracked(task, frame, reading)
        if found is not None and found[1] is not CONTINUED:
            self._moved = True
            if found[0].rule.while_kind == "commit_while":
                self._recheck.add(task)  # type: ignore[arg-type]
        return found

    def _choose_untracked(self, task: Task, frame: FastFrame) -> tuple[Choice, str] | None:
        choose = frame.proc.accel.choose_untracked
        if choose is None:  # (a rule may go on without its guard: rule by rule)
            return super()._choose(task, frame)
        try:
            found = choose(self, frame.args)
        except (TRRuntimeError, RecursionError):
            return ReferenceAgent._choose(self, task, frame)
        if found is None:
            return None
        index, values, bindings = found
        return self._chosen(frame, frame.proc.rules[index], values, bindings)

    def _choose_tracked(
        self, task: Task, frame: FastFrame, task_reads: list
    ) -> tuple[Choice, str] | None:
        """The choice, its reads recorded with the frame (and added to the
        task's ``task_reads``): kept if none of them changed, else made again
        from the first rule whose reads did."""
        start = 0
        prev, marks = frame.choice, frame.marks
        if not self._force and prev is not None and marks is not None:
            if kept(frame, self._changed):
                return prev, CONTINUED  # (and what it read is listed already)
            if prev.rule.while_kind != "commit_while":
                start = first_changed_rule(frame, self._changed)
        reads = frame.reads[: marks[start]] if marks is not None and start else []
        marks = marks[:start] if marks is not None and start else []
        self._rechosen += 1
        self.reading = reads
        try:
            found = self._choose_from(task, frame, start, marks)
        finally:
            self.reading = task_reads
        task_reads.extend(reads)
        frame.reads, frame.marks, frame.readset = reads, marks, None
        return found

    def _choose_from(
        self, task: Task, frame: FastFrame, start: int, marks: list[int]
    ) -> tuple[Choice, str] | None:
        """Section 4's choice from rule ``start`` on (those above are known
        to be false), where the reads of each rule tried begin appended to
        ``marks``."""
        prev = frame.choice
        if (
            prev is not None
            and prev.rule.while_kind == "commit_while"
            and self._commits(frame, prev)
        ):
            return prev, CONTINUED
        choose = frame.proc.accel.choose
        if choose is not None:  # no rule goes on without its guard: one call
            try:
                found = choose(self, frame.args, start, marks)
            except (TRRuntimeError, RecursionError):
                return ReferenceAgent._choose(self, task, frame)
            if found is None:
                return None
            index, values, bindings = found
            return self._chosen(frame, frame.proc.rules[index], values, bindings)
        rules = frame.proc.rules
        reading = self.reading
        assert reading is not None, "a tracked choice with no reads to record"
        for index in range(start, len(rules)):
            marks.append(len(reading))
            found = self._try_rule(frame, rules[index])
            if found is not None:
                return found
        return None

    def _attempt(self, rule, args: tuple) -> tuple[list, tuple] | None:
        trail: list = []
        try:
            return rule.accel.attempt(self, args, trail)
        except (TRRuntimeError, RecursionError):  # (the meaning says what, and where)
            return ReferenceAgent._attempt(self, rule, args)
        finally:
            if trail:
                undo(trail, 0)

    def _holds_with(self, rule, part: str, args: tuple, bindings: tuple) -> bool:
        accel = rule.accel
        goal = accel.guard if part == "guard" else accel.while_cond
        if goal is None:
            return False
        trail: list = []
        try:
            return goal.holds(self, accel.env(args, bindings), trail)
        except (TRRuntimeError, RecursionError):
            return ReferenceAgent._holds_with(self, rule, part, args, bindings)
        finally:
            undo(trail, 0)

    def _make_choice(self, rule, bindings: tuple, values: list) -> Choice:
        kind = rule.action_kind
        if kind == "timed" or rule.min_time is not None:
            return super()._make_choice(rule, bindings, values)
        accel = rule.accel
        try:
            prims = accel.prims(values) if kind == "prims" else ()
            call = accel.call(values) if kind == "call" else None
        except (TRRuntimeError, RecursionError):
            return ReferenceAgent._make_choice(self, rule, bindings, values)
        return Choice(rule, bindings, self.now, values, prims, call)

    # ------------------------------------------------------------ actions and updates

    def _diff_actions(self) -> CycleOutput | None:
        output, stop, start = self.tally.diff(self.now, self.cycle_no)
        if output is None:
            return None
        self.actions = output.action_terms
        if self.trace.active:
            for action in stop:
                self._emit("stop", action=action_text(action))
            for action in start:
                self._emit("start", action=action_text(action))
        return output

    def _queue_updates(self, task: Task, choice: Choice) -> None:
        if not task.updates:
            self._updating.append(task)
        task.updates.append(choice)

    def _run_updates(self) -> None:
        updating, self._updating = self._updating, []
        for task in sorted(updating, key=_start_order):
            if task.ended:
                task.updates = []
            else:
                self._run_task_updates(task)


__all__ = ["FastAgent", "FastFrame", "FastTask", "identical"]
