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
    """An error while a program runs (bad arithmetic, a task with no rule)."""
