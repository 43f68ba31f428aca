"""``trc lsp``: a language server for TR programs, over standard input and output.

What an editor gets (LSP 3.17):

- diagnostics: the parser's syntax errors, or the checker's errors and
  warnings, published whenever a document is opened or changed (full or
  incremental sync), with the ranges of their spans;
- hover: a name's declaration and type (a procedure with its parameters and
  whether it is atomic; a percept, belief, action or relation with its
  argument types; a type with its definition; a task with its call; an enum
  constant with its type; a procedure's parameter with its type; a built-in);
- go to definition of procedures, relations (the declaration, then each
  clause and fact), percepts, beliefs, actions, types, tasks, constants and
  parameters;
- completion of the declared names, the keywords and the built-ins;
- document symbols: the declarations, procedures and tasks, in source order.

The analysis (``analyse``, ``Analysis.hover`` and the rest) is plain Python on
the toolchain's own AST and symbol table, with 1-based spans and columns
counted in characters; only ``make_server`` and ``main`` talk LSP, through
pygls (the ``lsp`` extra: ``pip install 'trlang[lsp]'``), which is imported
there and nowhere else, so that the language installs and runs without it.
While a document does not parse, hover, definition, completion and symbols
answer from its last version that did (its diagnostics are always those of
the text as it is).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING
from urllib.parse import unquote, urlparse

from trlang import ast
from trlang.checker import check, show_term, show_type
from trlang.errors import CompileError, Diagnostic, Span
from trlang.grammar.parser import KEYWORDS, parse_program
from trlang.symbols import (
    ACTION,
    BELIEF,
    BUILTIN_RELATIONS,
    BUILTIN_TYPES,
    FACT,
    PERCEPT,
    PROC,
    REL,
    Signature,
    Symbols,
)

if TYPE_CHECKING:
    from pygls.lsp.server import LanguageServer

__all__ = ["Analysis", "analyse", "main", "make_server"]

INSTALL_HINT = (
    "trc lsp: the language server needs pygls 2 or later, which is not installed: "
    "pip install 'trlang[lsp]'"
)

#: the built-ins, each as it is written and what it is
BUILTINS: dict[tuple[str, int], tuple[str, str]] = {
    ("member", 2): ("member(X, List)", "built-in relation: X is an item of List"),
    ("append", 3): ("append(Xs, Ys, Zs)", "built-in relation: Zs is Xs then Ys"),
    ("length", 2): ("length(List, N)", "built-in relation: List has N items"),
    ("task", 2): ("task(Name, Call)", "built-in relation: a running task and its call"),
    ("now", 1): ("now(T)", "built-in relation: T is the time, in seconds"),
    ("remember", 1): ("remember(Belief)", "update: add a belief"),
    ("forget", 1): ("forget(Belief)", "update: remove the beliefs that match"),
    ("start_task", 2): ("start_task(Name, Call)", "update: start a task"),
    ("kill_task", 1): ("kill_task(Name)", "update: stop a task"),
    ("log", 1): ("log(Term)", "update: report a term to the user"),
    ("abs", 1): ("abs(X)", "arithmetic function: the absolute value"),
    ("min", 2): ("min(X, Y)", "arithmetic function: the smaller"),
    ("max", 2): ("max(X, Y)", "arithmetic function: the larger"),
    ("sqrt", 1): ("sqrt(X)", "arithmetic function: the square root"),
}
assert BUILTIN_RELATIONS <= BUILTINS.keys()

#: how each kind of declared name is called in a hover
_KIND_NOTES = {
    PERCEPT: "percept",
    BELIEF: "belief",
    ACTION: "primitive action",
    REL: "relation",
    FACT: "static fact",
    PROC: "procedure",
}

_NAME = re.compile(r"[a-z][A-Za-z0-9_]*")
_QUOTED = re.compile(r"'(?:[^'\\\n]|\\.)*'")


# ---------------------------------------------------------------- what the analysis answers


@dataclass(frozen=True)
class Target:
    """What a name at a place in the text stands for: ``kind`` is ``sig``
    (a declared or implied predicate, action or procedure: ``key`` is its
    name and arity), ``type``, ``builtin_type``, ``task``, ``const`` (a
    member of an enumerated type), ``builtin`` or ``param`` (``key`` is the
    procedure's, ``name`` the parameter's)."""

    kind: str
    name: str
    key: tuple[str, int] = ("", 0)


@dataclass(frozen=True)
class Occurrence:
    span: Span  # of the name alone
    target: Target


@dataclass(frozen=True)
class CompletionEntry:
    label: str
    kind: str  # a ``CompletionItemKind`` member's name
    detail: str  # the declaration
    documentation: str = ""  # what it is


@dataclass
class SymbolEntry:
    name: str
    kind: str  # a ``SymbolKind`` member's name
    detail: str
    span: Span  # all of it
    selection: Span  # its name


@dataclass
class Analysis:
    """One version of a document: its diagnostics and, when it parsed, its
    tree, symbols and every name in it with what the name stands for."""

    source: str
    file: str
    diagnostics: list[Diagnostic]
    tree: ast.Program | None = None
    symbols: Symbols = field(default_factory=Symbols)
    occurrences: list[Occurrence] = field(default_factory=list)
    procs: dict[tuple[str, int], ast.Proc] = field(default_factory=dict)
    types: dict[str, ast.TypeDecl] = field(default_factory=dict)
    tasks: dict[str, ast.TaskDecl] = field(default_factory=dict)
    constants: dict[str, list[tuple[str, Span]]] = field(default_factory=dict)  # -> (type, span)
    clauses: dict[tuple[str, int], list[Span]] = field(default_factory=dict)  # heads' names

    # ------------------------------------------------------------ queries

    def at(self, line: int, col: int) -> Occurrence | None:
        """The name at a 1-based line and column (or just after it)."""
        after = None
        for occ in self.occurrences:
            s = occ.span
            if s.line == line:
                if s.col <= col < s.end_col:
                    return occ
                if col == s.end_col:
                    after = occ
        return after

    def hover(self, line: int, col: int) -> tuple[str, Span] | None:
        """Markdown for the name at a place, and the name's span."""
        occ = self.at(line, col)
        if occ is None:
            return None
        shown = self.describe(occ.target)
        if shown is None:
            return None
        code, note = shown
        return f"```tr\n{code}\n```\n{note}", occ.span

    def describe(self, target: Target) -> tuple[str, str] | None:
        """A target's declaration as code, and a line saying what it is."""
        kind, name = target.kind, target.name
        if kind == "sig":
            sig = self.symbols.lookup(*target.key)
            return None if sig is None else self.describe_sig(sig)
        if kind == "type":
            decl = self.types.get(name)
            if decl is None:
                return None
            size = self.symbols.size(decl.definition)
            note = f"type {name}"
            if size is not None:
                note += f", {size} member{'s' if size != 1 else ''}"
            return f"type {name} = {show_type(decl.definition)}", note
        if kind == "builtin_type":
            return name, "built-in type"
        if kind == "task":
            task = self.tasks.get(name)
            if task is None:
                return None
            call = _key(task.call)
            return f"task {name} = {show_term(task.call)}", f"task {name}: runs {_show_key(call)}"
        if kind == "const":
            owners = sorted({t for t, _ in self.constants.get(name, [])})
            word = "type" if len(owners) == 1 else "types"
            return _atom(name), f"constant, a member of {word} {', '.join(owners)}"
        if kind == "builtin":
            return BUILTINS[target.key]
        if kind == "param":
            proc = self.procs.get(target.key)
            param = next((p for p in proc.params if p.name == name), None) if proc else None
            if param is None:
                return None
            return (
                f"{name}: {show_type(param.type)}",
                f"parameter of procedure {_show_key(target.key)}",
            )
        return None

    def describe_sig(self, sig: Signature) -> tuple[str, str]:
        note = f"{_KIND_NOTES[sig.kind]} {sig.display()}"
        if sig.kind == PROC:
            proc = self.procs.get((sig.name, sig.arity))
            params = proc.params if proc else []
            shown = ", ".join(f"{p.name}: {show_type(p.type)}" for p in params)
            code = f"proc {_atom(sig.name)}" + (f"({shown})" if params else "")
            if sig.atomic:
                code, note = "atomic " + code, note + ", atomic"
            return code, note
        if sig.kind == FACT:
            n = len(self.clauses.get((sig.name, sig.arity), []))
            return sig.display(), f"{note}, {n} fact{'s' if n != 1 else ''}"
        if sig.kind == REL:
            n = len(self.clauses.get((sig.name, sig.arity), []))
            note += f", {n} clause{'s' if n != 1 else ''}"
        types = ", ".join(show_type(t) for t in sig.arg_types)
        return f"{sig.kind} {_atom(sig.name)}" + (f"({types})" if types else ""), note

    def definition(self, line: int, col: int) -> list[Span]:
        """Where the name at a place is declared (a relation: its
        declaration, then the heads of its clauses and facts)."""
        occ = self.at(line, col)
        if occ is None:
            return []
        target = occ.target
        if target.kind == "sig":
            sig = self.symbols.lookup(*target.key)
            if sig is None:
                return []
            if sig.kind == FACT:
                return list(self.clauses.get(target.key, []))
            if sig.kind == REL:
                return [sig.span, *self.clauses.get(target.key, [])]
            return [sig.span]
        if target.kind == "type" and target.name in self.types:
            return [self.types[target.name].name_span]
        if target.kind == "task" and target.name in self.tasks:
            return [self.tasks[target.name].name_span]
        if target.kind == "const":
            return [span for _, span in self.constants.get(target.name, [])]
        if target.kind == "param":
            proc = self.procs.get(target.key)
            for p in proc.params if proc else []:
                if p.name == target.name:
                    return [_prefix(p.span, len(p.name))]
        return []

    def completions(self) -> list[CompletionEntry]:
        """The declared names, then the keywords and the built-ins."""
        out: list[CompletionEntry] = []
        for sig in self.symbols.sigs.values():
            code, note = self.describe_sig(sig)
            out.append(CompletionEntry(sig.name, _COMPLETION_KINDS[sig.kind], code, note))
        named = [
            *(("Class", Target("type", n)) for n in self.types),
            *(("Event", Target("task", n)) for n in self.tasks),
            *(("EnumMember", Target("const", n)) for n in self.constants),
        ]
        for kind, target in named:
            code, note = self.describe(target) or (target.name, "")
            out.append(CompletionEntry(target.name, kind, code, note))
        out.extend(CompletionEntry(k, "Keyword", "keyword") for k in sorted(KEYWORDS))
        out.extend(
            CompletionEntry(t, "TypeParameter", t, "built-in type") for t in sorted(BUILTIN_TYPES)
        )
        for (name, _), (code, note) in BUILTINS.items():
            out.append(CompletionEntry(name, "Function", code, note))
        seen: set[tuple[str, str]] = set()
        unique = []
        for entry in out:
            if (entry.label, entry.detail) not in seen:
                seen.add((entry.label, entry.detail))
                unique.append(entry)
        return unique

    def document_symbols(self) -> list[SymbolEntry]:
        """Every declaration, procedure and task, in source order."""
        if self.tree is None:
            return []
        out: list[SymbolEntry] = []
        implied: set[tuple[str, int]] = set()
        for item in self.tree.items:
            if isinstance(item, ast.TypeDecl):
                kind = "Enum" if isinstance(item.definition, ast.EnumType) else "Class"
                detail = f"type {item.name} = {show_type(item.definition)}"
                out.append(SymbolEntry(item.name, kind, detail, item.span, item.name_span))
            elif isinstance(item, ast.PredDecl):
                for psig in item.sigs:
                    sig = self.symbols.lookup(psig.name, len(psig.arg_types))
                    if sig is None or sig.kind != item.kind:
                        continue  # (declared twice: the checker said so)
                    code, _ = self.describe_sig(sig)
                    kind = _SYMBOL_KINDS[sig.kind]
                    out.append(SymbolEntry(sig.display(), kind, code, psig.span, sig.span))
            elif isinstance(item, ast.ResourceDecl):
                shown = " | ".join(show_type(t) for t in item.types)
                selection = _prefix(item.span, len("resource"))
                out.append(
                    SymbolEntry("resource", "Object", f"resource {shown}", item.span, selection)
                )
            elif isinstance(item, ast.TaskDecl):
                detail = f"task {item.name} = {show_term(item.call)}"
                out.append(SymbolEntry(item.name, "Event", detail, item.span, item.name_span))
            elif isinstance(item, ast.Proc):
                sig = self.symbols.lookup(item.name, len(item.params))
                if sig is None or sig.span != item.name_span:
                    continue
                code, _ = self.describe_sig(sig)
                out.append(SymbolEntry(sig.display(), "Function", code, item.span, item.name_span))
            elif isinstance(item, ast.Fact):
                key = _key(item.term)
                sig = self.symbols.lookup(*key)
                if sig is not None and sig.kind == FACT and key not in implied:
                    implied.add(key)
                    out.append(
                        SymbolEntry(sig.display(), "Constant", "static fact", item.span, sig.span)
                    )
        return out


