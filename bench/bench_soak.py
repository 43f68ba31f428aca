"""A long run keeps flat memory (issue 25): 10^6 percept lines through the
agent protocol.

    python -m bench.bench_soak                      # 10^6 lines a program
    python -m bench.bench_soak --lines 100000       # shorter
    python -m bench.bench_soak --only seeker --engine reference

In process: ``run_protocol`` reads the lines from a generator (none is
kept) and writes to a null sink, the reports to a counter. Each case prints
the resident memory (``VmRSS`` of /proc/self/status, or ``ru_maxrss``
where there is none) before the first line, at every tenth of the run and
at the end, and the lines per second. Memory is flat when the middle and
the end are alike (the start is lower: the first lines fill the caches).

The cases:

- *seeker*: ``programs/seeker.tr``, one task; full snapshots that walk the
  seeker through its five states, over and over;
- *fair*: ``programs/fair.tr``, three tasks sharing arms and tables through
  the resource queue; jobs come, move and finish, edits (``add``/``remove``);
- *towers*: ``programs/towers.tr`` with four tasks (towers of three
  blocks) and a simulated world in the loop (the generator reads the
  agent's actions): the blocks are picked up and put down as the arms are
  asked to, and the world is reset when the towers stand (a tenth of
  ``--lines``: a line costs some thirty times a seeker's);
- *fresh facts*: the fair program again, every line naming a job never seen
  before (``job(j123, left, left_table)``), which no task takes: the facts'
  texts are new every line, as a sensor's readings are; whatever is kept for
  each new text shows here as growth.
"""

from __future__ import annotations

import argparse
import gc
import json
import resource
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from trlang.program import Program, compile_source, load_program
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol

ROOT = Path(__file__).resolve().parent.parent
PROGRAMS = ROOT / "programs"


