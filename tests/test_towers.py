"""The tower programs (``programs/tower.tr``, ``programs/towers.tr``) on the symbolic world.

Every shipped scenario is finished without clashes, the paper's one with the
person's help and hindrance; a person who moves random blocks at random
times never keeps the builders from finishing once they stop; two towers on
the two side tables are built with both arms at once; ``trc run --world
symbolic`` works end to end; and the paper's run matches its golden trace
(``python -m tests.test_towers --write`` regenerates it; read the diff).
"""

from __future__ import annotations

import argparse
import json
import random
import re
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from bench.optimal import (
    Problem,
    bfs_optimal_moves,
    optimal_moves,
    random_problem,
    random_problems,
)
from bench.parallelism import both_busy, compare, one_arm_variant, optimum
from bench.plan_quality import one_at_a_time_moves, tr_program
from robot.blocks import KINDS, BlocksWorld, Edit
from robot.run import RunResult, name_tasks, run_world, simulate
from robot.scenario import Scenario, load_scenario, parse_scenario, program_for, scenario_names
from trlang import cli
from trlang.program import Program, compile_source, load_program
from trlang.runtime.agent import Agent
from trlang.runtime.trace import Trace
from trlang.terms import format_term

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden" / "towers_paper_labcot.trace.jsonl"
_PROGRAMS: dict[str, Program] = {}


def program_of(scenario: Scenario) -> Program:
    path = scenario.program()
    if path not in _PROGRAMS:
        _PROGRAMS[path] = load_program(ROOT / path)
    return _PROGRAMS[path]


def run(
    scenario: Scenario,
    world: BlocksWorld | None = None,
    on_update: Callable[[BlocksWorld, Agent], None] | None = None,
    trace: Trace | None = None,
    time_limit: float = 300.0,
) -> RunResult:
    world = world if world is not None else scenario.make_world()
    tasks = name_tasks(scenario.tasks())
    return simulate(
        program_of(scenario),
        world,
        tasks,
        scenario.goals,
        time_limit=time_limit,
        on_update=on_update,
        trace=trace,
    )


def assert_finished_cleanly(result: RunResult) -> None:
    world = result.world
    assert result.reached, world.render()
    assert result.quiet
    assert world.clashes == 0
    assert not [e for e in world.events if e.kind in ("failed", "clash")]
    assert all(world.holding(arm) is None for arm in world.kind.arms)
    assert all(not t.ended for t in result.agent.tasks), "a task ended with an error"


def arm_intervals(world: BlocksWorld) -> dict[str, list[tuple[float, float]]]:
    """Per arm, [start, end) of each pickup and putdown that ran, from the world's events."""
    started: dict[str, float] = {}
    spans: dict[str, list[tuple[float, float]]] = {}
    for event in world.events:
        if event.kind in ("start", "done", "stopped"):
            arm = event.text.split("(")[1].split(",")[0]
            if event.kind == "start":
                started[arm] = event.time
            else:
                spans.setdefault(arm, []).append((started.pop(arm), event.time))
    return spans


# ---------------------------------------------------------------- scenarios


@pytest.mark.parametrize("name", scenario_names())
def test_every_scenario_reaches_its_goal_without_clashes(name: str) -> None:
    scenario = load_scenario(name)
    result = run(scenario)
    assert_finished_cleanly(result)
    assert result.count("ignored") == 0, [str(e) for e in result.world.events]


@pytest.mark.parametrize("name", scenario_names())
def test_without_the_person_the_moves_are_near_optimal(name: str) -> None:
    scenario = load_scenario(name)
    result = run(scenario, scenario.make_world(person=False))
    assert_finished_cleanly(result)
    problem = Problem.from_scenario(scenario)
    best = one_at_a_time_moves(problem)
    assert result.moves <= best + 1, (result.moves, best)
    if scenario.kind.name == "one_arm":
        assert result.moves == optimal_moves(problem)


