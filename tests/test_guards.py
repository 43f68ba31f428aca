"""The guard engine: each construct, the order of solutions, recursion,
indexing and arithmetic, through queries against a belief store."""

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.bench_pytrees import tower_source
from trlang.errors import TRRuntimeError
from trlang.fast import accelerate
from trlang.program import compile_source
from trlang.query import query
from trlang.runtime.agent import Agent
from trlang.terms import String, format_term, make_list, parse_term

BLOCKS = """
type block = {a, b, c, d}
type table = {left_table, right_table}
type place = block | table
type level = 0..3

percept on(block, place), holding(block), weight(block, num)
belief  marked(block)
rel     tower(list(block)), clear(place), above(block, place), heavy(block)

reaches(left, left_table)
reaches(right, right_table)
reaches(right, left_table)

clear(P)             <= place(P) & not on(_, P)
tower([B])           <= on(B, T) & table(T)
tower([B1, B2 | Bs]) <= on(B1, B2) & tower([B2 | Bs])
above(X, Y)          <= on(X, Y)
above(X, Y)          <= on(X, Z) & above(Z, Y)
heavy(B)             <= weight(B, W) & W > 2

proc idle { true ~> () }
"""


def agent_with(percepts: list[str]) -> Agent:
    agent = Agent(compile_source(BLOCKS, "blocks.tr"), tasks=[])
    agent.sense(0.0, percepts=[parse_term(p) for p in percepts])
    return agent


STACK = ["on(a, b)", "on(b, c)", "on(c, left_table)", "on(d, right_table)"]


def values(solutions: list[dict], var: str) -> list[str]:
    return [format_term(s[var]) for s in solutions]


def test_percepts_come_in_the_order_of_the_snapshot() -> None:
    agent = agent_with(["on(d, right_table)", "on(a, b)", "on(b, c)", "on(c, left_table)"])
    assert values(query(agent, "on(X, _)"), "X") == ["d", "a", "b", "c"]


def test_static_facts_in_source_order() -> None:
    agent = agent_with([])
    assert values(query(agent, "reaches(right, T)"), "T") == ["right_table", "left_table"]


def test_first_argument_bound_uses_index_and_finds_matches() -> None:
    agent = agent_with(STACK)
    assert values(query(agent, "on(b, P)"), "P") == ["c"]
    assert query(agent, "on(a, c)") == []
    assert query(agent, "on(a, b)") == [{}]


def test_conjunction_left_to_right_with_backtracking() -> None:
    agent = agent_with(STACK)
    sols = query(agent, "on(X, Y) & on(Y, Z)")
    assert [(values([s], "X")[0], values([s], "Z")[0]) for s in sols] == [
        ("a", "c"),
        ("b", "left_table"),
    ]


def test_negation_as_failure_with_local_variables() -> None:
    agent = agent_with(STACK)
    assert values(query(agent, "block(X) & not on(_, X)"), "X") == ["a", "d"]
    assert values(query(agent, "on(X, _) & not (on(X, Y) & table(Y))"), "X") == ["a", "b"]


def test_forall() -> None:
    agent = agent_with(STACK)
    assert query(agent, "forall(on(X, Y) => block(X))") == [{}]
    assert query(agent, "forall(on(X, Y) => block(Y))") == []
    # right_table has d on it, not c
    assert values(query(agent, "table(T) & forall(on(X, T) => X = c)"), "T") == ["left_table"]
    assert query(agent, "forall(on(X, left_table) => X = c)") == [{}]


def test_recursive_relation_and_lists() -> None:
    agent = agent_with(STACK)
    assert query(agent, "tower([a, b, c])") == [{}]
    assert query(agent, "tower([a, c])") == []
    # clauses in source order, facts in percept order, depth first
    assert values(query(agent, "tower(T)"), "T") == ["[c]", "[d]", "[a, b, c]", "[b, c]"]
    assert values(query(agent, "above(a, P)"), "P") == ["b", "c", "left_table"]


def test_relation_with_negation() -> None:
    agent = agent_with(STACK)
    assert values(query(agent, "clear(P)"), "P") == ["a", "d"]


