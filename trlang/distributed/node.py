"""One node of a hierarchy in its own process (``trc node NAME ...``).

In lockstep the node waits for the coordinator's ``{"go": k}`` and then does
its part of update k in the paper's order (Definitions 5-9): it waits for
step k's observations from each child, revises its belief (tau) and sends
its own observations up (phi); it waits for step k's task parameters from
each parent, selects its policy (lambda), acts, expects (gamma) and sends
task parameters down (psi); then it says its status. The data each node
waits for is exactly what the in-process update has computed before it, so
the result is the same, step for step (hierarchy.py's ``ActiveHierarchy``).

Free-running, the node updates every ``period`` seconds of wall time with
the latest message from each neighbour (none yet: the empty set), and says
its status each time (the coordinator's heartbeat).

A message that does not decode is reported and dropped; the node stops
when the coordinator says so or vanishes.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh

from trlang.distributed.plan import HierarchyPlan
from trlang.distributed.session import Inbox, Received, has_subscriber, publisher
from trlang.distributed.wire import (
    COORDINATOR,
    TERMS,
    Keys,
    WireError,
    decode,
    encode,
)
from trlang.errors import TRError
from trlang.runtime.hierarchy import ActiveNode, Connection, _as_set

log = logging.getLogger("trlang.distributed")

JOIN_TIMEOUT = 60.0
"""Wall seconds a node waits for its neighbours and the coordinator to appear."""


class NodeStopped(TRError):
    """The run ended under the node: the coordinator aborted or vanished."""


class NodeRunner:
    """Runs node ``name`` of ``plan``'s hierarchy on ``session``."""

    def __init__(
        self,
        plan: HierarchyPlan,
        name: str,
        session: zenoh.Session,
        run: str,
        *,
        free_running: bool = False,
        period: float = 0.05,
        report: Callable[[str], None] | None = None,
        join_timeout: float = JOIN_TIMEOUT,
    ) -> None:
        self.plan = plan
        self.hierarchy = plan.build(free_running)
        self.node = self.hierarchy.node(name)
        runs = getattr(plan, "runs", None)
        if runs is not None:  # (the plan may ready what this process alone needs)
            runs(name, free_running)
        self.wire = getattr(plan, "wire", None) or TERMS
        self.name = name
        self.session = session
        self.keys = Keys(run)
        self.free_running = free_running
        self.period = period
        self.report = report or log.warning
        self.join_timeout = join_timeout
        self.below: tuple[Connection, ...] = self.hierarchy.connections_below(name)
        self.above: tuple[Connection, ...] = self.hierarchy.connections_above(name)
        self.step = -1
        self.phase = "starting"
        self.inbox = Inbox()
        self._identity = plan.identity()
        self._future: dict[str, list[tuple[int, frozenset[object]]]] = {}
        self._controls: list[dict[str, Any]] = []
        self._latest: dict[str, frozenset[object]] = {}

    # -- set-up ---------------------------------------------------------------------

    def _join(self) -> None:
        """Subscribe to every input, wait until every output has its subscriber,
        then show the liveliness token (the coordinator starts when all are up)."""
        k = self.keys
        self._inputs_below = {k.sensing(c.lower, self.name): c for c in self.below}
        self._inputs_above = {k.task_parameters(c.upper, self.name): c for c in self.above}
        for key in [*self._inputs_below, *self._inputs_above, k.control()]:
            self.inbox.subscribe(self.session, key)
        self.inbox.watch(self.session, k.all_alive())
        self._up = {k.sensing(self.name, c.upper): c for c in self.above}
        self._down = {k.task_parameters(self.name, c.lower): c for c in self.below}
        self._publishers = {key: publisher(self.session, key) for key in [*self._up, *self._down]}
        self._status = publisher(self.session, k.status(self.name))
        self._final = publisher(self.session, k.final(self.name))
        self._queryable = self.session.declare_queryable(k.state(self.name), self._answer_state)
        outputs = [*self._publishers.values(), self._status, self._final]
        deadline = time.monotonic() + self.join_timeout
        while not all(has_subscriber(p) for p in outputs):
            if time.monotonic() > deadline:
                waiting = [str(p.key_expr) for p in outputs if not has_subscriber(p)]
                raise NodeStopped(
                    f"node {self.name!r}: no one subscribed to {', '.join(waiting)} "
                    f"within {self.join_timeout:.0f} s (is the coordinator running?)"
                )
            time.sleep(0.01)
        self._token = self.session.liveliness().declare_token(k.alive(self.name))
        self.phase = "waiting for the coordinator"

    def _answer_state(self, query: zenoh.Query) -> None:
        query.reply(query.key_expr, encode({"step": self.step, "phase": self.phase}))

    # -- the run --------------------------------------------------------------------

    def run(self) -> int:
        """Join, update until told to stop; 0 on a normal stop, 1 if the run ended under it."""
        try:
            self._join()
            self.active = ActiveNode(
                self.node, self.node.initial_belief(), self.node.initial_policy()
            )
            if self.free_running:
                self._run_free()
            else:
                self._run_lockstep()
        except NodeStopped as e:
            self.report(str(e))
            return 1
        except TRError as e:  # (a plan's function failed: say why, to the coordinator too)
            message = f"node {self.name!r} failed in update {self.step}: {e}"
            self.report(message)
            self._status.put(encode({"failed": str(e)}))
            return 1
        final = self.plan.finish(self.name, self.active)
        self._final.put(encode({"final": final}))
        self._token.undeclare()
        return 0

    def _run_lockstep(self) -> None:
        while True:
            control = self._next_control()
            if "stop" in control:
                return
            step = control.get("go")
            if type(step) is not int:
                self.report(f"node {self.name!r}: dropped a control message {control!r}")
                continue
            self.step = step
            self._update(lambda keys, what: self._await(keys, self.step, what))
            self._say_status(step)

    def _run_free(self) -> None:
        started = time.monotonic()
        step = 0
        while True:
            self.step = step
            self._drain(until=None)
            if self._controls and any("stop" in c for c in self._controls):
                return
            self._update(lambda keys, what: [self._latest.get(k, frozenset()) for k in keys])
            self._say_status(step)
            step += 1
            self._drain(until=started + step * self.period)

    def _say_status(self, step: int) -> None:
        status = self.plan.status(self.name, self.active)
        self._status.put(encode({"step": step, "status": status, "plan": self._identity}))

    def _update(self, inputs: Callable[[list[str], str], list[frozenset[object]]]) -> None:
        """This node's part of one update (Definitions 5-9), its inputs from ``inputs``."""
        q = self.active
        node = self.node
        if self.below:
            self.phase = "waiting for sensing from " + ", ".join(c.lower for c in self.below)
            observations = frozenset().union(*inputs(list(self._inputs_below), "sensing"))
            self.phase = "revising its belief (tau)"
            q.belief = node.observation_update(observations, q.belief)
        for key, c in self._up.items():
            sensed = _as_set(c.sensing(q.belief), f"sensing function {c}")
            self._publishers[key].put(
                self.wire.encode_items(self.step, sensed, f"sensing function {c}")
            )
        if self.above:
            self.phase = "waiting for task parameters from " + ", ".join(
                c.upper for c in self.above
            )
            task_parameters = frozenset().union(
                *inputs(list(self._inputs_above), "task parameters")
            )
            self.phase = "selecting its policy (lambda)"
            q.policy = node.select_policy(task_parameters)
        self.phase = "acting (pi, gamma)"
        q.actions = frozenset(_as_set(q.policy(q.belief), f"policy of node {self.name!r}"))
        q.belief = node.action_update(q.actions, q.belief)
        for key, c in self._down.items():
            what = f"task-parameter function of {c}"
            sent = _as_set(c.task_parameters(q.actions), what)
            self._publishers[key].put(self.wire.encode_items(self.step, sent, what))
        self.phase = f"done with update {self.step}"

    # -- receiving ------------------------------------------------------------------

    def _await(self, keys: list[str], step: int, what: str) -> list[frozenset[object]]:
        """Step ``step``'s message on each of ``keys``, in the order of ``keys``."""
        got: dict[str, frozenset[object]] = {}
        for key in keys:
            for i, (s, items) in enumerate(self._future.get(key, [])):
                if s == step:
                    got[key] = items
                    del self._future[key][i]
                    break
        while len(got) < len(keys):
            received = self.inbox.get(timeout=0.5)
            if received is None:
                continue
            taken = self._take(received)
            if taken is None:
                continue
            key, s, items = taken
            if key in keys and s == step:
                got[key] = items
            elif s > step:
                self._future.setdefault(key, []).append((s, items))
            else:
                self.report(
                    f"node {self.name!r}: dropped {what} for step {s} on {key} (now {step})"
                )
        return [got[k] for k in keys]

    def _next_control(self) -> dict[str, Any]:
        while not self._controls:
            received = self.inbox.get(timeout=0.5)
            if received is not None:
                taken = self._take(received)
                if taken is not None:  # an input early: the next step's
                    key, s, items = taken
                    self._future.setdefault(key, []).append((s, items))
        return self._controls.pop(0)

    def _drain(self, until: float | None) -> None:
        """Take what has arrived; with ``until``, keep taking until that wall time."""
        while True:
            timeout = 0.0 if until is None else max(0.0, until - time.monotonic())
            received = self.inbox.get(timeout=timeout) if timeout > 0 else self._poll()
            if received is None:
                if until is None or time.monotonic() >= until:
                    return
                continue
            taken = self._take(received)
            if taken is not None:
                key, _, items = taken
                self._latest[key] = items

    def _poll(self) -> Received | None:
        return self.inbox.get(timeout=0.0001)

    def _take(self, received: Received) -> tuple[str, int, frozenset[object]] | None:
        """Handle control messages and liveliness; an input as (key, step, items).
        A message that does not decode is reported and dropped (``None``)."""
        key = received.key
        if received.kind == "gone":
            who = self.keys.node_of(key)
            if who == COORDINATOR:
                raise NodeStopped(f"node {self.name!r}: the coordinator is gone; stopping")
            return None  # (a node that dies mid-run: the coordinator says so, and aborts)
        if received.kind == "alive":
            return None
        try:
            if key == self.keys.control():
                control = decode(received.payload)
                if "abort" in control:
                    raise NodeStopped(
                        f"node {self.name!r}: stopped, as the coordinator aborted the run"
                    )
                self._controls.append(control)
                return None
            step, items = self.wire.decode_items(received.payload)
        except WireError as e:
            self.report(f"node {self.name!r}: dropped an undecodable message on {key}: {e}")
            return None
        return key, step, items
