"""Every example of docs/language.md and docs/tutorial.md, run as the docs say.

An example is a fenced block with the info string ``tr`` (a whole program),
and the blocks that follow it up to the next ``tr`` block or heading:

- ``percepts [ARGS]``: JSON lines of the agent protocol. The example is run
  as ``trc run example.tr --percepts example.jsonl ARGS`` (``ARGS``, split
  as a shell would, are more options: ``--task a=p(1)``,
  ``--trace-continued``, ``--engine reference``).
- ``output``: exactly what that prints on standard output.
- ``trace``: exactly the lines of the trace (the run gets ``--trace``).
- ``stderr`` or ``stderr exit=N``: exactly what is printed on standard
  error, and the exit status (default 0; 1 for a ``tr error`` program).

Without a ``percepts`` block the program is only checked (``trc check
example.tr``): it must pass, or, for ``tr error``, fail (exit 1). Standard
error must be empty where no ``stderr`` block says what it holds, and
standard output must be empty for ``trc check``.

Each example runs in a directory of its own with the program in
``example.tr`` (and the percepts in ``example.jsonl``), so that the file
names in messages are those the docs show. ``trc`` is ``sys.executable -m
trlang.cli``. Starting a Python that imports trlang and builds the grammar
costs most of a second, so, where ``os.fork`` is available, one such
process is started for all the examples and each example runs
``trlang.cli.main`` in a fork of it: a process of its own, with its own
standard streams and exit status, that skips the start-up. A few examples
(``test_plain_trc_gives_the_same``) are also run as plain ``python -m
trlang.cli`` processes, and ``TRLANG_DOCS_PLAIN=1`` runs them all so.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
#: each doc and the fewest examples it may have (so that a change to the
#: format cannot make the extraction silently find none)
MIN_EXAMPLES = {"language.md": 40, "tutorial.md": 8}
PROGRAM, PERCEPTS, TRACE = "example.tr", "example.jsonl", "trace.jsonl"
ATTACHED = ("percepts", "output", "trace", "stderr")


@dataclass
class Example:
    doc: str
    number: int  # from 1, in the doc
    heading: str
    line: int  # of the ``tr`` fence
    program: str
    error: bool = False  # ```tr error
    percepts: str | None = None
    args: list[str] = field(default_factory=list)
    output: str | None = None
    trace: str | None = None
    stderr: str | None = None
    exit: int | None = None

    @property
    def id(self) -> str:
        return f"{self.doc}#{self.number} {self.heading}"

    @property
    def runs(self) -> bool:
        return self.percepts is not None

    @property
    def expected_exit(self) -> int:
        if self.exit is not None:
            return self.exit
        return 1 if self.error else 0

    def argv(self) -> list[str]:
        if not self.runs:
            return ["check", PROGRAM]
        argv = ["run", PROGRAM, "--percepts", PERCEPTS, *self.args]
        if self.trace is not None:
            argv += ["--trace", TRACE]
        return argv


_FENCE = re.compile(r"^(`{3,})\s*(.*?)\s*$")
_HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$")


def fenced_blocks(text: str) -> list[tuple[int, str, str, str]]:
    """Every fenced block, as (its line, its info string, its text, the
    heading above it), and each heading as a block with the info string ``#``."""
    blocks = []
    heading = ""
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        fence = _FENCE.match(lines[i])
        if fence is None:
            heading_match = _HEADING.match(lines[i])
            if heading_match:
                heading = heading_match.group(1)
                blocks.append((i + 1, "#", "", heading))  # (a heading ends an example)
            i += 1
            continue
        ticks, info = fence.groups()
        start = i
        i += 1
        body: list[str] = []
        while i < len(lines) and not re.fullmatch(ticks + "`*\\s*", lines[i]):
            body.append(lines[i])
            i += 1
        if i == len(lines):
            raise ValueError(f"line {start + 1}: the block is not closed")
        i += 1
        text_of = "".join(line + "\n" for line in body)
        blocks.append((start + 1, info, text_of, heading))
    return blocks


def examples_of(doc: str) -> list[Example]:
    """The examples of a doc, in order; a malformed one raises ``ValueError``."""
    found: list[Example] = []
    current: Example | None = None
    for line, info, text, heading in fenced_blocks((DOCS / doc).read_text(encoding="utf-8")):
        words = info.split()
        kind = words[0] if words else ""
        if kind == "#":
            current = None
        elif kind == "tr":
            if words[1:] not in ([], ["error"]):
                raise ValueError(f"{doc}:{line}: unknown info string {info!r}")
            current = Example(
                doc, len(found) + 1, heading, line, text, error=words[1:] == ["error"]
            )
            found.append(current)
        elif kind in ATTACHED:
            if current is None or getattr(current, kind) is not None:
                raise ValueError(f"{doc}:{line}: a {kind!r} block that follows no tr block")
            setattr(current, kind, text)
            rest = info[len(kind) :].strip()
            if kind == "percepts":
                current.args = shlex.split(rest)
            elif kind == "stderr" and rest:
                exit_match = re.fullmatch(r"exit=(\d+)", rest)
                if exit_match is None:
                    raise ValueError(f"{doc}:{line}: unknown info string {info!r}")
                current.exit = int(exit_match.group(1))
            elif rest:
                raise ValueError(f"{doc}:{line}: unknown info string {info!r}")
    for ex in found:
        if ex.runs and ex.output is None and ex.expected_exit != 1:
            raise ValueError(f"{doc}:{ex.line}: an example that runs needs an output block")
        if not ex.runs and (ex.output is not None or ex.trace is not None):
            raise ValueError(f"{doc}:{ex.line}: output or trace without a percepts block")
    return found


