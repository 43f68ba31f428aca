"""A node that sends each arm controller a fixed list of goals, one after another.

A stand-in for the spatial node above the controllers, for tests, benchmarks
and demos: it advances an arm to its next goal when that arm's controller
reports the current one ``done``, stops the arm at ``failed``, and waits on
``("wait", other_arm, k)`` until the other arm has finished its first ``k``
goals (so that a hand-over is picked up only after it was put down).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from robot.belief import DONE, FAILED, ControllerBelief
from trlang.runtime.hierarchy import Node, Policy

Goal = tuple[object, ...]


@dataclass(frozen=True)
class Progress:
    """How far each arm has got: index of its current goal, and its controller's last report."""

    index: tuple[tuple[str, int], ...]
    reports: tuple[tuple[str, Goal | None, str], ...] = ()

    def at(self, arm: str) -> int:
        return dict(self.index)[arm]

    def report(self, arm: str) -> tuple[Goal | None, str]:
        for a, goal, status in self.reports:
            if a == arm:
                return goal, status
        return None, "idle"


class Sequencer(Node[Progress, tuple, Goal, tuple]):
    """Runs ``goals[arm]`` on each arm's controller in order."""

    def __init__(self, goals: Mapping[str, Sequence[Goal]], name: str = "sequencer") -> None:
        super().__init__(name)
        self.goals = {arm: tuple(tuple(g) for g in gs) for arm, gs in goals.items()}

    def initial_belief(self) -> Progress:
        return Progress(tuple((arm, 0) for arm in sorted(self.goals)))

    def initial_policy(self) -> Policy[Progress, tuple]:
        return self._run

    def observation_update(self, observations: frozenset[tuple], belief: Progress) -> Progress:
        reports = tuple(sorted((o[1], o[2], o[3]) for o in observations if o[0] == "status"))
        return replace(belief, reports=reports)

    def action_update(self, actions: frozenset[tuple], belief: Progress) -> Progress:
        index = dict(belief.index)
        for a in actions:
            if a[0] == "next":
                index[a[1]] = a[2]
        return replace(belief, index=tuple(sorted(index.items())))

    def _run(self, p: Progress) -> frozenset[tuple]:
        out: set[tuple] = set()
        for arm, goals in self.goals.items():
            i = p.at(arm)
            goal, status = p.report(arm)
            if i < len(goals) and goals[i] == goal and status == DONE:
                out.add(("next", arm, i + 1))
                i += 1
            if i >= len(goals) or (goal == goals[i] and status == FAILED):
                continue
            g = goals[i]
            if g[0] == "wait":
                other, k = str(g[1]), int(g[2])
                if p.at(other) >= k:
                    out.add(("next", arm, i + 1))
                continue
            out.add(("goal", arm, g))
        return frozenset(out)

    def finished(self, p: Progress) -> bool:
        return all(p.at(arm) >= len(gs) for arm, gs in self.goals.items())

    def failed(self, p: Progress) -> list[str]:
        """The arms whose current goal failed."""
        out = []
        for arm, goals in self.goals.items():
            i = p.at(arm)
            goal, status = p.report(arm)
            if i < len(goals) and goal == goals[i] and status == FAILED:
                out.append(arm)
        return out


def status_sensing(arm: str) -> Callable[[ControllerBelief], frozenset[tuple]]:
    """phi_{controller,sequencer}: the controller's goal and status."""
    return lambda b: frozenset({("status", arm, b.goal, b.status)})


def goal_parameters(arm: str) -> Callable[[frozenset[tuple]], frozenset[Goal]]:
    """psi_{sequencer,controller}: the goal the sequencer sends this arm."""
    return lambda actions: frozenset(a[2] for a in actions if a[0] == "goal" and a[1] == arm)
