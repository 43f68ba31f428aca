"""The agent: a compiled program running in virtual time, the policy object of
a hierarchy's TR node.

``Agent(program, engine="fast")`` is the one front door. ``engine`` picks
the evaluator: ``"reference"`` is ``trlang.runtime.reference.ReferenceAgent``,
the language's meaning in code; ``"fast"`` (the default) is
``trlang.fast.engine.FastAgent``, the same evaluator with its speed-ups
layered over it, which must give the same outputs and traces. Both share
what is here: the checked ``sense`` of the public API, the outputs of a cycle,
the reports of a running program, and a readable view of the tasks.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from trlang.errors import PerceptError, Report, TermSyntaxError
from trlang.limits import RECURSION_LIMIT as _RECURSION_LIMIT
from trlang.limits import ensure_recursion_limit
from trlang.runtime.resources import ResourceQueue
from trlang.runtime.store import BeliefStore
from trlang.runtime.trace import Trace
from trlang.terms import format_term, parse_term, term_key

if TYPE_CHECKING:
    from trlang.program import Program

ENGINES = ("fast", "reference")

#: (re-exported: Python's recursion limit while agents run, trlang.limits)
RECURSION_LIMIT = _RECURSION_LIMIT

#: reports an agent keeps (the newest; ``on_report`` sees every one)
KEPT_REPORTS = 1000


@dataclass(slots=True)
class CycleOutput:
    """One cycle's action change: what the agent protocol writes. Its printed
    form shows the actions in canonical form: ``start=[a(3)]``."""

    time: float
    cycle: int
    start_terms: list
    stop_terms: list
    action_terms: tuple

    @property
    def start(self) -> list[str]:
        return [action_text(a) for a in self.start_terms]

    @property
    def stop(self) -> list[str]:
        return [action_text(a) for a in self.stop_terms]

    @property
    def actions(self) -> list[str]:
        return [action_text(a) for a in self.action_terms]

    def as_dict(self) -> dict:
        return {
            "time": self.time,
            "cycle": self.cycle,
            "start": self.start,
            "stop": self.stop,
            "actions": self.actions,
        }

    def __repr__(self) -> str:
        def shown(texts: list[str]) -> str:
            return "[" + ", ".join(texts) + "]"

        return (
            f"CycleOutput(time={self.time!r}, cycle={self.cycle}, start={shown(self.start)}, "
            f"stop={shown(self.stop)}, actions={shown(self.actions)})"
        )


_TEXTS: dict[object, tuple[object, str]] = {}


def keeps_text(action: object) -> bool:
    """Whether an action's printed form may be kept with the action as its
    key: it is an atom, or made of atoms and integers. (Not one with a float:
    ``("go", 1) == ("go", 1.0)`` as keys, but they print differently.)"""
    if type(action) is str:
        return True
    if type(action) is not tuple:
        return False
    for x in action:
        if type(x) is not str and type(x) is not int:
            return False
    return True


def action_text(action: object) -> str:
    """An action's printed form; actions recur, so it is kept (``keeps_text``)."""
    return kept_text(_TEXTS, action, format_term)


def kept_text(texts: dict, action: object, write: Callable[[object], str]) -> str:
    """``write(action)``, kept in ``texts`` where ``keeps_text`` allows. The
    action kept with it answers at once for the very same action (an action
    that goes on is the same object from cycle to cycle), and the last equal
    one met takes its place."""
    hit = texts.get(action)
    if hit is not None and hit[0] is action:
        return hit[1]
    if not keeps_text(action):
        return write(action)
    if hit is not None:  # an equal action: the same text, kept with this one now
        texts[action] = (action, hit[1])
        return hit[1]
    if len(texts) >= 4096:
        texts.clear()
    text = write(action)
    texts[action] = (action, text)
    return text


