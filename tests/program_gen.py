"""Random valid TR programs and percept scripts, for the differential tests.

The fast engine must agree with the reference evaluator on every program,
and programs written by hand cover only what their authors thought of. This
module writes programs nobody wrote: ``generate(seed)`` gives a ``Case`` (a
program that ``compile_source`` accepts, and a script of sensing updates)
that depends on the seed alone, using plain ``random.Random`` so that
thousands of them cost little.

A program is built over a small world whose pieces are picked at random
(blocks, tables and arms, a range of levels, percepts, beliefs, actions,
relations from a library, static facts), then procedures whose guards are
made literal by literal with a record of which variables are bound and to
what sort of value, so that every action variable is bound by its guard and
every constant fits its declared type. About a third of the programs are
*plain* (no timer, while, update or atomic procedure: the fast engine's plain
lane), and about half are *float-free* (no float can occur: the fast engine
then compares terms with ``==``). Each construct the generator writes is
counted in ``Case.features``, so that a test can see that none has stopped
being written.

``write_case`` writes a case as ``NAME.tr`` and ``NAME.jsonl`` (the agent
protocol of LANGUAGE.md section 6), to be replayed with
``trc run NAME.tr --percepts NAME.jsonl --engine reference``.
"""

from __future__ import annotations

import json
import random
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from trlang.errors import CompileError
from trlang.program import Program, compile_source

# ---------------------------------------------------------------- sorts

#: the sorts of values a variable may hold, and the sorts each one is part of
#: (a value of sort ``blk`` is also a ``place``, an ``atom`` and a ``term``)
WITHIN: dict[str, frozenset[str]] = {
    "blk": frozenset({"blk", "place", "atom", "term"}),
    "tbl": frozenset({"tbl", "place", "atom", "term"}),
    "arm": frozenset({"arm", "atom", "term"}),
    "place": frozenset({"place", "atom", "term"}),
    "atom": frozenset({"atom", "term"}),
    "lvl": frozenset({"lvl", "int", "num", "term"}),
    "int": frozenset({"int", "num", "term"}),
    "num": frozenset({"num", "term"}),
    "lblk": frozenset({"lblk", "term"}),
    "lint": frozenset({"lint", "term"}),
    "term": frozenset({"term"}),
}
NUMERIC = frozenset({"lvl", "int", "num"})
LISTS = {"lblk": "blk", "lint": "int"}
TYPE_TEXT = {"lblk": "list(blk)", "lint": "list(int)"}
FINITE = ("blk", "tbl", "arm", "place", "lvl")  # type names that enumerate their members
FLOATY = frozenset({"num", "term"})  # declared types that let a float in

PERCEPTS: dict[str, list[str]] = {
    "q": [],
    "r": [],
    "p": ["int"],
    "on": ["blk", "place"],
    "s": ["lvl", "lvl"],
    "holding": ["arm", "blk"],
    "job": ["atom", "arm", "tbl"],
    "lst": ["lblk"],
    "nums": ["lint"],
    "val": ["num"],
    "item": ["term"],
}
BELIEFS: dict[str, list[str]] = {
    "m": [],
    "b": ["int"],
    "seen": ["blk"],
    "cnt": ["int"],
    "w": ["num"],
    "mark": ["term"],
}
ACTIONS: dict[str, list[str]] = {
    "beep": [],
    "act": ["int"],
    "mv": ["blk", "place"],
    "work": ["arm", "tbl"],
    "use": ["arm"],
    "say": ["term"],
    "go": ["num"],
}
STATIC: dict[str, list[str]] = {
    "reaches": ["arm", "tbl"],
    "weight": ["blk", "int"],
    "link": ["lvl", "lvl"],
}
TASK_NAMES = ("k1", "k2", "k3", "k4")
STARTED_NAMES = ("w1", "w2", "w3")


@dataclass(frozen=True)
class RelSpec:
    """A relation of the library: its argument sorts, its clauses, what it
    reads, and which arguments must be bound when it is called (a list
    recursion on an unbound list would not end)."""

    name: str
    sorts: tuple[str, ...]
    clauses: tuple[str, ...]
    needs: frozenset[str] = frozenset()
    bound: frozenset[int] = frozenset()
    features: tuple[str, ...] = ()
    floaty: bool = False


# ---------------------------------------------------------------- the case


@dataclass
class Step:
    """One line of the percept script: ``kind`` is ``percepts`` (a full
    snapshot), ``edit`` (``remove`` then ``add``) or ``advance`` (time only).
    Facts are in canonical text."""

    time: float
    kind: str
    percepts: list[str] = field(default_factory=list)
    add: list[str] = field(default_factory=list)
    remove: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        """The agent protocol's line for this step (LANGUAGE.md section 6)."""
        if self.kind == "percepts":
            return {"time": self.time, "percepts": list(self.percepts)}
        if self.kind == "edit":
            return {"time": self.time, "add": list(self.add), "remove": list(self.remove)}
        return {"time": self.time}


@dataclass
class Case:
    """A generated program and its script; ``rejected`` counts the sub-seeds
    whose programs the checker refused before this one."""

    seed: int
    attempt: int
    source: str
    tasks: list[tuple[str, str]]
    steps: list[Step]
    features: Counter = field(default_factory=Counter)
    plain: bool = False
    float_free: bool = False
    rejected: int = 0
    rejects: list[str] = field(default_factory=list)  # the checker's first error for each

    @property
    def name(self) -> str:
        return f"seed_{self.seed}"


# ---------------------------------------------------------------- scopes


class Scope:
    """The variables of a rule bound so far, with the sort of their values;
    ``loose``: bound, but maybe not ground (an ``=`` with a fresh variable)."""

    def __init__(self, counter: list[int], bound: dict[str, str] | None = None) -> None:
        self.counter = counter  # shared by a rule's nested scopes: names never repeat
        self.bound: dict[str, str] = dict(bound or {})
        self.loose: set[str] = set()

    def copy(self) -> Scope:
        other = Scope(self.counter, self.bound)
        other.loose = set(self.loose)
        return other

    def fresh(self) -> str:
        self.counter[0] += 1
        return f"V{self.counter[0]}"

    def ground_vars(self, sort: str) -> list[str]:
        """The ground variables whose values are all of ``sort``."""
        return [v for v, s in self.bound.items() if sort in WITHIN[s] and v not in self.loose]

    def numeric_vars(self) -> list[str]:
        return [v for v, s in self.bound.items() if s in NUMERIC and v not in self.loose]

    def list_vars(self) -> list[str]:
        return [v for v, s in self.bound.items() if s in LISTS and v not in self.loose]


@dataclass
class ProcSpec:
    name: str
    params: list[tuple[str, str]]  # (variable, sort)
    atomic: bool = False
    rules: list[str] = field(default_factory=list)
    recursive: str | None = None  # "walk" (down a list) or "down" (an integer to 0)

    def head(self) -> str:
        if not self.params:
            return self.name
        return f"{self.name}({', '.join(f'{v}: {_type_text(s)}' for v, s in self.params)})"


def _type_text(sort: str) -> str:
    return TYPE_TEXT.get(sort, sort)


# ---------------------------------------------------------------- the generator


