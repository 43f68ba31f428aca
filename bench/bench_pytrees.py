"""TR cycles against py_trees ticks, side by side (issue 9).

    python -m bench.bench_pytrees                 # the table (about 30 s)
    python -m bench.bench_pytrees --profile tower 20   # where the TR time goes
    python -m bench.bench_pytrees --write-programs     # regenerate bench/programs/*.tr

The same reactive behaviour written both ways, driven by the same sequence of
state changes, checked to produce the same actions at every decision:

- the seeker over N directions (N + 3 rules; N = 5, 20, 100);
- Nilsson's one-arm tower builder (``make_tower`` / ``move`` /
  ``make_clear``) at 5, 10 and 20 blocks, in a small simulated world that
  applies each decided action at once (pickup / putdown complete instantly),
  with a seeded person who now and then moves a clear block.

A run first drives the world with both agents in lockstep, asserting that
every decision's actions (and start / stop) are the same, and records the
state changes; then it replays the recording into a fresh agent of each kind,
timed, and asserts the replays decide the same again. A decision is one
state change (an add / remove update) followed by a TR cycle or a py_trees
tick, including the action diff. The initial snapshot is not timed; the
garbage collector is off while timing; the clock is this process's CPU time
(``time.process_time``), which other load on the machine inflates far less
than wall time; each figure is the best of ``--repeat`` replays, the sides
interleaved.

The py_trees trees are in ``bench/pytrees_agent.py``. The column "TR full"
is the TR agent with incremental evaluation off (``--full-eval``): every
task evaluated every cycle, as a tick evaluates the whole tree.
"""

from __future__ import annotations

import argparse
import gc
import random
import time
from pathlib import Path

from bench.pytrees_agent import TABLE, PyTreesAgent, tower_blocks
from trlang.program import Program, compile_source
from trlang.runtime.agent import Agent
from trlang.terms import format_term

PROGRAMS = Path(__file__).parent / "programs"

#: CPU time of this process: load from other processes inflates it far less than wall time
clock = time.process_time

# ---------------------------------------------------------------- the TR programs


def seeker_source(n: int) -> str:
    dirs = [f"d{k}" for k in range(1, n + 1)]
    turns = "\n".join(f"    see({d}) ~> turn({d})" for d in dirs[1:])
    return f"""\
# The seeker over {n} directions ({n + 3} rules): bench/bench_pytrees.py
# generates this file (python -m bench.bench_pytrees --write-programs).

type dir = {{{", ".join(dirs)}}}

percept see(dir), touching, holding
action  move(num), turn(dir), grab

proc seek {{
    holding ~> ()
    touching ~> grab
    see(d1) ~> move(4)
{turns}
    true ~> turn(d2)
}}

task main = seek
"""


def tower_source(n: int) -> str:
    blocks = tower_blocks(n)
    return f"""\
# Nilsson's one-arm tower builder over {n} blocks: bench/bench_pytrees.py
# generates this file (python -m bench.bench_pytrees --write-programs).

type block   = {{{", ".join(blocks)}}}
type surface = {{table}}
type place   = block | surface

percept on(block, place), holding(block)
action  pickup(block), putdown(place)
rel     clear(place), ordered(list(block)), tower(list(block))

clear(table)
clear(B)               <= block(B) & not on(_, B)
ordered([B])           <= on(B, table)
ordered([B1, B2 | Bs]) <= on(B1, B2) & ordered([B2 | Bs])
tower(Bs)              <= Bs = [B | _] & ordered(Bs) & clear(B)

proc make_tower(Bs: list(block)) {{
    tower(Bs)                           ~> ()
    Bs = [B | _] & ordered(Bs)          ~> make_clear(B)
    Bs = [B]                            ~> move(B, table)
    Bs = [B1, B2 | R] & tower([B2 | R]) ~> move(B1, B2)
    Bs = [_ | R]                        ~> make_tower(R)
}}

proc move(B: block, P: place) {{
    on(B, P)              ~> ()
    holding(B) & clear(P) ~> putdown(P)
    holding(_)            ~> putdown(table)
    clear(B) & clear(P)   ~> pickup(B)
    clear(B)              ~> make_clear(P)
    true                  ~> make_clear(B)
}}

proc make_clear(P: place) {{
    clear(P) ~> ()
    on(X, P) ~> move(X, table)
}}

task build = make_tower([{", ".join(blocks)}])
"""


SOURCES = {"seeker": seeker_source, "tower": tower_source}
#: the mid sizes, checked in for ``trc check`` / ``trc run`` (bench/bench_protocol.py)
PROGRAM_FILES = {("seeker", 20): "seeker20.tr", ("tower", 10): "tower10.tr"}


def program_path(kind: str, n: int) -> Path:
    return PROGRAMS / PROGRAM_FILES[(kind, n)]


def write_programs() -> None:
    PROGRAMS.mkdir(exist_ok=True)
    for (kind, n), name in PROGRAM_FILES.items():
        (PROGRAMS / name).write_text(SOURCES[kind](n), encoding="utf-8")
        print(f"wrote {PROGRAMS / name}")


# ---------------------------------------------------------------- the worlds


