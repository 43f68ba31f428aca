"""Ad-hoc queries in the guard language against a running agent's beliefs
(the REPL's ``?-``, and the tests of the guard engine), answered by the
meaning's closures (``trlang.compiler``)."""

from __future__ import annotations

from trlang import ast
from trlang.compiler import GuardCompiler, Scope, guard_vars, new_env
from trlang.grammar.parser import parse_guard
from trlang.terms import Var, resolve_all, undo


def query(agent, text: str | ast.GuardNode, limit: int | None = None) -> list[dict[str, object]]:
    """Every solution of the guard ``text`` (or the guard already parsed), in
    the contract's order, each as the bindings of its named variables."""
    node = parse_guard(text, "<query>") if isinstance(text, str) else text
    program = agent.program
    scope = Scope()
    solve = GuardCompiler(program.symbols, program.relations).compile(node, scope)
    names = guard_vars(node, [])
    env = new_env(len(scope))
    trail: list[Var] = []
    solutions: list[dict[str, object]] = []
    try:
        for _ in solve(agent, env, trail):
            values = resolve_all([env[scope.index[n]] for n in names])
            solutions.append(dict(zip(names, values, strict=True)))
            if limit is not None and len(solutions) >= limit:
                break
    finally:
        undo(trail, 0)
    return solutions
