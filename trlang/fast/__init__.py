"""The fast engine: speed-ups layered over the reference evaluator.

``trlang.runtime.reference`` says what a program means; nothing here may
change that, only what it costs. Each speed-up is a module of its own:

- ``guards``: guards compiled again, into code that records what it reads
  and asks the relation cache; ``codegen`` writes the hot parts (fact
  lookups, matches, a procedure's whole choice, a relation called on ground
  arguments) as generated Python functions, in a *tracked* form (recording
  reads) and an *untracked* one.
- ``relations``: the relation cache: answers of ground calls and tables of
  calls with variables, kept until something they read changes. An
  *inline* relation (its proof a chain of lookups) is never cached.
- ``incremental``: a task is evaluated only if something it read changed, a
  timer of its ran out, or the resource queue moved while it waits; within
  it, a frame whose reads did not change keeps its choice.
- ``eager``: a task whose reads change every cycle is evaluated for a span
  without recording them.
- ``plain``: a shorter cycle for plain programs (no timer, while, update or
  atomic procedure) while every task is evaluated in full.
- ``actions``: the action diff kept by counting, at the cost of what changed.
- ``engine``: ``FastAgent``, the reference evaluator with these plugged in.

The differential tests (``tests/test_differential.py``) run random programs
on every lane of this engine and on the reference, and compare every output
line and every trace event.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from trlang.program import Program


def accelerate(program: Program) -> None:
    """Compile the fast engine's forms of a program's procedures, rules and
    relations (once per program), and hang each on its meaning's ``accel``."""
    if program.accelerated is not None:
        return
    from trlang import ast
    from trlang.fast.guards import (
        CompiledRelation,
        GuardCompiler,
        compile_procedure,
        compile_relation,
        settle_inline,
    )
    from trlang.program import relation_items

    tree = program.tree
    assert tree is not None, "a program compiled without its syntax tree"
    relations: dict[tuple[str, int], CompiledRelation] = {}
    gc = GuardCompiler(program.symbols, relations)
    for key, items in relation_items(tree, program.symbols).items():
        relations[key] = compile_relation(key, items, gc)
    settle_inline(relations)
    gc.settled = True
    for key, fast_rel in relations.items():
        program.relations[key].accel = fast_rel
    for item in tree.items:
        if isinstance(item, ast.Proc):
            proc = program.procs[(item.name, len(item.params))]
            names = [rule.slot_names for rule in proc.rules]
            fast = compile_procedure(item, gc, program.symbols, names)
            proc.accel = fast
            for rule, fast_rule in zip(proc.rules, fast.rules, strict=True):
                rule.accel = fast_rule
                if rule.check_actions is not None:  # (the meaning's type test, after building)
                    _check_built(fast_rule, rule.check_actions)
    program.accelerated = relations


def _check_built(fast_rule, check) -> None:
    """Have a fast rule's built actions (or call) pass its meaning's type test."""
    if fast_rule.prims is not None:
        build_prims = fast_rule.prims
        fast_rule.prims = lambda values: check(build_prims(values))
    if fast_rule.call is not None:
        build_call = fast_rule.call

        def call(values):
            built = build_call(values)
            check((built,))
            return built

        fast_rule.call = call
