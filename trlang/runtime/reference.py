"""The reference evaluator: LANGUAGE.md sections 4 and 5 in code.

This is the meaning of a running program, written once and plainly: every
cycle walks every task's call stack from its root, every guard is proved by
the plain closures of ``trlang.compiler``, and nothing is cached or skipped.
The fast engine (``trlang.fast``) is a layer over this class that must give
the same outputs and the same trace, event for event; the differential tests
(``tests/test_differential.py``) hold it to that. Where LANGUAGE.md is silent,
the choices are those of ``docs/language.md``.

Time is whatever the driver says it is (``sense_facts``, ``advance``): the
agent never reads a clock, so a run is a function of its inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from trlang.compiler import Proc, Rule, ground_value
from trlang.errors import Report, Span, TRRuntimeError
from trlang.limits import MAX_CALL_DEPTH, MAX_TASKS, MAX_TERM_DEPTH, MIN_PERIOD
from trlang.program import Program
from trlang.runtime.agent import Agent, CycleOutput, action_text
from trlang.runtime.resources import ResourceQueue
from trlang.runtime.store import BeliefStore
from trlang.runtime.trace import Trace
from trlang.terms import (
    format_brief,
    format_term,
    functor_of,
    identical,
    key_of,
    nests_deeper,
    resolve,
    term_key,
)

FIRED, REFIRED, CONTINUED = "fired", "refired", "continued"

TOO_DEEP = "the evaluation recursed too deeply (an endless recursion?)"

#: who asked for a task to start or end: a running task and its update's place
Asker = tuple[str, Span] | None

#: cycles at one instant before the agent decides the program does not settle
MAX_CYCLES_PER_INSTANT = 1000


@dataclass(eq=False, slots=True)
class Choice:
    """The rule a frame has chosen, with its proof's bindings and what it does."""

    rule: Rule
    bindings: tuple
    fired_at: float
    values: list  # every slot of the rule, resolved after the proof
    prims: tuple = ()  # ground primitive actions
    call: object = None  # the ground procedure call
    steps: tuple = ()  # a timed sequence: ((actions, duration or None), ...)
    min_until: float | None = None  # when its min_time runs out


@dataclass(eq=False, slots=True)
class Frame:
    """One procedure call on a task's stack."""

    proc: Proc
    call: object
    args: tuple
    choice: Choice | None = None
    held: tuple = ()  # the resources acquired at this (atomic) call


@dataclass(eq=False, slots=True)
class Task:
    name: str
    call: object
    order: int  # the start order
    stack: list[Frame]
    actions: tuple = ()  # the primitive actions of its deepest rule
    ended: bool = False
    updates: list[Choice] = field(default_factory=list)  # this cycle's rules with ++

    @property
    def held(self) -> tuple:
        return tuple(r for frame in self.stack for r in frame.held)


