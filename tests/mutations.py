"""Each speed-up of the fast engine broken on purpose: do the differential
tests see it? (A differential test that passes whatever the fast engine does
tests nothing.)

    python -m tests.mutations [--programs 150] [--steps 200] [--only NAME]

For every mutation below, the generated cases of ``tests/test_differential.py``
are run with it in place, until one differs from the reference evaluator (the
mutation is *caught*) or the cases run out (it *survives*: the tests cannot
see that kind of fault, which is worth knowing). Each mutation is a
monkeypatch of the fast engine, undone after it; none touches the reference.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable, Iterator

import pytest

from tests.program_gen import generate
from tests.test_differential import check_case
from trlang.fast import actions, codegen, engine, incremental, plain, relations
from trlang.fast.eager import EagerPolicy
from trlang.runtime import store

Mutation = Callable[[pytest.MonkeyPatch], None]


def _touched_none(mp: pytest.MonkeyPatch) -> None:
    """Incremental evaluation: a change reaches no task that read it."""
    mp.setattr(incremental.ReadIndex, "touched", lambda self, changed: set())


def _kept_always(mp: pytest.MonkeyPatch) -> None:
    """Kept frames: a frame keeps its choice whatever changed."""

    def kept(frame, changed):
        prev = frame.choice
        return frame.marks is not None and prev is not None and prev.rule.while_kind is None

    mp.setattr(engine, "kept", kept)


def _restart_late(mp: pytest.MonkeyPatch) -> None:
    """Kept frames: a frame whose reads changed starts at the rule it chose."""
    mp.setattr(engine, "first_changed_rule", lambda frame, changed: max(0, len(frame.marks) - 1))


def _cache_never_dropped(mp: pytest.MonkeyPatch) -> None:
    """The relation cache: no answer is dropped when what it read changes."""
    mp.setattr(relations.RelationCache, "invalidate", lambda self, changed: True)


def _cache_not_transitive(mp: pytest.MonkeyPatch) -> None:
    """The relation cache: an answer is dropped, but not those that used it."""

    def invalidate(self, changed):
        for key in list(self.readers.keys() & changed):
            for call in self.readers.pop(key, ()):
                self.answers.pop(call, None)
        return True

    mp.setattr(relations.RelationCache, "invalidate", invalidate)


def _eager_back_stale(mp: pytest.MonkeyPatch) -> None:
    """Eager tasks: one back from its span keeps the reads it had before."""
    original = EagerPolicy.is_eager

    def is_eager(self, task, cycle_no):
        eager, _ = original(self, task, cycle_no)
        return eager, False

    mp.setattr(EagerPolicy, "is_eager", is_eager)
    mp.setattr(engine, "EagerPolicy", lambda: EagerPolicy(after=1, again=1, span=3, quiet=2))


def _plain_ignores_bindings(mp: pytest.MonkeyPatch) -> None:
    """The plain lane: a rule that holds with new bindings continues."""
    mp.setattr(plain, "equal_exactly", lambda a, b: True)
    mp.setattr(plain, "identical", lambda a, b: True)


def _tally_first_evaluated(mp: pytest.MonkeyPatch) -> None:
    """The action diff: a new action takes the place of the first task evaluated."""

    def retally(self, task, before, after):
        counts = self.counts
        for action in before:
            key = store.ground_key(action) if self.keyed else action
            counts[key] -= 1
            if not counts[key]:
                del counts[key]
                self.stopped.append(key)
        for i, action in enumerate(after):
            key = store.ground_key(action) if self.keyed else action
            counts[key] = counts.get(key, 0) + 1
            if counts[key] == 1 and key not in self.active:
                self.started.append((task.order, i, key, action))

    mp.setattr(actions.ActionTally, "retally", retally)


def _min_time_forgotten(mp: pytest.MonkeyPatch) -> None:
    """Timers: a task's min_time never makes it due."""
    original = incremental.Timers.note

    def note(self, task, now):
        saved = [(f.choice, f.choice.min_until) for f in task.stack if f.choice is not None]
        for choice, _ in saved:
            choice.min_until = None
        try:
            original(self, task, now)
        finally:
            for choice, until in saved:
                choice.min_until = until

    mp.setattr(incremental.Timers, "note", note)


def _queue_not_looked_at(mp: pytest.MonkeyPatch) -> None:
    """The resource queue: a waiting task is not evaluated when the queue moves."""
    mp.setattr(engine.FastAgent, "_queue_moved", lambda self, task: False)


def _commit_not_rechecked(mp: pytest.MonkeyPatch) -> None:
    """commit_while: a task that fired one is not evaluated in the next cycle."""
    original = engine.FastAgent._dirty

    def dirty(self, changed):
        self._recheck = set()
        return original(self, changed)

    mp.setattr(engine.FastAgent, "_dirty", dirty)


def _plain_changes_lost(mp: pytest.MonkeyPatch) -> None:
    """The plain lane: the store notes no change once the cache is filled (issue 18)."""

    def remember_relation(self, call, found, reads):
        return self.cache.remember(call, found, reads)

    mp.setattr(engine.FastAgent, "remember_relation", remember_relation)


def _reads_not_recorded(mp: pytest.MonkeyPatch) -> None:
    """Generated code: a fact lookup by its first argument records no read."""
    original = codegen._table_read

    def table_read(src, key, which, value):
        if which == "first":
            return src.table(key)
        return original(src, key, which, value)

    mp.setattr(codegen, "_table_read", table_read)


def _one_is_one_point_o(mp: pytest.MonkeyPatch) -> None:
    """The belief store: p(1) and p(1.0) are one fact."""
    original = store.BeliefStore.__init__

    def init(self, static_facts=(), floats=True):
        original(self, static_facts, floats=False)

    mp.setattr(store.BeliefStore, "__init__", init)


MUTATIONS: dict[str, Mutation] = {
    f.__name__.strip("_"): f
    for f in [
        _touched_none,
        _kept_always,
        _restart_late,
        _cache_never_dropped,
        _cache_not_transitive,
        _eager_back_stale,
        _plain_ignores_bindings,
        _tally_first_evaluated,
        _min_time_forgotten,
        _queue_not_looked_at,
        _commit_not_rechecked,
        _plain_changes_lost,
        _reads_not_recorded,
        _one_is_one_point_o,
    ]
}


@contextlib.contextmanager
def mutated(mutation: Mutation) -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mutation(mp)
        yield


def hunt(mutation: Mutation, programs: int, steps: int) -> tuple[int | None, int]:
    """The first seed whose case differs with ``mutation`` in place, and how
    many cases ran."""
    with mutated(mutation):
        for seed in range(programs):
            outcome = check_case(generate(seed, steps), out_dir="/tmp/trlang-mutations")
            if outcome.failure is not None:
                return seed, seed + 1
    return None, programs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mutations", description=__doc__.split("\n\n")[0])
    ap.add_argument("--programs", type=int, default=150)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--only", choices=sorted(MUTATIONS))
    args = ap.parse_args(argv)
    survivors = []
    for name, mutation in MUTATIONS.items():
        if args.only and name != args.only:
            continue
        started = time.perf_counter()
        seed, ran = hunt(mutation, args.programs, args.steps)
        took = time.perf_counter() - started
        verdict = f"caught by seed {seed} (case {ran})" if seed is not None else "SURVIVES"
        print(f"{name:<26} {verdict:<32} {took:6.1f} s  {mutation.__doc__}", flush=True)
        if seed is None:
            survivors.append(name)
    print(f"{len(survivors)} of {len(MUTATIONS) if not args.only else 1} mutations survive")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
