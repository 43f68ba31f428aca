"""Sending Python values between nodes: the robot's frames, reports, goals
and commands, which are not terms (docs/distributed.md, "What crosses the
wire").

A ``ValueWire`` encodes a step's set of values as one JSON object,
``{"step": k, "values": [V, ...]}``, each value tagged so that it decodes to
a value equal to the one sent, of the same type:

- ``null``, ``true``/``false``, integers and strings as themselves; a float
  as a JSON number (its shortest round-trip text, so exactly), or
  ``{"float": "inf"}`` (``"-inf"``, ``"nan"``);
- a tuple ``{"tuple": [...]}``, a list ``[...]``, a frozenset or set
  ``{"set": [...]}`` (its members sorted by their encoding, so that the
  bytes are the same in every run), a dict ``{"dict": [[K, V], ...]}``;
- a term's string (``trlang.terms.String``) ``{"string": "..."}``;
- a NumPy array ``{"array": BASE64, "dtype": "uint8", "shape": [240, 320, 3]}``
  (its bytes, C order), a NumPy scalar as the Python number it holds;
- an instance of a dataclass the wire was made with (and only those: a
  payload cannot make any other object) ``{"class": "Frame", "fields":
  {NAME: V, ...}}``.

A message that does not decode raises ``WireError`` saying why, for the
receiver to report and drop, as for terms.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
from collections.abc import Iterable
from typing import Any

from trlang.distributed.wire import WireError, decode, encode

_FLOATS = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


class ValueWire:
    """Encodes and decodes sets of values made of ``classes`` (dataclasses)."""

    def __init__(self, classes: Iterable[type]) -> None:
        self.classes: dict[str, type] = {}
        for cls in classes:
            if not dataclasses.is_dataclass(cls):
                raise TypeError(f"{cls.__name__} is not a dataclass")
            if cls.__name__ in self.classes:
                raise TypeError(f"two classes named {cls.__name__}")
            self.classes[cls.__name__] = cls
        self._fields = {
            name: tuple(f.name for f in dataclasses.fields(cls))
            for name, cls in self.classes.items()
        }

    # -- the messages ---------------------------------------------------------------

    def encode_items(self, step: int, items: Iterable[object], what: str) -> bytes:
        """A set of values for step ``step``: ``{"step": k, "values": [V, ...]}``."""
        try:
            values = sorted((self.value(v) for v in items), key=_order)
        except WireError as e:
            raise WireError(f"{what}: {e}") from None
        return encode({"step": step, "values": values})

    def decode_items(self, payload: bytes) -> tuple[int, frozenset[object]]:
        message = decode(payload)
        step, values = message.get("step"), message.get("values")
        if type(step) is not int or not isinstance(values, list):
            raise WireError('expected {"step": INT, "values": [VALUE, ...]}')
        return step, frozenset(self.read(v) for v in values)

    # -- one value ------------------------------------------------------------------

    def value(self, v: Any) -> Any:
        """The JSON of ``v`` (see the module's docstring), or ``WireError``."""
        t = type(v)
        if v is None or t is bool or t is int or t is str:
            return v
        if t is float:
            return v if math.isfinite(v) else {"float": repr(v)}
        if t is tuple:
            return {"tuple": [self.value(x) for x in v]}
        if t is list:
            return [self.value(x) for x in v]
        if t is frozenset or t is set:
            return {"set": sorted((self.value(x) for x in v), key=_order)}
        if t is dict:
            return {"dict": [[self.value(k), self.value(x)] for k, x in v.items()]}
        name = t.__name__
        if name == "String" and t.__module__ == "trlang.terms":
            return {"string": v.value}
        if self.classes.get(name) is t:
            return {
                "class": name,
                "fields": {f: self.value(getattr(v, f)) for f in self._fields[name]},
            }
        if t.__module__ == "numpy":
            return _numpy(v, self)
        raise WireError(f"{v!r:.80} (a {name}) cannot be sent")

    def read(self, j: Any) -> Any:
        """The value of a JSON made by ``value``, or ``WireError``."""
        if j is None or type(j) in (bool, int, float, str):
            return j
        if isinstance(j, list):
            return [self.read(x) for x in j]
        if not isinstance(j, dict) or len(j) not in (1, 2, 3):
            raise WireError(f"not a value: {j!r:.80}")
        if "tuple" in j:
            return tuple(self.read(x) for x in _list(j["tuple"]))
        if "set" in j:
            return frozenset(self.read(x) for x in _list(j["set"]))
        if "dict" in j:
            pairs = _list(j["dict"])
            if not all(isinstance(p, list) and len(p) == 2 for p in pairs):
                raise WireError("a dict is a list of [key, value] pairs")
            return {self.read(k): self.read(x) for k, x in pairs}
        if "float" in j:
            if j["float"] not in _FLOATS:
                raise WireError(f"not a float: {j['float']!r:.40}")
            return _FLOATS[j["float"]]
        if "string" in j:
            from trlang.terms import String

            if not isinstance(j["string"], str):
                raise WireError("a string's value is text")
            return String(j["string"])
        if "array" in j:
            return _array(j)
        if "class" in j:
            return self._instance(j)
        raise WireError(f"not a value: {j!r:.80}")

    def _instance(self, j: dict) -> Any:
        name, fields = j.get("class"), j.get("fields")
        if not isinstance(name, str) or name not in self.classes:
            raise WireError(f"not a class this wire carries: {name!r:.40}")
        cls = self.classes[name]
        if not isinstance(fields, dict) or set(fields) != set(self._fields[name]):
            raise WireError(f"a {name} has the fields {', '.join(self._fields[name])}")
        try:
            return cls(**{f: self.read(x) for f, x in fields.items()})
        except TypeError as e:
            raise WireError(f"cannot make a {name}: {e}") from None


def _order(j: Any) -> str:
    return json.dumps(j, sort_keys=True)


def _list(j: Any) -> list:
    if not isinstance(j, list):
        raise WireError(f"expected a list, not {j!r:.40}")
    return j


def _numpy(v: Any, wire: ValueWire) -> Any:
    import numpy as np

    if isinstance(v, np.ndarray):
        if v.dtype.kind not in "biuf":
            raise WireError(f"an array of {v.dtype} cannot be sent")
        data = np.ascontiguousarray(v)
        return {
            "array": base64.b64encode(data.tobytes()).decode("ascii"),
            "dtype": data.dtype.str,
            "shape": list(data.shape),
        }
    if isinstance(v, np.generic):  # a NumPy scalar: the Python number it holds
        return wire.value(v.item())
    raise WireError(f"a {type(v).__name__} cannot be sent")


def _array(j: dict) -> Any:
    import numpy as np

    try:
        dtype = np.dtype(j["dtype"])
        shape = tuple(int(n) for n in _list(j["shape"]))
        data = base64.b64decode(j["array"], validate=True)
        if dtype.kind not in "biuf":
            raise ValueError(f"dtype {dtype}")
        array = np.frombuffer(data, dtype=dtype).reshape(shape)
    except (KeyError, TypeError, ValueError) as e:
        raise WireError(f"not an array ({e})") from None
    return array.copy()  # (writable, and its own memory, as the sender's was)
