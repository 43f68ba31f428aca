"""Fuzzing every input path (issue 25): nothing a user types or sends crashes
or hangs trlang, and every error it gives is ours.

Four fuzzers, each with a small deterministic run for CI and a long one
under ``-m slow``:

a. **mutated programs**: the programs of ``programs/`` and ``examples/``,
   their text edited (characters and tokens deleted, duplicated, swapped;
   keywords, operators, brackets, deep nesting, huge numbers and non-ASCII
   text inserted), compiled, and when they compile run a little on both
   engines, which must agree;
b. **percept lines**: JSON lines for the seeker, good ones, bad ones of every
   kind and mutated ones, through ``run_protocol``: each bad line is
   reported once at its number, bad facts once each, and the good lines give
   the output that they give alone;
c. **REPL lines**: commands, mutated commands and garbage through
   ``Repl.handle``: no exception, no Python in the output, and the REPL
   still answers afterwards;
d. **runaway programs**: endless recursion in procedures and relations,
   terms and integers that grow, tiny timers, remember/forget loops and task
   bombs: the run ends, and the task ends with our error at its place.

Every example runs under a deadline (``DEADLINE`` seconds, ``SIGALRM``) and
may add at most ``MEMORY`` bytes to the process. No failure is known: each
one found has been fixed, and its reproducer is a test of its own, with the
exact message (the tests after each fuzzer, and "the reproducers" at the end).

    pytest tests/test_fuzz.py              # CI: derandomized, about 40 s
    pytest tests/test_fuzz.py -m slow      # 3,000 random examples a fuzzer
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import resource
import signal
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trlang.errors import CompileError, TRError
from trlang.limits import MAX_LINE
from trlang.program import Program, compile_source, load_program
from trlang.repl import Repl
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol
from trlang.symbols import PERCEPT

ROOT = Path(__file__).resolve().parent.parent
#: the programs mutated: the small ones first (hypothesis shrinks towards them)
SOURCES = sorted(
    [*ROOT.glob("programs/*.tr"), *ROOT.glob("examples/**/*.tr")],
    key=lambda p: (p.stat().st_size, p.name),
)
TEXTS = {p.name: p.read_text(encoding="utf-8") for p in SOURCES}

#: seconds an example may take: compiling, a smoke run, a REPL line
DEADLINE = 5.0
#: bytes of memory an example may add to the process
MEMORY = 2 << 30

CI = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=list(HealthCheck),
)
SLOW = settings(CI, max_examples=3000, derandomize=False)

#: what our own messages never hold: Python's exception names, tracebacks,
#: the internal errors that are bugs
PYTHON = re.compile(
    r"Traceback|\b(?:Recursion|Memory|Overflow|Value|Type|Key|Index|Attribute|Assertion"
    r"|ZeroDivision|Unicode\w*|Syntax|Name|Lookup|Runtime|OS|Unbound\w*|NotImplemented)Error\b"
    r"|StopIteration|internal (?:parser )?error|<function |<object |object at 0x"
)
#: a place in a program: ``file:line:col``
PLACE = re.compile(r"^\S+\.tr:\d+:\d+: ")


class Hang(BaseException):
    """Raised by the deadline's alarm (a BaseException: no ``except
    Exception`` of the code under test keeps it)."""


def _address_space() -> int | None:
    """This process's virtual memory in bytes (Linux), or ``None``."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


@contextlib.contextmanager
def deadline(seconds: float = DEADLINE) -> Iterator[None]:
    """Raise ``Hang`` if the block takes over ``seconds``; meanwhile the
    process may grow by ``MEMORY`` bytes at most (``MemoryError`` past that),
    so that a runaway cannot take the machine's memory before the alarm.

    The alarm rings again every 50 ms until the block is left: a ``Hang``
    raised where it is swallowed (a garbage collector's callback) or in
    hypothesis's own code is raised again in the code under test."""
    active = [True]

    def ring(signum, frame) -> None:
        if active[0] and "hypothesis" not in frame.f_code.co_filename:
            raise Hang(f"over {seconds} s")

    limits = resource.getrlimit(resource.RLIMIT_AS)
    size = _address_space()
    if size is not None:
        cap = size + MEMORY
        if limits[1] != resource.RLIM_INFINITY:
            cap = min(cap, limits[1])
        if limits[0] == resource.RLIM_INFINITY or cap < limits[0]:
            resource.setrlimit(resource.RLIMIT_AS, (cap, limits[1]))
    previous = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds, 0.05)
    start = time.monotonic()
    try:
        yield
    finally:
        while True:  # (an alarm may ring while the alarm is put away)
            try:
                active[0] = False
                signal.setitimer(signal.ITIMER_REAL, 0)
                break
            except Hang:
                continue
        signal.signal(signal.SIGALRM, previous)
        resource.setrlimit(resource.RLIMIT_AS, limits)
    if time.monotonic() - start > seconds:  # (an alarm swallowed all along)
        raise Hang(f"over {seconds} s")


def pythonism(text: str) -> str | None:
    """The Python in a message meant for a user, or ``None``."""
    m = PYTHON.search(text)
    return None if m is None else m.group(0)


def settle(failure: str | None) -> None:
    """Fail with the failure's description (its reproducer)."""
    if failure is not None:
        pytest.fail(failure, pytrace=False)


def shorten(shown: str, most: int = 3000) -> str:
    if len(shown) <= most:
        return shown
    return f"{shown[: most // 2]}...({len(shown)} characters)...{shown[-most // 2 :]}"


def where(e: BaseException) -> str:
    """The innermost frame of trlang in an exception's traceback."""
    frames = [
        f
        for f in traceback.extract_tb(e.__traceback__)
        if "/trlang/" in f.filename and not f.name.startswith("<")
    ]
    if not frames:
        return ""
    f = frames[-1]
    return f" (at {f.filename[f.filename.rindex('/trlang/') + 1 :]}:{f.lineno} in {f.name})"


# ---------------------------------------------------------------- mutations

KEYWORDS = (
    "type proc atomic percept belief action rel resource task not forall true is "
    "or_while commit_while min_time mod abs min max sqrt remember forget start_task "
    "kill_task log member append length now list int float num atom string term"
).split()
OPERATORS = (
    "~> ++ <= => .. = \\= =< >= =:= =\\= < > + - * / // & | : , . ; ! ? @ $ % ^ ` ~ \\"
).split()
BRACKETS = list("()[]{}") + ["()", "[]", "{}", "[|]", "(,)", "'", '"', "#"]
NON_ASCII = [
    "é",
    "λx",
    "Ünïcødé",
    "\u00a0",
    "\u200b",
    "\ufeff",
    "\u202e",
    "\U0001d538",
    "\U0001f600",
    "\x00",
    "\x1b[31m",
    "\t",
    "\r",
    "\r\n",
    "\x0c",
    "\x85",
    "\u2028",
    "\ud800",
    "'é'",
    '"ß"',
]


def _numbers() -> list[str]:
    return [
        "9" * 4301,
        "-" + "9" * 5000,
        "9" * 400,
        "1" + "0" * 4299,
        "1e400",
        "-1e400",
        "1e-400",
        "1e308",
        "1.7976931348623157e308",
        "0." + "0" * 400 + "1",
        "9" * 400 + ".5",
        "inf",
        "nan",
        "0x10",
        "1_000",
        "00",
        "-0",
        "0.0",
        "1e",
        "1.",
        ".5",
    ]


NUMBERS = _numbers()


def nesting(kind: str, depth: int) -> str:
    """Deep nesting of one kind, ``depth`` levels."""
    if kind == "parens":
        return "(" * depth + "a" + ")" * depth
    if kind == "list":
        return "[" * depth + "]" * depth
    if kind == "compound":
        return "f(" * depth + "a" + ")" * depth
    if kind == "not":
        return "not " * depth + "true"
    if kind == "notp":
        return "not (" * depth + "true" + ")" * depth
    if kind == "arith":
        return "1 + " * depth + "1"
    if kind == "conj":
        return " & ".join(["true"] * depth)
    if kind == "open":
        return "(" * depth
    if kind == "cons":
        return "[a | " * depth + "[]" + "]" * depth
    return "[a, " * depth + "b" + "]" * depth


