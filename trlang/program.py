"""A checked and compiled TR program: what ``trc`` and the runtime load.

``compile_source`` runs the whole front end (parse, check, compile) and raises
``CompileError`` carrying every diagnostic if there was an error; warnings are
kept on the program for the caller to print.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from trlang import ast
from trlang.checker import check, show_type
from trlang.compiler import (
    CompiledProc,
    CompiledRelation,
    GuardCompiler,
    compile_procedure,
    compile_relation,
    settle_direct,
)
from trlang.errors import CheckError, Diagnostic, TermSyntaxError
from trlang.fusion import constant_value
from trlang.grammar.parser import parse_program
from trlang.symbols import BELIEF, PERCEPT, PROC, REL, Signature, Symbols
from trlang.terms import format_term, functor_of, is_ground, parse_term


@dataclass
class Program:
    """Everything the runtime needs, compiled once and shared by agents."""

    file: str
    source: str
    symbols: Symbols
    procs: dict[tuple[str, int], CompiledProc]
    relations: dict[tuple[str, int], CompiledRelation]
    static_facts: list[object]
    tasks: list[tuple[str, object]]  # (name, ground call) from `task` declarations
    warnings: list[Diagnostic] = field(default_factory=list)
    initial_beliefs: list[object] = field(default_factory=list)  # beliefs stated at top level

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
    tree = parse_program(source, file)
    symbols, diagnostics = check(tree)
    errors = [d for d in diagnostics if d.severity == "error"]
    warnings = [d for d in diagnostics if d.severity != "error"]
    if errors:
        raise CheckError(diagnostics=sorted(diagnostics, key=_position), source=source)
    relations: dict[tuple[str, int], CompiledRelation] = {}
    gc = GuardCompiler(symbols, relations)
    grouped: dict[tuple[str, int], list] = {}
    static: list[object] = []
    initial_beliefs: list[object] = []
    tasks: list[tuple[str, object]] = []
    procs: dict[tuple[str, int], CompiledProc] = {}
    for item in tree.items:
        if isinstance(item, ast.Fact):
            key = _key(item.term)
            sig = symbols.lookup(*key)
            if sig is not None and sig.kind == REL:
                grouped.setdefault(key, []).append(item)
            elif sig is not None and sig.kind == BELIEF:
                initial_beliefs.append(_ground(item.term))
            else:
                static.append(_ground(item.term))
        elif isinstance(item, ast.Clause):
            grouped.setdefault(_key(item.head), []).append(item)
    for key, sig in symbols.sigs.items():
        if sig.kind == REL:
            grouped.setdefault(key, [])
    for key, items in grouped.items():
        relations[key] = compile_relation(key, items, gc)
    settle_direct(relations)
    for item in tree.items:
        if isinstance(item, ast.Proc):
            cp = compile_procedure(item, gc, symbols)
            procs[(cp.name, cp.arity)] = cp
        elif isinstance(item, ast.TaskDecl):
            tasks.append((item.name, _ground(item.call)))
    assert all(s.kind != PROC or (s.name, s.arity) in procs for s in symbols.sigs.values())
    return Program(
        file, source, symbols, procs, relations, static, tasks, warnings, initial_beliefs
    )


def load_program(path: str | Path) -> Program:
    path = Path(path)
    source = path.read_text(encoding="utf-8")
    return compile_source(source, str(path))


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
