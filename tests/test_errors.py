"""Every syntax and check error: where it is reported (file, line, column) and
what it says; several errors in one run; the warnings."""

from __future__ import annotations

import pytest

from trlang.checker import check
from trlang.errors import Diagnostic, TRError, TRSyntaxError
from trlang.grammar import parse_guard, parse_program, parse_term


def syntax_errors(source: str) -> list[tuple[int, int, str]]:
    with pytest.raises(TRSyntaxError) as info:
        parse_program(source, "bad.tr")
    diags = info.value.diagnostics
    assert all(d.span.file == "bad.tr" and d.severity == "error" for d in diags)
    return [(d.span.line, d.span.col, d.message) for d in diags]


def diagnostics(source: str, severity: str = "error") -> list[tuple[int, int, str]]:
    _, diags = check(parse_program(source, "chk.tr"))
    return [(d.span.line, d.span.col, d.message) for d in diags if d.severity == severity]


# ---------------------------------------------------------------- syntax errors

SYNTAX = [
    (
        "proc p {\n  a(X) b(X)\n}\n",
        (2, 8, "expected '~>' after the guard, found 'b'"),
    ),
    (
        "proc p {\n  a ~>\n}\n",
        (
            3,
            1,
            "expected an action after '~>' (a call, '()' or a timed sequence "
            "'[a : 2, b]'), found '}'",
        ),
    ),
    (
        "proc p {\n  a ~> b\n",
        (
            2,
            9,
            "the file ends inside procedure 'p': expected '}' to close the '{' at line 1, column 8",
        ),
    ),
    (
        "proc p\n  a ~> b\n}\n",
        (
            2,
            3,
            "expected '{' after the head of procedure 'p': a procedure's rules go between "
            "'{' and '}', found 'a'",
        ),
    ),
    ("proc p {\n  on(X)) ~> a\n}", (2, 8, "unexpected ')': there is no '(' to close")),
    (
        "proc p {\n  on (X, Y) ~> a\n}",
        (2, 6, "no space is allowed between 'on' and '(': write 'on(...)'"),
    ),
    (
        'percept on(a, "abc\n',
        (1, 15, 'unterminated string: it needs a closing " on the same line'),
    ),
    ("percept 'abc\n", (1, 9, "unterminated quoted atom: it needs a closing ' on the same line")),
    ("on(a, b).\n", (1, 9, "unexpected '.': facts, clauses and rules have no terminator")),
    (
        "proc p {\n  on(x, '.'(a)) ~> b\n}",
        (2, 9, "'.' names the list cell ('.'(H, T) is [H | T]) and takes 2 arguments, not 1"),
    ),
    ("on(a, b) é\n", (1, 10, "unexpected character 'é'")),
    (
        "proc p {\n  a ~> b ++\n}",
        (
            3,
            1,
            "expected an update after '++' (remember(Fact), forget(Pattern), "
            "start_task(Name, Call), kill_task(Name) or log(Term)), found '}'",
        ),
    ),
    (
        "proc p {\n  a(X ~> b\n}",
        (2, 7, "expected ')' to close the '(' at line 2, column 4, found '~>'"),
    ),
    (
        "type t = {a, b\npercept x",
        (2, 1, "expected '}' to close the '{' at line 1, column 10, found keyword 'percept'"),
    ),
    (
        "percept true",
        (
            1,
            9,
            "'true' is a keyword and cannot be used as a name; write 'true' in single "
            "quotes for the atom",
        ),
    ),
    (
        "proc p {\n  X <= 3 ~> b\n}",
        (2, 5, "'<=' is not a comparison: write '=<' for 'less than or equal'"),
    ),
    (
        "proc p {\n  a ~> [b, c : 2]\n}",
        (
            2,
            9,
            "only the last step of a timed sequence may lack a duration: write ': seconds' "
            "after this step",
        ),
    ),
    (
        "proc p {\n  a ~> b\nproc q { x ~> y }",
        (3, 1, "expected '}' to close procedure 'p' (its '{' is at line 1) before keyword 'proc'"),
    ),
    (
        "proc p {\n  a(X) ~>\n  c ~> d\n}\n",
        (3, 5, "unexpected '~>': this rule has no guard, or the rule before it has no action"),
    ),
    ("proc p {\n  X(a) ~> b\n}", (2, 4, "a variable cannot take arguments: 'X(' is not a term")),
    ("type t = 0..1.5\n", (1, 13, "the bounds of a range must be integers, not 1.5")),
    ("f(a, b c)", (1, 8, "expected ')' or ',', found 'c'")),
    ("proc p { a ~> b } }", (1, 19, "unexpected '}': there is no '{' to close")),
    ("task t = foo(X", (1, 15, "the file ends before the '(' at line 1, column 13 is closed")),
    ("proc p(X) { a ~> b }", (1, 9, "expected ':' and the type of parameter X, found ')'")),
    (
        "proc p {\n  a min_time ~> b\n}",
        (2, 14, "expected a time in seconds after 'min_time', found '~>'"),
    ),
    (
        "proc p {\n  a ~> b ++ remember(x, y)\n}",
        (2, 13, "remember takes 1 argument, not 2"),
    ),
    (
        "proc p {\n  a ~> b ++ note(x)\n}",
        (
            2,
            13,
            "'note' is not an update: updates are remember(Fact), forget(Pattern), "
            "start_task(Name, Call), kill_task(Name) or log(Term)",
        ),
    ),
    (
        "proc p {\n  X ~> b\n}",
        (
            2,
            3,
            "a variable cannot be a goal: a guard is made of calls, comparisons, 'not', "
            "'forall' and 'true'",
        ),
    ),
    ("proc p {\n  a(X & Y) ~> b\n}", (2, 7, "expected ')' or ',', found '&'")),
    ("proc p {\n  a((X = Y)) ~> b\n}", (2, 6, "a comparison cannot be used as a term")),
    (
        "fact(true)",
        (
            1,
            6,
            "'true' is a keyword and cannot be used as a term; write 'true' in "
            "single quotes for the atom",
        ),
    ),
]


