"""The parser: each construct of LANGUAGE.md sections 1-5 gives the expected
AST, with spans that point at the right text."""

from __future__ import annotations

import pytest

from trlang import ast
from trlang.checker import check
from trlang.errors import Span
from trlang.grammar import parse_guard, parse_program, parse_term
from trlang.symbols import ACTION, FACT, PERCEPT, PROC, REL

A, V, N = ast.Atom, ast.Var, ast.Num


def C(functor: str, *args: ast.TermNode) -> ast.Compound:
    return ast.Compound(functor, list(args))


def call(term: ast.Atom | ast.Compound) -> ast.CallGuard:
    return ast.CallGuard(term)


def only_rule(body: str) -> ast.Rule:
    program = parse_program(f"proc p {{\n{body}\n}}")
    (proc,) = program.items
    assert isinstance(proc, ast.Proc)
    (rule,) = proc.rules
    return rule


TOWER = """\
type arm    = {left, right}                 # enumeration of atoms
type block  = {a, b, c, l, t, o}
type table  = {left_table, shared_table, right_table}
type place  = block | table                 # union of types
type level  = 0..10                         # integer range

percept on(block, place), holding(arm, block), over(arm, table)
belief  attempts(block, int)                # facts the program itself keeps
action  pickup(arm, block), putdown(arm, place)
rel     tower(list(block)), clear(place)
resource arm | table                        # values of these types are resources

reaches(left, left_table)
reaches(left, shared_table)
reaches(right, right_table)
reaches(right, shared_table)

clear(P)              <= not on(_, P)
tower([B])            <= on(B, T) & table(T)     # a type name used as a unary test
tower([B1, B2 | Bs])  <= on(B1, B2) & tower([B2 | Bs])

action move_to_table(block), move_to_block(block, block)

proc make_tower(Bs: list(block)) {
    tower(Bs)                                   ~> ()
    Bs = [B | _] & on(X, B)                     ~> move_to_table(X)
    Bs = [B1, B2 | R] & tower([B2 | R])         ~> move_to_block(B1, B2)
    Bs = [B]                                    ~> move_to_table(B)
    Bs = [_ | R]                                ~> make_tower(R)
}

atomic proc build(Bs: list(block), T: table) {
    tower(Bs) ~> ()
    true      ~> make_tower(Bs)
}

task tower1 = build([l, a, b], right_table)
task tower2 = build([c, o, t], left_table)
"""

SEEKER = """\
# The seeker: find a bottle, drive to it, grab it.
type dir = {left, centre, right}

percept see(dir), touching, holding
action  move(num), turn(dir), grab

proc seek {
    holding              ~> ()           # the goal: nothing more to do
    touching             ~> grab
    see(centre)          ~> move(4)      # straight at it
    see(Dir)             ~> turn(Dir)    # it is off to one side: face it
    true                 ~> turn(left)   # nothing in sight: look around
}

task main = seek
"""

PATROL = """\
percept alarm, door_open
action  move(num), turn(atom), beep, stop_all

proc patrol {
    alarm      ~> [(beep, stop_all) : 1, stop_all]
    door_open  ~> [turn(left) : 2, move(1) : 3]
    true       ~> move(2)
}

task guard = patrol
"""


# ---------------------------------------------------------------- whole programs


@pytest.mark.parametrize("source", [TOWER, SEEKER, PATROL], ids=["tower", "seeker", "patrol"])
def test_examples_parse_and_check_cleanly(source: str) -> None:
    program = parse_program(source, "ex.tr")
    symbols, diags = check(program)
    assert [d for d in diags if d.severity == "error"] == []
    assert program.file == "ex.tr"


def test_tower_items() -> None:
    items = parse_program(TOWER).items
    kinds = [type(i).__name__ for i in items]
    assert kinds[:11] == ["TypeDecl"] * 5 + ["PredDecl"] * 4 + ["ResourceDecl"] + ["Fact"]
    assert items[3] == ast.TypeDecl(
        "place", ast.UnionType([ast.TypeRef("block"), ast.TypeRef("table")])
    )
    assert items[4] == ast.TypeDecl("level", ast.RangeType(0, 10))
    assert items[9] == ast.ResourceDecl([ast.TypeRef("arm"), ast.TypeRef("table")])
    assert items[10] == ast.Fact(C("reaches", A("left"), A("left_table")))
    assert items[14] == ast.Clause(C("clear", V("P")), ast.NotGuard(call(C("on", V("_"), V("P")))))
    assert items[-1] == ast.TaskDecl(
        "tower2", C("build", ast.ListTerm([A("c"), A("o"), A("t")]), A("left_table"))
    )