def test_the_paper_demonstration_copes_with_help_and_hindrance() -> None:
    scenario = load_scenario("paper_labcot")
    result = run(scenario)
    assert_finished_cleanly(result)
    person = [e for e in result.world.events if e.kind == "person"]
    assert [e.text.split(" (")[0] for e in person] == [
        "move o to left_table at 1",
        "move l to left_table at 7",
        "move c to right_table at 14",
    ]
    assert result.count("person_skipped") == 0
    stacks = result.world.stacks()
    assert stacks["right_table"] == [["l", "a", "b"]]
    assert stacks["left_table"] == [["c", "o", "t"]]
    # The help saves o's trip through the shared table; each hindrance costs
    # the moves that undo it: l back via the shared table (one more), c from
    # the far table (two more).
    assert result.moves == 9 - 1 + 1 + 2


def test_two_towers_on_the_side_tables_are_built_with_both_arms_at_once() -> None:
    scenario = load_scenario("independent_sides")
    result = run(scenario)
    assert_finished_cleanly(result)
    spans = arm_intervals(result.world)
    overlaps = [
        (a, b) for a in spans["left"] for b in spans["right"] if min(a[1], b[1]) > max(a[0], b[0])
    ]
    assert len(overlaps) >= 6  # every pickup and putdown of one arm beside one of the other
    assert both_busy(spans) == pytest.approx(result.time)  # busy together all the way
    assert result.time == pytest.approx(6.0)  # three moves each, in parallel


def test_one_arm_towers_share_the_arm_move_by_move() -> None:
    scenario = load_scenario("one_two_towers")
    trace = Trace(keep=True)
    result = run(scenario, scenario.make_world(person=False), trace=trace)
    assert_finished_cleanly(result)
    holders = [e["task"] for e in trace.events if e["event"] == "acquire"]
    assert set(holders) == {"eaf", "bdc"}
    assert result.moves == optimal_moves(Problem.from_scenario(scenario))


def test_each_phase_of_a_move_holds_its_arm_and_one_table() -> None:
    """A pickup holds its arm and the table it picks from, a putdown its arm and
    the table it puts on: never both tables of a handover at once."""
    scenario = load_scenario("paper_labcot")
    trace = Trace(keep=True)
    result = run(scenario, trace=trace)
    assert_finished_cleanly(result)
    acquired = [e for e in trace.events if e["event"] == "acquire"]
    hires = [e for e in acquired if e["proc"] == "hire"]  # starting a courier holds its arm alone
    assert [e["resources"] for e in hires] == [["left"], ["right"]]
    acquired = [e for e in acquired if e["proc"] != "hire"]
    assert {e["proc"] for e in acquired} == {"pick_up", "put_down"}
    for event in acquired:
        arms = [r for r in event["resources"] if r in ("left", "right")]
        tables = [r for r in event["resources"] if r.endswith("_table")]
        assert len(arms) == 1 and len(tables) == 1 and len(event["resources"]) == 2, event
    first = [e["resources"] for e in acquired if e["time"] == 0.0]
    assert first == [["left", "left_table"], ["right", "right_table"]]  # both arms at once


@pytest.mark.parametrize(("name", "least"), [("independent_sides", 1.8), ("shared_start", 1.3)])
def test_two_arms_are_faster_than_one_where_the_towers_allow_it(name: str, least: float) -> None:
    both, alone = compare(name)
    assert both.clashes == alone.clashes == 0
    assert alone.time / both.time >= least
    assert both.time == optimum(name).two_arms  # as soon as any plan could


@pytest.mark.parametrize(
    # The makespans when a move held its arm and both its tables throughout:
    # 18 s, 16 s and 6 s.
    ("name", "most"),
    [("paper_labcot", 12.0), ("independent_crossed", 11.0), ("two_small", 5.0)],
)
def test_handovers_no_longer_hold_both_tables(name: str, most: float) -> None:
    both, _ = compare(name)
    assert both.clashes == 0
    assert both.time <= most
    assert both.overlap > 0  # the arms work at once at times


# ---------------------------------------------------------------- a person who keeps interfering


