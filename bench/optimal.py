"""Exact optimal plans for the blocks world, to measure the tower programs' plan quality.

The metric is **moves = the number of completed putdowns**. A plan is a
sequence of ``pickup(Arm, Block)`` / ``putdown(Arm, Place)`` actions as in
BLOCKS.md; every pickup is followed (sooner or later, as arms must end
empty) by a putdown, so in the one-arm world a move is the usual
"pickup then putdown" and a plan's cost is its number of putdowns. The world
counts the same thing (``BlocksWorld.moves``), so a program's run and the
optimum are directly comparable. A putdown back where the block came from
still counts: it is a wasted move.

In the two-arm world a block from ``left_table`` to ``right_table`` needs two
moves (via ``shared_table``), and an arm may keep a block in its hand while the
other arm works, which can save a move that one arm would need.

The search is A* over (block places, arm contents), pickups costing 0 and
putdowns 1, with an admissible and consistent heuristic: the sum over blocks
of a lower bound on each block's own putdowns (see ``heuristic``). It prunes
with three facts of the blocks world, each checked against unpruned search
in ``tests/test_optimal.py``:

- a block in its final position (on its goal support, everything below final)
  never needs to move, nor does a block that nothing forces to move;
- a putdown onto a block other than the held block's final position is never
  better than a putdown onto that block's table (a covered block only loses
  options);
- if a block can go to its final position (or a held block can be put there),
  doing so at once is optimal (Gupta and Nau, 1992: the hard part of blocks
  world planning is choosing which block to move to the table).
"""

from __future__ import annotations

import heapq
import random
import string
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

from robot.blocks import KINDS, BlocksWorld, GoalTower, WorldKind, towers_stand
from robot.scenario import Scenario, tasks_for

__all__ = [
    "Problem",
    "bfs_optimal_moves",
    "heuristic",
    "optimal_moves",
    "optimal_plan",
    "random_problem",
    "random_problems",
    "replay",
]

_HELD = -10  # place code of a block held by arm i: _HELD - i; table t: -1 - t


@dataclass(frozen=True)
class Problem:
    """A planning problem: a world kind, where blocks start, and goal towers (top first)."""

    kind: str
    on: tuple[tuple[str, str], ...]
    goals: tuple[GoalTower, ...]
    holding: tuple[tuple[str, str], ...] = ()

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> Problem:
        """The planning problem of a scenario's initial state (its person ignored)."""
        return cls(
            scenario.kind.name,
            tuple(sorted(scenario.on.items())),
            scenario.goals,
            tuple(sorted(scenario.holding.items())),
        )

    @property
    def world_kind(self) -> WorldKind:
        return KINDS[self.kind]

    def blocks(self) -> tuple[str, ...]:
        return tuple(sorted([b for b, _ in self.on] + [b for _, b in self.holding]))

    def world(self, duration: float = 1.0) -> BlocksWorld:
        """A fresh world in the problem's initial state."""
        return BlocksWorld(self.world_kind, dict(self.on), dict(self.holding), duration=duration)

    def tasks(self) -> list[object]:
        """The tower program's tasks for the goals (``build/2`` or ``make_tower/1``)."""
        return tasks_for(self.world_kind, self.goals)

    def __str__(self) -> str:
        stacks = self.world().stacks()
        start = "; ".join(
            f"{t}: " + (" ".join("[" + ",".join(s) + "]" for s in ss) or "-")
            for t, ss in stacks.items()
        )
        held = "".join(f"; {arm} holds {b}" for arm, b in self.holding)
        return f"{start}{held} => " + ", ".join(str(g) for g in self.goals)