@pytest.mark.parametrize("source, expected", SYNTAX, ids=[m for _, (_, _, m) in SYNTAX])
def test_syntax_error(source: str, expected: tuple[int, int, str]) -> None:
    assert syntax_errors(source) == [expected]


def test_several_syntax_errors_in_one_file() -> None:
    source = """\
type arm = {left right}
percept on(arm, arm)
proc p {
    on(X, Y) go(X)
    on(X, Y) ~> go(X)
    true ~>
}
proc q { true ~> () }
on(a, b).
"""
    assert syntax_errors(source) == [
        (1, 18, "expected '}' or ',', found 'right'"),
        (4, 14, "expected '~>' after the guard, found 'go'"),
        (
            7,
            1,
            "expected an action after '~>' (a call, '()' or a timed sequence "
            "'[a : 2, b]'), found '}'",
        ),
        (9, 9, "unexpected '.': facts, clauses and rules have no terminator"),
    ]


def test_missing_brace_then_more_errors() -> None:
    source = "proc p {\n  a ~> b\nproc q {\n  c d\n}\n"
    assert [(line, col) for line, col, _ in syntax_errors(source)] == [(3, 1), (4, 5)]


def test_error_format_shows_the_line_and_a_caret() -> None:
    source = "proc p {\n  a(X) b(X)\n}\n"
    with pytest.raises(TRSyntaxError) as info:
        parse_program(source, "bad.tr")
    assert str(info.value) == (
        "bad.tr:2:8: error: expected '~>' after the guard, found 'b'\n      a(X) b(X)\n           ^"
    )
    assert isinstance(info.value, TRError)


