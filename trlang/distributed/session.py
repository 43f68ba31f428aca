"""Opening a Zenoh session for a node or a coordinator, and the inbox its
subscriptions fill.

Sessions are peers (no router): multicast scouting is off, so a run only
meets the peers it is told about (``--connect``) and those they gossip;
every message of a run then goes directly between the two processes it
links. Zenoh calls subscribers on its own threads; they only put the sample
in an ``Inbox``, which the node's one thread reads in order.
"""

from __future__ import annotations

import json
import queue
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from trlang.errors import TRError


class SessionError(TRError):
    """A Zenoh session that cannot open (a bad endpoint, a port in use)."""


_opened = False


def opened_here() -> bool:
    """Whether this process has opened a Zenoh session (then it must not fork
    nodes: Zenoh's threads would not be in the child)."""
    return _opened


def open_session(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> zenoh.Session:
    """A peer session listening on ``listen`` and connecting to ``connect``
    (Zenoh endpoints such as ``tcp/127.0.0.1:7447``)."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(list(listen) or ["tcp/127.0.0.1:0"]))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        # Keep trying while the peer starts up, rather than failing at once.
        config.insert_json5("connect/timeout_ms", "-1")
    global _opened
    _opened = True
    try:
        return zenoh.open(config)
    except zenoh.ZError as e:
        where = ", ".join([*listen, *connect]) or "the loopback"
        raise SessionError(f"cannot open a Zenoh session on {where}: {e}") from None


@dataclass(frozen=True)
class Received:
    """One thing a subscription saw: a sample's key and payload, a delete of
    the key, or a liveliness token appearing (``alive``) or vanishing (``gone``)."""

    kind: str  # "sample", "deleted" (a Zenoh delete on the key), "alive" or "gone"
    key: str
    payload: bytes = b""


class Inbox:
    """A thread-safe queue of ``Received``, filled by Zenoh's callbacks."""

    def __init__(self) -> None:
        self._queue: queue.Queue[Received] = queue.Queue()
        self._keep: list[Any] = []  # the subscribers, alive as long as the inbox

    def subscribe(self, session: zenoh.Session, key: str) -> None:
        """Put every sample published on ``key`` here."""

        def take(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            if sample.kind == zenoh.SampleKind.DELETE:
                self._queue.put(Received("deleted", key))
            else:
                self._queue.put(Received("sample", key, sample.payload.to_bytes()))

        self._keep.append(session.declare_subscriber(key, take))

    def watch(self, session: zenoh.Session, key: str) -> None:
        """Put every liveliness token matching ``key`` here as it comes and goes
        (those already there come at once)."""

        def take(sample: zenoh.Sample) -> None:
            kind = "alive" if sample.kind == zenoh.SampleKind.PUT else "gone"
            self._queue.put(Received(kind, str(sample.key_expr)))

        self._keep.append(session.liveliness().declare_subscriber(key, take, history=True))

    def get(self, timeout: float | None) -> Received | None:
        """The next thing received, or ``None`` after ``timeout`` seconds."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None


def publisher(session: zenoh.Session, key: str) -> zenoh.Publisher:
    """A reliable publisher that waits rather than drops when the link is busy."""
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
        express=True,  # (one message a step: sent at once, not batched with the next)
    )


def has_subscriber(pub: zenoh.Publisher) -> bool:
    """Whether some subscriber matches ``pub`` (Zenoh's stub says ``matching_status``
    is a bool; it is a ``MatchingStatus`` with a ``matching`` field)."""
    status: object = pub.matching_status
    return bool(getattr(status, "matching", status))
