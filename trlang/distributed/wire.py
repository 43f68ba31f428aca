"""What crosses the wire: the Zenoh key of each connection and the JSON of
each message (docs/distributed.md lists them).

Sensing and task parameters are sets of ground terms, sent as their
canonical texts (``format_term``), sorted so that the bytes are
deterministic, and read back with the fast term reader; every other message
is a small JSON object. A message that does not decode raises
``WireError`` saying why, for the receiver to report and drop.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from typing import Any

from trlang.errors import TermSyntaxError, TRError
from trlang.terms import String, format_term, parse_term

PREFIX = "trlang"
"""The first part of every key: ``trlang/<run>/...``."""


class WireError(TRError):
    """A message that does not decode, or a value that cannot be sent."""


class Keys:
    """The key expressions of one run, ``trlang/<run>/...``."""

    def __init__(self, run: str) -> None:
        if not run or any(c in run for c in "/*$?#") or run != run.strip():
            raise WireError(
                f"a run name is one Zenoh key chunk (no '/', '*', '$', '?', '#'): {run!r}"
            )
        self.run = run
        self.root = f"{PREFIX}/{run}"

    def sensing(self, lower: str, upper: str) -> str:
        """phi_{lower,upper}: the lower node's observations for ``upper``."""
        return f"{self.root}/{lower}/sensing/{upper}"

    def task_parameters(self, upper: str, lower: str) -> str:
        """psi_{upper,lower}: the upper node's task parameters for ``lower``."""
        return f"{self.root}/{upper}/task_parameters/{lower}"

    def status(self, node: str) -> str:
        """What a node says after each of its updates (and as a heartbeat)."""
        return f"{self.root}/{node}/status"

    def final(self, node: str) -> str:
        """What a node says once, when the run stops."""
        return f"{self.root}/{node}/final"

    def state(self, node: str) -> str:
        """The queryable that says what a node is doing now (for fault reports)."""
        return f"{self.root}/{node}/state"

    def alive(self, node: str) -> str:
        """A node's liveliness token: it vanishes when the node's process does."""
        return f"{self.root}/{node}/alive"

    def all_alive(self) -> str:
        return f"{self.root}/*/alive"

    def all_status(self) -> str:
        return f"{self.root}/*/status"

    def all_final(self) -> str:
        return f"{self.root}/*/final"

    def control(self) -> str:
        """The coordinator's steps: ``{"go": k}``, ``{"stop": k}``, ``{"abort": why}``."""
        return f"{self.root}/control"

    def node_of(self, key: str) -> str:
        """The node named in a key of this run (its third chunk)."""
        parts = str(key).split("/")
        return parts[2] if len(parts) > 2 else "?"


COORDINATOR = "coordinator"
"""The liveliness name of the coordinator (no node may take it)."""


def encode_items(step: int, items: Iterable[object], what: str) -> bytes:
    """A set of terms for step ``step``: ``{"step": k, "items": [TEXT, ...]}``."""
    texts = []
    for item in items:
        if not _is_sendable(item):
            raise WireError(f"{what}: {item!r} is not a ground term, so it cannot be sent")
        texts.append(format_term(item))
    texts.sort()
    return encode({"step": step, "items": texts})


def decode_items(payload: bytes) -> tuple[int, frozenset[object]]:
    """The step and the set of terms of an ``encode_items`` message."""
    message = decode(payload)
    step = message.get("step")
    items = message.get("items")
    if type(step) is not int or not isinstance(items, list):
        raise WireError('expected {"step": INT, "items": [TERM, ...]}')
    terms = []
    for text in items:
        if not isinstance(text, str):
            raise WireError(f"an item must be a term's text, not {text!r}")
        try:
            terms.append(parse_term(text))
        except TermSyntaxError as e:
            raise WireError(f"item {text!r} does not parse ({e})") from None
    return step, frozenset(terms)


class TermWire:
    """The wire of a hierarchy whose connections carry sets of terms (the
    default): ``encode_items`` and ``decode_items``. A plan whose nodes send
    other values gives its own (``trlang.distributed.values.ValueWire``)."""

    def encode_items(self, step: int, items: Iterable[object], what: str) -> bytes:
        return encode_items(step, items, what)

    def decode_items(self, payload: bytes) -> tuple[int, frozenset[object]]:
        return decode_items(payload)


TERMS = TermWire()


def encode(message: dict[str, Any]) -> bytes:
    """A JSON object as UTF-8 bytes."""
    try:
        return json.dumps(message, allow_nan=False).encode("utf-8")
    except (TypeError, ValueError) as e:
        raise WireError(f"cannot send {message!r}: {e}") from None


def decode(payload: bytes) -> dict[str, Any]:
    """A JSON object from UTF-8 bytes, or ``WireError``."""
    try:
        message = json.loads(payload.decode("utf-8"))
    except UnicodeDecodeError:
        raise WireError("not UTF-8") from None
    except (json.JSONDecodeError, ValueError, RecursionError) as e:
        raise WireError(f"not JSON ({e})") from None
    if not isinstance(message, dict):
        raise WireError("not a JSON object")
    return message


def _is_sendable(t: object) -> bool:
    tt = type(t)
    if tt is str or tt is int or tt is String:
        return True
    if tt is float:
        return math.isfinite(t)  # type: ignore[arg-type]
    if tt is tuple:
        return bool(t) and type(t[0]) is str and all(_is_sendable(a) for a in t[1:])  # type: ignore[index]
    return False
