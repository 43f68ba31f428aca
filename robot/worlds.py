"""The robot's worlds as ``trlang.worlds`` entry points (``pyproject.toml``):
``symbolic``, the blocks world with no physics, and ``pybullet``, the
two-armed robot. Loading this module imports no backend; a world imports its
own when it runs (``trlang.worlds`` describes the interface).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Sequence
from typing import Any

from trlang.program import Program
from trlang.runtime.trace import Trace

INSTALL = "pip install 'trlang[robot]'"


def _installed(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


class RobotWorld:
    """One of the robot's worlds; ``needs`` are the modules it imports that the
    language does not (each a tuple of alternatives: ``tomli`` stands in for
    ``tomllib`` before Python 3.11)."""

    def __init__(self, name: str, needs: Sequence[tuple[str, ...]]) -> None:
        self.name = name
        self.needs = tuple(needs)

    def __repr__(self) -> str:
        return f"<the {self.name} world>"

    def missing(self) -> list[str]:
        """The modules it needs that are not installed."""
        return [mods[0] for mods in self.needs if not any(_installed(m) for m in mods)]

    def unavailable(self) -> str | None:
        if not self.missing():
            return None
        return f"the {self.name} world needs the robot extra: {INSTALL}"

    def run(self, program: Program, tasks: list[tuple[str, object]] | None, args: Any) -> int:
        if self.name == "pybullet":
            from robot.pybullet_run import run_pybullet

            return run_pybullet(program, tasks, args)
        from robot.run import run_world

        return run_world(program, tasks, args)

    def plan(self, program: Program, tasks: list[tuple[str, object]] | None, args: Any) -> Any:
        """The hierarchy as a ``trlang.distributed`` plan (``trc run --distributed``,
        ``trc node``): ``robot.distributed``'s for the symbolic world,
        ``robot.pybullet_distributed``'s for the PyBullet robot."""
        from trlang.worlds import WorldError

        if self.name == "pybullet":
            from robot.pybullet_distributed import PybulletPlan
            from robot.scenario import ScenarioError

            try:
                return PybulletPlan.from_args(program, tasks, args)
            except ScenarioError as e:
                raise WorldError(str(e)) from None
        if self.name != "symbolic":
            raise WorldError(f"the {self.name} world cannot run distributed (it has no plan)")
        if not getattr(args, "scenario", None):
            raise WorldError("--world symbolic needs --scenario FILE (or a scenario name)")
        from robot.distributed import SymbolicPlan
        from robot.scenario import ScenarioError

        try:
            return SymbolicPlan.from_args(program, tasks, args)
        except ScenarioError as e:
            raise WorldError(str(e)) from None

    def open_session(
        self,
        program: Program,
        scenario: str | None,
        tasks: Sequence[tuple[str, object]] | None,
        *,
        trace: Trace | None = None,
        report: Callable[[str], None] | None = None,
        person: bool = True,
        engine: str = "fast",
    ) -> Any:
        from robot.session import WorldSession

        return WorldSession.open(
            program,
            self.name,
            scenario,
            tasks,
            trace=trace,
            report=report,
            person=person,
            engine=engine,
        )


_TOML = ("tomllib", "tomli")  # (the scenario files)

SYMBOLIC = RobotWorld("symbolic", [_TOML])
PYBULLET = RobotWorld("pybullet", [_TOML, ("pybullet",), ("numpy",), ("cv2",)])