_COMPLETION_KINDS = {
    PERCEPT: "Property",
    BELIEF: "Variable",
    ACTION: "Method",
    REL: "Interface",
    FACT: "Constant",
    PROC: "Function",
}
_SYMBOL_KINDS = {
    PERCEPT: "Property",
    BELIEF: "Variable",
    ACTION: "Method",
    REL: "Interface",
    FACT: "Constant",
    PROC: "Function",
}


def _atom(name: str) -> str:
    return name if _NAME.fullmatch(name) else "'" + name.replace("'", "\\'") + "'"


def _show_key(key: tuple[str, int]) -> str:
    return f"{_atom(key[0])}/{key[1]}"


def _key(term: ast.Atom | ast.Compound) -> tuple[str, int]:
    if isinstance(term, ast.Atom):
        return term.name, 0
    return term.functor, len(term.args)


def _prefix(span: Span, width: int) -> Span:
    return Span(span.file, span.line, span.col, span.line, span.col + width)


# ---------------------------------------------------------------- building the analysis


def analyse(source: str, file: str = "<string>") -> Analysis:
    """Parse and check a document's text and index the names in it."""
    try:
        tree = parse_program(source, file)
    except CompileError as e:
        return Analysis(source, file, list(e.diagnostics))
    symbols, diagnostics = check(tree)
    analysis = Analysis(source, file, diagnostics, tree, symbols)
    _Indexer(analysis).run()
    return analysis


