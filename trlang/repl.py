"""``trc repl``: query and steer a running TR program.

The ``Repl`` class turns one input line into its output text (``handle``), so
that it can be tested without a terminal; ``run_repl`` wraps it in a
prompt_toolkit session with completion and a history file.

Without ``--world`` the REPL is the agent's only driver: the user injects
percepts with ``+fact`` / ``-fact`` and moves the virtual clock with ``step``
and ``run``. With ``--world symbolic|pybullet`` it drives that world's
session (found through ``trlang.worlds``: the robot's ``WorldSession``)
instead: ``step`` and ``run`` step the world's hierarchy, the percepts come
from the world alone, and ``move BLOCK PLACE`` is the person's hand.

``reload`` reads the program's file again and goes on with the new program
(``Repl.cmd_reload`` says what is kept); ``listing`` shows its procedures and
relations as written. The terminal highlights what is typed with
``trlang.highlight.TRReplLexer``.

An error prints as one line with one prefix: ``error: ...``, or, where the
error has a place in the text typed, ``<query>:1:6: error: ...`` as ``trc
check`` prints a program's errors.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from trlang import ast
from trlang.checker import check_guard, suggest
from trlang.compiler import guard_vars
from trlang.errors import CheckError, CompileError, TRError, TRRuntimeError
from trlang.grammar.parser import parse_guard, parse_program
from trlang.program import Program, compile_source
from trlang.query import query
from trlang.runtime.agent import Agent, CycleOutput
from trlang.runtime.trace import Trace
from trlang.symbols import ACTION, BELIEF, FACT, PERCEPT, REL
from trlang.terms import Var, format_term, functor_of, parse_term, undo, unify

#: the most timer events one ``step`` or ``run`` goes through (Ctrl-C stops
#: it sooner): a repeating timed sequence has no last event, and a thousand
#: events already print a few thousand lines; ``run`` again goes on from there
MAX_EVENTS = 1_000

HELP = {
    "?-": "?- GUARD         every solution of the guard (a bare guard works too)",
    "why": "why TASK         the rule chosen at each level of the task's stack, with bindings",
    "+": "+FACT            add a percept (or remember a declared belief)",
    "-": "-FACT            remove a percept (or forget the beliefs matching FACT)",
    "step": "step [N]         advance the clock to the next N timer events (default 1)",
    "run": "run [SECONDS]    advance the clock by SECONDS, or through every pending timer",
    "pause": "pause            the clock is virtual: it stands still between commands",
    "tasks": "tasks            every task's stack, rules and resources; the resource queue",
    "start": "start NAME=CALL  start a task",
    "kill": "kill NAME        kill a task",
    "trace": "trace on|off     print trace events as they happen",
    "actions": "actions          the actions now running",
    "beliefs": "beliefs [PATTERN] the percepts, beliefs and facts (those matching PATTERN)",
    "move": "move BLOCK PLACE the person's hand: put BLOCK on PLACE (with --world only)",
    "world": "world            the world's layout and the goal (with --world only)",
    "reload": "reload           read the program's file again: keep the clock, the percepts "
    "and beliefs that fit; restart the tasks",
    "listing": "listing [NAME]   a procedure's or relation's source lines; or all of them, "
    "with their arities",
    "help": "help [COMMAND]   this list, or one command's line",
    "quit": "quit             leave (Ctrl-D too)",
}
WORLD_HELP = {
    **HELP,
    "+": "+FACT            remember a declared belief (percepts come from the world: see move)",
    "-": "-FACT            forget the beliefs matching FACT (percepts come from the world)",
    "step": "step [N]         N steps of the world: each to its next event (symbolic) "
    "or 50 ms (pybullet)",
    "run": "run [SECONDS]    run the world SECONDS, or until the goal holds and all is quiet; "
    "Ctrl-C stops it",
    "pause": "pause            the world stands still between commands",
    "move": "move BLOCK PLACE the person's hand: put BLOCK on PLACE now, if legal; "
    "the program sees it at once",
    "world": "world            the world's layout, what is running, and the goal",
    "reload": "reload           (without --world only: in a world, quit and start again)",
}
"""The help of a world session (``--world``): the same commands, some of them different."""
COMMANDS = [c for c in HELP if c not in ("?-", "+", "-")] + ["exit"]


def format_solution(bindings: dict[str, object]) -> str:
    if not bindings:
        return "true."
    return ", ".join(f"{name} = {format_term(value)}" for name, value in bindings.items())


def format_event(event: dict) -> str:
    """One trace event on one readable line."""
    e = dict(event)
    head = f"[t={_t(e.pop('time', 0.0))} #{e.pop('cycle', 0)}] {e.pop('event', '?')}"
    parts = []
    task = e.pop("task", None)
    if "proc" in e:
        args = e.pop("args", [])
        parts.append(f"{e.pop('proc')}({', '.join(args)})" if args else e.pop("proc"))
    if "rule" in e:
        parts.append(f"rule {e.pop('rule')} (line {e.pop('line', '?')})")
    for key in ("action", "fact", "call", "message"):
        if key in e:
            parts.append(str(e.pop(key)))
    if "resources" in e:
        parts.append("resources " + ", ".join(e.pop("resources")))
    parts.extend(f"{k}={v}" for k, v in e.items())
    if task is not None:
        parts.append(f"[task {task}]")
    return " ".join([head, *parts])


N = TypeVar("N", int, float)


def _t(time: float) -> str:
    return f"{float(time):g}" if float(time) != int(time) else f"{float(time):.1f}"


def _capped(now: float) -> str:
    return f"stopped after {MAX_EVENTS} timer events at t={_t(now)}: run or step again to go on"


class Repl:
    """The REPL's state and commands; ``handle`` is all a terminal needs.

    With ``world`` (``"symbolic"`` or ``"pybullet"``, or another world of the
    ``trlang.worlds`` entry points) the agent runs on that world in
    ``scenario`` (see ``trlang.worlds``; ``WorldError`` if it is not
    installed, the world's own error for a bad scenario: the robot's
    ``ScenarioError``). ``live``, when set, receives each
    line said while a command runs (a world's events, trace lines) at once,
    instead of with the command's output; ``run_repl`` sets it to print.
    """

    def __init__(
        self,
        program: Program,
        tasks: Iterable[tuple[str, object]] | None = None,
        *,
        world: str | None = None,
        scenario: str | None = None,
        person: bool = True,
        live: Callable[[str], None] | None = None,
        engine: str = "fast",
    ):
        self.program = program
        self.engine = engine
        self.declared = None if tasks is None else list(tasks)
        """The tasks given instead of the program's ``task`` declarations (``--task``)."""
        self.trace = Trace()
        self.tracing = False
        self.live: Callable[[str], None] | None = None
        self._messages: list[str] = []
        self.trace.listeners.append(self._on_event)
        self.done = False
        self._names = _binding_names(program)
        self._interrupted = False
        self.session = None
        if world is None:
            self.agent = Agent(
                program,
                tasks=self.declared,
                trace=self.trace,
                on_report=lambda report: self._say(str(report)),
                engine=engine,
            )
            self.help = HELP
            self.startup = self._format_outputs(self.agent.sense(0.0), quiet=True)
        else:
            from trlang.worlds import find_world  # (a world loads only when asked for)

            self.session = find_world(world).open_session(
                program,
                scenario,
                self.declared,
                trace=self.trace,
                report=self._say,
                person=person,
                engine=engine,
            )
            self.agent = self.session.agent
            self.help = WORLD_HELP
            lines = [*self.session.header(), f"t={_t(self.session.time)}: world: "]
            lines[-1] += self.session.describe().replace("\n", "\n  ")
            lines += [*self._messages, *self.session.backlog]
            self._messages.clear()
            self.session.backlog.clear()
            self.session.say = self._say
            self.startup = "\n".join([*lines, f"actions: {self._actions_text()}"])
        self.live = live

    # ------------------------------------------------------------ plumbing

    def prompt(self) -> str:
        now = self.session.time if self.session is not None else self.agent.now
        return f"t={_t(now)}> "

    def close(self) -> None:
        """Free the world (its PyBullet clients); the REPL is done with it."""
        if self.session is not None:
            self.session.close()

    def _say(self, line: str) -> None:
        """A line said while a command runs: printed at once when ``live``."""
        if self.live is not None:
            self.live(line)
        else:
            self._messages.append(line)

    def _on_event(self, event: dict) -> None:
        if self.tracing:
            self._say(format_event(event))

    def _stop_requested(self) -> bool:
        return self._interrupted

    @contextmanager
    def _ctrl_c_stops(self) -> Iterator[None]:
        """While a world runs, Ctrl-C asks it to stop between two steps (so that no
        hierarchy update is cut in half) instead of raising KeyboardInterrupt."""
        self._interrupted = False

        def stop(signum, frame) -> None:
            self._interrupted = True

        try:
            previous = signal.signal(signal.SIGINT, stop)
        except ValueError:  # not the main thread: Ctrl-C cannot reach us anyway
            previous = None
        try:
            yield
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)

    def handle(self, line: str) -> str:
        """Run one command; its output (never raises)."""
        self._messages.clear()
        try:
            result = self._dispatch(line)
        except TRError as e:
            result = error_line(e)
        except KeyboardInterrupt:
            now = self.session.time if self.session is not None else self.agent.now
            result = f"interrupted at t={_t(now)}"
        except RecursionError:
            result = (
                "error: too deep a recursion: a term that contains itself "
                "(as X = f(X) makes), or a relation that calls itself without end"
            )
        except Exception as e:  # the REPL never dies of a command
            result = f"error: {type(e).__name__}: {_first_line(str(e))}"
        lines = [*self._messages, result] if result else list(self._messages)
        self._messages.clear()
        return printable("\n".join(lines))

    def _dispatch(self, typed: str) -> str:
        line = typed.strip()
        if not line or line.startswith("#"):
            return ""
        if line.startswith("?-"):  # (the columns of its errors count from the line's start)
            return self.cmd_query(typed.replace("?-", "  ", 1))
        if line[0] in "+-" and len(line) > 1:
            return self.cmd_fact(line[0], line[1:])
        word, _, rest = line.partition(" ")
        rest = rest.strip()
        method = getattr(self, f"cmd_{word}", None)
        if word in COMMANDS and method is not None:
            return method(rest)
        if (
            re.fullmatch(r"[a-z][A-Za-z0-9_]*", word)
            and word not in ("true", "not", "forall")
            and not any(name == word for name, _ in self.program.symbols.sigs)
            and word not in self.program.symbols.types
        ):
            hint = suggest(word, COMMANDS)
            if word == line or hint:
                return f"error: unknown command {word}{hint}; help lists the commands"
        return self.cmd_query(typed)

    def _format_outputs(self, outputs: list[CycleOutput], quiet: bool = False) -> str:
        lines = []
        for o in outputs:
            change = [f"stop {a}" for a in o.stop] + [f"start {a}" for a in o.start]
            lines.append(f"t={_t(o.time)}: {', '.join(change)}")
        if not lines and not quiet:
            lines.append("no action change")
        if not quiet or lines:
            lines.append(f"actions: {self._actions_text()}")
        return "\n".join(lines)

    def _actions_text(self) -> str:
        return ", ".join(format_term(a) for a in self.agent.actions) or "(none)"

    # ------------------------------------------------------------ commands

    def cmd_query(self, text: str) -> str:
        text = text.rstrip().rstrip(".").rstrip()
        if not text.strip():
            return "error: ?- needs a guard"
        guard = parse_guard(text, "<query>")
        problems = check_query(self.program, guard)
        if problems:
            raise CheckError(diagnostics=problems, source=text)
        solutions = query(self.agent, guard)
        if not solutions:
            return "false."
        return "\n".join(format_solution(s) for s in solutions)

    def cmd_fact(self, sign: str, text: str) -> str:
        text = text.strip()
        fact = parse_term(text, allow_vars=sign == "-")
        key = functor_of(fact)
        sig = self.program.symbols.lookup(*key) if key else None
        agent = self.agent
        if self.session is not None and not (sig is not None and sig.kind == BELIEF):
            what = f"{key[0]}/{key[1]}" if key else format_term(fact)
            kind = "a percept" if sig is not None and sig.kind == PERCEPT else "not a belief"
            return (
                f"error: {what} is {kind}: in a world session the percepts come from "
                "the world (move BLOCK PLACE moves a block)"
            )
        if sig is not None and sig.kind == BELIEF:
            if sign == "+":
                problem = self.program.type_problem(fact, sig)
                if problem:
                    return f"error: {problem}"
                if not agent.store.remember(fact):
                    return f"{format_term(fact)} is already believed"
            elif not agent.store.forget(fact):
                return f"no belief matches {format_term(fact)}"
            return self._format_outputs(agent.run_cycles())  # a belief change cycles
        if sign == "+":
            problem = self.program.check_percept(fact)
            if problem:
                return f"error: {problem}"
            if agent.store.is_percept(fact):
                return f"{format_term(fact)} is already a percept"
            return self._format_outputs(agent.sense(agent.now, add=[fact]))
        if sig is None or sig.kind != PERCEPT:
            what = f"{key[0]}/{key[1]}" if key else format_term(fact)
            return f"error: {what} is not a declared percept or belief"
        gone = [p for p in agent.store.percept_facts() if _matches(fact, p)]
        if not gone:
            return f"no percept matches {format_term(fact)}"
        return self._format_outputs(agent.sense(agent.now, remove=gone))

    def cmd_why(self, name: str) -> str:
        if not name:
            return "error: why needs a task name (see tasks)"
        task = next((t for t in self.agent.tasks if t.name == name and not t.ended), None)
        if task is None:
            running = ", ".join(t.name for t in self.agent.tasks) or "none"
            return f"error: no running task is named {name} (running: {running})"
        lines = [f"task {task.name}: {format_term(task.call)}"]
        for depth, sf in enumerate(task.stack):
            indent = "  " * (depth + 1)
            choice = sf.choice
            if choice is None:
                lines.append(f"{indent}{format_term(sf.call)}: no rule chosen yet")
                continue
            rule = choice.rule
            text = self.program.rule_text(rule.span.line)
            names = self._names.get((sf.proc.name, len(sf.args)), {}).get(rule.index)
            if names is None or len(names) != len(choice.bindings):
                names = [f"_{i + 1}" for i in range(len(choice.bindings))]
            binds = ", ".join(
                f"{n} = {format_term(v)}" for n, v in zip(names, choice.bindings, strict=True)
            )
            lines.append(
                f"{indent}{format_term(sf.call)}: rule {rule.index} (line {rule.line}) "
                f"fired at t={_t(choice.fired_at)}: {text}" + (f"  with {binds}" if binds else "")
            )
        if task.actions:
            lines.append(f"  actions: {', '.join(format_term(a) for a in task.actions)}")
        return "\n".join(lines)

    def cmd_step(self, rest: str) -> str:
        n = _number(rest, "step", int) if rest else 1
        if n < 1:
            what = "steps" if self.session is not None else "timer events"
            return f"error: step takes a positive number of {what}"
        if self.session is not None:
            return self._world_step(n)
        outputs: list[CycleOutput] = []
        taken = 0
        for _ in range(min(n, MAX_EVENTS)):
            due = self.agent.next_timer()
            if due is None:
                break
            outputs.extend(self.agent.advance(due))
            taken += 1
        if taken == MAX_EVENTS < n:
            return f"{self._format_outputs(outputs)}\n{_capped(self.agent.now)}"
        note = "" if taken == n else f"no timer pending after {taken} event(s)\n"
        return note + self._format_outputs(outputs)

    def cmd_run(self, rest: str) -> str:
        agent = self.agent
        if rest:
            seconds = _number(rest, "run", float)
            if seconds < 0:
                return "error: run takes a non-negative number of seconds"
            end = agent.now + seconds
        else:
            end = None
            seconds = None
        if self.session is not None:
            return self._world_run(seconds)
        outputs: list[CycleOutput] = []
        try:
            for _ in range(MAX_EVENTS):
                due = agent.next_timer()
                if due is None or (end is not None and due > end):
                    break
                outputs.extend(agent.advance(due))
            else:
                return f"{self._format_outputs(outputs)}\n{_capped(agent.now)}".lstrip("\n")
            if end is not None:
                outputs.extend(agent.advance(end))
        except KeyboardInterrupt:
            return f"{self._format_outputs(outputs)}\ninterrupted at t={_t(agent.now)}"
        return self._format_outputs(outputs)

    def cmd_pause(self, rest: str) -> str:
        if self.session is not None:
            return f"paused at t={_t(self.session.time)} (the world moves only with step and run)"
        return f"paused at t={_t(self.agent.now)} (the clock moves only with step and run)"

    # ------------------------------------------------------------ the world

    def _world_step(self, n: int) -> str:
        session = self.session
        assert session is not None
        with self._ctrl_c_stops():
            taken = session.step(n, should_stop=self._stop_requested)
        lines = []
        if self._interrupted:
            lines.append(f"interrupted at t={_t(session.time)} after {taken} step(s)")
        elif taken < n:
            lines.append(
                f"t={_t(session.time)}: nothing changes any more"
                + (f" (after {taken} step(s))" if taken else "")
                + ": move a block, or start a task"
            )
        lines.append(f"actions: {self._actions_text()}")
        return "\n".join(lines)

    def _world_run(self, seconds: float | None) -> str:
        session = self.session
        assert session is not None
        limit = session.run_limit
        start = session.time
        with self._ctrl_c_stops():
            whole = session.run(seconds, should_stop=self._stop_requested)
        now = _t(session.time)
        lines = []
        if not whole:
            lines.append(f"interrupted at t={now}")
        elif seconds is None:
            if session.finished():
                lines.append(f"t={now}: all is quiet")
            elif session.time >= start + limit - 1e-9:
                lines.append(f"t={now}: stopped after {limit:g} s; {session.goal_text()}")
            else:
                lines.append(f"t={now}: nothing changes any more; {session.goal_text()}")
        lines.append(f"actions: {self._actions_text()}")
        return "\n".join(lines)

    def cmd_move(self, rest: str) -> str:
        if self.session is None:
            return "error: move is the person's hand in a world: start trc repl with --world"
        words = rest.split()
        if len(words) == 3 and words[1] in ("to", "on", "onto"):
            words = [words[0], words[2]]
        if len(words) != 2:
            return "error: move takes a block and a place: move a left_table"
        line = self.session.move(*words)
        if not self.session.moved(line):
            return line.split(": ", 1)[1].replace("person: cannot", "error: cannot", 1)
        self._say(line)
        self.session.sense()
        return f"actions: {self._actions_text()}"

    def cmd_world(self, rest: str) -> str:
        if self.session is None:
            return "error: no world: start trc repl with --world symbolic or pybullet"
        s = self.session
        return f"t={_t(s.time)}: {s.describe()}\n{s.goal_text()}"

    def cmd_tasks(self, rest: str) -> str:
        return self.agent.describe_tasks()

    def cmd_start(self, rest: str) -> str:
        name, sep, text = rest.partition("=")
        name = name.strip()
        if not sep or not name or not text.strip():
            shown = f", not {rest!r}" if rest else ""
            return f"error: start takes NAME=CALL{shown}"
        call = self.program.parse_call(text.strip())
        if self.agent.start_task(name, call) is None:
            return ""  # the agent reported why
        return f"started {name} = {format_term(call)}\n" + self._format_outputs(
            self.agent.run_cycles()
        )

    def cmd_kill(self, rest: str) -> str:
        if not rest:
            return "error: kill takes a task name"
        if not self.agent.kill_task(rest):
            return ""
        return f"killed {rest}\n" + self._format_outputs(self.agent.run_cycles())

    def cmd_trace(self, rest: str) -> str:
        if rest not in ("on", "off"):
            return f"trace is {'on' if self.tracing else 'off'}; say trace on or trace off"
        self.tracing = rest == "on"
        return f"trace {rest}"

    def cmd_actions(self, rest: str) -> str:
        return self._actions_text()

    def cmd_beliefs(self, rest: str) -> str:
        pattern = parse_term(rest, allow_vars=True) if rest else None
        store = self.agent.store
        lines = []
        for fact in store.all_facts():
            if pattern is not None and not _matches(pattern, fact):
                continue
            kind = (
                "percept"
                if store.is_percept(fact)
                else "belief"
                if store.is_belief(fact)
                else "fact"
            )
            lines.append(f"{kind:8}{format_term(fact)}")
        return "\n".join(lines) or "(none)"

    # ------------------------------------------------------------ the program

    def cmd_reload(self, rest: str) -> str:
        """Read the program's file again. If it has errors, print them (as ``trc
        check`` does) and go on with the old program as it was. Else go on with
        the new one: the clock stays; the percepts and beliefs that fit the new
        declarations are kept (each one that does not is dropped, and named);
        the new program's stated beliefs are added for the belief predicates the
        old one did not have; and the tasks start again as declared (the
        program's ``task`` declarations, or ``--task``)."""
        if self.session is not None:
            return (
                "error: reload works without --world only: in a world session, "
                "quit and start trc repl again"
            )
        if rest:
            return f"error: reload takes nothing: it reads {self.program.file} again"
        old, agent = self.program, self.agent
        path = old.file
        try:
            source = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            why = e.strerror if isinstance(e, OSError) else "it is not UTF-8 text"
            return f"error: cannot read {path}: {why}; the old program runs on unchanged"
        try:
            new = compile_source(source, path)
        except CompileError as e:
            errors = sum(1 for d in e.diagnostics if d.severity == "error")
            return (
                f"{e}\n{errors} error{'s' if errors != 1 else ''}: not reloaded; "
                "the old program runs on unchanged"
            )
        lines = [f"reloaded {path} at t={_t(agent.now)}"]
        lines += [w.format(new.source) for w in new.warnings]
        percepts = []
        for fact in agent.store.percept_facts():
            problem = new.check_percept(fact)
            if problem:
                lines.append(f"dropped percept {format_term(fact)}: {problem}")
            else:
                percepts.append(fact)
        beliefs = []
        for fact in agent.store.beliefs.values():
            name, arity = functor_of(fact) or (format_term(fact), 0)
            sig = new.symbols.lookup(name, arity)
            if sig is None or sig.kind != BELIEF:
                problem = f"{name}/{arity} is not a declared belief"
            else:
                problem = new.type_problem(fact, sig)
            if problem:
                lines.append(f"dropped belief {format_term(fact)}: {problem}")
            else:
                beliefs.append(fact)
        tasks = None
        dropped = set()
        if self.declared is not None:
            tasks = []
            for name, call in self.declared:
                problem = new.check_call(call)
                if problem:
                    lines.append(f"dropped task {name} = {format_term(call)}: {problem}")
                    dropped.add(name)
                else:
                    tasks.append((name, call))
        fresh = Agent(
            new,
            tasks=tasks,
            trace=self.trace,
            on_report=lambda report: self._say(str(report)),
            engine=self.engine,
        )
        old_beliefs = {key for key, sig in old.symbols.sigs.items() if sig.kind == BELIEF}
        for fact in new.initial_beliefs:  # (the kept beliefs are these predicates' state)
            if functor_of(fact) in old_beliefs:
                fresh.store.forget(fact)
        for fact in beliefs:
            fresh.store.remember(fact)
        lines.append(
            f"kept {_count(len(percepts), 'percept')} and {_count(len(beliefs), 'belief')}"
        )
        declared = new.tasks if tasks is None else tasks
        shown = ", ".join(f"{n} = {format_term(c)}" for n, c in declared)
        given = "given with --task" if tasks is not None else "as declared"
        lines.append(
            f"restarted the tasks {given}: {shown}"
            if declared
            else "no task is declared: start one with start NAME=CALL"
        )
        restarted = dropped | {n for n, _ in declared}
        others = [t for t in agent.tasks if not t.ended and t.name not in restarted]
        if others:
            lines.append(
                "not restarted: "
                + ", ".join(f"{t.name} = {format_term(t.call)}" for t in others)
                + " (start them again with start NAME=CALL)"
            )
        # the new program's first cycles: what they say comes after the lines above
        live, self.live, mark = self.live, None, len(self._messages)
        try:
            outputs = fresh.sense(agent.now, add=percepts)
        except Exception as e:
            del self._messages[mark:]
            return (
                f"error: the new program did not start ({type(e).__name__}: "
                f"{_first_line(str(e))}); the old program runs on unchanged"
            )
        finally:
            self.live = live
        said = self._messages[mark:]
        del self._messages[mark:]
        for line in [*lines, *said]:
            self._say(line)
        stopped = agent.actions
        self.program, self.agent, self._names = new, fresh, _binding_names(new)
        out = []
        if stopped:
            out.append(f"t={_t(fresh.now)}: stop {', '.join(format_term(a) for a in stopped)}")
        for o in outputs:
            change = [f"stop {a}" for a in o.stop] + [f"start {a}" for a in o.start]
            out.append(f"t={_t(o.time)}: {', '.join(change)}")
        out.append(f"actions: {self._actions_text()}")
        return "\n".join(out)

    def cmd_listing(self, rest: str) -> str:
        """``listing NAME`` (or ``NAME/ARITY``): the source lines of the
        procedures and relations of that name, with their line numbers;
        ``listing``: every procedure and relation, with its arity."""
        program = self.program
        listable = _listable(program)
        if not rest:
            if not listable:
                return "(no procedures or relations)"
            rows = []
            for (name, arity), (kind, items) in listable.items():
                first = min(i.span.line for i in items) if items else 0
                last = max(i.span.end_line for i in items) if items else 0
                what = "rule" if kind.endswith("proc") else "clause" if kind == "rel" else "fact"
                count = sum(len(i.rules) for i in items) if kind.endswith("proc") else len(items)
                where = (
                    ""
                    if not items
                    else f", line {first}"
                    if first == last
                    else f", lines {first}-{last}"
                )
                rows.append((f"{kind} {name}/{arity}", f"{_count(count, what)}{where}"))
            width = max(len(head) for head, _ in rows)
            return "\n".join(f"{head.ljust(width)}  {tail}" for head, tail in rows)
        m = re.fullmatch(r"([a-z][A-Za-z0-9_]*)(?:\s*/\s*(\d+))?", rest)
        if m is None:
            return f"error: listing takes a name, or NAME/ARITY, not {rest!r}"
        name = m.group(1)
        wanted = None if m.group(2) is None else int(m.group(2))
        keys = [k for k in listable if k[0] == name and (wanted is None or k[1] == wanted)]
        if not keys:
            return "error: " + self._not_listable(name, wanted, listable)
        spans = [i.span for k in keys for i in listable[k][1]]
        if not spans:
            return f"{', '.join(f'{k[0]}/{k[1]}' for k in keys)} has no clauses"
        numbers = sorted({n for sp in spans for n in range(sp.line, sp.end_line + 1)})
        source = program.source.splitlines()
        width = len(str(numbers[-1]))
        text = [source[n - 1] if n <= len(source) else "" for n in numbers]
        return "\n".join(
            f"{n:>{width}}  {line}" if line else f"{n:>{width}}"
            for n, line in zip(numbers, text, strict=True)
        )

    def _not_listable(self, name: str, arity: int | None, listable: dict) -> str:
        symbols = self.program.symbols
        arities = sorted(a for n, a in listable if n == name)
        if arities:
            have = " and ".join(f"{name}/{a}" for a in arities)
            return f"no procedure or relation {name}/{arity}: there is {have}"
        sig = next((s for (n, _), s in symbols.sigs.items() if n == name), None)
        if sig is not None:
            what = {PERCEPT: "a percept", BELIEF: "a belief"}.get(sig.kind, "an action")
            pattern = name + (f"({', '.join('_' * sig.arity)})" if sig.arity else "")
            facts = f" (beliefs {pattern} lists its facts)" if sig.kind != ACTION else ""
            return f"{name} is {what}, with no rules or clauses{facts}"
        if name in symbols.types:
            return f"{name} is a type, with no rules or clauses"
        hint = suggest(name, [n for n, _ in listable])
        return f"no procedure or relation is named {name}{hint}"

    def cmd_help(self, rest: str) -> str:
        helps = self.help
        if rest:
            key = rest if rest in helps else rest[:2] if rest.startswith("?-") else rest[:1]
            if key in helps:
                return helps[key]
            return f"error: no command {rest}; say help"
        return "\n".join(helps.values())

    def cmd_quit(self, rest: str) -> str:
        self.done = True
        return ""

    cmd_exit = cmd_quit


