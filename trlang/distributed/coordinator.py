"""The coordinator of a distributed run: it starts each update, watches the
nodes and ends the run. It runs no node and holds no belief.

In lockstep it publishes ``{"go": k}`` and waits for every node's status of
update k (the nodes exchange sensing and task parameters among themselves,
in the paper's order); the plan then says whether the run is done. Free-
running, the nodes update on their own and their statuses are heartbeats.

Faults end the run with ``NodeFault``, never a hang: a node whose liveliness
token vanishes (its process died, or its machine went away) or whose process
exited is reported at once; a node that stops answering is reported after
``node_timeout`` wall seconds without its status (lockstep) or without a
heartbeat (free-running), the nodes at fault found by asking each what it is
doing (a node that does not answer at all is the one that hangs).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import zenoh

from trlang.distributed.plan import HierarchyPlan, Json, NodeFault
from trlang.distributed.session import Inbox, Received, publisher
from trlang.distributed.wire import COORDINATOR, Keys, WireError, decode, encode

log = logging.getLogger("trlang.distributed")

LOCKSTEP_TIMEOUT = 10.0
"""Wall seconds the coordinator waits for a node's status in lockstep."""
FREE_RUNNING_TIMEOUT = 1.5
"""Wall seconds without a node's heartbeat before it is said to have stopped answering
(then it is asked, for at most 0.25 s: reported within 2 s)."""


class NodeProcess(Protocol):
    """What the coordinator needs of a node's process (``subprocess.Popen`` has it)."""

    pid: int

    def poll(self) -> int | None: ...
    def wait(self, timeout: float | None = None) -> int: ...
    def terminate(self) -> None: ...
    def kill(self) -> None: ...


