"""Runs a distributed symbolic run in a fresh process for tests/test_distributed.py
and prints what it saw as one JSON object.

A fresh process, because ``LocalRun`` forks its nodes and a process must not
fork once a Zenoh session (such as a test's) has started Zenoh's threads.

    python -m tests.distributed_driver compare SCENARIO
    python -m tests.distributed_driver fault kill|stop NODE STEP [free]
    python -m tests.distributed_driver failing
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time

from robot.distributed import SymbolicPlan
from robot.run import simulate
from trlang.cli import load_or_report
from trlang.distributed.launch import LocalRun
from trlang.distributed.plan import NodeFault
from trlang.distributed.wire import Keys


def plan_for(scenario: str) -> SymbolicPlan:
    program = load_or_report("programs/towers.tr")
    assert program is not None
    args = argparse.Namespace(scenario=scenario, engine="fast", trace=None, speed=40.0)
    return SymbolicPlan.from_args(program, None, args)


def compare(scenario: str) -> dict:
    plan = plan_for(scenario)
    world = plan.scenario.make_world()
    result = simulate(plan.program, world, plan.tasks, plan.goals)
    in_process = {
        "events": [[e.time, e.kind, e.text] for e in world.events],
        "final": world.render(),
        "moves": world.moves,
        "updates": result.updates,
        "cycles": result.agent.cycle_no,
    }
    run = LocalRun(plan_for(scenario))
    run.start()
    keys = Keys(run.run_name)

    def meddle(step: int, statuses: dict) -> None:
        if step == 3:  # garbage where the world listens for the program's actions
            run.session.put(keys.task_parameters("tr", "world"), b"\xff not json")
            run.session.put(keys.task_parameters("tr", "world"), b'{"step": 4, "items": ["on(a"]}')

    try:
        finals = run.run(meddle)
    finally:
        run.close()
    world_final, tr_final = finals["world"], finals["tr"]
    distributed = {
        "events": world_final["events"],
        "final": world_final["final"],
        "moves": world_final["moves"],
        "updates": run.steps,
        "cycles": tr_final["cycles"],
    }
    return {"in_process": in_process, "distributed": distributed, "pids": pids(run)}


def fault(how: str, node: str, at_step: int, free: bool) -> dict:
    run = LocalRun(plan_for("paper_labcot"), free_running=free, node_timeout=None if free else 1.0)
    run.start()
    seen: dict = {}

    def strike(step: int, statuses: dict) -> None:
        if step == at_step and not seen:
            seen["clock"] = run.plan.clock(statuses)
            seen["wall"] = time.monotonic()
            pid = run.processes[node].pid
            os.kill(pid, signal.SIGKILL if how == "kill" else signal.SIGSTOP)

    out: dict = {"pids": pids(run)}
    try:
        run.run(strike)
        out["fault"] = None
    except NodeFault as e:
        out.update(
            fault=str(e),
            nodes=list(e.nodes),
            step=e.step,
            time=e.time,
            clock_at_fault=seen.get("clock"),
            wall_to_report=time.monotonic() - seen["wall"] if seen else None,
        )
    finally:
        if how == "stop":
            for process in run.processes.values():
                os.kill(process.pid, signal.SIGCONT) if process.poll() is None else None
        run.close(grace=1.0)
    return out


class _Unsendable:
    """A two-node hierarchy whose world senses a value that is not a term."""

    def build(self, free_running: bool):
        from trlang.runtime.hierarchy import Connection, Hierarchy, Node

        class Still(Node):
            def initial_belief(self):
                return 0

            def initial_policy(self):
                return lambda belief: frozenset()

            def select_policy(self, task_parameters):
                return self.initial_policy()

        return Hierarchy(
            [Still("world"), Still("top")],
            world="world",
            connections=[Connection("world", "top", sensing=lambda b: frozenset({float("nan")}))],
        )

    def identity(self):
        return "unsendable"

    def status(self, name, node):
        return {}

    def finished(self, step, statuses):
        return step >= 3

    def clock(self, statuses):
        return None

    def finish(self, name, node):
        return {}

    def summarise(self, finals, steps, out):
        return 0


def failing() -> dict:
    run = LocalRun(_Unsendable())
    run.start()
    out: dict = {"pids": pids(run)}
    try:
        run.run()
        out["fault"] = None
    except NodeFault as e:
        out.update(fault=str(e), nodes=list(e.nodes))
    finally:
        run.close(grace=1.0)
    return out


def pids(run: LocalRun) -> list[int]:
    return [p.pid for p in run.processes.values()]


if __name__ == "__main__":
    if sys.argv[1] == "compare":
        result = compare(sys.argv[2])
    elif sys.argv[1] == "failing":
        result = failing()
    else:
        result = fault(sys.argv[2], sys.argv[3], int(sys.argv[4]), "free" in sys.argv[5:])
    print(json.dumps(result))