class RandomPerson:
    """Moves a random clear block to a random table or clear block, at random
    times until ``stop``, through the world's own person edits: one edit is
    always pending, chosen from the world as it is when the last one is due,
    and skipped by the world if it has become illegal by its time (a block an
    arm is engaged with is never moved). The pending edit keeps the run going
    until the person stops, even while the towers stand."""

    def __init__(self, seed: int, stop: float) -> None:
        self.rng = random.Random(seed)
        self.stop = stop

    def __call__(self, world: BlocksWorld, agent: Agent) -> None:
        if world.pending_edits() or world.time >= self.stop:
            return
        when = min(world.time + self.rng.uniform(0.3, 2.5), self.stop)
        free = [b for b in sorted(world.layout()) if world.is_clear(b)]
        if not free:
            return
        block = self.rng.choice(free)
        places = [t for t in world.kind.tables if t != world.place_of(block)]
        place = self.rng.choice([*places, *(b for b in free if b != block)])
        world.schedule([Edit(when, "move", block, place, "random")])


@pytest.mark.parametrize(
    "name", ["paper_labcot", "shared_start", "independent_crossed", "one_two_towers", "sussman"]
)
def test_random_interference_never_stops_the_builders(name: str) -> None:
    scenario = load_scenario(name)
    stop = 25.0
    edits = 0
    for seed in range(12):
        world = scenario.make_world(person=False)
        result = run(scenario, world, on_update=RandomPerson(seed, stop), time_limit=stop + 100)
        assert_finished_cleanly(result)
        edits += result.count("person")
    assert edits >= 30  # the person did interfere


def test_random_problems_with_random_interference() -> None:
    """Random layouts and goals (one to three towers, a spare block at times),
    in both worlds, each with a person who interferes for a random while."""
    rng = random.Random(11)
    programs = {kind: load_program(ROOT / program_for(KINDS[kind])) for kind in KINDS}
    for k in range(60):
        kind = rng.choice(sorted(programs))
        n = rng.randint(3, 8)
        problem = random_problem(n, rng.randint(1, min(3, n - 1)), kind, rng, rng.randint(0, 1))
        world = problem.world()
        person = RandomPerson(k, rng.uniform(3.0, 30.0))
        result = simulate(
            programs[kind],
            world,
            name_tasks(problem.tasks()),
            problem.goals,
            time_limit=200.0,
            on_update=person,
        )
        assert_finished_cleanly(result)


def test_a_person_covering_the_destination_mid_move() -> None:
    """The arm holds b, on its way onto c, when the person puts a on c: the
    program puts b down, clears c and carries on."""
    scenario = parse_scenario(
        """
        world = "one_arm"
        [layout]
        table = [["c", "a"], ["b"]]
        [[goal]]
        tower = ["a", "b", "c"]
        [[person]]
        do = "move a to c at 3"
        """
    )
    result = run(scenario)
    assert_finished_cleanly(result)
    assert result.count("person") == 1
    assert result.moves == 5


def test_a_move_whose_place_goes_out_of_reach_puts_its_block_elsewhere() -> None:
    """At the instant the left arm has lifted a (for a on b), the person takes b
    to the far table: a can no longer go on b, so the task that lifted a puts it
    on a table in reach (a's own tower's), and only then carries on with b."""
    scenario = parse_scenario(
        """
        world = "two_arm"
        [layout]
        left_table = [["b", "c"]]
        shared_table = [["a"]]
        [[goal]]
        tower = ["a", "b", "c"]
        table = "left_table"
        [[person]]
        do = "move b to right_table at 1"
        """
    )
    result = run(scenario)
    assert_finished_cleanly(result)
    done = [e.text for e in result.world.events if e.kind == "done"]
    assert done[:3] == ["pickup(left, a)", "putdown(left, left_table)", "pickup(right, b)"]
    assert result.moves == 4


def test_blocks_already_in_hand_at_the_start_are_put_away() -> None:
    scenario = parse_scenario(
        """
        world = "two_arm"
        [layout]
        left_table = [["c", "a"]]
        right_table = [["d"]]
        [holding]
        left = "b"
        right = "e"
        [[goal]]
        tower = ["a", "b", "c"]
        table = "right_table"
        [[goal]]
        tower = ["e", "d"]
        table = "left_table"
        """
    )
    assert_finished_cleanly(run(scenario))


# ---------------------------------------------------------------- plan quality and the optimum


def test_one_arm_single_towers_are_built_optimally() -> None:
    tower = tr_program("one_arm")
    for problem in random_problems(10, 6, 1, "one_arm", seed=5):
        assert tower(problem) == optimal_moves(problem)


