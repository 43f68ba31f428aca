"""The belief store: static facts, percepts and beliefs, indexed.

Each predicate (name, arity) has one ``FactTable``: its facts in order (a dict
used as an ordered set, so membership, insertion and removal are O(1)) and an
index on the first argument, so that a query whose first argument is bound
does not scan every fact. The store also records which predicates changed
since the last cycle, which the agent uses to skip work.
"""

from __future__ import annotations

from collections.abc import Iterable

from trlang.terms import Var, functor_of, undo, unify


class FactTable:
    __slots__ = ("key", "facts", "by_first")

    def __init__(self, key: tuple[str, int]) -> None:
        self.key = key
        self.facts: dict[object, None] = {}
        self.by_first: dict[object, dict[object, None]] = {}

    def add(self, fact: object) -> bool:
        if fact in self.facts:
            return False
        self.facts[fact] = None
        if type(fact) is tuple:
            self.by_first.setdefault(fact[1], {})[fact] = None
        return True

    def remove(self, fact: object) -> bool:
        if fact not in self.facts:
            return False
        del self.facts[fact]
        if type(fact) is tuple:
            bucket = self.by_first[fact[1]]
            del bucket[fact]
            if not bucket:
                del self.by_first[fact[1]]
        return True

    def __len__(self) -> int:
        return len(self.facts)


class BeliefStore:
    """All the facts an agent's guards can read."""

    def __init__(self, static_facts: Iterable[object] = ()) -> None:
        self.tables: dict[tuple[str, int], FactTable] = {}
        self.percepts: dict[object, None] = {}  # in the order of the last sensing update
        self.beliefs: dict[object, None] = {}  # in the order remembered
        self.changed: set[tuple[str, int]] = set()
        for fact in static_facts:
            self.table(functor_of(fact)).add(fact)

    def table(self, key: tuple[str, int]) -> FactTable:
        table = self.tables.get(key)
        if table is None:
            table = self.tables[key] = FactTable(key)
        return table

    def _add(self, fact: object) -> None:
        key = functor_of(fact)
        self.table(key).add(fact)
        self.changed.add(key)

    def _remove(self, fact: object) -> None:
        key = functor_of(fact)
        self.table(key).remove(fact)
        self.changed.add(key)

    # ------------------------------------------------------------ percepts

    def set_percepts(self, facts: Iterable[object]) -> bool:
        """Replace all percepts by a snapshot; ``False`` (and nothing changes,
        not even the order) if the set is the same."""
        new = dict.fromkeys(facts)
        if new.keys() == self.percepts.keys():
            return False
        for fact in self.percepts:
            if fact not in new:
                self._remove(fact)
        for fact in new:
            if fact not in self.percepts:
                self._add(fact)
        # reorder every table touched so that solutions follow the snapshot
        for key in {functor_of(f) for f in new}:
            table = self.table(key)
            ordered = [f for f in new if functor_of(f) == key]
            if list(table.facts) != ordered:
                table.facts.clear()
                table.by_first.clear()
                for f in ordered:
                    table.add(f)
                self.changed.add(key)
        self.percepts = new
        return True

    def edit_percepts(self, add: Iterable[object] = (), remove: Iterable[object] = ()) -> bool:
        """Remove, then add; ``True`` if the set of percepts changed."""
        changed = False
        for fact in remove:
            if fact in self.percepts:
                del self.percepts[fact]
                self._remove(fact)
                changed = True
        for fact in add:
            if fact not in self.percepts:
                self.percepts[fact] = None
                self._add(fact)
                changed = True
        return changed

    # ------------------------------------------------------------ beliefs

    def remember(self, fact: object) -> bool:
        if fact in self.beliefs:
            return False
        self.beliefs[fact] = None
        self._add(fact)
        return True

    def forget(self, pattern: object) -> list[object]:
        """Remove every belief matching ``pattern``; the facts removed."""
        key = functor_of(pattern)
        table = self.tables.get(key)
        if table is None:
            return []
        trail: list[Var] = []
        gone = []
        for fact in list(table.facts):
            if fact in self.beliefs and unify(pattern, fact, trail):
                gone.append(fact)
            undo(trail, 0)
        for fact in gone:
            del self.beliefs[fact]
            self._remove(fact)
        return gone

    def all_facts(self) -> list[object]:
        """Every fact, predicate by predicate (for the REPL and debugging)."""
        return [f for t in self.tables.values() for f in t.facts]
