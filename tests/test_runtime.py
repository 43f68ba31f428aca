"""The agent cycle: fired / refired / continued, the continuation forms,
timers in virtual time, updates, tasks that end with an error while others go
on, and when cycles happen."""

import json
import math
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trlang.errors import Report
from trlang.program import compile_source
from trlang.runtime.agent import Agent, CycleOutput
from trlang.runtime.protocol import json_line
from trlang.runtime.trace import Trace
from trlang.terms import format_term, parse_term

ENGINE = "fast"


@pytest.fixture(autouse=True, params=["fast", "reference"])
def engine(request, monkeypatch) -> str:
    """Every test here runs on both engines."""
    monkeypatch.setattr(sys.modules[__name__], "ENGINE", request.param)
    return request.param


def make(source: str, tasks=None) -> tuple[Agent, Trace, list[Report]]:
    trace = Trace(keep=True, continued=True)
    errors: list[Report] = []
    program = compile_source(source, "t.tr")
    agent = Agent(program, tasks=tasks, trace=trace, on_report=errors.append, engine=ENGINE)
    return agent, trace, errors


def sense(agent: Agent, time: float, *facts: str):
    return agent.sense(time, percepts=[parse_term(f) for f in facts])


def actions(agent: Agent) -> list[str]:
    return [format_term(a) for a in agent.actions]


def rule_events(trace: Trace) -> list[tuple[str, int]]:
    return [
        (e["event"], e["rule"])
        for e in trace.events
        if e["event"] in ("fired", "refired", "continued")
    ]


SEEK = """
type dir = {left, centre, right}
percept see(dir), holding
action move(num), turn(dir)
proc seek {
    holding     ~> ()
    see(centre) ~> move(4)
    see(D)      ~> turn(D)
    true        ~> turn(left)
}
task main = seek
"""


def test_fired_refired_continued() -> None:
    agent, trace, _ = make(SEEK)
    sense(agent, 0, "see(left)")
    sense(agent, 1, "see(left)", "holding")
    sense(agent, 2, "see(right)")
    sense(agent, 3, "see(left)")
    sense(agent, 4, "see(left)", "see(right)")  # same rule, same first proof: continues
    assert rule_events(trace) == [
        ("fired", 3),
        ("fired", 1),
        ("fired", 3),
        ("refired", 3),
        ("continued", 3),
    ]


def test_start_and_stop_are_the_action_diff() -> None:
    agent, _, _ = make(SEEK)
    out = sense(agent, 0, "see(left)")
    assert [o.as_dict() for o in out] == [
        {"time": 0.0, "cycle": 1, "start": ["turn(left)"], "stop": [], "actions": ["turn(left)"]}
    ]
    out = sense(agent, 1, "see(centre)")
    assert (out[0].start, out[0].stop) == (["move(4)"], ["turn(left)"])
    assert sense(agent, 2, "see(centre)", "see(left)") == []  # no change, no line


def test_unchanged_percepts_cause_no_cycle() -> None:
    agent, _, _ = make(SEEK)
    sense(agent, 0, "see(left)", "see(right)")
    n = agent.cycle_no
    sense(agent, 1, "see(right)", "see(left)")  # same set in another order
    assert agent.cycle_no == n
    # ... and the earlier order is kept
    assert actions(agent) == ["turn(left)"]


def test_min_time_keeps_a_rule_until_its_timer_runs_out() -> None:
    agent, _, _ = make(
        """
percept bump
action back, go
proc p {
    bump min_time 2 ~> back
    true            ~> go
}
task t = p
"""
    )
    sense(agent, 0)
    sense(agent, 1, "bump")
    sense(agent, 1.5)
    assert actions(agent) == ["back"]
    assert agent.next_timer() == 3.0
    out = agent.advance(10)
    assert [(o.time, o.start) for o in out] == [(3.0, ["go"])]


def test_min_time_gives_way_to_an_earlier_rule() -> None:
    agent, _, _ = make(
        """
percept bump, stop_now
action back, go, halt
proc p {
    stop_now        ~> halt
    bump min_time 5 ~> back
    true            ~> go
}
task t = p
"""
    )
    sense(agent, 0, "bump")
    sense(agent, 1, "stop_now")
    assert actions(agent) == ["halt"]


def test_commit_while_holds_even_against_earlier_rules() -> None:
    agent, _, _ = make(
        """
percept urgent, busy, start_job
action job, alarm, idle
proc p {
    urgent                        ~> alarm
    start_job commit_while busy   ~> job
    true                          ~> idle
}
task t = p
"""
    )
    sense(agent, 0, "start_job", "busy")
    sense(agent, 1, "busy", "urgent")
    assert actions(agent) == ["job"]  # committed
    sense(agent, 2, "urgent")
    assert actions(agent) == ["alarm"]