def test_guard_and_term_errors() -> None:
    with pytest.raises(TRSyntaxError) as info:
        parse_guard("on(X, Y) &")
    (d,) = info.value.diagnostics
    assert (d.span.file, d.span.line, d.span.col) == ("<query>", 1, 11)
    assert d.message == "expected a guard, found the end of the file"
    with pytest.raises(TRSyntaxError):
        parse_term("f(")
    with pytest.raises(TRSyntaxError):
        parse_term("a & b")


# ---------------------------------------------------------------- check errors

DECLS = """\
type arm = {left, right}
type table = {left_table, shared_table, right_table}
type block = {a, b, c}
type place = block | table
resource arm | table
percept on(block, place), holding(arm, block)
belief attempts(block, int)
action pickup(arm, block), putdown(arm, place)
rel clear(place)
clear(P) <= not on(_, P)
"""


def errors_in(rules: str, extra: str = "") -> list[tuple[int, int, str]]:
    """Errors of a procedure ``p(A: arm)`` with the given rules, from line 12."""
    source = DECLS + extra + "proc p(A: arm) {\n" + rules + "\n  true ~> ()\n}\n"
    return diagnostics(source)


CHECKS = [
    ("  onn(X, a) ~> pickup(A, X)", (12, 3, "undeclared predicate 'onn' (did you mean 'on'?)")),
    ("  on(X, a, b) ~> ()", (12, 3, "on is declared with 2 arguments, not 3")),
    ("  on(x, a) ~> ()", (12, 6, "on expects a block as its 1st argument, not x")),
    ("  on(a, 3) ~> ()", (12, 9, "on expects a place as its 2nd argument, not 3")),
    ("  on(B, P) ~> pickup(A, d)", (12, 25, "pickup expects a block as its 2nd argument, not d")),
    (
        "  on(B, P) ~> pickp(A, B)",
        (12, 15, "undeclared action or procedure 'pickp' (did you mean 'pickup'?)"),
    ),
    ("  on(B, P) ~> pickup(A, X)", (12, 25, "variable X in the action is not bound by the guard")),
    (
        "  on(B, P) ~> pickup(A, _)",
        (12, 25, "an anonymous variable '_' cannot be used in the action"),
    ),
    (
        "  holding(A, B) or_while on(Y, B) ~> putdown(A, Y)",
        (
            12,
            49,
            "variable Y in the action is not bound by the guard (an or_while condition "
            "does not bind variables)",
        ),
    ),
    (
        "  not on(X, a) ~> pickup(A, X)",
        (12, 29, "variable X in the action is not bound by the guard"),
    ),
    ("  on(B, P) min_time T ~> ()", (12, 21, "variable T in min_time is not bound by the guard")),
    (
        "  on(B, P) ~> () ++ remember(attempts(B, N))",
        (12, 42, "variable N in remember(...) is not bound by the guard"),
    ),
    (
        "  on(B, P) ~> () ++ log(Z)",
        (12, 25, "variable Z in log(...) is not bound by the guard"),
    ),
    (
        "  on(B, P) ~> () ++ remember(on(a, b))",
        (12, 30, "'on' is a percept, which cannot be remembered; only beliefs can"),
    ),
    (
        "  on(B, P) ~> () ++ forget(pickup(A, B))",
        (12, 28, "'pickup' is an action, which cannot be forgotten; only beliefs can"),
    ),
    (
        "  on(B, P) ~> () ++ remember(atempts(B, 1))",
        (12, 30, "undeclared belief 'atempts' (did you mean 'attempts'?)"),
    ),
    (
        "  on(B, P) ~> () ++ remember(attempts(B, x))",
        (12, 42, "attempts expects an int as its 2nd argument, not x"),
    ),
    (
        "  on(B, P) ~> pickup(A, B), q(A)",
        (
            12,
            29,
            "'q' is a procedure and cannot be mixed with primitive actions: a procedure "
            "call must be the rule's only action",
        ),
    ),
    (
        "  on(B, P) ~> q(A), pickup(A, B)",
        (
            12,
            21,
            "'pickup' is a primitive action and cannot be mixed with the procedure call "
            "'q': a procedure call must be the rule's only action",
        ),
    ),
    (
        "  on(B, P) ~> q(A), q(A)",
        (12, 21, "an action may call only one procedure; 'q' is a second"),
    ),
    (
        "  on(B, P) ~> [q(A) : 2, pickup(A, B)]",
        (12, 16, "'q' is a procedure: a timed sequence holds only primitive actions"),
    ),
    (
        "  on(B, P) ~> () ++ start_task(t, pickup(A, B))",
        (12, 35, "'pickup' is an action, not a procedure: a start_task runs a procedure"),
    ),
    ("  on(B, P) ~> () ++ start_task(t, qq(A))", (12, 35, "undeclared procedure 'qq'")),
    (
        "  block(X, Y) ~> ()",
        (12, 3, "'block' is a type: as a predicate it takes 1 argument, not 2"),
    ),
    ("  pickup(A, B) ~> ()", (12, 3, "'pickup' is an action, which cannot be tested in a guard")),
    ("  on(B, P) ~> on(B, P)", (12, 15, "'on' is a percept, not an action")),
    ("  q(A) ~> ()", (12, 3, "'q' is a procedure, which cannot be tested in a guard")),
    ("  member(A) ~> ()", (12, 3, "member is a built-in relation with 2 arguments, not 1")),
]