def rss_mb() -> float:
    """Resident memory now, in MiB (``ru_maxrss``, the peak, without /proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


class NullSink:
    """An output that keeps nothing but a count of what was written."""

    def __init__(self) -> None:
        self.lines = 0

    def write(self, text: str) -> int:
        self.lines += text.count("\n")
        return len(text)

    def flush(self) -> None:
        pass


# ---------------------------------------------------------------- the lines

SEEKER_STATES = [
    [],
    ["see(right)"],
    ["see(centre)"],
    ["see(centre)", "touching"],
    ["touching", "holding"],
    ["see(left)"],
]


def seeker_lines(n: int, agent: Agent) -> Iterator[str]:
    for i in range(n):
        yield json.dumps({"time": i * 0.1, "percepts": SEEKER_STATES[i % len(SEEKER_STATES)]})


#: the fair program's jobs: (job, arm, table), cycled through
FAIR_JOBS = [
    ("a", "left", "shared_table"),
    ("b", "right", "shared_table"),
    ("c", "left", "left_table"),
    ("a", "right", "right_table"),
    ("b", "left", "left_table"),
    ("c", "right", "shared_table"),
]


def fair_lines(n: int, agent: Agent) -> Iterator[str]:
    """Each job is given, then moved to another arm and table, then finished
    and taken away: the queue fills and empties."""
    yield json.dumps({"time": 0.0, "percepts": []})
    held: dict[str, str] = {}
    for i in range(1, n):
        job, arm, table = FAIR_JOBS[i % len(FAIR_JOBS)]
        fact = f"job({job}, {arm}, {table})"
        update: dict = {"time": i * 0.1}
        phase = (i // len(FAIR_JOBS)) % 3
        if phase == 0:  # give (or move) the job
            old = held.pop(job, None)
            update["add"] = [fact]
            update["remove"] = [old] if old else [f"finished({job})"]
            held[job] = fact
        elif phase == 1:  # it is done
            update["add"] = [f"finished({job})"]
        else:  # take it away
            old = held.pop(job, None)
            update["remove"] = [old] if old else []
        yield json.dumps(update)


def fresh_lines(n: int, agent: Agent) -> Iterator[str]:
    """Every line a job never seen before (no task's), and the last one gone."""
    yield json.dumps({"time": 0.0, "percepts": []})
    for i in range(1, n):
        arm, table = ("left", "left_table") if i % 2 else ("right", "right_table")
        update = {"time": i * 0.1, "add": [f"job(j{i}, {arm}, {table})"]}
        if i > 1:
            other = ("left", "left_table") if (i - 1) % 2 else ("right", "right_table")
            update["remove"] = [f"job(j{i - 1}, {other[0]}, {other[1]})"]
        yield json.dumps(update)


TOWER_TASKS = [
    ("t1", "build([a, b, c], left_table)"),
    ("t2", "build([d, e, f], right_table)"),
    ("t3", "build([g, h, i], left_table)"),
    ("t4", "build([j, k, l], right_table)"),
]
TOWER_BLOCKS = "abcdefghijkl"
#: the layouts the world is reset to, in turn, when the towers stand
TOWER_STARTS = [
    {b: "shared_table" for b in TOWER_BLOCKS},
    {
        "a": "left_table",
        "b": "a",
        "c": "b",
        "d": "right_table",
        "e": "d",
        "f": "e",
        "g": "shared_table",
        "h": "g",
        "i": "h",
        "j": "shared_table",
        "k": "j",
        "l": "k",
    },
    {
        "c": "left_table",
        "b": "c",
        "a": "b",
        "f": "right_table",
        "e": "f",
        "d": "e",
        "l": "shared_table",
        "k": "l",
        "j": "k",
        "i": "shared_table",
        "h": "i",
        "g": "h",
    },
]


def towers_lines(n: int, agent: Agent) -> Iterator[str]:
    """A simulated world in the loop: each line, the arms do what the
    agent's actions ask (a pickup of a clear block, a putdown on a table or
    a clear block), and the line is the world's new snapshot. When nothing
    changes (the towers stand, or the arms wait), the world is reset to the
    next starting layout, and the tasks build again."""
    reset = 0
    on = dict(TOWER_STARTS[0])
    holding: dict[str, str] = {}
    for i in range(n):
        changed = False
        for action in agent.actions if i else ():
            if type(action) is not tuple:
                continue
            name, arm, what = action
            if name == "pickup" and arm not in holding and what in on:
                if what not in on.values():
                    del on[what]
                    holding[arm] = what
                    changed = True
            elif name == "putdown" and arm in holding:
                if what.endswith("_table") or (what in on and what not in on.values()):
                    on[holding.pop(arm)] = what
                    changed = True
        if i and not changed:
            reset += 1
            on, holding = dict(TOWER_STARTS[reset % len(TOWER_STARTS)]), {}
        facts = [f"on({b}, {p})" for b, p in on.items()]
        facts += [f"holding({a}, {b})" for a, b in holding.items()]
        yield json.dumps({"time": i * 0.1, "percepts": facts})


def towers_program() -> Program:
    return load_program(PROGRAMS / "towers.tr")


Lines = Callable[[int, Agent], Iterator[str]]
#: name: (the program, its tasks (None: its own), the lines, the share of --lines run)
CASES: dict[str, tuple[Callable[[], Program], list | None, Lines, int]] = {
    "seeker": (lambda: load_program(PROGRAMS / "seeker.tr"), None, seeker_lines, 1),
    "fair": (lambda: load_program(PROGRAMS / "fair.tr"), None, fair_lines, 1),
    "towers": (towers_program, TOWER_TASKS, towers_lines, 10),
    "fresh facts": (lambda: load_program(PROGRAMS / "fair.tr"), None, fresh_lines, 1),
}


def soak(name: str, lines: int, engine: str, marks: int = 10) -> None:
    make, tasks, generate, share = CASES[name]
    lines = max(1, lines // share)
    program = make()
    calls = None if tasks is None else [(n, program.parse_call(c)) for n, c in tasks]
    reports = [0]

    def count(_report: object) -> None:
        reports[0] += 1

    agent = Agent(program, tasks=calls, engine=engine, on_report=count)
    sink = NullSink()
    gc.collect()
    start_rss = rss_mb()
    every = max(1, lines // marks)
    samples: list[tuple[int, float, float]] = []
    began = time.perf_counter()

    def watched() -> Iterator[str]:
        for i, line in enumerate(generate(lines, agent), start=1):
            yield line
            if i % every == 0:
                samples.append((i, rss_mb(), time.perf_counter() - began))

    rejected = run_protocol(agent, watched(), sink, count, source=name)
    taken = time.perf_counter() - began
    middle = samples[len(samples) // 2 - 1] if len(samples) >= 2 else samples[-1]
    end = samples[-1]
    print(
        f"{name:<12} {engine:<9} {lines:>9}  {start_rss:>8.1f} {middle[1]:>8.1f} {end[1]:>8.1f}"
        f"  {end[1] - middle[1]:>+7.1f}  {lines / taken:>9.0f}  {sink.lines:>8} {reports[0]:>7}"
        f" {rejected:>4}",
        flush=True,
    )
    if "--marks" in sys.argv:
        for i, rss, at in samples:
            print(f"    line {i:>9}: {rss:8.1f} MiB at {at:7.1f} s")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lines", type=int, default=1_000_000, help="lines a case (10^6)")
    parser.add_argument(
        "--only", choices=sorted(CASES), action="append", help="one case (repeatable)"
    )
    parser.add_argument("--engine", choices=["fast", "reference"], default="fast")
    parser.add_argument("--marks", action="store_true", help="print RSS at every tenth of a run")
    args = parser.parse_args(argv)
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    compile_source("percept p\naction a\nproc q { p ~> a\n true ~> () }\ntask m = q\n")  # (imports)
    print(
        f"{'case':<12} {'engine':<9} {'lines':>9}  {'RSS MiB':>8} {'middle':>8} {'end':>8}"
        f"  {'growth':>7}  {'lines/s':>9}  {'outputs':>8} {'reports':>7} {'bad':>4}"
    )
    print(f"{'':<12} {'':<9} {'':>9}  {'start':>8}")
    for name in args.only or list(CASES):
        soak(name, args.lines, args.engine)


if __name__ == "__main__":
    main()
