"""Blocks-world scenarios: an initial layout, goal towers and a scripted person, as TOML.

A scenario is everything a run needs besides the program: which world (the
two-arm world of ``programs/towers.tr`` or the one-arm world of
``programs/tower.tr``), where the blocks start, the towers to build (from
which the tasks to start are derived) and a person who helps and hinders at
given simulated times. Keeping them as data files lets the TR runtime, the
PyBullet robot and the benchmarks share one set of test situations.

The file format (every list of blocks is written TOP FIRST, like the goal
lists of BLOCKS.md)::

    name = "paper_labcot"
    description = "..."
    world = "two_arm"                 # or "one_arm"
    duration = 1.0                    # optional: seconds per pickup or putdown

    [layout]                          # per table, its stacks, each top first
    left_table = [["b", "c"]]         # b on c on left_table
    shared_table = [["a"], ["l"]]
    right_table = [["t"], ["o"]]

    [holding]                         # optional: arm = block held at the start
    left = "x"

    [[goal]]                          # one per tower, top first
    tower = ["l", "a", "b"]           # l on a on b on ...
    table = "right_table"             # ... right_table (omit in the one-arm world)

    [[person]]                        # optional, any number
    do = "move o to left_table at 1"  # or "add B to P at T" / "remove B at T"
    help = "why it helps"             # or hinder = "..." or note = "..."
    # do = "pass hand over right_table at 4 for 3": a hand between the table's
    # cameras and its blocks for 3 s (on the robot; the symbolic world sees no hand)

    [random_person]                   # optional: random legal moves by the person
    moves = 3                         # how many
    seed = 7                          # which (the same seed, the same moves)
    from = 2.0                        # at random times between these (seconds)
    to = 10.0

    [conditions]                      # optional, the PyBullet robot's world only
    yaw = 0.6                         # each initial stack turned by a random angle in
                                      # +-yaw radians, from the run's seed (default 0.25)
    brightness = 0.5                  # camera image gain (default 1)
    pixel_noise = 8.0                 # sigma of Gaussian pixel noise, 0 to 255 (default 0)
    shadows = true                    # shadows in the camera images (default false)
    light = { direction = [1.0, 0.5, 2.0], ambient = 0.5, diffuse = 0.5 }
                                      # the camera's light (default: from straight above,
                                      # ambient 0.6, diffuse 0.4)

Person edits follow ``robot.blocks.Edit``: applied only if legal at their
time (the block clear and not engaged by an arm, the place a table or a
clear block that no arm is engaged with), else skipped and reported. Their
times are the symbolic world's; the robot runs them ``PERSON_SCALE`` times
later (a hand's duration is the robot's own seconds).
"""

from __future__ import annotations

import random
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # (the robot extra brings tomli before Python 3.11)
    import tomli as tomllib

from robot.blocks import (
    KINDS,
    TABLE,
    BlocksWorld,
    Edit,
    GoalTower,
    WorldKind,
    goal_reached,
    is_block_name,
)
from trlang.terms import make_list

__all__ = [
    "SCENARIO_DIR",
    "Scenario",
    "ScenarioError",
    "goal_reached",
    "load_scenario",
    "parse_scenario",
    "program_for",
    "scenario_names",
    "tasks_for",
]

SCENARIO_DIR = Path(__file__).parent / "scenarios"

PROGRAMS: dict[str, str] = {"two_arm": "programs/towers.tr", "one_arm": "programs/tower.tr"}
"""The tower program (relative to the repository) that drives each world kind."""


class ScenarioError(ValueError):
    """A scenario file is malformed or inconsistent; the message names the file."""


def tasks_for(kind: WorldKind, goals: Iterable[GoalTower]) -> list[object]:
    """The tasks to start for the goals: ``build(Blocks, Table)`` per tower in the
    two-arm world, ``make_tower(Blocks)`` in the one-arm world (lists top first)."""
    if kind.name == "one_arm":
        return [("make_tower", make_list(g.blocks)) for g in goals]
    return [("build", make_list(g.blocks), g.table) for g in goals]


def program_for(kind: WorldKind) -> str:
    """The tower program for a world kind, as a path relative to the repository."""
    return PROGRAMS[kind.name]


@dataclass(frozen=True)
class Light:
    """The cameras' light: direction (towards the light), ambient and diffuse parts."""

    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.4


@dataclass(frozen=True)
class Conditions:
    """What a scenario sets about the robot's world beyond the layout (``[conditions]``)."""

    yaw: float = 0.25
    brightness: float = 1.0
    pixel_noise: float = 0.0
    light: Light = Light()
    shadows: bool = False


