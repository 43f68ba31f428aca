"""The fast engine's layers, each against the reference evaluator: every
golden case on every lane, the tower builders on the symbolic world, and
the cases that once went wrong. (Random programs on every lane are in
tests/test_differential.py.)"""

import functools
import io

import pytest

from tests.golden_cases import PROGRAMS, _program_of, cases
from trlang.fast import accelerate
from trlang.fast.eager import EagerPolicy
from trlang.program import compile_source, load_program
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol
from trlang.runtime.trace import Trace
from trlang.terms import make_list

#: the fast engine's lanes, as ``Agent`` options (made anew for each agent)
LANES = {
    "fast": lambda: {},
    "full": lambda: {"incremental": False},
    "no plain lane": lambda: {"plain_lane": False},
    "eager at once": lambda: {"eager": EagerPolicy(after=2, again=1, span=3, quiet=2)},
}


def run(program, drive, engine: str = "fast", continued: bool = True, **options) -> tuple:
    """``drive(agent)``'s result, and the events of a trace of every event."""
    trace = Trace(keep=True, continued=continued)
    agent = Agent(program, trace=trace, on_report=lambda r: None, engine=engine, **options)
    return drive(agent), trace.events


def assert_all_agree(program, drive) -> tuple:
    """Every lane gives what the reference gives, with and without
    ``continued`` events; the reference's result and events."""
    for continued in (True, False):
        reference = run(program, drive, "reference", continued)
        for name, options in LANES.items():
            assert run(program, drive, continued=continued, **options()) == reference, name
    return reference


@pytest.mark.parametrize("name", cases())
def test_golden_cases_agree_on_every_lane(name: str) -> None:
    program = load_program(_program_of(name))
    script = (PROGRAMS / f"{name}.jsonl").read_text(encoding="utf-8").splitlines()

    def drive(agent: Agent) -> str:
        out = io.StringIO()
        run_protocol(agent, script, out, lambda m: None)
        return out.getvalue()

    assert_all_agree(program, drive)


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


def test_a_new_order_of_the_same_facts_is_a_change_for_those_who_read_it() -> None:
    program = compile_source(
        HEADER + "proc first { p(X) ~> act(X) }\ntask t1 = first\n", "order.tr"
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0, percepts=[("p", 1), ("p", 2)])
        out += agent.sense(1, percepts=[("p", 2), ("p", 1), "q"])  # q is new; p is reordered
        return [o.as_dict() for o in out]

    outputs, _ = assert_all_agree(program, drive)
    assert outputs[-1]["actions"] == ["act(2)"]


def test_a_lookup_on_the_second_argument_sees_changes_to_it() -> None:
    program = compile_source(
        HEADER + "proc second { s(X, 2) ~> act(X)\n true ~> () }\ntask t1 = second\n", "s.tr"
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0, percepts=[("s", 1, 3)])
        out += agent.sense(1, percepts=[("s", 1, 3), ("s", 3, 2)])
        return [o.as_dict() for o in out]

    outputs, _ = assert_all_agree(program, drive)
    assert outputs[-1]["actions"] == ["act(3)"]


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

    _, events = assert_all_agree(program, drive)
    acquired = [(e["task"], e["time"]) for e in events if e["event"] == "acquire"]
    assert acquired == [("t1", 0.0), ("t2", 1.0)]


@pytest.mark.parametrize("scenario", ["paper_labcot", "shared_start", "one_two_towers"])
def test_tower_builders_on_the_symbolic_world_agree(scenario: str) -> None:
    check_tower_builders_agree(scenario)


def test_a_relation_cache_emptied_when_full_leaves_the_traces_as_they_were(monkeypatch) -> None:
    # emptied at almost every cycle: every task re-chosen, nothing stale kept
    monkeypatch.setattr("trlang.fast.relations.RELATION_CACHE_SIZE", 20)
    check_tower_builders_agree("paper_labcot")


def test_tasks_going_eager_and_back_leave_the_traces_as_they_were(monkeypatch) -> None:
    quick = functools.partial(EagerPolicy, after=2, again=1, span=3, quiet=2)
    monkeypatch.setattr("trlang.fast.engine.EagerPolicy", quick)
    check_tower_builders_agree("paper_labcot")


