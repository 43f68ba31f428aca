"""Golden-file tests of rule firing: each example program with its percept
script gives exactly the reviewed action lines, trace and error output."""

import pytest

from tests.golden_cases import GOLDEN, cases, run_case


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", cases())
def test_golden(name: str, engine: str) -> None:
    actions, trace, errors = run_case(name, engine)
    assert actions == (GOLDEN / f"{name}.actions.jsonl").read_text(encoding="utf-8")
    assert trace == (GOLDEN / f"{name}.trace.jsonl").read_text(encoding="utf-8")
    assert errors == (GOLDEN / f"{name}.stderr.txt").read_text(encoding="utf-8")


def test_every_program_with_a_script_has_golden_files() -> None:
    assert cases(), "no golden cases found"
    for name in cases():
        assert (GOLDEN / f"{name}.actions.jsonl").exists(), name


def test_golden_traces_use_only_the_documented_events() -> None:
    import json

    from trlang.runtime.trace import EVENTS

    for name in cases():
        for line in (GOLDEN / f"{name}.trace.jsonl").read_text(encoding="utf-8").splitlines():
            event = json.loads(line)
            assert event["event"] in EVENTS, (name, event)
            assert {"cycle", "time", "event"} <= set(event)
