"""Eager tasks: a task whose reads change every cycle stops recording them.

Recording what a task reads pays only if its next evaluation can be skipped,
or some of its frames kept. A task that had to choose again in every frame of
its stack in ``after`` cycles in a row is evaluated *eagerly* for the next
``span`` cycles: every cycle, every frame chosen afresh, with the untracked
code, nothing it reads recorded. Then it is evaluated incrementally again
(afresh, its reads recorded); if it goes eager again at once (``again``
cycles that choose every frame, none skipped between), looking did not pay,
and the next span is twice as long, up to ``max_span``. An eager task whose
frames all kept their choices in ``quiet`` cycles in a row (what it reads has
stopped changing, or not enough to matter) is incremental again at once.

(Why these numbers: bench/HISTORY.md.) This changes what a cycle costs,
never what it gives: the differential tests run it with short spans.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EagerPolicy:
    after: int = 4
    again: int = 2
    span: int = 64
    max_span: int = 4096
    quiet: int = 8

    def __post_init__(self) -> None:
        self.tasks: set = set()  # the eager tasks
        # the last cycle up to which every task is known to be eager (0: not
        # known; reset wherever a task starts, ends, or goes eager or back)
        self.through = 0

    def is_eager(self, task, cycle_no: int) -> tuple[bool, bool]:
        """Whether the task is evaluated eagerly in this cycle; and whether,
        its span just over, it is evaluated afresh (its reads not known)."""
        if not task.eager_until:
            return False, False
        if cycle_no <= task.eager_until:
            return True, False
        task.eager_until = 0
        self.through = 0
        task.probing = True  # (a streak from now on doubles the next span)
        task.last_cycle = cycle_no - 1
        self.tasks.discard(task)
        return False, True

    def after_eager(self, task, moved: bool, cycle_no: int) -> None:
        """An eager evaluation; ``moved``: a frame of it changed its choice."""
        if moved:
            task.quiet = 0
            return
        task.quiet += 1
        if task.quiet >= self.quiet:  # incrementally again from the next cycle
            task.eager_until = cycle_no
            self.through = 0

    def after_incremental(self, task, every_frame: bool, cycle_no: int) -> bool:
        """An incremental evaluation (``every_frame``: it had to choose again
        in every frame); whether the task now goes eager."""
        if not every_frame:  # incremental evaluation saved a frame
            task.streak = 0
            task.probing = False
        elif task.last_cycle == cycle_no - 1:
            task.streak += 1
        else:  # a cycle without it came between
            task.streak = 1
            task.probing = False
        task.last_cycle = cycle_no
        if task.streak < (self.again if task.probing else self.after):
            return False
        task.streak = 0
        span = min(2 * task.eager_span, self.max_span) if task.probing else self.span
        task.eager_span = span
        task.probing = False
        task.quiet = 0
        task.eager_until = cycle_no + span
        self.tasks.add(task)
        self.through = 0
        return True

    def all_eager(self, tasks: list, cycle_no: int) -> bool:
        """Whether every task is evaluated eagerly in the next cycle (and up
        to which cycle, kept in ``through``)."""
        if self.through > cycle_no:
            return True
        if not tasks or len(self.tasks) != len(tasks):
            return False
        self.through = min(task.eager_until for task in tasks)
        return self.through > cycle_no

    def forget(self, task) -> None:
        self.tasks.discard(task)
        self.through = 0
