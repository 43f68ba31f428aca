"""The reproducers of issue 25, each with its exact message: inputs that
crashed, hung or printed a traceback now get our own error, at a place, and
the program, the run or the REPL goes on (docs/language.md, "Limits")."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from trlang.errors import CompileError
from trlang.program import compile_source, load_program
from trlang.repl import Repl
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol
from trlang.terms import format_term

ROOT = Path(__file__).resolve().parent.parent


def compile_errors(source: str) -> list[str]:
    with pytest.raises(CompileError) as info:
        compile_source(source, "lim.tr")
    return [f"{d.span.line}:{d.span.col}: {d.message}" for d in info.value.diagnostics]


def run_reports(source: str, engine: str, times: int = 1, percepts=("go",)) -> tuple[list, Agent]:
    reports: list = []
    agent = Agent(compile_source(source, "lim.tr"), on_report=reports.append, engine=engine)
    for t in range(times):
        agent.sense(float(t), list(percepts))
    return [
        f"{r.span.line}:{r.span.col}: {r.message}" if r.span else r.message for r in reports
    ], agent


ENGINES = ["fast", "reference"]


# ---------------------------------------------------------------- program text


def test_a_literal_of_too_many_digits_is_an_error_at_it() -> None:
    source = "action x(int)\nproc p { true ~> x(" + "9" * 4301 + ") }\ntask m = p\n"
    assert compile_errors(source) == ["2:20: an integer of 4301 digits: the limit is 4300"]


def test_a_float_literal_past_the_floats_is_an_error_at_it() -> None:
    source = "action forward, stop\nproc p { true ~> [forward : 1e309, stop] }\ntask m = p\n"
    assert compile_errors(source) == ["2:29: the number 1e309 is too large for a float"]


def test_a_file_that_is_not_utf8_is_an_error_at_its_byte(tmp_path: Path) -> None:
    path = tmp_path / "bad.tr"
    path.write_bytes(b"action x\xff\xfe\nproc p { true ~> x }\n")
    with pytest.raises(CompileError) as info:
        load_program(path)
    assert (
        str(info.value)
        == f"{path}:1:9: error: the file is not UTF-8 text: byte 0xff cannot be read"
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_deeply_nested_guards_and_terms_compile_and_run(engine: str) -> None:
    nots = "action x\npercept a\nproc p { " + "not " * 20 + "(a) ~> x\n true ~> x }\ntask m = p\n"
    deep = "action x\npercept a(term)\nproc p { a(" + "[" * 200 + "]" * 200 + ") ~> x\n"
    deep += " true ~> x }\ntask m = p\n"
    for source in (nots, deep):
        reports, agent = run_reports(source, engine, percepts=())
        assert reports == [] and [str(a) for a in agent.actions] == ["x"]


DEEP_GUARDS = {
    # the limit itself: 999 brackets and the procedure's brace, 998 operators
    "a list 999 deep": ("X = " + "[" * 999 + "]" * 999, "x(X)", "x(" + "[" * 999 + "]" * 999 + ")"),
    "a sum of 998 terms": ("X is " + " + ".join(["1"] * 998), "x(X)", "x(998)"),
    "999 nots": ("not " * 999 + "b", "x(0)", "x(0)"),
    "1 + (1 + (...)) 499 deep": ("X is " + "(1 + " * 499 + "1" + ")" * 499, "x(X)", "x(500)"),
    # past it: refused at the place where the 1001st level starts
    "a list 3000 deep": ("X = " + "[" * 3000 + "]" * 3000, "x(X)", "3:1017"),
    "a sum of 6000 terms": ("X is " + " + ".join(["1"] * 6000), "x(X)", "3:4017"),
    "1000 nots": ("not " * 1000 + "b", "x(0)", "3:4010"),
    "unary minus 1000 times": ("X is " + "-" * 1000 + "1", "x(X)", "3:1018"),
}


@pytest.mark.parametrize("case", DEEP_GUARDS, ids=list(DEEP_GUARDS))
def test_a_guard_nests_at_most_1000_deep(case: str) -> None:
    guard, action, expected = DEEP_GUARDS[case]
    source = f"percept a, b\naction x(term)\nproc p {{ a & {guard} ~> {action}\n"
    source += "  true ~> x(none) }\ntask m = p\n"
    if expected[0].isdigit():  # (a place: refused there)
        message = (
            "the text nests more than 1000 deep here (each bracket, operator and 'not' "
            "is a level): the limit of a term's nesting"
        )
        assert compile_errors(source) == [f"{expected}: {message}"]
        return
    for engine in ENGINES:
        reports, agent = run_reports(source, engine, percepts=("a",))
        assert reports == []
        (act,) = [format_term(a) for a in agent.actions]
        assert act == expected


# ---------------------------------------------------------------- runaway programs


RUNAWAY = [
    (
        "percept go\naction a\nproc p { go min_time " + "9" * 400 + " ~> a\n  true ~> () }\n"
        "task m = p\n",
        ["3:10: a duration too large for a number of seconds"],
    ),
    (
        "percept go\naction x(num)\nproc p { go & X is " + "9" * 400 + " * 1.0 ~> x(X)\n"
        "  true ~> x(0) }\ntask m = p\n",
        ["3:15: the result of * is too large for a number"],
    ),
    (
        "percept go\naction x\nrel ping(int), pong(int)\nping(X) <= pong(X)\npong(X) <= ping(X)\n"
        "proc p { go & ping(3) ~> x\n  true ~> () }\ntask m = p\n",
        ["6:10: the relation ping/1 recurses too deeply (an endless recursion?)"],
    ),
    (
        "percept go\naction x\nrel left(int)\nleft(X) <= left(X)\n"
        "proc p { go & left(1) ~> x\n  true ~> () }\ntask m = p\n",
        ["5:10: the relation left/1 recurses too deeply (an endless recursion?)"],
    ),
    (
        "percept go\nproc p { true ~> p }\ntask m = p\n",
        [
            "2:10: the task's stack is 1000 calls deep at the call p: a procedure that calls "
            "itself without end?"
        ],
    ),
    (
        "percept go\nproc p(N: int) { M is N + 1 ~> p(M) }\ntask m = p(0)\n",
        [
            "2:18: the task's stack is 1000 calls deep at the call p(1000): a procedure that "
            "calls itself without end?"
        ],
    ),
    (
        "percept go\nproc p { true ~> q }\nproc q { true ~> p }\ntask m = p\n",
        [
            "3:10: the task's stack is 1000 calls deep at the call p: a procedure that calls "
            "itself without end?"
        ],
    ),
    (
        "percept go\naction a, b\nproc p { true ~> [a : 0.000001, b : 0.000001] }\ntask m = p\n",
        ["3:10: a repeating timed sequence lasts 2e-06 seconds: the shortest is 0.001"],
    ),
    (
        "percept go\nbelief n(int)\naction x(int)\n"
        "proc p { n(N) & M is N * N ~> x(1) ++ forget(n(N)), remember(n(M))\n"
        "         true ~> x(0) ++ remember(n(3)) }\ntask m = p\n",
        ["4:17: the result of * has more than 4300 digits"],
    ),
    (
        "percept go\nbelief t(term)\naction x\n"
        "proc p { t(T) ~> x ++ forget(t(T)), remember(t(f(f(T))))\n"
        "         true ~> x ++ remember(t(a)) }\ntask m = p\n",
        ["4:37: the fact to remember nests more than 1000 deep"],
    ),
    (
        "percept go\naction x(int)\nproc p { go & length(L, "
        + "9" * 400
        + ") & length(L, N) ~> x(N)\n"
        "  true ~> x(0) }\ntask m = p\n",
        ["3:10: length/2 would make a list of more than 100000 items (the limit)"],
    ),
    (
        "percept go\nbelief k(int)\naction c(int), b\nk(0)\n"
        "proc p { k(N) & M is N + 1 min_time 1e-25 ~> c(N) ++ forget(k(N)), remember(k(M))\n"
        "  true ~> b }\ntask m = p\n",
        ["5:10: min_time of 1e-25 seconds: the shortest is 0.001"],
    ),
    (
        "percept go\naction a\nproc p(N: int) { M is N + 1 ~> a ++ start_task(M, p(M)) }\n"
        "task m = p(0)\n",
        ["3:37: cannot start task 256: 256 tasks run already (the limit)"],
    ),
    (
        "percept go\naction a\nproc p(N: int) {\n"
        "  M is N * 2 & K is M + 1 ~> a ++ start_task(M, p(M)), start_task(K, p(K)) }\n"
        "task m = p(1)\n",
        ["4:56: cannot start task 257: 256 tasks run already (the limit)"],
    ),
]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("source, expected", RUNAWAY, ids=[e[0] for _, e in RUNAWAY])
def test_a_runaway_program_ends_its_task_with_our_error(engine, source, expected) -> None:
    reports, agent = run_reports(source, engine)
    assert reports[: len(expected)] == expected
    assert not any("Error" in r or "Traceback" in r for r in reports)


# ---------------------------------------------------------------- percept lines


def protocol_errors(lines: list[str]) -> tuple[list[str], str]:
    program = load_program(ROOT / "programs" / "seeker.tr")
    errors: list[str] = []
    out = io.StringIO()
    run_protocol(Agent(program), lines, out, errors.append, "in.jsonl")
    return errors, out.getvalue()


def test_bad_json_lines_are_reported_and_skipped_and_the_run_goes_on() -> None:
    lines = [
        '{"time": 0, "percepts": []}',
        '{"time": 1, "percepts": ' + "[" * 100_000 + "]" * 100_000 + "}",
        '{"time": 1e999}',
        '{"time": NaN}',
        '{"time": Infinity}',
        '{"time": ' + "9" * 5000 + "}",
        '{"time": 2, "percepts": ["see(' + "9" * 5000 + ')"]}',
        '{"time": 3, "percepts": ["see(centre)"]}',
        '{"time": 4, "percepts": ["see(up)"]}',
        '{"time": 5, "percepts": ["see(up)"]}',
    ]
    errors, out = protocol_errors(lines)
    assert errors == [
        "in.jsonl:2: error: the JSON nests more than 1000 deep; line skipped",
        'in.jsonl:3: error: "time" must be a finite number, not inf; line skipped',
        'in.jsonl:4: error: "time" must be a finite number, not nan; line skipped',
        'in.jsonl:5: error: "time" must be a finite number, not inf; line skipped',
        "in.jsonl:6: error: a number of more than 4300 digits; line skipped",
        'in.jsonl:7: error: bad percept "see(' + "9" * 195 + "...: it does not parse (column 5: "
        "an integer of 5000 digits: the limit is 4300); ignored",
        'in.jsonl:9: error: bad percept "see(up)": argument 1 of see(up), up, is not of the '
        "declared type dir; ignored",
        'in.jsonl:10: error: bad percept "see(up)": argument 1 of see(up), up, is not of the '
        "declared type dir; ignored",
    ]
    assert [json.loads(line)["time"] for line in out.splitlines()] == [0.0, 3.0, 4.0]


def test_nesting_is_counted_in_json_and_in_a_facts_text_apart() -> None:
    """A fact's text (a JSON string) nested past the limit is that fact's
    error: the rest of its line is applied. A line nesting arrays and objects
    past the limit, whatever their mix, is skipped."""
    deep_fact = "see(" + "[" * 1001 + "]" * 1001 + ")"
    lines = [
        json.dumps({"time": 0, "percepts": ["touching", deep_fact]}),
        '{"time": 1, "percepts": [' + '[{"a": ' * 500 + "1" + "}]" * 500 + "]}",
        '{"time": 2, "percepts": []}',
    ]
    errors, out = protocol_errors(lines)
    assert errors == [
        'in.jsonl:1: error: bad percept "see(' + "[" * 195 + "...: it does not parse "
        "(column 1004: the term nests more than 1000 deep); ignored",
        "in.jsonl:2: error: the JSON nests more than 1000 deep; line skipped",
    ]
    # (touching: grab; then nothing seen at time 2: turn to look)
    assert [json.loads(line)["actions"] for line in out.splitlines()] == [["grab"], ["turn(left)"]]


# ---------------------------------------------------------------- the REPL


def test_the_repl_answers_bad_numbers_with_our_errors() -> None:
    repl = Repl(load_program(ROOT / "programs" / "counter.tr"))
    assert repl.handle("run inf") == "error: run takes a number of seconds, not 'inf'"
    assert repl.handle("run 1e400") == "error: run takes a number of seconds, not '1e400'"
    assert repl.handle("?- X is 1.5 * " + "9" * 400) == (
        "<query>:1:4: error: the result of * is too large for a number"
    )
    assert repl.handle("+parcel(" + "9" * 5000 + ")") == (
        "error: column 8: an integer of 5000 digits: the limit is 4300"
    )
    assert repl.handle("+parcel(ünï)") == "error: column 8: unexpected character 'ü'"
    assert repl.handle("?- count(N)") == "N = 0"  # (and it goes on)
