"""The agent: a compiled program running, one cycle at a time, in virtual time.

Each cycle walks every task's call stack from its root (LANGUAGE.md section
4), choosing in each procedure the first rule whose guard holds, with the
``or_while`` / ``commit_while`` / ``min_time`` continuations; admits tasks to
task-atomic procedures through the fair resource queue (section 5); unions
the primitive actions of every task's deepest rule and diffs them with the
last cycle's into ``start`` / ``stop``; then runs the ``++`` updates.

Time is whatever the driver says it is (``sense``, ``advance``): the agent
never reads a clock, so a run is a function of its inputs.
"""

from __future__ import annotations

import bisect
import math
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from operator import indexOf

from trlang import reads as read_names
from trlang.compiler import (
    CompiledProc,
    CompiledRule,
    ground_value,
)
from trlang.errors import TRRuntimeError
from trlang.program import Program
from trlang.reads import NOW_READ, TASKS_READ, new_name
from trlang.runtime.resources import ResourceQueue
from trlang.runtime.store import BeliefStore
from trlang.runtime.trace import Trace
from trlang.terms import Var, format_term, functor_of, resolve, undo

FIRED, REFIRED, CONTINUED = "fired", "refired", "continued"


#: ground relation answers kept before the cache is emptied (a bound on memory)
RELATION_CACHE_SIZE = 100_000

#: cycles at one instant before the agent decides the program does not settle
MAX_CYCLES_PER_INSTANT = 1000

#: A task that had to choose again in every frame of its stack (each had reads
#: that changed) in this many cycles in a row is evaluated *eagerly* for the
#: next ``EAGER_CYCLES``:
#: every frame chosen afresh, nothing it reads recorded (what a task whose
#: reads change every cycle would pay for in vain); then incrementally again,
#: to see whether that pays. If it did not (the task went eager again without
#: a cycle saved in between), the next eager span is twice as long, up to
#: ``EAGER_MAX_CYCLES``, so that looking costs ever less.
#: An eager task whose frames all kept their choices in ``EAGER_QUIET``
#: cycles in a row (nothing it reads changes, or not enough to matter) is
#: evaluated incrementally again at once: that costs nothing while it lasts.
#: (The quiet exit bounds what going eager too soon costs, so a task goes
#: early: 4 cycles, not 8, made the seeker of bench/bench_pytrees.py about
#: 10% faster and nothing in bench/ slower.)
#: A task back from an eager span needs only ``EAGER_AGAIN`` such cycles to
#: go eager again: the first one chooses every frame afresh anyway (its reads
#: were not kept), the second shows whether incremental evaluation saves a
#: frame now (waiting longer made the tower builder's decisions about 5%
#: slower in all).
EAGER_AFTER = 4
EAGER_AGAIN = 2
EAGER_CYCLES = 64
EAGER_MAX_CYCLES = 4096
EAGER_QUIET = 8

#: reads a task's index entry may gain (beyond half its size) before the
#: reads its frames no longer make are dropped from it (see ``_record_deps``)
SWEEP_READS = 16

#: Python's recursion limit while agents run: a relation recurses in Python,
#: a few frames a level, and a tower may be hundreds of blocks tall
RECURSION_LIMIT = 10_000


@dataclass(slots=True)
class Choice:
    """The rule a stack frame has chosen, with the bindings of its proof."""

    rule: CompiledRule
    bindings: tuple
    fired_at: float
    values: list  # the rule's frame, resolved after the proof
    prims: tuple = ()  # ground primitive actions
    call: object = None  # ground procedure call
    steps: tuple = ()  # timed sequence: ((actions...), duration or None) ...
    min_until: float | None = None


@dataclass(slots=True)
class StackFrame:
    proc: CompiledProc
    call: object
    args: tuple
    choice: Choice | None = None
    held: tuple = ()  # resources acquired at this (atomic) call
    # incremental evaluation: what the rules tried by the last choice read, in
    # rule order up to the chosen one, and where each rule's reads begin in it
    # (``marks`` None: the choice cannot be reused)
    reads: list = field(default_factory=list)
    marks: list[int] | None = None
    readset: frozenset | None = None  # ``reads`` as a set, made when first needed


@dataclass(eq=False, slots=True)
class Task:
    name: str
    call: object
    order: int  # start order
    stack: list[StackFrame] = field(default_factory=list)
    actions: tuple = ()
    ended: bool = False
    updates: list[Choice] = field(default_factory=list)  # rules fired this cycle with ++
    # what its evaluations depended on (incremental evaluation): the reads
    # the agent's index lists it under, those of its current frames and maybe
    # some of earlier ones (at most about as many, see ``_record_deps``)
    indexed: set = field(default_factory=set)
    grown: int = 0  # reads indexed since the index last dropped the task's old ones
    deadline: float | None = None  # the earliest timer of its stack
    seen_version: int = -1  # the resource queue's version it last saw
    streak: int = 0  # cycles in a row in which every frame chose again (see EAGER_AFTER)
    last_cycle: int = -1  # the cycle of its last evaluation
    eager_until: int = 0  # evaluated eagerly up to this cycle (0: not)
    eager_span: int = 0  # the length of its last eager span
    probing: bool = False  # back from eager, and every frame choosing again since
    quiet: int = 0  # eager cycles in a row in which no frame's choice changed

    @property
    def held(self) -> tuple:
        return tuple(r for sf in self.stack for r in sf.held)


@dataclass(slots=True)
class CycleOutput:
    """One cycle's action change: what the agent protocol writes."""

    time: float
    cycle: int
    start_terms: list
    stop_terms: list
    action_terms: tuple

    @property
    def start(self) -> list[str]:
        return [action_text(a) for a in self.start_terms]

    @property
    def stop(self) -> list[str]:
        return [action_text(a) for a in self.stop_terms]

    @property
    def actions(self) -> list[str]:
        return [action_text(a) for a in self.action_terms]

    def as_dict(self) -> dict:
        return {
            "time": self.time,
            "cycle": self.cycle,
            "start": self.start,
            "stop": self.stop,
            "actions": self.actions,
        }


