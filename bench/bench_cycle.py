"""Cycle cost of the TR runtime (issues 2 and 3).

    python -m bench.bench_cycle

1. One task whose guards query a belief store of 10, 100 and 1,000 facts,
   one percept that the guards read changing per cycle: cycles per second and
   microseconds per cycle, and the same with a query that must scan (no
   bound first argument), to show what the first-argument index saves. The
   change is always one the task reads, so incremental evaluation cannot skip
   the task: this is the cost of evaluating it.
2. 2, 10 and 50 tasks competing for 2 to 10 resources through task-atomic
   procedures: microseconds per cycle, and per task.
"""

from __future__ import annotations

import random
import time

from trlang.program import compile_source
from trlang.runtime.agent import Agent

STORE_PROGRAM = """
percept reading(int, int), target(int)
action go(int), idle
proc watch {
    target(K) & reading(K, V) & V > 50   ~> go(K)
    true                                 ~> idle
}
proc scan {
    reading(K, V) & V > 9999 ~> go(K)
    true                     ~> idle
}
"""


def bench_store(n_facts: int, proc: str, cycles: int = 3000) -> float:
    program = compile_source(STORE_PROGRAM, "bench.tr")
    agent = Agent(program, tasks=[("t", proc)])
    facts = [("reading", i, i % 100) for i in range(n_facts - 1)]
    agent.sense_facts(0.0, percepts=[*facts, ("target", 0)])
    rng = random.Random(1)
    changes = [rng.randrange(n_facts - 1) for _ in range(cycles)]
    prev = 0
    start = time.perf_counter()
    for step, k in enumerate(changes, start=1):
        if proc == "watch":  # it reads target/1
            agent.sense_facts(float(step), remove=[("target", prev)], add=[("target", k)])
        else:  # it reads every reading/2: one of them changes value and back
            old, new = ("reading", k, k % 100), ("reading", k, k % 100 + 1)
            agent.sense_facts(float(step), remove=[old], add=[new])
            agent.sense_facts(float(step) + 0.5, remove=[new], add=[old])
        prev = k
    elapsed = time.perf_counter() - start
    per_update = 1 if proc == "watch" else 2
    assert agent.cycle_no >= cycles * per_update
    return elapsed / (cycles * per_update)


TASKS_PROGRAM = """
type res = 1..10
resource res
percept need(atom, res, res), done(atom)
action use(atom)
atomic proc hold(T: atom, A: res, B: res) {
    done(T) ~> ()
    true    ~> use(T)
}
proc worker(T: atom) {
    need(T, A, B) ~> hold(T, A, B)
    true          ~> ()
}
"""


def bench_tasks(n_tasks: int, n_res: int, cycles: int = 400) -> float:
    program = compile_source(TASKS_PROGRAM, "bench.tr")
    names = [f"t{i}" for i in range(n_tasks)]
    agent = Agent(program, tasks=[(n, ("worker", n)) for n in names])
    rng = random.Random(7)

    def need(name: str) -> tuple:
        a, b = rng.sample(range(1, n_res + 1), 2)
        return ("need", name, a, b)

    needs = {n: need(n) for n in names}
    agent.sense_facts(0.0, percepts=list(needs.values()))
    start = time.perf_counter()
    for step in range(1, cycles + 1):
        name = rng.choice(names)  # one task's need changes: it releases and asks again
        old, needs[name] = needs[name], need(name)
        agent.sense_facts(float(step), remove=[old], add=[needs[name]])
    elapsed = time.perf_counter() - start
    return elapsed / (agent.cycle_no - 1)


def main() -> None:
    print("one task, one percept change per cycle")
    print(f"{'facts':>6} {'indexed us/cycle':>17} {'cycles/s':>9} {'scan us/cycle':>14}")
    for n in (10, 100, 1000):
        indexed = bench_store(n, "watch")
        scan = bench_store(n, "scan", cycles=300 if n == 1000 else 3000)
        print(f"{n:>6} {indexed * 1e6:>17.1f} {1 / indexed:>9.0f} {scan * 1e6:>14.1f}")
    print()
    print("tasks competing for resources (each cycle: one task's need changes)")
    print(f"{'tasks':>6} {'resources':>9} {'us/cycle':>9} {'us/task':>8}")
    for n_tasks in (2, 10, 50):
        for n_res in (2, 5, 10):
            per_cycle = bench_tasks(n_tasks, n_res)
            print(
                f"{n_tasks:>6} {n_res:>9} {per_cycle * 1e6:>9.1f} {per_cycle * 1e6 / n_tasks:>8.1f}"
            )


if __name__ == "__main__":
    main()
