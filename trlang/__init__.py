"""trlang: a multi-tasking teleo-reactive (TR) language, its toolchain and runtime.

The public API (``docs/api.md`` has the whole of it, with an example)::

    import trlang

    agent = trlang.load("seeker.tr")                 # or trlang.load(source=TEXT)
    for output in agent.sense(0.0, ["see(right)"]):
        print(output.start)                          # ['turn(right)']

``load`` parses, checks and compiles a program (``CompileError`` lists every
diagnostic as ``file:line:col``) and returns a running ``Agent``; its
``sense`` takes percepts as text or terms, checked as the agent protocol
checks them (``PerceptError``), and returns each cycle's ``CycleOutput``.
A running program's errors reach ``on_report`` as typed ``Report`` records.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from importlib import metadata
from pathlib import Path

from trlang.errors import (
    CheckError,
    CompileError,
    Diagnostic,
    PerceptError,
    Report,
    TermSyntaxError,
    TRError,
    TRRuntimeError,
    TRSyntaxError,
)
from trlang.program import Program, compile_source, load_program
from trlang.runtime.agent import ENGINES, Agent, CycleOutput
from trlang.runtime.trace import Trace
from trlang.terms import format_term, parse_term

try:
    __version__ = metadata.version("trlang")
except metadata.PackageNotFoundError:  # (run from a source tree, not installed)
    __version__ = "0+unknown"

__all__ = [
    "ENGINES",
    "Agent",
    "CheckError",
    "CompileError",
    "CycleOutput",
    "Diagnostic",
    "PerceptError",
    "Program",
    "Report",
    "TRError",
    "TRRuntimeError",
    "TRSyntaxError",
    "TermSyntaxError",
    "Trace",
    "compile_source",
    "format_term",
    "load",
    "load_program",
    "parse_term",
]

TaskSpec = Mapping[str, object] | Iterable[tuple[str, object]]


def load(
    path: str | Path | None = None,
    *,
    source: str | None = None,
    tasks: TaskSpec | None = None,
    engine: str = "fast",
    trace: Trace | None = None,
    on_report: Callable[[Report], None] | None = None,
) -> Agent:
    """A running agent of the program in the file ``path`` (or the text
    ``source``). ``tasks`` (``{name: call}`` or ``(name, call)`` pairs, each
    call a term or its text, e.g. ``{"main": "seek"}``) replace the program's
    ``task`` declarations. ``engine`` is ``"fast"`` or ``"reference"``.
    Raises ``CompileError`` (with every diagnostic) for a program with
    errors, ``TermSyntaxError`` for a task call that is not one of its
    procedures, ``OSError`` if the file cannot be read."""
    if (path is None) == (source is None):
        raise TypeError("load() takes a path or source=TEXT, not both or neither")
    program = load_program(path) if path is not None else compile_source(source or "", "<source>")
    calls = None
    if tasks is not None:
        pairs = tasks.items() if isinstance(tasks, Mapping) else tasks
        calls = [(name, _task_call(program, call)) for name, call in pairs]
    return Agent(program, tasks=calls, trace=trace, on_report=on_report, engine=engine)


def _task_call(program: Program, call: object) -> object:
    if isinstance(call, str):
        return program.parse_call(call)
    problem = program.check_call(call)
    if problem is not None:
        raise TermSyntaxError(problem)
    return call