@dataclass(frozen=True)
class Scenario:
    """A loaded, checked scenario."""

    name: str
    description: str
    kind: WorldKind
    on: dict[str, str]
    holding: dict[str, str]
    goals: tuple[GoalTower, ...]
    edits: tuple[Edit, ...] = ()
    duration: float = 1.0
    path: Path | None = field(default=None, compare=False)
    conditions: Conditions = Conditions()

    def blocks(self) -> tuple[str, ...]:
        return tuple(sorted([*self.on, *self.holding.values()]))

    def make_world(self, person: bool = True) -> BlocksWorld:
        """A fresh world at time 0 in the initial layout, with the person's edits
        scheduled unless ``person`` is false."""
        return BlocksWorld(
            self.kind,
            self.on,
            self.holding,
            duration=self.duration,
            edits=self.edits if person else (),
        )

    def tasks(self) -> list[object]:
        """The task terms to start (see ``tasks_for``)."""
        return tasks_for(self.kind, self.goals)

    def program(self) -> str:
        """The tower program that runs this scenario (relative to the repository)."""
        return program_for(self.kind)

    def is_goal(self, world: BlocksWorld) -> bool:
        """Whether ``world`` has reached this scenario's goal."""
        return goal_reached(world, self.goals)


def scenario_names() -> list[str]:
    """The names of the scenarios shipped in ``robot/scenarios``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``"paper_labcot"``) or any scenario file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        path = SCENARIO_DIR / f"{name_or_path}.toml"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        known = ", ".join(scenario_names())
        raise ScenarioError(
            f"cannot read scenario {name_or_path!s}: {exc} (known: {known})"
        ) from None
    return parse_scenario(text, path.stem, path)


def parse_scenario(text: str, name: str = "<string>", path: Path | None = None) -> Scenario:
    """Read and check a scenario from TOML text; raises ``ScenarioError``."""
    where = str(path) if path else name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    try:
        return _build(data, name, path)
    except (ValueError, TypeError, KeyError) as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _strings(value: object, what: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{what} must be a list of block names")
    return list(value)


def _build(data: dict, name: str, path: Path | None) -> Scenario:
    unknown = set(data) - {"name", "description", "world", "duration", "layout", "holding"}
    unknown -= {"goal", "person", "random_person", "conditions"}
    if unknown:
        raise ValueError(f"unknown keys {sorted(unknown)}")
    kind_name = data.get("world", "two_arm")
    if kind_name not in KINDS:
        raise ValueError(f"world must be one of {sorted(KINDS)}, not {kind_name!r}")
    kind = KINDS[kind_name]

    on: dict[str, str] = {}
    for table, stacks in data.get("layout", {}).items():
        if not kind.is_table(table):
            raise ValueError(f"layout names {table!r}, not a table of the {kind.name} world")
        if not isinstance(stacks, list):
            raise ValueError(f"layout.{table} must be a list of stacks")
        for stack in stacks:
            blocks = _strings(stack, f"a stack on {table}")
            if not blocks:
                raise ValueError(f"an empty stack on {table}")
            for block, below in zip(blocks, [*blocks[1:], table], strict=True):
                if block in on:
                    raise ValueError(f"block {block!r} appears twice in the layout")
                on[block] = below
    holding = dict(data.get("holding", {}))
    for block in holding.values():
        if block in on:
            raise ValueError(f"block {block!r} is both held and in the layout")
    duration = float(data.get("duration", 1.0))
    # BlocksWorld checks names, arms and the layout's shape.
    BlocksWorld(kind, on, holding, duration=duration)
    present = set(on) | set(holding.values())

    goals = []
    in_goal: set[str] = set()
    for entry in data.get("goal", []):
        blocks = _strings(entry.get("tower"), "goal.tower")
        table = entry.get("table", TABLE if kind.name == "one_arm" else None)
        if not kind.is_table(table):
            raise ValueError(f"goal table {table!r} is not a table of the {kind.name} world")
        if not blocks:
            raise ValueError("a goal tower with no blocks")
        for block in blocks:
            if block not in present:
                raise ValueError(f"goal block {block!r} is not in the initial layout")
            if block in in_goal:
                raise ValueError(f"block {block!r} is in two goal towers")
            in_goal.add(block)
        goals.append(GoalTower(tuple(blocks), table))
    if not goals:
        raise ValueError("no [[goal]] towers")

    edits = []
    known = set(present)
    for entry in data.get("person", []):
        notes = [f"{k}: {entry[k]}" for k in ("help", "hinder") if k in entry]
        notes += [entry["note"]] if "note" in entry else []
        edit = Edit.parse(entry["do"], "; ".join(notes))
        if edit.op == "hand":
            if not kind.is_table(edit.place):
                raise ValueError(f"person edit {entry['do']!r}: {edit.place!r} is not a table")
            edits.append(edit)
            continue
        if not is_block_name(edit.block):
            raise ValueError(f"person edit {entry['do']!r}: {edit.block!r} is not a block name")
        if edit.op != "add" and edit.block not in known:
            raise ValueError(f"person edit {entry['do']!r}: no block {edit.block!r} by then")
        if edit.place is not None and not (kind.is_table(edit.place) or is_block_name(edit.place)):
            raise ValueError(f"person edit {entry['do']!r}: {edit.place!r} is not a place")
        known.add(edit.block)
        edits.append(edit)

    edits += _random_person(data.get("random_person"))

    return Scenario(
        name=str(data.get("name", name)),
        description=str(data.get("description", "")),
        kind=kind,
        on=on,
        holding=holding,
        goals=tuple(goals),
        edits=tuple(sorted(edits, key=lambda e: e.time)),
        duration=duration,
        path=path,
        conditions=_conditions(data.get("conditions")),
    )


def _number(table: dict, key: str, where: str, default: float, low: float, high: float) -> float:
    """``table[key]`` as a number in [low, high] (``default`` if absent)."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where}.{key} must be a number, not {value!r}")
    if not (low <= float(value) <= high):
        raise ValueError(f"{where}.{key} must be between {low:g} and {high:g}, not {value!r}")
    return float(value)