_TEXTS: dict[object, tuple[object, str]] = {}


def keeps_text(action: object) -> bool:
    """Whether an action's printed form may be kept with the action as its
    key: it is an atom, or made of atoms and integers. (Not one with a float
    or a boolean: ``("go", 1) == ("go", 1.0) == ("go", True)`` as keys, but
    they print differently.)"""
    if type(action) is str:
        return True
    if type(action) is not tuple:
        return False
    for x in action:
        if type(x) is not str and type(x) is not int:
            return False
    return True


def action_text(action: object) -> str:
    """An action's printed form; actions recur, so it is kept (``keeps_text``)."""
    return kept_text(_TEXTS, action, format_term)


def kept_text(texts: dict, action: object, write: Callable[[object], str]) -> str:
    """``write(action)``, kept in ``texts`` where ``keeps_text`` allows. The
    action kept with it answers at once for the very same action (an action
    that goes on is the same object from cycle to cycle), and the last equal
    one met takes its place."""
    hit = texts.get(action)
    if hit is not None and hit[0] is action:
        return hit[1]
    if not keeps_text(action):
        return write(action)
    if hit is not None:  # an equal action: the same text, kept with this one now
        texts[action] = (action, hit[1])
        return hit[1]
    if len(texts) >= 4096:
        texts.clear()
    text = write(action)
    texts[action] = (action, text)
    return text


