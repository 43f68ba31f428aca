"""Syntax highlighting of TR programs: a Pygments lexer, and the REPL's.

``TRLexer`` (name ``TR``, aliases ``tr`` and ``teleor``, files ``*.tr``)
follows the tokens of the grammar (``trlang/grammar/tr.lark``, LANGUAGE.md
section 1). It is registered as a Pygments plugin (the ``pygments.lexers``
entry point in ``pyproject.toml``), so ``pygmentize -l tr`` and Markdown
renderers that use Pygments find it once trlang is installed.

``TRReplLexer`` lexes one line typed at ``trc repl``: a leading command word
(``step``, ``why``, ...), ``?-``, then the rest as TR text. ``trc repl``
uses it through ``prompt_toolkit.lexers.PygmentsLexer``.

Neither ever raises: text the language does not have (an unterminated
string or quoted atom, a character outside the grammar) comes out as
``Error`` tokens, one at a time, and the tokens' texts always add up to the
input.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from pygments.lexer import RegexLexer, bygroups, words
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
from pygments.token import (
    _TokenType as TokenType,
)

__all__ = ["TRLexer", "TRReplLexer"]

DECLARATIONS = ("type", "atomic", "proc", "percept", "belief", "action", "rel", "resource", "task")
"""The keywords that begin a declaration (LANGUAGE.md section 1)."""
OPERATOR_WORDS = ("not", "is", "mod")
RULE_KEYWORDS = ("forall", "or_while", "commit_while", "min_time")
BUILTIN_TYPES = ("int", "float", "num", "atom", "string", "term", "list")
BUILTINS = (
    # the built-in relations, the updates and the arithmetic functions
    "member",
    "append",
    "length",
    "task",
    "now",
    "remember",
    "forget",
    "start_task",
    "kill_task",
    "log",
    "abs",
    "min",
    "max",
    "sqrt",
)

_NAME = r"[a-z][A-Za-z0-9_]*"
_QUOTED = r"'(?:[^'\\\n]|\\.)*'"


class TRLexer(RegexLexer):
    """The TR language of trlang (LANGUAGE.md): keywords, comments, variables,
    atoms, functors, numbers, strings and the operators (``~>``, ``++``,
    ``<=``, ``&``, ...)."""

    name = "TR"
    aliases = ["tr", "teleor"]
    filenames = ["*.tr"]
    mimetypes = ["text/x-teleor"]

    tokens = {
        "root": [
            (r"\s+", Whitespace),
            (r"#[^\n]*", Comment.Single),
            # what a declaration names: `proc seek {`, `type dir = ...`
            (
                r"(proc)(\s+)(" + _NAME + ")",
                bygroups(Keyword.Declaration, Whitespace, Name.Function),
            ),
            (r"(type)(\s+)(" + _NAME + ")", bygroups(Keyword.Declaration, Whitespace, Name.Class)),
            # `task(N, C)` is the built-in relation, `task t = ...` the declaration
            (r"task(?=\()", Name.Builtin),
            (words(DECLARATIONS, suffix=r"\b"), Keyword.Declaration),
            (words(OPERATOR_WORDS, suffix=r"\b"), Operator.Word),
            (r"true\b", Keyword.Constant),
            (words(RULE_KEYWORDS, suffix=r"\b"), Keyword),
            (words(BUILTIN_TYPES, suffix=r"\b"), Keyword.Type),
            (words(BUILTINS, suffix=r"(?=\()"), Name.Builtin),
            (_NAME + r"(?=\()", Name.Function),
            (_QUOTED + r"(?=\()", Name.Function),
            (_NAME, Name.Constant),
            (_QUOTED, Name.Constant),
            (r"[A-Z_][A-Za-z0-9_]*", Name.Variable),
            (r"\d+(?:\.\d+(?:[eE][+-]?\d+)?|[eE][+-]?\d+)", Number.Float),
            (r"\d+", Number.Integer),
            (r'"(?:[^"\\\n]|\\.)*"', String.Double),
            # the operators, the longest first (`=:=` before `=`, `//` before `/`)
            (r"~>|\+\+|<=|=>|\.\.|=:=|=\\=|\\=|=<|>=|//|[=<>+\-*/&|:]", Operator),
            (r"[()\[\]{},]", Punctuation),
            # what the grammar has no token for: an unterminated string or quoted
            # atom (to the end of the line), any other character (one at a time)
            (r"[\"'][^\n]*", Error),
            (r".", Error),
        ]
    }


class TRReplLexer(TRLexer):
    """One line typed at ``trc repl``: the command word at its start (one of
    ``commands``, which the REPL sets in a subclass) or ``?-``, and after
    ``help`` the command asked about; the rest is TR text."""

    name = "TR REPL"
    aliases = ["tr-repl"]
    filenames = []
    mimetypes = []

    commands: frozenset[str] = frozenset()
    """The REPL's command words (``trlang.repl.COMMANDS``)."""

    _WORD = re.compile(_NAME + r"(?=\s|$)")

    def get_tokens_unprocessed(  # type: ignore[override]
        self, text: str, stack: tuple[str, ...] = ("root",)
    ) -> Iterator[tuple[int, TokenType, str]]:
        pos = len(text) - len(text.lstrip())
        if pos:
            yield 0, Whitespace, text[:pos]
        word = self._WORD.match(text, pos)
        if text.startswith("?-", pos):
            yield pos, Generic.Prompt, "?-"
            pos += 2
        elif word is not None and word.group() in self.commands:
            yield pos, Keyword, word.group()
            pos = word.end()
            asked = text[pos:].strip()
            if word.group() == "help" and (asked in self.commands or asked in ("?-", "+", "-")):
                start = text.index(asked, pos)
                if start > pos:
                    yield pos, Whitespace, text[pos:start]
                yield start, Keyword, asked
                pos = start + len(asked)
        for index, token, value in super().get_tokens_unprocessed(text[pos:], stack):
            yield index + pos, token, value
