"""A compiled TR program as a node of the cognitive hierarchy.

The node's belief state is the running ``Agent`` (its belief store, tasks and
timers); its observations are percepts (ground facts), given each update as a
full snapshot; its one policy reads the agent's current actions. The agent
needs the time of each update for its timers, so the node is given a clock
(the simulated world's, in every backend here): the hierarchy itself has none.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from trlang.errors import Report
from trlang.program import Program
from trlang.runtime.agent import Agent, CycleOutput
from trlang.runtime.hierarchy import Node, Policy
from trlang.runtime.trace import Trace


def as_text(say: Callable[[str], None] | None) -> Callable[[Report], None] | None:
    """An ``on_report`` that hands each report's text to ``say``."""
    if say is None:
        return None
    return lambda report: say(str(report))


def _current_actions(agent: Agent) -> frozenset:
    return frozenset(agent.actions)


class TRNode(Node[Agent, object, object, object]):
    """The top node of a hierarchy: a TR program as policy (paper, section 4)."""

    def __init__(
        self,
        program: Program,
        clock: Callable[[], float],
        tasks: Iterable[tuple[str, object]] | None = None,
        name: str = "tr",
        trace: Trace | None = None,
        on_report: Callable[[Report], None] | None = None,
        engine: str = "fast",
    ) -> None:
        super().__init__(name)
        self.engine = engine
        self.program = program
        self.clock = clock
        self.tasks = None if tasks is None else list(tasks)
        self.trace = trace
        self.on_report = on_report
        self.outputs: list[CycleOutput] = []  # every action change, for progress output

    def initial_belief(self) -> Agent:
        return Agent(
            self.program,
            tasks=self.tasks,
            trace=self.trace,
            on_report=self.on_report,
            engine=self.engine,
        )

    def initial_policy(self) -> Policy:
        return _current_actions

    def observation_update(self, observations: frozenset, belief: Agent) -> Agent:
        # A deterministic order for the snapshot: the percepts' solution order
        # must not depend on set iteration order.
        facts = sorted(observations, key=repr)
        self.outputs.extend(belief.sense(self.clock(), percepts=facts))
        return belief

    def action_update(self, actions: frozenset, belief: Agent) -> Agent:
        return belief
