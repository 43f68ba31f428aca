"""The tower builder's decision written by hand in plain Python (issue 9):
what a compiler of the TR program into Python could reach at best.

    python -m bench.bench_floor

Nilsson's one-arm tower builder of ``bench/bench_pytrees.py``, its rules
written out as Python functions over the same ``BeliefStore`` the TR agent
uses, evaluated in full at every decision (no incremental evaluation, no
relation cache, no trace, no stack of frames), and timed side by side with
the py_trees tree and the TR agent on the same recorded state changes. Every
decision is checked to be the TR agent's. The figure is a floor for a TR
runtime in Python over this store, not a runtime: it knows the program.
"""

from __future__ import annotations

import argparse
import gc

from bench.bench_pytrees import clock, compile_behaviour, lockstep, replay_bt, replay_tr
from bench.pytrees_agent import TABLE, tower_blocks
from trlang.runtime.store import BeliefStore


def tower_decider(store: BeliefStore, goal: list[str]):
    """``make_tower(goal)`` as plain functions over ``store``'s tables; the
    list ``Bs`` is the goal from index ``i`` on."""
    on = store.table(("on", 2))
    facts, below = on.facts, on.by_second
    holding = store.table(("holding", 1)).facts
    last = len(goal) - 1

    def clear(p) -> bool:
        return p == TABLE or not below.get(p)

    def ordered(i: int) -> bool:
        while i < last:
            if ("on", goal[i], goal[i + 1]) not in facts:
                return False
            i += 1
        return ("on", goal[last], TABLE) in facts

    def make_clear(p) -> tuple:
        if clear(p):
            return ()
        return move(next(iter(below[p].values()))[1], TABLE)

    def move(b, p) -> tuple:
        if ("on", b, p) in facts:
            return ()
        if ("holding", b) in holding and clear(p):
            return (("putdown", p),)
        if holding:
            return (("putdown", TABLE),)
        if clear(b) and clear(p):
            return (("pickup", b),)
        return make_clear(p) if clear(b) else make_clear(b)

    def make_tower(i: int) -> tuple:
        if ordered(i) and clear(goal[i]):
            return ()
        if ordered(i):
            return make_clear(goal[i])
        if i == last:
            return move(goal[i], TABLE)
        if ordered(i + 1) and clear(goal[i + 1]):
            return move(goal[i], goal[i + 1])
        return make_tower(i + 1)

    return lambda: make_tower(0)


def replay_floor(program, n: int, initial, updates):
    store = BeliefStore(program.static_facts, floats=not program.float_free)
    store.set_percepts(initial)
    decide = tower_decider(store, tower_blocks(n))
    actions: tuple = ()
    decided, diffs = [], []
    gc.collect()
    gc.disable()
    try:
        start = clock()
        for add, remove in updates:
            store.edit_percepts(add, remove)
            store.take_changes()
            new = decide()
            if new != actions:  # the action diff, as the agents make it
                diffs.append(
                    ([a for a in new if a not in actions], [a for a in actions if a not in new])
                )
                actions = new
            decided.append(actions)
        elapsed = clock() - start
    finally:
        gc.enable()
    return elapsed, decided


def measure(n: int, steps: int, repeat: int) -> dict[str, float]:
    """Microseconds per decision: py_trees, TR and by hand, the best of ``repeat``."""
    program = compile_behaviour("tower", n)
    initial, updates, decided = lockstep("tower", n, steps, 1, program)
    runs = {
        "bt": lambda: replay_bt("tower", n, initial, updates),
        "tr": lambda: replay_tr(program, initial, updates),
        "floor": lambda: replay_floor(program, n, initial, updates),
    }
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(repeat):
        for key, run in runs.items():
            elapsed, again = run()
            assert again == decided, f"{key} decided differently"
            best[key] = min(best[key], elapsed)
    return {k: v / len(updates) * 1e6 for k, v in best.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_floor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="replays per side; the best counts")
    args = ap.parse_args(argv)
    print(f"{'blocks':>6} {'py_trees us':>11} {'TR us':>7} {'by hand us':>10} {'ratio':>6}")
    for n, steps in ((5, 3000), (10, 2000), (20, 1000)):
        r = measure(n, steps, args.repeat)
        print(
            f"{n:>6} {r['bt']:>11.1f} {r['tr']:>7.1f} {r['floor']:>10.1f} "
            f"{r['bt'] / r['floor']:>5.1f}x"
        )
    print("(us per decision, CPU time; ratio = py_trees / by hand)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