class _Space:
    """The problem encoded for search: a state is a tuple of place codes, one per block."""

    def __init__(self, problem: Problem) -> None:
        kind = problem.world_kind
        self.one_arm = kind.name == "one_arm"
        self.names = problem.blocks()
        self.n = len(self.names)
        index = {b: i for i, b in enumerate(self.names)}
        self.tables = kind.tables
        self.arms = kind.arms
        tcode = {t: -1 - i for i, t in enumerate(self.tables)}
        self.place_name = {code: t for t, code in tcode.items()} | dict(enumerate(self.names))
        self.reach = [frozenset(tcode[t] for t in kind.reachable(a)) for a in self.arms]

        def code(place: str) -> int:
            return tcode[place] if place in tcode else index[place]

        start = [0] * self.n
        for block, place in problem.on:
            start[index[block]] = code(place)
        for arm, block in problem.holding:
            start[index[block]] = _HELD - self.arms.index(arm)
        self.start = tuple(start)

        self.goal_sup: list[int | None] = [None] * self.n
        self.goal_above: list[int | None] = [None] * self.n  # -1: must stay clear
        self.goal_table: list[int | None] = [None] * self.n
        self.goal_below = [0] * self.n  # bitmask of the blocks under it in its goal tower
        for g in problem.goals:
            ids = [index[b] for b in g.blocks]
            for k, x in enumerate(ids):
                self.goal_sup[x] = ids[k + 1] if k + 1 < len(ids) else tcode[g.table]
                self.goal_above[x] = ids[k - 1] if k > 0 else -1
                self.goal_table[x] = tcode[g.table]
                self.goal_below[x] = sum(1 << y for y in ids[k + 1 :])
        # Fewest putdowns to bring a block from a table (or an arm) to a table.
        self.table_dist = {
            (t, u): 1 if any(t in r and u in r for r in self.reach) else 2
            for t in tcode.values()
            for u in tcode.values()
        }
        self.held_dist = {
            (a, u): 1 if u in self.reach[a] else 2
            for a in range(len(self.arms))
            for u in tcode.values()
        }

    def analyse(self, st: tuple[int, ...]) -> tuple[int, list[int], list[bool], list[int]]:
        """(h, above, must_move, table) for a state: ``above[y]`` is the block on y (-1),
        ``table[x]`` the table code under x (0 for held blocks)."""
        n = self.n
        above = [-1] * n
        table = [0] * n
        must = [False] * n
        bottoms = []
        h = 0
        for x in range(n):
            p = st[x]
            if p >= 0:
                above[p] = x
            elif p > _HELD:
                bottoms.append(x)
            else:
                must[x] = True
                gt = self.goal_table[x]
                h += 1 if gt is None else self.held_dist[(_HELD - p, gt)]
        goal_sup, goal_above, goal_below = self.goal_sup, self.goal_above, self.goal_below
        for bottom in bottoms:
            t = st[bottom]
            forced = False  # something below must move, so everything above must too
            below_ok = True  # the block below is well placed (true for the table)
            prev = -1
            moving_below = 0  # bitmask of blocks below that must move
            x = bottom
            while x >= 0:
                table[x] = t
                placed = goal_sup[x] is not None and goal_sup[x] == st[x] and below_ok
                if not forced:
                    if goal_sup[x] is not None and not placed:
                        forced = True
                    elif prev >= 0 and below_ok and goal_above[prev] != x:
                        forced = True
                if forced:
                    must[x] = True
                    gt = self.goal_table[x]
                    lb = 1 if gt is None else self.table_dist[(t, gt)]
                    if self.one_arm and goal_below[x] & moving_below:
                        lb = 2  # it must leave before a goal-support below it moves
                    h += lb
                    moving_below |= 1 << x
                below_ok = placed
                prev = x
                x = above[x]
        return h, above, must, table

    def final_spot(
        self,
        x: int,
        arm: int,
        st: tuple[int, ...],
        above: list[int],
        must: list[bool],
        table: list[int],
    ) -> int | None:
        """Where ``arm`` can put ``x`` in its final position now, if anywhere."""
        s = self.goal_sup[x]
        if s is None:
            return None
        if s < 0:
            return s if s in self.reach[arm] else None
        if s == x or must[s] or st[s] <= _HELD or above[s] != -1 or table[s] not in self.reach[arm]:
            return None
        if self.goal_sup[s] is None:
            return None
        # s is not forced to move and is a goal block, hence well placed
        return s

    def successors(self, st: tuple[int, ...]) -> Iterator[tuple[tuple, int, tuple[int, ...]]]:
        """Pruned successors (action, cost, state); see the module doc for why it is exact."""
        _, above, must, table = self.analyse(st)
        n = self.n
        holds = [-1] * len(self.arms)
        for x in range(n):
            if st[x] <= _HELD:
                holds[_HELD - st[x]] = x
        # A held block that can go to its final place goes there, alone.
        for a, x in enumerate(holds):
            if x >= 0:
                spot = self.final_spot(x, a, st, above, must, table)
                if spot is not None:
                    yield self._putdown(st, a, x, spot)
                    return
        clear_moving = [x for x in range(n) if must[x] and st[x] > _HELD and above[x] == -1]
        for a, held in enumerate(holds):
            if held >= 0:
                continue
            for x in clear_moving:
                spot = self.final_spot(x, a, st, above, must, table)
                if table[x] in self.reach[a] and spot is not None:
                    yield (("pickup", self.arms[a], self.names[x]), 0, self._set(st, x, _HELD - a))
                    return
        for a, x in enumerate(holds):
            if x >= 0:
                for t in sorted(self.reach[a], reverse=True):
                    yield self._putdown(st, a, x, t)
            else:
                for y in clear_moving:
                    if table[y] not in self.reach[a]:
                        continue
                    if st[y] < 0 and not self._brings_closer(a, st[y], self.goal_table[y]):
                        continue  # on a table, and this arm cannot bring it nearer its goal
                    yield (("pickup", self.arms[a], self.names[y]), 0, self._set(st, y, _HELD - a))

    def _brings_closer(self, arm: int, t: int, goal_table: int | None) -> bool:
        """Whether ``arm`` can move a block from table ``t`` to a table fewer putdowns
        from ``goal_table`` (moving a block between tables is useless otherwise)."""
        if self.one_arm or goal_table is None or t == goal_table:
            return False

        def dist(u: int) -> int:
            return 0 if u == goal_table else self.table_dist[(u, goal_table)]

        return min(dist(u) for u in self.reach[arm]) < dist(t)

    def all_successors(self, st: tuple[int, ...]) -> Iterator[tuple[tuple, int, tuple[int, ...]]]:
        """Every legal action, unpruned: the brute-force reference."""
        _, above, must, table = self.analyse(st)
        holds = [-1] * len(self.arms)
        for x in range(self.n):
            if st[x] <= _HELD:
                holds[_HELD - st[x]] = x
        for a, x in enumerate(holds):
            if x >= 0:
                places = sorted(self.reach[a])
                places += [
                    y
                    for y in range(self.n)
                    if y != x and st[y] > _HELD and above[y] == -1 and table[y] in self.reach[a]
                ]
                for p in places:
                    yield self._putdown(st, a, x, p)
            else:
                for y in range(self.n):
                    if st[y] > _HELD and above[y] == -1 and table[y] in self.reach[a]:
                        yield (
                            ("pickup", self.arms[a], self.names[y]),
                            0,
                            self._set(st, y, _HELD - a),
                        )

    def _putdown(self, st: tuple[int, ...], a: int, x: int, place: int):
        return (("putdown", self.arms[a], self.place_name[place]), 1, self._set(st, x, place))

    @staticmethod
    def _set(st: tuple[int, ...], x: int, code: int) -> tuple[int, ...]:
        return st[:x] + (code,) + st[x + 1 :]

    def is_goal(self, st: tuple[int, ...], goals: tuple[GoalTower, ...]) -> bool:
        """The goal test from the world's own definition (for the brute-force search)."""
        if any(p <= _HELD for p in st):
            return False
        return towers_stand({self.names[x]: self.place_name[p] for x, p in enumerate(st)}, goals)


