"""Incremental evaluation gives exactly the traces of full re-evaluation:
on every golden case, and on random programs with random percept sequences."""

import io
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.golden_cases import PROGRAMS, _program_of, cases
from trlang.program import compile_source, load_program
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol
from trlang.runtime.trace import Trace


def run_both(program, drive) -> tuple[list, list]:
    results = []
    for incremental in (True, False):
        trace = Trace(keep=True)
        agent = Agent(program, trace=trace, incremental=incremental, report=lambda m: None)
        outputs = drive(agent)
        results.append((outputs, trace.events))
    return results[0], results[1]


@pytest.mark.parametrize("name", cases())
def test_golden_cases_agree(name: str) -> None:
    program = load_program(_program_of(name))
    script = (PROGRAMS / f"{name}.jsonl").read_text(encoding="utf-8").splitlines()

    def drive(agent: Agent) -> str:
        out = io.StringIO()
        run_protocol(agent, script, out, lambda m: None)
        return out.getvalue()

    incremental, full = run_both(program, drive)
    assert incremental == full


HEADER = """
type res = {r1, r2}
resource res
percept p(int), q, r(int), s(int, int)
belief  b(int)
action  act(int)
rel has(int), pair(int, int), big(int), chain(int, int)
has(X)      <= p(X)
has(X)      <= b(X)
pair(X, Y)  <= p(X) & r(Y) & X < Y
big(X)      <= p(X) & X > 1
chain(X, Y) <= s(X, Y)
chain(X, Z) <= s(X, Y) & chain(Y, Z)
atomic proc hold(R: res) {
    q     ~> ()
    true  ~> act(9)
}
"""

# (guard, variables it binds)
GUARDS = [
    ("p(X)", ["X"]),
    ("p(X) & X > 1", ["X"]),
    ("not q", []),
    ("q", []),
    ("r(Y) & p(Y)", ["Y"]),
    ("b(Z)", ["Z"]),
    ("not b(_)", []),
    ("now(T) & T > 3", []),
    ("task(t2, _)", []),
    ("r(Y) & not p(Y)", ["Y"]),
    ("s(X, Y)", ["X", "Y"]),
    ("s(1, Y)", ["Y"]),
    ("s(X, 2) & not r(X)", ["X"]),
    ("p(X) & s(X, Y)", ["X", "Y"]),
    ("not s(1, _)", []),
    ("r(Y) & not s(_, Y)", ["Y"]),
    ("p(X) & not s(X, _)", ["X"]),
    # relations: answered by tables, ground calls by cached tests
    ("has(X)", ["X"]),
    ("has(2)", []),
    ("not has(_)", []),
    ("pair(X, Y)", ["X", "Y"]),
    ("p(X) & big(X)", ["X"]),
    ("chain(1, Y)", ["Y"]),
    ("chain(X, 3) & not has(X)", ["X"]),
    ("chain(1, 3)", []),
]
CONDITIONS = ["q", "p(_)", "not r(_)", "b(_)"]
PLAIN_HEADER = HEADER[: HEADER.index("atomic proc hold")]  # (no resource, no atomic procedure)


@st.composite
def programs(draw, plain: bool = False):
    """Random programs over HEADER; ``plain``: only plain procedures
    (``Agent._plain``), see ``plain_rule``."""
    n_procs = draw(st.integers(1, 3))
    lines = [PLAIN_HEADER if plain else HEADER]
    make = plain_rule if plain else rule
    for i in range(n_procs):
        rules = []
        for _ in range(draw(st.integers(1, 4))):
            guard, bound = draw(st.sampled_from(GUARDS))
            rules.append(make(draw, guard, bound, i, n_procs))
        if draw(st.integers(0, 4)) > 0:
            rules.append(make(draw, "true", [], i, n_procs))
        lines.append(f"proc p{i} {{\n" + "\n".join(rules) + "\n}")
    n_tasks = draw(st.integers(1, 3))
    for t in range(1, n_tasks + 1):
        lines.append(f"task t{t} = p{draw(st.integers(0, n_procs - 1))}")
    return "\n".join(lines)


