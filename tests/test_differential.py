"""Differential tests: the fast engine against the reference evaluator, on
random programs and percept scripts (``tests/program_gen.py``).

The fast engine (``trlang.fast``) must give exactly the reference's outputs
and trace on every program, on each of its lanes (incremental, full
evaluation, no plain lane, eager tasks with short spans), and a trace must
never change what either engine does. For each case this runs the reference
and every lane, each with a trace that keeps ``continued`` events, one that
does not, and none at all, and compares against the reference every output
line, every trace event, every report, and at the end the actions, the
tasks, the facts, the resource queue and the call stacks.

In CI a fast subset runs; ``-m slow`` runs 5,000 programs. As a script,
with a progress summary, the coverage counts and every failing seed::

    python -m tests.test_differential --programs 5000 --steps 300 --jobs 2

A failing case is written (``NAME.tr``, ``NAME.jsonl``) to a temporary
directory for replay with ``trc run NAME.tr --percepts NAME.jsonl --engine
reference``; ``--shrink`` makes it small first.
"""

from __future__ import annotations

import argparse
import bisect
import contextlib
import dataclasses
import functools
import json
import multiprocessing
import re
import resource
import signal
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.program_gen import OPTIONAL, Case, Step, compile_case, generate, write_case
from trlang.errors import CompileError
from trlang.fast.eager import EagerPolicy
from trlang.program import Program, compile_source
from trlang.runtime.agent import RECURSION_LIMIT, Agent
from trlang.runtime.trace import Trace
from trlang.terms import format_term, parse_term

#: the fast engine's lanes: name -> the keyword arguments of ``Agent``
#: (a function, as an ``EagerPolicy`` keeps state and each agent needs its own)
LANES: dict[str, Callable[[], dict]] = {
    "fast": lambda: {},
    "full": lambda: {"incremental": False},
    "no_plain": lambda: {"plain_lane": False},
    "eager": lambda: {"eager": EagerPolicy(after=1, again=1, span=3, quiet=2)},
}
#: trace settings: name -> a fresh ``Trace``
TRACES: dict[str, Callable[[], Trace]] = {
    "continued": lambda: Trace(keep=True, continued=True),
    "no_continued": lambda: Trace(keep=True, continued=False),
    "none": lambda: Trace(),
}
#: seconds one run of one case may take before it counts as a hang
RUN_TIMEOUT = 15
#: bytes of memory a worker process of ``run_many`` may take (a runaway loop may grow fast)
WORKER_MEMORY = 4 << 30
#: steps that do not settle (a thousand cycles each) after which a script is cut
UNSETTLED_STEPS = 1

CI_PROGRAMS = 36
CI_STEPS = 150
#: what the CI subset leaves out: an endless recursion costs seconds a run (the slow run has it)
CI_WITHOUT = frozenset({"endless"})
SLOW_PROGRAMS = 5000
SLOW_STEPS = 300


# ---------------------------------------------------------------- running a case


@dataclass
class Run:
    """Everything one engine did on one case, in comparable form."""

    lane: str
    trace: str
    outputs: list[tuple[int, dict]] = field(default_factory=list)  # (step, output line)
    events: list[dict] = field(default_factory=list)
    reports: list[tuple] = field(default_factory=list)
    final: dict = field(default_factory=dict)
    crash: str | None = None  # an exception out of the engine, at a step
    event_ends: list[int] = field(default_factory=list)  # events written by the end of each step

    @property
    def label(self) -> str:
        return f"{self.lane} (trace: {self.trace})"


