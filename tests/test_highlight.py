"""The TR lexer for Pygments (``trlang.highlight``): its tokens, that it never
fails, that it lexes every shipped program cleanly, that Pygments finds it as a
plugin, and the REPL's lexer on a typed line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from prompt_toolkit.document import Document
from pygments.lexers import get_lexer_by_name, get_lexer_for_filename
from pygments.token import (
    Comment,
    Error,
    Generic,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    String,
    Whitespace,
)

from trlang.highlight import TRLexer, TRReplLexer
from trlang.repl import _lexer

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted([*ROOT.glob("programs/*.tr"), *ROOT.glob("examples/*.tr")])


class CommandsLexer(TRReplLexer):
    commands = frozenset(["step", "help", "start", "why", "listing"])


def tokens(text: str, lexer: TRLexer | None = None) -> list[tuple[object, str]]:
    lexer = lexer if lexer is not None else TRLexer()
    return [(t, v) for _, t, v in lexer.get_tokens_unprocessed(text) if t is not Whitespace]


def test_the_tokens_of_a_rule():
    line = "job(T, A, _) & not done(T) min_time 2.5 ~> work(T, 'Arm 1') ++ remember(n(3)) # go"
    assert tokens(line) == [
        (Name.Function, "job"),
        (Punctuation, "("),
        (Name.Variable, "T"),
        (Punctuation, ","),
        (Name.Variable, "A"),
        (Punctuation, ","),
        (Name.Variable, "_"),
        (Punctuation, ")"),
        (Operator, "&"),
        (Operator.Word, "not"),
        (Name.Function, "done"),
        (Punctuation, "("),
        (Name.Variable, "T"),
        (Punctuation, ")"),
        (Keyword, "min_time"),
        (Number.Float, "2.5"),
        (Operator, "~>"),
        (Name.Function, "work"),
        (Punctuation, "("),
        (Name.Variable, "T"),
        (Punctuation, ","),
        (Name.Constant, "'Arm 1'"),
        (Punctuation, ")"),
        (Operator, "++"),
        (Name.Builtin, "remember"),
        (Punctuation, "("),
        (Name.Function, "n"),
        (Punctuation, "("),
        (Number.Integer, "3"),
        (Punctuation, ")"),
        (Punctuation, ")"),
        (Comment.Single, "# go"),
    ]


def test_declarations_operators_and_keywords():
    assert tokens("atomic proc do(T: atom) {") == [
        (Keyword.Declaration, "atomic"),
        (Keyword.Declaration, "proc"),
        (Name.Function, "do"),
        (Punctuation, "("),
        (Name.Variable, "T"),
        (Operator, ":"),
        (Keyword.Type, "atom"),
        (Punctuation, ")"),
        (Punctuation, "{"),
    ]
    assert tokens("type level = 0..10") == [
        (Keyword.Declaration, "type"),
        (Name.Class, "level"),
        (Operator, "="),
        (Number.Integer, "0"),
        (Operator, ".."),
        (Number.Integer, "10"),
    ]
    # `task t = ...` declares, `task(N, C)` is the built-in relation
    assert tokens("task t = go")[0] == (Keyword.Declaration, "task")
    assert tokens("task(N, C)")[0] == (Name.Builtin, "task")
    assert [v for t, v in tokens("a <= b => c =:= d =\\= e \\= f =< g >= h // i | j") if t is Operator] == [
        "<=", "=>", "=:=", "=\\=", "\\=", "=<", ">=", "//", "|",
    ]  # fmt: skip
    assert tokens("X is Y mod 2 & true & forall(p => q) or_while commit_while 1e-3") == [
        (Name.Variable, "X"),
        (Operator.Word, "is"),
        (Name.Variable, "Y"),
        (Operator.Word, "mod"),
        (Number.Integer, "2"),
        (Operator, "&"),
        (Keyword.Constant, "true"),
        (Operator, "&"),
        (Keyword, "forall"),
        (Punctuation, "("),
        (Name.Constant, "p"),
        (Operator, "=>"),
        (Name.Constant, "q"),
        (Punctuation, ")"),
        (Keyword, "or_while"),
        (Keyword, "commit_while"),
        (Number.Float, "1e-3"),
    ]
    # a keyword inside a longer name is a name
    assert tokens("true_x notable Procs") == [
        (Name.Constant, "true_x"),
        (Name.Constant, "notable"),
        (Name.Variable, "Procs"),
    ]
    assert tokens('"a \\" b"') == [(String.Double, '"a \\" b"')]


def test_what_the_language_lacks_is_an_error_token():
    assert tokens('X = "open') == [(Name.Variable, "X"), (Operator, "="), (Error, '"open')]
    assert tokens("f('open, b)\nx") == [
        (Name.Function, "f"),
        (Punctuation, "("),
        (Error, "'open, b)"),
        (Name.Constant, "x"),
    ]
    assert tokens("a ; é") == [(Name.Constant, "a"), (Error, ";"), (Error, "é")]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_program_lexes_cleanly(path):
    source = path.read_text(encoding="utf-8")
    found = list(TRLexer().get_tokens_unprocessed(source))
    assert [(i, v) for i, t, v in found if t in Error] == []
    assert "".join(v for _, _, v in found) == source
    kinds = {t for _, t, _ in found}
    assert {Keyword.Declaration, Name.Function, Operator, Comment.Single} <= kinds


def test_the_shipped_programs_are_there():
    names = {p.name for p in SHIPPED}
    assert {"seeker.tr", "towers.tr", "car_parking.tr"} <= names


@given(st.text())
def test_any_text_lexes_to_itself(text):
    for lexer in (TRLexer(), CommandsLexer()):
        found = list(lexer.get_tokens_unprocessed(text))
        assert "".join(v for _, _, v in found) == text
        position = 0
        for index, _, value in found:  # each token where the one before ended
            assert index == position and value
            position += len(value)


@given(st.text(alphabet=st.characters(exclude_characters="\r\ufeff")))
def test_get_tokens_keeps_the_text(text):
    """What prompt_toolkit's ``PygmentsLexer`` asks for: no newline stripped or added."""
    lexer = TRLexer(stripnl=False, stripall=False, ensurenl=False)
    assert "".join(v for _, v in lexer.get_tokens(text)) == text