class ReferenceAgent(Agent):
    """A running program, evaluated exactly as the contract says."""

    def __init__(
        self,
        program: Program,
        tasks: Iterable[tuple[str, object]] | None = None,
        trace: Trace | None = None,
        on_report: Callable[[Report], None] | None = None,
        engine: str = "reference",
    ) -> None:
        super().__init__(program, tasks, trace, on_report)
        self.store = BeliefStore(program.static_facts, floats=not program.float_free)
        self.store.tracking, self.store.changes = False, None  # (no one asks what changed)
        for fact in program.initial_beliefs:
            self.store.remember(fact)
        self.resources = ResourceQueue()
        self.tasks: list[Task] = []  # the running tasks, in start order
        self._initial = list(program.tasks if tasks is None else tasks)
        self._task_seq = 0
        self.now = 0.0
        self.cycle_no = 0
        self.started = False
        self.actions: tuple = ()  # the current actions, in the order they started
        self._due = False  # a cycle must follow at the current time
        self._released: set = set()  # resources released in this cycle
        self._waiting_at: dict[str, object] = {}  # a waiting task -> the call it waits at
        self._cycle_tasks: list | None = None  # what task/2 sees during a cycle
        self._walking: Frame | None = None  # the frame the walk is at (for its errors)
        #: the task, procedure and place of the last update that changed the
        #: beliefs at this instant (named when the program does not settle)
        self._changed_by: tuple[str, str, Span] | None = None
        self.evaluations = 0  # task evaluations so far

    # ------------------------------------------------------------ driving

    def sense_facts(
        self,
        time: float,
        percepts: Iterable[object] | None = None,
        add: Iterable[object] = (),
        remove: Iterable[object] = (),
    ) -> list[CycleOutput]:
        """Apply one sensing update of checked facts at ``time``: the timers
        due first, each in its own cycle, then the update in a cycle of its
        own if it changed the percepts (section 6)."""
        outputs = self.advance(time)
        if percepts is not None:
            changed = self.store.set_percepts(percepts)
        else:
            changed = self.store.edit_percepts(add, remove)
        if not self.started:
            self._start_initial_tasks()
            changed = True
        if changed:
            self._due = True
        return self._settle(outputs)

    def advance(self, time: float) -> list[CycleOutput]:
        """Run the cycles of the timers due at or before ``time``, each at its
        own time; then set the clock to ``time``."""
        time = float(time)
        outputs: list[CycleOutput] = []
        if not self.started:
            self.now = time
            return outputs
        while (due := self.next_timer()) is not None and due <= time:
            self.now = due
            self._due = True
            self._settle(outputs)
        self.now = max(self.now, time)
        return outputs

    def run_cycles(self) -> list[CycleOutput]:
        """Cycle now, and as long as cycles follow (after a change made from
        outside: the REPL's ``+fact``, ``start``, ``kill``)."""
        if not self.started:
            self._start_initial_tasks()
        self._due = True
        return self._settle()

    def next_timer(self) -> float | None:
        """The earliest time after now at which a timer runs out: a
        ``min_time``, or the end of a timed sequence's step."""
        best = None
        for task in self.tasks:
            for frame in task.stack:
                choice = frame.choice
                if choice is None:
                    continue
                if choice.min_until is not None and choice.min_until > self.now:
                    best = choice.min_until if best is None else min(best, choice.min_until)
                if choice.steps:
                    _, boundary = timed_step(choice, self.now)
                    if boundary is not None and (best is None or boundary < best):
                        best = boundary
        return best

    def _settle(self, outputs: list[CycleOutput] | None = None) -> list[CycleOutput]:
        """Cycle while cycles follow; their outputs appended to ``outputs``."""
        outputs = [] if outputs is None else outputs
        count = 0
        self._changed_by = None
        while self._due:
            self._due = False
            count += 1
            if count > MAX_CYCLES_PER_INSTANT:
                message = f"the program does not settle: {MAX_CYCLES_PER_INSTANT} cycles at once"
                task = span = None
                if self._changed_by is not None:  # (what keeps it cycling, most often)
                    task, proc, span = self._changed_by
                    message += f"; the last belief change was this update of procedure {proc}"
                self._report(Report("unsettled", message, self.now, task, span=span))
                break
            output = self.cycle()
            if output is not None:
                outputs.append(output)
        return outputs

    # ------------------------------------------------------------ tasks

    def _start_initial_tasks(self) -> None:
        self.started = True
        for name, call in self._initial:
            self.start_task(name, call)

    def start_task(self, name: str, call: object, by: Asker = None) -> Task | None:
        """Start a task (it is evaluated in the next cycle); ``None`` if it
        cannot be (reported; ``by``: the running task and the place of the
        update that asked, where the report is placed)."""
        if any(t.name == name for t in self.tasks):
            self._refuse(f"a task named {name} is already running", by)
            return None
        if len(self.tasks) >= MAX_TASKS:
            self._refuse(f"cannot start task {name}: {MAX_TASKS} tasks run already (the limit)", by)
            return None
        key = functor_of(call)
        proc = self.program.procs.get(key) if key else None
        if proc is None:
            self._refuse(
                f"cannot start task {name}: {format_brief(call)} is not a procedure call", by
            )
            return None
        self._task_seq += 1
        task = self._new_task(name, call, self._task_seq, [self._frame(proc, call)])
        self.tasks.append(task)
        self._emit("task_start", task=name, call=format_term(call))
        self._due = True
        return task

    def kill_task(self, name: str, reason: str = "killed", by: Asker = None) -> bool:
        for task in self.tasks:
            if task.name == name:
                self._end_task(task, reason)
                return True
        self._refuse(f"no running task is named {name}", by)
        return False

    def _refuse(self, message: str, by: Asker) -> None:
        """Report a ``start_task`` or ``kill_task`` that cannot be done: at the
        update that asked for it, in the task that ran it, if one did."""
        task, span = by if by is not None else (None, None)
        self._report(Report("task_refused", message, self.now, task, span=span))

    def running_tasks(self) -> list[tuple[str, object]]:
        """``task(Name, Call)``: the tasks running when the cycle began (one that
        ends during the cycle is still listed in it; docs/language.md)."""
        if self._cycle_tasks is not None:
            return self._cycle_tasks
        return [(t.name, t.call) for t in self.tasks]

    def _new_task(self, name: str, call: object, order: int, stack: list[Frame]) -> Task:
        return Task(name, call, order, stack)

    def _frame(self, proc: Proc, call: object) -> Frame:
        return Frame(proc, call, tuple(call[1:]) if type(call) is tuple else ())

    def _end_task(self, task: Task, reason: str, error: TRRuntimeError | None = None) -> None:
        self._discard(task, 0)
        self._leave_queue(task)
        task.ended = True
        task.actions = ()
        event = {"task": task.name, "call": format_term(task.call), "reason": reason}
        if error is not None:
            event["error"] = error.message
        self._emit("task_end", **event)
        self.tasks = [t for t in self.tasks if t is not task]  # (a new list: see ``cycle``)
        self._due = True

    def _fail(self, task: Task, frame: Frame | None, error: TRRuntimeError) -> None:
        """End a task with an error (``frame``: where its walk was), reported
        at the place it arose."""
        proc = self.program.procs[key_of(task.call)] if frame is None else frame.proc
        report = Report(
            "task_error",
            error.message,
            self.now,
            task=task.name,
            call=format_brief(task.call if frame is None else frame.call),
            span=error.span if error.span is not None else proc.span,
            bindings=error.bindings,
        )
        self._report(report)
        self._end_task(task, "error", error)

    def _discard(self, task: Task, depth: int) -> None:
        """Drop the frames from ``depth`` down, releasing what they held."""
        dropped = task.stack[depth:]
        del task.stack[depth:]
        for frame in dropped:
            if frame.held:
                self.resources.release(task.name, frame.held)
                self._released.update(frame.held)
                self._emit_frame("release", task, frame, resources=_texts(frame.held))

    # ------------------------------------------------------------ the cycle

    def cycle(self) -> CycleOutput | None:
        """One evaluation cycle at the current time; the action change, if any."""
        self.cycle_no += 1
        self._released = set()
        self._cycle_tasks = [(t.name, t.call) for t in self.tasks]
        for task in self._evaluation_order():
            if not task.ended:
                self._evaluate(task)
        self._cycle_tasks = None
        output = self._diff_actions()
        self._run_updates()
        if (self._released and self.resources.wanted(self._released)) or self._admissible():
            self._due = True
        return output

    def _evaluation_order(self) -> list[Task]:
        """Tasks that hold resources (in start order), then the waiting ones
        (in queue order), then the others (in start order): section 5."""
        holding = [t for t in self.tasks if any(f.held for f in t.stack)]
        by_name = {t.name: t for t in self.tasks}
        waiting = [by_name[name] for name in self.resources.queue]
        first = set(holding) | set(waiting)
        return holding + waiting + [t for t in self.tasks if t not in first]

    def _admissible(self) -> bool:
        """Whether a waiting task could now be admitted (so a cycle must follow)."""
        queue = self.resources
        return any(queue.can_admit(t, queue.wants[t]) for t in queue.queue)

    def _evaluate(self, task: Task, walk=None) -> None:
        """Walk the task's stack from its root; a runtime error ends the task."""
        self.evaluations += 1
        try:
            (walk or self._walk)(task)
        except TRRuntimeError as error:
            self._fail(task, self._walking, error)
        except RecursionError:
            self._fail(task, self._walking, TRRuntimeError(TOO_DEEP))

    def _walk(self, task: Task) -> None:
        """Choose a rule in each frame from the root down (section 4): fired,
        re-fired or continued; what lay below a rule fired or re-fired is
        discarded; an atomic call admits the task or makes it wait (section 5)."""
        stack = task.stack
        depth = 0
        outer: tuple | None = None  # the resources of the enclosing atomic call
        root = stack[0]
        if root.proc.atomic:  # (a task's own call is on its stack too)
            self._walking = root
            if not self._admit(task, root, 0, self._resources_of(root)):
                return
            outer = root.held
        while True:
            frame = self._walking = stack[depth]
            found = self._choose(task, frame)
            if found is None:
                raise no_rule(stack, depth)
            choice, status = found
            if status is CONTINUED:
                if self.trace.continued:
                    self._emit_rule(CONTINUED, task, frame, choice)
            else:
                frame.choice = choice
                self._emit_rule(status, task, frame, choice)
                self._discard(task, depth + 1)
                if choice.rule.updates:
                    self._queue_updates(task, choice)
            call = choice.call
            if call is None:  # primitive actions, a timed sequence, or none
                task.actions = current_actions(choice, self.now)
                self._leave_queue(task)
                return
            if depth + 1 == len(stack):
                if len(stack) >= MAX_CALL_DEPTH:
                    raise stack_too_deep(choice)
                stack.append(self._frame(self.program.procs[key_of(call)], call))
            child = stack[depth + 1]
            if child.proc.atomic:
                need = self._resources_of(child)
                if outer is None:
                    if not self._admit(task, child, depth + 1, need):
                        return
                    outer = child.held
                else:
                    missing = [r for r in need if r not in outer]
                    if missing:
                        raise TRRuntimeError(
                            f"the nested atomic call {format_brief(child.call)} uses "
                            f"{', '.join(_texts(missing))}, which the enclosing atomic "
                            "call does not hold",
                            choice.rule.span,
                        )
            depth += 1

    def _admit(self, task: Task, frame: Frame, depth: int, need: tuple) -> bool:
        """At an atomic call outside any other: whether the task goes on into
        it, holding its resources; if not, it waits in the fair queue with
        every action stopped and the frames from the call down discarded."""
        if not need or frame.held or self._goal_exempt(frame):
            return True
        queue = self.resources
        if self._waiting_at.get(task.name) != frame.call:
            queue.leave(task.name)  # (it waited at another call: that place is lost)
        if not queue.can_admit(task.name, need):
            self._discard(task, depth)
            if depth == 0:  # (a task's root call stays, to be chosen afresh once admitted)
                task.stack.append(self._frame(frame.proc, frame.call))
            task.actions = ()
            self._waiting_at[task.name] = frame.call
            if queue.wait(task.name, need):
                self._emit_frame("wait", task, frame, resources=_texts(need))
            return False
        self._waiting_at.pop(task.name, None)
        queue.acquire(task.name, need)
        frame.held = need
        self._emit_frame("acquire", task, frame, resources=_texts(need))
        return True

    def _goal_exempt(self, frame: Frame) -> bool:
        """Whether an atomic call's first rule is a goal (its action ``()``)
        whose guard holds: then it fires without acquiring anything."""
        first = frame.proc.rules[0]
        return first.action_kind == "none" and self._attempt(first, frame.args) is not None

    def _leave_queue(self, task: Task) -> None:
        """A task whose stack no longer reaches the call it waited at leaves the queue."""
        self.resources.leave(task.name)
        self._waiting_at.pop(task.name, None)

    def _resources_of(self, frame: Frame) -> tuple:
        """The call's argument values that belong to a resource type, each once."""
        out: list[object] = []
        for arg in frame.args:
            if arg not in out and self.program.symbols.is_resource(arg):
                out.append(arg)
        return tuple(out)

    def _choose(self, task: Task, frame: Frame) -> tuple[Choice, str] | None:
        """The rule the frame fires this cycle, with ``fired``, ``refired`` or
        ``continued``; ``None`` if no rule's guard holds (section 4)."""
        prev = frame.choice
        if (
            prev is not None
            and prev.rule.while_kind == "commit_while"
            and self._commits(frame, prev)
        ):
            return prev, CONTINUED
        for rule in frame.proc.rules:
            found = self._try_rule(frame, rule)
            if found is not None:
                return found
        return None

    def _commits(self, frame: Frame, prev: Choice) -> bool:
        """Whether the frame's ``commit_while`` choice goes on, whatever the
        rules above it say: its ``min_time`` has not run out, or its
        condition holds."""
        if prev.min_until is not None and self.now < prev.min_until:
            return True
        return self._holds_with(prev.rule, "while", frame.args, prev.bindings)

    def _try_rule(self, frame: Frame, rule: Rule) -> tuple[Choice, str] | None:
        """One rule of the frame, every rule above it false: its choice if it
        goes on (``or_while``, ``min_time``, with its old bindings) or its
        guard holds; else ``None``."""
        prev = frame.choice
        if prev is not None and rule is prev.rule and rule.continues:
            if prev.min_until is not None and self.now < prev.min_until:
                return prev, CONTINUED
            if rule.while_kind == "or_while" and (
                self._holds_with(rule, "guard", frame.args, prev.bindings)
                or self._holds_with(rule, "while", frame.args, prev.bindings)
            ):
                return prev, CONTINUED
        found = self._attempt(rule, frame.args)
        return None if found is None else self._chosen(frame, rule, *found)

    def _chosen(
        self, frame: Frame, rule: Rule, values: list, bindings: tuple
    ) -> tuple[Choice, str]:
        """The choice of a rule whose guard holds with ``bindings``: the same
        rule with the same bindings continues, with new ones it is re-fired."""
        prev = frame.choice
        if prev is not None and rule is prev.rule:
            if self._identical(bindings, prev.bindings):
                return prev, CONTINUED
            return self._make_choice(rule, bindings, values), REFIRED
        return self._make_choice(rule, bindings, values), FIRED

    #: whether two bindings are the same terms (``1`` is not ``1.0``)
    _identical: Callable[[Any, Any], bool] = staticmethod(identical)

    def _attempt(self, rule: Rule, args: tuple) -> tuple[list, tuple] | None:
        """The rule's guard proved on the frame's arguments (``Rule.attempt``),
        an error in it placed at the rule."""
        try:
            return rule.attempt(self, args)
        except TRRuntimeError as error:
            raise _at(error, rule.span) from None
        except RecursionError:
            raise TRRuntimeError(TOO_DEEP, rule.span) from None

    def _holds_with(self, rule: Rule, part: str, args: tuple, bindings: tuple) -> bool:
        """Whether the rule's guard (``part`` "guard") or its while condition
        ("while") holds with the guard's variables set to ``bindings``."""
        goal = rule.guard if part == "guard" else rule.while_cond
        if goal is None:
            return False
        try:
            return rule.holds_with(goal, self, args, bindings)
        except TRRuntimeError as error:
            raise _at(error, rule.span) from None
        except RecursionError:
            raise TRRuntimeError(TOO_DEEP, rule.span) from None

    def _make_choice(self, rule: Rule, bindings: tuple, values: list) -> Choice:
        """The choice of a rule fired or re-fired now: its actions built."""
        choice = Choice(rule, bindings, self.now, values)
        try:
            kind = rule.action_kind
            check = rule.check_actions
            if kind == "prims":
                choice.prims = tuple(ground_value(b(values), "the action") for b in rule.actions)
                if check is not None:
                    check(choice.prims)
            elif kind == "call":
                choice.call = ground_value(rule.actions[0](values), "the procedure call")
                if check is not None:
                    check((choice.call,))
            elif kind == "timed":
                steps = []
                for (builders, duration), check in zip(rule.steps, rule.check_steps, strict=True):
                    actions = tuple(ground_value(b(values), "the action") for b in builders)
                    if check is not None:
                        check(actions)
                    seconds = None if duration is None else _seconds(duration(values))
                    if seconds is not None and not (0 <= seconds < math.inf):
                        raise TRRuntimeError(f"a timed step lasts {seconds} seconds")
                    steps.append((actions, seconds))
                if steps[-1][1] is not None and sum(s or 0 for _, s in steps) < MIN_PERIOD:
                    raise TRRuntimeError(
                        f"a repeating timed sequence lasts {sum(s or 0 for _, s in steps):g} "
                        f"seconds: the shortest is {MIN_PERIOD:g}"
                    )
                choice.steps = tuple(steps)
            if rule.min_time is not None:
                seconds = _seconds(rule.min_time(values))
                if not -math.inf < seconds < math.inf:
                    raise TRRuntimeError(f"min_time of {seconds} seconds")
                if 0 < seconds < MIN_PERIOD:  # (each re-firing would move the clock by it)
                    raise TRRuntimeError(
                        f"min_time of {seconds:g} seconds: the shortest is {MIN_PERIOD:g}"
                    )
                choice.min_until = self.now + seconds
        except TRRuntimeError as error:
            raise _at(error, rule.span) from None
        return choice

    # ------------------------------------------------------------ actions

    def _diff_actions(self) -> CycleOutput | None:
        """The union of every task's actions against the last cycle's: a
        ``start`` for each new one (in the tasks' start order, then each
        task's order), a ``stop`` for each gone (in the order they started)."""
        current: dict[object, object] = {}
        for task in self.tasks:
            for action in task.actions:
                current.setdefault(term_key(action), action)
        previous = {term_key(a): a for a in self.actions}
        stop = [a for key, a in previous.items() if key not in current]
        start = [a for key, a in current.items() if key not in previous]
        if not start and not stop:
            return None
        self.actions = tuple([a for key, a in previous.items() if key in current] + start)
        for action in stop:
            self._emit("stop", action=action_text(action))
        for action in start:
            self._emit("start", action=action_text(action))
        return CycleOutput(self.now, self.cycle_no, start, stop, self.actions)

    # ------------------------------------------------------------ updates

    def _queue_updates(self, task: Task, choice: Choice) -> None:
        """A rule with ``++`` updates was fired or re-fired: run them after
        every task has been evaluated."""
        task.updates.append(choice)

    def _run_updates(self) -> None:
        """The ``++`` updates of the rules fired or re-fired in this cycle, in
        the tasks' start order, each task's root first (section 4)."""
        for task in list(self.tasks):
            self._run_task_updates(task)

    def _run_task_updates(self, task: Task) -> None:
        pending, task.updates = task.updates, []
        for choice in pending:
            if task.ended:
                break
            for update in choice.rule.updates:
                try:
                    if self._apply_update(task, update, choice.values):
                        self._changed_by = (task.name, choice.rule.proc, update.span)
                except TRRuntimeError as error:
                    self._report(
                        Report("update_error", error.message, self.now, task.name, span=update.span)
                    )

    def _apply_update(self, task: Task, update, values: list) -> bool:
        """Carry out one update; whether it changed the beliefs."""
        kind = update.kind
        changed = False
        args = [build(values) for build in update.args]
        if kind == "remember":
            fact = ground_value(args[0], "the fact to remember")
            if nests_deeper(fact):
                raise TRRuntimeError(f"the fact to remember nests more than {MAX_TERM_DEPTH} deep")
            if self.store.remember(fact):
                if self.trace.active:
                    self._emit("remember", task=task.name, fact=format_term(fact))
                self._due = changed = True
        elif kind == "forget":
            for fact in self.store.forget(resolve(args[0])):
                if self.trace.active:
                    self._emit("forget", task=task.name, fact=format_term(fact))
                self._due = changed = True
        elif kind == "start_task":
            name = ground_value(args[0], "the task name")
            asker = (task.name, update.span)
            self.start_task(format_term(name), ground_value(args[1], "the task call"), asker)
        elif kind == "kill_task":
            asker = (task.name, update.span)
            self.kill_task(format_term(ground_value(args[0], "the task name")), by=asker)
        elif kind == "log":
            text = format_term(resolve(args[0]))
            self._emit("log", task=task.name, message=text)
            self._report(Report("log", text, self.now, task.name, span=update.span))
        return changed


