"""The benchmark's behaviours written as py_trees behaviour trees (issue 9).

The same two behaviours as the TR programs of ``bench/bench_pytrees.py``:

- the seeker over N directions: a priority ``Selector`` (memory=False) of
  ``Sequence`` (condition, action) pairs, one per TR rule;
- Nilsson's one-arm tower builder: a tree built from the goal that mirrors the
  procedures ``make_tower`` / ``move`` / ``make_clear`` rule by rule. Each
  procedure is a ``Selector`` (memory=False) of its rules, each rule a
  ``Sequence`` of its guard and its action. A procedure whose arguments are
  static (the goal's blocks) is a plain subtree; one whose argument is dynamic
  ("the block on P") gets a frame whose slot a ``Bind`` leaf fills at tick
  time from the state, as the guard ``on(X, P)`` binds ``X``. The recursion
  ``make_clear -> move -> make_clear`` follows the blocks stacked above a
  place, so it is unrolled to the number of blocks (a tick never goes deeper;
  a guard leaf raises if it ever would); ``make_clear(table)`` is folded to
  its first rule's guard, ``clear(table)``, which always holds.

Leaves read a plain Python state (a set of facts for the seeker; ``on`` /
``above`` dicts and ``holding`` for the blocks), updated from the same add /
remove facts that the TR agent senses. A tick is ``root.tick_once()`` (no
``BehaviourTree`` wrapper, no blackboard, no visitors: the cheapest way to
tick a py_trees tree). The action leaf that returns RUNNING writes its action;
the driver diffs the actions with the last tick's into start / stop, as the TR
runtime does.

As a stand-alone agent it speaks the agent protocol (LANGUAGE.md section 6):

    python -m bench.pytrees_agent seeker 20 --percepts FILE|-
    python -m bench.pytrees_agent tower 10 --percepts FILE|-

reads JSON lines and writes one JSON line per tick whose actions changed, in
the format of ``trc run`` (its ``cycle`` is the tick number).
"""

from __future__ import annotations

import argparse
import json
import sys

import py_trees
from py_trees.common import Status

from trlang.terms import format_term, parse_term

SUCCESS, FAILURE, RUNNING = Status.SUCCESS, Status.FAILURE, Status.RUNNING
TABLE = "table"


# ---------------------------------------------------------------- leaves


class Cond(py_trees.behaviour.Behaviour):
    """A guard: SUCCESS if ``test()`` holds, else FAILURE."""

    def __init__(self, name: str, test) -> None:
        super().__init__(name)
        self.test = test

    def update(self) -> Status:
        return SUCCESS if self.test() else FAILURE


class Bind(py_trees.behaviour.Behaviour):
    """A guard that binds a variable: ``value()`` is stored in ``frame[0]``;
    FAILURE if it is ``None`` (no solution)."""

    def __init__(self, name: str, frame: list, value) -> None:
        super().__init__(name)
        self.frame = frame
        self.value = value

    def update(self) -> Status:
        v = self.value()
        if v is None:
            return FAILURE
        self.frame[0] = v
        return SUCCESS


class Act(py_trees.behaviour.Behaviour):
    """A durative primitive action: RUNNING while its rule is the one chosen;
    the action term (built at tick time) goes to ``out``."""

    def __init__(self, name: str, out: Out, make) -> None:
        super().__init__(name)
        self.out = out
        self.make = make

    def update(self) -> Status:
        self.out.actions = (self.make(),)
        return RUNNING


class Unreachable(py_trees.behaviour.Behaviour):
    """The end of an unrolled recursion: a tick never gets here."""

    def update(self) -> Status:
        raise AssertionError(f"the unrolled tree is too shallow ({self.name})")


class Out:
    __slots__ = ("actions",)

    def __init__(self) -> None:
        self.actions: tuple = ()


def _rule(name: str, *children) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence(name, memory=False, children=list(children))


def _proc(name: str, *rules) -> py_trees.composites.Selector:
    return py_trees.composites.Selector(name, memory=False, children=list(rules))


# ---------------------------------------------------------------- the seeker


class FactState:
    """The seeker's percepts: a set of facts."""

    def __init__(self) -> None:
        self.facts: set = set()

    def reset(self, facts) -> None:
        self.facts = set(facts)

    def edit(self, add, remove) -> None:
        facts = self.facts
        for f in remove:
            facts.discard(f)
        for f in add:
            facts.add(f)