def test_tower_procedure() -> None:
    items = parse_program(TOWER).items
    proc = next(i for i in items if isinstance(i, ast.Proc))
    assert proc.name == "make_tower" and not proc.atomic
    assert proc.params == [ast.Param("Bs", ast.TypeRef("list", [ast.TypeRef("block")]))]
    assert proc.rules[0] == ast.Rule(call(C("tower", V("Bs"))), ast.NoAction())
    assert proc.rules[2].guard == ast.AndGuard(
        [
            ast.CompareGuard("=", V("Bs"), ast.ListTerm([V("B1"), V("B2")], V("R"))),
            call(C("tower", ast.ListTerm([V("B2")], V("R")))),
        ]
    )
    assert proc.rules[4].action == ast.ActionList([C("make_tower", V("R"))])
    build = [i for i in items if isinstance(i, ast.Proc)][1]
    assert build.atomic and build.name == "build"


def test_symbols_of_the_tower() -> None:
    symbols, _ = check(parse_program(TOWER))
    assert symbols.lookup("on", 2).kind == PERCEPT
    assert symbols.lookup("tower", 1).kind == REL
    assert symbols.lookup("pickup", 2).kind == ACTION
    reaches = symbols.lookup("reaches", 2)
    assert reaches.kind == FACT and reaches.arg_types == [ast.TypeRef("term")] * 2
    build = symbols.lookup("build", 2)
    assert build.kind == PROC and build.atomic
    assert build.arg_types == [ast.TypeRef("list", [ast.TypeRef("block")]), ast.TypeRef("table")]
    assert symbols.is_resource("shared_table") and symbols.is_resource("left")
    assert not symbols.is_resource("a")
    assert symbols.members(ast.TypeRef("place"))[:2] == ["a", "b"]


# ---------------------------------------------------------------- declarations


def test_declarations() -> None:
    items = parse_program(
        "type t = {a, 'Big B'}\ntype n = -3..3\ntype l = list(list(t))\n"
        "percept holding, on(t, n)\nbelief b(term)\naction go\nrel r(t | n)\n"
    ).items
    assert items[0].definition == ast.EnumType([A("a"), A("Big B")])
    assert items[1].definition == ast.RangeType(-3, 3)
    assert items[2].definition == ast.TypeRef("list", [ast.TypeRef("list", [ast.TypeRef("t")])])
    assert items[3] == ast.PredDecl(
        "percept",
        [ast.PredSig("holding", []), ast.PredSig("on", [ast.TypeRef("t"), ast.TypeRef("n")])],
    )
    assert [i.kind for i in items[3:]] == ["percept", "belief", "action", "rel"]
    assert items[6].sigs[0].arg_types == [ast.UnionType([ast.TypeRef("t"), ast.TypeRef("n")])]


def test_proc_without_params_and_empty_program() -> None:
    (proc,) = parse_program("proc idle { true ~> () }").items
    assert proc.params == [] and proc.rules == [ast.Rule(ast.TrueGuard(), ast.NoAction())]
    assert parse_program("").items == []
    assert parse_program("# only a comment\n\n").items == []


def test_layout_is_free() -> None:
    one_line = parse_program("proc p { a ~> b c ~> d(1) }")
    spread = parse_program("proc p\n{\n  a\n ~>\n b\n c ~> d(\n1)\n}")
    assert one_line.items == spread.items
    assert len(one_line.items[0].rules) == 2


# ---------------------------------------------------------------- terms


