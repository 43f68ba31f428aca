"""A stall is an error, not silence: noticing a run that can no longer reach its goal.

A tower program that waits for a block its world will never show it (one the
robot's mind's eye lost, say) idles for ever; a run must end there and say why.
``StallWatch`` is told after every update what the program senses and
commands (its percepts and actions) and how many edits the person has made;
the run is *stalled* once none of these has changed for ``STALL_AFTER``
simulated seconds, no person edit is still to come and the goal does not hold.
(The percepts count: a robot looking for a hidden block changes what the
program believes while the program waits for it.) ``describe_stall`` is the ``stalled:`` line: what
each task waits for (the resources it queues for, the action it keeps on, or
the rule it rests in), so that the user sees where to look.

Both worlds use it: the symbolic world (``robot.run``), whose runs also stall
at once when nothing at all can change any more, and the PyBullet robot
(``robot.pybullet_run``), whose spatial node adds why it does not carry out
an action (``explain``).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from trlang.runtime.agent import Agent
from trlang.terms import format_term

__all__ = [
    "STALL_AFTER",
    "StallWatch",
    "describe_stall",
    "describe_tasks_waiting",
    "fill_waiting",
    "waiting_template",
]

STALL_AFTER = 60.0
"""Simulated seconds without a change of the program's percepts or actions or a person's
edit after which a run without its goal is stalled (a robot's pick-and-place takes a few)."""


class StallWatch:
    """When the program's actions or the person last changed anything."""

    def __init__(self, start: float = 0.0, after: float = STALL_AFTER) -> None:
        self.after = after
        self.since = start
        self._state: frozenset[object] | None = None
        self._edits = 0

    def observe(self, time: float, state: frozenset[object], person_edits: int) -> None:
        """After an update at ``time``: the program's current percepts and actions
        (``state``), and how many edits the person has made so far (a new one is a
        change)."""
        if state != self._state or person_edits != self._edits:
            self._state = state
            self._edits = person_edits
            self.since = time

    def stalled(self, time: float, *, reached: bool, edits_to_come: bool) -> bool:
        return not reached and not edits_to_come and time - self.since >= self.after

    def quiet_for(self, time: float) -> str:
        """The stall's reason, for ``describe_stall``."""
        return f"nothing changed for {time - self.since:.1f} s (since {self.since:.2f} s)"


def describe_tasks_waiting(agent: Agent, explain: Callable[[object], str | None] | None) -> str:
    """What each task of ``agent`` waits for, ``; `` between tasks."""
    parts = []
    queue = agent.resources
    for task in agent.tasks:
        name = task.name
        if queue.is_waiting(name):
            wanted = queue.wants[name]
            holders = sorted({queue.holder[r] for r in wanted if r in queue.holder})
            held = f" (held by {', '.join(holders)})" if holders else ""
            resources = ", ".join(format_term(r) for r in wanted)
            parts.append(f"{name} waits for {resources}{held}")
        elif task.actions:
            shown = []
            for action in task.actions:
                why = explain(action) if explain is not None else None
                shown.append(format_term(action) + (f" ({why})" if why else ""))
            parts.append(f"{name} waits for {', '.join(shown)} to complete")
        else:
            parts.append(f"{name} rests in {_deepest_rule(task)}")
    if not parts:
        return "no task is running"
    return "; ".join(parts)


def describe_stall(
    agent: Agent, reason: str, explain: Callable[[object], str | None] | None = None
) -> str:
    """The ``stalled:`` line: ``reason`` (what has not changed), then what each task
    waits for; ``explain`` may say why an action is not being carried out."""
    return f"stalled: {reason}, without the goal: {describe_tasks_waiting(agent, explain)}"


def _deepest_rule(task: Any) -> str:
    """The deepest procedure call of ``task`` and the rule it fired there."""
    if not task.stack:
        return format_term(task.call)
    frame = task.stack[-1]
    choice = frame.choice
    rule = f" rule {choice.rule.index} (line {choice.rule.line})" if choice else ""
    return f"{format_term(frame.call)}{rule}, which does nothing"


#: marks, in ``waiting_template``'s text, where an action's reason goes
_MARK = "\x00"


def waiting_template(agent: Agent) -> str:
    """``describe_tasks_waiting`` with each action's reason left as a mark, for
    a process that knows the tasks but not the reasons (the TR node's, in a
    distributed run): ``fill_waiting`` puts them in where they are known."""
    return describe_tasks_waiting(agent, lambda action: f"{_MARK}{format_term(action)}{_MARK}")


def fill_waiting(template: str, explain: Callable[[str], str | None]) -> str:
    """``waiting_template``'s text with each action's reason (``explain`` of
    its text), as ``describe_tasks_waiting`` would have written it."""

    def reason(match: re.Match[str]) -> str:
        why = explain(match.group(1))
        return f" ({why})" if why else ""

    return re.sub(f" \\({_MARK}(.*?){_MARK}\\)", reason, template)
