"""The plain lane: a shorter cycle for plain programs whose tasks are all
evaluated in full.

A program is *plain* when every procedure's rules are a guard and primitive
actions, none or one call: no atomic procedure, no timer, no ``while`` and
no update. When each of its tasks is evaluated in full in a cycle (all are
eager, or incremental evaluation is off), that cycle needs none of the
general one's steps for what cannot happen there (resources, timers,
updates, reads to record): each frame's choice comes from its procedure's
untracked code, is made anew in place, and a lone task's change of one
action for another is diffed at once. Trace events are written as the
general cycle writes them. (What it saves: bench/HISTORY.md.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from trlang.errors import TRRuntimeError
from trlang.fast.reads import NOW_READ, TASKS_READ
from trlang.limits import MAX_CALL_DEPTH
from trlang.runtime.agent import CycleOutput
from trlang.runtime.reference import (
    CONTINUED,
    FIRED,
    REFIRED,
    TOO_DEEP,
    Choice,
    no_rule,
    stack_too_deep,
)
from trlang.terms import equal_exactly, identical, key_of

if TYPE_CHECKING:
    from trlang.fast.engine import FastAgent
    from trlang.program import Program


def is_plain(program: Program) -> bool:
    return all(
        not proc.atomic
        and proc.accel.choose_untracked is not None
        and all(
            r.action_kind != "timed" and not r.updates and r.min_time is None for r in proc.rules
        )
        for proc in program.procs.values()
    )


def cycle_plain(agent: FastAgent) -> CycleOutput | None:
    """``FastAgent.cycle`` for a plain program, every task evaluated in full."""
    agent.cycle_no += 1
    cache = agent.cache
    if cache:  # (answers kept: what changed matters to the cache, and to nothing else)
        changed = agent.store.take_changes()
        if agent._last_time != agent.now:
            changed.add(NOW_READ)
        if agent._tasks_changed:
            changed.add(TASKS_READ)
        cache.invalidate(changed)
    else:  # (to no one: noted again when the cache keeps an answer, see remember_relation)
        agent.store.changes = None
    agent._last_time = agent.now
    agent._tasks_changed = False
    tally = agent.tally
    exact = agent._exact
    trace = agent.trace
    tracing = trace.keep or trace.listeners
    # a lone task, no change of actions noted yet: a change of one action for
    # another is the cycle's output (``ActionTally.swap``)
    alone = exact and len(agent.tasks) == 1 and not (tracing or tally.started or tally.stopped)
    swap = None
    eager = agent._eager_plain
    agent._evaluating = True
    for task in agent.tasks:  # (in their start order; a task that ends leaves a new list)
        before = task.actions
        agent.evaluations += 1
        try:
            moved = walk_plain(agent, task, exact, tracing)
        except TRRuntimeError as error:
            agent._fail_plain(task, error)
            continue
        except RecursionError:
            agent._fail_plain(task, TRRuntimeError(TOO_DEEP))
            continue
        after = task.actions
        if after is not before and (after != before if exact else not identical(after, before)):
            if alone and len(before) < 2 and len(after) < 2:
                swap = before, after
            else:
                tally.retally(task, before, after)
        if eager is not None:  # (no task of a plain program waits: no queue to see)
            if moved:
                task.quiet = 0
            else:
                eager.after_eager(task, moved, agent.cycle_no)
    agent._evaluating, agent._cycle_tasks = False, None
    if swap is not None:
        return tally.swap(agent, *swap)
    return agent._diff_actions() if tally.started or tally.stopped else None


def walk_plain(agent: FastAgent, task, exact: bool, tracing: object) -> bool:
    """``ReferenceAgent._walk`` for a plain program: each frame's choice
    from its first rule, by its procedure's untracked code, down to
    primitive actions; whether a frame's choice changed."""
    stack = task.stack
    depth = 0
    moved = False
    frame = None
    try:
        while True:
            frame = stack[depth]
            proc = frame.proc
            found = proc.accel.choose_untracked(agent, frame.args)
            if found is None:
                raise no_rule(stack, depth)
            index, values, bindings = found
            rule = proc.rules[index]
            choice = frame.choice
            if (
                choice is None
                or rule is not choice.rule
                or (
                    (bindings != choice.bindings and not equal_exactly(bindings, choice.bindings))
                    if exact
                    else not identical(bindings, choice.bindings)
                )
            ):
                accel = rule.accel
                prims = accel.prims(values) if accel.prims is not None else ()
                call = accel.call(values) if accel.call is not None else None
                if choice is None:
                    status = FIRED
                    choice = frame.choice = Choice(rule, bindings, agent.now, values, prims, call)
                else:  # (made anew in place, a third of making a Choice: nothing else holds it)
                    status = REFIRED if rule is choice.rule else FIRED
                    choice.rule, choice.bindings, choice.fired_at = rule, bindings, agent.now
                    choice.values, choice.prims, choice.call = values, prims, call
                moved = True
                if tracing:
                    agent._emit_rule(status, task, frame, choice)
                if len(stack) > depth + 1:
                    del stack[depth + 1 :]  # (no frame of a plain program holds a resource)
            elif tracing and agent.trace.continued:
                agent._emit_rule(CONTINUED, task, frame, choice)
            call = choice.call
            if call is None:
                task.actions = choice.prims
                return moved
            depth += 1
            if depth == len(stack):
                if depth >= MAX_CALL_DEPTH:
                    raise stack_too_deep(choice)
                stack.append(agent._frame(agent.program.procs[key_of(call)], call))
    except (TRRuntimeError, RecursionError):
        agent._walking = frame  # (where it arose, for its report)
        raise