@pytest.mark.parametrize("rules, expected", CHECKS, ids=[m for _, (_, _, m) in CHECKS])
def test_check_error(rules: str, expected: tuple[int, int, str]) -> None:
    assert errors_in(rules, "proc q(A: arm) { true ~> () }\n") == [
        (line + 1, col, message) for line, col, message in [expected]
    ]


def test_valid_guards_raise_nothing() -> None:
    rules = (
        "  block(X) & table(T) & member(X, [a, b]) & length([a], N) & now(Now) ~> ()\n"
        "  task(Name, C) & append([a], [b], L) & forall (on(X, P) => clear(P)) ~> ()\n"
        "  on(B, P) & M is 2 * 3 & M > 1 & B \\= a ~> pickup(A, B) ++ forget(attempts(_, _))"
    )
    assert errors_in(rules) == []


CHECK_ITEMS = [
    ("type t = blok\n", (1, 10, "unknown type 'blok' (did you mean 'block'?)")),
    ("type t = list(int, int)\n", (1, 10, "list takes one type argument: list(T)")),
    ("type t = int(block)\n", (1, 10, "type 'int' takes no arguments")),
    ("type t = 3..1\n", (1, 10, "the range 3..1 is empty")),
    ("type int = {a}\n", (1, 6, "'int' is a built-in type and cannot be redefined")),
    ("type arm = {x}\n", (1, 6, "type 'arm' is already declared at line 1")),
    ("type u = {a} | u\n", (1, 6, "type 'u' is defined in terms of itself")),
    ("percept on(arm, arm)\n", (1, 9, "on/2 is already declared as a percept at line 6")),
    (
        "percept arm(term)\n",
        (
            1,
            9,
            "'arm' is a type name, and a type used as a predicate already means a membership test",
        ),
    ),
    (
        "rel tower(list(block))\ntower([a, b, d])\n",
        (2, 7, "tower expects list(block) as its 1st argument, not [a, b, d]"),
    ),
    (
        "reaches(X, left)\n",
        (
            1,
            9,
            "a fact must be ground: X is a variable (write 'Head <= Body' "
            "for a rule of a relation)",
        ),
    ),
    ("on(a, b)\n", (1, 1, "'on' is a percept, so it cannot be stated as a static fact")),
    (
        "clearr(X) <= on(X, a)\n",
        (
            1,
            1,
            "'clearr' is not declared as a relation (did you mean "
            "'clear'?): declare it with 'rel' to define it by clauses",
        ),
    ),
    (
        "on(X, Y) <= true\n",
        (
            1,
            1,
            "'on' is a percept, not a relation: only a relation declared "
            "with 'rel' can be defined by clauses",
        ),
    ),
    ("task t = pp(left)\n", (1, 10, "undeclared procedure 'pp'")),
    ("task t = p(left, right)\n", (1, 10, "p is declared with 1 argument, not 2")),
    ("task t = p(center)\n", (1, 12, "p expects an arm as its 1st argument, not center")),
    ("task t = p(X)\n", (1, 12, "the call of task 't' must be ground, but X is a variable")),
    ("task t = on(a, b)\n", (1, 10, "'on' is a percept, not a procedure: a task runs a procedure")),
    (
        "proc p(A: arm) { true ~> () }\n",
        (1, 6, "p/1 is already declared as a procedure at line 11"),
    ),
    ("proc e { }\n", (1, 6, "procedure 'e' has no rules")),
    (
        "proc e(X: arm, X: arm) { true ~> () }\n",
        (1, 16, "parameter X of 'e' must be a distinct named variable"),
    ),
]


