"""The agent protocol (LANGUAGE.md section 6): sensing updates in, actions out,
as JSON lines, with a virtual clock.

Bad input never stops the agent: a line that is not an update is reported
with its number and skipped; a fact that does not parse, is not a declared
percept or does not fit its types is reported and left out of its update.
"""

from __future__ import annotations

import json
import math
import os
import select
import time
from collections.abc import Callable, Iterable
from typing import IO

from trlang.errors import TermSyntaxError
from trlang.limits import MAX_INT_DIGITS, MAX_LINE, MAX_TERM_DEPTH, json_nesting
from trlang.runtime.agent import Agent, CycleOutput, action_text, kept_text
from trlang.terms import parse_term

_KEYS = frozenset({"time", "percepts", "add", "remove"})
#: parsed facts kept by their text: a long run's fresh facts are let go past this
READ_CACHE = 10_000


class PerceptReader:
    """Turns percept texts into facts, with the fast term reader (no grammar
    parse) and a cache, since the same facts arrive again and again."""

    def __init__(self, agent: Agent, report: Callable[[str], None]) -> None:
        self.agent = agent
        self.report = report
        self._cache: dict[str, object] = {}

    def read(self, texts: Iterable[object], where: str) -> list[object]:
        facts = []
        for text in texts:
            fact = self._cache.get(text) if type(text) is str else None
            if fact is not None:
                facts.append(fact)
                continue
            fact, problem = self._read_one(text)
            if problem is not None:
                self.report(f"{where}: error: bad percept {_shown(text)}: {problem}; ignored")
                continue
            facts.append(fact)
        return facts

    def _read_one(self, text: object) -> tuple[object, str | None]:
        """The fact, or ``None`` and what is wrong with it."""
        if type(text) is not str:
            return None, "a percept must be a string"
        try:
            fact = parse_term(text)
        except TermSyntaxError as e:
            return None, f"it does not parse ({e})"
        why = self.agent.program.check_percept(fact)
        if why is not None:
            return None, why
        if len(self._cache) >= READ_CACHE:  # (facts that never come back must not pile up)
            self._cache.clear()
        self._cache[text] = fact
        return fact, None


def _shown(text: object, most: int = 200) -> str:
    """A bad fact as JSON, cut short if it is long."""
    shown = json.dumps(text)
    return shown if len(shown) <= most else shown[:most] + "..."


def run_protocol(
    agent: Agent,
    lines: Iterable[str],
    out: IO[str],
    err: Callable[[str], None],
    source: str = "<stdin>",
    ack: bool = False,
) -> int:
    """Drive ``agent`` from JSON lines; write action lines (and acks) to ``out``.
    Returns the number of input lines rejected."""
    reader = PerceptReader(agent, err)
    rejected = 0

    def write(outputs: list[CycleOutput]) -> None:
        for o in outputs:
            out.write(json_line(o))

    for number, raw in enumerate(lines, start=1):
        rejected += take_line(agent, reader, raw.strip(), f"{source}:{number}", write, err)
        if ack:
            out.write(json.dumps({"ack": number}) + "\n")
            out.flush()
    out.flush()
    return rejected


def json_line(o: CycleOutput) -> str:
    """The output line of a cycle: ``json.dumps(o.as_dict())`` and a newline,
    written out with each action's JSON text kept (actions recur)."""
    if not math.isfinite(o.time):  # (json writes Infinity, NaN)
        return json.dumps(o.as_dict()) + "\n"
    start = ", ".join([_json_text(a) for a in o.start_terms])
    stop = ", ".join([_json_text(a) for a in o.stop_terms])
    actions = ", ".join([_json_text(a) for a in o.action_terms])
    return (
        f'{{"time": {o.time!r}, "cycle": {o.cycle}, "start": [{start}], '
        f'"stop": [{stop}], "actions": [{actions}]}}\n'
    )


def _json_text(action: object) -> str:
    """An action's text as JSON, kept as ``agent.action_text`` keeps it."""
    return kept_text(_JSON_TEXTS, action, _to_json)


def _to_json(action: object) -> str:
    return json.dumps(action_text(action))


_JSON_TEXTS: dict[object, tuple[object, str]] = {}


