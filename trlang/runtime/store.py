"""The belief store: static facts, percepts and beliefs, indexed.

Each predicate (name, arity) has one ``FactTable``: its facts in order (a dict
used as an ordered set, so membership, insertion and removal are O(1)) and an
index on the first argument, so that a query whose first argument is bound
does not scan every fact. The store also records what changed since the last
cycle, which the fast engine uses to skip tasks that read none of it.

A fact is kept under its *key*: the fact itself, or, in a store that may
hold floats (``floats``), ``terms.term_key`` of it, since Python's ``==``
takes ``p(1)`` for ``p(1.0)`` and they are two facts.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from trlang.fast.reads import new_name, renamed
from trlang.terms import Term, Var, functor_of, ground_key, key_of, undo, unify

#: bucket names a table keeps for each argument before it renames them all
MAX_NAMES = 100_000
#: empty index buckets a table keeps beyond twice its facts before it sweeps them
SWEEP_SLACK = 64


class FactTable:
    """One predicate's facts, in order, indexed on the first and second argument
    (a predicate of one argument needs no index: each fact is its own key)."""

    __slots__ = (
        "key",
        "facts",
        "by_first",
        "by_second",
        "numeric",
        "floats",
        "whole",
        "first_names",
        "second_names",
    )

    def __init__(self, key: tuple[str, int], floats: bool = False) -> None:
        self.key = key
        self.facts: dict[object, Term] = {}  # each fact's key to the fact, in order
        # whether a fact ever held a number (then ``==`` is not unification:
        # 1 == 1.0; a lookup then goes by the fact's key, ``fact_key``)
        self.numeric = False
        self.floats = floats  # whether a fact may hold a float (keys are ``term_key``s)
        # the index: each first or second argument value (by ``==``: 1 and 1.0
        # share a bucket) to its facts, each by its key, in order
        self.by_first: dict[object, dict[object, Term]] = {}
        self.by_second: dict[object, dict[object, Term]] = {}
        # the names of its reads (trlang.fast.reads): the whole table, and the
        # bucket of each first and second argument value read or changed
        self.whole = new_name()
        # (a bucket's name is ``first_names[value]``: made when first asked for)
        self.first_names: dict[object, int] = Names()
        self.second_names: dict[object, int] = Names()

    def first_read(self, value: object) -> int:
        """The name of the bucket of facts whose first argument is ``value``."""
        return self.first_names[value]

    def second_read(self, value: object) -> int:
        """The name of the bucket of facts whose second argument is ``value``."""
        return self.second_names[value]

    def add(self, fact: Term, changes: set | None = None) -> bool:
        """Add ``fact``; if it is new and ``changes`` is given, note there the
        reads it changes: the whole table, and the buckets of its first and
        second arguments. (Written out in one function: percepts change every
        cycle.)"""
        facts = self.facts
        key = ground_key(fact) if self.floats else fact
        if key in facts:
            return False
        facts[key] = fact
        if changes is not None:
            changes.add(self.whole)
        if type(fact) is not tuple:
            return True
        first = fact[1]
        if changes is not None:
            changes.add(self.first_names[first])
        if len(fact) > 2:
            second = fact[2]
            if not self.numeric:
                if len(fact) == 3:  # (most facts hold only atoms: then no more is looked at)
                    if first.__class__ is not str or second.__class__ is not str:
                        self.numeric = _has_number(fact)
                else:
                    for x in fact[1:]:
                        if x.__class__ is not str:
                            self.numeric = _has_number(fact)
                            break
            bucket = self.by_first.get(first)
            if bucket is None:
                self.by_first[first] = {key: fact}
            else:
                bucket[key] = fact
            bucket = self.by_second.get(second)
            if bucket is None:
                self.by_second[second] = {key: fact}
            else:
                bucket[key] = fact
            if changes is not None:
                changes.add(self.second_names[second])
        elif not self.numeric and first.__class__ is not str:
            self.numeric = _has_number(fact)
        return True

    def remove(self, fact: Term, changes: set | None = None) -> bool:
        """Remove ``fact``; if it was there and ``changes`` is given, note the
        reads it changes (as ``add`` does). A bucket left empty is kept, as
        its value is likely to come back (a block put down where it was
        picked up; see bench/HISTORY.md). Readers take an empty bucket for
        none; ``_sweep`` drops them."""
        facts = self.facts
        key = ground_key(fact) if self.floats else fact
        if key not in facts:
            return False
        del facts[key]
        if changes is not None:
            changes.add(self.whole)
        if type(fact) is not tuple:
            return True
        first = fact[1]
        if changes is not None:
            changes.add(self.first_names[first])
        if len(fact) > 2:
            bucket = self.by_first[first]
            del bucket[key]
            if not bucket and len(self.by_first) > 2 * len(facts) + SWEEP_SLACK:
                _sweep(self.by_first)
            second = fact[2]
            bucket = self.by_second[second]
            del bucket[key]
            if not bucket and len(self.by_second) > 2 * len(facts) + SWEEP_SLACK:
                _sweep(self.by_second)
            if changes is not None:
                changes.add(self.second_names[second])
        return True

    def clear(self) -> None:
        self.facts.clear()
        self.by_first.clear()
        self.by_second.clear()

    def key_of(self, fact: Term) -> object:
        """The key ``fact`` is (or would be) kept under."""
        return ground_key(fact) if self.floats else fact


def fact_key(fact: Term) -> object:
    """The key of a fact looked up in a table that holds numbers (generated
    code asks with it): in a store that may hold floats, a fact is kept
    under ``ground_key`` of it, and a fact without a float is its own key."""
    return ground_key(fact)


def _sweep(index: dict[object, dict[object, Term]]) -> None:
    """Drop an index's empty buckets (kept by ``FactTable.remove`` until they
    outnumber the facts, so that values seen once do not pile up)."""
    for value in [v for v, bucket in index.items() if not bucket]:
        del index[value]


class Names(dict):
    """The names of an index's buckets by value, a name made when first
    asked for (all of them given up first if there are too many)."""

    __slots__ = ()

    def __missing__(self, value: object) -> int:
        if len(self) >= MAX_NAMES:
            self.clear()
            renamed()
        name = self[value] = new_name()
        return name


def _has_number(t: Term) -> bool:
    """Whether a ground term holds a number (a list's tail iteratively)."""
    while True:
        tt = type(t)
        if tt is not tuple:
            return tt is int or tt is float or tt is bool
        for x in t[1:-1]:
            tx = type(x)
            if tx is tuple:
                if _has_number(x):
                    return True
            elif tx is int or tx is float or tx is bool:
                return True
        t = t[-1]


class Tables(dict):
    """A store's fact tables by predicate, a table made when first asked
    for (generated code looks one up by subscript: ``tables[key]``)."""

    __slots__ = ("floats",)

    def __init__(self, floats: bool) -> None:
        super().__init__()
        self.floats = floats

    def __missing__(self, key: tuple[str, int]) -> FactTable:
        table = self[key] = FactTable(key, self.floats)
        return table


class BeliefStore:
    """All the facts an agent's guards can read."""

    def __init__(self, static_facts: Iterable[Term] = (), floats: bool = True) -> None:
        """``floats``: whether a fact may hold a float (a program that is not
        ``float_free``); then facts are kept under ``term_key``s."""
        self.floats = floats
        self.tables: dict[tuple[str, int], FactTable] = Tables(floats)
        # each percept's key to its table, in the order of the last sensing
        # update (so that a percept's removal need not look its table up)
        self.percepts: dict[object, FactTable] = {}
        self.beliefs: dict[object, Term] = {}  # each belief's key to it, in the order remembered
        # what changed since the last cycle, as the reads it changes (see
        # ``take_changes``): facts added or removed, and a new order; ``None``
        # while no one will ask (see ``take_changes``)
        self.changes: set | None = set()
        # whether what changes is wanted at all (not with full re-evaluation)
        self.tracking = True
        for fact in static_facts:
            self.table(key_of(fact)).add(fact)

    def table(self, key: tuple[str, int]) -> FactTable:
        return self.tables[key]

    def _add(self, fact: Term) -> None:
        key = (fact[0], len(fact) - 1) if type(fact) is tuple else (fact, 0)
        self.tables[key].add(fact, self.changes)

    def _remove(self, fact: Term) -> None:
        key = (fact[0], len(fact) - 1) if type(fact) is tuple else (fact, 0)
        self.tables[key].remove(fact, self.changes)

    def take_changes(self) -> set:
        """What changed since the last call, as the reads it affects (the
        whole predicate, and the index buckets of each fact's first and second
        arguments, or of a new order); then forget it. Changes are noted from
        now on if ``tracking``; until the next call if not.

        (An agent that will not ask before it evaluates every task afresh
        sets ``changes`` to ``None``: then nothing is noted till this is
        called again, and a fact added or removed looks up no read names.)"""
        changes = self.changes
        self.changes = set() if self.tracking else None
        return set() if changes is None else changes

    # ------------------------------------------------------------ percepts

    def set_percepts(self, facts: Iterable[Term]) -> bool:
        """Replace all percepts by a snapshot; ``False`` (and nothing changes,
        not even the order) if the set is the same."""
        if self.floats:
            new: dict[object, Any] = {ground_key(f): f for f in facts}
        else:
            new = dict.fromkeys(facts)
            for fact in new:
                new[fact] = fact
        old = self.percepts
        if new.keys() == old.keys():
            return False
        for key, table in old.items():
            if key not in new:
                table.remove(table.facts[key], self.changes)
        for key, fact in new.items():
            if key not in old:
                self._add(fact)
        # solutions follow the snapshot's order
        groups: dict[tuple[str, int], list[Term]] = {}
        for fact in new.values():
            groups.setdefault(key_of(fact), []).append(fact)
        percepts: dict[object, FactTable] = {}
        for name, ordered in groups.items():
            table = self.tables[name]
            keys = [table.key_of(f) for f in ordered] if self.floats else ordered
            for key in keys:
                percepts[key] = table
            if list(table.facts) != keys:
                self._reorder(table, ordered)
        self.percepts = {key: percepts[key] for key in new}
        return True

    def _reorder(self, table: FactTable, ordered: list[Term]) -> None:
        """Put a table's facts in ``ordered`` order, noting which reads see a
        new order (the whole predicate, and each index bucket whose order changed)."""
        changes = self.changes
        if changes is None:
            table.clear()
            for fact in ordered:
                table.add(fact)
            return
        before = [  # (each bucket's keys: 1 and 1.0 are two facts there)
            (i, {v: list(b) for v, b in index.items()})
            for i, index in ((1, table.by_first), (2, table.by_second))
        ]
        table.clear()
        for fact in ordered:
            table.add(fact)
        changes.add(table.whole)
        for (position, old), index in zip(before, (table.by_first, table.by_second), strict=True):
            name = table.first_read if position == 1 else table.second_read
            for value, bucket in index.items():
                if value in old and old[value] != list(bucket):
                    changes.add(name(value))

    def edit_percepts(self, add: Iterable[Term] = (), remove: Iterable[Term] = ()) -> bool:
        """Remove, then add; ``True`` if the set of percepts changed."""
        changed = False
        percepts, tables, changes = self.percepts, self.tables, self.changes
        floats = self.floats
        for fact in remove:
            table = percepts.pop(ground_key(fact) if floats else fact, None)
            if table is not None:
                table.remove(fact, changes)
                changed = True
        for fact in add:
            key = ground_key(fact) if floats else fact
            if key not in percepts:
                name = (fact[0], len(fact) - 1) if type(fact) is tuple else (fact, 0)
                table = percepts[key] = tables[name]
                table.add(fact, changes)
                changed = True
        return changed

    def is_percept(self, fact: Term) -> bool:
        return (ground_key(fact) if self.floats else fact) in self.percepts

    def percept_facts(self) -> list[Term]:
        """The percepts, in the order of the last sensing update."""
        return [table.facts[key] for key, table in self.percepts.items()]

    # ------------------------------------------------------------ beliefs

    def remember(self, fact: Term) -> bool:
        key = ground_key(fact) if self.floats else fact
        if key in self.beliefs:
            return False
        self.beliefs[key] = fact
        self._add(fact)
        return True

    def is_belief(self, fact: Term) -> bool:
        return (ground_key(fact) if self.floats else fact) in self.beliefs

    def forget(self, pattern: Term) -> list[Term]:
        """Remove every belief matching ``pattern``; the facts removed."""
        name = functor_of(pattern)
        table = self.tables.get(name) if name is not None else None
        if table is None:
            return []
        trail: list[Var] = []
        gone = []
        for key, fact in list(table.facts.items()):
            if key in self.beliefs and unify(pattern, fact, trail):
                gone.append((key, fact))
            undo(trail, 0)
        for key, fact in gone:
            del self.beliefs[key]
            self._remove(fact)
        return [fact for _, fact in gone]

    def all_facts(self) -> list[Term]:
        """Every fact, predicate by predicate (for the REPL and debugging)."""
        return [f for t in self.tables.values() for f in t.facts.values()]