def plain_rule(draw, guard: str, bound: list[str], i: int, n_procs: int) -> str:
    """A rule of primitive actions (one, two or none) or a call: no timer,
    while, update or resource."""
    actions = ["act(1)", "act(2)", "()", "act(1), act(2)", "act(2), act(1)"]
    actions += [f"act({v})" for v in bound] + [f"act({v}), act(7)" for v in bound]
    actions += [f"p{j}" for j in range(i + 1, n_procs)]
    return f"    {guard} ~> {draw(st.sampled_from(actions))}"


def rule(draw, guard: str, bound: list[str], i: int, n_procs: int) -> str:
    extra = draw(st.sampled_from(["", "or_while", "commit_while"]))
    if extra:
        guard += f" {extra} {draw(st.sampled_from(CONDITIONS))}"
    if draw(st.integers(0, 3)) == 0:
        guard += f" min_time {draw(st.integers(1, 3))}"
    choices = ["act(1)", "act(2)", "()", "[act(3) : 1, act(4) : 2]", "[act(5) : 2, act(6)]"]
    choices += [f"act({v})" for v in bound]
    choices += ["hold(r1)", "hold(r2)"]
    choices += [f"p{j}" for j in range(i + 1, n_procs)]
    action = draw(st.sampled_from(choices))
    update = draw(
        st.sampled_from(["", " ++ remember(b(1))", " ++ forget(b(_))", " ++ remember(b(2))"])
    )
    if action.startswith("[") or action.startswith("p") or action.startswith("hold"):
        update = "" if action.startswith("p") else update
    return f"    {guard} ~> {action}{update}"


facts = st.sampled_from(
    [("p", 0), ("p", 1), ("p", 2), ("p", 3), "q", ("r", 1), ("r", 2), ("r", 3)]
    + [("s", 1, 2), ("s", 2, 3), ("s", 1, 3), ("s", 0, 1)]
)
steps = st.lists(
    st.tuples(st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.5]), st.lists(facts, max_size=6)),
    min_size=1,
    max_size=10,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(programs(), steps)
def test_random_programs_agree(source: str, script) -> None:
    program = compile_source(source, "random.tr")

    def drive(agent: Agent) -> list:
        outputs, time = [], 0.0
        for dt, snapshot in script:
            time += dt
            outputs += [o.as_dict() for o in agent.sense(time, percepts=snapshot)]
        outputs += [o.as_dict() for o in agent.advance(time + 5)]
        return outputs

    incremental, full = run_both(program, drive)
    assert incremental == full, json.dumps(full[1][-5:], indent=1)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(programs(), steps)
def test_random_programs_agree_with_tasks_going_eager_and_back(source: str, script) -> None:
    # a task evaluated two cycles in a row is evaluated eagerly for the next
    # three (agent.EAGER_AFTER), then incrementally again, every frame afresh
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("trlang.runtime.agent.EAGER_AFTER", 2)
        mp.setattr("trlang.runtime.agent.EAGER_CYCLES", 3)
        test_random_programs_agree.hypothesis.inner_test(source, script)


def test_a_new_order_of_the_same_facts_is_a_change_for_those_who_read_it() -> None:
    program = compile_source(
        HEADER + "proc first { p(X) ~> act(X) }\ntask t1 = first\n", "order.tr"
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0, percepts=[("p", 1), ("p", 2)])
        out += agent.sense(1, percepts=[("p", 2), ("p", 1), "q"])  # q is new; p is reordered
        return [o.as_dict() for o in out]

    incremental, full = run_both(program, drive)
    assert incremental == full
    assert incremental[0][-1]["actions"] == ["act(2)"]


def test_a_lookup_on_the_second_argument_sees_changes_to_it() -> None:
    program = compile_source(
        HEADER + "proc second { s(X, 2) ~> act(X)\n true ~> () }\ntask t1 = second\n", "s.tr"
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0, percepts=[("s", 1, 3)])
        out += agent.sense(1, percepts=[("s", 1, 3), ("s", 3, 2)])
        return [o.as_dict() for o in out]

    incremental, full = run_both(program, drive)
    assert incremental == full
    assert incremental[0][-1]["actions"] == ["act(3)"]