class Agent:
    """A running TR program, the policy object of a hierarchy's TR node.

    ``Agent(program, tasks, trace, on_report, engine="fast")`` makes the
    engine that ``engine`` names (see the module's docstring): ``tasks`` are
    ``(name, call)`` pairs that replace the program's ``task`` declarations,
    ``trace`` a ``Trace`` that sees every event, ``on_report`` a callable
    that receives each ``Report`` (a task that ended with an error, a failed
    update, a ``log``). The fast engine takes more keyword options
    (``trlang.fast.engine.FastAgent``). The state below is for reading:
    change it only through the methods.
    """

    program: Program
    trace: Trace
    store: BeliefStore  # the facts the guards read: static facts, percepts, beliefs
    resources: ResourceQueue  # who holds which resource, and who waits
    tasks: list[Any]  # the running tasks, in start order (``reference.Task``)
    actions: tuple  # the current actions (terms), in the order they started
    now: float  # the clock: the time of the last update or timer
    cycle_no: int  # cycles so far
    started: bool  # whether the first update has come (and the tasks started)
    evaluations: int  # task evaluations so far (what incremental evaluation saves)

    def __new__(cls, program: Program, *args: Any, engine: str = "fast", **kwargs: Any) -> Agent:
        if cls is Agent:
            if engine == "fast":
                from trlang.fast.engine import FastAgent

                cls = FastAgent
            elif engine == "reference":
                from trlang.runtime.reference import ReferenceAgent

                cls = ReferenceAgent
            else:
                raise ValueError(f"no engine {engine!r}: choose one of {', '.join(ENGINES)}")
        return super().__new__(cls)

    def __init__(
        self,
        program: Program,
        tasks: Iterable[tuple[str, object]] | None = None,
        trace: Trace | None = None,
        on_report: Callable[[Report], None] | None = None,
        engine: str = "fast",
        **options: Any,
    ) -> None:
        ensure_recursion_limit()
        self.program = program
        self.trace = trace if trace is not None else Trace()
        self.on_report = on_report
        self.reports: deque[Report] = deque(maxlen=KEPT_REPORTS)
        self.task_errors = 0  # tasks ended with an error so far
        self._checked: dict[object, object] = {}  # facts given to ``sense`` that passed

    # ------------------------------------------------------------ the public API

    def sense(
        self,
        time: float,
        percepts: Iterable[object] | None = None,
        add: Iterable[object] = (),
        remove: Iterable[object] = (),
    ) -> list[CycleOutput]:
        """One sensing update at ``time``: a full snapshot (``percepts``) or
        additions and removals. Each fact is a term or its text, checked as the
        agent protocol checks it (it parses, names a declared percept, fits its
        types); if any is bad, ``PerceptError`` lists them all and nothing is
        applied. Returns the outputs of the cycles it caused, timers first."""
        problems: list[str] = []
        if percepts is not None and (add or remove):
            raise ValueError("a sensing update has either percepts or add/remove, not both")
        if self.started and time < self.now:
            raise ValueError(f"time {time} is earlier than the clock ({self.now})")
        if percepts is not None:
            facts = self._check_facts(percepts, problems)
            if problems:
                raise PerceptError(problems)
            return self.sense_facts(time, percepts=facts)
        adding = self._check_facts(add, problems)
        removing = self._check_facts(remove, problems)
        if problems:
            raise PerceptError(problems)
        return self.sense_facts(time, add=adding, remove=removing)

    def _check_facts(self, given: Iterable[object], problems: list[str]) -> list[object]:
        facts = []
        checked = self._checked
        exact = self.program.float_free  # (else a(1) and a(1.0) would be one key)
        for item in given:
            kind = type(item)
            key = item if exact or kind is str else term_key(item)
            fact = checked.get(key) if kind is str or kind is tuple else None
            if fact is None:
                fact, problem = self.read_percept(item)
                if problem is not None:
                    shown = item if type(item) is str else format_term(item)
                    problems.append(f"bad percept {shown!r}: {problem}")
                    continue
                if len(checked) >= 100_000:
                    checked.clear()
                if kind is str or kind is tuple:
                    checked[key] = fact
            facts.append(fact)
        return facts

    def read_percept(self, item: object) -> tuple[object, str | None]:
        """A percept given as text or as a term: the fact, or ``None`` and
        what is wrong with it (the agent protocol's checks)."""
        if type(item) is str:
            try:
                fact = parse_term(item)
            except TermSyntaxError as e:
                return None, f"it does not parse ({e})"
        else:
            fact = item
        why = self.program.check_percept(fact)
        return (None, why) if why is not None else (fact, None)

    # ------------------------------------------------------------ what every engine does

    def sense_facts(
        self,
        time: float,
        percepts: Iterable[object] | None = None,
        add: Iterable[object] = (),
        remove: Iterable[object] = (),
    ) -> list[CycleOutput]:
        """``sense`` of facts already checked (the agent protocol's reader
        checks each text once): no check is made."""
        raise NotImplementedError

    def advance(self, time: float) -> list[CycleOutput]:
        """Run the cycles of the timers due at or before ``time``, each at its
        own time; then set the clock to ``time``."""
        raise NotImplementedError

    def next_timer(self) -> float | None:
        """The earliest time after now at which a timer runs out (``None``: none)."""
        raise NotImplementedError

    def run_cycles(self) -> list[CycleOutput]:
        """Cycle now, and as long as cycles follow (after a change made from
        outside: a task started or killed, a belief remembered)."""
        raise NotImplementedError

    def cycle(self) -> CycleOutput | None:
        """One evaluation cycle at the current time; its action change, if any."""
        raise NotImplementedError

    def start_task(self, name: str, call: object, by: Any = None) -> Any:
        """Start a task (a procedure call, ground), evaluated in the next
        cycle; the task, or ``None`` if it cannot be started (reported;
        ``by``: the ``start_task`` update that asked, where it is placed)."""
        raise NotImplementedError

    def kill_task(self, name: str, reason: str = "killed", by: Any = None) -> bool:
        """End a running task; ``False`` if there is none of that name
        (reported; ``by`` as for ``start_task``)."""
        raise NotImplementedError

    def running_tasks(self) -> list[tuple[str, object]]:
        """``(name, call)`` of the running tasks, as ``task(Name, Call)`` sees them."""
        raise NotImplementedError

    # ------------------------------------------------------------ trace events

    def _emit(self, event: str, **fields: Any) -> None:
        if self.trace.active:
            self.trace.emit({"cycle": self.cycle_no, "time": self.now, "event": event, **fields})

    def _emit_frame(self, event: str, task: Any, frame: Any, **fields: Any) -> None:
        """An event at a frame of a task's stack: a rule chosen there, its
        call admitted, waiting or released."""
        if self.trace.active:
            args = [format_term(a) for a in frame.args]
            self._emit(event, task=task.name, proc=frame.proc.name, args=args, **fields)

    def _emit_rule(self, event: str, task: Any, frame: Any, choice: Any) -> None:
        if self.trace.active:
            self._emit_frame(event, task, frame, rule=choice.rule.index, line=choice.rule.line)

    # ------------------------------------------------------------ reports

    def _report(self, report: Report) -> None:
        if report.kind == "task_error":
            self.task_errors += 1
        self.reports.append(report)
        if self.on_report is not None:
            self.on_report(report)

    # ------------------------------------------------------------ introspection

    def describe_tasks(self) -> str:
        """Each task's call stack, current rules and resources; then the queue."""
        lines = []
        for task in self.tasks:
            state = "waiting" if self.resources.is_waiting(task.name) else "running"
            lines.append(f"task {task.name} ({state}): {format_term(task.call)}")
            for depth, frame in enumerate(task.stack):
                choice = frame.choice
                rule = f"rule {choice.rule.index} (line {choice.rule.line})" if choice else "-"
                held = (
                    f"  holds {', '.join(format_term(r) for r in frame.held)}" if frame.held else ""
                )
                lines.append(f"  {'  ' * depth}{format_term(frame.call)}: {rule}{held}")
            if task.actions:
                lines.append(f"  actions: {', '.join(format_term(a) for a in task.actions)}")
        lines.append("resources:")
        lines.append(self.resources.describe())
        return "\n".join(lines)
