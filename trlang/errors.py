"""Diagnostics: every error and warning a user sees names ``file:line:col``.

One exception hierarchy (``TRError``) for everything the toolchain reports, and
``Diagnostic`` records that print the way compilers do: the location, the
message, the source line and a caret under the offending column.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Span:
    """A region of source text; lines and columns count from 1."""

    file: str
    line: int
    col: int
    end_line: int
    end_col: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


NO_SPAN = Span("<unknown>", 0, 0, 0, 0)


@dataclass(frozen=True)
class Diagnostic:
    """One error or warning at a place in a source file."""

    severity: str  # "error" or "warning"
    message: str
    span: Span

    def format(self, source: str | None = None) -> str:
        """``file:line:col: error: message``, then the line and a caret."""
        head = f"{self.span}: {self.severity}: {self.message}"
        if source is None or self.span.line <= 0:
            return head
        lines = source.splitlines()
        if self.span.line > len(lines):
            return head
        text = lines[self.span.line - 1].rstrip("\n")
        width = 1
        if self.span.end_line == self.span.line and self.span.end_col > self.span.col:
            width = self.span.end_col - self.span.col
        caret = " " * (self.span.col - 1) + "^" + "~" * (width - 1)
        return f"{head}\n    {text}\n    {caret}"


class TRError(Exception):
    """Base of every error the toolchain raises on a user's input."""


@dataclass
class CompileError(TRError):
    """A program did not parse or check: carries every diagnostic found."""

    diagnostics: list[Diagnostic] = field(default_factory=list)
    source: str | None = None

    def __str__(self) -> str:
        return "\n".join(d.format(self.source) for d in self.diagnostics)


class TRSyntaxError(CompileError):
    """The text is not in the language's grammar."""


class CheckError(CompileError):
    """The text parsed but breaks a static rule (declarations, types, bindings)."""


class TermSyntaxError(TRError):
    """A term given at run time (a percept, a ``--task`` call) does not parse."""


class TRRuntimeError(TRError):
    """An error while a program runs (bad arithmetic, a task with no rule);
    ``span`` is the rule or call where it arose, once the runtime knows it."""

    def __init__(self, message: str, span: Span | None = None, bindings: tuple = ()) -> None:
        super().__init__(message)
        self.message = message
        self.span = span
        self.bindings: tuple[tuple[str, str], ...] = bindings  # (name, value) where it arose


class PerceptError(TRError, ValueError):
    """Facts given to ``Agent.sense`` that the agent protocol would reject:
    each problem, as the protocol reports it."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = problems


@dataclass(frozen=True)
class Report:
    """Something a running program tells its user, as a typed record: a task
    that ended with an error, an update that failed, a ``log``, a program
    that does not settle. ``span`` is where in the program it arose."""

    kind: str  # "task_error", "update_error", "task_refused", "unsettled", "log"
    message: str
    time: float
    task: str | None = None
    call: str | None = None  # the procedure and its arguments, as text
    span: Span | None = None
    bindings: tuple[tuple[str, str], ...] = ()  # the variables bound where it arose

    @property
    def is_error(self) -> bool:
        return self.kind != "log"

    def __str__(self) -> str:
        if self.kind == "log":
            return f"log: {self.task}: {self.message}"
        where = f"{self.span}: " if self.span is not None else ""
        if self.task is None:
            return f"{where}error: {self.message} (at time {self.time:g})"
        context = [f"task {self.task}"]
        if self.call is not None:
            context.append(f"in {self.call}")
        context.append(f"at time {self.time:g}")
        if self.bindings:
            context.append("with " + ", ".join(f"{n} = {v}" for n, v in self.bindings))
        return f"{where}error: {self.message} ({', '.join(context)})"

    def format(self, source: str | None = None) -> str:
        """``str(self)``, then the source line and a caret under the place."""
        if self.span is None or self.kind == "log":
            return str(self)
        shown = Diagnostic("error", self.message, self.span).format(source)
        return str(self) + shown[len(f"{self.span}: error: {self.message}") :]
