"""A distributed run on this machine: the coordinator's session on the
loopback and one OS process per node (``trc run --distributed``).

The node processes are forked from the coordinator once it has loaded the
program and the plan, before it opens any Zenoh session, so each starts in
milliseconds with nothing shared but what was loaded: each opens its own
session and talks to the others only over Zenoh, as ``trc node`` does on
another machine. Where ``fork`` is missing, each node is a ``trc node``
subprocess instead. Whatever happens, no node process outlives the run.
"""

from __future__ import annotations

import multiprocessing
import random
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from trlang.distributed.coordinator import Coordinator, NodeProcess
from trlang.distributed.node import NodeRunner
from trlang.distributed.plan import HierarchyPlan, Json
from trlang.distributed.session import SessionError, open_session, opened_here

_pick = random.Random()  # (a port to try; its own generator, so no seed of a run is touched)


class ForkedNode:
    """A node in a forked process, with ``Popen``'s interface."""

    def __init__(self, target: Callable[[], int]) -> None:
        context = multiprocessing.get_context("fork")
        self._process = context.Process(target=_exit_with, args=(target,), daemon=False)
        self._process.start()
        self.pid: int = self._process.pid or 0

    def poll(self) -> int | None:
        return self._process.exitcode

    def wait(self, timeout: float | None = None) -> int:
        self._process.join(timeout)
        if self._process.exitcode is None:
            raise subprocess.TimeoutExpired("node", timeout or 0.0)
        return self._process.exitcode

    def terminate(self) -> None:
        self._process.terminate()

    def kill(self) -> None:
        self._process.kill()


def _exit_with(target: Callable[[], int]) -> None:
    sys.exit(target())


def fork_node(
    plan: HierarchyPlan,
    name: str,
    connect: Sequence[str],
    run: str,
    *,
    free_running: bool = False,
    period: float = 0.05,
) -> ForkedNode:
    """Node ``name`` of ``plan`` in a forked process that joins ``connect``."""
    if opened_here():
        raise SessionError(
            "cannot fork a node from a process that has opened a Zenoh session "
            "(start the run from a fresh process, or give LocalRun a spawn)"
        )

    def main() -> int:
        session = open_session((), [e.replace("0.0.0.0", "127.0.0.1") for e in connect])
        try:
            runner = NodeRunner(plan, name, session, run, free_running=free_running, period=period)
            return runner.run()
        except KeyboardInterrupt:  # (Ctrl-C reaches the whole process group)
            return 1
        finally:
            session.close()

    return ForkedNode(main)


@dataclass
class LocalRun:
    """A run of every node of a plan on this machine (but ``remote`` ones).

    ``start`` forks the nodes (``spawn``, if given, starts a node its own
    way: ``trc node`` as a subprocess); ``run`` coordinates to the end and
    returns the nodes' final words; ``close`` ends every process still there.
    """

    plan: HierarchyPlan
    run_name: str = "default"
    free_running: bool = False
    period: float = 0.05
    node_timeout: float | None = None
    join_timeout: float = 60.0
    listen: Sequence[str] = ()
    connect: Sequence[str] = ()
    remote: Sequence[str] = ()
    spawn: Callable[[str, list[str]], NodeProcess] | None = None
    processes: dict[str, NodeProcess] = field(default_factory=dict)

    def start(self) -> list[str]:
        """Fork the local nodes, then open the coordinator's session; its endpoints."""
        names = node_names(self.plan, self.free_running)
        self.names = names
        # A port at random: the nodes must know it before the coordinator listens
        # (it cannot fork once its session runs); if it is taken, opening fails.
        endpoints = list(self.listen) or [f"tcp/127.0.0.1:{_pick.randrange(20000, 60000)}"]
        self._start_nodes(endpoints)
        try:
            self.session = open_session(endpoints, self.connect)
        except SessionError:
            self._end_nodes()
            raise
        self.coordinator = Coordinator(
            self.plan,
            names,
            self.session,
            self.run_name,
            free_running=self.free_running,
            node_timeout=self.node_timeout,
            join_timeout=self.join_timeout,
            processes=self.processes,
        )
        return endpoints

    def _start_nodes(self, endpoints: list[str]) -> None:
        # Fork before opening a session: a process must not fork once Zenoh's
        # threads run. The nodes keep trying to connect until the coordinator listens.
        for name in self.names:
            if name in self.remote:
                continue
            if self.spawn is not None:
                self.processes[name] = self.spawn(name, endpoints)
            else:
                self.processes[name] = fork_node(
                    self.plan,
                    name,
                    endpoints,
                    self.run_name,
                    free_running=self.free_running,
                    period=self.period,
                )

    def _end_nodes(self) -> None:
        for process in self.processes.values():
            process.kill()
            process.wait()
        self.processes.clear()

    def run(
        self, on_step: Callable[[int, Mapping[str, Json]], None] | None = None
    ) -> dict[str, Json]:
        """Coordinate the run to its end (raises ``NodeFault``)."""
        return self.coordinator.run(on_step)

    @property
    def steps(self) -> int:
        """How many updates every node finished."""
        return self.coordinator.step + 1

    def close(self, grace: float = 3.0) -> None:
        """Wait for the node processes; end those still running after ``grace``."""
        deadline = time.monotonic() + grace
        for process in self.processes.values():
            try:
                process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.terminate()
        for process in self.processes.values():
            try:
                process.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        if getattr(self, "session", None) is not None:
            self.coordinator.close()
            self.session.close()

    def __enter__(self) -> LocalRun:
        self.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def node_names(plan: Any, free_running: bool) -> list[str]:
    """The names of a plan's nodes: from ``plan.node_names()`` where the plan
    knows them without building its hierarchy (a robot's nodes open a
    simulator each), else from the hierarchy built."""
    named = getattr(plan, "node_names", None)
    if named is not None:
        return list(named())
    return [n.name for n in plan.build(free_running).nodes]
