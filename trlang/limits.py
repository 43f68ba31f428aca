"""The limits trlang sets on what it takes and what a program may do: ours,
documented (docs/language.md, "Limits"), and checked before Python's own
limits (the recursion limit, the 4,300-digit integer conversion limit) are
reached, so that a user sees our error at a place, never a traceback."""

import contextlib
import gc
import sys
from collections.abc import Iterator

#: Python's recursion limit while trlang reads or runs a program: the limits
#: below are checked well before it is reached (deep terms, deep relations)
RECURSION_LIMIT = 10_000


def ensure_recursion_limit() -> None:
    """Raise Python's recursion limit to ``RECURSION_LIMIT`` if it is lower."""
    if sys.getrecursionlimit() < RECURSION_LIMIT:
        sys.setrecursionlimit(RECURSION_LIMIT)


#: digits of an integer written in a program, a percept or a query (Python's
#: own limit of conversion from text; a computed integer is held to it too)
MAX_INT_DIGITS = 4300
#: bits of a computed integer: about ``MAX_INT_DIGITS`` decimal digits
MAX_INT_BITS = 14_285

#: nesting of a term (a percept, a fact remembered, a query) and of a JSON line
MAX_TERM_DEPTH = 1000

#: nodes of a term that a rule passes on (an action, a procedure call, a fact
#: to remember, a task's name and call), counted as it is written
#: (``terms.term_size``): a term built of its own copies (``f(X, X)``, again
#: and again) takes little memory, but is as long as this to print or compare
MAX_TERM_SIZE = 1_000_000

#: items of a list that length/2 makes (``length(L, N)`` with ``L`` unbound)
MAX_LIST_LENGTH = 100_000

#: backtracks of one search of a rule's guard (or while condition): each
#: solution of one of its goals after that goal's first counts one (a search
#: inside a relation's clauses or a negation is not counted)
MAX_GUARD_RETRIES = 10_000

#: tasks running at once: a start_task past it is refused
MAX_TASKS = 256

#: calls on a task's stack: deeper is a procedure that calls itself without end
MAX_CALL_DEPTH = 1000

#: the shortest period of a repeating timed sequence, in seconds
MIN_PERIOD = 0.001

#: characters of one line of the agent protocol
MAX_LINE = 1 << 20


@contextlib.contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while a program is read and
    compiled: the front end makes millions of objects that live on, and the
    collector's passes over them made the cost per byte grow with the
    program's size (5.8 µs a byte at 1 MB against 3.5 at 10 KB,
    bench/bench_compile_size.py); its cycles are collected once it is on
    again. (Nested: the outermost turns it back on.)"""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def digits_problem(text: str) -> str | None:
    """Why an integer's text is too long, or ``None``."""
    digits = len(text.lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        return f"an integer of {digits} digits: the limit is {MAX_INT_DIGITS}"
    return None


def json_nesting(text: str) -> int:
    """How deep a JSON text's arrays and objects nest, whatever their mix
    (``[{"a": [{...``), outside its strings: a bracket in a string (a
    percept's text) is the fact's own nesting, which its parser limits."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
        elif ch in "]}":
            depth -= 1
    return deepest