def stack_too_deep(choice: Choice) -> TRRuntimeError:
    """The error of a call that would put the task's stack past
    ``MAX_CALL_DEPTH``, placed at the rule that makes it."""
    message = (
        f"the task's stack is {MAX_CALL_DEPTH} calls deep at the call "
        f"{format_brief(choice.call)}: a procedure that calls itself without end?"
    )
    return TRRuntimeError(message, choice.rule.span)


def no_rule(stack: list[Frame], depth: int) -> TRRuntimeError:
    """The error of a frame none of whose rules applies, placed at its call."""
    frame = stack[depth]
    caller = stack[depth - 1].choice if depth else None
    span = caller.rule.span if caller is not None else frame.proc.span
    n, call = len(frame.proc.rules), format_brief(frame.call)
    why = "its guard does not hold" if n == 1 else f"none of its {n} guards holds"
    message = f"no rule of {frame.proc.name} applies: {why} for {call}"
    return TRRuntimeError(message, span)


def _seconds(value: int | float) -> float:
    """A duration as a float (an integer too large for one is an error)."""
    try:
        return float(value)
    except OverflowError:
        raise TRRuntimeError("a duration too large for a number of seconds") from None


def _at(error: TRRuntimeError, span: Span) -> TRRuntimeError:
    """The error placed at ``span``, unless it has a place already."""
    if error.span is None:
        error.span = span
    return error