class _Indexer:
    """Walks the tree once, recording each name and what it stands for."""

    def __init__(self, analysis: Analysis) -> None:
        self.an = analysis
        self.lines = analysis.source.split("\n")
        self.params: dict[str, ast.Param] = {}
        self.proc_key: tuple[str, int] = ("", 0)

    def run(self) -> None:
        an, tree = self.an, self.an.tree
        assert tree is not None
        for item in tree.items:  # the declarations first: uses may precede them
            if isinstance(item, ast.TypeDecl) and item.name not in an.types:
                an.types[item.name] = item
                if isinstance(item.definition, ast.EnumType):
                    for member in item.definition.members:
                        span = self.name_span(member.span, member.name)
                        if span is not None:
                            an.constants.setdefault(member.name, []).append((item.name, span))
            elif isinstance(item, ast.TaskDecl) and item.name not in an.tasks:
                an.tasks[item.name] = item
            elif isinstance(item, ast.Proc):
                an.procs.setdefault((item.name, len(item.params)), item)
            elif isinstance(item, ast.Fact | ast.Clause):
                head = item.term if isinstance(item, ast.Fact) else item.head
                span = self.name_span(head.span, _key(head)[0])
                if span is not None:
                    an.clauses.setdefault(_key(head), []).append(span)
        for item in tree.items:
            self.item(item)
        an.occurrences.sort(key=lambda o: (o.span.line, o.span.col))

    def add(self, span: Span | None, target: Target | None) -> None:
        if span is not None and target is not None:
            self.an.occurrences.append(Occurrence(span, target))

    def name_span(self, span: Span, name: str) -> Span | None:
        """The span of ``name`` as written at the start of ``span`` (``None``
        where it is not, as for ``X + 1``, whose span starts at ``X``)."""
        if not 1 <= span.line <= len(self.lines):
            return None
        text, start = self.lines[span.line - 1], span.col - 1
        m = _NAME.match(text, start)
        if m is not None and m.group() == name:
            return _prefix(span, len(name))
        m = _QUOTED.match(text, start)
        if m is not None:
            return _prefix(span, m.end() - start)
        return None

    def resolve(self, name: str, arity: int) -> Target | None:
        an = self.an
        if (name, arity) in an.symbols.sigs:
            return Target("sig", name, (name, arity))
        if (name, arity) in BUILTINS:
            return Target("builtin", name, (name, arity))
        if arity == 1 and name in an.types:
            return Target("type", name)
        if arity == 1 and name in BUILTIN_TYPES:
            return Target("builtin_type", name)
        if arity == 0 and name in an.constants:
            return Target("const", name)
        if arity == 0 and name in an.tasks:
            return Target("task", name)
        return None

    # ------------------------------------------------------------ the walk

    def item(self, item: ast.Item) -> None:
        if isinstance(item, ast.TypeDecl):
            self.add(item.name_span, Target("type", item.name))
            self.type_expr(item.definition)
        elif isinstance(item, ast.PredDecl):
            for sig in item.sigs:
                key = (sig.name, len(sig.arg_types))
                self.add(self.name_span(sig.span, sig.name), Target("sig", sig.name, key))
                for texpr in sig.arg_types:
                    self.type_expr(texpr)
        elif isinstance(item, ast.ResourceDecl):
            for texpr in item.types:
                self.type_expr(texpr)
        elif isinstance(item, ast.TaskDecl):
            self.add(item.name_span, Target("task", item.name))
            self.term(item.call)
        elif isinstance(item, ast.Fact):
            self.term(item.term)
        elif isinstance(item, ast.Clause):
            self.term(item.head)
            self.guard(item.body)
        else:
            self.proc(item)

    def proc(self, proc: ast.Proc) -> None:
        key = (proc.name, len(proc.params))
        self.add(proc.name_span, Target("sig", proc.name, key))
        self.proc_key = key
        self.params = {p.name: p for p in proc.params}
        for p in proc.params:
            self.add(_prefix(p.span, len(p.name)), Target("param", p.name, key))
            self.type_expr(p.type)
        for rule in proc.rules:
            self.guard(rule.guard)
            self.guard(rule.while_cond)
            self.term(rule.min_time)
            action = rule.action
            if isinstance(action, ast.ActionList):
                for call in action.calls:
                    self.term(call)
            elif isinstance(action, ast.TimedSequence):
                for step in action.steps:
                    for call in step.actions:
                        self.term(call)
                    self.term(step.duration)
            for update in rule.updates:
                target = Target("builtin", update.kind, (update.kind, len(update.args)))
                if target.key in BUILTINS:
                    self.add(self.name_span(update.span, update.kind), target)
                for arg in update.args:
                    self.term(arg)
        self.params = {}

    def guard(self, guard: ast.GuardNode | None) -> None:
        if isinstance(guard, ast.CallGuard):
            self.term(guard.term)
        elif isinstance(guard, ast.AndGuard):
            for part in guard.parts:
                self.guard(part)
        elif isinstance(guard, ast.NotGuard):
            self.guard(guard.guard)
        elif isinstance(guard, ast.ForallGuard):
            self.guard(guard.cond)
            self.guard(guard.then)
        elif isinstance(guard, ast.CompareGuard):
            self.term(guard.left)
            self.term(guard.right)

    def term(self, node: ast.TermNode | None) -> None:
        if isinstance(node, ast.Var):
            if node.name in self.params:
                self.add(node.span, Target("param", node.name, self.proc_key))
        elif isinstance(node, ast.Atom):
            self.add(self.name_span(node.span, node.name), self.resolve(node.name, 0))
        elif isinstance(node, ast.Compound):
            arity = len(node.args)
            self.add(self.name_span(node.span, node.functor), self.resolve(node.functor, arity))
            for arg in node.args:
                self.term(arg)
        elif isinstance(node, ast.ListTerm):
            for item in node.items:
                self.term(item)
            self.term(node.tail)

    def type_expr(self, texpr: ast.TypeExpr) -> None:
        if isinstance(texpr, ast.TypeRef):
            if texpr.name in self.an.types:
                target = Target("type", texpr.name)
            elif texpr.name in BUILTIN_TYPES:
                target = Target("builtin_type", texpr.name)
            else:
                target = None
            self.add(self.name_span(texpr.span, texpr.name), target)
            for arg in texpr.args:
                self.type_expr(arg)
        elif isinstance(texpr, ast.EnumType):
            for atom in texpr.members:
                self.add(self.name_span(atom.span, atom.name), Target("const", atom.name))
        elif isinstance(texpr, ast.UnionType):
            for member in texpr.members:
                self.type_expr(member)


