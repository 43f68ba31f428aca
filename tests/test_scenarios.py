"""Every shipped scenario loads and is consistent; the format's errors are caught."""

from __future__ import annotations

import re

import pytest

from bench.optimal import Problem, optimal_moves
from bench.plan_quality import naive_policy, run_reactive
from robot.scenario import (
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_names,
)
from trlang.terms import format_term

NAMES = scenario_names()


def test_the_required_scenarios_exist() -> None:
    assert {"paper_labcot", "two_small", "sussman", "reverse_tower"} <= set(NAMES)
    kinds = [load_scenario(n).kind.name for n in NAMES]
    assert kinds.count("one_arm") >= 3 and kinds.count("two_arm") >= 4


@pytest.mark.parametrize("name", NAMES)
def test_scenario_is_consistent(name: str) -> None:
    text = (SCENARIO_DIR / f"{name}.toml").read_text()
    assert text.startswith("# Scenario format") and "TOP FIRST" in text.split("\n\n")[0]
    sc = load_scenario(name)
    assert sc.name == name and sc.description
    world = sc.make_world()
    blocks = set(world.blocks())
    goal_blocks = [b for g in sc.goals for b in g.blocks]
    assert len(goal_blocks) == len(set(goal_blocks))
    assert set(goal_blocks) <= blocks
    assert all(sc.kind.is_table(g.table) for g in sc.goals)
    assert not sc.is_goal(world)
    for edit in sc.edits:
        assert edit.place is None or sc.kind.is_table(edit.place) or len(edit.place) == 1
    claim = re.search(r"Optimal(?: without the person)?: (\d+) moves", sc.description)
    if claim:
        assert optimal_moves(Problem.from_scenario(sc)) == int(claim[1])


@pytest.mark.parametrize("name", NAMES)
def test_the_baseline_policy_finishes_every_scenario_without_clashes(name: str) -> None:
    sc = load_scenario(name)
    world = run_reactive(sc.make_world(), naive_policy(sc.kind, sc.goals), sc.goals, step=0.5)
    assert sc.is_goal(world)
    assert world.clashes == 0
    assert world.moves >= optimal_moves(Problem.from_scenario(sc)) or sc.edits


def test_tasks_and_programs_derive_from_the_goals() -> None:
    paper = load_scenario("paper_labcot")
    assert paper.program() == "programs/towers.tr"
    assert [format_term(t) for t in paper.tasks()] == [
        "build([l, a, b], right_table)",
        "build([c, o, t], left_table)",
    ]
    sussman = load_scenario("sussman")
    assert sussman.program() == "programs/tower.tr"
    assert [format_term(t) for t in sussman.tasks()] == ["make_tower([a, b, c])"]
    assert sussman.goals[0].table == "table"


def test_the_paper_demonstration() -> None:
    sc = load_scenario("paper_labcot")
    assert sc.kind.name == "two_arm"
    assert {(g.blocks, g.table) for g in sc.goals} == {
        (("l", "a", "b"), "right_table"),
        (("c", "o", "t"), "left_table"),
    }
    tables = {sc.make_world().table_of(b) for b in "labcot"}
    assert tables == {"left_table", "shared_table", "right_table"}
    notes = [e.note for e in sc.edits]
    assert sum(n.startswith("help") for n in notes) >= 1
    assert sum(n.startswith("hinder") for n in notes) >= 2


def test_two_small() -> None:
    sc = load_scenario("two_small")
    assert [len(g.blocks) for g in sc.goals] == [2, 2]
    assert [e.note.split(":")[0] for e in sc.edits] == ["hinder"]


def test_layouts_are_written_top_first() -> None:
    sc = parse_scenario(
        """
        world = "two_arm"
        [layout]
        left_table = [["a", "b", "c"]]
        [holding]
        right = "d"
        [[goal]]
        tower = ["c", "b", "a"]
        table = "right_table"
        """
    )
    assert sc.on == {"a": "b", "b": "c", "c": "left_table"}
    assert sc.holding == {"right": "d"}
    assert sc.make_world().stacks()["left_table"] == [["a", "b", "c"]]


def test_load_by_path(tmp_path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('world = "one_arm"\n[layout]\ntable = [["a"]]\n[[goal]]\ntower = ["a"]\n')
    sc = load_scenario(path)
    assert sc.name == "mine" and sc.path == path
    with pytest.raises(ScenarioError, match="known: "):
        load_scenario("no_such_scenario")


_ONE = "[layout]\nleft_table = [['a']]\n[[goal]]\ntower = ['a']\ntable = 'left_table'\n"


@pytest.mark.parametrize(
    ("body", "reason"),
    [
        ("world = 'three_arm'", "world must be one of"),
        ("[layout]\ntable = [['a']]\n[[goal]]\ntower = ['a']", "not a table of the two_arm"),
        (_ONE.replace("[['a']]", "[['a'], ['a']]"), "twice"),
        (_ONE.replace("tower = ['a']", "tower = ['b']"), "not in the initial"),
        (_ONE.replace("'left_table'", "'table'"), "goal table"),
        (_ONE + "[[goal]]\ntower = ['a']\ntable = 'right_table'", "two goal towers"),
        ("[layout]\nleft_table = [['a']]", "no \\[\\[goal\\]\\]"),
        (_ONE.replace("'a'", "'A'"), "not a block name"),
        (_ONE + "[[person]]\ndo = 'move a somewhere'", "bad person edit"),
        (_ONE + "[[person]]\ndo = 'move q to left_table at 1'", "no block 'q'"),
        (_ONE + "[[person]]\ndo = 'move a to floor at 1'", "not a place"),
        ("colour = 'red'", "unknown keys"),
        ("[layout", "Expected"),
    ],
)
def test_malformed_scenarios_are_refused(body: str, reason: str) -> None:
    with pytest.raises(ScenarioError, match=reason):
        parse_scenario(body, "bad")