def _texts(terms: Iterable[object]) -> list[str]:
    return [format_term(t) for t in terms]


def timed_step(choice: Choice, now: float) -> tuple[int, float | None]:
    """The current step of a timed sequence and when it ends (``None``:
    never). Round ``k`` of a repeating one runs from ``R(k) = fired_at + k *
    period`` to ``R(k + 1)``, its step ``i`` ending at ``R(k) + ends[i]`` (or
    ``R(k + 1)``, whichever is first): every time is in one step of one round,
    and a step's end is the same float whenever it is asked for (a timer's
    time must not depend on when it was looked at)."""
    steps = choice.steps
    start = choice.fired_at
    ends: list[float] = []
    acc = 0.0
    for _, d in steps:
        acc += d or 0.0
        ends.append(acc)
    if steps[-1][1] is None:  # it stays on its last step
        for i, end in enumerate(ends[:-1]):
            if now < start + end:
                return i, start + end
        return len(steps) - 1, None
    period = ends[-1]
    k = max(0, math.floor((now - start) / period))
    while k > 0 and start + k * period > now:  # (rounding put it a round late)
        k -= 1
    while start + (k + 1) * period <= now:  # (or a round early)
        k += 1
    base, following = start + k * period, start + (k + 1) * period
    for i, end in enumerate(ends[:-1]):
        step_end = min(base + end, following)
        if now < step_end:
            return i, step_end
    return len(steps) - 1, following


def current_actions(choice: Choice, now: float) -> tuple:
    """A choice's primitive actions now (a timed sequence's current step's)."""
    if choice.steps:
        return choice.steps[timed_step(choice, now)[0]][0]
    return choice.prims