def test_the_one_at_a_time_optimum_is_exact_on_small_problems() -> None:
    """``one_at_a_time_moves`` prunes as ``bench.optimal`` does; check it against
    a brute-force search restricted in the same way."""
    from collections import deque

    from bench.optimal import _HELD, _Space

    def brute(problem: Problem) -> int:
        space = _Space(problem)
        dist = {space.start: 0}
        queue = deque([space.start])
        while queue:
            st = queue.popleft()
            if space.is_goal(st, problem.goals):
                return dist[st]
            busy = any(p <= _HELD for p in st)
            for action, cost, nxt in space.all_successors(st):
                if busy and action[0] == "pickup":
                    continue
                if dist[st] + cost < dist.get(nxt, 1 << 30):
                    dist[nxt] = dist[st] + cost
                    (queue.appendleft if cost == 0 else queue.append)(nxt)
        raise AssertionError("no plan")

    for n, towers in ((3, 1), (4, 1), (4, 2)):
        for problem in random_problems(6, n, towers, "two_arm", seed=n * 10 + towers):
            assert one_at_a_time_moves(problem) == brute(problem)
            assert one_at_a_time_moves(problem) >= optimal_moves(problem)
    for problem in random_problems(4, 4, 2, "one_arm", seed=3):
        assert one_at_a_time_moves(problem) == bfs_optimal_moves(problem)


def test_the_one_arm_variant_of_towers_tr_for_the_parallelism_benchmark() -> None:
    source = (ROOT / "programs" / "towers.tr").read_text(encoding="utf-8")
    variant = one_arm_variant(source)
    assert "reaches(left, right_table)" in variant
    assert "reaches(right," not in variant
    compile_source(variant, "towers_one_arm.tr")
    with pytest.raises(ValueError):
        one_arm_variant(source.replace("reaches(right, right_table)", ""))


# ---------------------------------------------------------------- trc run --world symbolic