NESTING_KINDS = [
    "parens",
    "list",
    "compound",
    "not",
    "notp",
    "arith",
    "conj",
    "open",
    "cons",
    "items",
]

BIG = "9" * 400
HUGE = "9" * 4300
#: guards that are well formed but extreme: conjoined to a rule's guard
#: (``& G``) they often compile, and reach the compiler, the code generator
#: and the run (``Zq``: a variable no rule has)
FLAT_GUARDS = [
    f"Zq is {BIG} * 1.0",
    f"Zq is {BIG} * {BIG}",
    f"Zq is {HUGE} * {HUGE}",
    f"Zq is {HUGE} + {HUGE}",
    f"Zq = {HUGE}9",
    "Zq is 1e308 * 10 & Zq > 0",
    "Zq is -(1e308 * 10) & Zq < 0",
    "Zq is 1e308 * 10 - 1e308 * 10",
    "Zq is sqrt(-1)",
    "Zq is 1 / 0",
    "Zq is 1 mod 0",
    "Zq is 0 // 0",
    f"Zq is abs(-{BIG})",
    f"Zq is min(1, {BIG}) + 0.5",
    "Zq is 2 ** 3",
    "Zq = 'é\\u0000'",
    'Zq = "\\x00é"',
    "now(Zq) & Zq > 1e308",
    "length(Zq, 20000)",  # (100,000 items take a second an engine: a slow example)
    f"length(Zq, {BIG})",
    "length(Zq, Zn) & Zn < 0",
    "append(Zq, Zw, Zv) & 1 > 2",
    "member(Zq, Zl) & 1 > 2",
    "Zq = f(Zq)",
    "Zq = f(Zq) & Zq = Zq",
    "Zq = f(Zq, Zw) & Zw = g(Zw) & Zq \\= Zw",
    "task(Zn, Zc) & Zc = f(Zc)",
]
NESTED_GUARDS = {
    "not": lambda n: "not " * n + "true",
    "notp": lambda n: "not (" * n + "true" + ")" * n,
    "list": lambda n: "Zq = " + "[" * n + "]" * n,
    "compound": lambda n: "Zq = " + "f(" * n + "a" + ")" * n,
    "cons": lambda n: "Zq = " + "[a | " * n + "[]" + "]" * n,
    "items": lambda n: "Zq = " + "[a, " * n + "b" + "]" * n,
    "long_list": lambda n: "member(Zq, [" + ", ".join(map(str, range(n))) + "])",
    "sum": lambda n: "Zq is " + "1 + " * n + "1",
    "product": lambda n: "Zq is " + "3 * " * n + "1",
    "parens": lambda n: "Zq is " + "(" * n + "1" + ")" * n,
    "minus": lambda n: "Zq is " + "-(" * n + "1" + ")" * n,
    "abs": lambda n: "Zq is " + "abs(" * n + "1" + ")" * n,
    "forall": lambda n: "forall(" + "forall(true => " * n + "true" + ")" * n + " => true)",
    "conj": lambda n: " & ".join(["true"] * n),
    "unify": lambda n: " & ".join(f"Zq{i} = Zq{i + 1}" for i in range(n)),
}
DEPTHS = [20, 200, 1000, 3000, 6000]
guards = st.one_of(
    st.sampled_from(FLAT_GUARDS),
    st.builds(
        lambda kind, n: NESTED_GUARDS[kind](n),
        st.sampled_from(sorted(NESTED_GUARDS)),
        st.sampled_from(DEPTHS),
    ),
)
#: durations for ``min_time`` and timed steps
DURATIONS = ["0", "0.0", "1e-300", "1e-9", "0.0004", "0.001", "-1", "1e308", "1e308 * 10", f"{BIG}"]

#: the programs' tokens, roughly: what token edits act on
TOKEN = re.compile(
    r"#[^\n]*|\w+|'[^'\n]*'|\"[^\"\n]*\"|~>|\+\+|<=|=>|\.\.|\\=|=<|>=|=:=|=\\=|//|\S"
)


@st.composite
def snippets(draw: st.DrawFn) -> str:
    """Something to insert: a keyword, operator, bracket, number, nesting,
    non-ASCII text, or a few random characters."""
    kind = draw(
        st.sampled_from(["keyword", "operator", "bracket", "number", "nest", "unicode", "text"])
    )
    if kind == "keyword":
        return " " + draw(st.sampled_from(KEYWORDS)) + " "
    if kind == "operator":
        return draw(st.sampled_from(OPERATORS))
    if kind == "bracket":
        return draw(st.sampled_from(BRACKETS))
    if kind == "number":
        return draw(st.sampled_from(NUMBERS))
    if kind == "nest":
        depth = draw(st.sampled_from([3, 20, 60, 200, 1000, 3000]))
        return nesting(draw(st.sampled_from(NESTING_KINDS)), depth)
    if kind == "unicode":
        return draw(st.sampled_from(NON_ASCII))
    return draw(st.text(max_size=6))


ARROW = re.compile(r"~>\s*(\[[^\]\n]*\]|[^\n#]*?)\s*(?=\+\+|#|\n|$)")


@st.composite
def mutated(
    draw: st.DrawFn, text: str, most: int = 4, newlines: bool = True, rules: bool = False
) -> str:
    """``text`` with 1 to ``most`` random edits, character or token-wise;
    with ``rules``, also edits that keep a rule well formed: an extreme
    guard conjoined to its guard, a ``min_time``, its action made a timed
    sequence of extreme steps."""
    for _ in range(draw(st.integers(1, most))):
        arrows = list(ARROW.finditer(text)) if rules else []
        if arrows and draw(st.booleans()):
            m = arrows[draw(st.integers(0, len(arrows) - 1))]
            kind = draw(st.sampled_from(["guard", "guard", "min_time", "timed"]))
            if kind == "guard":
                text = text[: m.start()] + f"& {draw(guards)} " + text[m.start() :]
            elif kind == "min_time":
                text = (
                    text[: m.start()]
                    + f"min_time {draw(st.sampled_from(DURATIONS))} "
                    + text[m.start() :]
                )
            else:
                action = m.group(1) or "()"
                one, two = draw(st.sampled_from(DURATIONS)), draw(st.sampled_from(DURATIONS))
                last = draw(st.sampled_from([f" : {two}", ""]))
                steps = f"[{action} : {one}, {action}{last}]"
                text = text[: m.start(1)] + steps + text[m.end(1) :]
            continue
        op = draw(
            st.sampled_from(
                [
                    "del_chars",
                    "dup_chars",
                    "swap_chars",
                    "del_token",
                    "dup_token",
                    "swap_tokens",
                    "insert",
                    "replace_token",
                ]
            )
        )
        tokens = [m.span() for m in TOKEN.finditer(text)]
        if op in ("del_chars", "dup_chars", "swap_chars") or not tokens:
            i = draw(st.integers(0, len(text)))
            j = draw(st.integers(i, min(len(text), i + 10)))
            if op == "del_chars":
                text = text[:i] + text[j:]
            elif op == "dup_chars":
                text = text[:j] + text[i:j] + text[j:]
            elif op == "swap_chars" and j - i >= 2:
                text = text[:i] + text[j - 1] + text[i + 1 : j - 1] + text[i] + text[j:]
            else:
                text = text[:i] + draw(snippets()) + text[i:]
            continue
        k = draw(st.integers(0, len(tokens) - 1))
        a, b = tokens[k]
        if op == "del_token":
            text = text[:a] + text[b:]
        elif op == "dup_token":
            text = text[:b] + " " + text[a:b] + text[b:]
        elif op == "swap_tokens":
            k2 = draw(st.integers(0, len(tokens) - 1))
            c, d = tokens[k2]
            if (a, b) > (c, d):
                a, b, c, d = c, d, a, b
            if b <= c:
                text = text[:a] + text[c:d] + text[b:c] + text[a:b] + text[d:]
        elif op == "insert":
            text = text[:b] + " " + draw(snippets()) + " " + text[b:]
        else:
            text = text[:a] + draw(snippets()) + text[b:]
    if not newlines:
        text = text.replace("\n", " ").replace("\r", " ")
    return text


