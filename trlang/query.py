"""Ad-hoc queries in the guard language against a running agent's beliefs
(the REPL's ``?-``, and the tests of the guard engine)."""

from __future__ import annotations

from trlang.compiler import GuardCompiler, Slots, guard_vars, new_frame
from trlang.grammar.parser import parse_guard
from trlang.terms import Var, resolve, undo


def query(agent, text: str, limit: int | None = None) -> list[dict[str, object]]:
    """Every solution of the guard ``text`` (in the contract's order), each as
    the bindings of its named variables."""
    node = parse_guard(text, "<query>")
    program = agent.program
    slots = Slots()
    goal = GuardCompiler(program.symbols, program.relations).compile(node, slots)
    names = [n for n in guard_vars(node, []) if n in slots.index]
    frame = new_frame(len(slots))
    trail: list[Var] = []
    solutions: list[dict[str, object]] = []
    for _ in goal.solutions(agent, frame, trail):
        solutions.append({n: resolve(frame[slots.index[n]]) for n in names})
        if limit is not None and len(solutions) >= limit:
            break
    undo(trail, 0)
    return solutions