def test_trc_run_the_paper_scenario_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(
        [
            "run",
            str(ROOT / "programs" / "towers.tr"),
            "--world",
            "symbolic",
            "--scenario",
            str(ROOT / "robot" / "scenarios" / "paper_labcot.toml"),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    assert "paper_labcot: goal REACHED at" in out
    assert "person: move l to left_table at 7" in out  # the interventions, as they happen
    assert "lab: build([l, a, b], right_table) #7: next(Bs, T, B, S) ~> put(B, S, T, Bs)" in out
    assert "world: started pickup(left, b)" in out
    assert "3 interventions handled" in out and "0 clashes" in out
    # a rule written over two lines is shown whole; a comment after one is not shown
    assert (
        "lab: pick_up(left, b, left_table, [l, a, b]) #2: true ~> pickup(A, X) ++ "
        "forget(lifted(X, _)), remember(lifted(X, Bs)), forget(lifting(_, A)), "
        "remember(lifting(X, A))\n" in out
    )
    assert "#2: holding(A, _) ~> ()\n" in out


def test_trc_run_quiet_trace_and_task_override(tmp_path: Path, capsys) -> None:
    trace = tmp_path / "trace.jsonl"
    code = cli.main(
        [
            "run",
            str(ROOT / "programs" / "tower.tr"),
            "--world",
            "symbolic",
            "--scenario",
            "reverse_tower",
            "--quiet",
            "--trace",
            str(trace),
            "--task",
            "bottom=make_tower([b, a])",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "goal REACHED" in out and "started" not in out  # quiet: the summary only
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert {"task": "bottom", "call": "make_tower([b, a])"}.items() <= events[0].items()


def test_trc_run_exits_1_when_the_goal_is_not_reached(capsys) -> None:
    # The two-arm program in the one-arm world: it commands arms and tables
    # that world does not have, which the world ignores.
    code = cli.main(
        [
            "run",
            str(ROOT / "programs" / "towers.tr"),
            "--world",
            "symbolic",
            "--scenario",
            "sussman",
            "--task",
            "abc=build([a, b, c], left_table)",
            "--quiet",
        ]
    )
    captured = capsys.readouterr()
    assert code == 1
    assert "goal NOT reached" in captured.out
    assert "one_arm world, for programs/tower.tr" in captured.err


def test_the_programs_run_on_their_own_as_agents(tmp_path: Path, capsys) -> None:
    """Without a scenario, towers.tr builds the paper's towers (its ``task``
    declarations) for whatever simulator sends it percepts (LANGUAGE.md 6)."""
    script = tmp_path / "paper.jsonl"
    world = load_scenario("paper_labcot").make_world(person=False)
    facts = [format_term(f) for f in world.percepts()]
    script.write_text(json.dumps({"time": 0.0, "percepts": facts}) + "\n", encoding="utf-8")
    assert cli.main(["run", str(ROOT / "programs" / "towers.tr"), "--percepts", str(script)]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    # Both arms at once from the start: b for LAB and t for COT, each on its
    # way to the shared table (the table is held only for each putdown there).
    assert lines[0]["start"] == ["pickup(left, b)", "pickup(right, t)"]


def test_the_pybullet_world_is_dispatched_and_reports_a_bad_scenario(capsys) -> None:
    program = load_program(ROOT / "programs" / "towers.tr")
    args = argparse.Namespace(world="pybullet", scenario="no_such_scenario", quiet=True, trace=None)
    assert run_world(program, None, args) == 2
    assert "no_such_scenario" in capsys.readouterr().err


def test_unknown_blocks_are_reported_once_and_the_run_goes_on(tmp_path: Path, capsys) -> None:
    """A program that knows only the paper's six blocks, in a world where the
    person brings in a seventh, x, and moves it about."""
    source = (ROOT / "programs" / "towers.tr").read_text(encoding="utf-8")
    letters = ", ".join("abcdefghijklmnopqrstuvwxyz")
    declared = re.compile(r"^type block( *)= \{" + letters + r"\}$", re.M)
    assert declared.search(source)
    program = compile_source(
        declared.sub(r"type block\1= {a, b, c, l, o, t}", source), "towers_six.tr"
    )
    scenario = (ROOT / "robot" / "scenarios" / "paper_labcot.toml").read_text(encoding="utf-8")
    scenario += '\n[[person]]\ndo = "add x to shared_table at 2"\n'
    scenario += '\n[[person]]\ndo = "move x to right_table at 6"\n'
    path = tmp_path / "paper_with_x.toml"
    path.write_text(scenario, encoding="utf-8")
    args = argparse.Namespace(world="symbolic", scenario=str(path), quiet=True, trace=None)
    assert run_world(program, None, args) == 0
    captured = capsys.readouterr()
    reports = [line for line in captured.err.splitlines() if "unknown to the program" in line]
    assert len(reports) == 1, captured.err
    assert "x (in on(x, shared_table))" in reports[0]
    assert "1 unknown percept(s) ignored" in captured.out


# ---------------------------------------------------------------- the golden trace


def paper_trace() -> str:
    """The paper's scenario, person included: every trace event of the program
    and every event of the world, in order, one JSON object a line."""
    scenario = load_scenario("paper_labcot")
    lines: list[str] = []
    trace = Trace()
    trace.listeners.append(lambda event: lines.append(json.dumps(event)))
    seen = 0

    def world_events(world: BlocksWorld, agent: Agent) -> None:
        nonlocal seen
        for event in world.events[seen:]:
            lines.append(json.dumps({"time": event.time, "world": event.kind, "text": event.text}))
        seen = len(world.events)

    result = run(scenario, on_update=world_events, trace=trace)
    world_events(result.world, result.agent)
    lines.append(
        json.dumps(
            {
                "time": result.time,
                "reached": result.reached,
                "moves": result.moves,
                "final": result.world.render(),
                "tasks": [f"{n} = {format_term(c)}" for n, c in result.agent.running_tasks()],
            }
        )
    )
    return "".join(line + "\n" for line in lines)


def test_the_paper_run_matches_its_golden_trace() -> None:
    assert paper_trace() == GOLDEN.read_text(encoding="utf-8")


if __name__ == "__main__":
    if "--write" in sys.argv:
        GOLDEN.write_text(paper_trace(), encoding="utf-8")
        print(f"wrote {GOLDEN.relative_to(ROOT)}")
    else:
        sys.stdout.write(paper_trace())
