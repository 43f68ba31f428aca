"""The robot's messages across processes (``trlang.distributed.values``):
what is sent decodes to an equal value of the same types, in bytes that do
not depend on a set's order, and a payload that is not one is refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from robot.belief import Sighting
from robot.camera import CameraSpec
from robot.controller import ArmReport
from robot.pybullet_distributed import WIRE
from robot.world import CameraCommand, Frame, GripperCommand, JointCommand
from trlang.distributed.values import ValueWire
from trlang.distributed.wire import WireError
from trlang.terms import String


def frame(image: bool = True) -> Frame:
    rng = np.random.default_rng(7)
    return Frame(
        arm="left",
        time=12.350000000000001,
        image=rng.integers(0, 256, (24, 32, 3), dtype=np.uint8) if image else None,
        joints=(0.1, -0.7853981633974483, 0.0, -2.356, 0.0, 1.5707963267948966, 0.785),
        fingers=(0.04, 0.039999),
        finger_forces=(0.0, -1.5e-9),
        joint_torques=(0.0,) * 7,
        wrist_force=(0.25, -0.0, 9.81),
        spec=CameraSpec(160, 120) if image else None,
        depth=rng.random((24, 32), dtype=np.float32) if image else None,
    )


def report() -> ArmReport:
    blocks = (Sighting("a", 0.5, 0.2, 0.725, 12.5, 3), Sighting("b", 0.5, 0.3, 0.775, 0.0, 1))
    return ArmReport(
        "right",
        blocks,
        (0.45, -0.3, 0.9),
        1.2,
        False,
        0.0,
        ("putdown", 0.5, -0.3, 0.74, 0.25),
        "busy",
        (0.0,) * 7,
        True,
        False,
        np.zeros((4, 5), dtype=np.float64),
    )


def roundtrip(items: frozenset) -> frozenset:
    step, back = WIRE.decode_items(WIRE.encode_items(3, items, "a test"))
    assert step == 3
    return back


def test_a_frame_crosses_with_its_images_exactly() -> None:
    sent = frame()
    (got,) = roundtrip(frozenset({sent}))
    assert type(got) is Frame and got is not sent
    for name in ("arm", "time", "joints", "fingers", "finger_forces", "wrist_force", "spec"):
        assert getattr(got, name) == getattr(sent, name), name
    assert got.image.dtype == np.uint8 and np.array_equal(got.image, sent.image)
    assert got.depth.dtype == np.float32 and np.array_equal(got.depth, sent.depth)
    assert got.image.flags.writeable  # (a copy, not a view of the message)
    (blind,) = roundtrip(frozenset({frame(image=False)}))
    assert blind.image is None and blind.depth is None and blind.spec is None


def test_reports_goals_and_commands_cross_equal() -> None:
    sent = report()
    (got,) = roundtrip(frozenset({sent}))
    assert got == sent and type(got.blocks[0]) is Sighting and type(got.goal) is tuple
    assert np.array_equal(got.depth, sent.depth)
    commands = frozenset(
        {
            JointCommand("left", (0.1, 0.2)),
            GripperCommand("left", True),
            CameraCommand("left", CameraSpec(320, 240)),
            CameraCommand("right", None),
        }
    )
    assert roundtrip(commands) == commands
    goals = frozenset({("look", 0.5, -0.25), ("home",), ("pickup", 0.5, 0.1, 0.725)})
    assert roundtrip(goals) == goals


def test_the_bytes_do_not_depend_on_the_order_of_a_set() -> None:
    items = [("look", float(i), -0.5) for i in range(20)]
    forward = WIRE.encode_items(1, frozenset(items), "x")
    backward = WIRE.encode_items(1, set(reversed(items)), "x")
    assert forward == backward


values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=False)
    | st.sampled_from([math.inf, -math.inf])
    | st.text(max_size=8)
    | st.text(max_size=4).map(String),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.lists(inner, max_size=4).map(tuple)
        | st.frozensets(st.integers(-5, 5) | st.text(max_size=3), max_size=4)
        | st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=12,
)


@given(values)
def test_any_value_of_the_kinds_crosses_equal_and_of_its_type(value: object) -> None:
    wire = ValueWire([])
    back = wire.read(json.loads(json.dumps(wire.value(value))))
    assert _same(back, value)


def _same(a: object, b: object) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


def test_nan_and_numpy_scalars_are_sent_as_numbers() -> None:
    wire = ValueWire([])
    assert math.isnan(wire.read(wire.value(math.nan)))
    assert wire.read(wire.value(np.float64(0.1))) == 0.1
    got = wire.read(wire.value((np.int64(3), np.bool_(True))))
    assert got == (3, True) and type(got[0]) is int and type(got[1]) is bool


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"\xff", "not UTF-8"),
        (b'{"step": 1}', 'expected {"step": INT, "values": [VALUE, ...]}'),
        (b'{"step": 1, "values": [{"class": "Popen", "fields": {}}]}', "not a class this wire"),
        (
            b'{"step": 1, "values": [{"class": "GripperCommand", "fields": {"arm": "left"}}]}',
            "a GripperCommand has the fields arm, closed",
        ),
        (b'{"step": 1, "values": [{"array": "!!", "dtype": "<u1", "shape": [2]}]}', "not an array"),
        (
            b'{"step": 1, "values": [{"array": "AAA=", "dtype": "<u1", "shape": [5]}]}',
            "not an array",
        ),
        (
            b'{"step": 1, "values": [{"array": "AA==", "dtype": "|O", "shape": [1]}]}',
            "not an array",
        ),
        (b'{"step": 1, "values": [{"float": "1e999"}]}', "not a float"),
        (b'{"step": 1, "values": [{"what": 1}]}', "not a value"),
    ],
)
def test_a_message_that_is_not_one_says_why(payload: bytes, why: str) -> None:
    with pytest.raises(WireError) as e:
        WIRE.decode_items(payload)
    assert why in str(e.value)


def test_a_value_of_another_kind_cannot_be_sent() -> None:
    with pytest.raises(WireError, match=r"a test: .*\(a object\) cannot be sent"):
        WIRE.encode_items(1, frozenset({object()}), "a test")
    with pytest.raises(WireError, match="an array of <U1 cannot be sent"):
        WIRE.value(np.array(["a"]))