class Timeout(Exception):
    """A run took longer than ``RUN_TIMEOUT``: an engine loops."""


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Raise ``Timeout`` in the block after ``seconds`` (main thread only;
    elsewhere no limit)."""

    def expire(signum, frame):
        raise Timeout(f"no answer after {seconds} s")

    try:
        old = signal.signal(signal.SIGALRM, expire)
    except ValueError:  # not the main thread
        yield
        return
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def parse_steps(steps: list[Step]) -> list[tuple[float, str, list, list]]:
    """The script as terms: (time, kind, facts or additions, removals)."""
    terms: dict[str, object] = {}

    def read(texts: list[str]) -> list:
        out = []
        for text in texts:
            if text not in terms:
                terms[text] = parse_term(text)
            out.append(terms[text])
        return out

    parsed = []
    for s in steps:
        if s.kind == "percepts":
            parsed.append((s.time, s.kind, read(s.percepts), []))
        elif s.kind == "edit":
            parsed.append((s.time, s.kind, read(s.add), read(s.remove)))
        else:
            parsed.append((s.time, s.kind, [], []))
    return parsed


def run_one(
    program: Program, script: list[tuple[float, str, list, list]], lane: str, trace_mode: str
) -> Run:
    """Drive one engine through the script as the agent protocol does
    (``trlang.runtime.protocol``): a time-only first line starts the tasks."""
    run = Run(lane, trace_mode)
    trace = TRACES[trace_mode]()
    reports: list = []
    if lane == "reference":
        agent = Agent(program, trace=trace, on_report=reports.append, engine="reference")
    else:
        agent = Agent(
            program, trace=trace, on_report=reports.append, engine="fast", **LANES[lane]()
        )
    step = -1
    try:
        with deadline(RUN_TIMEOUT):
            for step, (t, kind, facts, removals) in enumerate(script):
                if kind == "percepts":
                    outs = agent.sense_facts(t, percepts=facts)
                elif kind == "edit":
                    outs = agent.sense_facts(t, add=facts, remove=removals)
                elif not agent.started:
                    outs = agent.sense_facts(t, add=())
                else:
                    outs = agent.advance(t)
                run.outputs.extend((step, o.as_dict()) for o in outs)
                run.event_ends.append(len(trace.events))
    except Exception as e:  # (an engine must never raise: a difference of its own)
        run.crash = f"step {step}: {type(e).__name__}: {e}"
    run.events = trace.events
    run.reports = [
        (r.kind, r.message, r.time, r.task, r.call, str(r.span) if r.span else None)
        for r in reports
    ]
    run.final = final_state(agent) if run.crash is None else {}
    return run


def final_state(agent: Agent) -> dict:
    """What the agent ended with: its actions, tasks (and their stacks),
    facts predicate by predicate in their order, the resource queue."""
    store = agent.store
    tables = store.tables
    facts = {
        f"{k[0]}/{k[1]}": [format_term(f) for f in t.facts.values()]
        for k, t in tables.items()
        if t.facts
    }
    return {
        "actions": [format_term(a) for a in agent.actions],
        "tasks": [t.name for t in agent.tasks],
        "all_facts": dict(sorted(facts.items())),
        "percepts": [format_term(f) for f in store.percept_facts()],
        "beliefs": [format_term(f) for f in store.beliefs.values()],
        "cycle": agent.cycle_no,
        "next_timer": agent.next_timer() if agent.started else None,
        "task_errors": agent.task_errors,
        "stacks": agent.describe_tasks(),
    }


# ---------------------------------------------------------------- comparing


def first_difference(ref: Run, other: Run, script: list[Step]) -> str | None:
    """Where ``other`` first departs from ``ref``, shown; ``None`` if nowhere."""
    if ref.crash != other.crash:
        return f"crash: reference {ref.crash!r}, {other.label} {other.crash!r}"
    found = _first_in(ref.outputs, other.outputs, "output line")
    if found is None and ref.trace == other.trace:
        found = _first_in(ref.events, other.events, "trace event")
    if found is None:
        found = _first_in(ref.reports, other.reports, "report")
    if found is None:
        for key in ref.final:
            if ref.final[key] != other.final.get(key):
                return (
                    f"at the end, {key}:\n  reference: {ref.final[key]!r}\n"
                    f"  {other.label}: {other.final.get(key)!r}"
                )
        return None
    what, index, mine, theirs = found
    where = ""
    step = _step_of(mine) if mine is not None else _step_of(theirs)
    if what == "trace event":
        step = bisect.bisect_right(ref.event_ends, index)
    if step is not None and 0 <= step < len(script):
        where = f" (at step {step}: {json.dumps(script[step].as_json())})"
    return f"{what} {index}{where}:\n  reference: {_show(mine)}\n  {other.label}: {_show(theirs)}"


def _first_in(mine: list, theirs: list, what: str) -> tuple | None:
    for i, (a, b) in enumerate(zip(mine, theirs, strict=False)):
        if a != b:
            return what, i, a, b
    if len(mine) != len(theirs):
        i = min(len(mine), len(theirs))
        return what, i, mine[i] if i < len(mine) else None, theirs[i] if i < len(theirs) else None
    return None


def _step_of(item: object) -> int | None:
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], int):
        return item[0]
    return None


def _show(item: object) -> str:
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], dict):
        return json.dumps(item[1])
    if isinstance(item, dict):
        return json.dumps(item)
    return repr(item) if item is not None else "(nothing)"


@dataclass
class Outcome:
    """The result of one case: its failure (``None``: every run agreed), and
    what the reference did, for the coverage counts."""

    seed: int
    rejected: int
    features: Counter
    dynamic: Counter
    failure: str | None = None
    lane: str | None = None  # the run that differed first
    trace: str | None = None
    path: str | None = None
    seconds: float = 0.0


def check_program(
    program: Program, steps: list[Step], only: tuple[str, str] | None = None
) -> tuple[str | None, tuple[str, str] | None, Run]:
    """Run the reference and the lanes (``only``: one lane and trace) on one
    program; the first difference, the run that made it, the reference's run."""
    script = parse_steps(steps)
    modes = list(TRACES) if only is None else {"continued", only[1]}
    refs = {mode: run_one(program, script, "reference", mode) for mode in modes}
    base = refs["continued"]
    if base.crash is not None:  # (the reference must not raise either)
        return f"crash: the reference raised: {base.crash}", ("reference", "continued"), base
    for mode in ("no_continued", "none"):
        if only is not None and only != ("reference", mode):
            continue
        # a trace changes nothing the engine does: the same run, less what is not kept
        kept = [e for e in base.events if e["event"] != "continued"] if mode != "none" else []
        expected = dataclasses.replace(base, events=kept, trace=mode)
        diff = first_difference(expected, refs[mode], steps)
        if diff is not None:
            return diff, ("reference", mode), base
    for lane in LANES:
        for mode in TRACES:
            if only is not None and only != (lane, mode):
                continue
            other = run_one(program, script, lane, mode)
            diff = first_difference(refs[mode], other, steps)
            if diff is not None:
                return diff, (lane, mode), base
    return None, None, base