def take_line(
    agent: Agent,
    reader: PerceptReader,
    line: str,
    where: str,
    write: Callable[[list[CycleOutput]], None],
    err: Callable[[str], None],
    now: float | None = None,
) -> int:
    """Apply one input line (any transport's: a file, a pipe, Zenoh); report it
    if it is rejected. ``now`` is the wall clock's time, which replaces the
    line's ``time`` (``--realtime``). 1 if rejected, else 0."""
    if not line:
        return 0
    problem = _apply_line(agent, reader, line, where, write, now)
    if problem is None:
        return 0
    err(f"{where}: error: {problem}; line skipped")
    return 1


def run_realtime(
    agent: Agent,
    fd: int,
    out: IO[str],
    err: Callable[[str], None],
    source: str = "<stdin>",
    ack: bool = False,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """The same protocol driven by the wall clock: each line happens when it
    arrives (its ``time`` field, if any, is ignored) and timers run out in
    real time between lines. Reads the file descriptor ``fd`` directly, so
    that no line waits in a buffer while the agent sleeps."""
    reader = PerceptReader(agent, err)
    origin = clock()
    rejected = 0
    number = 0
    pending = b""

    def write(outputs: list[CycleOutput]) -> None:
        for o in outputs:
            out.write(json_line(o))
        out.flush()

    while True:
        due = agent.next_timer() if agent.started else None
        timeout = None if due is None else max(0.0, due - (clock() - origin))
        ready, _, _ = select.select([fd], [], [], timeout)
        if not ready:
            write(agent.advance(clock() - origin))
            continue
        chunk = os.read(fd, 65536)
        if not chunk:
            break
        pending += chunk
        *lines, pending = pending.split(b"\n")
        for raw in lines:
            number += 1
            line = raw.decode("utf-8", "replace").strip()
            now = clock() - origin
            rejected += take_line(agent, reader, line, f"{source}:{number}", write, err, now)
            if ack:
                out.write(json.dumps({"ack": number}) + "\n")
                out.flush()
    return rejected


def _apply_line(agent, reader, line, where, write, now: float | None = None) -> str | None:
    if len(line) > MAX_LINE:
        return f"a line of {len(line)} characters: the limit is {MAX_LINE}"
    if line.count("[") + line.count("{") > MAX_TERM_DEPTH and json_nesting(line) > MAX_TERM_DEPTH:
        return f"the JSON nests more than {MAX_TERM_DEPTH} deep"
    try:
        update = json.loads(line)
    except json.JSONDecodeError as e:
        return f"not a JSON object ({e.msg})"
    except ValueError:  # (an integer past Python's 4,300 digits)
        return f"a number of more than {MAX_INT_DIGITS} digits"
    except RecursionError:
        return f"the JSON nests more than {MAX_TERM_DEPTH} deep"
    if not isinstance(update, dict):
        return "not a JSON object"
    if not _KEYS.issuperset(update):
        unknown = sorted(set(update) - _KEYS)[0]
        return f"unknown field {unknown!r} (expected time, percepts, add, remove)"
    if now is not None:
        update["time"] = max(now, agent.now)
    time = update.get("time")
    if not isinstance(time, (int, float)) or isinstance(time, bool):
        return 'every update needs a numeric "time"'
    if isinstance(time, float) and not math.isfinite(time):
        return f'"time" must be a finite number, not {time}'
    if agent.started and time < agent.now:  # before the first line, any time will do
        return f"time {time} is earlier than the clock ({agent.now})"
    if "percepts" in update and ("add" in update or "remove" in update):
        return 'an update has either "percepts" or "add"/"remove", not both'
    for key in ("percepts", "add", "remove"):
        if key in update and not isinstance(update[key], list):
            return f'"{key}" must be a list of facts'
    try:
        at = float(time)  # (a number: checked above)
    except OverflowError:  # (an integer too large for a float)
        return '"time" must be a finite number'
    if at == math.inf:
        return '"time" must be a finite number'

    if "percepts" in update:  # (the reader checked each fact: the agent need not)
        facts = reader.read(update["percepts"], where)
        write(agent.sense_facts(at, percepts=facts))
    elif "add" in update or "remove" in update:
        add = reader.read(update.get("add", []), where)
        remove = reader.read(update.get("remove", []), where)
        write(agent.sense_facts(at, add=add, remove=remove))
    elif not agent.started:
        write(agent.sense_facts(at, add=()))
    else:
        write(agent.advance(at))
    return None