def heuristic(problem: Problem) -> int:
    """The A* heuristic at the problem's start, a lower bound on the moves needed.

    It sums, over blocks, a lower bound on each block's own putdowns: 0 for a
    block nothing forces to move; else 1, or 2 if its goal table is out of one
    arm's reach from where it is (left to right table), or - one arm only -
    2 if a block under it in its goal tower is below it now and must move
    (it has to leave and come back). A block must move if it is held, is a
    goal block not in its final position, stands above a block that must
    move, or stands on a well-placed block that needs another block (or
    nothing) on it.
    """
    space = _Space(problem)
    return space.analyse(space.start)[0]


def optimal_plan(problem: Problem) -> list[tuple]:
    """An optimal plan: pickup/putdown action terms whose putdowns are fewest."""
    space = _Space(problem)
    start = space.start
    h0 = space.analyse(start)[0]
    g = {start: 0}
    parent: dict[tuple[int, ...], tuple[tuple[int, ...], tuple] | None] = {start: None}
    heap = [(h0, 0, 0, start)]
    tick = 0
    while heap:
        _, neg_g, _, st = heapq.heappop(heap)
        if -neg_g != g[st]:
            continue  # a stale entry
        if space.analyse(st)[0] == 0:
            plan = []
            while parent[st] is not None:
                st, action = parent[st]  # type: ignore[misc]
                plan.append(action)
            return plan[::-1]
        for action, cost, nxt in space.successors(st):
            ng = -neg_g + cost
            if ng < g.get(nxt, 1 << 30):
                g[nxt] = ng
                parent[nxt] = (st, action)
                tick += 1
                heapq.heappush(heap, (ng + space.analyse(nxt)[0], -ng, tick, nxt))
    raise ValueError(f"no plan for {problem}")


