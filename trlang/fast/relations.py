"""The relation cache: relation answers kept until something they read changes.

A ground call's answer (true or false), and a call with variables' *table*
(every answer, in the clauses' order), are kept with what their proof read:
facts (by read name, ``trlang.fast.reads``), the clock, the tasks, and the
answers of the other calls they used. A change drops the answers that read
it, and those that used them, level by level up a recursion; what read a
dropped answer reads its *token*, which joins the cycle's changes. The
guards of ``trlang.fast.guards`` and the code of ``trlang.fast.codegen`` ask
the dictionary ``answers`` directly (it is the agent's ``relation_cache``).
"""

from __future__ import annotations

from collections.abc import Iterable

from trlang.fast.reads import new_name

#: answers kept before the cache is emptied (a bound on memory)
RELATION_CACHE_SIZE = 100_000


class RelationCache:
    def __init__(self) -> None:
        self.answers: dict[tuple, tuple[object, int]] = {}  # call -> (answer, token)
        self.readers: dict[int, set[tuple]] = {}  # a read -> the calls whose answers made it

    def __len__(self) -> int:
        return len(self.answers)

    def remember(self, call: tuple, found: object, reads: Iterable[int]) -> int:
        """Keep a call's answer until one of ``reads`` changes; its token,
        which whoever uses the answer reads (a number, quick to hash, unlike
        a call on a long list)."""
        token = new_name()
        self.answers[call] = (found, token)
        list_under(self.readers, reads, call)
        return token

    def invalidate(self, changed: set) -> bool:
        """Drop the answers that read what changed, and those that used
        them; each dropped answer's token joins ``changed``. ``False`` if the
        cache had grown too big and was emptied instead (then no one can
        trust what they read of it)."""
        if len(self.answers) >= RELATION_CACHE_SIZE:
            self.clear()
            return False
        answers, readers = self.answers, self.readers
        work = list(readers.keys() & changed)  # (the smaller one is looked through)
        while work:
            calls = readers.pop(work.pop(), None)
            if calls:
                for call in calls:
                    entry = answers.pop(call, None)
                    if entry is not None:
                        changed.add(entry[1])
                        work.append(entry[1])
        return True

    def clear(self) -> None:
        self.answers.clear()
        self.readers.clear()


def list_under(index: dict, keys: Iterable, item: object) -> None:
    """Add ``item`` to the set ``index[key]`` of each of ``keys`` (an index
    of reads: the tasks, or the cached calls, that made each one)."""
    for key in keys:
        items = index.get(key)
        if items is None:
            index[key] = {item}
        else:
            items.add(item)