def seeker_tree(n: int, state: FactState, out: Out) -> py_trees.behaviour.Behaviour:
    """``holding -> ()``, ``touching -> grab``, ``see(d1) -> move(4)``,
    ``see(dk) -> turn(dk)`` (k = 2..n), ``true -> turn(d2)``."""

    def has(fact):
        return lambda: fact in state.facts

    def const(action):
        return lambda: action

    rules = [
        Cond("holding", has("holding")),
        _rule("touching", Cond("touching?", has("touching")), Act("grab", out, const("grab"))),
        _rule(
            "see(d1)",
            Cond("see(d1)?", has(("see", "d1"))),
            Act("move(4)", out, const(("move", 4))),
        ),
    ]
    for k in range(2, n + 1):
        d = f"d{k}"
        rules.append(
            _rule(
                f"see({d})",
                Cond(f"see({d})?", has(("see", d))),
                Act(f"turn({d})", out, const(("turn", d))),
            )
        )
    rules.append(Act("turn(d2)", out, const(("turn", "d2"))))
    return _proc("seek", *rules)


# ---------------------------------------------------------------- the tower builder


class BlocksState:
    """One arm, one table: ``on`` (block -> place), ``above`` (place -> the
    block on it; the table is never a key), ``holding`` (a block or None)."""

    def __init__(self) -> None:
        self.on: dict = {}
        self.above: dict = {}
        self.holding = None

    def reset(self, facts) -> None:
        self.on.clear()  # in place: the tree's leaves hold these dicts
        self.above.clear()
        self.holding = None
        self.edit(facts, ())

    def edit(self, add, remove) -> None:
        on, above = self.on, self.above
        for f in remove:
            if f[0] == "on":
                if on.get(f[1]) == f[2]:
                    del on[f[1]]
                    if f[2] != TABLE:
                        del above[f[2]]
            elif self.holding == f[1]:
                self.holding = None
        for f in add:
            if f[0] == "on":
                on[f[1]] = f[2]
                if f[2] != TABLE:
                    above[f[2]] = f[1]
            else:
                self.holding = f[1]


def tower_tree(blocks: list[str], state: BlocksState, out: Out) -> py_trees.behaviour.Behaviour:
    """``make_tower(blocks)`` (``blocks[0]`` on top), mirroring the TR program."""
    on, above = state.on, state.above  # the dicts are edited in place, never replaced
    # make_clear and move alternate down the blocks stacked above a place, at
    # most len(blocks) - 1 of them, from a depth of at most 2
    depth_limit = 2 * len(blocks) + 2

    def clear(p) -> bool:
        return p == TABLE or p not in above

    def ordered(bs) -> bool:
        for upper, lower in zip(bs, bs[1:], strict=False):
            if on.get(upper) != lower:
                return False
        return on.get(bs[-1]) == TABLE

    def tower(bs) -> bool:
        return ordered(bs) and bs[0] not in above

    # A procedure's argument is a function of no arguments: a constant, or a
    # read of the caller's frame slot.
    def make_clear(p, p_is_table: bool, depth: int):
        if p_is_table:  # clear(table) always holds: the first rule
            return Cond("clear(table)", lambda: True)
        if depth > depth_limit:
            return Unreachable("make_clear: deeper than the blocks")
        x = [None]
        return _proc(
            "make_clear",
            Cond("clear(P)", lambda: p() not in above),
            _rule(
                "on(X, P)",
                Bind("on(X, P)?", x, lambda: above.get(p())),
                move(lambda: x[0], lambda: TABLE, True, depth + 1),
            ),
        )

    def move(b, p, p_is_table: bool, depth: int):
        if depth > depth_limit:
            return Unreachable("move: deeper than the blocks")
        return _proc(
            "move",
            Cond("on(B, P)", lambda: on.get(b()) == p()),
            _rule(
                "holding(B) & clear(P)",
                Cond("holding(B) & clear(P)?", lambda: state.holding == b() and clear(p())),
                Act("putdown(P)", out, lambda: ("putdown", p())),
            ),
            _rule(
                "holding(X)",
                Cond("holding(X)?", lambda: state.holding is not None),
                Act("putdown(table)", out, lambda: ("putdown", TABLE)),
            ),
            _rule(
                "clear(B) & clear(P)",
                Cond("clear(B) & clear(P)?", lambda: b() not in above and clear(p())),
                Act("pickup(B)", out, lambda: ("pickup", b())),
            ),
            _rule(
                "clear(B)",
                Cond("clear(B)?", lambda: b() not in above),
                make_clear(p, p_is_table, depth + 1),
            ),
            make_clear(b, False, depth + 1),
        )

    def const(v):
        return lambda: v

    def make_tower(bs):
        top = bs[0]
        rules = [
            Cond("tower(Bs)", lambda: tower(bs)),
            _rule(
                "ordered(Bs)",
                Cond("ordered(Bs)?", lambda: ordered(bs)),
                make_clear(const(top), False, 0),
            ),
        ]
        if len(bs) == 1:  # Bs = [B] holds: the later rules are never reached
            rules.append(move(const(top), const(TABLE), True, 0))
        else:
            rest = bs[1:]
            rules.append(
                _rule(
                    "tower([B2 | R])",
                    Cond("tower([B2 | R])?", lambda: tower(rest)),
                    move(const(top), const(rest[0]), False, 0),
                )
            )
            rules.append(make_tower(rest))
        return _proc(f"make_tower({len(bs)})", *rules)

    return make_tower(list(blocks))