@pytest.mark.parametrize(
    "text, expected",
    [
        ("foo", A("foo")),
        ("'Block A'", A("Block A")),
        ("'it\\'s'", A("it's")),
        ("X", V("X")),
        ("_", V("_")),
        ("_Arm", V("_Arm")),
        ("3", N(3)),
        ("-2", N(-2)),
        ("0.25", N(0.25)),
        ("1e-3", N(0.001)),
        ('"double quoted"', ast.Str("double quoted")),
        ('"a\\"b\\n"', ast.Str('a"b\n')),
        ("f(a, X)", C("f", A("a"), V("X"))),
        ("'Big'(a)", C("Big", A("a"))),
        ("[]", ast.ListTerm([])),
        ("[a, b]", ast.ListTerm([A("a"), A("b")])),
        ("[H | T]", ast.ListTerm([V("H")], V("T"))),
        ("[a, b | T]", ast.ListTerm([A("a"), A("b")], V("T"))),
        ("f([g(1)])", C("f", ast.ListTerm([C("g", N(1))]))),
    ],
)
def test_terms(text: str, expected: ast.TermNode) -> None:
    assert parse_term(text) == expected


def test_arithmetic_precedence() -> None:
    assert parse_term("1 + 2 * 3") == C("+", N(1), C("*", N(2), N(3)))
    assert parse_term("(1 + 2) * 3") == C("*", C("+", N(1), N(2)), N(3))
    assert parse_term("8 - 4 - 2") == C("-", C("-", N(8), N(4)), N(2))
    assert parse_term("X // 2 mod 3") == C("mod", C("//", V("X"), N(2)), N(3))
    assert parse_term("X / Y") == C("/", V("X"), V("Y"))
    assert parse_term("-X") == C("-", V("X"))
    assert parse_term("- -2") == C("-", N(-2))
    assert parse_term("2 - -1") == C("-", N(2), N(-1))
    assert parse_term("abs(X - 1) + max(X, 2)") == C(
        "+", C("abs", C("-", V("X"), N(1))), C("max", V("X"), N(2))
    )


# ---------------------------------------------------------------- guards


@pytest.mark.parametrize(
    "text, expected",
    [
        ("true", ast.TrueGuard()),
        ("holding", call(A("holding"))),
        ("table(T)", call(C("table", V("T")))),
        (
            "on(X, shared_table) & not holding(_, X)",
            ast.AndGuard(
                [
                    call(C("on", V("X"), A("shared_table"))),
                    ast.NotGuard(call(C("holding", V("_"), V("X")))),
                ]
            ),
        ),
        ("a & (b & c) & d", ast.AndGuard([call(A(n)) for n in "abcd"])),
        ("not (a & b)", ast.NotGuard(ast.AndGuard([call(A("a")), call(A("b"))]))),
        ("not not a", ast.NotGuard(ast.NotGuard(call(A("a"))))),
        (
            "not a & b",
            ast.AndGuard([ast.NotGuard(call(A("a"))), call(A("b"))]),
        ),
        (
            "forall (on(X, t) => clear(X))",
            ast.ForallGuard(call(C("on", V("X"), A("t"))), call(C("clear", V("X")))),
        ),
        ("X = f(Y)", ast.CompareGuard("=", V("X"), C("f", V("Y")))),
        ("X \\= a", ast.CompareGuard("\\=", V("X"), A("a"))),
        ("X is Y + 1", ast.CompareGuard("is", V("X"), C("+", V("Y"), N(1)))),
        ("(X + 1) > 3", ast.CompareGuard(">", C("+", V("X"), N(1)), N(3))),
        ("N >= 3", ast.CompareGuard(">=", V("N"), N(3))),
        ("N =< 3", ast.CompareGuard("=<", V("N"), N(3))),
        ("N < -3", ast.CompareGuard("<", V("N"), N(-3))),
        ("N =:= 3", ast.CompareGuard("=:=", V("N"), N(3))),
        ("N =\\= 3", ast.CompareGuard("=\\=", V("N"), N(3))),
        ("not X = a", ast.NotGuard(ast.CompareGuard("=", V("X"), A("a")))),
    ],
)
def test_guards(text: str, expected: ast.GuardNode) -> None:
    assert parse_guard(text) == expected


# ---------------------------------------------------------------- rules


