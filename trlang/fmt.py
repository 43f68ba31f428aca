"""``trc fmt``: lay a TR program out canonically, keeping every comment.

The formatter works on Lark's parse tree, which keeps every token as written,
so that numbers, quoted atoms, strings and parentheses come out exactly as
they went in, and the result always parses to the same AST. Only the space
between tokens changes:

- one declaration, fact, clause or rule a line; rules indented by four spaces
  inside ``proc ... {`` / ``}``;
- a space after each comma and around each operator (``&``, ``=``, ``is``,
  ``+``, ``<=``, ``~>``, ``++``, ``|``...), none inside brackets, none after a
  unary minus, ``X: type`` in parameters, ``step : T`` in timed sequences;
- the ``~>`` of a procedure's rules in one column, past the end of the
  longest guard (of its last line, if it is broken) that is at most 60
  characters long; a rule whose guard is longer has its ``~>`` on the next
  line, in the column. The ``or_while``, ``commit_while`` or ``min_time`` of
  the rules that have one are in a column of their own (past guards of at
  most 40 characters). The ``<=`` of a run of clauses (past heads of at most
  32 characters; a longer head keeps one space), the ``=`` of a run of
  ``type`` or ``task`` declarations, and what follows the keyword of a run of
  ``percept``/``belief``/``action``/``rel`` declarations are each in one
  column too (a run: items of one kind on consecutive lines, comments allowed
  between them, no blank line);
- a line that would be longer than 100 characters is broken before an ``&``
  of a rule's guard or a clause's body (the continuation of a guard indented
  by eight spaces, of a clause's body under its start), before ``or_while``,
  ``commit_while``, ``min_time`` or ``++``, before a clause's ``<=``, or
  after a comma of a declaration's list; nothing else is broken, so a line
  may still be longer (so a rule is on one line unless it is too long or
  its guard too long to line up);
- a comment on a line of its own stays on a line of its own above what it
  was above (indented as that is); a comment at the end of a line stays at
  the end of the line of the token it followed; end-of-line comments of
  consecutive lines are lined up, two spaces after the longest of the lines
  that have one;
- blank lines between items and between rules are kept, several as one;
  none at the start or end of the file or of a procedure's body; trailing
  spaces go; the file ends with one newline.

Formatting is idempotent: the layout is decided by the tokens and the
comments alone, never by the old spacing (but for the blank lines).
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lark import Token, Tree

from trlang.errors import TRSyntaxError
from trlang.grammar.parser import _lark, _parse, parse_program

WIDTH = 100
INDENT = 4
RULE_ALIGN_MAX = 60  # the widest guard whose rule still lines its ~> up
GUARD_ALIGN_MAX = 40  # the widest guard whose or_while/commit_while/min_time is lined up
HEAD_ALIGN_MAX = 32  # the widest clause head whose <= is lined up

_COMMENT = re.compile(r"#[^\n]*")


def format_source(source: str, file: str = "<string>") -> str:
    """The canonical layout of a program; raises ``TRSyntaxError`` (with every
    syntax error) if it does not parse."""
    if source.startswith("\ufeff"):  # a byte-order mark: the parser reads it as a space
        source = source[1:]
    parse_program(source, file)  # every syntax error, said as `trc check` says it
    tree = _parse(source, file, "start")
    return _Formatter(source, tree).run()


def comments_of(source: str) -> list[str]:
    """The text of every comment in a program, in order, without trailing
    spaces (what the formatter keeps)."""
    if source.startswith("\ufeff"):
        source = source[1:]
    out: list[str] = []
    pos = 0
    for tok in _lark().lex(source):
        out += [m.group().rstrip() for m in _COMMENT.finditer(source, pos, tok.start_pos or 0)]
        pos = tok.end_pos or 0
    out += [m.group().rstrip() for m in _COMMENT.finditer(source, pos)]
    return out


# ---------------------------------------------------------------- output tokens


@dataclass
class _Out:
    """One token as it is laid out."""

    text: str
    idx: int  # its index among the source's tokens (where its comments are kept)
    sp: str = " "  # the space before it, when it follows another token on its line
    brk: bool = False  # a line may break before it
    align: int | None = None  # pad the line to this column, then a space, then it
    anchor: bool = False  # the unit's later lines start at its column
    reach: int | None = None  # break before it unless all up to outs[reach] fits
    own_line: bool = False  # (with align) past the column, go to the next line


@dataclass
class _Line:
    code: str  # with its indentation
    comment: str | None = None  # at its end
    kind: str = "code"  # "code", "comment" (a comment alone) or "blank"


@dataclass
class _Comment:
    text: str
    blank_before: bool  # a blank line lay between it and what came before


@dataclass
class _Unit:
    """An item (or a procedure's head, rule or closing brace) to lay out."""

    kind: str
    outs: list[_Out]
    indent: int = 0
    cont: int = INDENT  # where its continuation lines start, but for anchors
    tree: Tree | None = None
    extra: dict[str, int] = field(default_factory=dict)


_OPEN = frozenset({"LPAR", "LSQB", "LBRACE"})
_CLOSE = frozenset({"RPAR", "RSQB", "RBRACE", "COMMA"})
_PRED_KINDS = frozenset({"percept", "belief", "action", "rel"})


class _Formatter:
    def __init__(self, source: str, tree: Tree) -> None:
        self.source = source
        self.tree = tree
        self.tokens: list[Token] = list(tree.scan_values(lambda v: isinstance(v, Token)))
        self.index = {id(t): i for i, t in enumerate(self.tokens)}
        self.leading: dict[int, list[_Comment]] = {}
        self.trailing: dict[int, str] = {}
        self.blank_before: set[int] = set()
        self._collect_comments()

    # ------------------------------------------------------------ comments

    def _collect_comments(self) -> None:
        src, toks = self.source, self.tokens
        for i in range(len(toks) + 1):
            start = toks[i - 1].end_pos or 0 if i > 0 else 0
            end = toks[i].start_pos or 0 if i < len(toks) else len(src)
            pos, first = start, True
            for m in _COMMENT.finditer(src, start, end):
                newlines = src.count("\n", pos, m.start())
                text = m.group().rstrip()
                if first and i > 0 and newlines == 0:
                    self.trailing[i - 1] = text
                else:
                    self.leading.setdefault(i, []).append(_Comment(text, newlines >= 2))
                pos, first = m.end(), False
            if i < len(toks) and src.count("\n", pos, end) >= 2:
                self.blank_before.add(i)

    def _interior_comments(self, outs: list[_Out], lo: int, hi: int) -> bool:
        """Whether a comment forces a line break among ``outs[lo:hi]`` (a
        comment before any of them but the first, or after any of them)."""
        for k in range(lo, hi):
            if (k > lo and outs[k].idx in self.leading) or outs[k].idx in self.trailing:
                return True
        return False

    # ------------------------------------------------------------ the whole file

    def run(self) -> str:
        items = [c for c in self.tree.children if isinstance(c, Tree)]
        lines: list[_Line] = []
        units: list[_Unit] = []
        for item in items:
            if item.data == "proc":
                units.extend(self._proc(item))
            else:
                unit = _Unit(self._item_kind(item), self.walk(item), tree=item)
                if item.data == "clause":
                    arrow = next(
                        k for k, o in enumerate(unit.outs) if self._type(o) == "CLAUSE_ARROW"
                    )
                    unit.outs[arrow].brk = True
                    unit.extra["arrow"] = arrow
                units.append(unit)
        self._align_items(units)
        at_start = True  # (no blank line at the top of the file, nor after a '{')
        for unit in units:
            self._emit(lines, unit, at_start)
            at_start = unit.kind == "proc_head"
        for c in self.leading.get(len(self.tokens), []):
            if c.blank_before and lines:
                lines.append(_Line("", kind="blank"))
            lines.append(_Line("", c.text, kind="comment"))
        return _render(lines)

    def _emit(self, lines: list[_Line], unit: _Unit, at_start: bool) -> None:
        first = unit.outs[0].idx
        indent = INDENT if unit.kind == "proc_end" else unit.indent
        for c in self.leading.get(first, []):
            if c.blank_before and not at_start and lines:
                lines.append(_Line("", kind="blank"))
            lines.append(_Line(" " * indent, c.text, kind="comment"))
            at_start = False
        if first in self.blank_before and not at_start and lines and unit.kind != "proc_end":
            lines.append(_Line("", kind="blank"))
        lines.extend(self._fill(unit))

    def _type(self, o: _Out) -> str:
        return str(self.tokens[o.idx].type)

    @staticmethod
    def _item_kind(item: Tree) -> str:
        if item.data == "pred_decl":
            return "pred"
        return str(item.data)

    # ------------------------------------------------------------ lines

    def _width(self, outs: list[_Out], lo: int, hi: int) -> int:
        """The width of ``outs[lo:hi]`` on one line (without the first's space)."""
        if lo >= hi:
            return 0
        return len(outs[lo].text) + sum(len(o.sp) + len(o.text) for o in outs[lo + 1 : hi])

    def _piece(self, outs: list[_Out], k: int) -> int:
        """The width from ``outs[k]`` to the next place a line may break."""
        j = k + 1
        while j < len(outs):
            o = outs[j]
            if o.brk or o.align is not None or o.idx in self.leading:
                break
            if outs[j - 1].idx in self.trailing:
                break
            j += 1
        return self._width(outs, k, j)

    def _reach(self, outs: list[_Out], k: int) -> int:
        reach = outs[k].reach
        if reach is None or self._interior_comments(outs, k, reach):
            return self._piece(outs, k)
        return self._width(outs, k, reach)

    def _fill(self, unit: _Unit, stop: int | None = None) -> list[_Line]:
        """The unit's lines (up to ``outs[stop]``, without it, if given)."""
        outs = unit.outs
        lines: list[_Line] = []
        cur = " " * unit.indent
        fresh = True  # nothing on the line yet but its indentation
        cont = unit.cont
        last = len(outs) - 1
        for k, o in enumerate(outs):
            if k == stop:
                return [*lines, _Line(cur)]
            if k > 0 and o.idx in self.leading:
                if not fresh:
                    lines.append(_Line(cur))
                for c in self.leading[o.idx]:
                    lines.append(_Line(" " * cont, c.text, kind="comment"))
                cur, fresh = " " * cont, True
            sp = o.sp
            if o.align is not None:
                if len(cur) <= o.align:
                    cur = cur.ljust(o.align)
                    sp = " "
                elif fresh:
                    sp = ""
                elif not o.own_line and len(cur) + 1 + self._piece(outs, k) <= WIDTH:
                    sp = " "
                else:
                    lines.append(_Line(cur))
                    cur, sp = " " * o.align, " "
            elif fresh:
                sp = ""
            elif o.brk and len(cur) + len(sp) + self._reach(outs, k) > WIDTH:
                lines.append(_Line(cur))
                cur, sp = " " * cont, ""
            cur += sp + o.text
            fresh = False
            if o.anchor:
                cont = len(cur) - len(o.text)
            if k < last and o.idx in self.trailing:
                lines.append(_Line(cur, self.trailing[o.idx]))
                cur, fresh = " " * cont, True
        lines.append(_Line(cur, self.trailing.get(outs[-1].idx)))
        return lines

    # ------------------------------------------------------------ alignment

    def _align_items(self, units: list[_Unit]) -> None:
        """Line up runs of top-level items of one kind (and a procedure's rules)."""
        run: list[_Unit] = []
        for unit in [*units, None]:
            if unit is not None and run and unit.kind == run[-1].kind and not self._blank(unit):
                run.append(unit)
                continue
            if run:
                self._align_run(run)
            run = [unit] if unit is not None else []

    def _blank(self, unit: _Unit) -> bool:
        """Whether a blank line comes before the unit (or its comments)."""
        first = unit.outs[0].idx
        return first in self.blank_before or any(
            c.blank_before for c in self.leading.get(first, [])
        )

    def _align_run(self, run: list[_Unit]) -> None:
        kind = run[0].kind
        if kind in ("type_decl", "task_decl"):
            # `type NAME = ...`: the '=' is the third token
            width = max(len(u.outs[1].text) for u in run)
            for u in run:
                u.outs[2].sp = " " * (width - len(u.outs[1].text) + 1)
        elif kind == "pred":
            width = max(len(u.outs[0].text) for u in run)
            for u in run:
                u.outs[1].sp = " " * (width - len(u.outs[0].text) + 1)
        elif kind == "clause":
            heads = []
            for u in run:
                arrow = u.extra["arrow"]
                if not self._interior_comments(u.outs, 0, arrow + 1):
                    heads.append(self._width(u.outs, 0, arrow))
            fitting = [w for w in heads if w <= HEAD_ALIGN_MAX]
            if fitting:
                column = max(fitting)
                for u in run:
                    u.outs[u.extra["arrow"]].align = column

    def _align_rules(self, rules: list[_Unit]) -> None:
        # the or_while / commit_while / min_time column
        guards: list[tuple[_Unit, int]] = []
        for u in rules:
            g = u.extra.get("while")
            if g is not None and not self._interior_comments(u.outs, 0, g + 1):
                guards.append((u, self._width(u.outs, 0, g)))
        fitting = [w for _, w in guards if w <= GUARD_ALIGN_MAX]
        if fitting:
            column = max(fitting)
            for u, w in guards:
                if w <= column:
                    u.outs[u.extra["while"]].sp = " " * (column - w + 1)
        # the ~> column: past the end of the longest guard (its last line, if it
        # is broken) that is short enough
        widths = []
        for u in rules:
            arrow = u.extra["arrow"]
            if not self._interior_comments(u.outs, 0, arrow + 1):
                last = self._fill(u, stop=arrow)[-1].code
                widths.append(len(last) - INDENT)
        fitting = [w for w in widths if w <= RULE_ALIGN_MAX]
        if fitting:
            for u in rules:
                u.outs[u.extra["arrow"]].align = INDENT + max(fitting)
                u.outs[u.extra["arrow"]].own_line = True

    # ------------------------------------------------------------ procedures

    def _proc(self, node: Tree) -> list[_Unit]:
        head: list[_Out] = []
        rules: list[_Unit] = []
        close: list[_Out] = []
        for child in node.children:
            if isinstance(child, Token) and child.type == "RBRACE":
                close = [self.out(child, "")]
            elif isinstance(child, Tree) and child.data == "rule":
                rules.append(self._rule(child))
            elif isinstance(child, Token):
                head.append(self.out(child))
            else:
                head += self.walk(child)
        self._align_rules(rules)
        return [
            _Unit("proc_head", head),
            *rules,
            _Unit("proc_end", close, indent=0),
        ]

    def _rule(self, node: Tree) -> _Unit:
        outs: list[_Out] = []
        extra: dict[str, int] = {}
        for child in node.children:
            if isinstance(child, Token):  # '~>'
                extra["arrow"] = len(outs)
                outs.append(self.out(child, brk=True))
                continue
            kind = child.data
            if kind in ("while_part", "bare_while", "min_part"):
                extra.setdefault("while", len(outs))
                part = self.walk(child)
                part[0].brk = True
                outs += part
            elif kind == "updates":
                extra["updates"] = len(outs)
                part = self.walk(child)
                part[0].brk = True
                outs += part
            elif "arrow" in extra:  # the action
                outs += self.walk(child)
            else:  # the guard
                outs += self.guard(child, top=True)
        if "while" in extra:  # `G commit_while C ~> A` too long: break before commit_while
            outs[extra["while"]].reach = extra.get("updates", len(outs))
        return _Unit("rule", outs, indent=INDENT, cont=2 * INDENT, extra=extra)

    # ------------------------------------------------------------ the tree walk

    def out(self, tok: Token, sp: str = " ", brk: bool = False) -> _Out:
        return _Out(str(tok), self.index[id(tok)], sp, brk)

    def guard(self, node: Tree | Token, top: bool = False) -> list[_Out]:
        """A guard; at the top of a rule or clause body, a line may break
        before each '&'."""
        outs = self.walk(node)
        if top and isinstance(node, Tree) and node.data == "and_guard":
            amps = {self.index[id(c)] for c in node.children if isinstance(c, Token)}
            for o in outs:
                if o.idx in amps:
                    o.brk = True
        return outs

    def walk(self, node: Tree | Token) -> list[_Out]:
        if isinstance(node, Token):
            return [self.out(node)]
        kind = node.data
        outs: list[_Out] = []
        prev: str | None = None  # the type of the previous token of this node
        for child in node.children:
            part = self.walk(child) if kind != "while_part" else self.guard(child, top=True)
            if kind == "clause" and isinstance(child, Tree) and prev == "CLAUSE_ARROW":
                part = self.guard(child, top=True)
                part[0].anchor = True
            first = part[0]
            ctype = child.type if isinstance(child, Token) else None
            first.sp = self._space(kind, prev, ctype, outs)
            if kind in ("pred_decl", "enum_type", "proc_head") and ctype is None:
                # the members of a declaration's list: break after its commas
                if prev in ("COMMA",):
                    first.brk = True
                elif prev is not None and not any(o.anchor for o in outs):
                    first.anchor = True
            if kind in ("union_type",) and ctype == "BAR":
                first.brk = True
            outs += part
            prev = ctype if ctype is not None else "tree"
        return outs

    @staticmethod
    def _space(kind: str, prev: str | None, ctype: str | None, outs: list[_Out]) -> str:
        """The space before a child of a node of ``kind``, after a child whose
        token type is ``prev`` (``"tree"`` for a subtree), the child being a
        token of type ``ctype`` (``None`` for a subtree)."""
        if prev is None:
            return " "  # (the node's parent decides)
        if prev in _OPEN or ctype in _CLOSE:
            return ""
        if prev in ("FUNCTOR", "QFUNCTOR") or (prev == "FORALL" and ctype == "LPAR"):
            return ""
        if kind in ("minus", "int_lit") and prev == "MINUS":
            return ""
        if kind == "range_type" or ctype == "DOTDOT":
            return ""
        if kind == "param" and ctype == "COLON":
            return ""
        return " "


def _render(lines: list[_Line]) -> str:
    """Join the lines, lining up the end-of-line comments of consecutive lines."""
    text: list[str] = []
    k = 0
    while k < len(lines):
        if lines[k].kind != "code":
            line = lines[k]
            text.append(f"{line.code}{line.comment}" if line.kind == "comment" else "")
            k += 1
            continue
        j = k
        while j < len(lines) and lines[j].kind == "code":
            j += 1
        block = lines[k:j]
        widths = [len(b.code.rstrip()) for b in block if b.comment is not None]
        column = max(widths) + 2 if widths else 0
        for b in block:
            code = b.code.rstrip()
            text.append(code if b.comment is None else f"{code.ljust(column)}{b.comment}")
        k = j
    while text and text[-1] == "":
        text.pop()
    return "\n".join(text) + "\n" if text else ""


# ---------------------------------------------------------------- trc fmt


def add_subcommand(sub: argparse._SubParsersAction) -> None:
    """``trc fmt``'s arguments, on the ``trc`` parser's subcommands."""
    fmt = sub.add_parser(
        "fmt",
        help="lay programs out canonically (in place, or --check for CI)",
        description="Lay TR programs out canonically, keeping every comment: one rule a "
        "line, the ~> of a procedure's rules in one column, a space after each comma "
        "and around each operator. Files are rewritten in place unless --check, --diff "
        "or --stdout is given.",
    )
    fmt.add_argument(
        "paths",
        nargs="+",
        metavar="PATH",
        help="a .tr file, a directory (its .tr files, recursively), or - (standard "
        "input, formatted to standard output)",
    )
    fmt.add_argument(
        "--check",
        action="store_true",
        help="change nothing; list the files that would change and exit 1 if there are any",
    )
    fmt.add_argument(
        "--diff", action="store_true", help="change nothing; print what would change as a diff"
    )
    fmt.add_argument(
        "--stdout", action="store_true", help="print the formatted programs instead of rewriting"
    )
    fmt.set_defaults(func=cmd_fmt)


def _files(paths: list[str]) -> list[str]:
    out: list[str] = []
    for p in paths:
        path = Path(p)
        if p != "-" and path.is_dir():
            out += sorted(str(f) for f in path.rglob("*.tr") if f.is_file())
        else:
            out.append(p)
    return out


def cmd_fmt(args: argparse.Namespace) -> int:
    """Exit 0 when all is well, 1 when ``--check`` found a file to change, 2
    when a file could not be read or does not parse (reported on stderr)."""
    failed = changed = False
    for name in _files(args.paths):
        try:
            if name == "-":
                source = sys.stdin.read()
            else:
                source = Path(name).read_bytes().decode("utf-8")
        except (OSError, UnicodeDecodeError) as e:
            why = e.strerror if isinstance(e, OSError) else "it is not UTF-8 text"
            print(f"trc fmt: cannot read {name}: {why}", file=sys.stderr)
            failed = True
            continue
        shown = "<stdin>" if name == "-" else name
        try:
            text = format_source(source, shown)
        except TRSyntaxError as e:
            print(str(e), file=sys.stderr)
            failed = True
            continue
        if name == "-" or (args.stdout and not (args.check or args.diff)):
            sys.stdout.write(text)
            continue
        if text == source:
            continue
        changed = True
        if args.diff:
            sys.stdout.writelines(
                difflib.unified_diff(
                    source.splitlines(keepends=True),
                    text.splitlines(keepends=True),
                    f"{name} (now)",
                    f"{name} (formatted)",
                )
            )
        if args.check:
            print(name, file=sys.stderr if args.diff else sys.stdout)
        if not (args.check or args.diff):
            Path(name).write_text(text, encoding="utf-8")
            print(f"trc fmt: reformatted {name}", file=sys.stderr)
    if failed:
        return 2
    return 1 if changed and args.check else 0
