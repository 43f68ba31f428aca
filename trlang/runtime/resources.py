"""The fair resource queue of LANGUAGE.md section 5.

Who holds which resource, and the first-in first-out queue of waiting tasks
with what each wants. A task is admitted only if none of its resources is
held and none is wanted by a task ahead of it in the queue: acquisition is
all or nothing (no deadlock) and nobody overtakes a task that waited longer
(no starvation).
"""

from __future__ import annotations

from trlang.terms import format_term


class ResourceQueue:
    def __init__(self) -> None:
        self.holder: dict[object, str] = {}  # resource -> task name
        self.queue: list[str] = []  # waiting task names, first come first
        self.wants: dict[str, tuple] = {}  # waiting task -> resources it waits for
        self.version = 0  # counts changes of holders and queue: waiting tasks re-check on one

    def can_admit(self, task: str, need: tuple) -> bool:
        for r in need:
            if r in self.holder and self.holder[r] != task:
                return False
        for other in self.queue:
            if other == task:
                break
            wanted = self.wants[other]
            if any(r in wanted for r in need):
                return False
        return True

    def acquire(self, task: str, need: tuple) -> None:
        for r in need:
            self.holder[r] = task
        self.version += 1
        self.leave(task)

    def release(self, task: str, held: tuple) -> None:
        for r in held:
            if self.holder.get(r) == task:
                del self.holder[r]
        self.version += 1

    def wait(self, task: str, need: tuple) -> bool:
        """Join the back of the queue (or update what is wanted); ``True`` if newly queued."""
        if self.wants.get(task) != need:
            self.version += 1
        self.wants[task] = need
        if task in self.queue:
            return False
        self.queue.append(task)
        return True

    def leave(self, task: str) -> None:
        if task in self.wants:
            del self.wants[task]
            self.queue.remove(task)
            self.version += 1

    def is_waiting(self, task: str) -> bool:
        return task in self.wants

    def wanted(self, resources: set) -> bool:
        """Whether a waiting task wants any of ``resources``."""
        return any(r in resources for t in self.queue for r in self.wants[t])

    def describe(self) -> str:
        """A readable view of who holds what and who waits, in order."""
        lines = []
        by_task: dict[str, list[object]] = {}
        for r, t in self.holder.items():
            by_task.setdefault(t, []).append(r)
        if by_task:
            for t, rs in by_task.items():
                lines.append(f"  {t} holds {', '.join(format_term(r) for r in rs)}")
        else:
            lines.append("  no resource is held")
        if self.queue:
            for i, t in enumerate(self.queue, 1):
                wanted = ", ".join(format_term(r) for r in self.wants[t])
                lines.append(f"  {i}. {t} waits for {wanted}")
        else:
            lines.append("  no task is waiting")
        return "\n".join(lines)
