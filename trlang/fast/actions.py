"""The action diff kept by counting: a cycle costs what changed, not the tasks.

The reference evaluator unions every task's actions each cycle and compares
them with the last cycle's. Here each action is counted by the tasks that do
it; a task whose actions changed is re-counted (``retally``), and the diff
looks only at the actions whose count left or reached zero. Keys are terms as
they are where no float can occur (the program is ``float_free``), and
``terms.term_key`` otherwise, so that ``a(1)`` and ``a(1.0)`` stay two actions.
"""

from __future__ import annotations

from trlang.runtime.agent import CycleOutput
from trlang.terms import term_key


def _by_task(started: tuple[int, int, object, object]) -> tuple[int, int]:
    return started[0], started[1]


class ActionTally:
    def __init__(self, float_free: bool) -> None:
        self.keyed = not float_free
        self.counts: dict[object, int] = {}  # key -> how many tasks do it now
        self.active: dict[object, object] = {}  # key -> action, as last output, in order
        # this cycle's moves: the actions added that were not active (with
        # their task's start order and place in its actions), and the keys
        # whose count reached zero
        self.started: list[tuple[int, int, object, object]] = []
        self.stopped: list[object] = []

    def retally(self, task, before: tuple, after: tuple) -> None:
        """Count a task's change of actions from ``before`` to ``after``."""
        counts, active = self.counts, self.active
        keyed = self.keyed
        for action in before:
            key = term_key(action) if keyed else action
            left = counts[key] - 1
            if left:
                counts[key] = left
            else:
                del counts[key]
                self.stopped.append(key)
        for i, action in enumerate(after):
            key = term_key(action) if keyed else action
            if key in counts:
                counts[key] += 1
            else:
                counts[key] = 1
            if key not in active:  # (its place: the first task in start order that adds it)
                self.started.append((task.order, i, key, action))

    @property
    def moved(self) -> bool:
        return bool(self.started or self.stopped)

    def diff(self, now: float, cycle_no: int) -> tuple[CycleOutput | None, list, list]:
        """This cycle's output (``None``: no change), with its stopped and
        started actions, as ``ReferenceAgent._diff_actions`` gives them."""
        counts, active = self.counts, self.active
        started, stopped = self.started, self.stopped
        self.started, self.stopped = [], []
        if len(stopped) > 1:
            stop_keys = [k for k in dict.fromkeys(stopped) if k not in counts and k in active]
        elif stopped:
            k = stopped[0]
            stop_keys = [k] if k not in counts and k in active else []
        else:
            stop_keys = stopped
        if len(started) > 1:
            first = {}
            for _, _, key, action in sorted(started, key=_by_task):
                if key in counts and key not in first:
                    first[key] = action
            start = list(first.items())
        elif started:
            _, _, key, action = started[0]
            start = [(key, action)] if key in counts else []
        else:
            start = []
        if not start and not stop_keys:
            return None, [], []
        if len(stop_keys) > 1:
            position = {k: i for i, k in enumerate(active)}
            stop_keys.sort(key=position.__getitem__)
        stop = [active.pop(k) for k in stop_keys]
        for key, action in start:
            active[key] = action
        start_actions = [action for _, action in start]
        output = CycleOutput(now, cycle_no, start_actions, stop, tuple(active.values()))
        return output, stop, start_actions

    def swap(self, agent, before: tuple, after: tuple) -> CycleOutput:
        """The change of ``agent``'s lone task that did one action or none
        and now does another one or none (``len(after) < 2``), worked out at
        once (the agent's actions are the task's). For a float-free program only."""
        if after:
            action = after[0]
            self.active, self.counts = {action: action}, {action: 1}
        else:
            self.active, self.counts = {}, {}
        agent.actions = after
        return CycleOutput(agent.now, agent.cycle_no, list(after), list(before), after)