# ---------------------------------------------------------------- positions


def _units(text: str, encoding: str) -> int:
    """How many code units of the negotiated position encoding ``text`` is."""
    if encoding == "utf-8":
        return len(text.encode("utf-8"))
    if encoding == "utf-32":
        return len(text)
    return len(text.encode("utf-16-le")) // 2


def to_lsp(lines: Sequence[str], line: int, col: int, encoding: str) -> tuple[int, int]:
    """A 1-based line and column (in characters) as an LSP position: a 0-based
    line and a 0-based offset in code units."""
    if line < 1:
        return 0, 0
    if line > len(lines):
        return max(len(lines) - 1, 0), _units(lines[-1], encoding) if lines else 0
    return line - 1, _units(lines[line - 1][: max(col - 1, 0)], encoding)


def from_lsp(lines: Sequence[str], line: int, character: int, encoding: str) -> tuple[int, int]:
    """An LSP position as a 1-based line and column (in characters)."""
    if not 0 <= line < len(lines):
        return line + 1, 1
    text, units, col = lines[line], 0, 0
    while col < len(text) and units < character:
        units += _units(text[col], encoding)
        col += 1
    return line + 1, col + 1


def span_range(lines: Sequence[str], span: Span, encoding: str) -> tuple[tuple[int, int], ...]:
    """A span as the start and end of an LSP range (the end is exclusive)."""
    start = to_lsp(lines, span.line, span.col, encoding)
    end = to_lsp(lines, span.end_line, span.end_col, encoding)
    return start, max(start, end)