def optimal_moves(problem: Problem) -> int:
    """The fewest putdowns that reach the goal."""
    return sum(1 for action in optimal_plan(problem) if action[0] == "putdown")


def bfs_optimal_moves(problem: Problem, limit: int = 2_000_000) -> int:
    """Brute force: 0-1 breadth-first search over every legal action, for testing."""
    space = _Space(problem)
    dist = {space.start: 0}
    queue = deque([space.start])
    while queue:
        st = queue.popleft()
        d = dist[st]
        if space.is_goal(st, problem.goals):
            return d
        for _action, cost, nxt in space.all_successors(st):
            nd = d + cost
            if nd < dist.get(nxt, 1 << 30):
                dist[nxt] = nd
                if cost == 0:
                    queue.appendleft(nxt)
                else:
                    queue.append(nxt)
        if len(dist) > limit:
            raise ValueError(f"brute force gave up after {limit} states")
    raise ValueError(f"no plan for {problem}")


def replay(problem: Problem, plan: list[tuple], duration: float = 1.0) -> BlocksWorld:
    """Carry the plan out in the world, one action at a time; the world after it."""
    world = problem.world(duration)
    for action in plan:
        world.set_actions({action}, world.time)
        world.advance(world.time + duration)
    world.set_actions(set(), world.time)
    return world


# ---------------------------------------------------------------- random problems


def random_problem(
    n_blocks: int,
    towers: int = 1,
    kind: str = "one_arm",
    rng: random.Random | int = 0,
    spare: int = 0,
) -> Problem:
    """A random problem with blocks ``a``, ``b``, ...: a random start (a random order
    cut into stacks at random, each stack on a random table) and ``towers`` goal
    towers (random tables in the two-arm world) using all but ``spare`` blocks.
    Never an already solved problem."""
    if not 1 <= towers <= n_blocks - spare:
        raise ValueError(f"cannot make {towers} towers of {n_blocks - spare} blocks")
    rng = rng if isinstance(rng, random.Random) else random.Random(rng)
    world_kind = KINDS[kind]
    names = list(string.ascii_lowercase[:n_blocks])
    while True:
        order = rng.sample(names, n_blocks)
        on: dict[str, str] = {}
        table = rng.choice(world_kind.tables)
        for k, block in enumerate(order):
            if k + 1 == n_blocks or rng.random() < 0.5:
                on[block] = table
                table = rng.choice(world_kind.tables)
            else:
                on[block] = order[k + 1]
        used = rng.sample(names, n_blocks - spare)
        cuts = sorted(rng.sample(range(1, len(used)), towers - 1))
        parts = [used[i:j] for i, j in zip([0, *cuts], [*cuts, len(used)], strict=True)]
        goals = tuple(GoalTower(tuple(p), rng.choice(world_kind.tables)) for p in parts)
        if not towers_stand(on, goals):
            return Problem(kind, tuple(sorted(on.items())), goals)


def random_problems(
    count: int, n_blocks: int, towers: int = 1, kind: str = "one_arm", seed: int = 0
) -> list[Problem]:
    """``count`` random problems from one seed (reproducible)."""
    rng = random.Random(seed)
    return [random_problem(n_blocks, towers, kind, rng) for _ in range(count)]


def _main() -> None:
    import argparse
    import time

    parser = argparse.ArgumentParser(description="time the optimal planner on random problems")
    parser.add_argument("--kind", choices=sorted(KINDS), default="one_arm")
    parser.add_argument("--blocks", type=int, default=8)
    parser.add_argument("--towers", type=int, default=1)
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    problems = random_problems(args.count, args.blocks, args.towers, args.kind, args.seed)
    began = time.perf_counter()
    costs = [optimal_moves(p) for p in problems]
    took = time.perf_counter() - began
    print(
        f"{args.count} {args.kind} problems, {args.blocks} blocks, {args.towers} tower(s): "
        f"{took:.2f} s ({took / args.count * 1000:.1f} ms each), "
        f"mean optimum {sum(costs) / len(costs):.2f} moves, max {max(costs)}"
    )


if __name__ == "__main__":
    _main()
