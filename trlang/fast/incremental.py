"""Incremental evaluation: which tasks a cycle must evaluate, and what they read.

A task's evaluation is a function of what its guards read (facts by index
bucket or whole predicate, the clock, the tasks, cached relation answers:
their names are in ``trlang.fast.reads``), of its timers, and, while it
waits, of the resource queue. A task none of whose reads changed, whose
timers did not run out and that saw the queue as it is would only continue
in every frame, so it is not evaluated: the engine knows what that gives.
Within a task evaluated, a frame whose rules up to the chosen one read
nothing that changed keeps its choice (``kept``), and one whose reads
changed starts at the first rule whose reads did.
"""

from __future__ import annotations

import bisect
from operator import indexOf

from trlang.fast.relations import list_under
from trlang.runtime.reference import timed_step

#: reads a task's listing may gain (beyond half its size) before the reads
#: its frames no longer make are dropped from it (see ``ReadIndex.record``)
SWEEP_READS = 16


class ReadIndex:
    """Each read, and the tasks whose evaluations made it (or once did:
    entries are dropped lazily, so that a task whose reads shift does not pay)."""

    def __init__(self) -> None:
        self.readers: dict[int, set] = {}

    def touched(self, changed: set) -> set:
        """The tasks listed under any of the reads that changed."""
        readers = self.readers
        out: set = set()
        if readers:
            for key in readers.keys() & changed:  # (the smaller one is looked through)
                out |= readers[key]
        return out

    def record(self, task, reads: list, read_dirty: bool) -> None:
        """List what an evaluation read. ``reads`` are those of the frames
        that chose again (and of a look at an atomic call's goal); a frame
        that kept its choice read what it read before, which is listed
        already. A read no longer made stays listed (the task may be
        evaluated in vain, never left out) until the task was evaluated for
        it and chose nothing anew, or its new reads since the last sweep
        outnumber half its listed ones: then the listing is made exact again
        (cheaper than listing every read of every evaluation anew:
        bench/HISTORY.md)."""
        indexed = task.indexed
        if read_dirty:  # evaluated for a read that it may no longer make
            self.sweep(task, reads)
            return
        if indexed.issuperset(reads):
            return
        unlisted = set(reads) - indexed
        list_under(self.readers, unlisted, task)
        indexed |= unlisted
        task.grown += len(unlisted)
        if task.grown > SWEEP_READS + len(indexed) // 2:
            self.sweep(task, reads)

    def sweep(self, task, reads: list) -> None:
        """List the task under exactly what it reads now: its frames' reads,
        and ``reads`` (which has those of a look at an atomic call's goal)."""
        current = set(reads)
        for frame in task.stack:
            current.update(frame.reads)
        readers = self.readers
        for key in task.indexed - current:
            tasks = readers[key]
            tasks.discard(task)
            if not tasks:
                del readers[key]
        list_under(readers, current - task.indexed, task)
        task.indexed = current
        task.grown = 0

    def unindex(self, task) -> None:
        """Forget what the task read."""
        readers = self.readers
        for key in task.indexed:
            tasks = readers[key]
            tasks.discard(task)
            if not tasks:
                del readers[key]
        task.indexed = set()
        task.grown = 0


def kept(frame, changed: set) -> bool:
    """Whether a frame keeps its choice: it has recorded reads, its choice
    is no ``commit_while`` (whose condition is always looked at first), and
    none of its reads changed. (A set of the reads is made the first time a
    frame is kept, as it is likely to be again.)"""
    if frame.marks is None:
        return False
    prev = frame.choice
    if prev is None or prev.rule.while_kind == "commit_while":
        return False
    readset = frame.readset
    if readset is None:
        if not changed.isdisjoint(frame.reads):
            return False
        frame.readset = frozenset(frame.reads)
        return True
    return changed.isdisjoint(readset)


def first_changed_rule(frame, changed: set) -> int:
    """The first rule of a frame whose reads changed (the rules above it
    are still false); the frame's reads and marks cut back to before it."""
    reads, marks = frame.reads, frame.marks
    first = indexOf(map(changed.__contains__, reads), True)  # the first changed read
    start = max(0, bisect.bisect_right(marks, first) - 1)
    return start


class Timers:
    """The tasks with a timer pending, and when each one's next runs out."""

    def __init__(self) -> None:
        self.timed: set = set()

    def note(self, task, now: float) -> None:
        """When the task's next timer runs out (``task.deadline``)."""
        deadline = None
        for frame in task.stack:
            choice = frame.choice
            if choice is None:
                continue
            if choice.min_until is not None and choice.min_until > now:
                deadline = choice.min_until if deadline is None else min(deadline, choice.min_until)
            if choice.steps:
                _, boundary = timed_step(choice, now)
                if boundary is not None and (deadline is None or boundary < deadline):
                    deadline = boundary
        task.deadline = deadline
        if deadline is None:
            self.timed.discard(task)
        else:
            self.timed.add(task)

    def due(self, now: float) -> list:
        """The tasks whose timer has run out."""
        return [t for t in self.timed if t.deadline is not None and t.deadline <= now]

    def next(self, now: float) -> float | None:
        return min((t.deadline for t in self.timed if t.deadline > now), default=None)