@pytest.mark.parametrize("extra, expected", CHECK_ITEMS, ids=[m for _, (_, _, m) in CHECK_ITEMS])
def test_check_error_in_items(extra: str, expected: tuple[int, int, str]) -> None:
    source = DECLS + "proc p(A: arm) {\n  true ~> ()\n}\n"  # lines 1-13
    line, col, message = expected
    assert diagnostics(source + extra) == [(line + 13, col, message)]


def test_type_names_in_declarations_are_checked() -> None:
    assert diagnostics("percept on(blok)\nproc p { on(_) ~> () true ~> () }") == [
        (1, 12, "unknown type 'blok'"),
    ]


def test_nested_atomic_call_with_a_foreign_resource() -> None:
    source = DECLS + (
        "atomic proc inner(A: arm, T: table) { true ~> putdown(A, T) }\n"
        "atomic proc outer(A: arm) {\n"
        "  on(a, left_table) ~> inner(A, left_table)\n"
        "  true ~> inner(left, right_table)\n"
        "}\n"
        "atomic proc fine(A: arm, T: place) { true ~> inner(A, shared_table) }\n"
        "proc plain(A: arm) { true ~> inner(A, shared_table) }\n"
    )
    message = (
        "atomic procedure 'inner' is called with the resource {}, which 'outer' does not "
        "hold: inside an atomic procedure only the outer call's resources may be used"
    )
    assert diagnostics(source) == [
        (13, 33, message.format("left_table")),
        (14, 23, message.format("right_table")),
    ]


def test_all_errors_are_collected() -> None:
    source = DECLS + (
        "proc p(A: arm) {\n"
        "  onn(X) ~> pickup(A, Z)\n"
        "  on(B, P) ~> grab(B) ++ remember(on(B, P))\n"
        "  true ~> ()\n"
        "}\n"
        "task t = p(middle)\n"
    )
    assert diagnostics(source) == [
        (12, 3, "undeclared predicate 'onn' (did you mean 'on'?)"),
        (12, 23, "variable Z in the action is not bound by the guard"),
        (13, 15, "undeclared action or procedure 'grab'"),
        (13, 35, "'on' is a percept, which cannot be remembered; only beliefs can"),
        (16, 12, "p expects an arm as its 1st argument, not middle"),
    ]


# ---------------------------------------------------------------- warnings