EXAMPLES = [ex for doc in MIN_EXAMPLES for ex in examples_of(doc)]


# ---------------------------------------------------------------- running trc

#: the process the forks are made from: trlang imported, the grammar built
_SERVER = r"""
import json, os, sys, traceback
from trlang.cli import main
import trlang.fast.engine, trlang.runtime.protocol, trlang.runtime.reference, trlang.runtime.trace
from trlang.grammar.parser import parse_program
parse_program("percept p")  # (Lark builds its parser at the first parse)
jobs = json.loads(open(sys.argv[1], encoding="utf-8").read())
statuses = []
for cwd, argv in jobs:
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            os.chdir(cwd)
            for fd, name, flags in (
                (0, os.devnull, os.O_RDONLY),
                (1, "stdout.txt", os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                (2, "stderr.txt", os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
            ):
                opened = os.open(name, flags, 0o644)
                os.dup2(opened, fd)
                os.close(opened)
            try:
                code = main(argv)
            except SystemExit as e:
                code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
            except BaseException:
                traceback.print_exc()
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    statuses.append(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
open(sys.argv[2], "w", encoding="utf-8").write(json.dumps(statuses))
"""


@dataclass
class Result:
    exit: int
    stdout: str
    stderr: str
    trace: str | None


def _prepare(ex: Example, where: Path) -> Path:
    where.mkdir(parents=True)
    (where / PROGRAM).write_text(ex.program, encoding="utf-8")
    if ex.percepts is not None:
        (where / PERCEPTS).write_text(ex.percepts, encoding="utf-8")
    return where


def _trace_of(where: Path) -> str | None:
    path = where / TRACE
    return path.read_text(encoding="utf-8") if path.exists() else None


def run_plain(ex: Example, where: Path) -> Result:
    """``python -m trlang.cli ...`` in a process of its own."""
    _prepare(ex, where)
    done = subprocess.run(
        [sys.executable, "-m", "trlang.cli", *ex.argv()],
        capture_output=True,
        text=True,
        encoding="utf-8",
        cwd=where,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )
    return Result(done.returncode, done.stdout, done.stderr, _trace_of(where))


def run_forked(examples: list[Example], base: Path) -> dict[str, Result]:
    """Every example in a fork of one process that has loaded trlang."""
    dirs = [_prepare(ex, base / f"ex{i}") for i, ex in enumerate(examples)]
    jobs, statuses = base / "jobs.json", base / "statuses.json"
    jobs.write_text(json.dumps([[str(d), ex.argv()] for d, ex in zip(dirs, examples, strict=True)]))
    done = subprocess.run(
        [sys.executable, "-c", _SERVER, str(jobs), str(statuses)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    results = {}
    for ex, where, code in zip(examples, dirs, json.loads(statuses.read_text()), strict=True):
        results[ex.id] = Result(
            code,
            (where / "stdout.txt").read_text(encoding="utf-8"),
            (where / "stderr.txt").read_text(encoding="utf-8"),
            _trace_of(where),
        )
    return results


def run_all(examples: list[Example], base: Path) -> dict[str, Result]:
    if hasattr(os, "fork") and not os.environ.get("TRLANG_DOCS_PLAIN"):
        return run_forked(examples, base)
    return {ex.id: run_plain(ex, base / f"ex{i}") for i, ex in enumerate(examples)}


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Result]:
    return run_all(EXAMPLES, tmp_path_factory.mktemp("docs"))


def assert_as_documented(ex: Example, got: Result) -> None:
    where = f"{ex.doc}:{ex.line}: {' '.join(['trc', *ex.argv()])}"
    if ex.runs:
        assert got.stdout == (ex.output or ""), f"{where}: standard output"
    else:
        assert got.stdout == "", f"{where}: trc check printed on standard output"
    if ex.trace is not None:
        assert got.trace == ex.trace, f"{where}: the trace"
    assert got.stderr == (ex.stderr or ""), f"{where}: standard error"
    assert got.exit == ex.expected_exit, f"{where}: exit status\n{got.stderr}"


# ---------------------------------------------------------------- the tests


@pytest.mark.parametrize("doc", list(MIN_EXAMPLES))
def test_each_doc_has_its_examples(doc: str) -> None:
    found = [ex for ex in EXAMPLES if ex.doc == doc]
    assert len(found) >= MIN_EXAMPLES[doc], [ex.id for ex in found]
    assert any(ex.runs for ex in found) and any(not ex.runs for ex in found)


@pytest.mark.parametrize("ex", EXAMPLES, ids=[ex.id for ex in EXAMPLES])
def test_example(ex: Example, results: dict[str, Result]) -> None:
    assert_as_documented(ex, results[ex.id])


def _plain_sample() -> list[Example]:
    """In each doc: the first example that runs, and the first that fails."""
    sample = []
    for doc in MIN_EXAMPLES:
        mine = [ex for ex in EXAMPLES if ex.doc == doc]
        for pick in (lambda ex: ex.runs, lambda ex: ex.expected_exit != 0):
            chosen = next((ex for ex in mine if pick(ex)), None)
            if chosen is not None and chosen not in sample:
                sample.append(chosen)
    return sample


@pytest.mark.parametrize("ex", _plain_sample(), ids=lambda ex: ex.id)
def test_plain_trc_gives_the_same(ex: Example, tmp_path: Path) -> None:
    assert_as_documented(ex, run_plain(ex, tmp_path / "ex"))