def _conditions(table: object) -> Conditions:
    if table is None:
        return Conditions()
    if not isinstance(table, dict):
        raise ValueError("[conditions] must be a table")
    unknown = set(table) - {"yaw", "brightness", "pixel_noise", "light", "shadows"}
    if unknown:
        raise ValueError(f"unknown keys in [conditions]: {sorted(unknown)}")
    shadows = table.get("shadows", False)
    if not isinstance(shadows, bool):
        raise ValueError(f"conditions.shadows must be true or false, not {shadows!r}")
    light = Light()
    if "light" in table:
        spec = table["light"]
        if not isinstance(spec, dict) or set(spec) - {"direction", "ambient", "diffuse"}:
            raise ValueError("conditions.light takes direction = [x, y, z], ambient, diffuse")
        direction = spec.get("direction", list(light.direction))
        if (
            not isinstance(direction, list)
            or len(direction) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in direction)
            or not any(direction)
        ):
            raise ValueError(
                f"conditions.light.direction must be three numbers, not all 0: {direction!r}"
            )
        light = Light(
            (float(direction[0]), float(direction[1]), float(direction[2])),
            _number(spec, "ambient", "conditions.light", light.ambient, 0.0, 1.0),
            _number(spec, "diffuse", "conditions.light", light.diffuse, 0.0, 1.0),
        )
    return Conditions(
        yaw=_number(table, "yaw", "conditions", 0.25, 0.0, 3.1416),
        brightness=_number(table, "brightness", "conditions", 1.0, 0.05, 4.0),
        pixel_noise=_number(table, "pixel_noise", "conditions", 0.0, 0.0, 255.0),
        light=light,
        shadows=shadows,
    )


def _random_person(table: object) -> list[Edit]:
    """``[random_person]``: ``moves`` random edits at random times in [from, to]."""
    if table is None:
        return []
    if not isinstance(table, dict):
        raise ValueError("[random_person] must be a table")
    unknown = set(table) - {"moves", "seed", "from", "to"}
    if unknown or "moves" not in table:
        raise ValueError("[random_person] takes moves, seed, from and to (moves is needed)")
    moves, seed = table["moves"], table.get("seed", 0)
    for key, value in (("moves", moves), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"random_person.{key} must be a whole number >= 0, not {value!r}")
    start = _number(table, "from", "random_person", 0.0, 0.0, 1e6)
    end = _number(table, "to", "random_person", start + 10.0, start, 1e6)
    rng = random.Random(seed)
    times = sorted(rng.uniform(start, end) for _ in range(moves))
    return [
        Edit(round(t, 3), "random", "", None, "random person", seed=seed * 1000 + k)
        for k, t in enumerate(times)
    ]