class Generator:
    """One program and its script, from one ``random.Random``."""

    def __init__(
        self, rng: random.Random, steps: int = 300, without: frozenset[str] = frozenset()
    ) -> None:
        self.rng = rng
        self.n_steps = steps
        self.without = without
        self.safe = False  # writing a while condition, with "cond_errors" left out
        self.features: Counter = Counter()
        r = rng.random()
        self.plain = r < 0.35
        self.float_ok = rng.random() < 0.5
        pool = ["a", "b", "c", "d", "e"]
        self.blocks = sorted(rng.sample(pool, rng.randint(2, 4)))
        self.tables = ["t1", "t2", "t3"][: rng.randint(2, 3)]
        self.arms = ["left", "right"]
        self.lvl_hi = rng.randint(2, 4)
        self.jobs = ["j1", "j2", "j3"][: rng.randint(1, 3)]
        self.percepts: dict[str, list[str]] = {}
        self.beliefs: dict[str, list[str]] = {}
        self.actions: dict[str, list[str]] = {}
        self.static: dict[str, list[str]] = {}
        self.rels: list[RelSpec] = []
        self.procs: list[ProcSpec] = []
        self.task_decls: list[tuple[str, str]] = []
        self.resource_sorts: list[str] = []

    # ------------------------------------------------------------ helpers

    def pick(self, weighted: list[tuple[float, object]]) -> object:
        total = sum(w for w, _ in weighted)
        x = self.rng.random() * total
        for w, item in weighted:
            x -= w
            if x < 0:
                return item
        return weighted[-1][1]

    def chance(self, p: float) -> bool:
        return self.rng.random() < p

    def note(self, *features: str) -> None:
        self.features.update(features)

    def consts(self, sort: str) -> list[str]:
        """Constants of a sort (those the checker will take for its type)."""
        if sort == "blk":
            return list(self.blocks)
        if sort == "tbl":
            return list(self.tables)
        if sort == "arm":
            return list(self.arms)
        if sort == "place":
            return self.blocks + self.tables
        if sort == "lvl":
            return [str(i) for i in range(self.lvl_hi + 1)]
        if sort == "int":
            return ["0", "1", "2", "3", "-1", "5"]
        if sort == "num":
            return ["0", "1", "2", "3"] + (["1.0", "2.5", "0.5", "-1.5"] if self.float_ok else [])
        if sort == "atom":
            return self.jobs + ["x", self.blocks[0]]
        if sort == "lblk":
            b = self.blocks
            return [
                "[]",
                f"[{b[0]}]",
                f"[{b[0]}, {b[1]}]",
                f"[{b[1]}, {b[0]}]",
                "[" + ", ".join(b) + "]",
            ]
        if sort == "lint":
            return ["[]", "[1]", "[1, 2]", "[3, 0, 1]", "[2, 2]"]
        terms = ["x", "1", "f(a)", "[a, b]", '"txt"', "g(1, x)", self.blocks[0]]
        return terms + (["1.0", "f(2.5)"] if self.float_ok else [])

    def const(self, sort: str) -> str:
        return self.rng.choice(self.consts(sort))

    def inexact(self, seconds: list[str]) -> list[str]:
        """Durations with no exact binary form (0.1 s), unless left out."""
        return [] if "inexact_times" in self.without else seconds

    def sort_ok(self, sorts: list[str]) -> bool:
        """Whether a percept, belief or parameter of these sorts may be
        declared (a float-free program declares none that lets a float in)."""
        return self.float_ok or not any(s in FLOATY for s in sorts)

    # ------------------------------------------------------------ the world

    def choose_world(self) -> None:
        rng = self.rng
        names = [n for n, s in PERCEPTS.items() if self.sort_ok(s)]
        for name in rng.sample(names, rng.randint(2, min(6, len(names)))):
            self.percepts[name] = PERCEPTS[name]
        if "p" not in self.percepts and self.chance(0.5):
            self.percepts["p"] = PERCEPTS["p"]
        names = [n for n, s in BELIEFS.items() if self.sort_ok(s)]
        for name in rng.sample(names, rng.randint(0 if self.plain else 1, min(3, len(names)))):
            self.beliefs[name] = BELIEFS[name]
        names = list(ACTIONS)
        for name in rng.sample(names, rng.randint(2, 5)):
            self.actions[name] = ACTIONS[name]
        if "beep" not in self.actions:
            self.actions["beep"] = []
        for name in STATIC:
            if self.chance(0.35):
                self.static[name] = STATIC[name]
        self.choose_relations()

    def rel_library(self) -> list[RelSpec]:
        has = set(self.percepts) | set(self.beliefs) | set(self.static)
        b0 = self.blocks[0]
        lib = [
            RelSpec(
                "path",
                ("lvl", "lvl"),
                ("path(X, Y) <= s(X, Y)", "path(X, Z) <= s(X, Y) & path(Y, Z)"),
                frozenset({"s"}),
                features=("rel_recursive",),
            ),
            RelSpec(
                "above",
                ("blk", "place"),
                ("above(X, Y) <= on(X, Y)", "above(X, Z) <= on(X, Y) & above(Y, Z)"),
                frozenset({"on"}),
                features=("rel_recursive",),
            ),
            RelSpec(
                "clear", ("place",), ("clear(P) <= place(P) & not on(_, P)",), frozenset({"on"})
            ),
            RelSpec(
                "tower",
                ("lblk",),
                (
                    "tower([B]) <= on(B, T) & tbl(T)",
                    "tower([B1, B2 | Bs]) <= on(B1, B2) & tower([B2 | Bs])",
                ),
                frozenset({"on"}),
                features=("rel_recursive", "rel_list_recursive"),
            ),
            RelSpec(
                "sumlist",
                ("lint", "int"),
                ("sumlist([], 0)", "sumlist([H | T], S) <= sumlist(T, S1) & S is S1 + H"),
                bound=frozenset({0}),
                features=("rel_recursive", "rel_list_recursive"),
            ),
            RelSpec(
                "lastof",
                ("lint", "int"),
                ("lastof([X], X) <= true", "lastof([_ | T], X) <= lastof(T, X)"),
                bound=frozenset({0}),
                features=("rel_recursive", "rel_list_recursive"),
            ),
            RelSpec(
                "mylen",
                ("lblk", "int"),
                ("mylen([], 0)", "mylen([_ | T], N) <= mylen(T, M) & N is M + 1"),
                bound=frozenset({0}),
                features=("rel_recursive", "rel_list_recursive"),
            ),
            RelSpec("twice", ("int", "int"), ("twice(X, Y) <= Y is X * 2",)),
            RelSpec(
                "cost",
                ("blk", "int"),
                tuple(f"cost({b}, {i + 1})" for i, b in enumerate(self.blocks))
                + (f"cost({b0}, 7)",),
                features=("rel_facts",),
            ),
            RelSpec(
                "free",
                ("arm",),
                ("free(A) <= arm(A) & not holding(A, _)",),
                frozenset({"holding"}),
            ),
            RelSpec(
                "allon",
                ("tbl",),
                (f"allon(T) <= tbl(T) & forall(on(X, T) => X \\= {b0})",),
                frozenset({"on"}),
            ),
            RelSpec(
                "reach",
                ("arm", "tbl"),
                ("reach(A, T) <= reaches(A, T)", "reach(A, T) <= arm(A) & tbl(T) & A = right"),
                frozenset({"reaches"}),
            ),
            RelSpec(
                "dist",
                ("lvl", "lvl", "int"),
                (
                    "dist(X, X, 0) <= lvl(X)",
                    "dist(X, Z, N) <= s(X, Y) & dist(Y, Z, M) & N is M + 1",
                ),
                frozenset({"s"}),
                features=("rel_recursive",),
            ),
            RelSpec(
                "pairsum",
                ("int", "int", "int"),
                ("pairsum(X, Y, Z) <= p(X) & p(Y) & X < Y & Z is X + Y",),
                frozenset({"p"}),
            ),
            RelSpec(
                "heavy",
                ("blk",),
                ("heavy(B) <= weight(B, W) & W > 1", "heavy(B) <= seen(B)"),
                frozenset({"weight", "seen"}),
            ),
        ]
        clauses = [
            c for c, need in (("has(X) <= p(X)", "p"), ("has(X) <= b(X)", "b")) if need in has
        ]
        if clauses:
            lib.append(RelSpec("has", ("int",), (*clauses, "has(9)"), features=("rel_facts",)))
        big = [
            c
            for c, need in (("big(X) <= p(X) & X > 2", "p"), ("big(X) <= val(X) & X >= 1.0", "val"))
            if need in has
        ]
        if big and self.float_ok:
            lib.append(RelSpec("big", ("num",), tuple(big), floaty=True))
        lib += [
            RelSpec(  # an error in a later clause: a guard that needs one answer never meets it
                "risky",
                ("int",),
                ("risky(X) <= p(X)", "risky(Y) <= q & Y is Y + 1"),
                frozenset({"p", "q"}),
                features=("rel_clauses", "rel_late_error"),
            ),
            RelSpec(  # more answers than a table keeps
                "many",
                ("lvl", "lvl", "lvl", "lvl"),
                ("many(A, B, C, D) <= lvl(A) & lvl(B) & lvl(C) & lvl(D) & not s(A, B)",),
                frozenset({"s"}),
                features=("rel_many",),
            ),
        ]
        if self.chance(0.05) and "endless" not in self.without:  # (each costs a deep recursion)
            lib += [
                RelSpec(  # a recursion without end: the task ends with an error
                    "spin",
                    ("int",),
                    ("spin(X) <= q & spin(X)",),
                    frozenset({"q"}),
                    features=("rel_endless",),
                ),
                RelSpec(  # a left recursion
                    "lr",
                    ("lvl", "lvl"),
                    ("lr(X, Y) <= lr(X, Z) & s(Z, Y)", "lr(X, Y) <= s(X, Y)"),
                    frozenset({"s"}),
                    features=("rel_endless", "rel_left_recursive"),
                ),
            ]
        return [r for r in lib if r.needs <= has and (self.float_ok or not r.floaty)]

    def choose_relations(self) -> None:
        if self.chance(0.15):  # (what the late error needs)
            self.percepts.setdefault("p", PERCEPTS["p"])
            self.percepts.setdefault("q", PERCEPTS["q"])
        lib = self.rel_library()
        n = self.rng.randint(1 if self.plain else 0, min(5, len(lib)))
        self.rels = self.rng.sample(lib, n)
        risky = [r for r in lib if r.name == "risky" and r not in self.rels]
        if risky and self.chance(0.3):
            self.rels.append(risky[0])
        if any(r.name == "above" for r in self.rels) and self.chance(0.5):
            self.rels.append(
                RelSpec(
                    "ordered",
                    ("lblk",),
                    (
                        "ordered([])",
                        "ordered([_]) <= true",
                        "ordered([X, Y | T]) <= above(X, Y) & ordered([Y | T])",
                    ),
                    bound=frozenset({0}),
                    features=("rel_recursive", "rel_list_recursive"),
                )
            )

    # ------------------------------------------------------------ arguments

    def arg(self, sc: Scope, sort: str, fresh: list, anon: bool = True) -> str:
        """An argument of a call in a guard: a bound variable, a constant, a
        fresh variable (bound once the call has a proof) or ``_``."""
        known = sc.ground_vars(sort)
        choice = self.pick(
            [
                (3 if known else 0, "var"),
                (2, "const"),
                (3, "fresh"),
                (1 if anon else 0, "anon"),
                (0.05 if sc.bound else 0, "any"),
            ]
        )
        if choice == "var":
            return self.rng.choice(known)
        if choice == "const":
            return self.const(sort)
        if choice == "anon":
            return "_"
        if sort in LISTS and self.chance(0.3):  # a list cell as the pattern
            head, tail = sc.fresh(), sc.fresh()
            fresh += [(head, LISTS[sort]), (tail, sort)]
            self.note("list_cons")
            return f"[{head} | {tail}]"
        if choice == "any":  # a variable of another sort: a test that may fail
            return self.rng.choice(list(sc.bound))
        name = sc.fresh()
        fresh.append((name, sort))
        return name

    def value(self, sc: Scope, sort: str) -> str:
        """A ground argument of an action, a call or an update."""
        known = sc.ground_vars(sort)
        if known and self.chance(0.6):
            return self.rng.choice(known)
        if (
            sc.loose and self.chance(0.01) and "loose" not in self.without
        ):  # maybe not ground: a runtime error
            self.note("err_nonground")
            return self.rng.choice(sorted(sc.loose))
        return self.const(sort)

    @staticmethod
    def bind(sc: Scope, fresh: list) -> None:
        for name, sort in fresh:
            sc.bound[name] = sort

    @staticmethod
    def call_text(name: str, args: list[str]) -> str:
        return f"{name}({', '.join(args)})" if args else name

    # ------------------------------------------------------------ literals

    def lit_fact(self, sc: Scope) -> str | None:
        sigs = (
            [(n, s, "percept") for n, s in self.percepts.items()]
            + [(n, s, "belief") for n, s in self.beliefs.items()]
            + [(n, s, "static") for n, s in self.static.items()]
        )
        if not sigs:
            return None
        name, sorts, kind = self.rng.choice(sigs)
        fresh: list = []
        args = [self.arg(sc, s, fresh) for s in sorts]
        self.bind(sc, fresh)
        self.note(f"call_{kind}")
        return self.call_text(name, args)

    def lit_rel(self, sc: Scope) -> str | None:
        if not self.rels:
            return None
        rels = [r for r in self.rels if not (self.safe and r.name == "twice")]
        if not rels:
            return None
        rel = self.rng.choice(rels)
        fresh: list = []
        args = []
        ground = 0
        for i, sort in enumerate(rel.sorts):
            if i in rel.bound:
                known = sc.ground_vars(sort)
                text = self.rng.choice(known) if known and self.chance(0.6) else self.const(sort)
            else:
                text = self.arg(sc, sort, fresh)
            ground += text[0] != "_" and not any(text == f for f, _ in fresh)
            args.append(text)
        self.bind(sc, fresh)
        mode = "ground" if ground == len(args) else "unbound" if ground == 0 else "partial"
        self.note("rel_call", f"rel_{mode}", *rel.features)
        return self.call_text(rel.name, args)

    def lit_type(self, sc: Scope) -> str | None:
        if sc.bound and self.chance(0.5):
            var = self.rng.choice(list(sc.bound))
            name = self.rng.choice(list(FINITE) + ["int", "num", "atom", "term"])
            self.note("type_test")
            return f"{name}({var})"
        if self.chance(0.1) and not self.safe:  # int has no end: enumerating it is an error
            self.note("err_enum")
            return f"int({sc.fresh()})"
        sort = self.rng.choice(FINITE)
        var = sc.fresh()
        sc.bound[var] = sort
        self.note("type_enum")
        return f"{sort}({var})"

    def term_of(self, sc: Scope) -> tuple[str, str]:
        """A term made of bound variables and constants, and its sort."""
        kind = self.pick([(3, "const"), (2, "var"), (1, "compound"), (1, "list"), (1, "cons")])
        known = [v for v in sc.bound if v not in sc.loose]
        if kind == "var" and known:
            v = self.rng.choice(known)
            return v, sc.bound[v]
        if kind == "compound":
            inner = self.rng.choice(known) if known else self.const("atom")
            return f"f({inner}, {self.const('atom')})", "term"
        if kind == "list":
            blks = sc.ground_vars("blk")
            items = [
                self.rng.choice(blks) if blks and self.chance(0.5) else self.const("blk")
                for _ in range(self.rng.randint(0, 3))
            ]
            return "[" + ", ".join(items) + "]", "lblk"
        if kind == "cons":
            lists = sc.ground_vars("lblk")
            if lists:
                return f"[{self.const('blk')} | {self.rng.choice(lists)}]", "lblk"
        sort = self.rng.choice(
            ["blk", "int", "atom", "lint", "term"] + (["num"] if self.float_ok else [])
        )
        return self.const(sort), sort

    def lit_eq(self, sc: Scope) -> str | None:
        lists = sc.list_vars()
        loose = 0 if "loose" in self.without else 0.3
        mode = self.pick([(3, "bind"), (2, "test"), (2 if lists else 0, "cons"), (loose, "loose")])
        if mode == "cons":
            lst = self.rng.choice(lists)
            elem = LISTS[sc.bound[lst]]
            head, tail = sc.fresh(), sc.fresh()
            self.note("list_cons")
            if self.chance(0.3):
                second = sc.fresh()
                sc.bound.update({head: elem, second: elem, tail: sc.bound[lst]})
                return f"{lst} = [{head}, {second} | {tail}]"
            sc.bound.update({head: elem, tail: sc.bound[lst]})
            return f"{lst} = [{head} | {tail}]"
        if mode == "test" and sc.bound:
            var = self.rng.choice(list(sc.bound))
            sort = sc.bound[var]
            self.note("eq_test")
            return f"{var} = {self.const(sort if sort in WITHIN else 'term')}"
        if mode == "loose":
            var, inner = sc.fresh(), sc.fresh()
            sc.bound[var] = "term"
            sc.loose.add(var)
            self.note("eq_loose")
            return f"{var} = f({inner})"
        text, sort = self.term_of(sc)
        var = sc.fresh()
        sc.bound[var] = sort
        self.note("eq_bind")
        return f"{var} = {text}"

    def lit_neq(self, sc: Scope) -> str | None:
        self.note("neq")
        if sc.bound and self.chance(0.7):
            var = self.rng.choice(list(sc.bound))
            others = [v for v in sc.bound if v != var]
            if others and self.chance(0.4):
                return f"{var} \\= {self.rng.choice(others)}"
            return f"{var} \\= {self.const(sc.bound[var])}"
        text, _ = self.term_of(sc)
        return f"{text} \\= {self.const('atom')}"

    def expr(self, sc: Scope, depth: int = 0) -> str:
        """An arithmetic expression over the numeric variables and numbers."""
        nums = sc.numeric_vars()
        if depth >= 2 or self.chance(0.45):
            leaf = self.pick(
                [
                    (3 if nums else 0, "var"),
                    (2, "num"),
                    (0.08 if sc.bound and not self.safe else 0, "bad"),
                ]
            )
            if leaf == "var":
                return self.rng.choice(nums)
            if leaf == "bad":  # arithmetic on an atom, a list...: a runtime error
                self.note("err_arith")
                return self.rng.choice(list(sc.bound))
            ints = ["0", "1", "2", "3", "-1", "4"]
            return self.rng.choice(ints + (["1.0", "0.5", "2.5"] if self.float_ok else []))
        ops = ["+", "-", "*", "abs", "min", "max", "neg"]
        if not self.safe:  # (these may divide by zero, or take a negative root)
            ops += ["//", "mod"] + (["/", "sqrt"] if self.float_ok else [])
        op = self.rng.choice(ops)
        self.note(f"op_{op}")
        a = self.expr(sc, depth + 1)
        if op in ("abs", "sqrt"):
            return f"{op}({a})"
        if op == "neg":
            return f"-({a})"
        b = self.expr(sc, depth + 1)
        if op in ("min", "max"):
            return f"{op}({a}, {b})"
        return f"({a} {op} {b})"

    def lit_is(self, sc: Scope) -> str | None:
        expr = self.expr(sc)
        if sc.numeric_vars() and self.chance(0.25):  # a bound left side: a test
            self.note("is_test")
            return f"{self.rng.choice(sc.numeric_vars())} is {expr}"
        var = sc.fresh()
        sc.bound[var] = "num" if self.float_ok else "int"
        self.note("is")
        return f"{var} is {expr}"

    def lit_compare(self, sc: Scope) -> str | None:
        op = self.rng.choice(["<", ">", "=<", ">=", "=:=", "=\\="])
        self.note(f"cmp_{op}")
        left = self.expr(sc, 1)
        right = self.expr(sc, 1)
        return f"{left} {op} {right}"

    def lit_not(self, sc: Scope) -> str | None:
        inner = sc.copy()
        before = set(inner.bound)
        first = self.literal(inner, simple=True)
        if first is None:
            return None
        if self.chance(0.35):
            second = self.literal(inner, simple=True)
            if second is not None:
                self.note("not_conj")
                text = f"not ({first} & {second})"
            else:
                text = f"not ({first})"
        else:
            text = f"not {first}" if _bare(first) else f"not ({first})"
        if set(inner.bound) - before:
            self.note("not_local")
        self.note("not")
        return text

    def lit_forall(self, sc: Scope) -> str | None:
        inner = sc.copy()
        cond = (
            self.lit_fact(inner)
            if self.chance(0.7)
            else self.lit_rel(inner) or self.lit_fact(inner)
        )
        if cond is None:
            return None
        then = None
        for _ in range(3):
            then = self.literal(inner, simple=True)
            if then is not None:
                break
        if then is None:
            return None
        self.note("forall")
        return f"forall ({cond} => {then})"

    def lit_member(self, sc: Scope) -> str | None:
        lists = sc.list_vars()
        lst = self.rng.choice(lists) if lists and self.chance(0.7) else None
        sort = sc.bound[lst] if lst else self.rng.choice(["lblk", "lint"])
        lst = lst or self.const(sort)
        self.note("member")
        known = sc.ground_vars(LISTS[sort])
        if known and self.chance(0.3):
            return f"member({self.rng.choice(known)}, {lst})"
        var = sc.fresh()
        sc.bound[var] = LISTS[sort]
        return f"member({var}, {lst})"

    def lit_append(self, sc: Scope) -> str | None:
        lists = sc.list_vars()
        self.note("append")
        mode = self.pick([(3, "split"), (2, "join"), (0 if self.safe else 0.5, "bad")])
        if mode == "bad":
            self.note("err_append")
            a, b, c = sc.fresh(), sc.fresh(), sc.fresh()
            return f"append({a}, {b}, {c})"
        lst = self.rng.choice(lists) if lists and self.chance(0.7) else None
        sort = sc.bound[lst] if lst else self.rng.choice(["lblk", "lint"])
        lst = lst or self.const(sort)
        if mode == "split":
            a, b = sc.fresh(), sc.fresh()
            sc.bound.update({a: sort, b: sort})
            return f"append({a}, {b}, {lst})"
        other = self.const(sort)
        var = sc.fresh()
        sc.bound[var] = sort
        return f"append({lst}, {other}, {var})"

    def lit_length(self, sc: Scope) -> str | None:
        lists = sc.list_vars()
        self.note("length")
        if self.chance(0.1) and "loose" not in self.without:  # a list of fresh variables
            var = sc.fresh()
            sc.bound[var] = "lblk"
            sc.loose.add(var)
            return f"length({var}, {self.rng.randint(0, 2)})"
        lst = (
            self.rng.choice(lists)
            if lists and self.chance(0.7)
            else self.const(self.rng.choice(["lblk", "lint"]))
        )
        known = sc.ground_vars("int")
        if known and self.chance(0.3):
            return f"length({lst}, {self.rng.choice(known)})"
        var = sc.fresh()
        sc.bound[var] = "int"
        return f"length({lst}, {var})"

    def lit_task(self, sc: Scope) -> str | None:
        self.note("task")
        names = [n for n, _ in self.task_decls] + list(STARTED_NAMES)
        mode = self.pick([(2, "named"), (1, "any")])
        if mode == "named":
            return f"task({self.rng.choice(names)}, _)"
        var = sc.fresh()
        sc.bound[var] = "atom"
        if self.chance(0.4):
            call = sc.fresh()
            sc.bound[call] = "term"
            return f"task({var}, {call})"
        return f"task({var}, _)"

    def lit_now(self, sc: Scope) -> str | None:
        self.note("now")
        var = sc.fresh()
        sc.bound[var] = "num"
        op = self.rng.choice(["<", ">", ">=", "=<"])
        bound = self.rng.choice(["1", "5", "10", "20", "40"])
        return f"now({var}) & {var} {op} {bound}"

    def literal(self, sc: Scope, simple: bool = False) -> str | None:
        """One literal of a guard (``simple``: no ``not`` or ``forall``, as
        the inside of one)."""
        kinds = [
            (6, self.lit_fact),
            ((4 if self.plain else 3) if self.rels else 0, self.lit_rel),
            (1.2, self.lit_type),
            (1.2, self.lit_eq),
            (0.8, self.lit_neq),
            (1.5 if sc.numeric_vars() else 0.3, self.lit_is),
            (2.5 if sc.numeric_vars() else 0.2, self.lit_compare),
            (0.7, self.lit_member),
            (0.4, self.lit_append),
            (0.4, self.lit_length),
            (0.4, self.lit_task),
            (0 if simple else 0.25, self.lit_now),
        ]
        if not simple:
            kinds += [(1.5, self.lit_not), (0.5, self.lit_forall)]
        for _ in range(4):
            made = self.pick(kinds)(sc)
            if made is not None:
                return made
        return None

    def guard(self, sc: Scope, most: int = 3) -> str:
        """A conjunction of literals; the first most often reads percepts or
        beliefs (so that the guard changes with them, and binds variables
        for the rest)."""
        parts = []
        first = self.pick([(70, self.lit_fact), (15, self.lit_rel), (10, self.lit_not), (5, None)])
        lit = first(sc) if first is not None else None
        if lit is not None:
            parts.append(lit)
        low = 0 if parts else 1
        for _ in range(self.rng.randint(low, max(low, most - 1))):
            lit = self.literal(sc)
            if lit is not None:
                parts.append(lit)
        return " & ".join(parts) if parts else "true"

    # ------------------------------------------------------------ actions and updates

    def prims(self, sc: Scope) -> str:
        names = list(self.actions)
        calls = []
        n = self.pick([(6, 1), (3, 2), (1, 3)])
        if n > 1:
            self.note("prims_several")
        for _ in range(n):
            name = self.rng.choice(names)
            calls.append(self.call_text(name, [self.value(sc, s) for s in self.actions[name]]))
        self.note("prims")
        return ", ".join(calls)

    def proc_call(self, sc: Scope, callee: ProcSpec) -> str:
        return self.call_text(callee.name, [self.value(sc, s) for _, s in callee.params])

    def timed(self, sc: Scope) -> str:
        steps = []
        n = self.rng.randint(1, 3)
        ends = self.chance(0.4)
        durations = (
            ["0.5", "1", "1.5", "2", "0.25", *self.inexact(["0.1", "0.3"])]
            if self.float_ok
            else ["1", "2", "3"]
        )
        for i in range(n):
            group = [self.prims_one(sc) for _ in range(self.pick([(3, 1), (1, 2)]))]
            text = group[0] if len(group) == 1 else f"({', '.join(group)})"
            if i == n - 1 and ends:
                steps.append(text)
            else:
                d = "0" if self.chance(0.04) else self.rng.choice(durations)
                steps.append(f"{text} : {d}")
        self.note("timed_end" if ends else "timed_repeat")
        return "[" + ", ".join(steps) + "]"

    def prims_one(self, sc: Scope) -> str:
        name = self.rng.choice(list(self.actions))
        return self.call_text(name, [self.value(sc, s) for s in self.actions[name]])

    def updates(self, sc: Scope, proc: ProcSpec) -> list[str]:
        """The updates of a rule of ``proc``. A task it starts runs a
        procedure below ``proc`` (a task that starts its own procedure again
        and again never lets an instant end)."""
        out = []
        below = self.procs[self.procs.index(proc) + 1 :]
        for _ in range(self.pick([(5, 1), (3, 2), (1, 3)])):
            kinds = [(3 if self.beliefs else 0, "remember"), (2 if self.beliefs else 0, "forget")]
            kinds += [(1 if below else 0, "start_task"), (0.7, "kill_task"), (0.7, "log")]
            kind = self.pick(kinds)
            self.note(kind)
            if kind == "remember":
                name = self.rng.choice(list(self.beliefs))
                args = [self.value(sc, s) for s in self.beliefs[name]]
                out.append(f"remember({self.call_text(name, args)})")
            elif kind == "forget":
                name = self.rng.choice(list(self.beliefs))
                args = []
                for s in self.beliefs[name]:
                    args.append(self.pick([(3, "_"), (1, sc.fresh()), (2, self.value(sc, s))]))
                out.append(f"forget({self.call_text(name, args)})")
            elif kind == "start_task":
                name = self.rng.choice(list(STARTED_NAMES) + [n for n, _ in self.task_decls][:1])
                callee = self.rng.choice(below)
                out.append(f"start_task({name}, {self.proc_call(sc, callee)})")
            elif kind == "kill_task":
                names = list(STARTED_NAMES) + [n for n, _ in self.task_decls]
                out.append(f"kill_task({self.rng.choice(names)})")
            else:
                text, _ = self.term_of(sc)
                out.append(f"log({text})")
        return out

    # ------------------------------------------------------------ rules

    def rule(self, proc: ProcSpec, index: int, last: bool) -> str:
        rng = self.rng
        sc = Scope([0], dict(proc.params))
        if last and self.chance(0.9):
            guard = "true"
            self.note("guard_true")
        elif index == 0 and proc.atomic and self.chance(0.6):
            guard = self.guard(sc, 2)
            self.note("atomic_goal_first")
            return f"{guard} ~> ()"
        else:
            guard = self.guard(sc)
        extra = ""
        if not self.plain:
            form = self.pick(
                [
                    (55, ""),
                    (10, "or"),
                    (10, "commit"),
                    (8, "min"),
                    (5, "or_min"),
                    (5, "commit_min"),
                    (3, "or_only_min"),
                    (4, "commit_only_min"),
                ]
            )
            cond = lambda: self.condition(sc)  # noqa: E731
            if form in ("or", "or_min"):
                extra += f" or_while {cond()}"
                self.note("or_while")
            elif form in ("commit", "commit_min"):
                extra += f" commit_while {cond()}"
                self.note("commit_while")
            elif form == "or_only_min":  # G or_while min_time T: the same as G min_time T
                extra += " or_while"
                self.note("or_while_min_time")
            elif form == "commit_only_min":  # G commit_while min_time T: committed for T
                extra += " commit_while"
                self.note("commit_while_min_time")
            if form.endswith("min"):
                extra += f" min_time {self.min_time(sc)}"
                kind = {"min": "min_time_alone", "or_min": "min_time_or_while"}
                self.note("min_time", kind.get(form, "min_time_commit_while"))
        callees = [p for p in self.procs if self.callable(proc, p)]
        weights = [(15, "none"), (45, "prims"), (30 if callees else 0, "call")]
        if not self.plain:
            weights.append((14, "timed"))
        kind = self.pick(weights)
        if kind == "none":
            action = "()"
            self.note("no_action")
        elif kind == "prims":
            action = self.prims(sc)
        elif kind == "timed":
            action = self.timed(sc)
        else:
            callee = rng.choice(callees)
            action = self.proc_call(sc, callee)
            self.note("proc_call")
            if callee.atomic:
                self.note("atomic_call")
                if proc.atomic or self.reaches_atomic(proc):
                    self.note("atomic_nested")
        text = f"{guard}{extra} ~> {action}"
        if not self.plain and self.chance(0.3):
            text += " ++ " + ", ".join(self.updates(sc, proc))
            self.note("updates")
        return text

    def condition(self, sc: Scope) -> str:
        """An ``or_while`` or ``commit_while`` condition: it binds nothing (a
        copy of the scope); with "cond_errors" left out, it cannot raise."""
        self.safe = "cond_errors" in self.without
        try:
            return self.guard(sc.copy(), 2)
        finally:
            self.safe = False

    def min_time(self, sc: Scope) -> str:
        nums = sc.numeric_vars()
        if nums and self.chance(0.1):
            self.note("min_time_expr")
            return f"{self.rng.choice(nums)} + 1"
        return self.rng.choice(
            ["0.5", "1", "1.5", "2", "3", *self.inexact(["0.7"])]
            if self.float_ok
            else ["1", "2", "3"]
        )

    def callable(self, caller: ProcSpec, callee: ProcSpec) -> bool:
        """Calls go down the list of procedures (so no call loops back),
        except a recursive procedure's calls of itself, which it writes."""
        return self.procs.index(callee) > self.procs.index(caller)

    def reaches_atomic(self, proc: ProcSpec) -> bool:
        """Whether an atomic procedure can be above ``proc`` on a stack."""
        i = self.procs.index(proc)
        return any(p.atomic for p in self.procs[:i])

    # ------------------------------------------------------------ procedures

    def param_sorts(self, atomic: bool) -> list[str]:
        if atomic:
            sorts = self.rng.choice(
                [["arm", "tbl"], ["arm"], ["tbl"], ["arm", "place"], ["place"], ["arm", "int"]]
            )
        else:
            n = self.pick([(3, 0), (3, 1), (1, 2)])
            pool = ["blk", "tbl", "arm", "place", "lvl", "int", "atom", "lblk"] + (
                ["num", "term"] if self.float_ok else []
            )
            sorts = [self.rng.choice(pool) for _ in range(n)]
        return sorts

    def make_procs(self) -> None:
        rng = self.rng
        n = rng.randint(1, 4)
        letters = {
            "blk": "B",
            "tbl": "T",
            "arm": "A",
            "place": "P",
            "lvl": "L",
            "int": "N",
            "num": "X",
            "atom": "J",
            "lblk": "Bs",
            "lint": "Ns",
            "term": "Y",
        }
        for i in range(n):
            atomic = not self.plain and i > 0 and self.chance(0.4)
            sorts = self.param_sorts(atomic)
            params = []
            for k, sort in enumerate(sorts):
                params.append((f"{letters[sort]}{k}", sort))
            self.procs.append(ProcSpec(f"p{i}", params, atomic))
            if atomic:
                self.note("atomic")
        if rng.random() < 0.35:
            self.procs.append(ProcSpec("walk", [("Bs", "lblk")], recursive="walk"))
        if rng.random() < 0.3:
            self.procs.append(ProcSpec("down", [("N", "int")], recursive="down"))
        if not self.plain and rng.random() < 0.3:  # workers competing for arms and tables
            self.procs.insert(1, ProcSpec("worker", [("J", "atom")], recursive="worker"))
            self.procs.insert(2, ProcSpec("hold", [("A", "arm"), ("T", "tbl")], atomic=True))
            self.percepts.setdefault("job", PERCEPTS["job"])
            self.actions.setdefault("work", ACTIONS["work"])
            self.note("atomic", "workers")
        if not self.plain and rng.random() < 0.15:  # an atomic call inside another
            self.procs.insert(1, ProcSpec("outer", [("A", "arm"), ("T", "tbl")], atomic=True))
            self.procs.append(ProcSpec("inner", [("A", "arm")], atomic=True))
            self.note("atomic", "atomic_nested_proc")
        if not self.plain and any(p.atomic for p in self.procs) or self.chance(0.1):
            self.resource_sorts = ["arm", "tbl"] if self.chance(0.8) else ["arm"]
            self.note("resource_decl")

    def fill_procs(self) -> None:
        for proc in self.procs:
            if proc.recursive == "walk":
                proc.rules = self.walk_rules(proc)
            elif proc.recursive == "down":
                proc.rules = self.down_rules(proc)
            elif proc.recursive == "worker":
                proc.rules = self.worker_rules(proc)
            elif proc.name == "outer":
                proc.rules = self.outer_rules(proc)
            elif proc.name == "inner":
                proc.rules = self.inner_rules(proc)
            else:
                n = self.rng.randint(1, 6)
                proc.rules = [self.rule(proc, i, i == n - 1) for i in range(n)]
                if self.chance(0.2 if self.plain else 0.3):
                    at = self.rng.randint(0, len(proc.rules) - 1)
                    proc.rules[at:at] = self.idiom(proc)
                if (
                    proc.atomic
                    and self.chance(0.5)
                    and "work" in self.actions
                    and [s for _, s in proc.params][:2] == ["arm", "tbl"]
                ):
                    proc.rules.insert(-1, f"true ~> work({proc.params[0][0]}, {proc.params[1][0]})")
        self.reach_every_proc()
        hold = [p for p in self.procs if p.name == "hold"]
        if hold and self.chance(0.5):
            # a task holding resources is evaluated first, but the actions it
            # starts with an earlier task take the earlier one's places
            self.percepts.setdefault("q", [])
            self.actions.setdefault("act", ACTIONS["act"])
            hold[0].rules.insert(0, "q ~> act(1), beep")
            self.procs[0].rules.insert(0, self.rng.choice(["q ~> beep, act(1)", "q ~> act(1)"]))
            self.note("shared_with_holder")

    def reach_every_proc(self) -> None:
        """Have each procedure called somewhere above it (most of the time):
        a rule that calls it, before the last rule of a caller."""
        for i, proc in enumerate(self.procs):
            if i == 0 or any(_calls(r, proc.name) for p in self.procs[:i] for r in p.rules):
                continue
            if self.chance(0.1):
                continue
            callers = [
                p for p in self.procs[:i] if not p.recursive and p.name not in ("outer", "inner")
            ]
            if not callers:
                continue
            caller = self.rng.choice(callers)
            sc = Scope([0], dict(caller.params))
            guard = self.guard(sc, 2)
            rule = f"{guard} ~> {self.proc_call(sc, proc)}"
            self.note("proc_call")
            if proc.atomic:
                self.note("atomic_call")
            at = self.rng.randint(0, max(0, len(caller.rules) - 1))
            caller.rules.insert(at, rule)

    def walk_rules(self, proc: ProcSpec) -> list[str]:
        """A procedure that calls itself down a list: it ends."""
        self.note("proc_recursive")
        b = self.rng.choice(self.blocks)
        rules = ["Bs = [] ~> ()"]
        middle = [
            f"Bs = [{b} | _] ~> beep",
            "Bs = [B | R] & on(B, _) ~> walk(R)"
            if "on" in self.percepts
            else "Bs = [_ | R] ~> walk(R)",
            "Bs = [B | _] & not seen(B) ~> mv(B, " + self.tables[0] + ")"
            if "seen" in self.beliefs and "mv" in self.actions
            else "Bs = [_, _ | R] ~> walk(R)",
            "Bs = [_ | R] ~> walk(R)",
        ]
        sc = Scope([0], dict(proc.params))
        if self.chance(0.5):
            middle.insert(self.rng.randint(0, 2), f"{self.guard(sc, 2)} ~> {self.prims(sc)}")
        self.rng.shuffle(middle)
        rules += middle
        if self.chance(0.85):
            rules.append("true ~> ()")
        return rules

    def down_rules(self, proc: ProcSpec) -> list[str]:
        """A procedure that calls itself on a smaller number, to 0."""
        self.note("proc_recursive")
        rules = ["N =< 0 ~> beep"]
        if "p" in self.percepts:
            rules.append("p(N) & N > 1 ~> act(N)" if "act" in self.actions else "p(N) ~> beep")
        rules.append("N > 0 & M is N - 1 ~> down(M)")
        if self.chance(0.3):
            rules.insert(1, "N > 0 & N mod 2 =:= 0 & M is N // 2 ~> down(M)")
        return rules

    def worker_rules(self, proc: ProcSpec) -> list[str]:
        """A worker does the job it is given with an arm at a table, in the
        atomic ``hold``: workers compete for arms and tables."""
        rules = ["job(J, A, T) ~> hold(A, T)"]
        sc = Scope([0], dict(proc.params))
        if self.chance(0.5):
            rules.insert(self.rng.randint(0, 1), self.rule(proc, 0, False))
        if self.chance(0.3):
            rules.insert(
                0,
                "job(J, A, _) & holding(A, _) ~> ()"
                if "holding" in self.percepts
                else "q ~> ()"
                if "q" in self.percepts
                else f"{self.guard(sc, 1)} ~> ()",
            )
        rules.append("true ~> ()")
        self.note("proc_call", "atomic_call")
        return rules

    def idiom(self, proc: ProcSpec) -> list[str]:
        """Rules that go together (a belief kept and dropped, a counter, a
        task started and killed): what random rules seldom make."""
        kinds = ["shared"]
        if not self.plain:
            kinds += ["toggle", "counter", "seen", "manager", "noted", "clock", "commit_error"]
        kind = self.rng.choice(kinds)
        self.note(f"idiom_{kind}")
        if kind == "shared":  # the same actions from several tasks, in some order
            self.percepts.setdefault("q", [])
            self.actions.setdefault("act", ACTIONS["act"])
            pair = ["beep", f"act({self.rng.choice(['1', '2'])})"]
            self.rng.shuffle(pair)
            return [f"{self.rng.choice(['q', 'not q'])} ~> {', '.join(pair)}"]
        if kind == "commit_error":  # a condition that raises, looked at from the next cycle on
            sc = Scope([0], dict(proc.params))
            guard = self.guard(sc, 1)
            error = self.rng.choice(
                ["int(Z1)", "length(Z1, Z2)", "(1 // 0) > 0", "append(Z1, Z2, Z3)"]
            )
            self.note("commit_while", "err_condition")
            return [f"{guard} commit_while {error} ~> {self.prims(sc)}"]
        if kind == "toggle":
            self.percepts.setdefault("q", [])
            self.beliefs.setdefault("m", [])
            return ["q & not m ~> beep ++ remember(m)", "not q & m ~> beep ++ forget(m)"]
        if kind == "counter":
            self.percepts.setdefault("p", PERCEPTS["p"])
            self.beliefs.setdefault("cnt", BELIEFS["cnt"])
            self.actions.setdefault("act", ACTIONS["act"])
            top = self.rng.choice(["2", "3", "5"])
            return [
                "not cnt(_) ~> () ++ remember(cnt(0))",
                f"cnt(N) & N < {top} & p(_) & M is N + 1 ~> act(M) ++ forget(cnt(_)), remember(cnt(M))",
                f"cnt(N) & N >= {top} & not p(_) ~> beep ++ forget(cnt(N))",
            ]
        if kind == "seen":
            self.percepts.setdefault("on", PERCEPTS["on"])
            self.beliefs.setdefault("seen", BELIEFS["seen"])
            self.actions.setdefault("mv", ACTIONS["mv"])
            return [
                "on(B, P) & not seen(B) ~> mv(B, P) ++ remember(seen(B))",
                "seen(B) & not on(B, _) ~> () ++ forget(seen(B))",
            ]
        if kind == "manager":
            below = self.procs[self.procs.index(proc) + 1 :]
            if not below:
                return []
            self.percepts.setdefault("r", [])
            callee = self.rng.choice(below)
            name = self.rng.choice(STARTED_NAMES)
            call = self.call_text(callee.name, [self.const(s) for _, s in callee.params])
            self.note("start_task", "kill_task", "updates")
            return [
                f"r & not task({name}, _) ~> beep ++ start_task({name}, {call})",
                f"not r & task({name}, _) ~> () ++ kill_task({name})",
            ]
        if kind == "clock":  # the clock is a float: now(1.0) beside p(1)
            self.percepts.setdefault("p", PERCEPTS["p"])
            self.actions.setdefault("go", ACTIONS["go"])
            self.note("float_clock", "now")
            rules = ["now(T) & p(X) & X =:= T ~> go(X), go(T)"]
            if "b" in self.beliefs and self.chance(0.5):
                rules.append(
                    "now(T) & p(X) & X =:= T & not b(T) ~> go(T) ++ remember(b(T)), remember(b(X))"
                )
            return rules
        self.percepts.setdefault("p", PERCEPTS["p"])
        self.beliefs.setdefault("b", BELIEFS["b"])
        self.actions.setdefault("act", ACTIONS["act"])
        return [
            "p(X) & not b(X) ~> act(X) ++ remember(b(X))",
            "b(X) & not p(X) ~> () ++ forget(b(X))",
        ]

    def outer_rules(self, proc: ProcSpec) -> list[str]:
        rules = []
        if "holding" in self.percepts:
            rules.append("holding(A, _) ~> ()")
            if self.chance(0.5):  # maybe another arm: the runtime says it is not held
                self.note("err_nested_resource")
                rules.append("holding(A2, B) & A2 \\= A ~> inner(A2)")
        if "q" in self.percepts:
            rules.append("q ~> inner(A)")
        rules.append("true ~> inner(A)" if self.chance(0.5) else "true ~> work(A, T)")
        if "work" not in self.actions:
            self.actions["work"] = ACTIONS["work"]
        return rules

    def inner_rules(self, proc: ProcSpec) -> list[str]:
        if "use" not in self.actions:
            self.actions["use"] = ACTIONS["use"]
        rules = []
        if "r" in self.percepts:
            rules.append("r ~> ()")
        rules.append("true ~> use(A)")
        return rules

    def make_tasks(self) -> None:
        n = self.pick([(3, 1), (3, 2), (2, 3), (1, 4)])
        roots = [p for p in self.procs if p.name not in ("inner",)]
        for i in range(n):
            if self.chance(0.65):
                proc = self.procs[0]
            else:
                proc = self.rng.choice(roots)
            if proc.atomic:
                self.note("atomic_root")
            args = [self.const(s) for _, s in proc.params]
            self.task_decls.append((TASK_NAMES[i], self.call_text(proc.name, args)))
        workers = [p for p in self.procs if p.recursive == "worker"]
        if workers:
            for job in self.jobs[: 4 - len(self.task_decls)]:
                self.task_decls.append((TASK_NAMES[len(self.task_decls)], f"worker({job})"))
        # tasks that compete: the same atomic procedure, from tasks of their own
        atomics = [p for p in self.procs if p.atomic and p.name != "inner"]
        if atomics and self.chance(0.5) and len(self.task_decls) < 4:
            proc = self.rng.choice(atomics)
            for _ in range(self.rng.randint(1, 4 - len(self.task_decls))):
                args = [self.const(s) for _, s in proc.params]
                name = TASK_NAMES[len(self.task_decls)]
                root = self.procs[0]
                if not root.params and self.chance(0.5):
                    self.task_decls.append((name, self.call_text(proc.name, args)))
                    self.note("atomic_root")
                else:
                    self.task_decls.append(
                        (name, self.call_text(root.name, [self.const(s) for _, s in root.params]))
                    )
        self.note(f"tasks_{len(self.task_decls)}")

    # ------------------------------------------------------------ the source

    def source(self) -> str:
        lines = ["# generated by tests/program_gen.py"]
        lines.append(f"type blk = {{{', '.join(self.blocks)}}}")
        lines.append(f"type tbl = {{{', '.join(self.tables)}}}")
        lines.append("type arm = {left, right}")
        lines.append("type place = blk | tbl")
        lines.append(f"type lvl = 0..{self.lvl_hi}")
        self.note("decl_enum", "decl_union", "decl_range")
        if self.resource_sorts:
            lines.append("resource " + " | ".join(self.resource_sorts))

        def decl(kind: str, sigs: dict[str, list[str]]) -> None:
            items = [self.call_text(n, [_type_text(s) for s in sorts]) for n, sorts in sigs.items()]
            if not items:
                return
            if self.chance(0.5):
                lines.append(f"{kind} {', '.join(items)}")
            else:
                lines.extend(f"{kind} {item}" for item in items)
            for sorts in sigs.values():
                for s in sorts:
                    self.note(f"decl_type_{_type_text(s).split('(')[0]}")
            self.note(f"decl_{kind}")

        decl("percept", self.percepts)
        decl("belief", self.beliefs)
        decl("action", self.actions)
        rel_sigs = {r.name: list(r.sorts) for r in self.rels}
        decl("rel", rel_sigs)
        for name in self.static:
            lines.extend(self.static_facts(name))
            self.note("static_fact")
        for name in self.beliefs:
            if self.chance(0.3):
                sorts = self.beliefs[name]
                lines.append(self.call_text(name, [self.const(s) for s in sorts]))
                self.note("initial_belief")
        for rel in self.rels:
            lines.extend(rel.clauses)
            if len(rel.clauses) > 1:
                self.note("rel_clauses")
        for proc in self.procs:
            lines.append(("atomic proc " if proc.atomic else "proc ") + proc.head() + " {")
            lines.extend(f"    {r}" for r in proc.rules)
            lines.append("}")
        for name, call in self.task_decls:
            lines.append(f"task {name} = {call}")
        return "\n".join(lines) + "\n"

    def static_facts(self, name: str) -> list[str]:
        if name == "reaches":
            pairs = [(a, t) for a in self.arms for t in self.tables]
            chosen = self.rng.sample(pairs, self.rng.randint(1, len(pairs)))
            return [f"reaches({a}, {t})" for a, t in chosen]
        if name == "weight":
            return [f"weight({b}, {self.rng.randint(0, 3)})" for b in self.blocks]
        return [f"link({i}, {i + 1})" for i in range(self.lvl_hi)]

    # ------------------------------------------------------------ the script

    def fact_pool(self) -> list[str]:
        """Every percept the script may send (acyclic where a relation
        recurses over it: ``on`` and ``s`` chains end)."""
        out: list[str] = []
        places = self.blocks + self.tables
        for name in self.percepts:
            if name in ("q", "r"):
                out.append(name)
            elif name == "p":
                out += [f"p({i})" for i in (0, 1, 2, 3, 4, -1)]
            elif name == "on":
                for i, b in enumerate(self.blocks):
                    for p in places[i + 1 :]:
                        out.append(f"on({b}, {p})")
            elif name == "s":
                for i in range(self.lvl_hi + 1):
                    for j in range(i + 1, self.lvl_hi + 1):
                        out.append(f"s({i}, {j})")
            elif name == "holding":
                out += [f"holding({a}, {b})" for a in self.arms for b in self.blocks[:3]]
            elif name == "job":
                out += [
                    f"job({j}, {a}, {t})"
                    for j in self.jobs
                    for a in self.arms
                    for t in self.tables[:2]
                ]
            elif name == "lst":
                out += [f"lst({c})" for c in self.consts("lblk")]
            elif name == "nums":
                out += [f"nums({c})" for c in self.consts("lint")]
            elif name == "val":
                twins = () if "float_twins" in self.without else ("1.0", "3.0")
                out += [f"val({v})" for v in ("0", "1", "2", "2.5", "-1.5", *twins)]
            elif name == "item":
                twins = () if "float_twins" in self.without else ("1.0",)
                out += [
                    f"item({v})" for v in ("a", "1", "f(a)", "[a, b]", '"txt"', "g(1, x)", *twins)
                ]
        return out

    def script(self) -> list[Step]:
        rng = self.rng
        pool = self.fact_pool()
        current: list[str] = []
        steps: list[Step] = []
        time = float(rng.choice([0, 0, 1, 2.5, -1.5]))  # (the first line may give any time)
        n_changes = 0
        # how the script moves time and what it sends, tilted per case
        still = rng.uniform(0.1, 0.35)
        advance = rng.uniform(0.05, 0.25)
        for i in range(self.n_steps):
            if i:
                time += self.pick(
                    [
                        (still, 0.0),
                        (0.15, 0.25),
                        (0.15, 0.5),
                        (0 if "inexact_times" in self.without else 0.1, 0.1),
                        (0.15, 1.0),
                        (0.1, 1.5),
                        (0.1, 2.0),
                        (0.05, 3.25),
                        (0.03, 7.0),
                    ]
                )
            kind = self.pick([(0.35, "percepts"), (0.45, "edit"), (advance, "advance")])
            if kind == "percepts":
                mode = self.pick([(6, "mutate"), (2, "fresh"), (1, "shuffle"), (1, "same")])
                if mode == "fresh":
                    new = rng.sample(pool, rng.randint(0, min(len(pool), 8)))
                elif mode == "shuffle":
                    new = list(current)
                    rng.shuffle(new)
                elif mode == "same":
                    new = list(current)
                else:
                    new = [f for f in current if not self.chance(0.2)]
                    for _ in range(rng.randint(0, 3)):
                        fact = rng.choice(pool)
                        if fact not in new:
                            new.insert(rng.randint(0, len(new)), fact)
                if self.chance(0.05) and new:  # a fact twice in one snapshot
                    new.append(rng.choice(new))
                steps.append(Step(time, "percepts", percepts=new))
                current = list(dict.fromkeys(new))
            elif kind == "edit":
                remove = [f for f in current if self.chance(0.25)][:3]
                if self.chance(0.15):
                    remove.append(rng.choice(pool))  # maybe absent
                add = [rng.choice(pool) for _ in range(rng.randint(0, 3))]
                steps.append(Step(time, "edit", add=add, remove=remove))
                kept = [f for f in current if f not in remove]
                current = kept + [f for f in dict.fromkeys(add) if f not in kept]
            else:
                steps.append(Step(time, "advance"))
            n_changes += 1
        return steps

    # ------------------------------------------------------------ all of it

    def case(self) -> tuple[str, list[tuple[str, str]], list[Step]]:
        self.choose_world()
        self.make_procs()
        self.make_tasks()
        self.fill_procs()
        source = self.source()
        self.note("plain" if self.plain else "general")
        self.note("float_mix" if self.float_ok else "float_free")
        return source, list(self.task_decls), self.script()