# ---------------------------------------------------------------- a. mutated programs


def percept_pool(program: Program, most: int = 24) -> list[object]:
    """Facts that fit the program's declared percepts: the first members of
    finite types, small numbers, an atom, lists."""
    symbols = program.symbols
    samples: dict[str, list[object]] = {
        "int": [0, 1, 3],
        "float": [0.5, 2.0],
        "num": [1, 2.5],
        "atom": ["a", "b"],
        "term": ["a", ("f", 1)],
    }
    pool: list[object] = []
    for sig in symbols.sigs.values():
        if sig.kind != PERCEPT:
            continue
        choices: list[list[object]] = []
        for texpr in sig.arg_types:
            members = symbols.members(texpr)
            name = getattr(texpr, "name", None)
            if members is not None:
                values = members[:3]
            elif name == "list":
                values = ["[]"]
            else:
                values = samples.get(name, ["a"])
            choices.append(values or ["a"])
        facts: list[object] = [()]
        for values in choices:
            facts = [(*f, v) for f in facts for v in values][:6]
        for args in facts:
            fact = (sig.name, *args) if args else sig.name
            if program.check_percept(fact) is None:
                pool.append(fact)
    return pool[:most]


#: the smoke run: (time, indices of the pool's facts in the snapshot)
Schedule = list[tuple[float, list[int]]]
TIMES = [0.0, 0.5, 1.5, 3.0, 4.0]


def smoke(program: Program, engine: str, schedule: Schedule) -> tuple[list, list[str]]:
    """A few sensing updates and an advance of the clock: the outputs of
    each, and the reports."""
    pool = percept_pool(program)
    agent = Agent(program, engine=engine)
    outputs = []
    for at, picks in schedule:
        facts = [pool[i % len(pool)] for i in picks] if pool else []
        outputs.append([o.as_dict() for o in agent.sense(at, percepts=facts)])
    outputs.append([o.as_dict() for o in agent.advance(TIMES[-1])])
    return outputs, [str(r) for r in agent.reports]


def check_program(source: str, schedule: Schedule, file: str = "fuzz.tr") -> str | None:
    """Compile ``source`` and, if it compiles, run it on both engines: what
    went wrong, or ``None``."""
    given = f"source={source!r}"
    return _check_program(source, schedule, file, shorten(given))


def _check_program(
    source: str,
    schedule: Schedule,
    file: str = "fuzz.tr",
    shown: str = "",
    seconds: float = DEADLINE,
) -> str | None:
    try:
        with deadline(seconds):
            program = compile_source(source, file)
    except Hang as e:
        return f"compile hangs ({e}); {shown}"
    except CompileError as e:
        text = str(e)
        if not e.diagnostics:
            return f"a CompileError with no diagnostic; {shown}"
        if (python := pythonism(text)) is not None:
            return f"compile error shows {python!r}: {text[:400]!r}; {shown}"
        return None
    except TRError as e:
        if (python := pythonism(str(e))) is not None:
            return f"compile error shows {python!r}: {str(e)[:400]!r}; {shown}"
        return None
    except Exception as e:
        return f"compile raises {type(e).__name__}{where(e)}: {str(e)[:300]}; {shown}"
    results = {}
    for engine in ("fast", "reference"):
        try:
            with deadline(seconds):
                results[engine] = smoke(program, engine, schedule)
        except Hang as e:
            return f"the {engine} run hangs ({e}); schedule={schedule!r}; {shown}"
        except Exception as e:
            return (
                f"the {engine} run raises {type(e).__name__}{where(e)}: {str(e)[:300]}; "
                f"schedule={schedule!r}; {shown}"
            )
        for report in results[engine][1]:
            if (python := pythonism(report)) is not None:
                return f"a {engine} report shows {python!r}: {report[:300]!r}; {shown}"
    if results["fast"] != results["reference"]:
        fast, ref = results["fast"], results["reference"]
        which = "outputs" if fast[0] != ref[0] else "reports"
        return (
            f"the engines' {which} differ: fast {fast[which == 'reports']!r:.600} "
            f"reference {ref[which == 'reports']!r:.600}; schedule={schedule!r}; {shown}"
        )
    return None


schedules = st.lists(
    st.lists(st.integers(0, 23), max_size=4), min_size=len(TIMES) - 1, max_size=len(TIMES) - 1
).map(lambda picks: list(zip(TIMES, picks, strict=False)))


@st.composite
def mutated_programs(draw: st.DrawFn) -> str:
    name = draw(st.sampled_from(sorted(TEXTS, key=lambda n: len(TEXTS[n]))))
    return draw(mutated(TEXTS[name], rules=True))


def _fuzz_programs(source: str, schedule: Schedule) -> None:
    settle(check_program(source, schedule))


@CI
@given(mutated_programs(), schedules)
def test_mutated_programs(source: str, schedule: Schedule) -> None:
    _fuzz_programs(source, schedule)


@pytest.mark.slow
@SLOW
@given(mutated_programs(), schedules)
def test_mutated_programs_slow(source: str, schedule: Schedule) -> None:
    _fuzz_programs(source, schedule)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_programs_unmutated_run_alike(path: Path) -> None:
    """The fuzzer's smoke run on the programs as they are: they compile and
    the engines agree (else every mutant would fail the same way)."""
    assert check_program(path.read_text(encoding="utf-8"), [(0.0, [0, 1]), (1.0, [2])]) is None


