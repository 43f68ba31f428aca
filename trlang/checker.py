"""Static checks of a parsed program, and the symbol table they build.

The checker catches, before anything runs, what a TR program would otherwise
only show as a robot doing the wrong thing: an undeclared or misspelt name, a
wrong arity, a constant outside its declared type, an action variable the guard
never binds, a belief update of something that is not a belief. It collects
every error (and the warnings) instead of stopping at the first, so that one
``trc check`` run shows them all.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Iterator

from trlang import ast
from trlang.errors import Diagnostic, Span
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

_KIND_WORDS = {
    PERCEPT: "a percept",
    BELIEF: "a belief",
    ACTION: "an action",
    REL: "a relation",
    FACT: "a static fact",
    PROC: "a procedure",
}
_GUARD_KINDS = frozenset({PERCEPT, BELIEF, REL, FACT})
_ARITHMETIC = frozenset({"+", "-", "*", "/", "//", "mod", "abs", "min", "max", "sqrt"})
_TERM = ast.TypeRef("term")
#: the arithmetic functions and the numbers of arguments each takes
_ARITY = {
    **{op: {2} for op in ("+", "*", "/", "//", "mod", "min", "max")},
    "-": {1, 2},
    "abs": {1},
    "sqrt": {1},
}
#: the keywords that begin a top-level declaration
_DECLARATIONS = frozenset("type percept belief action rel resource task proc atomic".split())
#: what ``X is E`` binds ``X`` to, as far as the checker knows
NUMBER = "a number"


def _is_arithmetic(node: ast.TermNode) -> bool:
    return isinstance(node, ast.Compound) and node.functor in _ARITHMETIC


def _node_vars(node: object) -> Iterator[ast.Var]:
    """Every variable in any part of a rule (a term, guard, action or
    update), left to right."""
    if isinstance(node, ast.Var):
        yield node
    elif isinstance(node, ast.Node):
        for value in vars(node).values():
            if isinstance(value, list):
                for item in value:
                    yield from _node_vars(item)
            elif isinstance(value, ast.Node):
                yield from _node_vars(value)


def check(program: ast.Program) -> tuple[Symbols, list[Diagnostic]]:
    """Build the symbol table and return it with every error and warning, in
    source order."""
    checker = _Checker(program)
    try:
        checker.run()
    except RecursionError:
        span = Span(program.file, 1, 1, 1, 1)
        checker.error("the program nests too deeply to be checked", span)
    diags = sorted(checker.diags, key=lambda d: (d.span.line, d.span.col))
    return checker.symbols, diags


def check_guard(symbols: Symbols, guard: ast.GuardNode) -> list[Diagnostic]:
    """The diagnostics of ``guard`` as a rule's guard in a program of these
    symbols (the REPL's queries: an undeclared or misspelt name, a wrong
    arity, a constant of the wrong type, arithmetic nothing binds)."""
    checker = _Checker(ast.Program([], file="<query>"))
    checker.symbols = symbols
    checker.guard(guard, set())
    return checker.diags


def _name_span(span: Span, name: str) -> Span:
    """The span of the name at the start of ``span`` (a call or signature)."""
    width = len(name) if re.fullmatch(r"[a-z][A-Za-z0-9_]*", name) else len(name) + 2
    return Span(span.file, span.line, span.col, span.line, span.col + width)


def _key(term: ast.Atom | ast.Compound) -> tuple[str, int]:
    if isinstance(term, ast.Atom):
        return term.name, 0
    return term.functor, len(term.args)


def _args(term: ast.Atom | ast.Compound) -> list[ast.TermNode]:
    return term.args if isinstance(term, ast.Compound) else []


def _vars(node: ast.TermNode | None) -> Iterator[ast.Var]:
    """The variables of a term, left to right."""
    if isinstance(node, ast.Var):
        yield node
    elif isinstance(node, ast.Compound):
        for arg in node.args:
            yield from _vars(arg)
    elif isinstance(node, ast.ListTerm):
        for item in node.items:
            yield from _vars(item)
        yield from _vars(node.tail)


def _guard_vars(guard: ast.GuardNode | None) -> Iterator[ast.Var]:
    """Every variable occurring in a guard, wherever it stands."""
    if isinstance(guard, ast.CallGuard):
        yield from _vars(guard.term)
    elif isinstance(guard, ast.CompareGuard):
        yield from _vars(guard.left)
        yield from _vars(guard.right)
    elif isinstance(guard, ast.AndGuard):
        for part in guard.parts:
            yield from _guard_vars(part)
    elif isinstance(guard, ast.NotGuard):
        yield from _guard_vars(guard.guard)
    elif isinstance(guard, ast.ForallGuard):
        yield from _guard_vars(guard.cond)
        yield from _guard_vars(guard.then)


def show_term(node: ast.TermNode) -> str:
    """A term as the user would write it, for messages."""
    if isinstance(node, ast.Var):
        return node.name
    if isinstance(node, ast.Atom):
        name = node.name
        return name if re.fullmatch(r"[a-z][A-Za-z0-9_]*", name) else f"'{name}'"
    if isinstance(node, ast.Num):
        return repr(node.value)
    if isinstance(node, ast.Str):
        return f'"{node.value}"'
    if isinstance(node, ast.ListTerm):
        inner = ", ".join(show_term(i) for i in node.items)
        if node.tail is not None:
            inner += f" | {show_term(node.tail)}"
        return f"[{inner}]"
    if node.functor in _ARITHMETIC - {"abs", "min", "max", "sqrt"} and len(node.args) == 2:
        left, right = node.args
        return f"{show_term(left)} {node.functor} {show_term(right)}"
    if node.functor == "-" and len(node.args) == 1:
        return f"-{show_term(node.args[0])}"
    return f"{node.functor}({', '.join(show_term(a) for a in node.args)})"


def show_type(texpr: ast.TypeExpr) -> str:
    if isinstance(texpr, ast.TypeRef):
        if texpr.args:
            return f"{texpr.name}({', '.join(show_type(a) for a in texpr.args)})"
        return texpr.name
    if isinstance(texpr, ast.EnumType):
        return "{" + ", ".join(m.name for m in texpr.members) + "}"
    if isinstance(texpr, ast.RangeType):
        return f"{texpr.low}..{texpr.high}"
    return " | ".join(show_type(m) for m in texpr.members)


def misfit(sig: Signature, i: int, texpr: ast.TypeExpr, shown: str) -> str:
    """The message for an argument that does not fit its declared type (the
    checker's for a constant, the runtime's for a built action)."""
    return f"{sig.name} expects {_a(show_type(texpr))} as its {_ordinal(i)} argument, not {shown}"


def _ordinal(n: int) -> str:
    return {1: "1st", 2: "2nd", 3: "3rd"}.get(n, f"{n}th")


def _plural(n: int) -> str:
    return f"{n} argument" if n == 1 else f"{n} arguments"


class _Checker:
    def __init__(self, program: ast.Program) -> None:
        self.program = program
        self.symbols = Symbols()
        self.diags: list[Diagnostic] = []
        self.used: set[tuple[str, int]] = set()  # signatures referenced
        self.used_types: set[str] = set()
        self.type_spans: dict[str, Span] = {}
        self.type_decls: dict[str, ast.TypeDecl] = {}
        self.cyclic: set[str] = set()
        self.task_names: dict[str, Span] = {}
        self.while_vars: set[str] = set()  # of the rule being checked
        self.while_kind: str | None = None
        #: what the guard of the rule being checked binds each variable to,
        #: where it is sure: a term (``X = T``) or ``NUMBER`` (``X is E``)
        self.values: dict[str, ast.TermNode | str] = {}
        self.unbound_reported: set[str] = set()

    def error(self, message: str, span: Span) -> None:
        self.diags.append(Diagnostic("error", message, span))

    def warning(self, message: str, span: Span) -> None:
        self.diags.append(Diagnostic("warning", message, span))

    def run(self) -> None:
        items = self.program.items
        self.declare(items)
        for item in items:
            self.check_item(item)
        self.warn_unused(items)
        self.warn_misspelt_keywords(items)
        if not any(isinstance(item, ast.TaskDecl) for item in items):
            self.warning(
                "no task is declared: the program does nothing unless one is given "
                "(trc run --task NAME=CALL)",
                Span(self.program.file, 1, 1, 1, 1),
            )

    # ------------------------------------------------------------ declarations

    def declare(self, items: list[ast.Item]) -> None:
        """Enter every declaration first, so that uses may precede them."""
        for item in items:
            if isinstance(item, ast.TypeDecl):
                span = item.name_span
                if item.name in BUILTIN_TYPES:
                    self.error(f"'{item.name}' is a built-in type and cannot be redefined", span)
                elif item.name in self.symbols.types:
                    first = self.type_spans[item.name]
                    self.error(f"type '{item.name}' is already declared at line {first.line}", span)
                else:
                    self.symbols.types[item.name] = item.definition
                    self.type_spans[item.name] = span
                    self.type_decls[item.name] = item
        self.find_cycles()
        for item in items:
            if isinstance(item, ast.PredDecl):
                for sig in item.sigs:
                    self.add_sig(
                        Signature(
                            item.kind, sig.name, sig.arg_types, _name_span(sig.span, sig.name)
                        )
                    )
            elif isinstance(item, ast.Proc):
                types = [p.type for p in item.params]
                self.add_sig(Signature(PROC, item.name, types, item.name_span, item.atomic))
            elif isinstance(item, ast.ResourceDecl):
                self.symbols.resource_types.extend(item.types)
        for item in items:  # facts of undeclared predicates declare them
            if isinstance(item, ast.Fact):
                name, arity = _key(item.term)
                if (name, arity) not in self.symbols.sigs and not self._is_type_call(name):
                    span = _name_span(item.term.span, name)
                    self.symbols.sigs[(name, arity)] = Signature(FACT, name, [_TERM] * arity, span)

    def add_sig(self, sig: Signature) -> None:
        key = (sig.name, sig.arity)
        old = self.symbols.sigs.get(key)
        if old is not None:
            self.error(
                f"{sig.display()} is already declared as {_KIND_WORDS[old.kind]} "
                f"at line {old.span.line}",
                sig.span,
            )
            return
        if sig.arity == 1 and self._is_type_call(sig.name):
            self.error(
                f"'{sig.name}' is a type name, and a type used as a predicate already "
                f"means a membership test",
                sig.span,
            )
            return
        self.symbols.sigs[key] = sig

    def _is_type_call(self, name: str) -> bool:
        return name in self.symbols.types or name in BUILTIN_TYPES

    def find_cycles(self) -> None:
        """Types defined through themselves would make membership loop forever."""
        types = self.symbols.types

        def refs(texpr: ast.TypeExpr) -> Iterator[str]:
            if isinstance(texpr, ast.TypeRef) and not texpr.args:
                yield texpr.name
            elif isinstance(texpr, ast.UnionType):
                for member in texpr.members:
                    yield from refs(member)

        for name in list(types):
            seen, todo = set(), list(refs(types[name]))
            while todo:
                ref = todo.pop()
                if ref == name:
                    self.cyclic.add(name)
                    self.error(
                        f"type '{name}' is defined in terms of itself", self.type_spans[name]
                    )
                    break
                if ref in types and ref not in seen:
                    seen.add(ref)
                    todo.extend(refs(types[ref]))
        for name in self.cyclic:
            types[name] = _TERM

    # ------------------------------------------------------------ types

    def check_type(self, texpr: ast.TypeExpr) -> None:
        """Every type name must be built in or declared, with the right arguments."""
        if isinstance(texpr, ast.TypeRef):
            self.used_types.add(texpr.name)
            for arg in texpr.args:
                self.check_type(arg)
            if texpr.name == "list":
                if len(texpr.args) > 1:
                    self.error("list takes one type argument: list(T)", texpr.span)
            elif texpr.name in BUILTIN_TYPES or texpr.name in self.symbols.types:
                if texpr.args:
                    self.error(f"type '{texpr.name}' takes no arguments", texpr.span)
            else:
                names = list(BUILTIN_TYPES) + list(self.symbols.types)
                self.error(
                    f"unknown type '{texpr.name}'{suggest(texpr.name, names)}",
                    _name_span(texpr.span, texpr.name),
                )
        elif isinstance(texpr, ast.UnionType):
            for member in texpr.members:
                self.check_type(member)
        elif isinstance(texpr, ast.RangeType) and texpr.low > texpr.high:
            self.error(f"the range {texpr.low}..{texpr.high} is empty", texpr.span)

    def fits(
        self, term: ast.TermNode, texpr: ast.TypeExpr, depth: int = 0, evaluated: bool = True
    ) -> bool:
        """False only when a constant is certainly not of the type; variables
        and computed values are left to the runtime. (``evaluated``: whether
        an arithmetic term stands for its value, as in a guard's argument,
        or is a term, as where '=' has bound it.)"""
        if isinstance(term, ast.Var) or depth > 50:
            return True
        if isinstance(term, ast.Compound) and term.functor in _ARITHMETIC and evaluated:
            return self.numeric(texpr) is not False
        if isinstance(texpr, ast.EnumType):
            return isinstance(term, ast.Atom) and any(m.name == term.name for m in texpr.members)
        if isinstance(texpr, ast.RangeType):
            return (
                isinstance(term, ast.Num)
                and isinstance(term.value, int)
                and texpr.low <= term.value <= texpr.high
            )
        if isinstance(texpr, ast.UnionType):
            return any(self.fits(term, m, depth + 1, evaluated) for m in texpr.members)
        if not isinstance(texpr, ast.TypeRef):
            return True
        name = texpr.name
        if name in self.symbols.types:
            return self.fits(term, self.symbols.types[name], depth + 1, evaluated)
        if name == "int":
            return isinstance(term, ast.Num) and isinstance(term.value, int)
        if name in ("float", "num"):
            return isinstance(term, ast.Num)
        if name == "atom":
            return isinstance(term, ast.Atom) or (isinstance(term, ast.ListTerm) and not term.items)
        if name == "string":
            return isinstance(term, ast.Str)
        if name == "list":
            elem = texpr.args[0] if texpr.args else _TERM
            if isinstance(term, ast.Atom):
                return term.name == "[]"
            if not isinstance(term, ast.ListTerm):
                return False
            if not all(self.fits(i, elem, depth + 1) for i in term.items):
                return False
            return term.tail is None or self.fits(term.tail, texpr, depth + 1)
        return True

    def numeric(self, texpr: ast.TypeExpr, depth: int = 0) -> bool | None:
        """Whether a type holds numbers (None: it may)."""
        if depth > 50:
            return None
        if isinstance(texpr, ast.RangeType):
            return True
        if isinstance(texpr, ast.EnumType):
            return False
        if isinstance(texpr, ast.UnionType):
            answers = [self.numeric(m, depth + 1) for m in texpr.members]
            return True if True in answers else (None if None in answers else False)
        name = texpr.name
        if name in self.symbols.types:
            return self.numeric(self.symbols.types[name], depth + 1)
        if name in ("int", "float", "num"):
            return True
        if name == "term":
            return None
        return False

    def check_args(self, term: ast.Atom | ast.Compound, sig: Signature) -> None:
        for i, (arg, texpr) in enumerate(zip(_args(term), sig.arg_types, strict=False), 1):
            if not self.fits(arg, texpr):
                self.error(misfit(sig, i, texpr, show_term(arg)), arg.span)

    # ------------------------------------------------------------ calls

    def resolve(
        self, term: ast.Atom | ast.Compound, kinds: Iterable[str], what: str
    ) -> Signature | None:
        """Look a call up, reporting an undeclared name or a wrong arity."""
        name, arity = _key(term)
        span = _name_span(term.span, name)
        sig = self.symbols.lookup(name, arity)
        if sig is not None:
            self.used.add((name, arity))
            return sig
        arities = sorted(a for (n, a) in self.symbols.sigs if n == name)
        if arities:
            have = " or ".join(str(a) for a in arities)
            noun = "argument" if arities == [1] else "arguments"
            kind = self.symbols.sigs[(name, arities[0])].kind
            self.used.update((name, a) for a in arities)
            self.error(
                f"{name} is declared with {have} {noun}, not {arity}"
                if kind != FACT
                else f"{name} is a static fact with {have} {noun}, not {arity}",
                span,
            )
            return None
        kinds = set(kinds)
        names = {s.name for s in self.symbols.sigs.values() if s.kind in kinds}
        if kinds & _GUARD_KINDS:
            names |= set(self.symbols.types) | {n for n, _ in BUILTIN_RELATIONS}
        self.error(f"undeclared {what} '{name}'{suggest(name, names)}", span)
        return None

    def check_guard_call(self, term: ast.Atom | ast.Compound) -> None:
        name, arity = _key(term)
        if (name, arity) in BUILTIN_RELATIONS:
            return
        builtin = [a for n, a in BUILTIN_RELATIONS if n == name]
        if builtin and not any(n == name for n, _ in self.symbols.sigs):
            self.error(
                f"{name} is a built-in relation with {_plural(builtin[0])}, not {arity}",
                _name_span(term.span, name),
            )
            return
        if self._is_type_call(name) and (name, arity) not in self.symbols.sigs:
            self.used_types.add(name)
            if arity != 1:
                self.error(
                    f"'{name}' is a type: as a predicate it takes 1 argument, not {arity}",
                    _name_span(term.span, name),
                )
            return
        sig = self.resolve(term, _GUARD_KINDS, "predicate")
        if sig is None:
            return
        if sig.kind not in _GUARD_KINDS:
            self.error(
                f"'{name}' is {_KIND_WORDS[sig.kind]}, which cannot be tested in a guard",
                _name_span(term.span, name),
            )
            return
        self.check_args(term, sig)

    def guard(self, guard: ast.GuardNode | None, bound: set[str], top: bool = True) -> None:
        """Check a guard's calls and add to ``bound`` the variables it binds:
        left to right, by calls, '=' and 'is', outside 'not' and 'forall'
        (``top``: not inside them)."""
        if isinstance(guard, ast.CallGuard):
            self.check_guard_call(guard.term)
            bound.update(v.name for v in _vars(guard.term))
        elif isinstance(guard, ast.AndGuard):
            for part in guard.parts:
                self.guard(part, bound, top)
        elif isinstance(guard, ast.NotGuard):
            self.guard(guard.guard, set(bound), False)
        elif isinstance(guard, ast.ForallGuard):
            inner = set(bound)
            self.guard(guard.cond, inner, False)
            self.guard(guard.then, inner, False)
        elif isinstance(guard, ast.CompareGuard):
            op, left, right = guard.op, guard.left, guard.right
            if op == "=":
                for var, other in ((left, right), (right, left)):
                    if isinstance(var, ast.Var) and var.name not in bound and var.name != "_":
                        if _is_arithmetic(other):
                            self.warning(
                                f"'=' does not evaluate: {show_term(var)} = {show_term(other)} "
                                f"binds {show_term(var)} to a term; did you mean "
                                f"'{show_term(var)} is {show_term(other)}'?",
                                guard.span,
                            )
                        if top and not isinstance(other, ast.Var):
                            self.values[var.name] = other
                bound.update(v.name for v in _vars(left))
                bound.update(v.name for v in _vars(right))
            elif op == "is":
                self.need_evaluable(right, bound)
                if top and isinstance(left, ast.Var) and left.name not in bound:
                    self.values[left.name] = NUMBER
                bound.update(v.name for v in _vars(left))
            elif op != "\\=":
                self.need_evaluable(left, bound)
                self.need_evaluable(right, bound)

    def need_evaluable(self, node: ast.TermNode, bound: set[str]) -> None:
        """Arithmetic needs its variables bound where it is reached: one that
        nothing before it in the guard can bind is a sure run-time error. So
        is a constant that is not a number, or an unknown function."""
        self.check_arithmetic(node)
        for var in _vars(node):
            if var.name == "_":
                self.error("an anonymous variable '_' cannot be used in arithmetic", var.span)
            elif var.name not in bound and var.name not in self.unbound_reported:
                self.unbound_reported.add(var.name)
                self.error(
                    f"variable {var.name} is used in arithmetic before the guard binds it",
                    var.span,
                )

    def need_bound(self, node: ast.TermNode | None, bound: set[str], where: str) -> None:
        reported: set[str] = set()
        for var in _vars(node):
            if var.name == "_":
                self.error(f"an anonymous variable '_' cannot be used in {where}", var.span)
            elif var.name not in bound and var.name not in reported:
                reported.add(var.name)
                hint = ""
                if var.name in self.while_vars:
                    article = "an" if self.while_kind == "or_while" else "a"
                    hint = f" ({article} {self.while_kind} condition does not bind variables)"
                self.error(
                    f"variable {var.name} in {where} is not bound by the guard{hint}", var.span
                )

    def check_arithmetic(self, node: ast.TermNode, depth: int = 0) -> None:
        if depth > 50 or isinstance(node, ast.Num | ast.Var):
            return
        if isinstance(node, ast.Compound) and node.functor in _ARITY:
            if len(node.args) in _ARITY[node.functor]:
                for arg in node.args:
                    self.check_arithmetic(arg, depth + 1)
                return
            arities = " or ".join(str(n) for n in sorted(_ARITY[node.functor]))
            self.error(
                f"the arithmetic function '{node.functor}' takes {arities} "
                f"argument{'s' if arities != '1' else ''}, not {len(node.args)}",
                _name_span(node.span, node.functor),
            )
        elif isinstance(node, ast.Compound):
            self.error(
                f"'{node.functor}' is not an arithmetic function{suggest(node.functor, _ARITY)}",
                _name_span(node.span, node.functor),
            )
        else:
            self.error(f"arithmetic on {show_term(node)}, which is not a number", node.span)

    # ------------------------------------------------------------ items

    def check_item(self, item: ast.Item) -> None:
        if isinstance(item, ast.TypeDecl):
            self.check_type(item.definition)
        elif isinstance(item, ast.PredDecl):
            for sig in item.sigs:
                for texpr in sig.arg_types:
                    self.check_type(texpr)
        elif isinstance(item, ast.ResourceDecl):
            for texpr in item.types:
                self.check_type(texpr)
        elif isinstance(item, ast.Fact):
            self.check_fact(item)
        elif isinstance(item, ast.Clause):
            self.check_clause(item)
        elif isinstance(item, ast.TaskDecl):
            self.check_task(item)
        elif isinstance(item, ast.Proc):
            self.check_proc(item)

    def check_fact(self, fact: ast.Fact) -> None:
        name, arity = _key(fact.term)
        for var in _vars(fact.term):
            self.error(
                f"a fact must be ground: {var.name} is a variable "
                "(write 'Head <= Body' for a rule of a relation)",
                var.span,
            )
            break
        if self._is_type_call(name) and (name, arity) not in self.symbols.sigs:
            self.error(
                f"'{name}' is a type; its members are given in its declaration",
                _name_span(fact.term.span, name),
            )
            return
        sig = self.symbols.lookup(name, arity)
        if sig is None:
            return
        if sig.kind in (REL, FACT, BELIEF):  # a belief stated at top level: believed at the start
            self.check_args(fact.term, sig)
        else:
            self.error(
                f"'{name}' is {_KIND_WORDS[sig.kind]}, so it cannot be stated as a static fact",
                _name_span(fact.term.span, name),
            )

    def check_clause(self, clause: ast.Clause) -> None:
        name, arity = _key(clause.head)
        sig = self.symbols.lookup(name, arity)
        span = _name_span(clause.head.span, name)
        if sig is None:
            rels = [s.name for s in self.symbols.sigs.values() if s.kind == REL]
            self.error(
                f"'{name}' is not declared as a relation{suggest(name, rels)}: declare it "
                "with 'rel' to define it by clauses",
                span,
            )
        elif sig.kind != REL:
            self.error(
                f"'{name}' is {_KIND_WORDS[sig.kind]}, not a relation: only a relation "
                "declared with 'rel' can be defined by clauses",
                span,
            )
        else:
            self.check_args(clause.head, sig)
        # (a head's variables may be bound by the call: arithmetic on them is the caller's care)
        self.values, self.unbound_reported = {}, set()
        self.guard(clause.body, {v.name for v in _vars(clause.head)})
        self.warn_singletons([clause.head, clause.body], set(), [clause.head, clause.body])

    def check_task(self, task: ast.TaskDecl) -> None:
        span = task.name_span
        if task.name in self.task_names:
            self.error(
                f"task '{task.name}' is already declared at line {self.task_names[task.name].line}",
                span,
            )
        self.task_names.setdefault(task.name, span)
        self.check_proc_call(task.call, "task")
        for var in _vars(task.call):
            self.error(
                f"the call of task '{task.name}' must be ground, but {var.name} is a variable",
                var.span,
            )
            break

    def check_proc_call(self, call: ast.Atom | ast.Compound, where: str) -> Signature | None:
        sig = self.resolve(call, {PROC}, "procedure")
        if sig is None:
            return None
        if sig.kind != PROC:
            name = _key(call)[0]
            self.error(
                f"'{name}' is {_KIND_WORDS[sig.kind]}, not a procedure: a {where} runs a procedure",
                _name_span(call.span, name),
            )
            return None
        self.check_args(call, sig)
        return sig

    # ------------------------------------------------------------ procedures

    def check_proc(self, proc: ast.Proc) -> None:
        params: set[str] = set()
        for param in proc.params:
            self.check_type(param.type)
            if param.name == "_" or param.name in params:
                self.error(
                    f"parameter {param.name} of '{proc.name}' must be a distinct named variable",
                    param.span,
                )
            params.add(param.name)
        if not proc.rules:
            self.error(f"procedure '{proc.name}' has no rules", proc.name_span)
            return
        if proc.atomic and not any(self.may_hold_resource(p.type) for p in proc.params):
            self.warning(
                f"atomic procedure '{proc.name}' has no parameter that can hold a resource: "
                "it acquires nothing, so no other task waits for it",
                proc.name_span,
            )
        for rule in proc.rules:
            self.check_rule(proc, rule, params)
        true_rules = [i for i, r in enumerate(proc.rules) if isinstance(r.guard, ast.TrueGuard)]
        if true_rules and true_rules[0] + 1 < len(proc.rules):
            first = proc.rules[true_rules[0]]
            self.warning(
                f"this rule can never fire: the rule at line {first.span.line} has the "
                "guard 'true' and comes first",
                proc.rules[true_rules[0] + 1].span,
            )
        last = proc.rules[-1]
        if not isinstance(last.guard, ast.TrueGuard):
            self.warning(
                f"the last rule of '{proc.name}' has a guard other than 'true': when no "
                "guard holds, the task ends with an error",
                last.guard.span,
            )

    def check_rule(self, proc: ast.Proc, rule: ast.Rule, params: set[str]) -> None:
        bound = set(params)
        self.values, self.unbound_reported = {}, set()
        self.guard(rule.guard, bound)
        self.while_vars, self.while_kind = set(), rule.while_kind
        if rule.while_cond is not None:
            self.guard(rule.while_cond, set(bound))
            self.while_vars = {v.name for v in _guard_vars(rule.while_cond)}
        if rule.min_time is not None:
            self.need_bound(rule.min_time, bound, "min_time")
        self.check_action(proc, rule.action, bound)
        for update in rule.updates:
            self.check_update(update, bound)
        parts: list[ast.Node | None] = [rule.guard, rule.while_cond, rule.min_time, rule.action]
        self.warn_singletons([*parts, *rule.updates], params, [rule.guard, rule.while_cond])

    def check_action(self, proc: ast.Proc, action: ast.ActionNode, bound: set[str]) -> None:
        if isinstance(action, ast.NoAction):
            return
        if isinstance(action, ast.TimedSequence):
            for step in action.steps:
                for call in step.actions:
                    self.need_bound(call, bound, "the action")
                    sig = self.resolve(call, {ACTION, PROC}, "action")
                    if sig is not None and sig.kind == PROC:
                        self.error(
                            f"'{sig.name}' is a procedure: a timed sequence holds only "
                            "primitive actions",
                            _name_span(call.span, sig.name),
                        )
                    elif sig is not None:
                        self.check_action_sig(call, sig)
                self.need_bound(step.duration, bound, "the duration")
            return
        primitive: ast.Atom | ast.Compound | None = None
        procedure: ast.Atom | ast.Compound | None = None
        for call in action.calls:
            self.need_bound(call, bound, "the action")
            sig = self.resolve(call, {ACTION, PROC}, "action or procedure")
            if sig is None:
                continue
            name = sig.name
            if sig.kind == PROC:
                if procedure is not None:
                    self.error(
                        f"an action may call only one procedure; '{name}' is a second",
                        _name_span(call.span, name),
                    )
                elif primitive is not None:
                    self.error(
                        f"'{name}' is a procedure and cannot be mixed with primitive "
                        "actions: a procedure call must be the rule's only action",
                        _name_span(call.span, name),
                    )
                procedure = procedure or call
                self.check_args(call, sig)
                if proc.atomic and sig.atomic:
                    self.check_nested_atomic(proc, call, sig)
            else:
                if procedure is not None and primitive is None:
                    pname = _key(procedure)[0]
                    self.error(
                        f"'{name}' is a primitive action and cannot be mixed with the "
                        f"procedure call '{pname}': a procedure call must be the rule's "
                        "only action",
                        _name_span(call.span, name),
                    )
                primitive = primitive or call
                self.check_action_sig(call, sig)

    def check_action_sig(self, call: ast.Atom | ast.Compound, sig: Signature) -> None:
        if sig.kind != ACTION:
            self.error(
                f"'{sig.name}' is {_KIND_WORDS[sig.kind]}, not an action",
                _name_span(call.span, sig.name),
            )
            return
        self.check_args(call, sig)
        self.check_bound_args(call, sig)

    def check_bound_args(self, call: ast.Atom | ast.Compound, sig: Signature) -> None:
        """An action's variable that the guard surely binds to a value of the
        wrong type: a term from ``X = T`` (``N = 2 + 2`` is the term, not 4)
        or the number of ``X is E``."""
        for i, (arg, texpr) in enumerate(zip(_args(call), sig.arg_types, strict=False), 1):
            if not isinstance(arg, ast.Var) or arg.name not in self.values:
                continue
            value = self.values[arg.name]
            if value is NUMBER:
                if self.numeric(texpr) is False:
                    self.error(misfit(sig, i, texpr, f"{arg.name}, a number"), arg.span)
            elif isinstance(value, ast.TermNode) and not self.fits(value, texpr, evaluated=False):
                hint = ""
                if _is_arithmetic(value):
                    hint = (
                        f" ('=' does not evaluate: did you mean "
                        f"'{arg.name} is {show_term(value)}'?)"
                    )
                self.error(
                    misfit(sig, i, texpr, f"{arg.name} = {show_term(value)}") + hint, arg.span
                )

    def check_nested_atomic(
        self, outer: ast.Proc, call: ast.Atom | ast.Compound, sig: Signature
    ) -> None:
        """An atomic call inside an atomic procedure may use only the outer
        call's resources. Statically we know only the clear case: a constant
        resource that no parameter of the outer procedure can carry."""
        for arg in _args(call):
            if not isinstance(arg, ast.Atom) or not self.symbols.is_resource(arg.name):
                continue
            if not any(self.fits(arg, p.type) for p in outer.params):
                self.error(
                    f"atomic procedure '{sig.name}' is called with the resource "
                    f"{show_term(arg)}, which '{outer.name}' does not hold: inside an "
                    "atomic procedure only the outer call's resources may be used",
                    arg.span,
                )

    def check_update(self, update: ast.Update, bound: set[str]) -> None:
        if len(update.args) != {"start_task": 2}.get(update.kind, 1):
            return  # the parser has said so
        if update.kind in ("remember", "forget"):
            fact = update.args[0]
            if update.kind == "remember":
                self.need_bound(fact, bound, "remember(...)")
            if isinstance(fact, ast.Atom | ast.Compound):
                self.check_belief(fact, update.kind)
            elif not isinstance(fact, ast.Var):
                self.error(f"{update.kind} needs a belief, not {show_term(fact)}", fact.span)
        elif update.kind == "start_task":
            name, call = update.args
            self.need_bound(name, bound, "start_task(...)")
            self.need_bound(call, bound, "start_task(...)")
            if isinstance(call, ast.Atom | ast.Compound):
                self.check_proc_call(call, "start_task")
            elif not isinstance(call, ast.Var):
                self.error(f"start_task needs a procedure call, not {show_term(call)}", call.span)
        else:
            self.need_bound(update.args[0], bound, f"{update.kind}(...)")

    def check_belief(self, fact: ast.Atom | ast.Compound, kind: str) -> None:
        name, arity = _key(fact)
        verb = "remembered" if kind == "remember" else "forgotten"
        sig = self.resolve(fact, {BELIEF}, "belief")
        if sig is None:
            return
        if sig.kind != BELIEF:
            self.error(
                f"'{name}' is {_KIND_WORDS[sig.kind]}, which cannot be {verb}; only beliefs can",
                _name_span(fact.span, name),
            )
            return
        self.check_args(fact, sig)

    # ------------------------------------------------------------ warnings

    def may_hold_resource(self, texpr: ast.TypeExpr) -> bool:
        """Whether a parameter of this type can carry a resource (a resource
        is a value of a resource type, whatever the parameter's type)."""
        if not self.symbols.resource_types:
            return False
        members = self.symbols.members(texpr)
        return members is None or any(self.symbols.is_resource(m) for m in members)

    def warn_singletons(self, parts: list, params: set[str], guards: list[ast.Node | None]) -> None:
        """A named variable that occurs once in a rule or clause, in its
        guard or head: it ties nothing together (as Prolog warns; ``_`` or a
        name starting with ``_`` says it is meant)."""
        counts: dict[str, int] = {}
        for part in parts:
            for var in _node_vars(part):
                counts[var.name] = counts.get(var.name, 0) + 1
        for part in guards:
            for var in _node_vars(part):
                name = var.name
                if (
                    counts.get(name) == 1
                    and not name.startswith("_")
                    and name not in params
                    and name not in self.unbound_reported  # (an error says more)
                ):
                    self.warning(
                        f"singleton variable {name}: it occurs only once "
                        f"(write _ or _{name} if that is meant)",
                        var.span,
                    )

    def warn_misspelt_keywords(self, items: list[ast.Item]) -> None:
        """A bare name at top level followed on its line by more is read as
        two facts; when the name is close to a keyword, it was meant as one
        (``percepts see(dir)``)."""
        for item, after in zip(items, items[1:], strict=False):
            if not (isinstance(item, ast.Fact) and isinstance(item.term, ast.Atom)):
                continue
            if after.span.line != item.span.end_line:
                continue
            close = difflib.get_close_matches(item.term.name, sorted(_DECLARATIONS), 1, 0.7)
            if close:
                self.error(
                    f"'{item.term.name}' is not a keyword (did you mean '{close[0]}'?): "
                    "here it is read as a fact, and what follows as another",
                    item.term.span,
                )

    def warn_unused(self, items: list[ast.Item]) -> None:
        for item in items:
            if isinstance(item, ast.PredDecl):
                for sig in item.sigs:
                    key = (sig.name, len(sig.arg_types))
                    if key not in self.used and self.symbols.sigs.get(key) is not None:
                        self.warning(
                            f"{item.kind} '{sig.name}' is declared but never used",
                            _name_span(sig.span, sig.name),
                        )
            elif isinstance(item, ast.TypeDecl):
                if item.name not in self.used_types and self.type_decls.get(item.name) is item:
                    self.warning(f"type '{item.name}' is declared but never used", item.name_span)


def _a(text: str) -> str:
    article = "an" if text[:1] in "aeiou" else "a"
    return f"{article} {text}" if re.fullmatch(r"[a-z]\w*", text) else text


def suggest(name: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, sorted(set(candidates)), n=1, cutoff=0.7)
    return f" (did you mean '{close[0]}'?)" if close else ""