def test_a_waiting_task_is_admitted_when_a_release_is_caused_by_what_it_does_not_read() -> None:
    program = compile_source(
        HEADER
        + """
percept ga, gb
proc pa { ga ~> hold(r1)
          true ~> () }
proc pb { gb ~> hold(r1)
          true ~> () }
task t1 = pa
task t2 = pb
""",
        "release.tr",
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0, percepts=["ga", "gb"])
        out += agent.sense(1, percepts=["gb"])  # t1 releases r1; t2 reads neither ga nor r1
        return [o.as_dict() for o in out]

    incremental, full = run_both(program, drive)
    assert incremental == full
    acquired = [(e["task"], e["time"]) for e in incremental[1] if e["event"] == "acquire"]
    assert acquired == [("t1", 0.0), ("t2", 1.0)]


@pytest.mark.parametrize("scenario", ["paper_labcot", "shared_start", "one_two_towers"])
def test_tower_builders_on_the_symbolic_world_agree(scenario: str) -> None:
    check_tower_builders_agree(scenario)


def test_a_relation_cache_emptied_when_full_leaves_the_traces_as_they_were(monkeypatch) -> None:
    # emptied at almost every cycle: every task re-chosen, nothing stale kept
    monkeypatch.setattr("trlang.runtime.agent.RELATION_CACHE_SIZE", 20)
    check_tower_builders_agree("paper_labcot")


def test_tasks_going_eager_and_back_leave_the_traces_as_they_were(monkeypatch) -> None:
    monkeypatch.setattr("trlang.runtime.agent.EAGER_AFTER", 2)
    monkeypatch.setattr("trlang.runtime.agent.EAGER_CYCLES", 3)
    check_tower_builders_agree("paper_labcot")


def test_bucket_names_given_up_when_too_many_leave_the_traces_as_they_were(monkeypatch) -> None:
    # every table renames its buckets at almost every cycle: every task re-chosen
    monkeypatch.setattr("trlang.runtime.store.MAX_NAMES", 3)
    check_tower_builders_agree("paper_labcot")


def check_tower_builders_agree(scenario: str) -> None:
    from robot.run import name_tasks, simulate
    from robot.scenario import load_scenario

    runs = []
    for incremental in (True, False):
        sc = load_scenario(scenario)
        trace = Trace(keep=True)
        program = load_program(sc.program())
        result = simulate(
            program,
            sc.make_world(),
            name_tasks(sc.tasks()),
            sc.goals,
            trace=trace,
            incremental=incremental,
        )
        runs.append((result.reached, trace.events))
    assert runs[0] == runs[1]
    assert runs[0][0]