def dynamic_counts(ref: Run) -> Counter:
    """What happened in the reference's run, one count per kind (for coverage)."""
    seen: Counter = Counter()
    for e in ref.events:
        kind = e["event"]
        if kind == "task_end":
            kind = f"task_end:{e['reason']}"
        seen[kind] = 1
    for r in ref.reports:
        seen[f"report:{r[0]}"] = 1
    if ref.crash:
        seen["crash"] = 1
    return seen


def check_case(case: Case, out_dir: str | None = None, shrink_it: bool = False) -> Outcome:
    """Check one generated case; on a difference, write it out for replay."""
    started = time.perf_counter()
    program = compile_case(case)
    case = dataclasses.replace(case, steps=tame(program, case.steps))
    failure, where, ref = check_program(program, case.steps)
    outcome = Outcome(case.seed, case.rejected, Counter(set(case.features)), dynamic_counts(ref))
    if failure is not None:
        outcome.lane, outcome.trace = where
        if shrink_it:
            case = shrink(case, where)
            failure = check_program(compile_case(case), case.steps, only=where)[0] or failure
        directory = out_dir or tempfile.mkdtemp(prefix=f"trlang-diff-{case.seed}-")
        note = f"seed {case.seed} (attempt {case.attempt}), {where[0]} with trace {where[1]}:\n{failure}"
        tr, jsonl = write_case(case, directory, note)
        outcome.path = str(tr)
        outcome.failure = (
            f"seed {case.seed}: {where[0]} (trace: {where[1]}) differs from the reference: "
            f"{failure}\ncase written to {tr} and {jsonl}; replay with\n"
            f"  trc run {tr} --percepts {jsonl} --engine reference"
        )
    outcome.seconds = time.perf_counter() - started
    return outcome