def test_warnings() -> None:
    source = """\
type arm = {left, right}
type unused_type = {x}
percept on(arm), seen
action go(arm), idle
proc p(A: arm) {
    on(A) ~> go(A)
}
proc q {
    true ~> idle
    on(X) ~> go(X)
}
task main = q
"""
    assert diagnostics(source, "warning") == [
        (2, 6, "type 'unused_type' is declared but never used"),
        (3, 18, "percept 'seen' is declared but never used"),
        (
            6,
            5,
            "the last rule of 'p' has a guard other than 'true': when no guard holds, the "
            "task ends with an error",
        ),
        (
            10,
            5,
            "this rule can never fire: the rule at line 9 has the guard 'true' and comes first",
        ),
        (
            10,
            5,
            "the last rule of 'q' has a guard other than 'true': when no guard holds, the "
            "task ends with an error",
        ),
    ]
    assert diagnostics(source, "error") == []


def test_warning_format() -> None:
    _, diags = check(parse_program("percept seen\nproc p { true ~> () }\ntask m = p\n", "w.tr"))
    (d,) = diags
    assert isinstance(d, Diagnostic)
    assert d.format("percept seen\n") == (
        "w.tr:1:9: warning: percept 'seen' is declared but never used\n"
        "    percept seen\n"
        "            ^~~~"
    )


# ---------------------------------------------------------------- the checks of issue 22

NUMBERS = """\
type dir = {centre, left}
percept battery(num), see(dir)
action wait, move(num), face(dir)
"""


def number_diags(rules: str, severity: str = "error") -> list[tuple[int, int, str]]:
    """Diagnostics of a procedure ``p`` with the given rules, from line 4."""
    source = NUMBERS + "proc p {\n" + rules + "\n  true ~> wait\n}\ntask main = p\n"
    return [d for d in diagnostics(source, severity) if "never used" not in d[2]]


NEW_CHECKS = [
    (
        "  battery(B) & C < 20 & B > 1 ~> wait",
        (5, 16, "variable C is used in arithmetic before the guard binds it"),
    ),
    (
        "  battery(B) & X is B + Y ~> move(X)",
        (5, 25, "variable Y is used in arithmetic before the guard binds it"),
    ),
    (
        "  battery(B) & not (B > Z) ~> wait",
        (5, 25, "variable Z is used in arithmetic before the guard binds it"),
    ),
    (
        "  battery(B) & B > _ ~> wait",
        (5, 20, "an anonymous variable '_' cannot be used in arithmetic"),
    ),
    ("  battery(B) & B > high ~> wait", (5, 20, "arithmetic on high, which is not a number")),
    (
        "  battery(B) & X is sqr(B) ~> move(X)",
        (5, 21, "'sqr' is not an arithmetic function (did you mean 'sqrt'?)"),
    ),
    (
        "  battery(B) & X is abs(B, 1) ~> move(X)",
        (5, 21, "the arithmetic function 'abs' takes 1 argument, not 2"),
    ),
    (
        "  see(centre) & N = 2 + 2 ~> move(N)",
        (
            5,
            35,
            "move expects a num as its 1st argument, not N = 2 + 2 ('=' does not evaluate: "
            "did you mean 'N is 2 + 2'?)",
        ),
    ),
    (
        "  see(centre) & D = right ~> face(D)",
        (5, 35, "face expects a dir as its 1st argument, not D = right"),
    ),
    (
        "  battery(B) & D is B * 2 ~> face(D)",
        (5, 35, "face expects a dir as its 1st argument, not D, a number"),
    ),
]


@pytest.mark.parametrize("rules, expected", NEW_CHECKS, ids=[m for _, (_, _, m) in NEW_CHECKS])
def test_new_check_error(rules: str, expected: tuple[int, int, str]) -> None:
    assert number_diags(rules) == [expected]


def test_a_head_variable_may_be_bound_by_the_call_so_a_clause_may_compute_with_it() -> None:
    source = (
        NUMBERS
        + "rel half(num, num)\nhalf(X, Y) <= Y is X / 2\n"
        + ("proc p {\n  battery(B) & half(B, H) ~> move(H)\n  true ~> wait\n}\ntask main = p\n")
    )
    assert diagnostics(source) == []
    assert [d for d in diagnostics(source, "warning") if "never used" not in d[2]] == []