def test_type_names_test_and_enumerate() -> None:
    agent = agent_with([])
    assert values(query(agent, "place(P)"), "P") == [
        "a",
        "b",
        "c",
        "d",
        "left_table",
        "right_table",
    ]
    assert query(agent, "level(2)") == [{}]
    assert query(agent, "level(4)") == []
    assert query(agent, "block(left_table)") == []
    assert query(agent, "int(3) & num(2.5) & atom(x)") == [{}]


def test_unification_and_disunification() -> None:
    agent = agent_with([])
    assert values(query(agent, "[H | T] = [a, b, c]"), "T") == ["[b, c]"]
    assert query(agent, "f(X, b) = f(a, X)") == []
    assert query(agent, "a \\= b") == [{}]
    assert query(agent, "X \\= b") == []


@pytest.mark.parametrize(
    ("expr", "value"),
    [
        ("X is 1 + 2 * 3", "7"),
        ("X is (1 + 2) * 3", "9"),
        ("X is 4 / 2", "2"),
        ("X is 3 / 2", "1.5"),
        ("X is 7 // 2", "3"),
        ("X is -7 // 2", "-3"),
        ("X is 7 mod 3", "1"),
        ("X is -7 mod 3", "2"),
        ("X is abs(-3) + max(2, 5) - min(2, 5)", "6"),
        ("X is sqrt(16)", "4.0"),
        ("X is -(2)", "-2"),
        ("X is 10 - 2 - 3", "5"),
    ],
)
def test_arithmetic(expr: str, value: str) -> None:
    agent = agent_with([])
    assert values(query(agent, expr), "X") == [value]


def test_comparisons() -> None:
    agent = agent_with(["weight(a, 3)", "weight(b, 1.5)"])
    assert values(query(agent, "heavy(B)"), "B") == ["a"]
    assert query(agent, "1 < 2 & 2 =< 2 & 3 >= 1 & 2 > 1 & 1 + 1 =:= 2 & 1 =\\= 2") == [{}]
    assert query(agent, "2 < 1") == []


def test_arithmetic_on_unbound_variable_is_an_error() -> None:
    agent = agent_with([])
    with pytest.raises(TRRuntimeError, match="unbound"):
        query(agent, "X > 1")


def test_builtin_relations() -> None:
    agent = agent_with(STACK)
    assert values(query(agent, "member(X, [c, a, b])"), "X") == ["c", "a", "b"]
    assert values(query(agent, "append(X, Y, [a, b])"), "X") == ["[]", "[a]", "[a, b]"]
    assert values(query(agent, "append([a], [b], L)"), "L") == ["[a, b]"]
    assert values(query(agent, "length([a, b, c], N)"), "N") == ["3"]
    assert values(query(agent, "now(T)"), "T") == ["0.0"]


def test_task_builtin_lists_running_tasks() -> None:
    program = compile_source(BLOCKS + "\ntask t1 = idle\n", "blocks.tr")
    agent = Agent(program)
    agent.sense(0.0, percepts=[])
    assert values(query(agent, "task(N, C)"), "N") == ["t1"]


TALL = """
type block = 1..300
percept on(block, block), bottom(block)
rel tower(list(block))
tower([B]) <= bottom(B)
tower([B1, B2 | Bs]) <= on(B1, B2) & tower([B2 | Bs])
proc idle { true ~> () }
"""


def tall_tower() -> Agent:
    agent = Agent(compile_source(TALL, "tall.tr"), tasks=[])
    agent.sense(0.0, percepts=[("on", i, i + 1) for i in range(1, 300)] + [("bottom", 300)])
    return agent


def test_deep_recursion_on_a_tall_tower() -> None:
    # a call with a variable: its answers come lazily, from the clauses or a table
    agent = tall_tower()
    assert query(agent, "tower([1 | R])") == [{"R": make_list(list(range(2, 301)))}]


def test_deep_recursion_on_a_tall_tower_called_ground() -> None:
    # a ground call: a test, proved by the clauses compiled for ground calls
    agent = tall_tower()
    tall = make_list(list(range(1, 301)))
    assert query(agent, f"tower({format_term(tall)})") == [{}]
    broken = make_list([*range(1, 150), *range(151, 301)])
    assert query(agent, f"tower({format_term(broken)})") == []