class Agent:
    """A running TR program: the policy object of a hierarchy's TR node."""

    def __init__(
        self,
        program: Program,
        tasks: Iterable[tuple[str, object]] | None = None,
        trace: Trace | None = None,
        report: Callable[[str], None] | None = None,
        incremental: bool = True,
    ) -> None:
        if sys.getrecursionlimit() < RECURSION_LIMIT:
            sys.setrecursionlimit(RECURSION_LIMIT)
        self.program = program
        self.symbols = program.symbols
        self.store = BeliefStore(program.static_facts)
        for fact in program.initial_beliefs:
            self.store.remember(fact)
        self.trace = trace or Trace()
        self.report = report or (lambda message: None)
        self.resources = ResourceQueue()
        self.tasks: list[Task] = []
        self._initial = list(program.tasks if tasks is None else tasks)
        self._task_seq = 0
        self.now = 0.0
        self.cycle_no = 0
        self.started = False
        self.actions: tuple = ()
        self._due = False  # a cycle must follow at the current time
        self._released: set = set()
        self._waiting_call: dict[str, object] = {}  # waiting task -> the call it waits at
        # Incremental evaluation: a task is evaluated only if something its
        # last evaluation read changed, a timer of its ran out, or (waiting)
        # the resource queue changed. ``incremental=False`` evaluates every
        # task every cycle; both give the same traces (tested).
        self.incremental = incremental and not self.trace.continued
        # a read -> the tasks that made it (or once did: entries are dropped
        # lazily, so that a task whose reads shift does not pay for it)
        self._readers: dict[tuple, set[Task]] = {}
        self.reading: list | None = None  # collects the reads of the task being evaluated
        # ground relation calls answered, with what they read (see compiler._relation_call)
        self.relation_cache: dict[tuple, tuple[object, int]] | None = (
            {} if self.incremental else None
        )
        self._cache_readers: dict[tuple, set[tuple]] = {}
        # whether the cache may hold an answer (a relation not direct: see
        # compiler.settle_direct); if not, what changes matters only to tasks
        # evaluated incrementally, and with full re-evaluation to no one
        self._caching = self.incremental and not all(
            rel.direct for rel in program.relations.values()
        )
        self.store.tracking = self.incremental
        self.tables_filling: set[tuple] = set()  # relation calls whose answers are being tabled
        self._renames = read_names.renames  # (see trlang.reads.renames)
        self._fresh: list[Task] = []  # started, not yet evaluated
        self._changed: set = set()  # this cycle's changes (the reads they affect)
        self._forced: set[Task] = set()  # this cycle's tasks whose every frame is re-chosen
        self._read_dirty: set[Task] = set()  # this cycle's tasks to evaluate for what they read
        self._force = True  # the task being evaluated is one of them
        self._rechosen = 0  # frames of the task being evaluated that had to choose again
        self._moved = False  # a frame of the task being evaluated changed its choice
        self._timed: set[Task] = set()  # tasks with a pending timer
        # whether any rule has a timer (min_time, a timed sequence) to look for
        self._timers = any(
            r.min_time is not None or r.action_kind == "timed"
            for proc in program.procs.values()
            for r in proc.rules
        )
        # whether every procedure is plain: rules of a guard and primitive
        # actions or a call, no atomic procedure, no timer, no update, no
        # while (then a cycle where every task is evaluated in full, with
        # no trace, is ``_cycle_plain``)
        self._plain = not self._timers and all(
            not proc.atomic
            and proc.choose_direct is not None
            and all(r.action_kind != "timed" and not r.updates for r in proc.rules)
            for proc in program.procs.values()
        )
        self._eager: set[Task] = set()  # tasks evaluated every cycle (see EAGER_AFTER)
        # the last cycle up to which every task is known to be eager (0: not
        # known; set so wherever a task starts, ends, or goes eager or back)
        self._eager_through = 0
        self._last_time: float | None = None
        self._tasks_changed = False
        self._by_name: dict[str, Task] = {}
        # the action diff, kept incrementally: how many tasks do each action
        # now, the actions of the last output in order, and this cycle's moves
        self._action_count: dict[object, int] = {}
        self._active: dict[object, None] = {}
        self._started: list[tuple[int, int, object]] = []
        self._stopped: list[object] = []
        self._updating: list[Task] = []  # tasks with updates to run this cycle
        self.evaluations = 0  # task evaluations so far (what incremental evaluation saves)
        self._evaluating = False  # in a cycle's evaluation of its tasks
        self._cycle_tasks: list | None = None  # the tasks that were running when it began

    # ------------------------------------------------------------ driving

    def sense(
        self,
        time: float,
        percepts: Iterable[object] | None = None,
        add: Iterable[object] = (),
        remove: Iterable[object] = (),
    ) -> list[CycleOutput]:
        """Apply one sensing update at ``time``: timers due first, then the
        update in a cycle of its own (if it changed anything)."""
        if self.started and (not self._timers or (self.incremental and not self._timed)):
            # (no timer can be due)
            time = float(time)
            if time > self.now:
                self.now = time
            outputs = []
        else:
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
        elif not self._due:
            return outputs
        return self._settle(outputs)

    def advance(self, time: float) -> list[CycleOutput]:
        """Run the cycles of timers due at or before ``time``, each at its own
        time; then set the clock to ``time``."""
        time = float(time)
        outputs: list[CycleOutput] = []
        if self.started and (self._timed or not self.incremental):
            while True:
                due = self.next_timer()
                if due is None or due > time:
                    break
                self.now = due
                self._due = True
                outputs.extend(self._settle())
        self.now = max(self.now, time) if self.started else time
        return outputs

    def run_cycles(self) -> list[CycleOutput]:
        """Cycle now, and as long as cycles follow (after the beliefs were
        changed from outside: the REPL's ``+fact``, ``start``, ``kill``)."""
        if not self.started:
            self._start_initial_tasks()
        self._due = True
        return self._settle()

    def next_timer(self) -> float | None:
        """The earliest time after now at which a timer runs out."""
        if self.incremental:  # every task's next timer is kept up to date
            if not self._timed:
                return None
            return min((t.deadline for t in self._timed if t.deadline > self.now), default=None)
        best = None
        for task in self.tasks:
            if task.ended:
                continue
            for depth, sf in enumerate(task.stack):
                choice = sf.choice
                if choice is None:
                    continue
                if choice.min_until is not None and choice.min_until > self.now:
                    best = choice.min_until if best is None else min(best, choice.min_until)
                if choice.steps and depth == len(task.stack) - 1:
                    _, boundary = _timed_step(choice, self.now)
                    if boundary is not None and (best is None or boundary < best):
                        best = boundary
        return best

    def _settle(self, outputs: list[CycleOutput] | None = None) -> list[CycleOutput]:
        """Cycle while cycles follow; their outputs appended to ``outputs``."""
        if outputs is None:
            outputs = []
        count = 0
        while self._due:
            self._due = False
            count += 1
            if count > MAX_CYCLES_PER_INSTANT:
                self.report(
                    f"error: the program does not settle: {MAX_CYCLES_PER_INSTANT} cycles "
                    f"at time {self.now}"
                )
                break
            out = self.cycle()
            if out is not None:
                outputs.append(out)
        return outputs

    # ------------------------------------------------------------ tasks

    def _start_initial_tasks(self) -> None:
        self.started = True
        for name, call in self._initial:
            self.start_task(name, call)

    def start_task(self, name: str, call: object) -> Task | None:
        if any(t.name == name and not t.ended for t in self.tasks):
            self.report(f"error: a task named {name} is already running")
            return None
        key = functor_of(call)
        proc = self.program.procs.get(key) if key else None
        if proc is None:
            self.report(
                f"error: cannot start task {name}: {format_term(call)} is not a procedure call"
            )
            return None
        self._task_seq += 1
        task = Task(name, call, self._task_seq, [_frame(proc, call)])
        self.tasks.append(task)
        self._eager_through = 0
        self._by_name[name] = task
        self._fresh.append(task)
        self._tasks_changed = True
        self._emit("task_start", task=name, call=format_term(call))
        self._due = True
        return task

    def kill_task(self, name: str, reason: str = "killed") -> bool:
        for task in self.tasks:
            if task.name == name and not task.ended:
                self._end_task(task, reason=reason)
                return True
        self.report(f"error: no running task is named {name}")
        return False

    def running_tasks(self) -> list[tuple[str, object]]:
        """The running tasks (``task(Name, Call)``), as a cycle's guards see
        them: those running when it began. One that ends in the cycle is
        still listed there; it is gone from the next one, as ``now`` moves on
        only between cycles (and as incremental evaluation sees the change)."""
        if self._cycle_tasks is not None:
            return self._cycle_tasks
        return [(t.name, t.call) for t in self.tasks if not t.ended]

    def _end_task(self, task: Task, reason: str, error: str | None = None) -> None:
        if self._evaluating and self._cycle_tasks is None:
            self._cycle_tasks = self.running_tasks()
        self._discard(task, 0)
        self.resources.leave(task.name)
        task.ended = True
        self._retally(task, task.actions, ())
        task.actions = ()
        event = {"task": task.name, "call": format_term(task.call), "reason": reason}
        if error:
            event["error"] = error
            self.report(f"error: task {task.name} ended: {error}")
        self._emit("task_end", **event)
        self.tasks = [t for t in self.tasks if t is not task]
        self._eager_through = 0
        del self._by_name[task.name]
        self._forget_deps(task)
        self._tasks_changed = True
        self._due = True

    def _discard(self, task: Task, depth: int) -> None:
        """Drop the frames from ``depth`` down, releasing what they held."""
        dropped = task.stack[depth:]
        del task.stack[depth:]
        for sf in dropped:
            if sf.held:
                self.resources.release(task.name, sf.held)
                self._released.update(sf.held)
                self._emit_call("release", task, sf, sf.held)

    # ------------------------------------------------------------ the cycle

    def cycle(self) -> CycleOutput | None:
        """One evaluation cycle at the current time; the action change, if any."""
        if self._plain and not (self.trace.keep or self.trace.listeners):
            if not self.incremental or (
                (self._eager_through > self.cycle_no or self._all_eager())
                and not self._fresh
                and self._renames == read_names.renames
            ):
                return self._cycle_plain()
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
        if self.incremental:
            if self._renames != read_names.renames:  # old read names mean nothing now
                self._renames = read_names.renames
                self._forget_reads()
            if self.relation_cache:
                self._invalidate(changed)
            self._changed = changed
            dirty = self._dirty(changed)
            self._read_dirty = dirty
        else:
            dirty = set(self.tasks)
        self._evaluating = True
        if not resources.holder and not resources.queue:
            # no resource in play: the tasks in their start order
            for task in sorted(dirty, key=_start_order) if len(dirty) > 1 else dirty:
                if not task.ended:
                    self._evaluate(task)
        else:
            queued = [self._by_name[name] for name in resources.queue]
            holding = {t for t in dirty if _holds(t)}
            waiting = set(queued)
            for task in sorted(holding, key=_start_order):
                self._evaluate(task)
            for task in queued:  # a release earlier in this cycle may admit them
                if not task.ended and (task in dirty or task.seen_version != resources.version):
                    self._evaluate(task)
            for task in sorted(dirty - holding - waiting, key=_start_order):
                if not task.ended:
                    self._evaluate(task)
        self._evaluating, self._cycle_tasks = False, None
        output = self._diff_actions() if self._started or self._stopped else None
        if self._updating:
            self._run_updates()
        if resources.version != version and (
            (self._released and resources.wanted(self._released)) or self._admissible()
        ):
            self._due = True
        return output

    def _all_eager(self) -> bool:
        """Whether every task is evaluated eagerly in the next cycle (and up
        to which cycle, in ``_eager_through``)."""
        tasks = self.tasks
        if not tasks or len(self._eager) != len(tasks):
            return False
        self._eager_through = min(task.eager_until for task in tasks)
        return self._eager_through > self.cycle_no

    def _cycle_plain(self) -> CycleOutput | None:
        """``cycle`` where every task is evaluated in full (eager, or with
        full re-evaluation) in a program of plain procedures (see ``_plain``),
        with no trace: the same steps, without those of what cannot happen
        here (resources, timers, updates, a task's reads to look up, trace
        events). A decision of bench/bench_pytrees.py's tower builder costs
        about a quarter less this way, one of its seeker about a sixth."""
        self.cycle_no += 1
        if self._caching:  # (what changed matters to no task here, only to the cache)
            changed = self.store.take_changes()
            if self.relation_cache:
                if self._last_time != self.now:
                    changed.add(NOW_READ)
                if self._tasks_changed:
                    changed.add(TASKS_READ)
                self._invalidate(changed)
        else:  # not even to a cache: noted again only in the next general cycle
            self.store.changes = None
        self._last_time = self.now
        self._tasks_changed = False
        # a lone task, and no change of actions noted yet (see ``_swap``)
        alone = len(self.tasks) == 1 and not self._started and not self._stopped
        swap = None
        self._evaluating = True
        for task in self.tasks:  # (in their start order; one that ends leaves a new list)
            if task.ended:
                continue
            self.evaluations += 1
            before = task.actions
            self._moved = False
            try:
                self._walk_plain(task)
            except TRRuntimeError as e:
                self._end_task(task, reason="error", error=str(e))
            after = task.actions
            if after != before and not task.ended:
                if alone and len(before) < 2 and len(after) < 2:
                    swap = before, after
                else:
                    self._retally(task, before, after)
            if task.ended or not self.incremental:
                continue
            if self._moved:  # (no task of a plain program waits for resources: no version to see)
                task.quiet = 0
            else:
                task.quiet += 1
                if task.quiet >= EAGER_QUIET:  # incrementally again from the next cycle
                    task.eager_until = self.cycle_no
                    self._eager_through = 0
        self._evaluating, self._cycle_tasks = False, None
        if swap is not None:
            return self._swap(*swap)
        return self._diff_actions() if self._started or self._stopped else None

    def _swap(self, before: tuple, after: tuple) -> CycleOutput:
        """The action change of a lone task that did one action or none,
        and now does another one or none: what ``_retally`` and
        ``_diff_actions`` give then, worked out at once (the agent's actions
        are the task's, each counted once)."""
        self._active = dict.fromkeys(after)
        self._action_count = dict.fromkeys(after, 1)
        self.actions = after
        return CycleOutput(self.now, self.cycle_no, list(after), list(before), after)

    def _walk_plain(self, task: Task) -> None:
        """``_walk`` in a cycle of ``_cycle_plain``: each frame's choice
        from its first rule, in the direct form, down to primitive actions."""
        stack = task.stack
        depth = 0
        while True:
            sf = stack[depth]
            proc = sf.proc
            found = proc.choose_direct(self, sf.args)
            if found is None:
                self._no_rule(task, sf)
                return
            index, values, bindings = found
            rule = proc.rules[index]
            choice = sf.choice
            if choice is None or rule is not choice.rule or bindings != choice.bindings:
                # (``_make_choice`` of a rule with no timer; a frame's choice
                # made anew in place, which costs a third of making a Choice:
                # in this lane nothing else holds on to the one it replaces)
                prims, build = rule.prims, rule.call
                prims = () if prims is None else prims(values)
                build = None if build is None else build(values)
                if choice is None:
                    choice = sf.choice = Choice(rule, bindings, self.now, values, prims, build)
                else:
                    choice.rule, choice.bindings, choice.fired_at = rule, bindings, self.now
                    choice.values, choice.prims, choice.call = values, prims, build
                self._moved = True
                if len(stack) > depth + 1:
                    del stack[depth + 1 :]  # (no frame of a plain program holds a resource)
            call = choice.call
            if call is None:
                task.actions = choice.prims
                return
            depth += 1
            if depth == len(stack):
                stack.append(_frame(self.program.procs[functor_of(call)], call))

    def remember_relation(self, call: tuple, found: object, reads: list) -> int:
        """Keep a relation call's answer until something it read changes: a
        fact, or the answer of another call it used (which is how a change
        climbs a recursion, one level at a time). The answer's token (a
        number, quick to hash, unlike a call on a long list) is what those who
        use the answer read."""
        token = new_name()
        self.relation_cache[call] = (found, token)
        _list_under(self._cache_readers, reads, call)
        return token

    def _invalidate(self, changed: set) -> None:
        """Drop the answers that read what changed, and those that used them;
        each dropped call joins ``changed`` (what read its answer must look
        again). A cache grown too big is emptied, and every task re-chosen."""
        cache, readers = self.relation_cache, self._cache_readers
        if len(cache) >= RELATION_CACHE_SIZE:
            self._forget_reads()
            return
        work = list(readers.keys() & changed)  # (the smaller one is looked through)
        while work:
            calls = readers.pop(work.pop(), None)
            if calls:
                for call in calls:
                    entry = cache.pop(call, None)
                    if entry is not None:
                        changed.add(entry[1])
                        work.append(entry[1])

    def _forget_reads(self) -> None:
        """Empty the relation cache and have every task chosen afresh this
        cycle: what was recorded of their reads can no longer be trusted."""
        self.relation_cache.clear()
        self._cache_readers.clear()
        self._fresh.extend(t for t in self.tasks if t not in self._fresh)

    def _dirty(self, changed: set) -> set[Task]:
        """The tasks that must be evaluated this cycle. Those started or with
        a timer run out are *forced*: each frame of theirs is chosen afresh;
        the others re-choose only in the frames whose reads changed."""
        if self._fresh or self._timed:
            forced: set[Task] = set(self._fresh)
            self._fresh = []
            now = self.now
            for task in self._timed:
                if task.deadline is not None and task.deadline <= now:
                    forced.add(task)
            dirty = forced | self._eager
        else:
            forced = _NO_TASKS
            dirty = self._eager.copy()
        readers = self._readers
        if readers:  # (none while every task is eager)
            for key in readers.keys() & changed:  # (the smaller one is looked through)
                dirty |= readers[key]
        self._forced = forced
        return dirty

    def _evaluate(self, task: Task) -> None:
        self.evaluations += 1
        before = task.actions
        eager = afresh = False
        if self.incremental:
            if task.eager_until:
                eager = self.cycle_no <= task.eager_until
                if not eager:  # incrementally again: nothing recorded of its reads
                    task.eager_until = 0
                    self._eager_through = 0
                    task.probing = True  # (a streak from now on doubles the next span)
                    task.last_cycle = self.cycle_no - 1
                    self._eager.discard(task)
                    afresh = True
            if eager:
                self._moved = False
            else:
                self.reading = []
                self._force = afresh or task in self._forced
                self._rechosen = 0
        try:
            self._walk(task)
        except TRRuntimeError as e:
            self._end_task(task, reason="error", error=str(e))
        finally:
            reads, self.reading = self.reading, None
        if task.actions != before and not task.ended:
            self._retally(task, before, task.actions)
        if task.ended or not self.incremental:
            return
        if eager:
            if self._timers:
                self._note_timers(task)
            else:
                task.seen_version = self.resources.version
            if self._moved:
                task.quiet = 0
            else:
                task.quiet += 1
                if task.quiet >= EAGER_QUIET:  # incrementally again from the next cycle
                    task.eager_until = self.cycle_no
                    self._eager_through = 0
            return
        self._record_deps(task, reads)
        if self._rechosen < len(task.stack):  # incremental evaluation saved a frame
            task.streak = 0
            task.probing = False
        elif task.last_cycle == self.cycle_no - 1:
            task.streak += 1
        else:  # a cycle without it came between
            task.streak = 1
            task.probing = False
        task.last_cycle = self.cycle_no
        if task.streak >= (EAGER_AGAIN if task.probing else EAGER_AFTER):
            self._go_eager(task)

    def _go_eager(self, task: Task) -> None:
        """Evaluate the task eagerly for a span (see ``EAGER_AFTER``). What
        its reads were is no longer kept up to date, so the index forgets
        them; when it comes back it is chosen afresh and they are recorded."""
        task.streak = 0
        span = min(2 * task.eager_span, EAGER_MAX_CYCLES) if task.probing else EAGER_CYCLES
        task.eager_span = span
        task.probing = False
        task.quiet = 0
        task.eager_until = self.cycle_no + span
        self._eager.add(task)
        self._eager_through = 0
        self._unindex(task)

    def _record_deps(self, task: Task, reads: list) -> None:
        """Note what this evaluation read and when its next timer runs out.
        ``reads`` are those of the frames chosen again and of the look at
        an atomic call's goal; a frame that kept its choice read what it read
        before, which is listed already. A read no longer made stays listed
        (the task may be evaluated in vain, not left out) until it is, or its
        new reads since the last sweep outnumber half its listed ones: then
        the listing is made exact again (``_sweep_reads``). (This, with
        ``_kept_prefix``, took the first 50 cycles of bench/'s tower builder
        of 20 blocks, which build the tower, from 4,208 to 3,797 Python
        opcodes each, and about 4% of their time, against listing every
        read of every evaluation anew.)"""
        self._note_timers(task)
        indexed = task.indexed
        if self._rechosen == 0 and task in self._read_dirty:
            self._sweep_reads(task, reads)  # (evaluated for a read it no longer makes)
            return
        if indexed.issuperset(reads):
            return
        unlisted = set(reads) - indexed
        _list_under(self._readers, unlisted, task)
        indexed |= unlisted
        task.grown += len(unlisted)
        if task.grown > SWEEP_READS + len(indexed) // 2:
            self._sweep_reads(task, reads)

    def _sweep_reads(self, task: Task, reads: list) -> None:
        """List the task under exactly what it reads now: its frames' reads
        and ``reads`` (this evaluation's, which has those of the look at an
        atomic call's goal)."""
        current = set(reads)
        for sf in task.stack:
            current.update(sf.reads)
        readers = self._readers
        for key in task.indexed - current:
            tasks = readers[key]
            tasks.discard(task)
            if not tasks:
                del readers[key]
        _list_under(readers, current - task.indexed, task)
        task.indexed = current
        task.grown = 0

    def _note_timers(self, task: Task) -> None:
        """When the task's next timer runs out; the resource queue it saw."""
        task.seen_version = self.resources.version
        if not self._timers:
            return
        deadline = None
        stack = task.stack
        for depth, sf in enumerate(stack):
            choice = sf.choice
            if choice is None or (choice.min_until is None and not choice.steps):
                continue
            if choice.min_until is not None and choice.min_until > self.now:
                deadline = choice.min_until if deadline is None else min(deadline, choice.min_until)
            if choice.steps and depth == len(stack) - 1:
                _, boundary = _timed_step(choice, self.now)
                if boundary is not None and (deadline is None or boundary < deadline):
                    deadline = boundary
        task.deadline = deadline
        if deadline is None:
            self._timed.discard(task)
        else:
            self._timed.add(task)

    def _unindex(self, task: Task) -> None:
        """Forget what the task read."""
        readers = self._readers
        for key in task.indexed:
            tasks = readers[key]
            tasks.discard(task)
            if not tasks:
                del readers[key]
        task.indexed = set()
        task.grown = 0

    def _forget_deps(self, task: Task) -> None:
        self._unindex(task)
        self._timed.discard(task)
        self._eager.discard(task)
        self._eager_through = 0
        if task in self._fresh:
            self._fresh.remove(task)

    def _retally(self, task: Task, before: tuple, after: tuple) -> None:
        """Count a task's change of actions: the diff costs what changed, not
        the number of tasks."""
        counts = self._action_count
        for action in before:
            left = counts[action] - 1
            if left:
                counts[action] = left
            else:
                del counts[action]
                self._stopped.append(action)
        for i, action in enumerate(after):
            if action in counts:
                counts[action] += 1
            else:
                counts[action] = 1
                self._started.append((task.order, i, action))

    def _diff_actions(self) -> CycleOutput | None:
        """``start`` and ``stop`` of this cycle. The actions are listed in the
        order they started; those started in one cycle in the tasks' order."""
        counts, active = self._action_count, self._active
        started, stopped = self._started, self._stopped
        self._started, self._stopped = [], []
        if len(stopped) > 1:
            stop = [a for a in dict.fromkeys(stopped) if a not in counts and a in active]
        elif stopped:
            a = stopped[0]
            stop = [a] if a not in counts and a in active else []
        else:
            stop = stopped
        if len(started) > 1:
            start = [a for _, _, a in sorted(started, key=_by_task) if a not in active]
            start = [a for a in dict.fromkeys(start) if a in counts]
        elif started:
            a = started[0][2]
            start = [a] if a not in active and a in counts else []
        else:
            start = []
        if not start and not stop:
            return None
        if len(stop) > 1:
            position = {a: i for i, a in enumerate(active)}
            stop.sort(key=position.__getitem__)
        for a in stop:
            del active[a]
        for a in start:
            active[a] = None
        self.actions = tuple(active)
        if self.trace.keep or self.trace.listeners:
            for a in stop:
                self._emit("stop", action=action_text(a))
            for a in start:
                self._emit("start", action=action_text(a))
        return CycleOutput(self.now, self.cycle_no, start, stop, self.actions)

    def _walk(self, task: Task) -> None:
        depth = 0
        outer_held: tuple | None = None  # resources of the enclosing atomic call
        stack = task.stack
        direct = self.reading is None
        trace = self.trace
        tracing = trace.keep or trace.listeners
        if not direct and not self._force:
            depth = self._kept_prefix(stack)
        while True:
            sf = stack[depth]
            proc = sf.proc
            if direct and proc.choose_direct is not None:
                # (``_choose_from`` and ``_chosen``, written out: eager tasks walk every cycle)
                found = proc.choose_direct(self, sf.args)
                if found is None:
                    self._no_rule(task, sf)
                    return
                index, values, bindings = found
                rule = proc.rules[index]
                prev = sf.choice
                if prev is None or rule is not prev.rule:
                    choice, status = self._make_choice(rule, bindings, values), FIRED
                elif bindings == prev.bindings:
                    choice, status = prev, CONTINUED
                else:
                    choice, status = self._make_choice(rule, bindings, values), REFIRED
            else:
                result = self._choose(sf) if not direct else self._choose_from(sf, 0, None)
                if result is None:
                    self._no_rule(task, sf)
                    return
                choice, status = result
            if status is CONTINUED:
                if trace.continued:
                    self._emit_rule("continued", task, sf, choice)
            else:
                sf.choice = choice
                self._moved = True
                if tracing:
                    self._emit_rule(status, task, sf, choice)
                if len(stack) > depth + 1:
                    self._discard(task, depth + 1)
                if choice.rule.updates:
                    if not task.updates:
                        self._updating.append(task)
                    task.updates.append(choice)
            call = choice.call
            if call is None:  # (a rule of primitive actions, timed ones, or none)
                task.actions = _current_actions(choice, self.now) if choice.steps else choice.prims
                if task.name in self.resources.wants:
                    self.resources.leave(task.name)
                if self._waiting_call:
                    self._waiting_call.pop(task.name, None)
                return
            if depth + 1 < len(stack):
                child = stack[depth + 1]
            else:
                child = _frame(self.program.procs[functor_of(call)], call)
                stack.append(child)
            if child.proc.atomic:
                need = self._resources_of(child)
                if outer_held is None:
                    if need and not child.held and not self._goal_holds(child):
                        if self._waiting_call.get(task.name) != child.call:
                            # a task waiting at another call has left that queue place
                            self.resources.leave(task.name)
                        if not self.resources.can_admit(task.name, need):
                            self._discard(task, depth + 1)
                            task.actions = ()
                            self._waiting_call[task.name] = child.call
                            if self.resources.wait(task.name, need):
                                self._emit_call("wait", task, child, need)
                            return
                        self._waiting_call.pop(task.name, None)
                        self.resources.acquire(task.name, need)
                        child.held = need
                        self._emit_call("acquire", task, child, need)
                    outer_held = child.held
                else:
                    missing = [r for r in need if r not in outer_held]
                    if missing:
                        raise TRRuntimeError(
                            f"the nested atomic call {format_term(child.call)} uses "
                            f"{', '.join(format_term(r) for r in missing)}, which the "
                            "enclosing atomic call does not hold"
                        )
            depth += 1

    def _kept_prefix(self, stack: list[StackFrame]) -> int:
        """How many frames from the root keep their choices this cycle, as
        ``_choose`` would find, with nothing else for the walk to do there:
        a deep stack whose bottom changes is walked from where it changes
        (its frames above cost more to walk through than to look at here).
        It stops at the leaf, above an atomic call (whose resources the walk
        looks at), and where ``_choose`` would have to look further."""
        changed = self._changed
        last = len(stack) - 1
        depth = 0
        while depth < last:
            sf = stack[depth]
            prev = sf.choice
            if sf.marks is None or prev is None or prev.rule.while_kind == "commit_while":
                break
            readset = sf.readset
            if readset is None:  # (a set made for a frame kept, as it is likely to be again)
                if not changed.isdisjoint(sf.reads):
                    break
                sf.readset = frozenset(sf.reads)
            elif not changed.isdisjoint(readset):
                break
            if stack[depth + 1].proc.atomic:
                break
            depth += 1
        return depth

    def _no_rule(self, task: Task, sf: StackFrame) -> None:
        self._end_task(
            task,
            reason="error",
            error=f"no rule of {sf.proc.name} applies to {format_term(sf.call)}",
        )

    def _admissible(self) -> bool:
        """Whether a waiting task could now be admitted (so a cycle must follow)."""
        queue = self.resources
        return any(queue.can_admit(t, queue.wants[t]) for t in queue.queue)

    def _resources_of(self, sf: StackFrame) -> tuple:
        out: list[object] = []
        for arg in sf.args:
            if arg not in out and self.symbols.is_resource(arg):
                out.append(arg)
        return tuple(out)

    def _goal_holds(self, sf: StackFrame) -> bool:
        rule = sf.proc.rules[0]
        trail: list[Var] = []
        try:
            return rule.guard.holds(self, rule.frame(sf.args), trail)
        finally:
            undo(trail, 0)

    def _holds_with(self, goal, rule: CompiledRule, sf: StackFrame, bindings: tuple) -> bool:
        trail: list[Var] = []
        try:
            return goal.holds(self, rule.frame(sf.args, bindings), trail)
        finally:
            undo(trail, 0)

    def _choose(self, sf: StackFrame) -> tuple[Choice, str] | None:
        """The rule this frame fires this cycle (section 4's evaluation), its
        reads recorded (``_choose_from`` where they are not).

        Incrementally, a frame whose rules up to the chosen one read nothing
        that changed keeps its choice (exactly what evaluating them again would
        give: the rules above are still false, the chosen one gives the same
        bindings), and a frame whose reads changed starts at the first rule
        whose reads did."""
        task_reads = self.reading
        prev = sf.choice
        marks = sf.marks
        start = 0
        if (
            prev is not None
            and marks is not None
            and not self._force
            and prev.rule.while_kind != "commit_while"
        ):
            reads = sf.reads
            changed = self._changed
            readset = sf.readset
            if changed.isdisjoint(reads if readset is None else readset):
                return prev, CONTINUED  # (and what it read is listed already)
            first = indexOf(map(changed.__contains__, reads), True)  # the first changed read
            start = max(0, bisect.bisect_right(marks, first) - 1)
            reads = reads[: marks[start]]
            marks = marks[:start]
        else:
            reads, marks = [], []
        self._rechosen += 1
        self.reading = reads
        try:
            result = self._choose_from(sf, start, marks)
        finally:
            self.reading = task_reads
        task_reads.extend(reads)
        sf.reads, sf.marks, sf.readset = reads, marks, None
        return result

    def _choose_from(
        self, sf: StackFrame, start: int, marks: list[int] | None
    ) -> tuple[Choice, str] | None:
        """Section 4's choice from rule ``start`` on (those above are known to
        be false); with ``marks``, where the reads of each rule tried begin in
        ``self.reading`` is appended to it."""
        prev = sf.choice
        now = self.now
        if prev is not None and prev.rule.while_kind == "commit_while":
            # (never reused: a frame whose choice is a commit_while is always re-chosen;
            # what this reads is the task's, in ``self.reading`` as it is)
            rule = prev.rule
            if (prev.min_until is not None and now < prev.min_until) or self._holds_with(
                rule.while_cond, rule, sf, prev.bindings
            ):
                return prev, CONTINUED
        rules = sf.proc.rules
        args = sf.args
        prev_rule = prev.rule if prev is not None else None
        choose = sf.proc.choose
        if choose is not None:  # no rule goes on without its guard: one call
            found = choose(self, args, start, marks)
            if found is None:
                return None
            index, values, bindings = found
            return self._chosen(rules[index], prev, values, bindings)
        reading = self.reading  # (the same list through the loop: only _choose swaps it)
        trail: list[Var] = []  # (empty again after each rule)
        for index in range(start, len(rules)):
            rule = rules[index]
            if marks is not None:
                marks.append(len(reading))
            if rule is prev_rule and rule.continues:
                if prev.min_until is not None and now < prev.min_until:
                    return prev, CONTINUED
                if rule.while_kind == "or_while" and (
                    self._holds_with(rule.guard, rule, sf, prev.bindings)
                    or self._holds_with(rule.while_cond, rule, sf, prev.bindings)
                ):
                    return prev, CONTINUED
            found = rule.attempt(self, args, trail)
            if trail:
                undo(trail, 0)
            if found is not None:
                return self._chosen(rule, prev, *found)
        return None

    def _chosen(
        self, rule: CompiledRule, prev: Choice | None, values: list, bindings: tuple
    ) -> tuple[Choice, str]:
        """The choice of ``rule``, whose guard holds with ``bindings``: the
        previous one if the same rule holds with the same bindings."""
        if prev is not None and rule is prev.rule:
            if bindings == prev.bindings:
                return prev, CONTINUED
            return self._make_choice(rule, bindings, values), REFIRED
        return self._make_choice(rule, bindings, values), FIRED

    def _make_choice(self, rule: CompiledRule, bindings: tuple, values: list) -> Choice:
        choice = Choice(rule, bindings, self.now, values)
        kind = rule.action_kind
        if kind == "prims":
            choice.prims = rule.prims(values)
        elif kind == "call":
            choice.call = rule.call(values)
        elif kind == "timed":
            steps = []
            for step in rule.steps:
                actions = step.actions(values)
                duration = step.duration(values) if step.duration is not None else None
                if duration is not None and duration < 0:
                    raise TRRuntimeError(f"a timed step has a negative duration ({duration})")
                steps.append((actions, duration))
            if all(d is not None for _, d in steps) and sum(d for _, d in steps) <= 0:
                raise TRRuntimeError("a repeating timed sequence must last more than 0 seconds")
            choice.steps = tuple(steps)
        if rule.min_time is not None:
            choice.min_until = self.now + rule.min_time(values)
        return choice

    # ------------------------------------------------------------ updates

    def _run_updates(self) -> None:
        updating, self._updating = self._updating, []
        for task in sorted(updating, key=_start_order):
            if task.ended:
                continue
            pending, task.updates = task.updates, []
            for choice in pending:
                for update in choice.rule.updates:
                    try:
                        self._apply_update(task, update, choice.values)
                    except TRRuntimeError as e:
                        self.report(f"error: {update.span}: {e}")

    def _apply_update(self, task: Task, update, values: list) -> None:
        kind = update.kind
        args = [b(values) for b in update.args]
        if kind == "remember":
            fact = ground_value(args[0], "the fact to remember")
            if self.store.remember(fact):
                self._emit_fact("remember", task, fact)
                self._due = True
        elif kind == "forget":
            for fact in self.store.forget(resolve(args[0])):
                self._emit_fact("forget", task, fact)
                self._due = True
        elif kind == "start_task":
            name = ground_value(args[0], "the task name")
            call = ground_value(args[1], "the task call")
            self.start_task(format_term(name), call)
        elif kind == "kill_task":
            name = ground_value(args[0], "the task name")
            self.kill_task(format_term(name))
        elif kind == "log":
            text = format_term(resolve(args[0]))
            self._emit("log", task=task.name, message=text)
            self.report(f"log: {task.name}: {text}")

    # ------------------------------------------------------------ trace

    def _emit(self, event: str, **fields) -> None:
        if self.trace.active:
            self.trace.emit({"cycle": self.cycle_no, "time": self.now, "event": event, **fields})

    def _emit_frame(self, event: str, task: Task, sf: StackFrame, **fields) -> None:
        """An event at a frame of a task's stack: a rule chosen there, its call
        admitted, waiting or released."""
        self._emit(
            event,
            task=task.name,
            proc=sf.proc.name,
            args=[format_term(a) for a in sf.args],
            **fields,
        )

    def _emit_rule(self, event: str, task: Task, sf: StackFrame, choice: Choice) -> None:
        if self.trace.active:
            self._emit_frame(event, task, sf, rule=choice.rule.index, line=choice.rule.line)

    def _emit_fact(self, event: str, task: Task, fact: object) -> None:
        if self.trace.active:
            self._emit(event, task=task.name, fact=format_term(fact))

    def _emit_call(self, event: str, task: Task, sf: StackFrame, resources: tuple) -> None:
        if self.trace.active:
            self._emit_frame(event, task, sf, resources=[format_term(r) for r in resources])

    # ------------------------------------------------------------ introspection

    def describe_tasks(self) -> str:
        """Each task's call stack, current rules and resources; then the queue."""
        lines = []
        for task in self.tasks:
            state = "waiting" if self.resources.is_waiting(task.name) else "running"
            lines.append(f"task {task.name} ({state}): {format_term(task.call)}")
            for depth, sf in enumerate(task.stack):
                rule = (
                    f"rule {sf.choice.rule.index} (line {sf.choice.rule.line})"
                    if sf.choice
                    else "-"
                )
                held = f"  holds {', '.join(format_term(r) for r in sf.held)}" if sf.held else ""
                lines.append(f"  {'  ' * depth}{format_term(sf.call)}: {rule}{held}")
            if task.actions:
                lines.append(f"  actions: {', '.join(format_term(a) for a in task.actions)}")
        lines.append("resources:")
        lines.append(self.resources.describe())
        return "\n".join(lines)