def uri_to_file(uri: str) -> str:
    parsed = urlparse(uri)
    return unquote(parsed.path) if parsed.scheme == "file" else uri


# ---------------------------------------------------------------- the server


def make_server() -> LanguageServer:
    """The pygls server, its features registered (needs pygls)."""
    from lsprotocol import types as lsp
    from pygls.lsp.server import LanguageServer

    from trlang import __version__

    server = LanguageServer(
        "trlang", __version__, text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental
    )
    latest: dict[str, Analysis] = {}  # uri -> its text as it is
    good: dict[str, Analysis] = {}  # uri -> its last text that parsed

    def encoding() -> str:
        kind = getattr(server.workspace, "position_encoding", None) or "utf-16"
        return str(getattr(kind, "value", kind))

    def to_range(an: Analysis, span: Span) -> lsp.Range:
        (sl, sc), (el, ec) = span_range(an.source.split("\n"), span, encoding())
        return lsp.Range(lsp.Position(sl, sc), lsp.Position(el, ec))

    def refresh(uri: str, version: int | None) -> None:
        source = server.workspace.get_text_document(uri).source
        try:
            an = analyse(source, uri_to_file(uri))
        except Exception as exc:  # pragma: no cover - defensive: never take the server down
            oops = Diagnostic("error", f"internal error: {exc!r}", Span(uri, 1, 1, 1, 1))
            an = Analysis(source, uri_to_file(uri), [oops])
        latest[uri] = an
        if an.tree is not None:
            good[uri] = an
        diagnostics = [
            lsp.Diagnostic(
                range=to_range(an, d.span),
                message=d.message,
                severity=(
                    lsp.DiagnosticSeverity.Error
                    if d.severity == "error"
                    else lsp.DiagnosticSeverity.Warning
                ),
                source="trc",
            )
            for d in an.diagnostics
        ]
        server.text_document_publish_diagnostics(
            lsp.PublishDiagnosticsParams(uri=uri, diagnostics=diagnostics, version=version)
        )

    def place(uri: str, position: lsp.Position) -> tuple[Analysis, int, int] | None:
        an = good.get(uri)
        if an is None:
            return None
        lines = latest[uri].source.split("\n") if uri in latest else an.source.split("\n")
        line, col = from_lsp(lines, position.line, position.character, encoding())
        return an, line, col

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    def did_open(params: lsp.DidOpenTextDocumentParams) -> None:
        refresh(params.text_document.uri, params.text_document.version)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    def did_change(params: lsp.DidChangeTextDocumentParams) -> None:
        refresh(params.text_document.uri, params.text_document.version)

    @server.feature(lsp.TEXT_DOCUMENT_DID_SAVE)
    def did_save(params: lsp.DidSaveTextDocumentParams) -> None:
        refresh(params.text_document.uri, None)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    def did_close(params: lsp.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        latest.pop(uri, None)
        good.pop(uri, None)
        server.text_document_publish_diagnostics(
            lsp.PublishDiagnosticsParams(uri=uri, diagnostics=[])
        )

    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    def hover(params: lsp.HoverParams) -> lsp.Hover | None:
        found = place(params.text_document.uri, params.position)
        shown = found[0].hover(found[1], found[2]) if found else None
        if found is None or shown is None:
            return None
        text, span = shown
        return lsp.Hover(
            contents=lsp.MarkupContent(kind=lsp.MarkupKind.Markdown, value=text),
            range=to_range(found[0], span),
        )

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    def definition(params: lsp.DefinitionParams) -> list[lsp.Location] | None:
        uri = params.text_document.uri
        found = place(uri, params.position)
        spans = found[0].definition(found[1], found[2]) if found else []
        if found is None or not spans:
            return None
        return [lsp.Location(uri=uri, range=to_range(found[0], s)) for s in spans]

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION)
    def completion(params: lsp.CompletionParams) -> lsp.CompletionList:
        an = good.get(params.text_document.uri) or Analysis("", "", [])
        items = [
            lsp.CompletionItem(
                label=e.label,
                kind=lsp.CompletionItemKind[e.kind],
                detail=e.detail,
                documentation=e.documentation or None,
            )
            for e in an.completions()
        ]
        return lsp.CompletionList(is_incomplete=False, items=items)

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    def document_symbol(params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
        an = good.get(params.text_document.uri)
        if an is None:
            return []

        def convert(entry: SymbolEntry) -> lsp.DocumentSymbol:
            return lsp.DocumentSymbol(
                name=entry.name,
                kind=lsp.SymbolKind[entry.kind],
                detail=entry.detail,
                range=to_range(an, entry.span),
                selection_range=to_range(an, entry.selection),
            )

        return [convert(e) for e in an.document_symbols()]

    return server


def main() -> int:
    """Serve LSP on standard input and output until the client says exit."""
    try:
        server = make_server()
    except ImportError as e:
        if (e.name or "").split(".")[0] not in ("pygls", "lsprotocol"):
            raise
        print(INSTALL_HINT, file=sys.stderr, flush=True)
        return 2
    server.start_io()
    return 0


if __name__ == "__main__":
    sys.exit(main())