def test_rule_forms() -> None:
    rule = only_rule("a or_while b(X) ~> c")
    assert rule.while_kind == "or_while" and rule.while_cond == call(C("b", V("X")))
    rule = only_rule("a commit_while b min_time 2 * T ~> c")
    assert rule.while_kind == "commit_while" and rule.while_cond == call(A("b"))
    assert rule.min_time == C("*", N(2), V("T"))
    rule = only_rule("a min_time 3 ~> ()")
    assert rule.while_kind is None and rule.min_time == N(3)


def test_actions() -> None:
    assert only_rule("a ~> ()").action == ast.NoAction()
    assert only_rule("a ~> move(4), turn(left)").action == ast.ActionList(
        [C("move", N(4)), C("turn", A("left"))]
    )
    assert only_rule("a ~> grab").action == ast.ActionList([A("grab")])
    seq = only_rule("a ~> [turn(left) : 5, (move(4), turn(left)) : 3, stop]").action
    assert seq == ast.TimedSequence(
        [
            ast.TimedStep([C("turn", A("left"))], N(5)),
            ast.TimedStep([C("move", N(4)), C("turn", A("left"))], N(3)),
            ast.TimedStep([A("stop")], None),
        ]
    )


def test_updates() -> None:
    rule = only_rule(
        'a ~> b ++ remember(f(X)), forget(f(_)), start_task(t, p(1)), kill_task(t), log("hi")'
    )
    assert rule.updates == [
        ast.Update("remember", [C("f", V("X"))]),
        ast.Update("forget", [C("f", V("_"))]),
        ast.Update("start_task", [A("t"), C("p", N(1))]),
        ast.Update("kill_task", [A("t")]),
        ast.Update("log", [ast.Str("hi")]),
    ]
    assert only_rule("a ~> () ++ log(x)").action == ast.NoAction()


def test_keyword_prefixes_are_names() -> None:
    # `notice`, `types`, `truest` begin with keywords but are ordinary names
    rule = only_rule("notice(X) & truest ~> types(X)")
    assert rule.guard == ast.AndGuard([call(C("notice", V("X"))), call(A("truest"))])
    assert parse_guard("not(a)") == ast.NotGuard(call(A("a")))


# ---------------------------------------------------------------- spans


def test_spans() -> None:
    source = "proc p(X: arm) {\n    on(X, b) & Y is X + 1 ~> go(Y)\n}\n"
    (proc,) = parse_program(source, "s.tr").items
    assert proc.span == Span("s.tr", 1, 1, 3, 2)
    assert proc.name_span == Span("s.tr", 1, 6, 1, 7)
    assert proc.params[0].span == Span("s.tr", 1, 8, 1, 14)
    (rule,) = proc.rules
    assert rule.span == Span("s.tr", 2, 5, 2, 35)
    guard = rule.guard
    assert guard.span == Span("s.tr", 2, 5, 2, 26)
    on, is_ = guard.parts
    assert on.span == on.term.span == Span("s.tr", 2, 5, 2, 13)
    assert on.term.args[1].span == Span("s.tr", 2, 11, 2, 12)
    assert is_.span == Span("s.tr", 2, 16, 2, 26)
    assert is_.right.span == Span("s.tr", 2, 21, 2, 26)
    assert rule.action.span == Span("s.tr", 2, 30, 2, 35)
    assert rule.action.calls[0].args[0].span == Span("s.tr", 2, 33, 2, 34)


def test_spans_of_declarations() -> None:
    source = "type arm = {left, right}\npercept on(arm, arm), holding\ntask t = p(left)\n"
    tdecl, pdecl, task = parse_program(source, "d.tr").items
    assert tdecl.span == Span("d.tr", 1, 1, 1, 25)
    assert tdecl.name_span == Span("d.tr", 1, 6, 1, 9)
    assert tdecl.definition.members[1].span == Span("d.tr", 1, 19, 1, 24)
    assert pdecl.sigs[0].span == Span("d.tr", 2, 9, 2, 21)
    assert pdecl.sigs[1].span == Span("d.tr", 2, 23, 2, 30)
    assert task.name_span == Span("d.tr", 3, 6, 3, 7)
    assert task.call.span == Span("d.tr", 3, 10, 3, 17)


def test_query_file_name() -> None:
    guard = parse_guard("holding(X)")
    assert guard.span.file == "<query>" and guard.span.col == 1
