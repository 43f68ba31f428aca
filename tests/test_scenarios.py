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
        (_ONE + "[[person]]\ndo = 'pass hand over moon at 1 for 2'", "'moon' is not a table"),
        (_ONE + "[[person]]\ndo = 'pass hand over left_table at 1'", "bad person edit"),
        (_ONE + "[[person]]\ndo = 'pass hand over left_table at 1 for 0'", "bad duration"),
        (_ONE + "[[person]]\ndo = 'remove a at 1 for 2'", "bad person edit"),
        (_ONE + "[conditions]\nyaw = -0.1", "conditions.yaw must be between 0"),
        (_ONE + "[conditions]\nbrightness = 'half'", "conditions.brightness must be a number"),
        (_ONE + "[conditions]\npixel_noise = 256", "pixel_noise must be between 0 and 255"),
        (_ONE + "[conditions]\nshadows = 'yes'", "shadows must be true or false"),
        (_ONE + "[conditions]\nlight = { direction = [0, 0, 0] }", "not all 0"),
        (_ONE + "[conditions]\nlight = { ambient = 2 }", "ambient must be between 0 and 1"),
        (_ONE + "[conditions]\nlight = { colour = 1 }", "conditions.light takes"),
        (_ONE + "[conditions]\nfog = true", "unknown keys in \\[conditions\\]"),
        (_ONE + "[random_person]\nseed = 3", "moves is needed"),
        (_ONE + "[random_person]\nmoves = 2.5", "random_person.moves must be a whole"),
        (_ONE + "[random_person]\nmoves = 2\nfrom = 5\nto = 1", "random_person.to must be"),
    ],
)
def test_malformed_scenarios_are_refused(body: str, reason: str) -> None:
    with pytest.raises(ScenarioError, match=reason):
        parse_scenario(body, "bad")


def test_conditions_hand_and_random_person_are_read() -> None:
    text = _ONE + (
        "[[person]]\ndo = 'pass hand over left_table at 2 for 3.5'\n"
        "[random_person]\nmoves = 3\nseed = 4\nfrom = 1\nto = 9\n"
        "[conditions]\nyaw = 0.7\nbrightness = 0.5\npixel_noise = 8\nshadows = true\n"
        "light = { direction = [1, 0, 2], ambient = 0.3 }\n"
    )
    scenario = parse_scenario(text, "ok")
    c = scenario.conditions
    assert (c.yaw, c.brightness, c.pixel_noise, c.shadows) == (0.7, 0.5, 8.0, True)
    assert c.light.direction == (1.0, 0.0, 2.0)
    assert (c.light.ambient, c.light.diffuse) == (0.3, 0.4)
    hand = [e for e in scenario.edits if e.op == "hand"]
    assert [(e.place, e.time, e.duration) for e in hand] == [("left_table", 2.0, 3.5)]
    randoms = [e for e in scenario.edits if e.op == "random"]
    assert len(randoms) == 3 and all(1.0 <= e.time <= 9.0 for e in randoms)
    assert parse_scenario(text, "ok").edits == scenario.edits  # the same seed, the same


def test_a_random_person_makes_legal_moves_the_same_way_each_time() -> None:
    text = _ONE.replace("[['a']]", "[['a'], ['b'], ['c']]") + (
        "[random_person]\nmoves = 4\nseed = 11\nfrom = 0.5\nto = 3\n"
    )
    runs = []
    for _ in range(2):
        world = parse_scenario(text, "r").make_world()
        world.advance(4.0)
        moved = [e.text for e in world.events if e.kind in ("person", "person_skipped")]
        runs.append(moved)
    assert runs[0] == runs[1]
    assert len(runs[0]) == 4
    assert all(t.startswith("move ") for t in runs[0]), runs[0]