@pytest.mark.parametrize(
    ("form", "at_1", "at_3"),
    [
        # committed for 2 s even against the earlier rule, then as `start_job ~> job`
        ("start_job commit_while min_time 2", "job", "alarm"),
        # `or_while min_time 2` is `min_time 2`: the earlier rule wins at once
        ("start_job or_while min_time 2", "alarm", "alarm"),
        ("start_job min_time 2", "alarm", "alarm"),
    ],
)
def test_the_forms_of_min_time_with_no_condition(form: str, at_1: str, at_3: str) -> None:
    agent, _, _ = make(
        f"""
percept urgent, start_job
action job, alarm, idle
proc p {{
    urgent       ~> alarm
    {form} ~> job
    true         ~> idle
}}
task t = p
"""
    )
    sense(agent, 0, "start_job")
    assert actions(agent) == ["job"]
    sense(agent, 1, "start_job", "urgent")
    assert actions(agent) == [at_1]
    agent.advance(2.5)  # (the min_time ran out at 2: still urgent)
    sense(agent, 3, "start_job", "urgent")
    assert actions(agent) == [at_3]
    sense(agent, 4)
    assert actions(agent) == ["idle"]


def test_or_while_continues_with_the_old_bindings() -> None:
    agent, trace, _ = make(
        """
type side = {left, right}
percept light(side), glow
action steer(side), fwd
proc p {
    light(S) or_while glow ~> steer(S)
    true                   ~> fwd
}
task t = p
"""
    )
    sense(agent, 0, "light(left)")
    sense(agent, 1, "glow", "light(right)")  # continues with S = left
    assert actions(agent) == ["steer(left)"]
    sense(agent, 2, "light(right)")  # light(left) and glow both gone: re-fired with S = right
    assert actions(agent) == ["steer(right)"]
    assert rule_events(trace) == [("fired", 1), ("continued", 1), ("refired", 1)]


def test_timed_sequence_repeats_and_runs_in_virtual_time() -> None:
    agent, _, _ = make(
        """
action a, b
proc p { true ~> [a : 2, b : 3] }
task t = p
"""
    )
    out = sense(agent, 0)
    out += agent.advance(11)
    assert [(o.time, o.actions) for o in out] == [
        (0.0, ["a"]),
        (2.0, ["b"]),
        (5.0, ["a"]),
        (7.0, ["b"]),
        (10.0, ["a"]),
    ]


def test_timed_sequence_stays_on_a_last_step_without_duration() -> None:
    agent, _, _ = make(
        """
action a, b, c
proc p { true ~> [a : 1, (b, c)] }
task t = p
"""
    )
    sense(agent, 0)
    out = agent.advance(100)
    assert [(o.time, o.actions) for o in out] == [(1.0, ["b", "c"])]
    assert agent.next_timer() is None


def test_updates_run_once_per_firing_and_cause_a_cycle() -> None:
    agent, trace, _ = make(
        """
percept ping(int)
belief seen(int)
action idle
proc p {
    ping(N) & not seen(N) ~> idle ++ remember(seen(N))
    true                  ~> idle
}
task t = p
"""
    )
    sense(agent, 0, "ping(1)")
    remembered = [e["fact"] for e in trace.events if e["event"] == "remember"]
    assert remembered == ["seen(1)"]
    assert agent.cycle_no == 2  # the remember caused a second cycle at time 0


def test_forget_removes_every_match() -> None:
    agent, _, _ = make(
        """
percept go
belief mark(int)
action idle
proc p {
    go & mark(_)  ~> idle ++ forget(mark(_))
    not mark(_) & not go ~> idle ++ remember(mark(1)), remember(mark(2))
    true ~> idle
}
task t = p
"""
    )
    sense(agent, 0)
    assert len(agent.store.beliefs) == 2
    sense(agent, 1, "go")
    assert agent.store.beliefs == {}


def test_task_with_no_rule_ends_with_an_error_and_others_go_on() -> None:
    agent, trace, errors = make(
        """
percept ok
action a, b
proc fragile(N: int) { ok ~> a }
proc steady { true ~> b }
task one = fragile(3)
task two = steady
"""
    )
    sense(agent, 0)
    assert actions(agent) == ["b"]
    assert [t.name for t in agent.tasks] == ["two"]
    # reported where it arose: the procedure with no rule, called at the root
    assert [(r.kind, r.task, r.call, r.message, str(r.span)) for r in errors] == [
        (
            "task_error",
            "one",
            "fragile(3)",
            "no rule of fragile applies: its guard does not hold for fragile(3)",
            "t.tr:4:1",
        )
    ]
    ends = [e for e in trace.events if e["event"] == "task_end"]
    assert ends[0]["task"] == "one" and "fragile(3)" in ends[0]["error"]


def test_runtime_error_ends_only_that_task() -> None:
    agent, _, errors = make(
        """
percept val(term)
action a, b
proc bad { val(X) & X > 1 ~> a
           true ~> a }
proc good { true ~> b }
task one = bad
task two = good
"""
    )
    sense(agent, 0, "val(x)")
    assert actions(agent) == ["b"]
    assert "not a number" in errors[0].message
    assert str(errors[0].span) == "t.tr:4:21"  # the comparison in the guard where it arose


