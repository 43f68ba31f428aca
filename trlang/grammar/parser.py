"""Source text -> AST, with every syntax error said in words and placed exactly.

Lark's LALR parser is driven token by token (its interactive parser) rather
than with ``Lark.parse``, for two reasons: a failed token can be explained from
what the parser was willing to accept at that point, and the parse can resume
at the next rule or top-level item, so one run reports several errors. The
lexer never fails: bad characters and unterminated strings are tokens of their
own, reported here. Nothing but ``TRSyntaxError`` leaves this module.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from lark import Lark, Token, Tree
from lark.exceptions import LarkError, UnexpectedInput

from trlang import ast
from trlang.errors import Diagnostic, Span, TRSyntaxError
from trlang.limits import (
    MAX_TERM_DEPTH,
    collector_paused,
    digits_problem,
    ensure_recursion_limit,
)
from trlang.terms import CONS, cons_arity_problem

_GRAMMAR = Path(__file__).with_name("tr.lark")
_MAX_ERRORS = 50

KEYWORDS = frozenset(
    "type proc atomic percept belief action rel resource task not forall true is "
    "or_while commit_while min_time mod".split()
)
_KEYWORD_TOKENS = frozenset(k.upper() for k in KEYWORDS)
#: tokens that begin a top-level declaration: where recovery resumes
_TOP_KEYWORDS = frozenset("TYPE PERCEPT BELIEF ACTION REL RESOURCE TASK PROC ATOMIC".split())
_OPENERS = {"LPAR": "RPAR", "LSQB": "RSQB", "LBRACE": "RBRACE"}
_CLOSERS = {v: k for k, v in _OPENERS.items()}
_NAME_TOKENS = frozenset({"ATOM", "QATOM", "FUNCTOR", "QFUNCTOR"})

#: how each token is named in messages
_WORDS = {
    "ARROW": "'~>'",
    "PLUSPLUS": "'++'",
    "CLAUSE_ARROW": "'<='",
    "IMPLIES": "'=>'",
    "DOTDOT": "'..'",
    "AEQ": "'=:='",
    "ANE": "'=\\='",
    "NEQ": "'\\='",
    "LE": "'=<'",
    "GE": "'>='",
    "EQ": "'='",
    "LT": "'<'",
    "GT": "'>'",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "DSLASH": "'//'",
    "SLASH": "'/'",
    "AMP": "'&'",
    "BAR": "'|'",
    "COLON": "':'",
    "COMMA": "','",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "ATOM": "a name",
    "QATOM": "a name",
    "FUNCTOR": "a name",
    "QFUNCTOR": "a name",
    "VAR": "a variable",
    "NUMBER": "a number",
    "STRING": "a string",
    "$END": "the end of the file",
    **{k.upper(): f"'{k}'" for k in KEYWORDS},
}
#: operators that could always continue an expression or guard: listing them
#: in "expected ..." only buries the useful alternatives
_NOISE = frozenset(
    "PLUS MINUS STAR SLASH DSLASH MOD EQ NEQ IS LT GT LE GE AEQ ANE AMP "
    "OR_WHILE COMMIT_WHILE MIN_TIME".split()
)
#: tokens that cannot be inside an open bracket: one was left unclosed
_BREAKS = frozenset("ARROW PLUSPLUS CLAUSE_ARROW RPAR RSQB RBRACE $END".split()) | _TOP_KEYWORDS
_TERM_START = frozenset("VAR NUMBER STRING LSQB".split())
_GUARD_START = frozenset("NOT TRUE FORALL".split())
#: what may begin a term, a guard or an item: where a name is the thing wanted
_STARTS = _NAME_TOKENS | _TERM_START | _GUARD_START | _TOP_KEYWORDS | {"LPAR", "MINUS"}

_UPDATES = {"remember": 1, "forget": 1, "start_task": 2, "kill_task": 1, "log": 1}
_UPDATE_FORMS = (
    "remember(Fact), forget(Pattern), start_task(Name, Call), kill_task(Name) or log(Term)"
)


class _KeepErrorTokens:
    """A no-op post-lexer whose only job is to keep Lark from dropping the
    error terminals, which no grammar rule uses."""

    always_accept = ("BAD_STRING", "BAD_QATOM", "BAD_CHAR")

    def process(self, stream):  # noqa: ANN001, ANN201 - Lark's protocol
        return stream


@functools.cache
def _lark() -> Lark:
    return Lark(
        _GRAMMAR.read_text(encoding="utf-8"),
        parser="lalr",
        lexer="basic",
        start=["start", "query", "term_only"],
        propagate_positions=True,
        maybe_placeholders=False,
        postlex=_KeepErrorTokens(),
    )


# ---------------------------------------------------------------- public API


def parse_program(source: str, file: str = "<string>") -> ast.Program:
    """Parse a whole ``.tr`` program; raise ``TRSyntaxError`` with every error found."""
    with collector_paused():
        tree = _parse(source, file, "start")
        builder = _Builder(file)
        items = _guarded(source, file, lambda: [builder.item(c) for c in tree.children])
    builder.raise_if_errors(source)
    span = Span(file, 1, 1, *_end_of(source))
    return ast.Program(items, file=file, span=span)


def parse_guard(source: str, file: str = "<query>") -> ast.GuardNode:
    """Parse one guard, such as a REPL query ``on(X, shared_table) & not holding(_, X)``."""
    tree = _parse(source, file, "query")
    builder = _Builder(file)
    guard = _guarded(source, file, lambda: builder.guard(tree.children[0]))
    builder.raise_if_errors(source)
    return guard


def parse_term(source: str, file: str = "<term>") -> ast.TermNode:
    """Parse one term, such as a task call given on the command line."""
    tree = _parse(source, file, "term_only")
    builder = _Builder(file)
    term = _guarded(source, file, lambda: builder.term(tree.children[0]))
    builder.raise_if_errors(source)
    return term


_T = TypeVar("_T")


def _guarded(source: str, file: str, build: Callable[[], _T]) -> _T:
    """Run an AST-building step; a bug there must still surface as a syntax
    error at a place, never as a bare Python exception."""
    try:
        return build()
    except TRSyntaxError:
        raise
    except RecursionError:
        message = "the text nests too deeply to be read"
    except Exception as exc:  # pragma: no cover - defensive
        message = f"internal parser error: {exc!r}"
    raise TRSyntaxError([Diagnostic("error", message, Span(file, 1, 1, 1, 1))], source)


def _end_of(source: str) -> tuple[int, int]:
    lines = source.split("\n")
    return len(lines), len(lines[-1]) + 1


# ---------------------------------------------------------------- tokens


def _tokenize(source: str, file: str, diags: list[Diagnostic]) -> list[Token]:
    """Lex, reporting and repairing bad tokens so that parsing can go on."""
    out: list[Token] = []
    for tok in _lark().lex(source):
        span = _span_of(tok, file)
        if tok.type == "BAD_CHAR":
            diags.append(Diagnostic("error", _bad_char_message(str(tok)), span))
            continue
        if tok.type in ("BAD_STRING", "BAD_QATOM"):
            quote = str(tok)[0]
            what = "string" if quote == '"' else "quoted atom"
            diags.append(
                Diagnostic(
                    "error",
                    f"unterminated {what}: it needs a closing {quote} on the same line",
                    span,
                )
            )
            tok = Token.new_borrow_pos("STRING" if quote == '"' else "QATOM", str(tok) + quote, tok)
        out.append(tok)
    # `on (X)`: a name, a space, then '(' on the same line is almost always a
    # compound written with a space; say so and read it as the compound.
    for k in range(len(out) - 1):
        tok, nxt = out[k], out[k + 1]
        if (
            tok.type in ("ATOM", "QATOM")
            and nxt.type == "LPAR"
            and nxt.line == tok.end_line
            and (nxt.start_pos or 0) > (tok.end_pos or 0)
        ):
            name = str(tok) if tok.type == "QATOM" else f"'{tok}'"
            fix = f"{tok}(...)" if tok.type == "QATOM" else f"'{tok}(...)'"
            diags.append(
                Diagnostic(
                    "error",
                    f"no space is allowed between {name} and '(': write {fix}",
                    _span_of(nxt, file),
                )
            )
            kind = "FUNCTOR" if tok.type == "ATOM" else "QFUNCTOR"
            out[k] = Token.new_borrow_pos(kind, str(tok), tok)
    _check_nesting(out, file, diags)
    return out


_OPENING = frozenset({"LPAR", "LSQB", "LBRACE"})
_CLOSING = frozenset({"RPAR", "RSQB", "RBRACE"})
#: tokens that each make a level of the syntax tree below the bracket they are in
_NESTING = frozenset({"PLUS", "MINUS", "STAR", "SLASH", "DSLASH", "MOD", "NOT"})
#: tokens that end an operand: the operators before them nest no further
_SEPARATING = frozenset(
    {"COMMA", "AMP", "BAR", "ARROW", "COLON", "CLAUSE_ARROW", "IMPLIES", "DOTDOT", "PLUSPLUS"}
    | {"EQ", "NEQ", "IS", "LT", "GT", "LE", "GE", "AEQ", "ANE"}
)


def _check_nesting(tokens: list[Token], file: str, diags: list[Diagnostic]) -> None:
    """Report the first place where the text nests deeper than ``MAX_TERM_DEPTH``.

    A level is a bracket, or an operator or ``not`` between the bracket and
    its operand, counted from the last separator (``,``, ``&``, a comparison,
    ``~>`` ...) of the same bracket: ``[[a]]`` nests 2 deep, ``1 + 2 + 3``
    and ``not not a`` 2 deep. Every part of trc that walks the program (the
    builder, the checker, the compiler) recurses over the syntax tree, so a
    deeper text is refused here, at its place, before any of them runs."""
    levels: list[int] = []  # per open bracket: the operators since its last separator
    top = depth = 0  # the operators outside any bracket; the current nesting
    for tok in tokens:
        kind = tok.type
        if kind in _OPENING:
            levels.append(0)
            depth += 1
        elif kind in _CLOSING:
            if levels:
                depth -= 1 + levels.pop()
        elif kind in _NESTING:
            if levels:
                levels[-1] += 1
            else:
                top += 1
            depth += 1
        elif kind in _SEPARATING:
            if levels:
                depth -= levels[-1]
                levels[-1] = 0
            else:
                depth -= top
                top = 0
        else:
            continue
        if depth > MAX_TERM_DEPTH:
            message = (
                f"the text nests more than {MAX_TERM_DEPTH} deep here (each bracket, "
                "operator and 'not' is a level): the limit of a term's nesting"
            )
            diags.append(Diagnostic("error", message, _span_of(tok, file)))
            return


def _bad_char_message(ch: str) -> str:
    if ch == ".":
        return "unexpected '.': facts, clauses and rules have no terminator"
    if ch == ";":
        return "unexpected ';': conjunction is written '&' and rules have no terminator"
    if ch.isprintable():
        return f"unexpected character '{ch}'"
    return f"unexpected character U+{ord(ch):04X}"


def _span_of(tok: Token, file: str) -> Span:
    return Span(file, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def _show(tok: Token) -> str:
    """A token as a message names it."""
    if tok.type == "$END":
        return "the end of the file"
    text = str(tok)
    if len(text) > 20:
        text = text[:17] + "..."
    if tok.type in _KEYWORD_TOKENS:
        return f"keyword '{text}'"
    if tok.type in ("QATOM", "QFUNCTOR"):
        return text
    return f"'{text}'"


# ---------------------------------------------------------------- parsing with recovery


def _parse(source: str, file: str, start: str) -> Tree:
    if not isinstance(source, str):
        raise TRSyntaxError(
            [Diagnostic("error", "the source must be text", Span(file, 1, 1, 1, 1))], None
        )
    ensure_recursion_limit()  # (the builder recurses over the tree: MAX_TERM_DEPTH deep)
    diags: list[Diagnostic] = []
    if source.startswith("\ufeff"):  # a byte-order mark: keep the columns, drop the mark
        source = " " + source[1:]
    try:
        tokens = _tokenize(source, file, diags)
        tree = _Driver(source, file, start, tokens, diags).run()
    except Exception as exc:  # pragma: no cover - defensive: the driver catches Lark's errors
        line, col = getattr(exc, "line", 1) or 1, getattr(exc, "column", 1) or 1
        message = "syntax error" if isinstance(exc, LarkError) else f"internal error: {exc!r}"
        diags.append(Diagnostic("error", message, Span(file, line, col, line, col + 1)))
        tree = None
    if diags or tree is None:
        raise TRSyntaxError(sorted(diags, key=_diag_order), source)
    return tree


def _diag_order(d: Diagnostic) -> tuple[int, int]:
    return d.span.line, d.span.col


class _Driver:
    """Feeds tokens to Lark's interactive LALR parser, explains each failure,
    and resumes at the next rule (inside a procedure) or item (at top level).

    Parser snapshots share their values (``deepcopy_values=False``): a deep copy
    at every procedure would make parsing quadratic, and once an error has been
    found the tree is thrown away: only the diagnostics count."""

    def __init__(
        self, source: str, file: str, start: str, tokens: list[Token], diags: list[Diagnostic]
    ) -> None:
        self.source, self.file, self.start = source, file, start
        self.tokens, self.diags = tokens, diags
        self.ip = _lark().parse_interactive(start=start)
        self.top = self.ip.copy(deepcopy_values=False)
        self.rule_start = self.top  # parser state just inside the current proc's '{'
        self.brackets: list[Token] = []
        self.proc_name: str | None = None  # the procedure being read, 'proc' to '}'
        self.proc_brace: Token | None = None  # the open proc's '{'
        self.failed_at = -1

    def run(self) -> Tree | None:
        i = 0
        while i < len(self.tokens):
            tok = self.tokens[i]
            try:
                self.ip.feed_token(tok)
            except UnexpectedInput:
                if not self.fail(i, tok) or self.start != "start":
                    return None
                i = self.recover(i)
                continue
            self.track(i, tok)
            i += 1
        end = self._end_token()
        try:
            return self.ip.feed_eof(end)
        except UnexpectedInput:
            self.fail(len(self.tokens), end)
            return None

    def _end_token(self) -> Token:
        if self.tokens:
            last = self.tokens[-1]
            line, col, pos = last.end_line, last.end_column, last.end_pos
        else:
            line, col, pos = 1, 1, 0
        return Token("$END", "", pos, line, col, line, col, pos)

    def track(self, i: int, tok: Token) -> None:
        """Follow brackets and procedures, which messages and recovery use."""
        kind = tok.type
        if kind == "PROC":
            nxt = self.tokens[i + 1] if i + 1 < len(self.tokens) else None
            self.proc_name = str(nxt) if nxt is not None and nxt.type in _NAME_TOKENS else "?"
        if kind in _OPENERS:
            if kind == "LBRACE" and self.proc_name is not None and not self.brackets:
                self.proc_brace = tok
                self.rule_start = self.ip.copy(deepcopy_values=False)
            self.brackets.append(tok)
        elif kind in _CLOSERS and self.brackets:
            opener = self.brackets.pop()
            if opener is self.proc_brace:
                self.proc_brace = None
                self.proc_name = None

    # ------------------------------------------------------------ errors

    def fail(self, i: int, tok: Token) -> bool:
        """Record the error at token ``i``; False once there are too many."""
        prev = self.tokens[i - 1] if i > 0 else None
        try:
            expected = set(self.ip.accepts())
        except Exception:  # pragma: no cover - defensive: only the message suffers
            expected = set()
        message = self.explain(tok, prev, expected)
        span = _span_of(tok, self.file)
        joined = None
        if "ARROW" in expected and self.proc_brace is not None:
            joined = self._missing_comma(i)
        if joined is None and self.proc_brace is None:
            joined = self._misspelt_declaration(i)
        if joined is not None:
            message, span = joined
        elif tok.type in _NAME_TOKENS:
            message += _keyword_hint(str(tok), expected)
        if tok.type == "$END":
            line, column = tok.line or 0, tok.column or 0
            span = Span(self.file, line, column, line, column + 1)
        if not any(d.span.line == span.line and d.span.col == span.col for d in self.diags):
            self.diags.append(Diagnostic("error", message, span))
        return len(self.diags) < _MAX_ERRORS

    def explain(self, tok: Token, prev: Token | None, expected: set[str]) -> str:
        kind, found = tok.type, _show(tok)
        proc = f"procedure '{self.proc_name}'" if self.proc_name else "the procedure"
        if kind in _CLOSERS and (not self.brackets or self.brackets[-1].type != _CLOSERS[kind]):
            inner = self.brackets[-1] if self.brackets else None
            if inner is None or inner is self.proc_brace:
                return f"unexpected {found}: there is no {_WORDS[_CLOSERS[kind]]} to close"
            return self._unclosed(inner, found)
        if kind == "$END":
            if self.brackets:
                opener = self.brackets[-1]
                line, column = opener.line, opener.column
                if opener is self.proc_brace:
                    return (
                        f"the file ends inside {proc}: expected '}}' to close the '{{' "
                        f"at line {line}, column {column}"
                    )
                return (
                    f"the file ends before the {_WORDS[opener.type]} at line {opener.line}, "
                    f"column {opener.column} is closed"
                )
        if self.brackets and self.brackets[-1] is not self.proc_brace:
            inner = self.brackets[-1]
            if _OPENERS[inner.type] in expected and kind in _BREAKS:
                return self._unclosed(inner, found)
        if prev is not None and prev.type == "ARROW":
            return (
                f"expected an action after '~>' (a call, '()' or a timed sequence "
                f"'[a : 2, b]'), found {found}"
            )
        if prev is not None and prev.type == "MIN_TIME":
            return f"expected a time in seconds after 'min_time', found {found}"
        if prev is not None and prev.type == "PLUSPLUS":
            return f"expected an update after '++' ({_UPDATE_FORMS}), found {found}"
        if kind in _TOP_KEYWORDS and self.proc_brace is not None:
            brace = self.proc_brace
            return (
                f"expected '}}' to close {proc} (its '{{' is at line {brace.line}) before {found}"
            )
        if kind in _KEYWORD_TOKENS and expected & _NAME_TOKENS and expected <= _STARTS:
            return (
                f"'{tok}' is a keyword and cannot be used as a name; "
                f"write '{tok}' in single quotes for the atom"
            )
        if kind == "CLAUSE_ARROW" and "LE" in expected:
            return "'<=' is not a comparison: write '=<' for 'less than or equal'"
        if kind == "LPAR" and prev is not None and prev.type == "VAR":
            return f"a variable cannot take arguments: '{prev}(' is not a term"
        if "LBRACE" in expected and self.proc_name is not None and self.proc_brace is None:
            return (
                f"expected '{{' after the head of {proc}: a procedure's rules go "
                f"between '{{' and '}}', found {found}"
            )
        if prev is not None and prev.type == "VAR" and expected == {"COLON"}:
            return f"expected ':' and the type of parameter {prev}, found {found}"
        if "ARROW" in expected:
            return f"expected '~>' after the guard, found {found}"
        if kind == "ARROW" and self.proc_brace is not None:
            return "unexpected '~>': this rule has no guard, or the rule before it has no action"
        wanted = _describe(expected)
        if not wanted:
            return f"unexpected {found}"
        return f"expected {wanted}, found {found}"

    def _missing_comma(self, i: int) -> tuple[str, Span] | None:
        """Where '~>' is wanted after a guard that is one call right after a
        rule's actions (``~> a(1) b(2)``), a ',' was left out: the call was
        meant as another action, not as the guard of a new rule."""
        tokens = self.tokens
        arrow = i - 1
        while arrow >= 0 and tokens[arrow].type not in ("ARROW", "LBRACE"):
            arrow -= 1
        if arrow < 0 or tokens[arrow].type != "ARROW":
            return None
        end = _skip_calls(tokens, arrow + 1)  # (the rule's actions)
        if end is None or end >= i or tokens[end].type not in _NAME_TOKENS:
            return None
        if _skip_calls(tokens, end, one=True) != i:
            return None
        name = tokens[end]
        return (
            f"missing ',' before '{name}'? Without one, '{name}' begins a new rule after "
            f"the actions of the rule at line {tokens[arrow].line}, and {_show(tokens[i])} "
            "follows where its '~>' should be",
            _span_of(name, self.file),
        )

    def _misspelt_declaration(self, i: int) -> tuple[str, Span] | None:
        """An error at top level on a line that begins with a name close to a
        declaration keyword (``procc p {``): the keyword was misspelt."""
        tokens = self.tokens
        line = tokens[i].line if i < len(tokens) else None
        j = i
        while j > 0 and tokens[j - 1].line == line:
            j -= 1
        first = tokens[j] if j < i else None
        if first is None or first.column != 1 or first.type not in _NAME_TOKENS:
            return None
        words = sorted(k.lower() for k in _TOP_KEYWORDS)
        close = difflib.get_close_matches(str(first), words, n=1, cutoff=0.7)
        if not close:
            return None
        return (
            f"'{first}' is not a keyword (did you mean '{close[0]}'?)",
            _span_of(first, self.file),
        )

    @staticmethod
    def _unclosed(opener: Token, found: str) -> str:
        closer = _WORDS[_OPENERS[opener.type]]
        return (
            f"expected {closer} to close the {_WORDS[opener.type]} at line {opener.line}, "
            f"column {opener.column}, found {found}"
        )

    # ------------------------------------------------------------ recovery

    def recover(self, i: int) -> int:
        """Choose the token to resume at and reset the parser to suit it."""
        tokens = self.tokens
        tok = tokens[i]
        first_on_line = i == 0 or (tokens[i - 1].end_line or 0) < (tok.line or 0)
        j = i if first_on_line and self.failed_at != i else self._next_line(i)
        self.failed_at = j
        if self.proc_brace is not None:
            if j < len(tokens) and tokens[j].type not in _TOP_KEYWORDS:
                self.ip = self.rule_start.copy(deepcopy_values=False)
                self.brackets = [self.proc_brace]
                return j
        # back to top level: the next declaration keyword, or a name at column 1
        while j < len(tokens):
            t = tokens[j]
            if t.type in _TOP_KEYWORDS:
                break
            if t.column == 1 and t.type in _NAME_TOKENS and j != i:
                break
            j += 1
        self.ip = self.top.copy(deepcopy_values=False)
        self.brackets = []
        self.proc_brace = None
        self.proc_name = None
        return j

    def _next_line(self, i: int) -> int:
        line = self.tokens[i].line or 0
        j = i + 1
        while j < len(self.tokens) and (self.tokens[j].line or 0) <= line:
            j += 1
        return j


def _skip_calls(tokens: list[Token], j: int, one: bool = False) -> int | None:
    """The index after the call (``one``) or comma-separated calls from
    ``tokens[j]``; None if there is no call there."""
    while True:
        if j >= len(tokens) or tokens[j].type not in _NAME_TOKENS:
            return None
        j += 1
        if j < len(tokens) and tokens[j].type == "LPAR" and tokens[j - 1].type.endswith("FUNCTOR"):
            depth = 0
            while j < len(tokens):
                depth += {"LPAR": 1, "RPAR": -1}.get(tokens[j].type, 0)
                j += 1
                if depth == 0:
                    break
        if one or j >= len(tokens) or tokens[j].type != "COMMA":
            return j
        j += 1


def _keyword_hint(name: str, expected: set[str]) -> str:
    """ " (did you mean 'min_time'?)" for a name close to a keyword the
    parser would have taken here."""
    keywords = sorted(k.lower() for k in expected if k in _KEYWORD_TOKENS)
    close = difflib.get_close_matches(name, keywords, n=1, cutoff=0.7)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _describe(expected: set[str]) -> str:
    """Readable names for what the parser would have accepted."""
    useful = expected - _NOISE
    if not useful:
        useful = expected
    phrases: list[str] = []
    if useful & (_TERM_START | _NAME_TOKENS):
        phrases.append("a guard" if "NOT" in useful else "a term")
        useful = useful - _TERM_START - _NAME_TOKENS - _GUARD_START - {"LPAR", "MINUS"}
    for kind in sorted(useful, key=_token_rank):
        word = _WORDS.get(kind)
        if word and word not in phrases:
            phrases.append(word)
    if len(phrases) > 5:
        phrases = phrases[:5]
    if len(phrases) <= 1:
        return "".join(phrases)
    return ", ".join(phrases[:-1]) + " or " + phrases[-1]


_RANK = "ARROW RPAR RSQB RBRACE COMMA BAR COLON EQ LBRACE LPAR".split()


def _token_rank(kind: str) -> tuple[int, str]:
    return (_RANK.index(kind) if kind in _RANK else len(_RANK), kind)


# ---------------------------------------------------------------- parse tree -> AST

_ESCAPES = {"n": "\n", "t": "\t", "\\": "\\", "'": "'", '"': '"', "0": "\0"}


def _unquote(text: str) -> str:
    return re.sub(r"\\(.)", lambda m: _ESCAPES.get(m.group(1), m.group(1)), text[1:-1])


def _name(tok: Token | Tree) -> str:
    return _unquote(str(tok)) if str(tok).startswith("'") else str(tok)


def _number(text: str) -> int | float:
    if re.fullmatch(r"\d+", text):
        if digits_problem(text) is not None:
            raise _TooLong(digits_problem(text))
        return int(text)
    value = float(text)
    if value == math.inf:
        raise _TooLong(f"the number {text} is too large for a float")
    return value


class _TooLong(ValueError):
    """A number literal past ``MAX_INT_DIGITS`` (reported at the literal)."""


_NOT_A_TERM = {
    "and_guard": "a conjunction ('&')",
    "not_guard": "'not'",
    "compare": "a comparison",
    "forall": "'forall'",
}
_NOT_A_GOAL = {
    "var": "a variable",
    "number": "a number",
    "string": "a string",
    "list": "a list",
    "binop": "an arithmetic expression",
    "minus": "an arithmetic expression",
}


class _Builder:
    """Turns Lark's parse tree into ``trlang.ast`` nodes, with spans, and
    collects the errors the grammar is too lenient to catch."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.diags: list[Diagnostic] = []

    def raise_if_errors(self, source: str) -> None:
        if self.diags:
            raise TRSyntaxError(sorted(self.diags, key=_diag_order), source)

    def error(self, message: str, span: Span) -> None:
        self.diags.append(Diagnostic("error", message, span))

    def span(self, node: Tree | Token) -> Span:
        if isinstance(node, Token):
            return _span_of(node, self.file)
        m = node.meta
        return Span(self.file, m.line, m.column, m.end_line, m.end_column)

    @staticmethod
    def subtrees(tree: Tree | Token) -> list[Tree]:
        return [c for c in tree.children if isinstance(c, Tree)] if isinstance(tree, Tree) else []

    # ------------------------------------------------------------ terms

    def term(self, node: Tree | Token) -> ast.TermNode:
        span = self.span(node)
        if isinstance(node, Token):  # pragma: no cover - the grammar wraps tokens
            return ast.Atom(str(node), span=span)
        kind, kids = node.data, node.children
        if kind == "var":
            return ast.Var(str(kids[0]), span=span)
        if kind == "atom":
            return ast.Atom(_name(kids[0]), span=span)
        if kind == "number":
            try:
                return ast.Num(_number(str(kids[0])), span=span)
            except _TooLong as e:
                self.error(str(e), span)
                return ast.Num(0, span=span)
        if kind == "string":
            return ast.Str(_unquote(str(kids[0])), span=span)
        if kind == "compound":
            args = [self.term(c) for c in self.subtrees(node)]
            name = _name(kids[0])
            if name == CONS and len(args) != 2:
                self.error(cons_arity_problem(len(args)), span)
            return ast.Compound(name, args, span=span)
        if kind == "list":
            return self.list_term(node, span)
        if kind == "binop":
            left, op, right = kids
            return ast.Compound(str(op), [self.term(left), self.term(right)], span=span)
        if kind == "minus":
            operand = self.term(kids[1])
            if isinstance(operand, ast.Num) and isinstance(kids[1], Tree):
                if kids[1].data == "number":
                    return ast.Num(-operand.value, span=span)
            return ast.Compound("-", [operand], span=span)
        if kind == "paren":
            return self.term(kids[1])
        if kind == "true":
            self.error(
                "'true' is a keyword and cannot be used as a term; write 'true' in "
                "single quotes for the atom",
                span,
            )
            return ast.Atom("true", span=span)
        what = _NOT_A_TERM.get(kind, "this")
        self.error(f"{what} cannot be used as a term", span)
        return ast.Atom("?", span=span)

    def list_term(self, node: Tree, span: Span) -> ast.ListTerm:
        items: list[ast.TermNode] = []
        tail: ast.TermNode | None = None
        after_bar = False
        for child in node.children:
            if isinstance(child, Token):
                after_bar = after_bar or child.type == "BAR"
            elif after_bar:
                tail = self.term(child)
            else:
                items.append(self.term(child))
        return ast.ListTerm(items, tail, span=span)

    def call(self, node: Tree | Token) -> ast.Atom | ast.Compound:
        term = self.term(node)
        assert isinstance(term, ast.Atom | ast.Compound)
        return term

    # ------------------------------------------------------------ guards

    def guard(self, node: Tree | Token) -> ast.GuardNode:
        span = self.span(node)
        kind = node.data if isinstance(node, Tree) else "?"
        kids = node.children if isinstance(node, Tree) else []
        if kind == "and_guard":
            parts: list[ast.GuardNode] = []
            for child in self.subtrees(node):
                part = self.guard(child)
                parts.extend(part.parts if isinstance(part, ast.AndGuard) else [part])
            return ast.AndGuard(parts, span=span)
        if kind == "not_guard":
            return ast.NotGuard(self.guard(kids[1]), span=span)
        if kind == "compare":
            left, op, right = kids
            return ast.CompareGuard(str(op), self.term(left), self.term(right), span=span)
        if kind == "true":
            return ast.TrueGuard(span=span)
        if kind == "forall":
            cond, then = self.subtrees(node)
            return ast.ForallGuard(self.guard(cond), self.guard(then), span=span)
        if kind == "paren":
            return self.guard(kids[1])
        if kind in ("atom", "compound"):
            return ast.CallGuard(self.call(node), span=span)
        what = _NOT_A_GOAL.get(kind, "this")
        self.error(
            f"{what} cannot be a goal: a guard is made of calls, comparisons, "
            "'not', 'forall' and 'true'",
            span,
        )
        return ast.TrueGuard(span=span)

    # ------------------------------------------------------------ rules and procedures

    def rule(self, node: Tree) -> ast.Rule:
        rule = ast.Rule(ast.TrueGuard(), ast.NoAction(), span=self.span(node))
        for child in self.subtrees(node):
            kind = child.data
            if kind == "while_part":
                rule.while_kind = str(child.children[0])
                rule.while_cond = self.guard(child.children[1])
            elif kind == "bare_while":  # (``or_while min_time T`` is ``min_time T``)
                kind_text = str(child.children[0])
                rule.while_kind = kind_text if kind_text == "commit_while" else None
            elif kind == "min_part":
                rule.min_time = self.term(child.children[1])
            elif kind in ("no_action", "action_list", "timed"):
                rule.action = self.action(child)
            elif kind == "updates":
                rule.updates = [self.update(c) for c in self.subtrees(child)]
            else:
                rule.guard = self.guard(child)
        return rule

    def action(self, node: Tree) -> ast.ActionNode:
        span = self.span(node)
        if node.data == "no_action":
            return ast.NoAction(span=span)
        if node.data == "action_list":
            return ast.ActionList([self.call(c) for c in self.subtrees(node)], span=span)
        steps = [self.step(c) for c in self.subtrees(node)]
        for step in steps[:-1]:
            if step.duration is None:
                self.error(
                    "only the last step of a timed sequence may lack a duration: "
                    "write ': seconds' after this step",
                    step.span,
                )
        return ast.TimedSequence(steps, span=span)

    def step(self, node: Tree) -> ast.TimedStep:
        calls: list[ast.Atom | ast.Compound] = []
        duration: ast.TermNode | None = None
        after_colon = False
        for child in node.children:
            if isinstance(child, Token):
                after_colon = after_colon or child.type == "COLON"
            elif after_colon:
                duration = self.term(child)
            else:
                calls.append(self.call(child))
        return ast.TimedStep(calls, duration, span=self.span(node))

    def update(self, node: Tree) -> ast.Update:
        term = self.call(node)
        args = term.args if isinstance(term, ast.Compound) else []
        name = term.name if isinstance(term, ast.Atom) else term.functor
        arity = _UPDATES.get(name)
        if arity is None:
            self.error(f"'{name}' is not an update: updates are {_UPDATE_FORMS}", term.span)
        elif len(args) != arity:
            plural = "argument" if arity == 1 else "arguments"
            self.error(f"{name} takes {arity} {plural}, not {len(args)}", term.span)
        return ast.Update(name, list(args), span=term.span)

    def proc(self, node: Tree) -> ast.Proc:
        head = next(c for c in node.children if isinstance(c, Tree) and c.data == "proc_head")
        name_tok = head.children[0]
        params = [self.param(p) for p in self.subtrees(head)]
        rules = [self.rule(r) for r in self.subtrees(node) if r.data == "rule"]
        atomic = any(isinstance(c, Token) and c.type == "ATOMIC" for c in node.children)
        return ast.Proc(
            str(name_tok),
            params,
            rules,
            atomic,
            span=self.span(node),
            name_span=self.span(name_tok),
        )

    def param(self, node: Tree) -> ast.Param:
        var, _colon, texpr = node.children
        return ast.Param(str(var), self.type_expr(texpr), span=self.span(node))

    # ------------------------------------------------------------ types and declarations

    def type_expr(self, node: Tree) -> ast.TypeExpr:
        span, kind = self.span(node), node.data
        if kind == "union_type":
            return ast.UnionType([self.type_expr(c) for c in self.subtrees(node)], span=span)
        if kind == "enum_type":
            atoms = [self.term(c) for c in self.subtrees(node)]
            return ast.EnumType([a for a in atoms if isinstance(a, ast.Atom)], span=span)
        if kind == "range_type":
            low, high = (self.int_lit(c) for c in self.subtrees(node))
            return ast.RangeType(low, high, span=span)
        if kind == "type_name":
            return ast.TypeRef(str(node.children[0]), span=span)
        args = [self.type_expr(c) for c in self.subtrees(node)]
        return ast.TypeRef(str(node.children[0]), args, span=span)

    def int_lit(self, node: Tree) -> int:
        text = "".join(str(c) for c in node.children)
        if not re.fullmatch(r"-?\d+", text):
            self.error(f"the bounds of a range must be integers, not {text}", self.span(node))
            return 0
        return int(text)

    def item(self, node: Tree) -> ast.Item:
        span, kind, kids = self.span(node), node.data, node.children
        if kind == "type_decl":
            return ast.TypeDecl(
                str(kids[1]), self.type_expr(kids[3]), span=span, name_span=self.span(kids[1])
            )
        if kind == "pred_decl":
            sigs = [self.sig(c) for c in self.subtrees(node)]
            return ast.PredDecl(str(kids[0]), sigs, span=span)
        if kind == "resource_decl":
            texpr = self.type_expr(kids[1])
            members = texpr.members if isinstance(texpr, ast.UnionType) else [texpr]
            return ast.ResourceDecl(list(members), span=span)
        if kind == "task_decl":
            return ast.TaskDecl(
                str(kids[1]), self.call(kids[3]), span=span, name_span=self.span(kids[1])
            )
        if kind == "fact":
            return ast.Fact(self.call(kids[0]), span=span)
        if kind == "clause":
            return ast.Clause(self.call(kids[0]), self.guard(kids[2]), span=span)
        return self.proc(node)

    def sig(self, node: Tree) -> ast.PredSig:
        types = [self.type_expr(c) for c in self.subtrees(node)]
        return ast.PredSig(str(node.children[0]), types, span=self.span(node))
