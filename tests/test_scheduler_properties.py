"""Property tests of the fair resource queue (LANGUAGE.md section 5) over
random task sets, random resource needs and random percept sequences.

On every cycle: no resource is held by two tasks; a waiting task holds
nothing; a task is admitted only if no task ahead of it in the queue wants
any of its resources. And once the tasks ahead release, every waiting task is
admitted, in queue order (no starvation)."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trlang.program import compile_source
from trlang.runtime.agent import Agent
from trlang.runtime.trace import Trace

RESOURCES = ["r1", "r2", "r3", "r4", "r5"]

PROGRAM = compile_source(
    """
type res = {r1, r2, r3, r4, r5}
resource res
percept need1(atom, res), need2(atom, res, res), need3(atom, res, res, res), done(atom)
action use(atom)

atomic proc hold1(T: atom, A: res) { done(T) ~> ()
                                    true ~> use(T) }
atomic proc hold2(T: atom, A: res, B: res) { done(T) ~> ()
                                            true ~> use(T) }
atomic proc hold3(T: atom, A: res, B: res, C: res) { done(T) ~> ()
                                                    true ~> use(T) }
proc worker(T: atom) {
    need3(T, A, B, C) ~> hold3(T, A, B, C)
    need2(T, A, B)    ~> hold2(T, A, B)
    need1(T, A)       ~> hold1(T, A)
    true              ~> ()
}
""",
    "scheduler.tr",
)


def need_fact(task: str, resources: list[str]) -> tuple:
    return (f"need{len(resources)}", task, *resources)


@st.composite
def scenarios(draw):
    n_tasks = draw(st.integers(1, 6))
    n_res = draw(st.integers(2, 5))
    names = [f"t{i}" for i in range(1, n_tasks + 1)]
    pool = RESOURCES[:n_res]
    steps = []
    for _ in range(draw(st.integers(1, 12))):
        facts = []
        for name in names:
            if draw(st.booleans()):
                k = draw(st.integers(1, min(3, n_res)))
                facts.append(need_fact(name, draw(st.permutations(pool))[:k]))
            if draw(st.integers(0, 5)) == 0:
                facts.append(("done", name))
        steps.append(facts)
    return names, steps


class Checker:
    """Checks the invariants at every scheduling event and every cycle."""

    def __init__(self, agent: Agent) -> None:
        self.agent = agent
        self.ahead_at_join: dict[str, list[str]] = {}
        self.admissions: list[str] = []

    def on_event(self, event: dict) -> None:
        queue = self.agent.resources.queue
        if event["event"] == "wait":
            task = event["task"]
            self.ahead_at_join[task] = [t for t in queue if t != task]
            for other, ahead in self.ahead_at_join.items():  # it (re)joined behind them
                if other != task and task in ahead:
                    ahead.remove(task)
        elif event["event"] == "acquire":
            task = event["task"]
            wanted = set(event["resources"])
            ahead = self.ahead_at_join.pop(task, list(queue))
            for other in ahead:
                if other in queue:
                    others_wants = {str(r) for r in self.agent.resources.wants[other]}
                    assert not (others_wants & wanted), f"{task} overtook {other}"
            self.admissions.append(task)
        self.check_state()

    def check_state(self) -> None:
        holders: dict[object, str] = {}
        for task in self.agent.tasks:
            for r in task.held:
                assert r not in holders, f"{r} held by {holders[r]} and {task.name}"
                holders[r] = task.name
            if self.agent.resources.is_waiting(task.name):
                assert task.held == (), f"{task.name} waits while holding {task.held}"
                assert task.actions == (), f"{task.name} acts while waiting"
        assert holders == self.agent.resources.holder


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_fair_queue_invariants_and_no_starvation(scenario) -> None:
    names, steps = scenario
    trace = Trace()
    agent = Agent(PROGRAM, tasks=[(n, ("worker", n)) for n in names], trace=trace)
    checker = Checker(agent)
    trace.listeners.append(checker.on_event)
    time = 0.0
    current: list = []
    for facts in steps:
        current = facts
        agent.sense(time, percepts=facts)
        checker.check_state()
        time += 1.0

    # Drain: the tasks not waiting finish (their needs vanish, so they
    # release); each round the head of the queue must be admitted.
    waiting = list(agent.resources.queue)
    admitted_in_order = []
    for _ in range(len(waiting) + 1):
        queue = list(agent.resources.queue)
        if not queue:
            break
        head = queue[0]
        keep = [f for f in current if f[0].startswith("need") and f[1] in queue]
        current = keep
        agent.sense(time, percepts=keep)
        time += 1.0
        checker.check_state()
        assert not agent.resources.is_waiting(head), f"{head} starves at the head of the queue"
        admitted = [t for t in queue if not agent.resources.is_waiting(t)]
        for name in admitted:
            assert any(t.name == name and t.held for t in agent.tasks)
        admitted_in_order.extend(admitted)
        current = [f for f in current if f[1] not in admitted]
    assert agent.resources.queue == []
    assert set(admitted_in_order) == set(waiting)