class SeekerWorld:
    """A bottle somewhere (or nowhere) in N directions. Turning towards it
    tends to bring it dead ahead (d1), driving at it to touching, grabbing it
    to holding; a person takes it away now and then. Every step changes one
    thing (an update that changes the percepts)."""

    def __init__(self, n: int, rng: random.Random) -> None:
        self.n, self.rng = n, rng
        self.see: str | None = None
        self.touching = self.holding = False

    def facts(self) -> list:
        out = []
        if self.see is not None:
            out.append(("see", self.see))
        if self.touching:
            out.append("touching")
        if self.holding:
            out.append("holding")
        return out

    def _move_bottle(self, to: str | None = None):
        rng = self.rng
        if to is None:
            while True:
                to = None if rng.random() < 0.1 else f"d{rng.randint(1, self.n)}"
                if to != self.see:
                    break
        old, self.see = self.see, to
        return ([("see", to)] if to else []), ([("see", old)] if old else [])

    def step(self, actions: tuple):
        rng = self.rng
        r = rng.random()
        if self.holding:
            if r < 0.25:  # the person takes the bottle back
                self.holding = self.touching = False
                return [], ["holding", "touching"]
        elif "grab" in actions and r < 0.5:
            self.holding = True
            return ["holding"], []
        elif ("move", 4) in actions and r < 0.3:
            self.touching = True
            return ["touching"], []
        elif self.touching and r < 0.3:
            self.touching = False
            return [], ["touching"]
        elif (
            any(type(a) is tuple and a[0] == "turn" and a[1] == self.see for a in actions)
            and r < 0.5
        ):
            return self._move_bottle("d1")  # it turned to face the bottle
        return self._move_bottle()


class BlocksWorld:
    """One arm, one table, N blocks in random stacks. A decided pickup or
    putdown completes at once; with probability ``interfere`` (and whenever
    the agent does nothing) a person moves a random clear block onto a random
    clear place instead."""

    def __init__(self, n: int, rng: random.Random, interfere: float = 0.1) -> None:
        self.rng, self.interfere = rng, interfere
        self.blocks = tower_blocks(n)
        self.on: dict[str, str] = {}
        self.holding: str | None = None
        order = self.blocks[:]
        rng.shuffle(order)
        tops: list[str] = []
        for b in order:
            if tops and rng.random() < 0.6:
                i = rng.randrange(len(tops))
                self.on[b] = tops[i]
                tops[i] = b
            else:
                self.on[b] = TABLE
                tops.append(b)

    def facts(self) -> list:
        out = [("on", b, p) for b, p in self.on.items()]
        if self.holding:
            out.append(("holding", self.holding))
        return out

    def _clear(self, p: str) -> bool:
        return p == TABLE or (p in self.on and p not in self.on.values())

    def step(self, actions: tuple):
        if actions and self.rng.random() >= self.interfere:
            (action,) = actions
            if action[0] == "pickup":
                b = action[1]
                assert self.holding is None and self._clear(b), action
                p = self.on.pop(b)
                self.holding = b
                return [("holding", b)], [("on", b, p)]
            b, p = self.holding, action[1]
            assert b is not None and self._clear(p) and p != b, action
            self.holding = None
            self.on[b] = p
            return [("on", b, p)], [("holding", b)]
        return self._person()

    def _person(self):
        rng = self.rng
        movable = [b for b in self.blocks if b in self.on and self._clear(b)]
        while True:
            x = rng.choice(movable)
            places = [TABLE] + [p for p in movable if p != x]
            places = [p for p in places if p != self.on[x]]
            if places:
                break
        p = rng.choice(places)
        old, self.on[x] = self.on[x], p
        return [("on", x, p)], [("on", x, old)]


def make_world(kind: str, n: int, seed: int):
    rng = random.Random(seed)
    return SeekerWorld(n, rng) if kind == "seeker" else BlocksWorld(n, rng)


# ---------------------------------------------------------------- lockstep and replay


def compile_behaviour(kind: str, n: int) -> Program:
    return compile_source(SOURCES[kind](n), f"{kind}{n}.tr")


def lockstep(kind: str, n: int, steps: int, seed: int = 1, program: Program | None = None):
    """Drive the world with both agents; assert every decision is the same.
    Returns (initial facts, [(add, remove)], [actions after each update])."""
    program = program or compile_behaviour(kind, n)
    world = make_world(kind, n, seed)
    tr, bt = Agent(program), PyTreesAgent(kind, n)
    initial = world.facts()
    _same(0, tr.sense(0.0, percepts=initial), bt.sense(percepts=initial), tr, bt)
    updates, decided = [], []
    for i in range(1, steps + 1):
        add, remove = world.step(tr.actions)
        _same(
            i, tr.sense(float(i), add=add, remove=remove), bt.sense(add=add, remove=remove), tr, bt
        )
        updates.append((add, remove))
        decided.append(tr.actions)
    return initial, updates, decided