class Coordinator:
    """Steps and watches the nodes ``names`` of a run on ``session``.

    ``processes`` are the nodes this process started (by name), watched for
    an early exit as well as through Zenoh.
    """

    def __init__(
        self,
        plan: HierarchyPlan,
        names: Sequence[str],
        session: zenoh.Session,
        run: str,
        *,
        free_running: bool = False,
        node_timeout: float | None = None,
        join_timeout: float = 60.0,
        processes: Mapping[str, NodeProcess] | None = None,
        report: Callable[[str], None] | None = None,
    ) -> None:
        self.plan = plan
        self.names = tuple(names)
        self.session = session
        self.keys = Keys(run)
        self.free_running = free_running
        default = FREE_RUNNING_TIMEOUT if free_running else LOCKSTEP_TIMEOUT
        self.node_timeout = default if node_timeout is None else node_timeout
        # How long a node not heard from has to say what it is doing: free-running
        # within the 2 s of a fault report; in lockstep, long enough for a loaded machine.
        self._ask_timeout = 0.25 if free_running else 1.0
        self.join_timeout = join_timeout
        self.processes = dict(processes or {})
        self.report = report or log.warning
        self.step = -1
        self._identity = plan.identity()
        self.statuses: dict[str, Json] = {}
        self.inbox = Inbox()
        self.inbox.subscribe(session, self.keys.all_status())
        self.inbox.subscribe(session, self.keys.all_final())
        self.inbox.watch(session, self.keys.all_alive())
        self._control = publisher(session, self.keys.control())
        self._token = session.liveliness().declare_token(self.keys.alive(COORDINATOR))
        self._alive: set[str] = set()
        self._heard: dict[str, float] = {}
        self._finals: dict[str, Json] = {}
        self._stopping = False
        self._gone: dict[str, float] = {}

    # -- the run --------------------------------------------------------------------

    def run(
        self, on_step: Callable[[int, Mapping[str, Json]], None] | None = None
    ) -> dict[str, Json]:
        """Run to the end; the nodes' final words by name. Raises ``NodeFault``."""
        self._wait_for_nodes()
        try:
            if self.free_running:
                self._run_free(on_step)
            else:
                self._run_lockstep(on_step)
        except NodeFault as fault:
            self._send({"abort": str(fault)})
            raise
        except BaseException:  # (Ctrl-C: the nodes stop too, rather than wait)
            self._send({"abort": "the coordinator was interrupted"})
            raise
        self._send({"stop": self.step})
        return self._wait_for_finals()

    def _wait_for_nodes(self) -> None:
        deadline = time.monotonic() + self.join_timeout
        while not self._alive >= set(self.names):
            missing = sorted(set(self.names) - self._alive)
            self._check_processes(joined=False)
            if time.monotonic() > deadline:
                raise NodeFault(
                    f"node {_names(missing)} did not join within {self.join_timeout:.0f} s",
                    tuple(missing),
                    -1,
                )
            self._take(self.inbox.get(timeout=0.05))

    def _run_lockstep(self, on_step: Callable[[int, Mapping[str, Json]], None] | None) -> None:
        while True:
            step = self.step + 1
            self._send({"go": step})
            waiting = set(self.names)
            since = time.monotonic()
            while waiting:
                self._check_processes()
                if time.monotonic() - since > self.node_timeout:
                    self._not_answering(sorted(waiting))
                received = self.inbox.get(timeout=0.05)
                node = self._take(received)
                if node is not None and self._status_step(node) == step:
                    waiting.discard(node)
            self.step = step
            if on_step is not None:
                on_step(step, self.statuses)
            if self.plan.finished(step, self.statuses):
                return

    def _run_free(self, on_step: Callable[[int, Mapping[str, Json]], None] | None) -> None:
        started = time.monotonic()
        self._heard = dict.fromkeys(self.names, started)
        self._send({"go": 0})
        checked = -1
        while True:
            self._check_processes()
            now = time.monotonic()
            late = sorted(n for n, t in self._heard.items() if now - t > self.node_timeout)
            if late:
                self._not_answering(late)
            self._take(self.inbox.get(timeout=0.05))
            if len(self.statuses) == len(self.names):
                self.step = min(self._status_step(n) for n in self.names)
                if self.step > checked:
                    checked = self.step
                    if on_step is not None:
                        on_step(self.step, self.statuses)
                    if self.plan.finished(self.step, self.statuses):
                        return

    def _wait_for_finals(self) -> dict[str, Json]:
        deadline = time.monotonic() + self.node_timeout
        self._stopping = True
        while set(self._finals) < set(self.names):
            for node, when in self._gone.items():
                if node not in self._finals and time.monotonic() - when > 1.0:
                    self._fault(node, "died while the run was stopping")
            if time.monotonic() > deadline:
                missing = sorted(set(self.names) - set(self._finals))
                raise NodeFault(
                    f"node {_names(missing)} did not stop within {self.node_timeout:.1f} s",
                    tuple(missing),
                    self.step,
                    self.plan.clock(self.statuses),
                )
            self._take(self.inbox.get(timeout=0.05))
        return dict(self._finals)

    # -- receiving and faults -----------------------------------------------------

    def _take(self, received: Received | None) -> str | None:
        """Handle one thing received; the node whose status it was, if it was one."""
        if received is None:
            return None
        node = self.keys.node_of(received.key)
        if received.kind == "alive":
            self._alive.add(node)
            return None
        if received.kind == "gone":
            if node in self.names and node not in self._finals:
                if self._stopping:  # (its final word may still be on its way)
                    self._gone.setdefault(node, time.monotonic())
                else:
                    self._fault(node, "died (its Zenoh session vanished)")
            return None
        if node not in self.names:
            return None
        try:
            message = decode(received.payload)
        except WireError as e:
            self.report(f"dropped an undecodable message from node {node!r}: {e}")
            return None
        if "failed" in message:
            self._fault(node, f"failed: {message['failed']}")
        if "final" in message and isinstance(message["final"], dict):
            self._finals[node] = message["final"]
            return None
        status = message.get("status")
        if type(message.get("step")) is not int or not isinstance(status, dict):
            self.report(f"dropped a status from node {node!r} that is not {{step, status}}")
            return None
        if message.get("plan") != self._identity:
            self._fault(
                node,
                "runs another hierarchy: its program, world, scenario or tasks are not "
                "the coordinator's",
            )
        self.statuses[node] = {**status, "_step": message["step"]}
        self._heard[node] = time.monotonic()
        return node

    def _status_step(self, node: str) -> int:
        return int(self.statuses.get(node, {}).get("_step", -1))

    def _check_processes(self, joined: bool = True) -> None:
        for name, process in self.processes.items():
            code = process.poll()
            if code is not None and name not in self._finals:
                when = "before joining" if not joined else "in the middle of the run"
                self._fault(name, f"exited with status {code} {when}")

    def _fault(self, node: str, what: str) -> None:
        clock = self.plan.clock(self.statuses)
        raise NodeFault(f"node {node!r} {what} {self._when(clock)}", (node,), self.step, clock)

    def _when(self, clock: float | None) -> str:
        """When a fault is seen: the update under way, and the plan's clock then."""
        if self.free_running:
            text = f"after update {self.step} of every node" if self.step >= 0 else "at the start"
        else:
            text = f"during update {self.step + 1}"
        if clock is not None:
            text += f", the clock at {clock:.2f} s simulated"
        return text

    def _not_answering(self, waiting: list[str]) -> None:
        """Ask the nodes not heard from what they are doing; fault the ones at fault."""
        phases: dict[str, str] = {}
        for name in waiting:
            replies = self.session.get(self.keys.state(name), timeout=self._ask_timeout)
            for reply in replies:
                if reply.ok is not None:
                    try:
                        phases[name] = str(decode(reply.ok.payload.to_bytes()).get("phase"))
                    except WireError:
                        pass
        silent = [n for n in waiting if n not in phases]
        busy = [n for n in waiting if n in phases and not phases[n].startswith("waiting")]
        culprits = silent or busy or waiting
        if silent:
            how = "does not answer at all"
        elif busy:
            how = "is still " + "; ".join(phases[n] for n in culprits)
        else:
            how = "is waiting: " + "; ".join(f"{n} {phases[n]}" for n in culprits)
        clock = self.plan.clock(self.statuses)
        raise NodeFault(
            f"node {_names(culprits)} stopped answering {self._when(clock)}: "
            f"nothing from it for {self.node_timeout:.1f} s wall, it {how}",
            tuple(culprits),
            self.step,
            clock,
        )

    def _send(self, message: dict[str, Any]) -> None:
        self._control.put(encode(message))

    def close(self) -> None:
        self._token.undeclare()


def _names(names: Sequence[str]) -> str:
    return ", ".join(repr(n) for n in names)
