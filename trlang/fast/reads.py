"""The names of what guards read, for incremental evaluation.

A guard's evaluation records what it looked at: a whole predicate, one index
bucket of one (the facts whose first or second argument is a given value),
the clock, the running tasks, or the answer of a cached relation call. Each
of these has a name, a small integer handed out here, so that the sets of
reads an agent keeps, compares and intersects every cycle hash quickly (a
tuple's hash is worked out afresh every time)."""

from __future__ import annotations

import itertools

#: the clock (``now/1``) and the running tasks (``task/2``)
NOW_READ = 1
TASKS_READ = 2

_names = itertools.count(3)


def new_name() -> int:
    """A name no read has had."""
    return next(_names)


#: how many times a table has given up its bucket names (too many values):
#: what was read by the old names is then seen by no change, so an agent
#: that sees this count grow evaluates every task afresh
renames = 0


def renamed() -> None:
    global renames
    renames += 1
