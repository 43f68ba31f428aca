"""Tasks and task-atomic procedures beyond the queue's ordering (which the
golden traces and property tests cover): goal-first, release as the call
leaves the stack, nested atomic calls, and the readable scheduler state."""

import sys

import pytest

from trlang.program import compile_source
from trlang.runtime.agent import Agent
from trlang.runtime.trace import Trace
from trlang.terms import format_term, parse_term

SOURCE = """
type arm = {left, right}
type table = {left_table, right_table}
resource arm | table
percept job(atom, arm, table), done(atom), inner(atom, arm)
action work(atom, arm), help(arm)

atomic proc do(T: atom, A: arm, P: table) {
    done(T)   ~> ()
    inner(T, B) ~> assist(B)
    true      ~> work(T, A)
}
atomic proc assist(B: arm) { true ~> help(B) }
proc worker(T: atom) {
    job(T, A, P) ~> do(T, A, P)
    true         ~> ()
}
"""


ENGINE = "fast"


@pytest.fixture(autouse=True, params=["fast", "reference"])
def engine(request, monkeypatch) -> str:
    """Every test here runs on both engines."""
    monkeypatch.setattr(sys.modules[__name__], "ENGINE", request.param)
    return request.param


def make(*tasks: str):
    trace = Trace(keep=True)
    errors: list = []
    program = compile_source(SOURCE, "tasks.tr")
    agent = Agent(
        program,
        tasks=[(t, ("worker", t)) for t in tasks],
        trace=trace,
        on_report=errors.append,
        engine=ENGINE,
    )
    return agent, trace, errors


def sense(agent: Agent, time: float, *facts: str) -> None:
    agent.sense(time, percepts=[parse_term(f) for f in facts])


def events(trace: Trace, kind: str) -> list[tuple]:
    return [(e["task"], tuple(e["resources"])) for e in trace.events if e["event"] == kind]


def test_goal_first_fires_without_acquiring() -> None:
    agent, trace, _ = make("a", "b")
    sense(agent, 0, "job(a, left, left_table)", "done(a)", "job(b, left, left_table)")
    assert events(trace, "acquire") == [("b", ("left", "left_table"))]
    assert [format_term(a) for a in agent.actions] == ["work(b, left)"]


def test_release_when_the_call_leaves_the_stack() -> None:
    agent, trace, _ = make("a")
    sense(agent, 0, "job(a, left, left_table)")
    sense(agent, 1, "job(a, left, left_table)", "done(a)")  # goal reached: still held
    assert agent.resources.holder == {"left": "a", "left_table": "a"}
    sense(agent, 2, "job(a, right, left_table)")  # the call's arguments changed
    assert events(trace, "release") == [("a", ("left", "left_table"))]
    assert agent.resources.holder == {"right": "a", "left_table": "a"}


def test_nested_atomic_call_uses_only_held_resources() -> None:
    agent, trace, errors = make("a", "b")
    sense(agent, 0, "job(a, left, left_table)", "inner(a, left)", "job(b, right, right_table)")
    assert [format_term(a) for a in agent.actions] == ["help(left)", "work(b, right)"]
    assert len(events(trace, "acquire")) == 2  # the nested call acquired nothing
    sense(agent, 1, "job(a, left, left_table)", "inner(a, right)", "job(b, right, right_table)")
    assert [t.name for t in agent.tasks] == ["b"]
    assert "assist(right) uses right" in errors[0].message
    assert agent.resources.holder == {"right": "b", "right_table": "b"}


def test_scheduler_state_is_readable() -> None:
    agent, _, _ = make("a", "b")
    sense(agent, 0, "job(a, left, left_table)", "job(b, left, right_table)")
    text = agent.describe_tasks()
    assert "task a (running): worker(a)" in text
    assert "do(a, left, left_table): rule 3 (line 11)  holds left, left_table" in text
    assert "task b (waiting): worker(b)" in text
    assert "1. b waits for left, right_table" in text


def test_a_task_whose_own_call_is_atomic_acquires_for_its_whole_life() -> None:
    # (the root call is on the task's stack: it is admitted as any atomic call
    # is, and holds its resources until the task ends)
    trace = Trace(keep=True)
    program = compile_source(SOURCE, "tasks.tr")
    agent = Agent(
        program,
        tasks=[("x", ("do", "x", "left", "left_table")), ("y", ("do", "y", "left", "right_table"))],
        trace=trace,
        engine=ENGINE,
    )
    sense(agent, 0)
    assert events(trace, "acquire") == [("x", ("left", "left_table"))]
    assert events(trace, "wait") == [("y", ("left", "right_table"))]
    assert [format_term(a) for a in agent.actions] == ["work(x, left)"]
    sense(agent, 1, "done(x)")  # x's goal holds, but its call stays on its stack
    assert agent.resources.holder == {"left": "x", "left_table": "x"}
    agent.kill_task("x")
    sense(agent, 2)
    assert events(trace, "acquire")[-1] == ("y", ("left", "right_table"))
    assert [format_term(a) for a in agent.actions] == ["work(y, left)"]