def tame(program: Program, steps: list[Step], most: int = UNSETTLED_STEPS) -> list[Step]:
    """The script, cut after the ``most``-th step at which the program does
    not settle (the reference says so: a thousand cycles at one instant). A
    program that remembers and forgets for ever is tested on those steps,
    and costs no more than that."""
    reports: list = []
    agent = Agent(program, on_report=reports.append, engine="reference")
    unsettled = 0
    for i, (t, kind, facts, removals) in enumerate(parse_steps(steps)):
        before = len(reports)
        if kind == "percepts":
            agent.sense_facts(t, percepts=facts)
        elif kind == "edit":
            agent.sense_facts(t, add=facts, remove=removals)
        elif not agent.started:
            agent.sense_facts(t, add=())
        else:
            agent.advance(t)
        unsettled += any(r.kind == "unsettled" for r in reports[before:])
        if unsettled >= most:
            return steps[: i + 1]
    return steps


# ---------------------------------------------------------------- shrinking


def shrink(case: Case, where: tuple[str, str], budget: float = 150.0) -> Case:
    """A smaller case that still fails on the same lane and trace: fewer
    steps, facts, rules, procedures and declarations (each cut kept only if
    the program still compiles and still differs)."""
    stop_at = time.monotonic() + budget

    program = compile_case(case)
    kind = _kind(check_program(program, case.steps, only=where)[0])
    if kind is None:  # (it failed on the first try only: a hang)
        return case

    def fails(source: str, steps: list[Step]) -> bool:
        if time.monotonic() > stop_at:
            return False
        try:
            program = compile_source(source, f"{case.name}.tr")
        except CompileError:
            return False
        if any(program.check_percept(parse_term(f)) for f in _facts_of(steps)):
            return False  # (the agent protocol would leave the fact out: no faithful replay)
        return _kind(check_program(program, steps, only=where)[0]) == kind

    source, steps = case.source, list(case.steps)
    diff = check_program(program, steps, only=where)[0] or ""
    step = re.search(r"\(at step (\d+):", diff)
    if step and fails(source, steps[: int(step.group(1)) + 1]):  # (what follows cannot matter)
        steps = steps[: int(step.group(1)) + 1]
    back = 1  # what the failure needs may be the last steps alone: the shortest such tail
    while back < len(steps):
        if fails(source, steps[-back:]):
            steps = steps[-back:]
            break
        back *= 2
    progress = True
    while progress and time.monotonic() < stop_at:
        progress = False
        # the steps: chunks, halving down to one at a time
        size = max(1, len(steps) // 2)
        while size >= 1:
            i = len(steps) - size
            while i >= 0:
                trial = steps[:i] + steps[i + size :]
                if trial and fails(source, trial):
                    steps, progress = trial, True
                i -= size
            size //= 2
        # the facts of each step
        for i in range(len(steps)):
            for attr in ("percepts", "add", "remove"):
                j = len(getattr(steps[i], attr)) - 1
                while j >= 0:
                    facts = getattr(steps[i], attr)
                    trial_step = dataclasses.replace(steps[i], **{attr: facts[:j] + facts[j + 1 :]})
                    trial = steps[:i] + [trial_step] + steps[i + 1 :]
                    if fails(source, trial):
                        steps, progress = trial, True
                    j -= 1
        # whole procedures, then lines
        lines = source.splitlines()
        for start in reversed([k for k, line in enumerate(lines) if line.endswith("{")]):
            end = next(k for k in range(start, len(lines)) if lines[k] == "}")
            trial_lines = lines[:start] + lines[end + 1 :]
            if fails("\n".join(trial_lines) + "\n", steps):
                lines, progress = trial_lines, True
        k = len(lines) - 1
        while k >= 0:
            if k < len(lines) and not lines[k].endswith("{") and lines[k] != "}":
                trial_lines = lines[:k] + lines[k + 1 :]
                if fails("\n".join(trial_lines) + "\n", steps):
                    lines, progress = trial_lines, True
            k -= 1
        # parts of lines: a rule's conjuncts, updates, while and min_time; a declaration's items
        for k in range(len(lines)):
            for variant in _smaller(lines[k]):
                trial_lines = lines[:k] + [variant] + lines[k + 1 :]
                if fails("\n".join(trial_lines) + "\n", steps):
                    lines[k], progress = variant, True
                    break
        source = "\n".join(lines) + "\n"
    return dataclasses.replace(case, source=source, steps=steps)


def _split_top(text: str, sep: str) -> list[str]:
    """``text`` split at each ``sep`` outside brackets."""
    parts, depth, start, i = [], 0, 0, 0
    while i < len(text):
        ch = text[i]
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif depth == 0 and text.startswith(sep, i):
            parts.append(text[start:i])
            start = i + len(sep)
            i = start
            continue
        i += 1
    parts.append(text[start:])
    return parts


def _smaller(line: str) -> Iterator[str]:
    """Lines like ``line`` with one part left out (for shrinking)."""
    indent = line[: len(line) - len(line.lstrip())]
    body = line.strip()
    if "~>" not in body:
        head, _, rest = body.partition(" ")
        if head in ("percept", "belief", "action", "rel") and "," in rest:
            items = _split_top(rest, ", ")
            for i in range(len(items)):
                yield f"{indent}{head} {', '.join(items[:i] + items[i + 1 :])}"
        return
    left, _, right = body.partition(" ~> ")
    action, _, updates = right.partition(" ++ ")
    if updates:
        yield f"{indent}{left} ~> {action}"
        parts = _split_top(updates, ", ")
        for i in range(len(parts)) if len(parts) > 1 else ():
            yield f"{indent}{left} ~> {action} ++ {', '.join(parts[:i] + parts[i + 1 :])}"
    if action != "()":
        yield f"{indent}{left} ~> (){' ++ ' + updates if updates else ''}"
    guard, extra = left, ""
    for word in (" or_while ", " commit_while ", " min_time "):
        if word in left:
            at = left.index(word)
            guard, extra = left[:at], left[at:]
            break
    tail = f" ~> {right}"
    if extra:
        cut = extra.split(" min_time ")
        yield (
            f"{indent}{guard}{cut[0] if cut[0] else ''}{tail}"
            if len(cut) > 1
            else f"{indent}{guard}{tail}"
        )
        if len(cut) > 1 and cut[0]:
            yield f"{indent}{guard} min_time {cut[1]}{tail}"
    conjuncts = _split_top(guard, " & ")
    for i in range(len(conjuncts)):
        rest = " & ".join(conjuncts[:i] + conjuncts[i + 1 :]) or "true"
        yield f"{indent}{rest}{extra}{tail}"


def _kind(failure: str | None) -> str | None:
    """What sort of difference a failure is (a crash, an output line, a trace
    event, a report, or which part of the end state), so that shrinking keeps
    to the same one."""
    if failure is None:
        return None
    found = re.match(r"crash|output line|trace event|report|at the end, \w+", failure)
    return found.group(0) if found else failure


def _facts_of(steps: list[Step]) -> set[str]:
    return {f for s in steps for f in (*s.percepts, *s.add, *s.remove)}


# ---------------------------------------------------------------- tests

#: constructs each of which the generator must write in at least a few of 200 programs
CONSTRUCTS = (
    "decl_enum", "decl_range", "decl_union", "decl_type_int", "decl_type_num", "decl_type_term",
    "decl_type_list", "decl_percept", "decl_belief", "decl_action", "decl_rel", "resource_decl",
    "static_fact", "initial_belief", "rel_clauses", "rel_recursive", "rel_list_recursive",
    "rel_facts", "rel_unbound", "rel_partial", "rel_ground", "call_percept", "call_belief",
    "call_static", "type_test", "type_enum", "not", "not_conj", "not_local", "forall",
    "eq_bind", "eq_test", "neq", "is", "op_+", "op_-", "op_*", "op_/", "op_//", "op_mod",
    "op_abs", "op_min", "op_max", "cmp_<", "cmp_>", "cmp_=<", "cmp_>=", "cmp_=:=", "cmp_=\\=",
    "list_cons", "member", "append", "length", "task", "now", "float_mix", "float_free",
    "no_action", "prims", "prims_several", "proc_call", "proc_recursive", "timed_repeat",
    "timed_end", "updates", "or_while", "commit_while", "min_time", "min_time_alone",
    "min_time_or_while", "min_time_commit_while", "or_while_min_time", "commit_while_min_time",
    "remember", "forget", "start_task",
    "kill_task", "log", "tasks_1", "tasks_2", "tasks_3", "tasks_4", "atomic", "atomic_call",
    "atomic_nested", "atomic_goal_first", "atomic_root", "plain", "general", "err_arith",
    "err_enum", "err_append", "rel_late_error", "rel_many", "float_clock",
)  # fmt: skip

#: what must happen in the reference's runs of the CI subset
HAPPENINGS = (
    "fired", "refired", "continued", "start", "stop", "remember", "forget", "acquire",
    "wait", "release", "task_start", "task_end:error", "task_end:killed", "log",
    "report:task_error", "report:task_refused",
)  # fmt: skip


def coverage(seeds: range, steps: int = 20) -> tuple[Counter, int]:
    """How many of the programs of ``seeds`` have each construct; the rejects."""
    counts: Counter = Counter()
    rejected = 0
    for seed in seeds:
        case = generate(seed, steps=steps)
        counts.update(set(case.features))
        rejected += case.rejected
    return counts, rejected


def test_the_generator_writes_every_construct() -> None:
    counts, rejected = coverage(range(200))
    missing = {c: counts[c] for c in CONSTRUCTS if counts[c] < 3}
    assert not missing, f"constructs written fewer than 3 times in 200 programs: {missing}"
    assert rejected / (200 + rejected) < 0.10, f"the checker rejected {rejected} programs"
    assert 40 <= counts["plain"] <= 110, counts["plain"]


def test_the_generator_depends_on_the_seed_alone() -> None:
    a, b = generate(11, steps=50), generate(11, steps=50)
    assert (a.source, a.steps, a.attempt) == (b.source, b.steps, b.attempt)
    assert generate(12, steps=50).source != a.source


def test_a_case_written_out_replays_with_the_agent_protocol(tmp_path: Path) -> None:
    import io

    from trlang.program import load_program
    from trlang.runtime.protocol import run_protocol

    for seed in range(3, 100):  # (a case with a few output lines)
        case = generate(seed, steps=120)
        ref = run_one(compile_case(case), parse_steps(case.steps), "reference", "none")
        if len(ref.outputs) >= 5:
            break
    tr, jsonl = write_case(case, tmp_path)
    out = io.StringIO()
    agent = Agent(load_program(tr), engine="reference", on_report=lambda r: None)
    with jsonl.open(encoding="utf-8") as lines:
        assert run_protocol(agent, lines, out, lambda m: None) == 0
    replayed = [json.loads(line) for line in out.getvalue().splitlines()]
    assert replayed == [o for _, o in ref.outputs]
    assert ref.outputs, "a case with no output line shows nothing"


def test_a_difference_is_found_and_written_out(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    # break the fast engine: a frame keeps its choice whatever changed
    monkeypatch.setattr("trlang.fast.engine.kept", lambda frame, changed: frame.marks is not None)
    for seed in range(40):
        outcome = check_case(generate(seed, steps=100), out_dir=str(tmp_path))
        if outcome.failure is not None:
            break
    assert outcome.failure is not None, "a broken engine went unnoticed"
    assert f"seed {outcome.seed}" in outcome.failure and outcome.path in outcome.failure
    assert Path(outcome.path).exists() and Path(outcome.path).with_suffix(".jsonl").exists()


@functools.cache
def ci_outcome(seed: int) -> Outcome:
    """The check of one case of the CI subset (made once per test session)."""
    return check_case(generate(seed, steps=CI_STEPS, without=CI_WITHOUT))


@pytest.mark.parametrize("seed", range(CI_PROGRAMS))
def test_fast_engine_agrees_with_the_reference(seed: int) -> None:
    outcome = ci_outcome(seed)
    assert outcome.failure is None, outcome.failure


def test_the_programs_make_everything_happen() -> None:
    # (what the reference did on the CI subset's programs)
    seen: Counter = Counter()
    for seed in range(CI_PROGRAMS):
        seen.update(ci_outcome(seed).dynamic)
    missing = [h for h in HAPPENINGS if not seen[h]]
    assert not missing, f"never happened in {CI_PROGRAMS} programs: {missing}"
    assert not seen["crash"]


#: programs the engines' counts of a guard's search are compared on
SEARCH_PROGRAMS = 60


@pytest.mark.parametrize("most", [0])  # (0: with the rule for ground calls broken, seed 28 differs)
def test_the_engines_count_a_guards_search_alike(
    monkeypatch: pytest.MonkeyPatch, most: int
) -> None:
    """``MAX_GUARD_RETRIES`` set low, so that generated guards pass it: the
    fast engine (lanes, caches, fused tests, ``holding(_)`` asked once) must
    count each guard's backtracks as the meaning does, and so fail the same
    guards at the same cycles, and no others."""
    monkeypatch.setattr("trlang.limits.MAX_GUARD_RETRIES", most)
    failed = 0
    for seed in range(SEARCH_PROGRAMS):
        case = generate(seed, steps=60, without=CI_WITHOUT)
        program = compile_case(case)
        failure, where, ref = check_program(
            program, tame(program, case.steps), only=("fast", "none")
        )
        assert failure is None, f"seed {seed}: {where}: {failure}"
        failure = check_program(program, tame(program, case.steps), only=("full", "none"))[0]
        assert failure is None, f"seed {seed} (full evaluation): {failure}"
        failed += any("backtracked more than" in str(r) for r in ref.reports)
    assert failed >= 3, f"only {failed} of {SEARCH_PROGRAMS} programs passed the limit"


@pytest.mark.slow
def test_fast_engine_agrees_on_thousands_of_programs() -> None:
    summary = run_many(range(SLOW_PROGRAMS), SLOW_STEPS, jobs=2, quiet=True)
    assert not summary["failures"], "\n\n".join(summary["failures"])


# ---------------------------------------------------------------- many cases


def _worker(args: tuple[int, int, str | None, bool, frozenset[str]]) -> Outcome:
    seed, steps, out_dir, shrink_it, without = args
    if sys.getrecursionlimit() < RECURSION_LIMIT:
        sys.setrecursionlimit(RECURSION_LIMIT)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY or soft > WORKER_MEMORY:
        resource.setrlimit(resource.RLIMIT_AS, (WORKER_MEMORY, hard))
    try:
        case = generate(seed, steps=steps, without=without)
    except RuntimeError as e:  # every sub-seed rejected
        return Outcome(seed, 20, Counter(), Counter(), failure=f"seed {seed}: {e}")
    except Exception as e:  # (the generator's own bug: reported, the run goes on)
        return Outcome(seed, 0, Counter(), Counter(), failure=f"seed {seed}: generator: {e!r}")
    return check_case(case, out_dir, shrink_it)


def run_many(
    seeds: range,
    steps: int,
    jobs: int = 1,
    out_dir: str | None = None,
    shrink_it: bool = False,
    quiet: bool = False,
    without: frozenset[str] = frozenset(),
) -> dict:
    """Check every seed (over ``jobs`` processes); a summary: programs,
    rejects, construct and happening counts, failures, wall time."""
    started = time.perf_counter()
    features: Counter = Counter()
    dynamic: Counter = Counter()
    failures: list[str] = []
    rejected = done = 0
    slowest: list[tuple[float, int]] = []
    work = [(seed, steps, out_dir, shrink_it, without) for seed in seeds]
    pool = multiprocessing.get_context("fork").Pool(jobs) if jobs > 1 else None
    results = pool.imap_unordered(_worker, work, chunksize=4) if pool else map(_worker, work)
    every = max(1, len(work) // 20)
    try:
        for outcome in results:
            done += 1
            rejected += outcome.rejected
            features.update(outcome.features)
            dynamic.update(outcome.dynamic)
            slowest = sorted([*slowest, (outcome.seconds, outcome.seed)], reverse=True)[:5]
            if outcome.failure is not None:
                failures.append(outcome.failure)
                if not quiet:
                    print(f"FAIL {outcome.failure}", flush=True)
            if not quiet and (done % every == 0 or done == len(work)):
                elapsed = time.perf_counter() - started
                print(
                    f"{done}/{len(work)} programs, {len(failures)} failing, "
                    f"{rejected} rejected, {elapsed:.0f} s",
                    flush=True,
                )
    finally:
        if pool is not None:
            pool.terminate()
    return {
        "programs": done,
        "rejected": rejected,
        "features": features,
        "dynamic": dynamic,
        "failures": failures,
        "seconds": time.perf_counter() - started,
        "slowest": slowest,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--programs", type=int, default=200)
    parser.add_argument("--steps", type=int, default=SLOW_STEPS)
    parser.add_argument("--seed", type=int, default=0, help="the first seed")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", help="where failing cases are written (default: temp dirs)")
    parser.add_argument("--shrink", action="store_true", help="shrink failing cases first")
    parser.add_argument(
        "--without",
        default="",
        help="constructs to leave out, to look past a known difference (comma-separated: "
        + "; ".join(f"{k}: {v}" for k, v in OPTIONAL.items())
        + ")",
    )
    args = parser.parse_args(argv)
    seeds = range(args.seed, args.seed + args.programs)
    without = frozenset(w for w in args.without.split(",") if w)
    if not without <= set(OPTIONAL):
        parser.error(f"--without takes {', '.join(OPTIONAL)}")
    summary = run_many(seeds, args.steps, args.jobs, args.out, args.shrink, without=without)
    total = summary["programs"] + summary["rejected"]
    print(f"\n{summary['programs']} programs x {args.steps} steps in {summary['seconds']:.0f} s")
    print(
        f"rejected by the checker: {summary['rejected']} of {total} generated "
        f"({summary['rejected'] / max(1, total):.1%})"
    )
    print("slowest: " + ", ".join(f"seed {s} {t:.1f} s" for t, s in summary["slowest"]))
    print("\nprograms with each construct:")
    features = summary["features"]
    for name in sorted(set(CONSTRUCTS) | set(features)):
        print(f"  {name:24} {features[name]}")
    print("\nprograms in whose reference run each happened:")
    for name, count in sorted(summary["dynamic"].items()):
        print(f"  {name:24} {count}")
    print(f"\n{len(summary['failures'])} failing")
    for failure in summary["failures"]:
        print("\n" + failure)
    return 1 if summary["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