def test_bucket_names_given_up_when_too_many_leave_the_traces_as_they_were(monkeypatch) -> None:
    # every table renames its buckets at almost every cycle: every task re-chosen
    monkeypatch.setattr("trlang.runtime.store.MAX_NAMES", 3)
    check_tower_builders_agree("paper_labcot")


def check_tower_builders_agree(scenario: str) -> None:
    """The tower builder on the symbolic world, reference and fast: the same
    trace, continued events and all, and the goal reached."""
    from robot.run import name_tasks, simulate
    from robot.scenario import load_scenario

    runs = []
    for engine in ("fast", "reference"):
        sc = load_scenario(scenario)
        trace = Trace(keep=True, continued=True)
        program = load_program(sc.program())
        result = simulate(
            program,
            sc.make_world(),
            name_tasks(sc.tasks()),
            sc.goals,
            trace=trace,
            engine=engine,
        )
        runs.append((result.reached, trace.events))
    assert runs[0] == runs[1]
    assert runs[0][0]


POLICY = EagerPolicy()


def test_a_task_whose_reads_change_every_cycle_goes_eager_and_comes_back() -> None:
    program = compile_source(
        "percept see(int)\naction turn(int)\nproc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    agent = Agent(program)
    eager_at = []
    for step in range(1, 100):
        agent.sense(float(step), percepts=[("see", step)])
        eager_at.append(bool(agent.eager.tasks))
    after, span = POLICY.after, POLICY.span
    # cycle k is step k; eager from the cycle after the streak, for `span` cycles
    assert eager_at.index(True) == after - 1
    assert eager_at.index(False, after) == after + span
    assert agent.actions == (("turn", 99),)


def test_eager_spans_double_while_looking_does_not_pay_and_start_over_when_it_does() -> None:
    program = compile_source(
        "percept see(int), other(int)\naction turn(int)\n"
        "proc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    after, span = POLICY.after, POLICY.span
    looking = POLICY.again
    assert looking < after
    agent = Agent(program)
    eager_at = []
    for step in range(1, after + looking + 3 * span + 2):  # to the first cycle of looking again
        agent.sense(float(step), percepts=[("see", step)])
        eager_at.append(bool(agent.eager.tasks))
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
    assert not agent.eager.tasks
    eager_at = []
    for _ in range(after + span + 1):
        step += 1
        agent.sense(float(step), percepts=[("see", step), ("other", 1)])
        eager_at.append(bool(agent.eager.tasks))
    first = eager_at.index(True)
    assert (first, eager_at.index(False, first) - first) == (after - 1, span + 1)
    assert agent.actions == (("turn", step),)


def test_an_eager_task_whose_choices_stop_changing_is_incremental_again() -> None:
    program = compile_source(
        "percept see(int), other(int)\naction turn(int)\n"
        "proc seek { see(X) ~> turn(X) }\ntask main = seek\n",
        "seek.tr",
    )
    agent = Agent(program)
    after, quiet = POLICY.after, POLICY.quiet
    for step in range(1, after + 1):
        agent.sense(float(step), percepts=[("see", step)])
    assert agent.eager.tasks
    # now only what it does not read changes: evaluated eagerly, its frame
    # keeps its choice; after `quiet` such cycles, one more evaluation (afresh,
    # its reads recorded), and then it is left alone
    evaluated = []
    for k in range(1, quiet + 10):
        before = agent.evaluations
        agent.sense(float(after + k), percepts=[("see", after), ("other", k)])
        evaluated.append(agent.evaluations - before)
    assert evaluated == [1] * (quiet + 1) + [0] * 8
    assert not agent.eager.tasks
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
        assert not only_the_leaf.eager.tasks, step
    assert every_frame.eager.tasks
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
        assert not agent.eager.tasks, step
        waited += len(agent.resources.queue)
    assert waited > 119 * 5  # tasks did queue, and were evaluated as it moved


def test_an_eager_plain_task_sees_the_cached_answers_of_a_relation_change() -> None:
    # in the plain lane the belief store still notes what changes, for the
    # relation cache (a relation that searches, not inline), and nothing else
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
    accelerate(program)
    assert not program.relations[("chain", 2)].accel.inline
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
    # (found by a random test: full re-evaluation let a task
    # evaluated after one that ended see it gone in the same cycle)
    program = compile_source(source, "ends.tr")
    for options in [{"engine": "reference"}, *(lane() for lane in LANES.values())]:
        agent = Agent(program, **options)
        outputs = [(o.cycle, o.start, o.stop) for o in agent.sense(0.0, percepts=[])]
        assert outputs == [
            (1, started, []),
            (2, [], ["act(9)"]),
            (3, [], ["act(1)"]),
        ], options
        assert agent.running_tasks() == []


def test_a_relation_with_unbound_arguments_is_seen_to_change_on_every_lane() -> None:
    # (issue 18's reproducer: the default engine stopped reacting after its
    # fourth cycle, once the task went eager and the plain lane stopped
    # noting changes for the relation cache that answers val(X))
    program = compile_source(
        "percept v(int)\naction  a(int)\nrel     val(int)\nval(X) <= v(X)\n"
        "proc p { val(X) ~> a(X)\n         true ~> a(0) }\ntask main = p\n",
        "val.tr",
    )

    def drive(agent: Agent) -> list:
        return [o.as_dict() for t in range(1, 7) for o in agent.sense(t, percepts=[f"v({t})"])]

    outputs, _ = assert_all_agree(program, drive)
    assert [o["start"] for o in outputs] == [[f"a({t})"] for t in range(1, 7)]
    for trace in (Trace(), Trace(keep=True)):  # (and with no trace, the same)
        agent = Agent(program, trace=trace)
        assert drive(agent) == outputs


def test_the_clock_is_a_float_and_go_2_is_not_go_2_0() -> None:
    # (found by the differential tests: a program that reads now/1 is not
    # float-free, so go(2) and go(2.0) must stay two actions on every lane)
    program = compile_source(
        "type tbl = {t1}\npercept p(int)\naction go(num)\n"
        "proc p0(T0: tbl) {\n    now(T) & p(X) & X =:= T ~> go(X), go(T)\n"
        "    true min_time 2 ~> ()\n}\ntask k1 = p0(t1)\n",
        "clock.tr",
    )
    assert not program.float_free

    def drive(agent: Agent) -> list:
        out = agent.sense(0.0, percepts=["p(2)"]) + agent.sense(2.0, add=[])
        return [o.as_dict() for o in out]

    outputs, _ = assert_all_agree(program, drive)
    assert outputs[-1]["start"] == ["go(2)", "go(2.0)"]


def test_a_commit_while_condition_is_looked_at_in_the_cycle_after_its_rule_fired() -> None:
    # (found by the differential tests) the reference looks at the condition
    # in every cycle after the rule fired, whatever caused the cycle: here it
    # holds an error, so the task ends at the first cycle after, although
    # nothing it had read changed
    program = compile_source(
        "type blk = {b}\ntype arm = {left}\npercept holding(arm, blk), other\naction act(int)\n"
        "rel twice(int, int)\ntwice(X, Y) <= Y is X * 2\n"
        "proc p0(B1: blk) {\n"
        "    not holding(_, B1) commit_while twice(V2, V3) ~> act(5)\n}\n"
        "task k1 = p0(b)\n",
        "commit.tr",
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0.0, percepts=[]) + agent.sense(1.0, add=["other"])
        return [o.as_dict() for o in out]

    outputs, events = assert_all_agree(program, drive)
    assert outputs[-1]["stop"] == ["act(5)"]
    (end,) = [e for e in events if e["event"] == "task_end"]
    assert end["error"] == "arithmetic on the unbound variable X" and end["time"] == 1.0


def test_an_action_new_in_two_tasks_takes_the_place_of_the_first_started() -> None:
    # t3 holds a resource, so it is evaluated first; the action both t1 and
    # t3 start is placed by t1, which started first: [go(a), go(b)]
    program = compile_source(
        "type res = {r}\nresource res\npercept start\naction go(atom)\n"
        "atomic proc hold(R: res) { start ~> go(a)\n true ~> go(c) }\n"
        "proc p1 { start ~> go(a)\n true ~> () }\n"
        "proc p2 { start ~> go(b)\n true ~> () }\n"
        "proc p3 { true ~> hold(r) }\n"
        "task t1 = p1\ntask t2 = p2\ntask t3 = p3\n",
        "order.tr",
    )

    def drive(agent: Agent) -> list:
        out = agent.sense(0.0, percepts=[])
        agent.sense(1.0, percepts=[])  # (t3 now holds r: it is evaluated first)
        return [o.as_dict() for o in out + agent.sense(2.0, percepts=["start"])]

    outputs, _ = assert_all_agree(program, drive)
    assert outputs[-1]["start"] == ["go(a)", "go(b)"] and outputs[-1]["stop"] == ["go(c)"]


def test_a_table_first_filled_in_the_plain_lane_sees_the_next_change() -> None:
    # the plain lane notes no change while the relation cache is empty; the
    # first answer it keeps must make the store note them again, or the
    # next update's change never reaches that answer (issue 18's bug, in
    # the form this design could have it)
    program = compile_source(
        "percept v(int), w(int)\naction a(int)\nrel val(int)\nval(X) <= v(X)\n"
        "proc p {\n    w(N) ~> a(N)\n    val(X) ~> a(X)\n    true ~> a(0)\n}\ntask main = p\n",
        "late.tr",
    )
    script = [[f"w({t})"] for t in range(1, 7)] + [["v(7)"], ["v(8)"], ["v(9)"]]

    def drive(agent: Agent) -> list:
        return [o.as_dict() for t, p in enumerate(script, 1) for o in agent.sense(t, percepts=p)]

    outputs, _ = assert_all_agree(program, drive)
    assert [o["start"] for o in outputs[-3:]] == [["a(7)"], ["a(8)"], ["a(9)"]]
    for trace in (Trace(), Trace(keep=True)):
        assert drive(Agent(program, trace=trace)) == outputs


def test_an_endless_or_long_recursion_ends_as_the_reference_ends_it(monkeypatch) -> None:
    # (found by the differential tests: generated code that loops where a
    # clause ends in the relation's own call looped for ever on spin/1, where
    # the reference recursed too deeply and ended the task); past its bound
    # (20 levels here) a loop hands its call to the meaning's closures
    monkeypatch.setattr("trlang.fast.codegen.LOOP_LIMIT", 20)
    program = compile_source(
        "type b = {x}\npercept q, on(term, term)\naction go(atom)\n"
        "rel spin(int), ordered(term)\nspin(X) <= q & spin(X)\n"
        "ordered([B]) <= on(B, table)\nordered([B1, B2 | Bs]) <= on(B1, B2) & ordered([B2 | Bs])\n"
        "proc p {\n    spin(1) ~> go(spin)\n    ordered(L) & L = [_, _ | _] ~> go(tall)\n"
        "    true ~> go(none)\n}\n"
        "proc t(L: term) { ordered(L) ~> go(tall)\n true ~> go(short) }\n"
        "task main = p\n",
        "deep.tr",
    )
    tall = [f"b{i}" for i in range(30)]  # (more levels than generated code loops)
    ons = [("on", a, b) for a, b in zip(tall, [*tall[1:], "table"], strict=True)]

    def drive(agent: Agent) -> list:
        out = agent.sense(0.0, percepts=[]) + agent.sense(1.0, percepts=["q"])
        agent.start_task("t", ("t", make_list(tall)))
        out += agent.sense(2.0, percepts=ons)
        return [o.as_dict() for o in out]

    outputs, events = assert_all_agree(program, drive)
    (end,) = [e for e in events if e["event"] == "task_end"]
    assert end["task"] == "main" and "recurse" in end["error"]
    assert outputs[-1]["actions"] == ["go(tall)"]