def _calls(rule: str, name: str) -> bool:
    """Whether a rule's action (or an update of it) names procedure ``name``."""
    action = rule.split("~>", 1)[1]
    return any(
        action[i + len(name) : i + len(name) + 1] in ("(", "", " ", ",")
        and (i == 0 or not (action[i - 1].isalnum() or action[i - 1] == "_"))
        for i in _find_all(action, name)
    )


def _find_all(text: str, part: str) -> list[int]:
    out, i = [], text.find(part)
    while i >= 0:
        out.append(i)
        i = text.find(part, i + 1)
    return out


def _bare(text: str) -> bool:
    """Whether a literal is one call (no operator outside its brackets), which
    ``not`` may precede without parentheses."""
    depth = 0
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif ch == " " and depth == 0:
            return False
    return text[:1].islower()


#: what ``generate`` may be told to leave out, to look past a known difference
OPTIONAL = {
    "loose": "bindings that are not ground (X = f(Y), length(L, 2))",
    "cond_errors": "while conditions that may raise (bad arithmetic, int(X), append(A, B, C))",
    "float_twins": "percepts that differ only as 1 and 1.0",
    "inexact_times": "durations and time steps with no exact binary form (0.1 s)",
    "endless": "relations that recurse without end (each costs a recursion to Python's limit)",
}


