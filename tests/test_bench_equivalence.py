"""The py_trees benchmark compares like with like (issue 9): at a small size,
the TR programs and the py_trees trees of bench/ decide the same actions at
every decision, in process and through the agent protocol."""

from __future__ import annotations

import io
import json

import pytest

from bench.bench_floor import replay_floor
from bench.bench_protocol import script_lines
from bench.bench_pytrees import (
    PROGRAM_FILES,
    SOURCES,
    compile_behaviour,
    lockstep,
    program_path,
    replay_bt,
    replay_tr,
)
from bench.pytrees_agent import PyTreesAgent, run
from trlang.program import load_program
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol


@pytest.mark.parametrize("kind, n", [("seeker", 5), ("seeker", 12), ("tower", 5), ("tower", 7)])
@pytest.mark.parametrize("seed", [1, 2])
def test_same_actions_every_decision(kind, n, seed):
    program = compile_behaviour(kind, n)
    # lockstep asserts the actions, start and stop of every decision
    initial, updates, decided = lockstep(kind, n, 250, seed=seed, program=program)
    assert len(updates) == 250
    # the runs exercise the behaviour, not one rule
    assert len({a for acts in decided for a in acts}) >= (4 if kind == "seeker" else n + 2)
    # the timed replays decide the same again (incremental and full evaluation)
    assert replay_tr(program, initial, updates)[1] == decided
    assert replay_tr(program, initial, updates, incremental=False)[1] == decided
    assert replay_bt(kind, n, initial, updates)[1] == decided


def test_tower_is_built_and_rebuilt():
    """The tower builder reaches its goal again and again despite the person."""
    initial, updates, decided = lockstep("tower", 5, 600, seed=3)
    done = sum(
        1 for prev, acts in zip([None] + decided, decided, strict=False) if not acts and prev
    )
    assert done >= 3


@pytest.mark.parametrize("kind, n", [("seeker", 5), ("tower", 5)])
def test_same_protocol_output(kind, n):
    """Both agents write the same action lines from the same JSON lines."""
    initial, updates, _ = lockstep(kind, n, 300, seed=1)
    lines = [line + "\n" for line in script_lines(initial, updates)]
    tr_out, bt_out = io.StringIO(), io.StringIO()
    errors = []
    assert run_protocol(Agent(compile_behaviour(kind, n)), lines, tr_out, errors.append) == 0
    assert not errors
    run(PyTreesAgent(kind, n), lines, bt_out)

    def fields(text):
        return [
            (r["time"], r["start"], r["stop"], r["actions"])
            for r in map(json.loads, text.splitlines())
        ]

    assert fields(tr_out.getvalue()) == fields(bt_out.getvalue())
    assert len(fields(tr_out.getvalue())) > 100


@pytest.mark.parametrize("kind, n", sorted(PROGRAM_FILES))
def test_checked_in_programs_are_current(kind, n):
    path = program_path(kind, n)
    assert path.read_text(encoding="utf-8") == SOURCES[kind](n)
    program = load_program(path)
    # Nilsson's make_tower and make_clear end without a `true` rule, as he wrote them
    assert len(program.warnings) == (2 if kind == "tower" else 0)


@pytest.mark.parametrize("n, seed", [(5, 1), (7, 2)])
def test_the_tower_builder_written_by_hand_decides_as_the_program(n, seed):
    # (bench/bench_floor.py: the floor it measures is of the same behaviour)
    program = compile_behaviour("tower", n)
    initial, updates, decided = lockstep("tower", n, 250, seed=seed, program=program)
    assert replay_floor(program, n, initial, updates)[1] == decided