def test_procedure_calls_descend_in_the_same_cycle_and_discard_below() -> None:
    agent, trace, _ = make(
        """
percept far, near(int)
action step(int), rest
proc outer {
    far      ~> inner(1)
    near(N)  ~> inner(N)
    true     ~> rest
}
proc inner(K: int) { true ~> step(K) }
task t = outer
"""
    )
    sense(agent, 0, "far")
    assert actions(agent) == ["step(1)"]
    sense(agent, 1, "near(1)")  # outer fires another rule: inner(1) is a new call
    assert actions(agent) == ["step(1)"]
    fired = [(e["proc"], e["args"]) for e in trace.events if e["event"] == "fired"]
    assert fired == [("outer", []), ("inner", ["1"]), ("outer", []), ("inner", ["1"])]


def test_start_task_and_kill_task_updates() -> None:
    agent, trace, _ = make(
        """
percept spawn, stop
action work(atom), idle
proc boss {
    spawn & not task(w, _) ~> idle ++ start_task(w, worker(w))
    stop & task(w, _)      ~> idle ++ kill_task(w)
    true                   ~> idle
}
proc worker(N: atom) { true ~> work(N) }
task main = boss
"""
    )
    sense(agent, 0, "spawn")
    assert actions(agent) == ["idle", "work(w)"]
    sense(agent, 1, "stop")
    assert actions(agent) == ["idle"]
    kinds = [e["event"] for e in trace.events if e["event"].startswith("task")]
    assert kinds == ["task_start", "task_start", "task_end"]


def test_first_line_starts_the_tasks_even_without_percepts() -> None:
    agent, _, _ = make(
        """
action hum
proc p { true ~> hum }
task t = p
"""
    )
    out = agent.sense(0.0, percepts=[])
    assert out[0].cycle == 1 and out[0].actions == ["hum"]


def test_same_inputs_same_trace() -> None:
    runs = []
    for _ in range(2):
        agent, trace, _ = make(SEEK)
        for t, facts in enumerate([["see(left)"], ["see(centre)"], [], ["holding"]]):
            sense(agent, t, *facts)
        runs.append(trace.events)
    assert runs[0] == runs[1]


def test_a_belief_stated_at_top_level_is_believed_at_the_start() -> None:
    agent, _, _ = make(
        """
belief count(int)
action show(int)
count(0)
proc p { count(N) ~> show(N) }
task t = p
"""
    )
    agent.sense(0.0, percepts=[])
    assert actions(agent) == ["show(0)"]


_ACTION_ARGS = st.one_of(
    st.sampled_from(["a", "table", "Quoted one", "é", 'say "hi"', "\\back"]),
    st.integers(-5, 5),
    st.floats(allow_nan=False, allow_infinity=False, width=32),
)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(min_value=0, max_value=1e9) | st.just(math.inf),
    st.integers(0, 10**6),
    *[
        st.lists(st.tuples(st.sampled_from(["go", "say", "turn"]), _ACTION_ARGS), max_size=3)
        for _ in range(3)
    ],
)
def test_an_output_line_is_the_json_of_its_cycle(time, cycle, start, stop, actions) -> None:
    # (protocol.json_line writes it out with each action's JSON text kept)
    out = CycleOutput(time, cycle, start, stop, tuple(actions))
    assert json_line(out) == json.dumps(out.as_dict()) + "\n"
    assert json.loads(json_line(out))["actions"] == [format_term(a) for a in actions]


def test_an_action_whose_argument_does_not_fit_its_type_is_an_error_at_the_argument() -> None:
    # (a relation's answers are not checked against its declared types as
    # percepts are: the built action is, at run time)
    agent, _, errors = make(
        "percept go\nrel level(term)\nlevel(high)\naction move(num), idle\n"
        "proc p {\n    go & level(L) ~> move(L)\n    true ~> idle\n}\n"
        "proc q {\n    true ~> idle\n}\ntask main = p\ntask other = q\n"
    )
    sense(agent, 0, "go")
    assert [(r.kind, r.task, r.message, str(r.span)) for r in errors] == [
        ("task_error", "main", "move expects a num as its 1st argument, not high", "t.tr:6:27")
    ]
    assert [t.name for t in agent.tasks] == ["other"] and actions(agent) == ["idle"]


def test_a_percept_argument_is_not_checked_again_in_an_action() -> None:
    # (it was checked as it arrived: the check is left out, and the action is built)
    agent, _, errors = make(
        "type dir = {left, right}\npercept see(dir)\naction turn(dir), idle\n"
        "proc p {\n    see(D) ~> turn(D)\n    true ~> idle\n}\ntask main = p\n"
    )
    rule = agent.program.procs[("p", 0)].rules[0]
    assert rule.check_actions is None
    sense(agent, 0, "see(left)")
    assert actions(agent) == ["turn(left)"] and errors == []
