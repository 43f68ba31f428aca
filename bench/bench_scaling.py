"""How the two-arm tower program scales (issue 9).

    python -m bench.bench_scaling

The program is ``programs/towers.tr`` with its block type widened to N
blocks. Every task's goal tower already stands (so the tasks are at rest) and
one block is in no tower. Each measurement is one sensing update and the
cycle it causes:

- *relevant*: a block is put on top of one finished tower, or taken off it
  again (that tower's task must react; the others need not);
- *irrelevant*: the block in no tower moves between two tables.

Figures are microseconds per update, the median of several rounds, with
incremental evaluation and, for comparison in the same run, with every task
evaluated every cycle (``incremental=False``). *Touched* is the number of
task evaluations per relevant update (the tasks whose reads it changed, and
those it lets into the resource queue or out of it), and *per task* the cost
of a relevant update divided by it: the target is that this stays flat as the
tasks grow.
"""

from __future__ import annotations

import re
import statistics
import time
from pathlib import Path

from trlang.program import compile_source
from trlang.runtime.agent import Agent
from trlang.terms import make_list

TOWERS = Path(__file__).resolve().parent.parent / "programs" / "towers.tr"
SIDES = ["left_table", "right_table"]


def program_for(n_blocks: int):
    source = TOWERS.read_text(encoding="utf-8")
    names = ", ".join(f"b{i}" for i in range(n_blocks))
    source = re.sub(r"type block\s*=\s*\{[^}]*\}", f"type block = {{{names}}}", source, count=1)
    source = re.sub(r"^task .*$", "", source, flags=re.M)
    return compile_source(source, "towers_scaled.tr")


def layout(n_blocks: int, n_tasks: int):
    """Goal towers (standing already) for the tasks, and the one spare block."""
    goal_blocks = [f"b{i}" for i in range(n_blocks - 1)]
    n_towers = min(n_tasks, len(goal_blocks))
    size = max(1, len(goal_blocks) // n_towers)
    towers = [goal_blocks[i * size : (i + 1) * size] for i in range(n_towers)]
    facts = []
    for k, tower in enumerate(towers):
        table = SIDES[k % 2]
        for upper, lower in zip(tower, [*tower[1:], table], strict=True):
            facts.append(("on", upper, lower))
    tasks = [
        (f"t{i}", ("build", make_list(towers[i % n_towers]), SIDES[(i % n_towers) % 2]))
        for i in range(n_tasks)
    ]
    spare = f"b{n_blocks - 1}"
    facts.append(("on", spare, "shared_table"))
    return facts, tasks, towers, spare


def measure(n_blocks: int, n_tasks: int, incremental: bool, rounds: int = 5, n: int = 200):
    program = program_for(n_blocks)
    facts, tasks, towers, spare = layout(n_blocks, n_tasks)
    agent = Agent(program, tasks=tasks, incremental=incremental)
    clock = [0.0]

    def sense(**kw):
        clock[0] += 1.0
        agent.sense_facts(clock[0], **kw)

    sense(percepts=facts)
    top = towers[0][0]
    intruder = ("on", spare, top)
    home = ("on", spare, "shared_table")
    away = ("on", spare, "left_table")
    results = {}
    for kind, there, back in (
        ("relevant", (home, intruder), (intruder, home)),
        ("irrelevant", (home, away), (away, home)),
    ):
        samples = []
        evaluations = agent.evaluations
        for _ in range(rounds):
            start = time.perf_counter()
            for _ in range(n // 2):
                sense(remove=[there[0]], add=[there[1]])
                sense(remove=[back[0]], add=[back[1]])
            samples.append((time.perf_counter() - start) / n)
        results[kind] = statistics.median(samples) * 1e6
        results[f"{kind} touched"] = (agent.evaluations - evaluations) / (rounds * n)
    return results


#: updates a round of the full re-evaluation column measures, by blocks
FULL_UPDATES = {6: 40, 30: 10, 100: 4}


def main() -> None:
    print("two-arm tower program: microseconds per sensing update and its cycle")
    print(
        f"{'blocks':>6} {'tasks':>5} {'relevant':>9} {'touched':>7} {'per task':>8} "
        f"{'irrelevant':>10}   {'full re-evaluation':>18}"
    )
    for n_blocks in (6, 30, 100):
        for n_tasks in (2, 10, 30):
            inc = measure(n_blocks, n_tasks, True)
            # (every task evaluated every cycle, relations proved by their
            # clauses, untabled: seconds an update at 100 blocks, so fewer)
            full = measure(n_blocks, n_tasks, False, rounds=3, n=FULL_UPDATES[n_blocks])
            touched = inc["relevant touched"]
            print(
                f"{n_blocks:>6} {n_tasks:>5} {inc['relevant']:>9.1f} {touched:>7.1f} "
                f"{inc['relevant'] / touched:>8.1f} {inc['irrelevant']:>10.1f}"
                f"   {full['relevant']:>8.1f} {full['irrelevant']:>9.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
