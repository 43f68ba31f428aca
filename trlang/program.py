"""A checked and compiled TR program: what ``trc`` and the runtime load.

``compile_source`` runs the whole front end (parse, check, compile) and raises
``CompileError`` carrying every diagnostic if there was an error; warnings are
kept on the program for the caller to print.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from trlang import ast
from trlang.checker import check, show_type
from trlang.compiler import (
    GuardCompiler,
    Proc,
    Relation,
    compile_procedure,
    compile_relation,
    constant_value,
)
from trlang.errors import CheckError, Diagnostic, Span, TermSyntaxError, TRSyntaxError
from trlang.grammar.parser import parse_program
from trlang.limits import collector_paused
from trlang.symbols import BELIEF, PERCEPT, PROC, REL, Signature, Symbols
from trlang.terms import format_term, functor_of, is_ground, parse_term


@dataclass
class Program:
    """Everything the runtime needs, compiled once and shared by agents."""

    file: str
    source: str
    symbols: Symbols
    procs: dict[tuple[str, int], Proc]
    relations: dict[tuple[str, int], Relation]
    static_facts: list[object]
    tasks: list[tuple[str, object]]  # (name, ground call) from `task` declarations
    warnings: list[Diagnostic] = field(default_factory=list)
    initial_beliefs: list[object] = field(default_factory=list)  # beliefs stated at top level
    tree: ast.Program | None = None  # what it was compiled from (the fast engine compiles it again)
    # whether no float can ever be part of a term it handles (then Python's
    # ``==`` on its terms is identity of terms: see ``terms.identical``)
    float_free: bool = False
    accelerated: object = None  # the fast engine's compiled forms, when made (trlang.fast)

    # ------------------------------------------------------------ the source of a rule

    @cached_property
    def source_lines(self) -> list[str]:
        return self.source.splitlines()

    @cached_property
    def _rule_spans(self) -> dict[int, Span]:
        """Each rule's span, by the line it starts on (what a trace event names)."""
        return {r.span.line: r.span for proc in self.procs.values() for r in proc.rules}

    def rule_text(self, line: int | None) -> str:
        """The rule that starts on ``line`` as written, on one line: from its first
        character to its last over all its lines, comments dropped. A line where no
        rule starts is given alone; no line, or one past the end, gives ``""``."""
        source = self.source_lines
        if not line or line > len(source):
            return ""
        span = self._rule_spans.get(line)
        if span is None:
            return " ".join(source[line - 1].split("#")[0].split())
        last = min(span.end_line or line, len(source))
        parts = []
        for n in range(line, last + 1):
            text = source[n - 1]
            if n == last and span.end_col:
                text = text[: span.end_col - 1]
            if n == line:
                text = text[span.col - 1 :]
            parts.append(text.split("#")[0])
        return " ".join(" ".join(parts).split())

    # ------------------------------------------------------------ run-time checks of input

    def check_percept(self, fact: object) -> str | None:
        """Why a ground fact cannot be a percept of this program, or ``None``."""
        key = functor_of(fact)
        if key is None:
            return f"{format_term(fact)} is not a fact"
        sig = self.symbols.lookup(*key)
        if sig is None or sig.kind != PERCEPT:
            return f"{key[0]}/{key[1]} is not a declared percept"
        return self.type_problem(fact, sig)

    def type_problem(self, fact: object, sig: Signature) -> str | None:
        """Why ``fact`` does not fit its declared signature (not ground, or an
        argument outside its type), or ``None``."""
        if not is_ground(fact):
            return f"{format_term(fact)} must be ground"
        if type(fact) is tuple:
            for i, (arg, texpr) in enumerate(zip(fact[1:], sig.arg_types, strict=True)):
                if not self.symbols.has_type(arg, texpr):
                    return (
                        f"argument {i + 1} of {format_term(fact)}, {format_term(arg)}, "
                        f"is not of the declared type {show_type(texpr)}"
                    )
        return None

    def parse_call(self, text: str) -> object:
        """A ground procedure call, as given to ``--task NAME=CALL``."""
        try:
            call = parse_term(text)
        except TermSyntaxError as e:
            raise TermSyntaxError(f"bad call {text!r}: {e}") from None
        problem = self.check_call(call)
        if problem:
            raise TermSyntaxError(problem)
        return call

    def check_call(self, call: object) -> str | None:
        key = functor_of(call)
        if key is None or key not in self.procs:
            return f"{format_term(call)} is not a call of a procedure of the program"
        if not is_ground(call):
            return f"the task call {format_term(call)} must be ground"
        return None


def compile_source(source: str, file: str = "<string>") -> Program:
    """Parse, check and compile; raise ``CompileError`` on any error."""
    with collector_paused():
        return _compile_source(source, file)