# Answer tables (fast.guards._answers) must give what the clauses give, lazily asked.
TABLED = """
percept p(int)
action  act(int)
rel     left(int), late(int), open(int, int)
left(1)
left(X)    <= left(X)                 # a left recursion: only its first answer is ever asked for
late(X)    <= p(X)
late(X)    <= Y is X + 1 & X = Y       # an error the first answer never reaches
open(X, _) <= p(X)                    # an answer with a variable in it
proc main {
    left(X) & late(Y) & open(Y, Z) & Z = 7 ~> act(X)
    true ~> act(0)
}
task main = main
"""


@pytest.mark.parametrize("options", [{}, {"incremental": False}, {"engine": "reference"}])
def test_tables_fall_back_to_the_clauses_where_they_would_differ(options: dict) -> None:
    errors: list = []
    agent = Agent(compile_source(TABLED, "tabled.tr"), on_report=errors.append, **options)
    out = agent.sense(0.0, percepts=[("p", 5)])
    assert [o.actions for o in out] == [["act(1)"]]
    assert errors == []
    assert values(query(agent, "open(5, Z) & Z = 3"), "Z") == ["3"]


def test_a_float_is_not_the_integer_it_equals_in_lookups_and_cached_calls() -> None:
    source = """
percept weight(atom, num)
rel one(num)
one(1)
proc idle { true ~> () }
"""
    agent = Agent(compile_source(source, "floats.tr"), tasks=[])
    agent.sense(0.0, percepts=[("weight", "a", 3)])
    assert query(agent, "weight(a, 3)") == [{}]
    assert query(agent, "weight(a, 3.0)") == []  # a ground lookup: 3 == 3.0 in Python
    assert query(agent, "one(1)") == [{}]
    assert query(agent, "one(1.0)") == []  # not the cached answer of one(1)
    assert query(agent, "X = 1.0 & one(X)") == []


def test_a_float_is_not_the_integer_it_equals_in_index_buckets() -> None:
    source = """
percept w(num, atom), v(atom, num)
proc idle { true ~> () }
"""
    agent = Agent(compile_source(source, "floats.tr"), tasks=[])
    agent.sense(0.0, percepts=[("w", 1.0, "a"), ("v", "b", 2)])
    # the bucket of 1 holds w(1.0, a), that of 2.0 holds v(b, 2): neither matches
    assert query(agent, "w(1, X)") == []
    assert values(query(agent, "w(1.0, X)"), "X") == ["a"]
    assert query(agent, "v(X, 2.0)") == []
    assert query(agent, "not w(1, _)") == [{}]
    assert query(agent, "not w(1.0, _)") == []
    assert query(agent, "not v(_, 2.0)") == [{}]
    assert query(agent, "not v(_, 2)") == []


def test_negations_and_type_tests_written_as_code_agree_with_their_meaning() -> None:
    # (fast.codegen.negation_emit, exists_emit, type_emit, in a procedure's choice)
    program = compile_source(
        """
type block = {a, b, c}
type place = block | {table}
type level = 1..3
percept on(block, place), at(num), held(atom, atom)
action  act(atom)
proc p {
    not on(_, a) & not on(b, _) & not held(_, _)    ~> act(one)
    at(L) & level(L) & not (on(X, table) & X = c)   ~> act(two)
    on(X, P) & place(P) & not block(P) & not at(_) ~> act(X)
    true                                            ~> act(none)
}
task t = p
""",
        "neg.tr",
    )
    agent = Agent(program)
    steps = [
        ([], "one"),
        (["on(c, table)"], "one"),
        (["on(c, table)", "held(x, y)"], "c"),
        (["on(c, table)", "on(b, c)"], "c"),
        (["on(a, table)", "on(b, table)", "at(2)"], "two"),
        (["on(c, table)", "at(2)", "on(b, a)"], "none"),
        (["on(a, table)", "on(c, a)"], "a"),
        (["on(a, table)", "on(b, table)", "at(2.0)"], "none"),  # 2.0 is no level
    ]
    for k, (percepts, action) in enumerate(steps):
        agent.sense(float(k), percepts=[parse_term(p) for p in percepts])
        assert agent.actions == (("act", action),), percepts
        assert query(agent, "not on(_, a) & not on(b, _)") == (
            [{}] if not any(p.startswith("on(b") or p.endswith(", a)") for p in percepts) else []
        )


