"""The symbolic blocks world against BLOCKS.md: percepts, durative actions, clashes, person."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.blocks import (
    ONE_ARM,
    TWO_ARM,
    BlocksWorld,
    BlocksWorldNode,
    Edit,
    GoalTower,
    goal_reached,
    world_connection,
    world_percepts,
)
from trlang.runtime.hierarchy import Hierarchy, Node
from trlang.terms import format_term, parse_term


def paper_world(**kw) -> BlocksWorld:
    return BlocksWorld(
        TWO_ARM,
        {
            "b": "c",
            "c": "left_table",
            "a": "shared_table",
            "l": "shared_table",
            "t": "right_table",
            "o": "right_table",
        },
        **kw,
    )


def shown(world: BlocksWorld) -> list[str]:
    return [format_term(p) for p in world.percepts()]


def kinds(world: BlocksWorld) -> list[str]:
    return [e.kind for e in world.events]


def pickup(arm: str, block: str) -> tuple:
    return ("pickup", arm, block)


def putdown(arm: str, place: str) -> tuple:
    return ("putdown", arm, place)


# ---------------------------------------------------------------- percepts


def test_percepts_are_the_blocks_md_snapshot_in_canonical_form() -> None:
    world = paper_world(holding={"right": "x"})
    assert shown(world) == [
        "on(a, shared_table)",
        "on(b, c)",
        "on(c, left_table)",
        "on(l, shared_table)",
        "on(o, right_table)",
        "on(t, right_table)",
        "holding(right, x)",
    ]
    assert [parse_term(s) for s in shown(world)] == world.percepts()
    assert world_percepts(world) == frozenset(world.percepts())


def test_held_block_has_no_on_percept() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "b")}, 0.0)
    world.advance(1.0)
    assert "holding(left, b)" in shown(world)
    assert not any(s.startswith("on(b,") for s in shown(world))
    assert "on(c, left_table)" in shown(world)


# ---------------------------------------------------------------- durative actions


def test_pickup_takes_its_duration_and_completes_at_an_exact_time() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "b")}, 0.0)
    assert world.running() == {"left": pickup("left", "b")}
    assert world.next_event_time() == 1.0
    world.advance(0.99)
    assert world.place_of("b") == "c"
    world.advance(1.0)
    assert world.holding("left") == "b"
    assert [(e.time, e.kind) for e in world.events] == [(0.0, "start"), (1.0, "done")]
    assert world.next_event_time() is None
    assert world.pickups == 1 and world.moves == 0


def test_stepping_by_a_tenth_completes_on_the_tenth_step() -> None:
    world = paper_world()
    t = 0.0
    for _ in range(10):
        world.set_actions({pickup("left", "b")}, t)
        t += 0.1
        world.advance(t)
    assert world.holding("left") == "b"


def test_putdown_counts_a_move_and_durations_are_configurable() -> None:
    world = paper_world(duration=2.5)
    world.set_actions({pickup("left", "b")}, 0.0)
    world.set_actions({putdown("left", "shared_table")}, 2.5)
    assert world.next_event_time() == 5.0
    world.advance(5.0)
    assert world.place_of("b") == "shared_table" and world.holding("left") is None
    assert world.moves == 1


def test_stopped_early_the_world_is_unchanged_and_a_restart_takes_the_full_time() -> None:
    world = paper_world()
    before = world.percepts()
    world.set_actions({pickup("left", "b")}, 0.0)
    world.set_actions(set(), 0.6)
    assert world.percepts() == before
    assert kinds(world) == ["start", "stopped"]
    world.set_actions({pickup("left", "b")}, 2.0)
    world.advance(2.9)
    assert world.percepts() == before
    world.advance(3.0)
    assert world.holding("left") == "b"


def test_a_completed_action_still_commanded_does_nothing_more() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "b")}, 0.0)
    world.advance(10.0)
    world.set_actions({pickup("left", "b")}, 11.0)
    assert kinds(world) == ["start", "done"]
    assert world.holding("left") == "b"


@pytest.mark.parametrize(
    ("action", "reason"),
    [
        (pickup("left", "c"), "not clear"),
        (pickup("left", "t"), "cannot reach right_table"),
        (pickup("right", "z"), "no block z"),
        (pickup("left", "left_table"), "no block left_table"),
        (putdown("left", "shared_table"), "holding nothing"),
        (("push", "left", "a"), "not an action"),
        ("idle", "not an action"),
        ((), "not an action"),
        (pickup("middle", "a"), "no arm middle"),
        (("pickup", "left"), "takes an arm"),
    ],
)
def test_an_action_whose_preconditions_fail_is_ignored_visibly(action: tuple, reason: str) -> None:
    world = paper_world()
    before = world.percepts()
    world.set_actions({action}, 0.0)
    world.advance(5.0)
    world.set_actions({action}, 5.0)  # still the same command: reported once
    assert world.percepts() == before
    assert [e.kind for e in world.events] == ["ignored"]
    assert reason in world.events[0].text


@pytest.mark.parametrize(
    ("place", "reason"),
    [
        ("right_table", "cannot reach right_table"),
        ("c", "not clear"),
        ("t", "cannot reach right_table"),
        ("table", "not a table or a block"),
    ],
)
def test_putdown_needs_a_reachable_table_or_clear_block(place: str, reason: str) -> None:
    world = paper_world(holding={"left": "x"})
    world.set_actions({putdown("left", place)}, 0.0)
    world.advance(2.0)
    assert world.holding("left") == "x"
    assert reason in world.events[-1].text


def test_putdown_on_a_clear_block_on_a_reachable_table() -> None:
    world = paper_world(holding={"left": "x"})
    world.set_actions({putdown("left", "a")}, 0.0)
    world.advance(1.0)
    assert world.place_of("x") == "a" and world.is_clear("x") and not world.is_clear("a")


def test_pickup_while_holding_is_ignored() -> None:
    world = paper_world(holding={"left": "x"})
    world.set_actions({pickup("left", "a")}, 0.0)
    assert "already holding x" in world.events[-1].text


def test_an_ignored_action_starts_once_its_preconditions_hold() -> None:
    world = paper_world(edits=[Edit(0.5, "move", "b", "left_table")])
    world.set_actions({pickup("left", "c")}, 0.0)
    assert world.running() == {}
    world.advance(1.4)
    assert world.running() == {"left": pickup("left", "c")}
    world.advance(1.5)
    assert world.holding("left") == "c"
    assert kinds(world) == ["ignored", "person", "start", "done"]


def test_an_arm_does_one_action_at_a_time() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "b"), pickup("left", "a")}, 0.0)
    assert world.running() == {}
    assert kinds(world) == ["ignored", "ignored"]
    assert all("conflicting" in e.text for e in world.events)

    world = paper_world()
    world.set_actions({pickup("left", "b")}, 0.0)
    world.set_actions({pickup("left", "b"), putdown("left", "shared_table")}, 0.5)
    assert "busy" in world.events[-1].text
    world.advance(1.0)  # the pickup completes, then the waiting putdown can start
    assert world.running() == {"left": putdown("left", "shared_table")}
    world.advance(2.0)
    assert world.place_of("b") == "shared_table"


def test_arms_work_in_parallel_on_their_own_tables_without_clashing() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "b"), pickup("right", "t")}, 0.0)
    world.advance(1.0)
    assert world.holding("left") == "b" and world.holding("right") == "t"
    assert world.clashes == 0


def test_two_arms_on_the_shared_table_at_once_is_a_clash() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "a")}, 0.0)
    world.set_actions({pickup("left", "a"), pickup("right", "l")}, 0.5)
    assert world.clashes == 1
    clash = [e for e in world.events if e.kind == "clash"]
    assert len(clash) == 1 and clash[0].time == 0.5 and "shared_table" in clash[0].text
    world.advance(1.5)
    assert world.holding("left") == "a" and world.holding("right") == "l"
    # one after the other is no clash
    world.set_actions({putdown("left", "shared_table")}, 2.0)
    world.set_actions({putdown("right", "shared_table")}, 3.0)
    world.advance(4.0)
    assert world.clashes == 1


def test_an_arm_cannot_pick_or_cover_a_block_the_other_arm_is_engaged_with() -> None:
    world = paper_world()
    world.set_actions({pickup("left", "a"), pickup("right", "a")}, 0.0)
    assert world.running() == {"left": pickup("left", "a")}
    assert "left is picking it up" in world.events[-1].text

    world = paper_world(holding={"left": "x", "right": "y"})
    world.set_actions({putdown("left", "a"), putdown("right", "a")}, 0.0)
    assert world.running() == {"left": putdown("left", "a")}
    assert "left is putting a block on it" in world.events[-1].text


# ---------------------------------------------------------------- the person


def test_edit_text_form() -> None:
    assert Edit.parse("move a to b at 2.5") == Edit(2.5, "move", "a", "b")
    assert Edit.parse("add x to shared_table at 3", "help") == Edit(
        3.0, "add", "x", "shared_table", "help"
    )
    assert Edit.parse("remove a at 4") == Edit(4.0, "remove", "a")
    assert str(Edit.parse("move a to b at 2.5")) == "move a to b at 2.5"
    with pytest.raises(ValueError, match="bad person edit"):
        Edit.parse("throw a at 3")


def test_legal_person_edits_apply_at_their_time() -> None:
    world = paper_world(
        edits=[
            Edit(1.0, "move", "l", "a"),
            Edit(2.0, "add", "z", "left_table"),
            Edit(3.0, "remove", "o"),
        ]
    )
    assert world.next_event_time() == 1.0
    world.advance(1.5)
    assert world.place_of("l") == "a" and world.place_of("z") is None
    world.advance(3.0)
    assert world.place_of("z") == "left_table" and "o" not in world.blocks()
    assert [(e.time, e.kind) for e in world.events] == [
        (1.0, "person"),
        (2.0, "person"),
        (3.0, "person"),
    ]


@pytest.mark.parametrize(
    ("edit", "reason"),
    [
        ("move c to left_table at 1", "c is not clear"),
        ("move a to c at 1", "c is not clear"),
        ("move a to a at 1", "not a table or a block"),
        ("move a to table at 1", "not a table or a block"),
        ("move a to shared_table at 1", "already on shared_table"),
        ("move z to left_table at 1", "no block z"),
        ("add a to left_table at 1", "already in the world"),
        ("remove c at 1", "not clear"),
        ("add A to left_table at 1", "not a block name"),
    ],
)
def test_illegal_person_edits_are_skipped_and_reported(edit: str, reason: str) -> None:
    world = paper_world(edits=[Edit.parse(edit)])
    before = world.percepts()
    world.advance(2.0)
    assert world.percepts() == before
    assert [e.kind for e in world.events] == ["person_skipped"]
    assert reason in world.events[0].text


def test_the_person_leaves_alone_what_an_arm_is_engaged_with() -> None:
    # the block being picked, the block held, and the block a putdown aims at
    world = paper_world(edits=[Edit(0.5, "move", "b", "shared_table")])
    world.set_actions({pickup("left", "b")}, 0.0)
    world.advance(1.0)
    assert world.holding("left") == "b"
    assert "left is picking it up" in world.events[1].text

    world = paper_world(edits=[Edit(0.5, "move", "l", "a")])
    world.set_actions({pickup("left", "a")}, 0.0)
    world.advance(1.0)
    assert world.holding("left") == "a" and world.place_of("l") == "shared_table"

    world = paper_world(holding={"left": "x"}, edits=[Edit(0.5, "move", "x", "left_table")])
    world.advance(1.0)
    assert world.holding("left") == "x" and "left holds it" in world.events[0].text

    world = paper_world(
        holding={"left": "x"},
        edits=[Edit(0.5, "move", "a", "right_table"), Edit(0.6, "move", "l", "a")],
    )
    world.set_actions({putdown("left", "a")}, 0.0)
    world.advance(1.0)
    assert world.place_of("x") == "a" and world.place_of("a") == "shared_table"
    assert kinds(world) == ["start", "person_skipped", "person_skipped", "done"]


def test_edits_and_completions_at_the_same_instant_completions_first() -> None:
    world = paper_world(edits=[Edit(1.0, "move", "c", "shared_table")])
    world.set_actions({pickup("left", "b")}, 0.0)
    world.advance(1.0)
    assert world.holding("left") == "b" and world.place_of("c") == "shared_table"


# ---------------------------------------------------------------- one arm, layouts, goals


def test_the_one_arm_world() -> None:
    world = BlocksWorld(ONE_ARM, {"c": "a", "a": "table", "b": "table"})
    assert ONE_ARM.arms == ("left",) and ONE_ARM.tables == ("table",)
    assert shown(world) == ["on(a, table)", "on(b, table)", "on(c, a)"]
    world.set_actions({pickup("right", "c")}, 0.0)
    assert "no arm right" in world.events[-1].text
    world.set_actions({pickup("left", "c")}, 0.0)
    world.set_actions({putdown("left", "left_table")}, 1.0)
    assert "not a table or a block" in world.events[-1].text
    world.set_actions({putdown("left", "table")}, 1.0)
    world.advance(2.0)
    assert shown(world) == ["on(a, table)", "on(b, table)", "on(c, table)"]
    assert world.moves == 1 and world.clashes == 0


@pytest.mark.parametrize(
    ("on", "holding", "reason"),
    [
        ({"a": "b", "b": "a"}, {}, "cycle"),
        ({"a": "c", "b": "c", "c": "table"}, {}, "both on c"),
        ({"a": "floor"}, {}, "not a table or block"),
        ({"A": "table"}, {}, "not a block name"),
        ({"a": "table"}, {"left": "a"}, "both held and on"),
        ({"a": "b"}, {"left": "b"}, "held"),
        ({}, {"right": "a"}, "no arm right"),
    ],
)
def test_impossible_layouts_are_refused(on: dict, holding: dict, reason: str) -> None:
    with pytest.raises(ValueError, match=reason):
        BlocksWorld(ONE_ARM, on, holding)


def test_goal_reached_needs_towers_standing_alone_and_empty_arms() -> None:
    goals = [GoalTower(("a", "b"), "left_table")]
    done = {"a": "b", "b": "left_table", "c": "right_table"}
    assert goal_reached(BlocksWorld(TWO_ARM, done), goals)
    assert not goal_reached(
        BlocksWorld(TWO_ARM, {"a": "b", "b": "left_table"}, {"left": "c"}), goals
    )
    assert not goal_reached(BlocksWorld(TWO_ARM, {**done, "c": "a"}), goals)  # top not clear
    assert not goal_reached(BlocksWorld(TWO_ARM, {**done, "b": "shared_table"}), goals)
    assert not goal_reached(BlocksWorld(TWO_ARM, {"a": "b", "b": "c", "c": "left_table"}), goals)


def test_stacks_and_render_show_towers_top_first() -> None:
    world = paper_world(holding={"right": "x"})
    assert world.stacks()["left_table"] == [["b", "c"]]
    assert world.render() == (
        "left_table: [b,c]  shared_table: [a] [l]  right_table: [o] [t]  right holds x"
    )


# ---------------------------------------------------------------- the world as node N0


class _Commander(Node):
    """Commands one fixed action set, like a TR node would."""

    def __init__(self, actions: frozenset) -> None:
        super().__init__("tr")
        self.actions = actions
        self.seen: list[frozenset] = []

    def initial_belief(self) -> frozenset:
        return frozenset()

    def initial_policy(self):
        return lambda belief: self.actions

    def observation_update(self, observations: frozenset, belief: frozenset) -> frozenset:
        self.seen.append(observations)
        return observations


def test_world_node_in_a_hierarchy() -> None:
    world = paper_world()
    top = _Commander(frozenset({pickup("left", "b")}))
    active = Hierarchy(
        [BlocksWorldNode(world, step=0.25), top],
        world="world",
        connections=[world_connection("tr")],
    ).start()
    assert active.node("world").belief is world
    for _ in range(4):
        active.update()
    assert world.time == 1.0 and world.holding("left") == "b"
    assert top.seen[0] == frozenset(paper_world().percepts())
    assert active.node("world").actions == frozenset({pickup("left", "b")})
    active.update()
    assert ("holding", "left", "b") in top.seen[-1]


# ---------------------------------------------------------------- invariants under any commands

_ACTIONS = [pickup(arm, b) for arm in ("left", "right") for b in "abclot"] + [
    putdown(arm, p)
    for arm in ("left", "right")
    for p in ("left_table", "shared_table", "right_table", *"abclot")
]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.0, 1.5, allow_nan=False),
            st.frozensets(st.sampled_from(_ACTIONS), max_size=3),
        ),
        max_size=25,
    )
)
def test_any_command_sequence_keeps_the_world_consistent(script) -> None:
    world = paper_world(edits=[Edit(2.0, "move", "l", "a"), Edit(4.0, "move", "o", "shared_table")])
    for gap, actions in script:
        world.set_actions(actions, world.time + gap)
        held = {a: b for a in TWO_ARM.arms if (b := world.holding(a))}
        BlocksWorld(TWO_ARM, world.layout(), held)  # raises if the layout became impossible
        assert world.blocks() == tuple("abclot")
    done = [e for e in world.events if e.kind == "done"]
    assert world.moves == sum("putdown" in e.text for e in done)
    assert world.pickups == sum("pickup" in e.text for e in done)
    assert not any(e.kind == "failed" for e in world.events)
