"""Fuzzing the front end: whatever the text, ``parse_program`` and ``check``
raise nothing but ``TRSyntaxError`` (or ``CheckError``), and every diagnostic
points inside the text."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.test_parser import PATROL, SEEKER, TOWER
from trlang.checker import check
from trlang.errors import CheckError, TRSyntaxError
from trlang.grammar import parse_guard, parse_program

FUZZ = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], database=None
)

TOKENS = (
    "proc atomic type percept belief action rel resource task not forall true is "
    "or_while commit_while min_time mod ~> ++ <= => .. = \\= =< >= =:= =\\= < > + - * / // "
    "& | : , ( ) [ ] { } on( a b X _ Y 3 -2 0.5 1e-3 'q' \"s\" list( remember( forget( "
    "start_task( kill_task( log( # é . ; \n"
).split(" ")
PROGRAMS = [TOWER, SEEKER, PATROL]


def front_end(source: str) -> None:
    """Run parse + check; only the toolchain's own errors may come out."""
    try:
        program = parse_program(source, "fuzz.tr")
    except TRSyntaxError as exc:
        assert exc.diagnostics, "a syntax error must carry a diagnostic"
        for d in exc.diagnostics:
            assert d.span.line >= 1 and d.span.col >= 1 and d.message
            assert d.span.line <= source.count("\n") + 1
            d.format(source)
        return
    except CheckError:  # pragma: no cover - check returns diagnostics instead
        return
    _, diags = check(program)
    for d in diags:
        assert d.severity in ("error", "warning") and d.span.line >= 1
        d.format(source)


@FUZZ
@given(
    st.text(alphabet=st.sampled_from("abXY_(){}[]|&,:=<>~+-*/.'\"#\n 0123456789é\\"), max_size=120)
)
def test_random_text(source: str) -> None:
    front_end(source)


@FUZZ
@given(st.lists(st.sampled_from(TOKENS), max_size=60), st.sampled_from([" ", "\n", ""]))
def test_random_token_sequences(tokens: list[str], sep: str) -> None:
    front_end(sep.join(tokens))


@st.composite
def mutated_program(draw: st.DrawFn) -> str:
    """A real program with a few random edits: deletions, insertions, swaps."""
    text = draw(st.sampled_from(PROGRAMS))
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 12)))
        op = draw(st.sampled_from(["delete", "insert", "replace", "duplicate"]))
        if op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + draw(st.sampled_from(TOKENS)) + text[i:]
        elif op == "replace":
            text = text[:i] + draw(st.sampled_from(TOKENS)) + text[j:]
        else:
            text = text[:j] + text[i:j] + text[j:]
    return text


@FUZZ
@given(mutated_program())
def test_mutated_programs(source: str) -> None:
    front_end(source)


@FUZZ
@given(st.text(max_size=40))
def test_random_queries(source: str) -> None:
    try:
        parse_guard(source)
    except TRSyntaxError:
        pass


def test_deep_nesting_is_a_syntax_error_or_parses() -> None:
    for source in ["f(" * 3000, "x(" + "[" * 2000 + "]" * 2000 + ")", "t(" + "-" * 3000 + "1)"]:
        front_end(source)
    front_end("p(" + " + ".join(["1"] * 3000) + ")")