def test_a_task_whose_reads_change_every_cycle_goes_eager_and_comes_back() -> None:
    from trlang.runtime import agent as agent_module

    program = compile_source(
        "percept see(int)\naction turn(int)\nproc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    agent = Agent(program)
    eager_at = []
    for step in range(1, 100):
        agent.sense(float(step), percepts=[("see", step)])
        eager_at.append(bool(agent._eager))
    after, span = agent_module.EAGER_AFTER, agent_module.EAGER_CYCLES
    # cycle k is step k; eager from the cycle after the streak, for `span` cycles
    assert eager_at.index(True) == after - 1
    assert eager_at.index(False, after) == after + span
    assert agent.actions == (("turn", 99),)


def test_eager_spans_double_while_looking_does_not_pay_and_start_over_when_it_does() -> None:
    from trlang.runtime import agent as agent_module

    program = compile_source(
        "percept see(int), other(int)\naction turn(int)\n"
        "proc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    after, span = agent_module.EAGER_AFTER, agent_module.EAGER_CYCLES
    looking = agent_module.EAGER_AGAIN
    assert looking < after
    agent = Agent(program)
    eager_at = []
    for step in range(1, after + looking + 3 * span + 2):  # to the first cycle of looking again
        agent.sense(float(step), percepts=[("see", step)])
        eager_at.append(bool(agent._eager))
    # cycle k is step k: eager from the cycle after the streak for `span`
    # cycles; then `looking` cycles incremental, all choosing again (the
    # last of them the streak): eager again for twice the span; then looking again
    first = eager_at.index(True)
    back = eager_at.index(False, first)
    again = eager_at.index(True, back)
    assert (first, back - first, again - back) == (after - 1, span + 1, looking - 1)
    assert eager_at.index(False, again) - again == 2 * span + 1
    # a cycle in which it is not evaluated (only `other` changed) while it
    # looks: the next span is the first one's again
    step += 1
    agent.sense(float(step), percepts=[("see", step - 1), ("other", 1)])
    assert not agent._eager
    eager_at = []
    for _ in range(after + span + 1):
        step += 1
        agent.sense(float(step), percepts=[("see", step), ("other", 1)])
        eager_at.append(bool(agent._eager))
    first = eager_at.index(True)
    assert (first, eager_at.index(False, first) - first) == (after - 1, span + 1)
    assert agent.actions == (("turn", step),)


def test_an_eager_task_whose_choices_stop_changing_is_incremental_again() -> None:
    from trlang.runtime import agent as agent_module

    program = compile_source(
        "percept see(int), other(int)\naction turn(int)\n"
        "proc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    agent = Agent(program)
    after, quiet = agent_module.EAGER_AFTER, agent_module.EAGER_QUIET
    for step in range(1, after + 1):
        agent.sense(float(step), percepts=[("see", step)])
    assert agent._eager
    # now only what it does not read changes: evaluated eagerly, its frame
    # keeps its choice; after `quiet` such cycles, one more evaluation (afresh,
    # its reads recorded), and then it is left alone
    evaluated = []
    for k in range(1, quiet + 10):
        before = agent.evaluations
        agent.sense(float(after + k), percepts=[("see", after), ("other", k)])
        evaluated.append(agent.evaluations - before)
    assert evaluated == [1] * (quiet + 1) + [0] * 8
    assert not agent._eager
    agent.sense(100.0, percepts=[("see", 7), ("other", 1)])
    assert agent.actions == (("turn", 7),)


def test_a_task_goes_eager_only_if_every_frame_of_it_chooses_again() -> None:
    # eager evaluation chooses every frame afresh: it pays only where
    # incremental evaluation could keep none of them
    program = compile_source(
        "percept mode(int), see(int)\naction turn(int)\n"
        "proc top { mode(M) ~> seek(M) }\nproc seek(M: int) { see(X) ~> turn(X) }\n"
        "task main = top\n",
        "two.tr",
    )
    only_the_leaf, every_frame = Agent(program), Agent(program)
    for step in range(1, 30):
        only_the_leaf.sense(float(step), percepts=[("mode", 1), ("see", step)])
        every_frame.sense(float(step), percepts=[("mode", step), ("see", step)])
        assert not only_the_leaf._eager, step
    assert every_frame._eager
    assert only_the_leaf.actions == every_frame.actions == (("turn", 29),)


def test_tasks_only_waiting_or_continuing_do_not_go_eager() -> None:
    # many tasks queue for few resources: the queue changes every cycle, so
    # the waiting tasks are evaluated every cycle; but their frames are kept
    # as they were (incremental evaluation pays), and they stay incremental
    import random

    from bench.bench_cycle import TASKS_PROGRAM

    program = compile_source(TASKS_PROGRAM, "tasks.tr")
    names = [f"t{i}" for i in range(20)]
    agent = Agent(program, tasks=[(n, ("worker", n)) for n in names])
    rng = random.Random(7)

    def need(name: str) -> tuple:
        return ("need", name, *rng.sample(range(1, 4), 2))

    needs = {n: need(n) for n in names}
    agent.sense(0.0, percepts=list(needs.values()))
    waited = 0
    for step in range(1, 120):
        name = rng.choice(names)
        old, needs[name] = needs[name], need(name)
        agent.sense(float(step), remove=[old], add=[needs[name]])
        assert not agent._eager, step
        waited += len(agent.resources.queue)
    assert waited > 119 * 5  # tasks did queue, and were evaluated as it moved


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(programs(plain=True), steps, st.booleans())
def test_the_plain_cycle_gives_what_the_general_cycle_gives(source: str, script, incremental):
    # a trace takes every cycle through the general path; with none, a plain
    # program's cycles where every task is evaluated in full take _cycle_plain
    program = compile_source(source, "plain.tr")
    runs = []
    for trace in (Trace(keep=True), Trace()):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr("trlang.runtime.agent.EAGER_AFTER", 2)
            mp.setattr("trlang.runtime.agent.EAGER_CYCLES", 3)
            mp.setattr("trlang.runtime.agent.EAGER_QUIET", 2)
            agent = Agent(program, trace=trace, incremental=incremental, report=lambda m: None)
            assert agent._plain
            outputs, time = [], 0.0
            for dt, snapshot in script:
                time += dt
                outputs.append([o.as_dict() for o in agent.sense(time, percepts=snapshot)])
                outputs.append((agent.actions, agent.evaluations, agent.describe_tasks()))
            runs.append(outputs)
    assert runs[0] == runs[1]


def test_an_eager_plain_task_sees_the_cached_answers_of_a_relation_change() -> None:
    # in _cycle_plain the belief store still notes what changes, for the
    # relation cache (a relation that searches, not direct), and nothing else
    program = compile_source(
        """
percept s(int, int)
action  act(int)
rel     chain(int, int)
chain(X, Y) <= s(X, Y)
chain(X, Z) <= s(X, Y) & chain(Y, Z)
proc main {
    chain(1, 3) ~> act(1)
    true        ~> act(2)
}
task t = main
""",
        "chain.tr",
    )
    assert not program.relations[("chain", 2)].direct
    agent = Agent(program)
    path, broken = [("s", 1, 2), ("s", 2, 3)], [("s", 1, 2)]
    for step in range(40):
        agent.sense(float(step), percepts=path if step % 2 == 0 else broken)
        assert agent.actions == (("act", 1 if step % 2 == 0 else 2),), step
    assert agent.tasks[0].eager_until > agent.cycle_no  # (the steps above ran eagerly)


def test_a_read_a_task_no_longer_makes_costs_it_one_evaluation_at_most() -> None:
    # a frame chosen again lists its new reads; the old ones go when an
    # evaluation finds every frame keeping its choice (or they pile up)
    program = compile_source(
        "percept mode(int), x(int), y(int)\naction act(int)\n"
        "proc main {\n  mode(1) & x(X) ~> act(X)\n  y(Y) ~> act(Y)\n}\ntask t = main\n",
        "stale.tr",
    )
    agent = Agent(program)
    agent.sense(0.0, percepts=[("mode", 1), ("x", 5), ("y", 7)])
    assert agent.actions == (("act", 5),)
    agent.sense(1.0, percepts=[("mode", 2), ("x", 5), ("y", 7)])
    assert agent.actions == (("act", 7),)
    evaluated = []
    for k in range(2, 12):
        before = agent.evaluations
        agent.sense(float(k), percepts=[("mode", 2), ("x", k), ("y", 7)])
        evaluated.append(agent.evaluations - before)
    assert evaluated[0] <= 1 and evaluated[1:] == [0] * 9
    agent.sense(20.0, percepts=[("mode", 2), ("x", 1), ("y", 8)])
    assert agent.actions == (("act", 8),)
    for read in agent.tasks[0].indexed:  # (and what it lists, it reads)
        assert any(read in sf.reads for sf in agent.tasks[0].stack)


@pytest.mark.parametrize(
    ("source", "started"),
    [
        (
            # t2 holds a resource, so it is evaluated first; it ends when b(1) is believed
            "type res = {r1}\nresource res\npercept p(int), q\nbelief b(int)\naction act(int)\n"
            "atomic proc hold(R: res) {\n  q ~> ()\n  true ~> act(9)\n}\n"
            "proc needs { not b(_) ~> hold(r1) }\n"
            "proc watch {\n  task(t2, _) ~> act(1) ++ remember(b(1))\n  p(X) ~> act(1)\n}\n"
            "task t1 = watch\ntask t2 = needs\n",
            ["act(1)", "act(9)"],
        ),
        (
            # no resource: t1 ends once b(1) is believed, and t2 comes after it
            "belief b(int)\naction act(int)\n"
            "proc watch { task(t1, _) ~> act(1) ++ remember(b(1)) }\n"
            "proc needs { not b(_) ~> act(9) }\n"
            "task t1 = needs\ntask t2 = watch\n",
            ["act(9)", "act(1)"],
        ),
    ],
)
def test_a_task_that_ends_is_listed_by_task_till_the_cycle_is_over(
    source: str, started: list
) -> None:
    # (found by test_random_programs_agree: full re-evaluation let a task
    # evaluated after one that ended see it gone in the same cycle)
    program = compile_source(source, "ends.tr")
    for incremental in (True, False):
        agent = Agent(program, incremental=incremental, report=lambda m: None)
        outputs = [(o.cycle, o.start, o.stop) for o in agent.sense(0.0, percepts=[])]
        assert outputs == [
            (1, started, []),
            (2, [], ["act(9)"]),
            (3, [], ["act(1)"]),
        ], incremental
        assert agent.running_tasks() == []