_NO_TASKS: frozenset[Task] = frozenset()


def _holds(task: Task) -> bool:
    return any(sf.held for sf in task.stack)


def _start_order(task: Task) -> int:
    return task.order


def _by_task(started: tuple[int, int, object]) -> tuple[int, int]:
    return started[0], started[1]


def _list_under(index: dict, keys: Iterable, item: object) -> None:
    """Add ``item`` to the set ``index[key]`` of each of ``keys`` (an index
    of reads: the tasks, or the cached relation calls, that made each one)."""
    for key in keys:
        items = index.get(key)
        if items is None:
            index[key] = {item}
        else:
            items.add(item)


def _frame(proc: CompiledProc, call: object) -> StackFrame:
    args = call[1:] if type(call) is tuple else ()
    return StackFrame(proc, call, tuple(args))


def _timed_step(choice: Choice, now: float) -> tuple[int, float | None]:
    """The current step of a timed sequence and when it ends (``None``: never)."""
    steps = choice.steps
    start = choice.fired_at
    if all(d is not None for _, d in steps):
        total = sum(d for _, d in steps)
        base = start + math.floor((now - start) / total) * total
        while True:  # a second round only where float rounding put `base` a period early
            acc = base
            for i, (_, d) in enumerate(steps):
                acc += d
                if now < acc:
                    return i, acc
            base = acc
    acc = start
    for i, (_, d) in enumerate(steps[:-1]):
        acc += d
        if now < acc:
            return i, acc
    return len(steps) - 1, None


def _current_actions(choice: Choice, now: float) -> tuple:
    if choice.steps:
        index, _ = _timed_step(choice, now)
        return choice.steps[index][0]
    return choice.prims