def _compile_source(source: str, file: str) -> Program:
    tree = parse_program(source, file)
    symbols, diagnostics = check(tree)
    errors = [d for d in diagnostics if d.severity == "error"]
    warnings = [d for d in diagnostics if d.severity != "error"]
    if errors:
        raise CheckError(diagnostics=sorted(diagnostics, key=_position), source=source)
    relations: dict[tuple[str, int], Relation] = {}
    gc = GuardCompiler(symbols, relations)
    static: list[object] = []
    initial_beliefs: list[object] = []
    tasks: list[tuple[str, object]] = []
    procs: dict[tuple[str, int], Proc] = {}
    for item in tree.items:
        if isinstance(item, ast.Fact):
            sig = symbols.lookup(*_key(item.term))
            if sig is not None and sig.kind == BELIEF:
                initial_beliefs.append(_ground(item.term))
            elif sig is None or sig.kind != REL:
                static.append(_ground(item.term))
    for key, items in relation_items(tree, symbols).items():
        relations[key] = compile_relation(key, items, gc)
    for item in tree.items:
        if isinstance(item, ast.Proc):
            cp = compile_procedure(item, gc)
            procs[(cp.name, cp.arity)] = cp
        elif isinstance(item, ast.TaskDecl):
            tasks.append((item.name, _ground(item.call)))
    assert all(s.kind != PROC or (s.name, s.arity) in procs for s in symbols.sigs.values())
    return Program(
        file,
        source,
        symbols,
        procs,
        relations,
        static,
        tasks,
        warnings,
        initial_beliefs,
        tree=tree,
        float_free=_float_free(tree, symbols),
    )


def relation_items(tree: ast.Program, symbols: Symbols) -> dict[tuple[str, int], list]:
    """Each declared relation's clauses and facts, in source order."""
    grouped: dict[tuple[str, int], list] = {
        key: [] for key, sig in symbols.sigs.items() if sig.kind == REL
    }
    for item in tree.items:
        if isinstance(item, (ast.Fact, ast.Clause)):
            key = _key(item.term if isinstance(item, ast.Fact) else item.head)
            if key in grouped:
                grouped[key].append(item)
    return grouped


def load_program(path: str | Path) -> Program:
    """Read, parse, check and compile a program file (``OSError`` if it
    cannot be read; ``CompileError`` with our diagnostics otherwise, a file
    that is not UTF-8 text included)."""
    path = Path(path)
    data = path.read_bytes()
    try:
        source = data.decode("utf-8")
    except UnicodeDecodeError as e:
        before = data[: e.start]
        line = before.count(b"\n") + 1
        col = len(before) - (before.rfind(b"\n") + 1) + 1
        message = f"the file is not UTF-8 text: byte 0x{data[e.start]:02x} cannot be read"
        span = Span(str(path), line, col, line, col + 1)
        raise TRSyntaxError(diagnostics=[Diagnostic("error", message, span)]) from None
    return compile_source(source, str(path))


def _float_free(tree: ast.Program, symbols: Symbols) -> bool:
    """Whether no float can enter the program's terms: none is written in it,
    no arithmetic can make one (``/``, ``sqrt``), it does not read the clock
    (``now/1``, in seconds), and no percept, belief or procedure parameter
    may hold one (floats come in no other way)."""
    for sig in symbols.sigs.values():  # (a procedure's parameters: a task's call from outside)
        if sig.kind in (PERCEPT, BELIEF, PROC) and not all(
            symbols.float_free(t) for t in sig.arg_types
        ):
            return False
    return not _may_make_float(tree)


def _may_make_float(node: object) -> bool:
    if isinstance(node, ast.Num):
        return type(node.value) is float
    if isinstance(node, ast.Compound) and node.functor in ("/", "sqrt"):
        return True
    if isinstance(node, ast.CallGuard) and isinstance(node.term, ast.Compound):
        if node.term.functor == "now" and len(node.term.args) == 1:
            return True
    if isinstance(node, list):
        return any(_may_make_float(x) for x in node)
    if isinstance(node, ast.Node):
        return any(_may_make_float(getattr(node, f)) for f in node.__dataclass_fields__)
    return False


def _position(d: Diagnostic) -> tuple[int, int]:
    return (d.span.line, d.span.col)


def _key(term: ast.Atom | ast.Compound) -> tuple[str, int]:
    if isinstance(term, ast.Atom):
        return (term.name, 0)
    return (term.functor, len(term.args))


def _ground(term: ast.TermNode) -> object:
    ok, value = constant_value(term)
    if not ok:
        raise AssertionError("the checker lets only ground facts and task calls through")
    return value
