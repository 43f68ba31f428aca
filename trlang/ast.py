"""The abstract syntax of TR programs; every node carries its source span.

The parser (``trlang.grammar.parser``) builds these; the checker reads them and
the compiler turns them into the runtime's closures. Nothing here evaluates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from trlang.errors import NO_SPAN, Span

# ---------------------------------------------------------------- terms


@dataclass
class Node:
    span: Span = field(default=NO_SPAN, kw_only=True, compare=False, repr=False)


@dataclass
class Var(Node):
    """A variable; the lone ``_`` is anonymous (each occurrence fresh)."""

    name: str


@dataclass
class Atom(Node):
    name: str


@dataclass
class Num(Node):
    value: int | float


@dataclass
class Str(Node):
    value: str


@dataclass
class Compound(Node):
    """``f(t1, ..., tn)``; also arithmetic, whose functors are ``+ - * / // mod``
    and the functions ``abs min max sqrt``, and unary minus as ``-(X)``."""

    functor: str
    args: list[TermNode]


@dataclass
class ListTerm(Node):
    """``[a, b | T]``: ``items`` then an optional ``tail`` (``None`` for ``[]``)."""

    items: list[TermNode]
    tail: TermNode | None = None


TermNode = Var | Atom | Num | Str | Compound | ListTerm

# ---------------------------------------------------------------- guards


@dataclass
class TrueGuard(Node):
    pass


@dataclass
class CallGuard(Node):
    """A call of a percept, belief, fact, relation, type name or built-in.
    ``term`` is an ``Atom`` (no arguments) or a ``Compound``."""

    term: Atom | Compound


@dataclass
class AndGuard(Node):
    """``G1 & G2 & ...``, flattened, left to right."""

    parts: list[GuardNode]


@dataclass
class NotGuard(Node):
    guard: GuardNode


@dataclass
class ForallGuard(Node):
    """``forall (C => D)``."""

    cond: GuardNode
    then: GuardNode


@dataclass
class CompareGuard(Node):
    """``=``, ``\\=`` (unification) and ``is``, ``<``, ``>``, ``=<``, ``>=``,
    ``=:=``, ``=\\=`` (arithmetic): ``op`` is the operator's text."""

    op: str
    left: TermNode
    right: TermNode


GuardNode = TrueGuard | CallGuard | AndGuard | NotGuard | ForallGuard | CompareGuard

# ---------------------------------------------------------------- actions and updates


@dataclass
class NoAction(Node):
    """``()``."""


@dataclass
class ActionList(Node):
    """Comma-separated calls: primitive actions, or one procedure call (the
    checker tells which, from the declarations)."""

    calls: list[Atom | Compound]


@dataclass
class TimedStep(Node):
    actions: list[Atom | Compound]
    duration: TermNode | None  # None only on the last step


@dataclass
class TimedSequence(Node):
    steps: list[TimedStep]


ActionNode = NoAction | ActionList | TimedSequence


@dataclass
class Update(Node):
    """``remember(F)``, ``forget(F)``, ``start_task(N, C)``, ``kill_task(N)``,
    ``log(T)``: ``kind`` is the name, ``args`` its argument terms."""

    kind: str
    args: list[TermNode]


# ---------------------------------------------------------------- rules and procedures


@dataclass
class Rule(Node):
    guard: GuardNode
    action: ActionNode
    while_kind: str | None = None  # None, "or_while" or "commit_while"
    while_cond: GuardNode | None = None
    min_time: TermNode | None = None
    updates: list[Update] = field(default_factory=list)


@dataclass
class Param(Node):
    name: str  # the variable's name
    type: TypeExpr


@dataclass
class Proc(Node):
    name: str
    params: list[Param]
    rules: list[Rule]
    atomic: bool = False
    name_span: Span = field(default=NO_SPAN, kw_only=True, compare=False, repr=False)


# ---------------------------------------------------------------- types and declarations


@dataclass
class TypeRef(Node):
    """A named type, possibly applied: ``block``, ``int``, ``list(block)``."""

    name: str
    args: list[TypeExpr] = field(default_factory=list)


@dataclass
class EnumType(Node):
    """``{a, b, c}``."""

    members: list[Atom]


@dataclass
class UnionType(Node):
    """``block | table``."""

    members: list[TypeExpr]


@dataclass
class RangeType(Node):
    """``0..10``."""

    low: int
    high: int


TypeExpr = TypeRef | EnumType | UnionType | RangeType


@dataclass
class TypeDecl(Node):
    name: str
    definition: TypeExpr
    name_span: Span = field(default=NO_SPAN, kw_only=True, compare=False, repr=False)


@dataclass
class PredSig(Node):
    """One declared name with its argument types."""

    name: str
    arg_types: list[TypeExpr]


@dataclass
class PredDecl(Node):
    """``percept``, ``belief``, ``action`` or ``rel`` with its signatures."""

    kind: str
    sigs: list[PredSig]


@dataclass
class ResourceDecl(Node):
    types: list[TypeExpr]


@dataclass
class TaskDecl(Node):
    name: str
    call: Atom | Compound
    name_span: Span = field(default=NO_SPAN, kw_only=True, compare=False, repr=False)


@dataclass
class Fact(Node):
    """A bare ground term at top level: a static fact."""

    term: Atom | Compound


@dataclass
class Clause(Node):
    """``Head <= Body``."""

    head: Atom | Compound
    body: GuardNode


Item = TypeDecl | PredDecl | ResourceDecl | TaskDecl | Fact | Clause | Proc


@dataclass
class Program(Node):
    items: list[Item]
    file: str = "<string>"