def test_program_not_utf8(tmp_path: Path) -> None:
    """A program file with bytes that are not UTF-8 (a mutation compile_source
    cannot see): our error at its line and column."""
    path = tmp_path / "bad.tr"
    data = TEXTS["seeker.tr"].encode("utf-8")
    for cut in (0, 100, len(data) // 2, len(data)):
        path.write_bytes(data[:cut] + b"\xff\xfe\xc3" + data[cut:])
        with pytest.raises(CompileError) as info:
            load_program(path)
        assert "not UTF-8" in str(info.value) and str(path) in str(info.value)


# ---------------------------------------------------------------- b. percept lines

SEEKER = ROOT / "programs" / "seeker.tr"
SOURCE = "fuzz.jsonl"
GOOD_FACTS = [
    "see(left)",
    "see(centre)",
    "see(right)",
    "touching",
    "holding",
    " see( right ) ",
    "'see'(left)",
    "see('centre')",
]
BAD_FACTS: list[object] = [
    "see(up)",
    "see(left",
    "see(left))",
    "see(X)",
    "see(_)",
    "look(left)",
    "touching(1)",
    "see(left, right)",
    "see (left)",
    "",
    " ",
    "see(é)",
    "sée(left)",
    "see(\ud800)",
    "see(\x00)",
    "see(" + "9" * 5000 + ")",
    "see(" + "9" * 400 + ")",
    "see(1e400)",
    "see(" + "f(" * 1200 + "a" + ")" * 1200 + ")",
    "see(" + "[" * 2000 + "]" * 2000 + ")",
    "see(" + "f(" * 30000,
    "see(left) & touching",
    "not see(left)",
    "[see(left)]",
    "'see(left)'",
    '"see(left)"',
    "3",
    "X",
    'see("left")',
    "see(3)",
    3,
    2.5,
    None,
    True,
    [],
    ["see(left)"],
    {"see": "left"},
]


@dataclass
class Line:
    """One generated input line, what the agent should make of it, and the
    line that means the same to an agent that rejects nothing."""

    text: str
    rejected: bool  # the whole line is skipped
    bad_facts: int  # facts reported and left out
    clean: str  # the line with its bad facts taken out ("" if rejected)


def _dump(update: dict) -> str:
    return json.dumps(update, ensure_ascii=False)


@st.composite
def percept_scripts(draw: st.DrawFn, most: int = 12) -> list[Line]:
    """A script of lines, good and bad, with the clock they leave."""
    clock: float | None = None  # the agent's clock; None before the first good line
    lines: list[Line] = []
    for _ in range(draw(st.integers(1, most))):
        kind = draw(
            st.sampled_from(["good", "good", "good", "bad_facts", "bad_facts", "bad_line", "blank"])
        )
        if kind == "blank":
            lines.append(Line(draw(st.sampled_from(["", " ", "\t", "\r"])), False, 0, ""))
            continue
        if clock is None:
            at: float = draw(st.sampled_from([0, 0.0, -5, 3.5, 1e300, 2**53, 10**20]))
        else:
            step = draw(st.sampled_from([0, 0.5, 1, 2.5, 1e-9, 1e6, 1e300]))
            at = clock + step
            if not math.isfinite(float(at)):
                at = clock
        form = draw(st.sampled_from(["percepts", "add", "remove", "add_remove", "time"]))
        update: dict = {"time": at}
        good = draw(st.lists(st.sampled_from(GOOD_FACTS), max_size=4))
        if form == "percepts":
            update["percepts"] = good
        elif form == "add":
            update["add"] = good
        elif form == "remove":
            update["remove"] = good
        elif form == "add_remove":
            update["add"], update["remove"] = good[:2], good[2:]
        if kind == "bad_facts" and form != "time":
            clean = _dump(update)
            keys = [k for k in update if k != "time"]
            bad = draw(st.lists(st.sampled_from(BAD_FACTS), min_size=1, max_size=3))
            for fact in bad:
                key = draw(st.sampled_from(keys))
                update[key].insert(draw(st.integers(0, len(update[key]))), fact)
            lines.append(Line(_dump(update), False, len(bad), clean))
            clock = float(at)
        elif kind in ("good", "bad_facts"):
            text = _dump(update)
            lines.append(Line(text, False, 0, text))
            clock = float(at)
        else:
            lines.append(Line(draw(bad_lines(clock, update)), True, 0, ""))
    return lines


@st.composite
def bad_lines(draw: st.DrawFn, clock: float | None, update: dict) -> str:
    """A line the agent must report and skip."""
    body = _dump(update)
    at = update["time"]
    rest = body[body.index(",") :] if "," in body else "}"
    choices = [
        "not_json",
        "not_object",
        "unknown_field",
        "no_time",
        "time_type",
        "non_finite",
        "huge_time",
        "both",
        "not_list",
        "deep",
    ]
    if clock is not None:
        choices.append("earlier")
    if draw(st.integers(0, 20)) == 0:
        choices.append("too_long")
    kind = draw(st.sampled_from(choices))
    if kind == "not_json":
        return draw(
            st.sampled_from(
                [
                    body[:-1],
                    body + "}",
                    body + " x",
                    "{time: 1}",
                    "{'time': 1}",
                    '{"time": 1,}',
                    '{"time": 01}',
                    '{"time": 1e}',
                    '{"time": .5}',
                    '{"time": 1} {"time": 2}',
                    "hello",
                    "\x00",
                    "\ufeff" + body,
                    body.replace('"', "\u201c", 1),
                    '{"time": 1, "percepts": ["see(left)]}',
                    '{"time": 1, "percepts": ["\\ud800\\u"]}',
                ]
            )
        )
    if kind == "not_object":
        return draw(
            st.sampled_from(["[]", "[" + body + "]", "3", '"time"', "null", "true", "1e999"])
        )
    if kind == "unknown_field":
        field = draw(st.sampled_from(["percept", "Time", "adds", "", "é", "time "]))
        return body[:-1] + f", {json.dumps(field)}: []}}"
    if kind == "no_time":
        return "{" + rest[1:].lstrip() if rest != "}" else "{}"
    if kind == "time_type":
        value = draw(st.sampled_from(['"1"', "null", "true", "false", "[]", "{}", '"NaN"', "[1]"]))
        return '{"time": ' + value + rest
    if kind == "non_finite":
        value = draw(st.sampled_from(["1e999", "-1e999", "Infinity", "-Infinity", "NaN"]))
        return '{"time": ' + value + rest
    if kind == "huge_time":
        value = draw(st.sampled_from(["9" * 5000, "1" + "0" * 400, "-" + "9" * 4400]))
        if value.startswith("1") and clock is not None and clock > 1e300:
            value = "-" + "9" * 4400  # (10**400 would be rejected as infinite anyway)
        return '{"time": ' + value + rest
    if kind == "earlier":
        assert clock is not None
        before = math.nextafter(clock, -math.inf)
        earlier = [t for t in (before, clock - 1, -1e300) if t < clock]  # (1e300 - 1 is 1e300)
        return _dump({**update, "time": draw(st.sampled_from(earlier))})
    if kind == "both":
        return _dump({"time": at, "percepts": ["touching"], "add": [], "remove": []})
    if kind == "not_list":
        key = draw(st.sampled_from(["percepts", "add", "remove"]))
        value = draw(st.sampled_from(["see(left)", 3, {}, None, True]))
        return _dump({"time": at, key: value})
    if kind == "deep":
        depth = draw(st.sampled_from([1001, 5000, 100_000]))
        shape = draw(st.sampled_from(["list", "dict", "mixed"]))
        if shape == "list":
            inner = "[" * depth + "]" * depth
        elif shape == "dict":
            inner = '{"a": ' * depth + "1" + "}" * depth
        else:
            inner = '[{"a": ' * (depth // 2) + "1" + "}]" * (depth // 2)
        return '{"time": ' + json.dumps(at) + ', "percepts": [' + inner + "]}"
    # too long: a line just past the limit
    pad = MAX_LINE + 1 - len('{"time": 0, "percepts": [""]}')
    return '{"time": 0, "percepts": ["' + "x" * pad + '"]}'


def protocol(program: Program, engine: str, lines: list[str]) -> tuple[str, list[str], int]:
    """stdout, the reports and the count of lines rejected of a run of ``lines``."""
    out = io.StringIO()
    errors: list[str] = []
    agent = Agent(program, engine=engine, on_report=lambda r: errors.append(str(r)))
    rejected = run_protocol(agent, iter(lines), out, errors.append, source=SOURCE)
    return out.getvalue(), errors, rejected


_PROGRAMS: dict[Path, Program] = {}


def program_at(path: Path) -> Program:
    if path not in _PROGRAMS:
        _PROGRAMS[path] = load_program(path)
    return _PROGRAMS[path]


def check_script(script: list[Line]) -> str | None:
    """Run a script of known lines on both engines, and the clean script
    (the good lines alone, bad facts taken out): what went wrong, or ``None``."""
    texts = [line.text for line in script]
    given = f"lines={texts!r}"
    return _check_script(script, texts, shorten(given))


def _check_script(script: list[Line], texts: list[str], shown: str = "") -> str | None:
    program = program_at(SEEKER)
    runs = {}
    for engine in ("fast", "reference"):
        try:
            with deadline():
                runs[engine] = protocol(program, engine, texts)
                runs[engine + " clean"] = protocol(program, engine, [s.clean for s in script])
        except Hang as e:
            return f"the {engine} protocol run hangs ({e}); {shown}"
        except Exception as e:
            return f"the {engine} protocol run raises {type(e).__name__}{where(e)}: {str(e)[:300]}; {shown}"
    out, errors, rejected = runs["fast"]
    if runs["reference"] != runs["fast"]:
        return f"the engines differ: fast {runs['fast']!r:.800} reference {runs['reference']!r:.800}; {shown}"
    clean_out, clean_errors, _ = runs["fast clean"]
    if clean_errors:
        return f"the clean lines are reported: {clean_errors!r:.600}; {shown}"
    if out != clean_out:
        return f"the good lines' output is not theirs alone: {out!r:.600} against {clean_out!r:.600}; {shown}"
    for error in errors:
        if (python := pythonism(error)) is not None:
            return f"a report shows {python!r}: {error[:300]!r}; {shown}"
        try:
            error.encode("utf-8")
        except UnicodeEncodeError:
            return f"a report cannot be written as UTF-8: {error[:300]!r}; {shown}"
    for number, line in enumerate(script, start=1):
        mine = [e for e in errors if e.startswith(f"{SOURCE}:{number}: error: ")]
        wanted = 1 if line.rejected else line.bad_facts
        if len(mine) != wanted:
            return (
                f"line {number} ({line.text[:200]!r}) has {len(mine)} reports, not {wanted}: "
                f"{mine!r:.600}; {shown}"
            )
        if line.rejected and not mine[0].endswith("; line skipped"):
            return f"line {number} is reported but not skipped: {mine[0][:300]!r}; {shown}"
        if not line.rejected and any(not e.endswith("; ignored") for e in mine):
            return f"a bad fact of line {number} is not ignored: {mine!r:.600}; {shown}"
    if len(errors) != sum(1 if s.rejected else s.bad_facts for s in script):
        return f"reports that name no line: {errors!r:.800}; {shown}"
    if rejected != sum(s.rejected for s in script):
        return f"run_protocol counts {rejected} lines rejected; {shown}"
    return None


def _fuzz_percepts(script: list[Line]) -> None:
    settle(check_script(script))


@CI
@given(percept_scripts())
def test_percept_lines(script: list[Line]) -> None:
    _fuzz_percepts(script)


@pytest.mark.slow
@SLOW
@given(percept_scripts(most=40))
def test_percept_lines_slow(script: list[Line]) -> None:
    _fuzz_percepts(script)


SEEKER_LINES = [
    line
    for name in ("seeker.jsonl", "seeker.bad_input.jsonl")
    for line in (ROOT / "programs" / name).read_text(encoding="utf-8").splitlines()
    if line.strip()
]


def check_mutated_lines(lines: list[str]) -> str | None:
    """Mutated lines, which may be good or bad: no exception, each report at
    a line, at most one that skips it; then a good line still takes."""
    given = f"lines={lines!r}"
    return _check_mutated_lines(lines, shorten(given))


def _check_mutated_lines(lines: list[str], shown: str) -> str | None:
    program = program_at(SEEKER)
    runs = {}
    for engine in ("fast", "reference"):
        errors: list[str] = []
        out = io.StringIO()
        agent = Agent(program, engine=engine, on_report=lambda r, e=errors: e.append(str(r)))
        try:
            with deadline():
                run_protocol(agent, iter(lines), out, errors.append, source=SOURCE)
                last = json.dumps({"time": agent.now, "percepts": ["touching"]})
                run_protocol(agent, iter([last]), out, errors.append, source="last.jsonl")
        except Hang as e:
            return f"the {engine} protocol run hangs ({e}); {shown}"
        except Exception as e:
            return f"the {engine} protocol run raises {type(e).__name__}{where(e)}: {str(e)[:300]}; {shown}"
        if agent.actions != ("grab",):
            return f"a good line after the mutants does not take ({engine}): {agent.actions!r}; {shown}"
        runs[engine] = (out.getvalue(), errors)
    if runs["fast"] != runs["reference"]:
        return f"the engines differ: fast {runs['fast']!r:.800} reference {runs['reference']!r:.800}; {shown}"
    errors = runs["fast"][1]
    for error in errors:
        if (python := pythonism(error)) is not None:
            return f"a report shows {python!r}: {error[:300]!r}; {shown}"
        if not re.match(rf"{re.escape(SOURCE)}:(\d+): error: ", error):
            return f"a report names no line: {error[:300]!r}; {shown}"
        number = int(error.split(":")[1])
        if not 1 <= number <= len(lines):
            return f"a report names line {number} of {len(lines)}: {error[:300]!r}; {shown}"
        try:
            error.encode("utf-8")
        except UnicodeEncodeError:
            return f"a report cannot be written as UTF-8: {error[:300]!r}; {shown}"
    for number in range(1, len(lines) + 1):
        skipped = [
            e for e in errors if e.startswith(f"{SOURCE}:{number}: ") and e.endswith("skipped")
        ]
        if len(skipped) > 1:
            return f"line {number} is skipped {len(skipped)} times: {skipped!r:.600}; {shown}"
    return None


@st.composite
def mutated_lines(draw: st.DrawFn, most: int = 8) -> list[str]:
    lines = draw(st.lists(st.sampled_from(SEEKER_LINES), min_size=1, max_size=most))
    for i in draw(st.lists(st.integers(0, len(lines) - 1), min_size=1, max_size=len(lines))):
        lines[i] = draw(mutated(lines[i], most=3, newlines=False))
    return lines


@CI
@given(mutated_lines())
def test_mutated_percept_lines(lines: list[str]) -> None:
    settle(check_mutated_lines(lines))


@pytest.mark.slow
@SLOW
@given(mutated_lines(most=30))
def test_mutated_percept_lines_slow(lines: list[str]) -> None:
    settle(check_mutated_lines(lines))


# ---------------------------------------------------------------- c. REPL lines

REPL_PROGRAMS = ["seeker.tr", "patrol.tr", "fair.tr", "towers.tr"]
#: lines that put each program where it has something to do (a timer, a
#: task at work, resources held), which a session may begin with
SETUPS = {
    "seeker.tr": ["+see(right)"],
    "patrol.tr": ["+door_open"],
    "fair.tr": ["+job(a, left, shared_table)", "+job(b, left, shared_table)"],
    "towers.tr": ["+on(a, left_table)", "+on(b, a)", "+on(c, shared_table)"],
}
#: a query every program answers the same, whatever state the REPL is in
KNOWN_QUERY = ("?- X = 1", "X = 1")
COMMAND_LINES = [
    "?- true",
    "?- see(X)",
    "?- see(X) & X \\= left",
    "see(X)",
    "?- dir(X)",
    "?- job(T, A, P)",
    "?- on(X, Y)",
    "?- X is 1 + 2",
    f"?- X is 1.5 * {BIG}",
    f"?- X is {BIG} * {BIG}",
    "?- X is 9" + "9" * 4300,
    "?- X = f(X)",
    "?- X = f(X) & Y = X",
    "?- X is 1 / 0",
    "?- X is 1 mod 0",
    "?- X is sqrt(-1)",
    "?- X is 1e308 * 10",
    "?- length(L, N)",
    "?- length(L, 3)",
    "?- member(X, L)",
    "?- append(X, Y, [a, b])",
    "?- now(T)",
    "?- task(N, C)",
    "?- forall(see(X) => true)",
    "?- not see(left)",
    "?-",
    "?- ",
    "?- .",
    "+see(left)",
    "+see(centre)",
    "-see(X)",
    "-see(_)",
    "+touching",
    "+holding",
    "+alarm",
    "+door_open",
    "-door_open",
    "+job(a, left, shared_table)",
    "+job(b, right, shared_table)",
    "+finished(a)",
    "+on(a, left_table)",
    "+on(b, a)",
    "+holding(left, c)",
    "+lifted(a, b)",
    f"+carry({BIG})",
    f"+see({BIG})",
    "+see(X)",
    "+",
    "-",
    "step",
    "step 3",
    "step 0",
    "step -1",
    "step 1e9",
    "step 99999999999999999999",
    "step x",
    "run",
    "run 1",
    "run 2.5",
    "run 100",
    "run 0",
    "run -1",
    "run inf",
    "run -inf",
    "run nan",
    "run 1e400",
    "run 1e300",
    "run 1e-300",
    "pause",
    "tasks",
    "actions",
    "beliefs",
    "beliefs see(X)",
    "beliefs on(X, Y)",
    "beliefs f(",
    "why main",
    "why guard",
    "why a",
    "why lab",
    "why",
    "why nobody",
    "start t2=seek",
    "start t3=patrol",
    "start d=worker(d)",
    "start x=build([a, b], left_table)",
    "start x=nothing(1)",
    "start =",
    "start t2=seek(",
    "kill main",
    "kill guard",
    "kill a",
    "kill nobody",
    "kill",
    "trace on",
    "trace off",
    "trace",
    "listing",
    "listing seek",
    "listing patrol",
    "listing below",
    "listing nothing",
    "help",
    "help run",
    "help nothing",
    "world",
    "move a b",
    "reload",
    "quit",
    "exit",
    "# a comment",
    "",
    "   ",
    "hello",
    "seek",
    "true",
    "not",
    "forall",
]


@st.composite
def repl_lines(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["command", "command", "mutated", "snippet", "guard", "text"]))
    if kind == "command":
        return draw(st.sampled_from(COMMAND_LINES))
    if kind == "mutated":
        return draw(mutated(draw(st.sampled_from(COMMAND_LINES)) or "?- true", most=3))
    if kind == "snippet":
        return draw(st.sampled_from(["", "?- ", "+", "-", "run ", "step ", "start x="])) + draw(
            snippets()
        )
    if kind == "guard":
        return "?- " + draw(guards).replace("Zq", "X")
    return draw(st.text(max_size=30))


def check_repl(name: str, lines: list[str]) -> str | None:
    """Each line through a REPL of program ``name``, then the known query:
    what went wrong, or ``None``."""
    given = f"program={name!r} lines={lines!r}"
    return _check_repl(name, lines, shorten(given))


def _check_repl(
    name: str, lines: list[str], shown: str = "", seconds: float = DEADLINE
) -> str | None:
    repl = Repl(program_at(ROOT / "programs" / name))
    for number, line in enumerate([*lines, KNOWN_QUERY[0]], start=1):
        try:
            with deadline(seconds):
                out = repl.handle(line)
        except Hang as e:
            return f"REPL line {number} ({line[:100]!r}) hangs ({e}); {shown}"
        except BaseException as e:
            return (
                f"REPL line {number} ({line[:100]!r}) raises {type(e).__name__}{where(e)}: "
                f"{str(e)[:300]}; {shown}"
            )
        if not isinstance(out, str):
            return f"REPL line {number} ({line[:100]!r}) answers {out!r:.200}; {shown}"
        if (python := pythonism(out)) is not None:
            return f"REPL line {number} ({line[:100]!r}) shows {python!r}: {out[:300]!r}; {shown}"
        if re.search(r"^error: [A-Z]\w+: ", out, re.M):
            return (
                f"REPL line {number} ({line[:100]!r}) shows a Python error: {out[:300]!r}; {shown}"
            )
        try:
            out.encode("utf-8")
        except UnicodeEncodeError:
            return f"REPL line {number} ({line[:100]!r}) cannot be printed as UTF-8: {out[:300]!r}; {shown}"
    if out != KNOWN_QUERY[1]:
        return f"the REPL no longer answers {KNOWN_QUERY[0]!r}: {out[:300]!r}; {shown}"
    return None


def _fuzz_repl(name: str, lines: list[str]) -> None:
    settle(check_repl(name, lines))


@st.composite
def repl_sessions(draw: st.DrawFn, most: int = 8) -> tuple[str, list[str]]:
    name = draw(st.sampled_from(REPL_PROGRAMS))
    setup = SETUPS[name] if draw(st.booleans()) else []
    return name, setup + draw(st.lists(repl_lines(), min_size=1, max_size=most))


@CI
@given(repl_sessions())
def test_repl_lines(session: tuple[str, list[str]]) -> None:
    _fuzz_repl(*session)


@pytest.mark.slow
@SLOW
@given(repl_sessions(most=30))
def test_repl_lines_slow(session: tuple[str, list[str]]) -> None:
    _fuzz_repl(*session)


# ---------------------------------------------------------------- d. runaway programs


@dataclass(frozen=True)
class Runaway:
    """A program that runs away, from a template; ``placed``: whether its
    error must name a place in the program (one of our limits applies at a
    rule), ``settles``: a report that the program does not settle will do."""

    name: str
    source: str
    placed: bool = True
    message: str = ""  # what the report must say (a regular expression)


def _runaway(name: str, n: int, step: str, word: str) -> Runaway:
    """The template ``name`` with its parameters: ``n`` a size, ``step``
    an increment or factor, ``word`` a procedure or relation name."""
    p, q = word, word + "_b"
    head = "percept go\nbelief  n(int), t(term), flag, k(int)\naction  a, b, c(int), d(term)\n"
    if name == "proc_self":
        body = f"proc {p} {{\n    true ~> {p}\n}}\ntask main = {p}\n"
        return Runaway(name, head + body, message=r"stack is 1000 calls deep")
    if name == "proc_args":
        body = f"proc {p}(N: int) {{\n    M is N + {step} ~> {p}(M)\n}}\ntask main = {p}(0)\n"
        return Runaway(name, head + body, message=r"stack is 1000 calls deep")
    if name == "proc_mutual":
        body = (
            f"proc {p}(N: int) {{\n    M is N + {step} ~> {q}(M)\n}}\n"
            f"proc {q}(N: int) {{\n    true ~> {p}(N)\n}}\ntask main = {p}(0)\n"
        )
        return Runaway(name, head + body, message=r"stack is 1000 calls deep")
    if name == "proc_grow":
        body = f"proc {p}(X: term) {{\n    true ~> {p}(f(X, {step}))\n}}\ntask main = {p}(z)\n"
        return Runaway(name, head + body, message=r"stack is 1000 calls deep")
    if name == "proc_double":
        body = f"proc {p}(X: term) {{\n    true ~> {p}(f(X, X))\n}}\ntask main = {p}(z)\n"
        return Runaway(name, head + body, message=r"")
    if name == "rel_self":
        rel = f"rel {p}(int)\n{p}(X) <= {p}(X)\n"
        return Runaway(name, head + rel + _user(f"{p}(1)"), message=rf"relation {p}/1 recurses")
    if name == "rel_count":
        rel = f"rel {p}(int)\n{p}(N) <= M is N + {step} & {p}(M)\n"
        return Runaway(name, head + rel + _user(f"{p}(0)"), message=rf"relation {p}/1 recurses")
    if name == "rel_left":
        rel = f"rel {p}(int)\n{p}(X) <= {p}(Y) & X is Y + {step}\n{p}(0)\n"
        return Runaway(name, head + rel + _user(f"{p}(-1)"), message=rf"relation {p}/1 recurses")
    if name == "rel_mutual":
        rel = f"rel {p}(int), {q}(int)\n{p}(X) <= {q}(X)\n{q}(X) <= {p}(X)\n"
        return Runaway(name, head + rel + _user(f"{p}(3)"), message=r"relation \w+/1 recurses")
    if name == "rel_grow":
        rel = f"rel {p}(term)\n{p}(X) <= {p}(f(X, {step}))\n"
        return Runaway(name, head + rel + _user(f"{p}(z)"), message=rf"relation {p}/1 recurses")
    if name == "rel_double":
        rel = f"rel {p}(term)\n{p}(X) <= {p}(f(X, X))\n"
        return Runaway(name, head + rel + _user(f"{p}(z)"), message=r"")
    if name == "subsets":
        n = 20 + n % 9  # (2**20 subsets and more: fewer are searched in time)
        guard = " & ".join(f"member(X{i}, [0, 1])" for i in range(n))
        total = " + ".join(f"X{i}" for i in range(n))
        return Runaway(name, head + _user(f"{guard} & {total} < 0"), message=r"")
    if name == "belief_grow":
        body = (
            f"t(z)\nproc {p} {{\n    t(X) ~> a ++ forget(t(X)), remember(t(f(X, {step})))\n"
            f"    true ~> b\n}}\ntask main = {p}\n"
        )
        return Runaway(
            name, head + body, placed=False, message=r"nests more than 1000|does not settle"
        )
    if name == "belief_double":
        body = (
            f"t(z)\nproc {p} {{\n    t(X) ~> a ++ forget(t(X)), remember(t(f(X, X)))\n"
            f"    true ~> b\n}}\ntask main = {p}\n"
        )
        return Runaway(name, head + body, placed=False, message=r"")
    if name == "square":
        start = "2" if step == "1" else step  # (1 squared stays 1)
        body = (
            f"n({start})\nproc {p} {{\n    n(X) & Y is X * X ~> c(Y) ++ forget(n(X)), remember(n(Y))\n"
            f"    true ~> b\n}}\ntask main = {p}\n"
        )
        return Runaway(name, head + body, message=r"more than 4300 digits")
    if name == "float_square":
        body = f"proc {p}(X: num) {{\n    Y is X * X * {step}.5 ~> {p}(Y)\n}}\ntask main = {p}(2)\n"
        return Runaway(name, head + body, message=r"too large for a number|stack is 1000")
    if name == "tiny_steps":
        tiny = f"0.{'0' * n}1"
        body = f"proc {p} {{\n    true ~> [a : {tiny}, b : {tiny}]\n}}\ntask main = {p}\n"
        return Runaway(name, head + body, message=r"repeating timed sequence lasts")
    if name == "tiny_min_time":
        tiny = f"0.{'0' * n}1"
        body = (
            f"k(0)\nproc {p} {{\n    k(N) & M is N + 1 min_time {tiny} ~> c(N) ++ forget(k(N)), remember(k(M))\n"
            f"    true ~> b\n}}\ntask main = {p}\n"
        )
        return Runaway(
            name, head + body, message=r"min_time of 1e-\d+ seconds: the shortest is 0.001"
        )
    if name == "infinite_time":
        value = {"1": "1e308 * 10", "2": "1e308 + 1e308", "3": "-(1e308 * 10)"}.get(
            step, "1e308 * 1e308"
        )
        body = f"proc {p} {{\n    T is {value} ~> [a : T, b]\n}}\ntask main = {p}\n"
        return Runaway(name, head + body, message=r"")
    if name == "infinite_min_time":
        body = f"proc {p} {{\n    true min_time 1e308 * {step}0 ~> a\n}}\ntask main = {p}\n"
        return Runaway(name, head + body, message=r"min_time")
    if name == "flip":
        body = (
            f"proc {p} {{\n    not flag ~> a ++ remember(flag)\n    flag ~> b ++ forget(flag)\n}}\n"
            f"task main = {p}\n"
        )
        return Runaway(name, head + body, message=rf"does not settle.*procedure {p}\b")
    if name == "counter":
        body = (
            f"k(0)\nproc {p} {{\n    k(N) & M is N + {step} ~> c(N) ++ forget(k(N)), remember(k(M))\n"
            f"    true ~> b\n}}\ntask main = {p}\n"
        )
        return Runaway(name, head + body, message=rf"does not settle.*procedure {p}\b")
    if name == "task_bomb":
        body = (
            f"proc {p}(N: int) {{\n    M is N + {step} ~> a ++ start_task(M, {p}(M))\n}}\n"
            f"task main = {p}(0)\n"
        )
        return Runaway(name, head + body, placed=False, message=r"")
    if name == "task_fork":
        body = (
            f"proc {p}(N: int) {{\n    M is N * 2 & K is M + 1 ~> a ++ start_task(M, {p}(M)), "
            f"start_task(K, {p}(K))\n}}\ntask main = {p}(1)\n"
        )
        return Runaway(name, head + body, placed=False, message=r"")
    raise AssertionError(name)


def _user(guard: str) -> str:
    return f"proc user {{\n    go & {guard} ~> a\n    true ~> b\n}}\ntask main = user\n"


TEMPLATES = [
    "proc_self",
    "proc_args",
    "proc_mutual",
    "proc_grow",
    "proc_double",
    "rel_self",
    "rel_count",
    "rel_left",
    "rel_mutual",
    "rel_grow",
    "rel_double",
    "subsets",
    "belief_grow",
    "belief_double",
    "square",
    "float_square",
    "tiny_steps",
    "tiny_min_time",
    "infinite_time",
    "infinite_min_time",
    "flip",
    "counter",
    "task_bomb",
    "task_fork",
]

runaways = st.builds(
    _runaway,
    st.sampled_from(TEMPLATES),
    st.integers(4, 30),
    st.sampled_from(["1", "2", "3", "7"]),
    st.sampled_from(["p", "loop", "count_up", "r2", "deep_one"]),
)


def check_runaway(runaway: Runaway, seconds: float = DEADLINE) -> str | None:
    """Run a runaway on both engines: what went wrong,
    or ``None``."""
    given = f"template={runaway.name!r} source={runaway.source!r}"
    return _check_runaway(runaway, given, seconds)


def _check_runaway(runaway: Runaway, shown: str = "", seconds: float = DEADLINE) -> str | None:
    file = f"{runaway.name}.tr"
    try:
        program = compile_source(runaway.source, file)
    except CompileError as e:
        return f"a runaway template does not compile: {e}; {shown}"
    results = {}
    for engine in ("fast", "reference"):
        reports: list[str] = []
        agent = Agent(program, engine=engine, on_report=lambda r, out=reports: out.append(str(r)))
        try:
            with deadline(seconds):
                outputs = agent.sense(0.0, percepts=[])
                outputs += agent.sense(1.0, percepts=["go"])
                outputs += agent.advance(2.0)
                outputs += agent.sense(3.0, percepts=[])
        except Hang as e:
            return f"the {engine} run of a runaway hangs ({e}); {shown}"
        except Exception as e:
            return (
                f"the {engine} run of a runaway raises {type(e).__name__}{where(e)}: "
                f"{str(e)[:300]}; {shown}"
            )
        results[engine] = ([o.as_dict() for o in outputs], reports)
        if not reports:
            return f"the {engine} run of a runaway reports nothing; {shown}"
        for report in reports:
            if (python := pythonism(report)) is not None:
                return f"a {engine} report shows {python!r}: {report[:300]!r}; {shown}"
        if runaway.message and not any(re.search(runaway.message, r) for r in reports):
            return f"no {engine} report says {runaway.message!r}: {reports!r:.600}; {shown}"
        if runaway.placed and not any(PLACE.match(r) and file in r for r in reports):
            return f"no {engine} report names its place: {reports!r:.600}; {shown}"
    if results["fast"] != results["reference"]:
        return f"the engines differ: fast {results['fast']!r:.600} reference {results['reference']!r:.600}; {shown}"
    return None


def _fuzz_runaway(runaway: Runaway) -> None:
    settle(check_runaway(runaway))


@settings(CI, max_examples=20)  # (every template runs once more in test_runaway_template)
@given(runaways)
def test_runaway_programs(runaway: Runaway) -> None:
    _fuzz_runaway(runaway)


@pytest.mark.slow
@SLOW
@given(runaways)
def test_runaway_programs_slow(runaway: Runaway) -> None:
    _fuzz_runaway(runaway)


@pytest.mark.parametrize("template", TEMPLATES)
def test_runaway_template(template: str) -> None:
    """Every template once (the fuzzer picks them at random)."""
    settle(check_runaway(_runaway(template, 24, "2", "loop")))


# ---------------------------------------------------------------- the reproducers

#: seconds a reproducer of a hang may take (fixed, it takes milliseconds)
REPRO = 1.0
#: the fuzzers' smoke run of a reproducer
ONE_RUN: Schedule = [(0.0, [0]), (0.5, [1]), (1.5, [2, 3])]


def _in_seeker(guard: str) -> str:
    """The seeker with ``guard`` conjoined to its rule for ``see(centre)``."""
    return TEXTS["seeker.tr"].replace("see(centre) ~> move(4)", f"see(centre) & {guard} ~> move(4)")


def _holds(failure: str | None) -> None:
    assert failure is None, failure


def test_length_of_a_huge_list_is_our_error() -> None:
    """length(L, N) with N past MAX_LIST_LENGTH: an error, not a list that
    takes the memory (a REPL query, and a guard of a running program)."""
    assert Repl(program_at(ROOT / "programs" / "fair.tr")).handle(f"?- length(X, {BIG})") == (
        "error: length/2 would make a list of more than 100000 items (the limit)"
    )
    _holds(_check_repl("fair.tr", [f"?- length(X, {BIG})"], seconds=REPRO))
    _holds(_check_program(_in_seeker(f"length(Zq, {BIG})"), ONE_RUN, seconds=REPRO))


def _a_long_list_bound() -> None:
    source = (
        "percept alarm, button\naction  siren, idle\n"
        "proc p {\n    alarm & length(L, 5000) ~> siren\n    true ~> idle\n}\ntask main = p\n"
    )
    _holds(_check_program(source, [(0.0, [0]), (1.0, [0, 1])]))


def test_a_long_chain_of_unifications_is_answered() -> None:
    """``X0 = X1 & ... & X5999 = X6000``: each variable is resolved by one walk
    along the chain (``terms.resolve_all``), the conjunction is a stack of
    proofs, not 6000 nested generators: linear, not quadratic (it was over
    5 s), in the REPL and in a running program's guard."""
    chain = " & ".join(f"X{i} = X{i + 1}" for i in range(6000))
    _holds(_check_repl("seeker.tr", [f"?- {chain}"]))
    out = Repl(program_at(ROOT / "programs" / "seeker.tr")).handle(f"?- {chain} & X6000 = 7")
    assert out == ", ".join(f"X{i} = 7" for i in range(6001))
    # (in a program, 3000: the fast engine's generated function for the rule
    # is 3000 lines, which Python's own compiler takes a second to compile)
    chain = " & ".join(f"Zq{i} = Zq{i + 1}" for i in range(3000))
    _holds(_check_program(_in_seeker(chain), ONE_RUN))


def check_script_unfiltered(script: list[Line]) -> str | None:
    texts = [line.text for line in script]
    return _check_script(script, texts)


def _runaways(*templates: str) -> Callable[[], None]:
    def reproduce() -> None:
        for template in templates:
            _holds(_check_runaway(_runaway(template, 24, "2", "loop"), seconds=REPRO))

    return reproduce


def test_a_procedure_on_a_growing_term_reaches_the_stack_limit_at_once() -> None:
    """p(X) calling p(f(X, 2)): each call's argument is ground as built, found
    so in one walk (``ground_value``), not two: the reference reaches the
    stack's limit in well under a second (it took 2.5 s, over 5 s loaded)."""
    _runaways("proc_grow")()


@pytest.mark.parametrize(
    "command", ["step 99999999999999999999", "step " + "9" * 400, "run 1e300", "run 1000000", "run"]
)
def test_repl_stops_a_repeating_sequence_after_its_cap(command: str) -> None:
    """A repeating timed sequence never runs out of timer events: ``step`` and
    ``run`` stop after ``MAX_EVENTS`` of them and say where, within a second.
    (A step count of 400 digits was an ``OverflowError``: the test that a
    number is finite took it for a float.)"""
    _holds(_check_repl("patrol.tr", ["+door_open", command], seconds=REPRO))
    repl = Repl(program_at(ROOT / "programs" / "patrol.tr"))
    repl.handle("+door_open")
    out = repl.handle(command).splitlines()
    assert out[-1] == "stopped after 1000 timer events at t=2500.0: run or step again to go on"
    # a line for each of the 1000 events, then the actions running
    assert len(out) == 1002 and out[0] == "t=2.0: stop turn(left), start move(1)"
    assert out[-2] == "actions: turn(left)"
    # the next command goes on from there
    assert repl.handle("step").splitlines()[0] == "t=2502.0: stop turn(left), start move(1)"


#: seconds a runaway may take to reach one of our limits (0.1 to 0.7 s on a quiet
#: machine: a margin for a loaded one, where a deadline that rings mid-test fails it)
TO_LIMIT = 3.0


def _reports(
    source: str, engine: str, file: str = "runaway.tr", seconds: float = REPRO
) -> list[str]:
    """The reports of a runaway's run (the fuzzers' schedule) on an engine,
    within ``seconds``."""
    program = compile_source(source, file)
    reports: list[str] = []
    agent = Agent(program, engine=engine, on_report=lambda r: reports.append(str(r)))
    with deadline(seconds):
        agent.sense(0.0, percepts=[])
        agent.sense(1.0, percepts=["go"])
        agent.advance(2.0)
        agent.sense(3.0, percepts=[])
    return reports


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_a_term_built_of_its_own_copies_is_held_to_the_size_limit(engine: str) -> None:
    """``p(f(X, X))`` doubles its term at each call in a millisecond's memory:
    walked as a tree, it took 2^depth (the runs hung). Walks mind shared
    subterms (``terms.measure``), and a term passed on past ``MAX_TERM_SIZE``
    symbols is an error at its rule, naming the procedure (the call cut short)."""
    [report] = _reports(_runaway("proc_double", 24, "2", "loop").source, engine, seconds=TO_LIMIT)
    assert report.startswith(
        "runaway.tr:5:5: error: the procedure call would be a term of more than 1000000 "
        "symbols (task main, in loop(f(f(f(f("
    )
    assert report.endswith("..., at time 0)") and len(report) < 500
    # a fact remembered: the update is refused, the task goes on
    [report] = _reports(_runaway("belief_double", 24, "2", "loop").source, engine, seconds=TO_LIMIT)
    assert report == (
        "runaway.tr:6:32: error: the fact to remember would be a term of more than "
        "1000000 symbols (task main, at time 0)"
    )
    # a relation needs no limit of its own: its recursion ends it, at once
    [report] = _reports(_runaway("rel_double", 24, "2", "loop").source, engine, seconds=TO_LIMIT)
    assert report == (
        "runaway.tr:7:5: error: the relation loop/1 recurses too deeply (an endless "
        "recursion?) (task main, in user, at time 1)"
    )


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_a_term_growing_a_level_a_call_is_walked_once(engine: str) -> None:
    """A belief one level deeper each cycle and a relation recursing on a
    growing term: each walk took the whole term (2.5 s and 15 s to the
    limits); a term built on one measured costs its new part alone."""
    reports = _reports(_runaway("belief_grow", 24, "2", "loop").source, engine, seconds=TO_LIMIT)
    assert reports == [
        "runaway.tr:6:32: error: the fact to remember nests more than 1000 deep "
        "(task main, at time 0)",
        "runaway.tr:6:18: error: the program does not settle: 1000 cycles at once; the "
        "last belief change was this update of procedure loop (task main, at time 0)",
    ]
    [report] = _reports(_runaway("rel_grow", 24, "2", "loop").source, engine, seconds=TO_LIMIT)
    assert report == (
        "runaway.tr:7:5: error: the relation loop/1 recurses too deeply (an endless "
        "recursion?) (task main, in user, at time 1)"
    )


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_a_guard_searching_two_to_the_26_subsets_is_our_error(engine: str) -> None:
    """``member(X0, [0, 1]) & ... & member(X25, [0, 1]) & X0 + ... < 0`` would
    backtrack 2^26 times (it ran for ever): past ``MAX_GUARD_RETRIES`` the
    task ends with an error at the rule, naming its procedure. (The bound is
    the two searches to the limit: the fast engine's, then the meaning's, which
    places the error.)"""
    [report] = _reports(_runaway("subsets", 24, "2", "loop").source, engine, seconds=2 * TO_LIMIT)
    assert report == (
        "runaway.tr:5:5: error: the guard's search backtracked more than 10000 times (a "
        "search that grows exponentially?) (task main, in user, at time 1)"
    )


def test_a_call_ground_but_for_blanks_is_asked_once_in_a_guard() -> None:
    """``holding(_)`` with two facts, or ``member(a, [a, a])``: a second solution
    would bind nothing the guard sees, only repeat the search after it; both
    engines take the first alone, so a search that fails after them counts
    the same backtracks in both (the fast engine never asked twice)."""
    source = (
        "percept go, holding(atom)\naction  a, b\n"
        "proc user {\n    go & holding(_) & member(a, [a, a]) & member(X, [1, 2, 3]) & X > 5 ~> a\n"
        "    true ~> b\n}\ntask main = user\n"
    )
    program = compile_source(source, "blanks.tr")
    for engine in ("reference", "fast"):
        from trlang import limits

        reports: list[str] = []
        agent = Agent(program, engine=engine, on_report=lambda r, out=reports: out.append(str(r)))
        saved, limits.MAX_GUARD_RETRIES = limits.MAX_GUARD_RETRIES, 2
        try:  # member(X, ...) backtracks twice: within the limit, as holding(_) is not retried
            agent.sense(0.0, percepts=["go", "holding(x)", "holding(y)"])
            assert reports == [], (engine, reports)
            limits.MAX_GUARD_RETRIES = 1
            agent.sense(1.0, percepts=["go", "holding(x)", "holding(z)"])
        finally:
            limits.MAX_GUARD_RETRIES = saved
        assert reports == [
            "blanks.tr:4:5: error: the guard's search backtracked more than 1 times (a search "
            "that grows exponentially?) (task main, in user, at time 1)"
        ], engine


def test_a_repl_line_with_a_lone_surrogate_is_answered_printably() -> None:
    """``why \\ud800`` (a bad byte read as a surrogate): the error named the
    task as typed, which cannot be written in UTF-8; the answer shows its escape."""
    repl = Repl(program_at(ROOT / "programs" / "seeker.tr"))
    out = repl.handle("why \ud800  main")
    assert out == "error: no running task is named \\ud800  main (running: main)"
    out.encode("utf-8")
    _holds(_check_repl("seeker.tr", ["why \ud800  main"], seconds=REPRO))
