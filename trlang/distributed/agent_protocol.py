"""The agent protocol of LANGUAGE.md section 6 over Zenoh (``trc run PROGRAM --zenoh KEY``).

Each sample published on ``KEY/percepts`` is a line of the protocol (a
sample holding several lines, one per line), applied by the protocol's own
code (``trlang.runtime.protocol.take_line``), so a bad line is reported and
skipped exactly as on standard input; every output object (``--ack``'s
``{"ack": N}`` included) is published on ``KEY/actions`` as its JSON text,
the same text as the output line without its newline. A Zenoh delete on
``KEY/percepts`` ends the input, as the end of a file does. With
``realtime`` the wall clock replaces the lines' times and timers run out
between samples, as with ``--realtime``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import zenoh

from trlang.distributed.session import Inbox, publisher
from trlang.runtime.agent import Agent, CycleOutput
from trlang.runtime.protocol import PerceptReader, json_line, take_line


def serve_agent(
    agent: Agent,
    session: zenoh.Session,
    key: str,
    err: Callable[[str], None],
    *,
    ack: bool = False,
    realtime: bool = False,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Drive ``agent`` from ``KEY/percepts`` until a delete there; outputs on
    ``KEY/actions``. Returns the number of lines rejected."""
    inbox = Inbox()
    inbox.subscribe(session, f"{key}/percepts")
    actions = publisher(session, f"{key}/actions")
    reader = PerceptReader(agent, err)
    origin = clock()
    rejected = number = 0

    def write(outputs: list[CycleOutput]) -> None:
        for o in outputs:
            actions.put(json_line(o).rstrip("\n"))

    while True:
        wait = 0.5  # (a Ctrl-C is seen at least this often)
        due = agent.next_timer() if realtime and agent.started else None
        if due is not None:
            wait = min(wait, max(0.0, due - (clock() - origin)))
        received = inbox.get(timeout=wait)
        if received is None:
            if due is not None and clock() - origin >= due:
                write(agent.advance(clock() - origin))
            continue
        if received.kind == "deleted":
            return rejected
        text = received.payload.decode("utf-8", "replace")
        lines = text.split("\n")
        if len(lines) > 1 and lines[-1] == "":
            lines.pop()  # (a sample that ends its line with a newline)
        for line in lines:
            number += 1
            now = clock() - origin if realtime else None
            where = f"{key}/percepts:{number}"
            rejected += take_line(agent, reader, line.strip(), where, write, err, now)
            if ack:
                actions.put(json.dumps({"ack": number}))