def test_a_list_cell_is_known_by_its_functor_from_every_other_term() -> None:
    # (fast.codegen._is_compound: '.' is the list cell's functor alone, see trlang.terms)
    program = compile_source(
        """
percept v(term)
action  act(atom)
rel     cell(term), second(term, term)
cell([_ | _]) <= true
second([_, X | _], X) <= true
proc p {
    v(L) & L = [_, _ | T] & cell(T) ~> act(three)
    v(L) & second(L, X)             ~> act(X)
    v(L) & cell(L)                  ~> act(one)
    true                            ~> act(none)
}
task t = p
""",
        "cells.tr",
    )
    for incremental in (True, False):
        agent = Agent(program, incremental=incremental)
        steps = [
            ("v([a])", "one"),
            ("v([a, b])", "b"),
            ("v([a, b, c])", "three"),
            ("v([a | b])", "one"),
            ("v('.')", "none"),
            ("v(abc)", "none"),  # a three-letter atom
            ("v(f(a, b))", "none"),  # a tuple of three that is no cell
            ("v(f(a, [b]))", "none"),
            ('v("abc")', "none"),
            ("v([])", "none"),
            ("v(['.', '.'])", "'.'"),
        ]
        for k, (percept, action) in enumerate(steps):
            agent.sense(float(k), percepts=[parse_term(percept)])
            assert agent.actions == (("act", parse_term(action)),), (percept, incremental)


# A variable met first in a match is assigned, not bound through the trail
# (fast.guards.fresh_slots): only where nothing can run the match again with the
# slot still holding the old value, and never inside `not` / `forall`.


def test_a_match_after_a_goal_with_more_solutions_is_matched_afresh_each_time() -> None:
    agent = agent_with([])
    found = query(agent, "member(X, [1, 2, 3]) & [Y | _] = [X] & Y > 1")
    assert [s["Y"] for s in found] == [2, 3]


def test_a_match_inside_a_negation_leaves_its_variable_unbound() -> None:
    agent = agent_with([])
    assert query(agent, "not ([X] = [a] & X = b) & [X] = [c]") == [{"X": "c"}]
    assert query(agent, "forall(member(Z, [1]) => [W] = [Z]) & [W] = [3]") == [{"W": 3}]


def test_a_match_gives_the_values_of_the_variables_met_first_there() -> None:
    agent = agent_with(STACK)
    assert query(agent, "[B1, B2 | R] = [a, b, c] & tower([B2 | R])") == [
        {"B1": "a", "B2": "b", "R": make_list(["c"])}
    ]


def test_a_rule_whose_match_meets_its_variables_first_acts_on_their_values() -> None:
    # a rule's own frame (fast.codegen.fuse_choose / fuse_attempt) is made with
    # nothing in the slots a match assigns: the guard's later goals, the
    # action and the bindings see the values
    program = compile_source(
        """
type block = {a, b, c}
percept on(block, block)
action  stack(block, block, list(block)), wait
rel     top(list(block))
top([B | _]) <= not on(_, B)
proc build(L: list(block)) {
    L = [B1, B2 | R] & on(B1, B2) & top([B1 | R]) ~> stack(B1, B2, R)
    L = [_, B | _] & on(B, _)                    ~> stack(B, B, [])
    true                                         ~> wait
}
task t = build([a, b, c])
""",
        "match.tr",
    )
    agent = Agent(program)
    agent.sense(0.0, percepts=[parse_term("on(a, b)")])
    assert agent.actions == (("stack", "a", "b", make_list(["c"])),)
    agent.sense(1.0, percepts=[parse_term("on(b, c)")])
    assert agent.actions == (("stack", "b", "b", "[]"),)
    agent.sense(2.0, percepts=[parse_term("on(c, a)")])
    assert agent.actions == ("wait",)


