"""Trace events: every rule firing, action change, belief change and
scheduling decision, as JSON-ready dicts (``--trace FILE`` writes one a line).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import IO

Event = dict

#: the event kinds, in LANGUAGE.md section 7
EVENTS = (
    "fired",
    "refired",
    "continued",
    "start",
    "stop",
    "remember",
    "forget",
    "acquire",
    "wait",
    "release",
    "task_start",
    "task_end",
    "log",
)


class Trace:
    """Collects events; listeners (a file writer, the REPL) see each one."""

    def __init__(self, keep: bool = False, continued: bool = False) -> None:
        self.keep = keep
        self.continued = continued  # `continued` events are optional: off by default
        self.events: list[Event] = []
        self.listeners: list[Callable[[Event], None]] = []

    @property
    def active(self) -> bool:
        return self.keep or bool(self.listeners)

    def emit(self, event: Event) -> None:
        if self.keep:
            self.events.append(event)
        for listener in self.listeners:
            listener(event)


def json_writer(stream: IO[str]) -> Callable[[Event], None]:
    def write(event: Event) -> None:
        stream.write(json.dumps(event) + "\n")

    return write