def _number(text: str, command: str, kind: Callable[[str], N]) -> N:
    try:
        value = kind(text)
        if type(value) is int or math.isfinite(value):  # (a huge int: no float to test)
            return value
    except ValueError:
        pass
    what = "a whole number" if kind is int else "a number of seconds"
    raise TRError(f"{command} takes {what}, not {text!r}") from None


def printable(text: str) -> str:
    """``text`` as it can be written in UTF-8: a lone surrogate that a line
    typed or pasted brought in (a bad byte read as ``\udcff``) shown as its
    escape, ``\ud800``, where printing it would fail."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text


def _first_line(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else "(no message)"


def error_line(e: TRError) -> str:
    """An error as one line with one prefix: ``file:line:col: error: message``
    where it has a place (a query's parse or check, a rule at run time),
    ``error: message`` where not."""
    if isinstance(e, CompileError) and e.diagnostics:
        first = next((d for d in e.diagnostics if d.severity == "error"), e.diagnostics[0])
        return f"{first.span}: {first.severity}: {_first_line(first.message)}"
    if isinstance(e, TRRuntimeError) and e.span is not None:
        return f"{e.span}: error: {_first_line(e.message)}"
    return "error: " + _first_line(str(e))


def check_query(program: Program, guard: ast.GuardNode) -> list:
    """The errors the checker would find in ``guard`` as a guard of the
    program: a query is checked as a rule's guard is."""
    return [d for d in check_guard(program.symbols, guard) if d.severity == "error"]


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _listable(program: Program) -> dict[tuple[str, int], tuple[str, list]]:
    """Each procedure (``proc`` or ``atomic proc``), relation (``rel``) and
    static fact predicate (``facts``) of the program, in source order, with
    its items (``ast.Proc``, or the clauses and facts)."""
    tree = program.tree
    if tree is None:
        try:
            tree = parse_program(program.source, program.file)
        except TRError:
            return {}
    found: dict[tuple[str, int], tuple[str, list]] = {}
    for key, sig in program.symbols.sigs.items():
        if sig.kind == REL:
            found[key] = ("rel", [])
    for item in tree.items:
        if isinstance(item, ast.Proc):
            kind = "atomic proc" if item.atomic else "proc"
            found[(item.name, len(item.params))] = (kind, [item])
        elif isinstance(item, (ast.Fact, ast.Clause)):
            head = item.term if isinstance(item, ast.Fact) else item.head
            key = (head.name, 0) if isinstance(head, ast.Atom) else (head.functor, len(head.args))
            defined = program.symbols.lookup(*key)
            if defined is not None and defined.kind in (REL, FACT):
                kind = "rel" if defined.kind == REL else "facts"
                found.setdefault(key, (kind, []))[1].append(item)
    return dict(sorted(found.items(), key=lambda kv: _first_line_of(kv[1][1])))


def _first_line_of(items: list) -> int:
    return min((i.span.line for i in items), default=0)


def _matches(pattern: object, fact: object) -> bool:
    trail: list[Var] = []
    try:
        return unify(pattern, fact, trail)
    finally:
        undo(trail, 0)


def _binding_names(program: Program) -> dict[tuple[str, int], dict[int, list[str]]]:
    """The names of each rule's bindings (the compiled rules keep only slots),
    recomputed from the source the way the compiler computes them."""
    try:
        tree = parse_program(program.source, program.file)
    except Exception:
        return {}
    out: dict[tuple[str, int], dict[int, list[str]]] = {}
    for item in tree.items:
        if isinstance(item, ast.Proc):
            params = {p.name for p in item.params}
            out[(item.name, len(item.params))] = {
                i + 1: [n for n in guard_vars(r.guard, []) if n not in params]
                for i, r in enumerate(item.rules)
            }
    return out


# ---------------------------------------------------------------- the terminal


def _completer(program: Program | Callable[[], Program]):
    """Completion of the commands and the program's names; ``program`` may be
    a function giving the program now (it changes with ``reload``)."""
    from prompt_toolkit.completion import Completer, Completion

    current = program if callable(program) else lambda: program

    class ReplCompleter(Completer):
        def get_completions(self, document, complete_event):
            names = sorted({name for name, _ in current().symbols.sigs})
            before = document.text_before_cursor
            m = re.search(r"[A-Za-z_][A-Za-z0-9_]*$", before)
            word = m.group(0) if m else ""
            first = before.strip() == word
            words = (COMMANDS + names) if first else names
            for w in words:
                if w.startswith(word) and w != word:
                    yield Completion(w, start_position=-len(word))

    return ReplCompleter()


def _lexer():
    """The REPL's highlighting: ``TRReplLexer`` with the REPL's commands."""
    from prompt_toolkit.lexers import PygmentsLexer

    from trlang.highlight import TRReplLexer

    class ReplLexer(TRReplLexer):
        commands = frozenset(COMMANDS)

    return PygmentsLexer(ReplLexer)


def history_path() -> str:
    return os.environ.get("TRLANG_HISTORY") or str(Path.home() / ".trlang_history")


def run_repl(program: Program, args: argparse.Namespace, plain: bool = False) -> int:
    """The REPL on a terminal (prompt_toolkit: history, completion,
    highlighting), or, ``plain``, on lines from standard input when it is not
    a terminal (``trc repl P.tr < script``): the answers alone, no prompt and
    no terminal escapes."""
    from trlang.cli import parse_tasks

    world = getattr(args, "world", None)
    scenario = getattr(args, "scenario", None)
    if scenario and not world:
        print("trc repl: --scenario needs --world symbolic or --world pybullet")
        return 2
    try:
        specs = getattr(args, "task", None) or []
        tasks = parse_tasks(program, specs) if specs else None
    except TRError as e:
        print(f"trc: {e}")
        return 2
    try:
        engine = getattr(args, "engine", "fast")
        repl = Repl(program, tasks, world=world, scenario=scenario, engine=engine)
    except (TRError, ValueError, ImportError) as e:  # a bad scenario, world, or no PyBullet
        print(f"trc repl: {_first_line(str(e))}")
        return 2
    try:
        print(f"trlang REPL on {program.file}; help for the commands, quit or Ctrl-D to leave")
        if repl.startup:
            print(repl.startup)
        repl.live = lambda line: print(line, flush=True)
        read = _plain_lines() if plain else _terminal_lines(repl)
        for line in read:
            out = repl.handle(line)
            if out:
                print(out, flush=True)
            if repl.done:
                break
    finally:
        repl.close()
    return 0


def _terminal_lines(repl: Repl) -> Iterator[str]:
    """Lines typed at prompt_toolkit's prompt (Ctrl-C drops the line, Ctrl-D ends)."""
    from prompt_toolkit import PromptSession
    from prompt_toolkit.history import FileHistory

    try:
        history = FileHistory(history_path())
    except OSError:
        history = None
    session: PromptSession[str] = PromptSession(
        history=history, completer=_completer(lambda: repl.program), lexer=_lexer()
    )
    while True:
        try:
            yield session.prompt(repl.prompt())
        except KeyboardInterrupt:
            continue
        except EOFError:
            return


def _plain_lines() -> Iterator[str]:
    """Lines of standard input, as they come (Ctrl-C ends them)."""
    try:
        for line in sys.stdin:
            yield line.rstrip("\r\n")
    except KeyboardInterrupt:
        return