def generate(
    seed: int, steps: int = 300, attempts: int = 20, without: frozenset[str] = frozenset()
) -> Case:
    """The case of ``seed``: its first sub-seed whose program the checker
    accepts (each rejected one is counted in ``Case.rejected``); ``without``
    leaves out some of ``OPTIONAL``."""
    assert without <= set(OPTIONAL), without
    rejects: list[str] = []
    for attempt in range(attempts):
        gen = Generator(random.Random(seed * 7919 + attempt), steps, without)
        source, tasks, script = gen.case()
        try:
            program = compile_source(source, f"seed_{seed}.tr")
        except CompileError as e:
            errors = [d for d in e.diagnostics if d.severity == "error"]
            first = f"{errors[0].span}: {errors[0].message}" if errors else str(e)
            rejects.append(first)
            continue
        return Case(
            seed,
            attempt,
            source,
            tasks,
            script,
            gen.features,
            gen.plain,
            program.float_free,
            len(rejects),
            rejects,
        )
    raise RuntimeError(f"seed {seed}: {attempts} programs in a row were rejected: {rejects[-1]}")


def compile_case(case: Case) -> Program:
    return compile_source(case.source, f"{case.name}.tr")


def write_case(case: Case, directory: str | Path, note: str = "") -> tuple[Path, Path]:
    """Write ``NAME.tr`` and ``NAME.jsonl`` (the agent protocol, one update a
    line) for replay with ``trc run NAME.tr --percepts NAME.jsonl``; ``note``
    (what went wrong) goes in ``NAME.txt``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    tr = directory / f"{case.name}.tr"
    jsonl = directory / f"{case.name}.jsonl"
    tr.write_text(case.source, encoding="utf-8")
    jsonl.write_text("".join(json.dumps(s.as_json()) + "\n" for s in case.steps), encoding="utf-8")
    if note:
        (directory / f"{case.name}.txt").write_text(note + "\n", encoding="utf-8")
    return tr, jsonl
