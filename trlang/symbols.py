"""The symbol table: what a program declares, shared by the checker, the
compiler and the runtime (which tests type membership of percepts and of
resource values)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from trlang import ast
from trlang.errors import NO_SPAN, Span
from trlang.terms import CONS, NIL, String, deref

BUILTIN_TYPES = frozenset({"int", "float", "num", "atom", "string", "term", "list"})

#: built-in relations: name/arity
BUILTIN_RELATIONS = frozenset(
    {("member", 2), ("append", 3), ("length", 2), ("task", 2), ("now", 1)}
)

#: kinds of declared names
PERCEPT, BELIEF, ACTION, REL, FACT, PROC = "percept", "belief", "action", "rel", "fact", "proc"


@dataclass
class Signature:
    """A declared (or, for static facts, implied) predicate, action or procedure."""

    kind: str
    name: str
    arg_types: list[ast.TypeExpr]
    span: Span = NO_SPAN
    atomic: bool = False  # for procedures

    @property
    def arity(self) -> int:
        return len(self.arg_types)

    def display(self) -> str:
        return f"{self.name}/{self.arity}"


@dataclass
class Symbols:
    """Declared types (name -> definition), signatures keyed by (name, arity),
    and the resource types."""

    types: dict[str, ast.TypeExpr] = field(default_factory=dict)
    sigs: dict[tuple[str, int], Signature] = field(default_factory=dict)
    resource_types: list[ast.TypeExpr] = field(default_factory=list)

    def lookup(self, name: str, arity: int) -> Signature | None:
        return self.sigs.get((name, arity))

    # ------------------------------------------------------------ types

    def size(self, texpr: ast.TypeExpr) -> int | None:
        """At most how many members a finite type has (``None``: infinite),
        without listing them."""
        if isinstance(texpr, ast.EnumType):
            return len(texpr.members)
        if isinstance(texpr, ast.RangeType):
            return max(0, texpr.high - texpr.low + 1)
        if isinstance(texpr, ast.UnionType):
            sizes = [self.size(m) for m in texpr.members]
            return None if None in sizes else sum(n for n in sizes if n is not None)
        if isinstance(texpr, ast.TypeRef) and texpr.name in self.types:
            return self.size(self.types[texpr.name])
        return None

    def members(self, texpr: ast.TypeExpr) -> list[object] | None:
        """The members of a finite type in declaration order, or ``None``
        when the type is infinite (``int``, ``atom``, ``list(T)``...)."""
        if isinstance(texpr, ast.EnumType):
            return [m.name for m in texpr.members]
        if isinstance(texpr, ast.RangeType):
            return list(range(texpr.low, texpr.high + 1))
        if isinstance(texpr, ast.UnionType):
            out: list[object] = []
            for member in texpr.members:
                part = self.members(member)
                if part is None:
                    return None
                for value in part:
                    if value not in out:
                        out.append(value)
            return out
        if isinstance(texpr, ast.TypeRef):
            if texpr.name in self.types:
                return self.members(self.types[texpr.name])
            return None
        return None

    def type_test(self, texpr: ast.TypeExpr) -> Callable[[object], bool]:
        """``has_type`` of one type as a function of a ground value, made
        once: a finite type of atoms and integers is a set lookup."""
        members = self.members(texpr)
        if members is None:
            return lambda value: self.has_type(value, texpr)
        atoms = frozenset(m for m in members if type(m) is str)
        ints = frozenset(m for m in members if type(m) is int)
        if not ints:
            return lambda value: type(value) is str and value in atoms
        return lambda value: (
            (type(value) is str and value in atoms) or (type(value) is int and value in ints)
        )

    def has_type(self, value: object, texpr: ast.TypeExpr) -> bool:
        """Whether a ground run-time term belongs to a type."""
        value = deref(value)
        if isinstance(texpr, ast.EnumType):
            return type(value) is str and any(m.name == value for m in texpr.members)
        if isinstance(texpr, ast.RangeType):
            return type(value) is int and texpr.low <= value <= texpr.high
        if isinstance(texpr, ast.UnionType):
            return any(self.has_type(value, m) for m in texpr.members)
        if isinstance(texpr, ast.TypeRef):
            name = texpr.name
            if name in self.types:
                return self.has_type(value, self.types[name])
            if name == "term":
                return True
            if name == "int":
                return type(value) is int
            if name in ("float", "num"):
                return type(value) in (int, float)
            if name == "atom":
                return type(value) is str
            if name == "string":
                return type(value) is String
            if name == "list":
                elem = texpr.args[0] if texpr.args else ast.TypeRef("term")
                while type(value) is tuple and len(value) == 3 and value[0] == CONS:
                    if not self.has_type(value[1], elem):
                        return False
                    value = deref(value[2])
                return value == NIL and type(value) is str
        return False

    def float_free(self, texpr: ast.TypeExpr, _seen: frozenset = frozenset()) -> bool:
        """Whether no member of the type holds a float (so that Python's
        ``1 == 1.0`` cannot make two of its terms one dictionary key)."""
        if isinstance(texpr, (ast.EnumType, ast.RangeType)):
            return True
        if isinstance(texpr, ast.UnionType):
            return all(self.float_free(m, _seen) for m in texpr.members)
        if isinstance(texpr, ast.TypeRef):
            name = texpr.name
            if name in self.types:
                return name not in _seen and self.float_free(self.types[name], _seen | {name})
            if name in ("int", "atom", "string"):
                return True
            if name == "list":
                return bool(texpr.args) and self.float_free(texpr.args[0], _seen)
        return False

    def is_resource(self, value: object) -> bool:
        return any(self.has_type(value, t) for t in self.resource_types)
