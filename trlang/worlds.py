"""The worlds a TR program runs in (``trc run --world``, ``trc repl --world``),
found through the ``trlang.worlds`` entry-point group, so that the language
imports none of them: a world is whatever an installed distribution registers,
e.g. (the robot's, in this project's ``pyproject.toml``)::

    [project.entry-points."trlang.worlds"]
    symbolic = "robot.worlds:SYMBOLIC"

The entry point's object (see ``World``) is cheap to load: it imports its
backend only when it runs. ``find_world`` says what to install when a world,
or what it needs, is missing.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable, Sequence
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, Any, Protocol

from trlang.errors import TRError

if TYPE_CHECKING:
    from trlang.program import Program
    from trlang.runtime.trace import Trace

GROUP = "trlang.worlds"

ROBOT_EXTRA = "pip install 'trlang[robot]'"
"""What installs the robot's worlds (``symbolic``, ``pybullet``) and what they need."""

#: the worlds this project's robot registers, for the message when none is
ROBOT_WORLDS = ("symbolic", "pybullet")

log = logging.getLogger("trlang.worlds")


class WorldError(TRError):
    """A world that is not installed, or cannot run here: the message says
    what to install."""


class World(Protocol):
    """What a ``trlang.worlds`` entry point names."""

    name: str

    def unavailable(self) -> str | None:
        """``None`` if the world can run here, else what to install (one line)."""
        ...

    def run(
        self, program: Program, tasks: list[tuple[str, object]] | None, args: argparse.Namespace
    ) -> int:
        """``trc run PROGRAM --world NAME``: run and report; the exit status."""
        ...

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
        """A session the REPL steps (``trc repl PROGRAM --world NAME``)."""
        ...


def _entry_points() -> list[EntryPoint]:
    return sorted(entry_points(group=GROUP), key=lambda ep: ep.name)


def world_names() -> list[str]:
    """The names of the installed worlds."""
    return [ep.name for ep in _entry_points()]


def find_world(name: str) -> World:
    """The installed world ``name``, ready to run. Raises ``WorldError``
    saying what to install if it is not installed or what it needs is not."""
    found = [ep for ep in _entry_points() if ep.name == name]
    if not found:
        if name in ROBOT_WORLDS:
            raise WorldError(f"the {name} world needs the robot extra: {ROBOT_EXTRA}")
        names = world_names()
        hint = f"the worlds installed: {', '.join(names) or 'none'}"
        if not set(ROBOT_WORLDS) <= set(names):
            hint += f"; {ROBOT_EXTRA} adds {' and '.join(ROBOT_WORLDS)}"
        raise WorldError(f"no world {name!r} is installed ({hint})")
    ep = found[0]
    log.debug("world %s: %s (entry point of %s)", name, ep.value, _dist_name(ep))
    try:
        world: World = ep.load()
    except ImportError as e:  # (the distribution that registers it is broken)
        raise WorldError(f"the {name} world cannot load ({e}): reinstall {_dist_name(ep)}") from e
    missing = world.unavailable()
    if missing is not None:
        raise WorldError(missing)
    return world


def _dist_name(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return dist.name if dist is not None else "its distribution"
