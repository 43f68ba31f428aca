"""Exact shortest makespans for the blocks world: how soon the arms, working at once, can finish.

``bench.optimal`` counts moves; this counts time. Every pickup and putdown
takes the same time (one step), each arm does one at a time, and two arms
may not work on the same table at once (a clash, ``robot.blocks``). A plan
is then a sequence of steps, each giving every arm one action or none.

Steps of whole durations lose nothing: in any clash-free schedule, moving
every action's start down to a whole number of steps keeps the order of any
two actions that did not overlap (``s + 1 <= t`` gives ``floor(s) + 1 <=
floor(t)``), so the schedule stays clash-free, legal and no longer. And two
actions on different tables in one step never interact: each touches only
blocks standing on its own table (or the one in its hand).

The search is A* over the states of ``bench.optimal`` (block places and arm
contents), each step costing 1, with the same two prunings of moves (a block
nothing forces to move never moves; a held block goes on its final place or
a table, never on another block); ``tests/test_makespan.py`` checks both
against a search with no pruning. Its heuristic, a lower bound on the steps
left, is the largest of: the actions left over the number of arms, and, for
each table, the actions that must happen at it (one a step). The actions
left are each forced block's own: a pickup where it stands (none if it is in
hand), a putdown on its tower's table, and, for a block that must cross from
one side table to the other, a putdown and a pickup on the shared table.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque
from collections.abc import Iterator

from bench.optimal import _HELD, Problem, _Space

__all__ = ["brute_makespan", "makespan_plan", "optimal_makespan", "replay_steps"]

Step = tuple[tuple, ...]
"""The actions (``("pickup", arm, block)`` / ``("putdown", arm, place)``) started in one step."""


class _Timed(_Space):
    """``_Space`` searched by steps of time: every arm may act in each step."""

    def __init__(self, problem: Problem) -> None:
        super().__init__(problem)
        self.shared = [t for t in (-1 - i for i in range(len(self.tables))) if self._shared(t)]

    def _shared(self, table: int) -> bool:
        return sum(1 for r in self.reach if table in r) > 1

    def lower_bound(self, st: tuple[int, ...]) -> int:
        """Steps still needed at least (0 exactly when the goal holds)."""
        _, above, must, table = self.analyse(st)
        load: dict[int, int] = {}
        total = 0
        for x in range(self.n):
            if not must[x]:
                continue
            gt = self.goal_table[x]
            if st[x] <= _HELD:
                reach = self.reach[_HELD - st[x]]
                total += 1
                if gt is not None:
                    load[gt] = load.get(gt, 0) + 1
                    if gt not in reach:
                        total += 2
                        for t in self.shared:
                            load[t] = load.get(t, 0) + 2
                continue
            t = table[x]
            load[t] = load.get(t, 0) + 1
            total += 2
            if gt is not None:
                load[gt] = load.get(gt, 0) + 1
                if self.table_dist[(t, gt)] == 2:
                    total += 2
                    for s in self.shared:
                        load[s] = load.get(s, 0) + 2
        arms = len(self.arms)
        return max([-(-total // arms), *load.values()], default=0)

    def arm_options(
        self, st: tuple[int, ...], arm: int, analysis: tuple, pruned: bool = True
    ) -> list[tuple[tuple, int, int, int]]:
        """What ``arm`` may do in a step: (action, table, block, new place code)."""
        _, above, must, table = analysis
        held = next((x for x in range(self.n) if st[x] == _HELD - arm), -1)
        options = []
        if held >= 0:
            places = sorted(self.reach[arm])
            if pruned:
                spot = self.final_spot(held, arm, st, above, must, table)
                if spot is not None and spot >= 0:
                    places.append(spot)
            else:
                places += [
                    y
                    for y in range(self.n)
                    if y != held
                    and st[y] > _HELD
                    and above[y] == -1
                    and table[y] in self.reach[arm]
                ]
            for p in places:
                where = p if p < 0 else table[p]
                options.append((("putdown", self.arms[arm], self.place_name[p]), where, held, p))
        else:
            for y in range(self.n):
                if st[y] <= _HELD or above[y] != -1 or table[y] not in self.reach[arm]:
                    continue
                if pruned and not must[y]:
                    continue
                options.append(
                    (("pickup", self.arms[arm], self.names[y]), table[y], y, _HELD - arm)
                )
        return options

    def steps(self, st: tuple[int, ...], pruned: bool = True) -> Iterator[tuple[Step, tuple]]:
        """Every step from ``st`` in which some arm acts, no two arms at one table."""
        analysis = self.analyse(st)
        per_arm = [
            [None, *self.arm_options(st, a, analysis, pruned)] for a in range(len(self.arms))
        ]
        for combo in itertools.product(*per_arm):
            chosen = [c for c in combo if c is not None]
            if not chosen or len({c[1] for c in chosen}) < len(chosen):
                continue
            nxt = list(st)
            for _action, _table, block, code in chosen:
                nxt[block] = code
            yield tuple(c[0] for c in chosen), tuple(nxt)


def makespan_plan(problem: Problem, limit: int = 2_000_000) -> list[Step]:
    """A plan of fewest steps; raises ``ValueError`` past ``limit`` states."""
    space = _Timed(problem)
    start = space.start
    g = {start: 0}
    parent: dict[tuple, tuple[tuple, Step] | None] = {start: None}
    heap = [(space.lower_bound(start), 0, 0, start)]
    tick = 0
    while heap:
        _, cost, _, st = heapq.heappop(heap)
        if cost != g[st]:
            continue  # a stale entry
        if space.analyse(st)[0] == 0:
            plan = []
            while parent[st] is not None:
                st, step = parent[st]  # type: ignore[misc]
                plan.append(step)
            return plan[::-1]
        for step, nxt in space.steps(st):
            if cost + 1 < g.get(nxt, 1 << 30):
                g[nxt] = cost + 1
                parent[nxt] = (st, step)
                tick += 1
                heapq.heappush(heap, (cost + 1 + space.lower_bound(nxt), cost + 1, tick, nxt))
        if len(g) > limit:
            raise ValueError(f"gave up after {limit} states on {problem}")
    raise ValueError(f"no plan for {problem}")


def optimal_makespan(problem: Problem, duration: float = 1.0, limit: int = 2_000_000) -> float:
    """The shortest time in which the arms can reach the goal, each action ``duration``."""
    return len(makespan_plan(problem, limit)) * duration


def brute_makespan(problem: Problem, limit: int = 2_000_000) -> int:
    """Fewest steps by breadth-first search over every legal step, unpruned: for testing."""
    space = _Timed(problem)
    dist = {space.start: 0}
    queue = deque([space.start])
    while queue:
        st = queue.popleft()
        if space.is_goal(st, problem.goals):
            return dist[st]
        for _step, nxt in space.steps(st, pruned=False):
            if nxt not in dist:
                dist[nxt] = dist[st] + 1
                queue.append(nxt)
        if len(dist) > limit:
            raise ValueError(f"brute force gave up after {limit} states")
    raise ValueError(f"no plan for {problem}")


def replay_steps(problem: Problem, plan: list[Step], duration: float = 1.0):
    """Carry a plan out in the world, a step at a time; the world after it."""
    world = problem.world(duration)
    for step in plan:
        world.set_actions(set(step), world.time)
        world.advance(world.time + duration)
    world.set_actions(set(), world.time)
    return world