def test_pygments_finds_the_plugin():
    assert type(get_lexer_by_name("tr")) is TRLexer
    assert type(get_lexer_by_name("teleor")) is TRLexer
    assert type(get_lexer_for_filename("towers.tr")) is TRLexer
    assert TRLexer.name == "TR" and TRLexer.filenames == ["*.tr"]
    done = subprocess.run(
        [sys.executable, "-m", "pygments", "-l", "tr", "-f", "raw"],
        input="proc p { true ~> () }\n",
        capture_output=True,
        text=True,
        check=True,
    )
    assert done.stdout.splitlines()[:3] == [
        "Token.Keyword.Declaration\t'proc'",
        "Token.Text.Whitespace\t' '",
        "Token.Name.Function\t'p'",
    ]


def test_the_repl_lexer():
    lexer = CommandsLexer()
    assert tokens("  ?- see(X)", lexer) == [
        (Generic.Prompt, "?-"),
        (Name.Function, "see"),
        (Punctuation, "("),
        (Name.Variable, "X"),
        (Punctuation, ")"),
    ]
    assert tokens("step 3", lexer) == [(Keyword, "step"), (Number.Integer, "3")]
    assert tokens("help ?-", lexer) == [(Keyword, "help"), (Keyword, "?-")]
    assert tokens("help why", lexer) == [(Keyword, "help"), (Keyword, "why")]
    assert tokens("start d=worker(d)", lexer) == [
        (Keyword, "start"),
        (Name.Constant, "d"),
        (Operator, "="),
        (Name.Function, "worker"),
        (Punctuation, "("),
        (Name.Constant, "d"),
        (Punctuation, ")"),
    ]
    # a command word only at the start, and not as a functor: a bare guard
    assert tokens("start(x) & step", lexer)[0] == (Name.Function, "start")
    assert tokens("holding & step", lexer)[:2] == [(Name.Constant, "holding"), (Operator, "&")]
    assert tokens("+see(left)", lexer)[:2] == [(Operator, "+"), (Name.Function, "see")]


def test_the_repl_highlights_through_prompt_toolkit():
    fragments = _lexer().lex_document(Document("listing seek"))(0)
    assert fragments == [
        ("class:pygments.keyword", "listing"),
        ("class:pygments.text.whitespace", " "),
        ("class:pygments.name.constant", "seek"),
    ]
    fragments = _lexer().lex_document(Document("?- on(X, b) & X \\= c"))(0)
    assert fragments[0] == ("class:pygments.generic.prompt", "?-")
    assert ("class:pygments.operator", "\\=") in fragments