def test_equals_with_arithmetic_warns_did_you_mean_is() -> None:
    assert number_diags("  battery(B) & N = B + 2 ~> move(N)", "warning") == [
        (5, 16, "'=' does not evaluate: N = B + 2 binds N to a term; did you mean 'N is B + 2'?")
    ]


def test_singleton_variables_warn_unless_their_name_starts_with_an_underscore() -> None:
    assert number_diags("  battery(B) & see(D) ~> move(B)", "warning") == [
        (5, 20, "singleton variable D: it occurs only once (write _ or _D if that is meant)")
    ]
    assert number_diags("  battery(B) & see(_D) ~> move(B)", "warning") == []
    clause = (
        NUMBERS
        + "rel low\nlow <= battery(B) & battery(C) & C < 5\n"
        + ("proc p {\n  low ~> wait\n  true ~> wait\n}\ntask main = p\n")
    )
    assert [d for d in diagnostics(clause, "warning") if "never used" not in d[2]] == [
        (5, 16, "singleton variable B: it occurs only once (write _ or _B if that is meant)")
    ]


def test_an_atomic_procedure_that_can_hold_no_resource_warns() -> None:
    source = (
        "type arm = {left, right}\ntype dir = {up}\nresource arm\naction hold(arm), go\n"
        "atomic proc grab(A: arm) {\n  true ~> hold(A)\n}\n"
        "atomic proc idle(D: dir) {\n  true ~> go\n}\n"
        "proc main {\n  true ~> grab(left)\n}\ntask t = main\ntask u = idle(up)\n"
    )
    assert diagnostics(source, "warning") == [
        (
            8,
            13,
            "atomic procedure 'idle' has no parameter that can hold a resource: it acquires "
            "nothing, so no other task waits for it",
        )
    ]


def test_a_program_without_a_task_warns() -> None:
    assert diagnostics("action go\nproc p {\n  true ~> go\n}\n", "warning") == [
        (
            1,
            1,
            "no task is declared: the program does nothing unless one is given "
            "(trc run --task NAME=CALL)",
        )
    ]


MISSPELT = [
    (
        "percepts see(dir)\ntype dir = {a}\n",
        (
            1,
            1,
            "'percepts' is not a keyword (did you mean 'percept'?): here it is read as a fact, "
            "and what follows as another",
        ),
    ),
    ("procc p { true ~> () }\n", (1, 1, "'procc' is not a keyword (did you mean 'proc'?)")),
    (
        "percept see\naction a\nproc p { see mintime 3 ~> a\n true ~> a }\n",
        (3, 14, "expected '~>' after the guard, found 'mintime' (did you mean 'min_time'?)"),
    ),
    (
        "percept see\naction a\nproc p { see comit_while see ~> a\n true ~> a }\n",
        (
            3,
            14,
            "expected '~>' after the guard, found 'comit_while' (did you mean 'commit_while'?)",
        ),
    ),
    (
        "percept see\naction a(int), b(int)\nproc p { see ~> a(1)\n                b(2)\n"
        "  true ~> a(2) }\n",
        (
            4,
            17,
            "missing ',' before 'b'? Without one, 'b' begins a new rule after the actions of "
            "the rule at line 3, and keyword 'true' follows where its '~>' should be",
        ),
    ),
]


@pytest.mark.parametrize("source, expected", MISSPELT, ids=[m for _, (_, _, m) in MISSPELT])
def test_misspelt_keywords_and_missing_commas(source: str, expected: tuple) -> None:
    try:
        found = diagnostics(source)  # (the checker's, for a program that parses)
    except TRSyntaxError as e:
        found = [(d.span.line, d.span.col, d.message) for d in e.diagnostics]
    assert found[0] == expected