def _same(i: int, tr_out: list, bt_out, tr: Agent, bt: PyTreesAgent) -> None:
    tr_change = (tr_out[0].start_terms, tr_out[0].stop_terms) if tr_out else None
    bt_change = (list(bt_out[0]), list(bt_out[1])) if bt_out else None
    if tr.actions != bt.actions or tr_change != bt_change or len(tr_out) > 1:
        raise AssertionError(
            f"decision {i}: TR {[format_term(a) for a in tr.actions]} {tr_change}, "
            f"py_trees {[format_term(a) for a in bt.actions]} {bt_change}"
        )


def replay_tr(program: Program, initial, updates, incremental: bool = True):
    agent = Agent(program, incremental=incremental)
    agent.sense(0.0, percepts=initial)
    decided = []
    note = decided.append
    sense = agent.sense_facts  # (the facts are checked: the protocol's path is bench_protocol's)
    gc.collect()
    gc.disable()
    try:
        start = clock()
        for i, (add, remove) in enumerate(updates, start=1):
            sense(float(i), add=add, remove=remove)
            note(agent.actions)
        elapsed = clock() - start
    finally:
        gc.enable()
    return elapsed, decided


def replay_bt(kind: str, n: int, initial, updates):
    agent = PyTreesAgent(kind, n)
    agent.sense(percepts=initial)
    decided = []
    note = decided.append
    sense = agent.sense
    gc.collect()
    gc.disable()
    try:
        start = clock()
        for add, remove in updates:
            sense(add=add, remove=remove)
            note(agent.actions)
        elapsed = clock() - start
    finally:
        gc.enable()
    return elapsed, decided


#: (behaviour, size, decisions)
CASES = [
    ("seeker", 5, 4000),
    ("seeker", 20, 4000),
    ("seeker", 100, 3000),
    ("tower", 5, 3000),
    ("tower", 10, 2000),
    ("tower", 20, 1000),
]


def measure(kind: str, n: int, steps: int, repeat: int = 3, seed: int = 1) -> dict:
    program = compile_behaviour(kind, n)
    initial, updates, decided = lockstep(kind, n, steps, seed, program)
    best = {"bt": float("inf"), "tr": float("inf"), "full": float("inf")}
    for _ in range(repeat):
        for key, run in (
            ("bt", lambda: replay_bt(kind, n, initial, updates)),
            ("tr", lambda: replay_tr(program, initial, updates)),
            ("full", lambda: replay_tr(program, initial, updates, incremental=False)),
        ):
            elapsed, again = run()
            assert again == decided, f"{key} replay of {kind} {n} decided differently"
            best[key] = min(best[key], elapsed)
    per = {k: v / len(updates) for k, v in best.items()}
    changed = sum(1 for a, b in zip([()] + decided, decided, strict=False) if a != b)
    return {"kind": kind, "n": n, "decisions": len(updates), "changes": changed, **per}


def profile(kind: str, n: int, steps: int = 1000) -> None:
    import cProfile
    import pstats

    program = compile_behaviour(kind, n)
    initial, updates, _ = lockstep(kind, n, steps, 1, program)
    agent = Agent(program)
    agent.sense(0.0, percepts=initial)
    prof = cProfile.Profile()
    prof.enable()
    for i, (add, remove) in enumerate(updates, start=1):
        agent.sense(float(i), add=add, remove=remove)
    prof.disable()
    stats = pstats.Stats(prof)
    print(f"TR, {kind} {n}, {len(updates)} decisions: by own time")
    stats.sort_stats("tottime").print_stats(15)
    print("by cumulative time")
    stats.sort_stats("cumulative").print_stats(20)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_pytrees", description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="replays per side; the best counts")
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the decisions per case")
    ap.add_argument("--profile", nargs=2, metavar=("BEHAVIOUR", "SIZE"))
    ap.add_argument("--write-programs", action="store_true")
    args = ap.parse_args(argv)
    if args.write_programs:
        write_programs()
        return 0
    if args.profile:
        profile(args.profile[0], int(args.profile[1]))
        return 0
    print(
        f"{'behaviour':<9} {'size':>4} {'decisions':>9} {'changes':>7} "
        f"{'py_trees us':>11} {'TR us':>7} {'ratio':>6} {'TR full us':>10} {'ratio':>6}"
    )
    missed = []
    for kind, n, steps in CASES:
        r = measure(kind, n, max(50, int(steps * args.scale)), args.repeat)
        ratio, ratio_full = r["bt"] / r["tr"], r["bt"] / r["full"]
        print(
            f"{kind:<9} {n:>4} {r['decisions']:>9} {r['changes']:>7} {r['bt'] * 1e6:>11.1f} "
            f"{r['tr'] * 1e6:>7.1f} {ratio:>5.1f}x {r['full'] * 1e6:>10.1f} {ratio_full:>5.1f}x",
            flush=True,
        )
        if ratio < 5:
            missed.append(f"{kind} {n}")
    print(
        "(us per decision: one state change, then a py_trees tick or a TR cycle, CPU time;\n"
        " changes: decisions whose actions changed; ratio = py_trees / TR; TR full: --full-eval)"
    )
    if missed:
        print(f"TR is not 5x faster at: {', '.join(missed)} (profile: --profile BEHAVIOUR SIZE)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