# Each ground relation call and each procedure's choice is written twice
# (trlang.fast.codegen.Source.untracked): the tracked form, that records reads
# and asks the cache, for incremental evaluation, and the untracked form, for
# an evaluation that records nothing. They must give the same answers.

#: Nilsson's tower builder over b1 .. b4 (as bench/bench_pytrees.py has it)
TOWER = tower_source(4)
BLOCKS4 = ["b1", "b2", "b3", "b4"]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from(BLOCKS4), st.sampled_from([*BLOCKS4, "table"]))),
    st.permutations(BLOCKS4),
)
def test_the_untracked_form_of_proofs_and_choices_agrees_with_the_tracked_one(
    ons: list[tuple[str, str]], blocks: list[str]
) -> None:
    program = compile_source(TOWER, "tower.tr")
    agent = Agent(program, tasks=[])
    agent.sense(0.0, percepts=[("on", b, p) for b, p in ons])
    rels = program.relations
    goals = [make_list(blocks[k:]) for k in range(4)]
    for rel, args in [
        *[(rels[("clear", 1)], (p,)) for p in [*BLOCKS4, "table"]],
        *[(rels[(name, 1)], (g,)) for name in ("ordered", "tower") for g in goals],
    ]:
        call = ((rel.name, rel.arity), *args)
        proved = rel.accel.prove_ground(agent, call, [])
        agent.reading = []  # as an incremental evaluation does: reads recorded
        try:
            assert rel.accel.prove_ground(agent, call, []) is proved
        finally:
            agent.reading = None
        assert rel.accel.prove_untracked(agent, [], *args) is proved, call
    proc = program.procs[("make_tower", 1)]
    for g in goals:
        assert proc.accel.choose_untracked(agent, (g,)) == proc.accel.choose(agent, (g,), 0, None)


LOOP = """
type block = {b1, b2, b3, b4}
type place = block | {table}
percept on(block, place)
rel     ordered(list(block))
ordered([B])           <= on(B, table)
ordered([B1, B2 | Bs]) <= on(B1, B2) & ordered([B2 | Bs])
rel     top_ok(list(block))
top_ok([B])           <= on(B, table)
top_ok([B | _])       <= on(B, b4)
top_ok([B1, B2 | Bs]) <= on(B1, B2) & top_ok([B2 | Bs])
"""
TAILS = ["[]", "table", ".", 3, 2.5, String("s"), ("f", "x"), ("g", "[]")]
TAILS += [("f", b, "[]") for b in BLOCKS4]  # (no list cell, though shaped as one)


def is_cell(term: object) -> bool:
    return type(term) is tuple and len(term) == 3 and term[0] == "."


def top_ok_as_meant(term: object, ons: set) -> bool:
    """``top_ok/1`` of LOOP, in Python."""
    while is_cell(term):
        head, tail = term[1], term[2]
        if tail == "[]" and type(tail) is str and ("on", head, "table") in ons:
            return True
        if ("on", head, "b4") in ons:
            return True
        if not (is_cell(tail) and ("on", head, tail[1]) in ons):
            return False
        term = tail
    return False


def ordered_as_meant(term: object, ons: set) -> bool:
    """``ordered/1`` of LOOP, in Python: a proper list, each item on the next, the last on the table."""
    items = []
    while type(term) is tuple and len(term) == 3 and term[0] == ".":
        items.append(term[1])
        term = term[2]
    if term != "[]" or type(term) is not str or not items:
        return False
    below = [*items[1:], "table"]
    return all(("on", a, b) in ons for a, b in zip(items, below, strict=True))


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.tuples(st.sampled_from(BLOCKS4), st.sampled_from([*BLOCKS4, "table"]))),
    st.lists(st.sampled_from(BLOCKS4), max_size=5),
    st.sampled_from(TAILS),
)
def test_a_relation_that_loops_down_a_list_gives_what_its_clauses_mean(
    ons: list[tuple[str, str]], items: list[str], tail: object
) -> None:
    # (fast.codegen._split_part: each level tests whether the tail is a tuple, and
    # tries the base clause only where it is not)
    program = compile_source(LOOP, "loop.tr")
    agent = Agent(program, tasks=[])
    facts = {("on", b, p) for b, p in ons}
    agent.sense(0.0, percepts=list(facts))
    term = make_list(items, tail)
    for name, as_meant in (("ordered", ordered_as_meant), ("top_ok", top_ok_as_meant)):
        rel = program.relations[(name, 1)]
        assert rel.accel.inline
        meant = as_meant(term, facts)
        assert rel.accel.prove_untracked(agent, [], term) is meant, name
        agent.reading = []
        try:
            assert rel.accel.prove_ground(agent, ((name, 1), term), []) is meant, name
        finally:
            agent.reading = None