# ---------------------------------------------------------------- the agent


class PyTreesAgent:
    """A tree, its state and the action diff: ``sense`` ticks once."""

    def __init__(self, kind: str, n: int) -> None:
        self.out = Out()
        if kind == "seeker":
            self.state = FactState()
            self.root = seeker_tree(n, self.state, self.out)
        elif kind == "tower":
            self.state = BlocksState()
            self.root = tower_tree(tower_blocks(n), self.state, self.out)
        else:
            raise ValueError(f"unknown behaviour {kind!r}")
        self.actions: tuple = ()
        self.ticks = 0

    def sense(self, percepts=None, add=(), remove=()):
        """Apply an update and tick: ``(start, stop)`` if the actions changed, else None."""
        if percepts is not None:
            self.state.reset(percepts)
        else:
            self.state.edit(add, remove)
        out = self.out
        out.actions = ()
        self.root.tick_once()
        self.ticks += 1
        new, old = out.actions, self.actions
        if new == old:
            return None
        self.actions = new
        return [a for a in new if a not in old], [a for a in old if a not in new]


def tower_blocks(n: int) -> list[str]:
    """The goal tower: b1 on b2 on ... on bn on the table."""
    return [f"b{i}" for i in range(1, n + 1)]


def run(agent: PyTreesAgent, lines, out) -> None:
    """The agent protocol's JSON lines in, action lines out (well-formed input only)."""
    cache: dict[str, object] = {}
    texts: dict[object, str] = {}

    def facts(items):
        result = []
        for text in items:
            fact = cache.get(text)
            if fact is None:
                fact = cache[text] = parse_term(text)
            result.append(fact)
        return result

    def text(action):
        s = texts.get(action)
        if s is None:
            s = texts[action] = format_term(action)
        return s

    write = out.write
    for raw in lines:
        line = raw.strip()
        if not line:
            continue
        update = json.loads(line)
        if "percepts" in update:
            change = agent.sense(percepts=facts(update["percepts"]))
        elif "add" in update or "remove" in update:
            change = agent.sense(
                add=facts(update.get("add", ())), remove=facts(update.get("remove", ()))
            )
        else:
            continue  # a clock line: no timers here, nothing to do
        if change is not None:
            start, stop = change
            record = {
                "time": float(update["time"]),
                "cycle": agent.ticks,
                "start": [text(a) for a in start],
                "stop": [text(a) for a in stop],
                "actions": [text(a) for a in agent.actions],
            }
            write(json.dumps(record) + "\n")
    out.flush()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="pytrees_agent", description=__doc__.split("\n\n")[0])
    ap.add_argument("kind", choices=["seeker", "tower"])
    ap.add_argument("n", type=int, help="directions (seeker) or blocks (tower)")
    ap.add_argument("--percepts", required=True, help="JSON lines file, or - for standard input")
    args = ap.parse_args(argv)
    agent = PyTreesAgent(args.kind, args.n)
    if args.percepts == "-":
        run(agent, sys.stdin, sys.stdout)
    else:
        with open(args.percepts, encoding="utf-8") as f:
            run(agent, f, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