def test_only_relations_that_are_chains_of_lookups_are_proved_without_the_cache() -> None:
    # (fast.guards.settle_inline) these are inline, proved at once; the
    # others may search or branch their recursion, and keep their answers
    program = compile_source(
        TOWER
        + """
rel twice(list(block)), via(block), above(block, place), high(block)
twice([_])          <= true
twice([_ | Bs])     <= twice(Bs) & twice(Bs)
via(B)              <= ordered([B]) & clear(B)
above(X, Y)         <= on(X, Y)
above(X, Y)         <= on(X, Z) & above(Z, Y)
high(B)             <= above(B, b1)
""",
        "inline.tr",
    )
    accelerate(program)
    inline = {name for (name, _), rel in program.relations.items() if rel.accel.inline}
    assert inline == {"clear", "ordered", "tower", "via"}
    agent = Agent(program, tasks=[])
    facts = ["on(b2, b1)", "on(b3, b2)", "on(b1, table)", "on(b4, table)"]
    agent.sense(0.0, percepts=[parse_term(p) for p in facts])
    assert query(agent, "high(b3) & twice([b1, b2, b3]) & via(b4) & not via(b1)") == [{}]


def test_a_relation_whose_clause_asks_for_some_fact_keeps_its_answers() -> None:
    # a positive call with _ for all but one ground argument is an existence
    # test in a rule's guard, but stays a call in a relation's clause, so that
    # free/1 (on(P, _)) and placeable/2 (on(X, _)) keep their answers in
    # programs/towers.tr (bench/bench_scaling.py)
    towers = Path(__file__).resolve().parents[1] / "programs" / "towers.tr"
    program = compile_source(towers.read_text(encoding="utf-8"), "towers.tr")
    accelerate(program)
    inline = {name for (name, _), rel in program.relations.items() if rel.accel.inline}
    assert {"free", "placeable"}.isdisjoint(inline)
    assert {"next", "reaches", "standing"} <= inline


def test_a_relation_ending_in_a_call_of_itself_still_tries_its_later_clauses() -> None:
    # (fast.codegen._write_relation) the untracked form loops where the last clause
    # ends in such a call; one that is not the last must still fail over,
    # and a call that is not the clause's last part is a call
    program = compile_source(
        """
type item = {x, y, z}
percept flag
rel ok(list(item)), tail_ok(list(item)), all_x(list(item)), flagged(list(item))
ok([_ | T])      <= ok(T)
ok([x | _])      <= true
tail_ok([x])     <= true
tail_ok([_ | T]) <= tail_ok(T)
all_x([])        <= true
all_x([x | T])   <= all_x(T)
flagged([x])     <= true
flagged([_ | T]) <= flagged(T) & flag
""",
        "loop.tr",
    )
    accelerate(program)
    names = ("ok", "tail_ok", "all_x", "flagged")
    assert all(program.relations[(name, 1)].accel.inline for name in names)
    agent = Agent(program, tasks=[])  # (no flag)
    cases = [("xy", True, False, False), ("yx", True, True, False), ("zy", False, False, False)]
    cases += [("xx", True, True, True), ("", False, False, True), ("x", True, True, True)]
    for items, *answers in cases:
        args = (make_list(list(items)),)
        for name, expected in zip(names, [*answers, items == "x"], strict=True):
            assert program.relations[(name, 1)].accel.prove_untracked(agent, [], *args) is expected
            assert query(agent, f"{name}([{', '.join(items)}])") == ([{}] if expected else [])
            assert (
                program.relations[(name, 1)].accel.prove_ground(agent, ((name, 1), *args), [])
                is expected
            )
