"""The symbolic blocks world: the world node N0 behind the interface of BLOCKS.md.

The tower programs see only ``on(Block, Place)`` / ``holding(Arm, Block)``
percepts and command only the durative actions ``pickup(Arm, Block)`` and
``putdown(Arm, Place)``. This module is the exact, instant-free model of that
contract, so that a program's behaviour (moves, clashes, coping with a
person's help and hindrance) can be checked without physics.

Time is simulated. ``set_actions(actions, time)`` says what is commanded from
``time`` on; ``advance(to_time)`` lets the world run. Every change happens at
an exact event time: an action completes at its start + ``duration``, a
scripted person edit at its own time. ``next_event_time()`` lets a driver jump
from event to event instead of stepping.

The semantics, where BLOCKS.md leaves room, chosen so that a program sees
every mistake and the world never does anything it was not told to:

- An action starts the moment it is commanded if its preconditions hold and
  its arm is idle. If they do not hold it does nothing, and an ``ignored``
  event is recorded once (until the action is withdrawn); while it stays
  commanded it starts at the first later event at which they hold (a durative
  action proceeds while it is on and possible).
- An action must stay commanded for ``duration`` seconds; withdrawn earlier
  it is ``stopped`` and the world is exactly as before. A completed action
  that is still commanded does not run again until it is withdrawn and
  commanded anew.
- An arm runs one action at a time: a second command for a busy arm waits
  (reported as ``ignored`` once); two new commands for one idle arm are both
  refused (``ignored``, "conflicting commands").
- A block being picked up, a block held, and a block a putdown is aimed at
  are *engaged*: the other arm cannot pick them or put onto them, and the
  person cannot move, remove or cover them (such an edit is skipped and
  reported). So a started action always completes if it stays commanded.
- Two arms working on the same table at once is a ``clash``: recorded and
  counted (``clashes``) but not otherwise enforced; a good program avoids it.
- ``moves`` counts completed putdowns (the metric of ``bench/optimal.py``).

At one instant, completions are processed first (arms in name order), then
person edits (in script order), then waiting commands are retried.
"""

from __future__ import annotations

import math
import random
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from trlang.runtime.hierarchy import Connection, Node, Policy
from trlang.terms import format_term

EPS = 1e-9
"""Tolerance on event times, so that stepping by 0.1 s completes a 1 s action on time."""

LEFT_TABLE = "left_table"
SHARED_TABLE = "shared_table"
RIGHT_TABLE = "right_table"
TABLE = "table"

Term = object  # a ground term of trlang.terms: str atom or tuple compound

_BLOCK_NAME = re.compile(r"[a-z]\Z")


def _show(term: Term) -> str:
    """The canonical text of a term; ``repr`` for what is not one (a bad command)."""
    try:
        return format_term(term)
    except Exception:
        return repr(term)


def is_block_name(name: object) -> bool:
    """BLOCKS.md: blocks are the single lower-case letters ``a`` to ``z``."""
    return isinstance(name, str) and _BLOCK_NAME.match(name) is not None


@dataclass(frozen=True)
class WorldKind:
    """Which arms and tables a world has, and which tables each arm reaches."""

    name: str
    tables: tuple[str, ...]
    reach: tuple[tuple[str, frozenset[str]], ...]

    @property
    def arms(self) -> tuple[str, ...]:
        return tuple(arm for arm, _ in self.reach)

    def reachable(self, arm: str) -> frozenset[str]:
        """The tables ``arm`` reaches (empty for an unknown arm)."""
        return dict(self.reach).get(arm, frozenset())

    def is_table(self, place: object) -> bool:
        return place in self.tables


TWO_ARM = WorldKind(
    "two_arm",
    (LEFT_TABLE, SHARED_TABLE, RIGHT_TABLE),
    (
        ("left", frozenset({LEFT_TABLE, SHARED_TABLE})),
        ("right", frozenset({RIGHT_TABLE, SHARED_TABLE})),
    ),
)
ONE_ARM = WorldKind("one_arm", (TABLE,), (("left", frozenset({TABLE})),))
KINDS: dict[str, WorldKind] = {TWO_ARM.name: TWO_ARM, ONE_ARM.name: ONE_ARM}


# ---------------------------------------------------------------- goals


@dataclass(frozen=True)
class GoalTower:
    """A tower to build: ``blocks`` top first (as in BLOCKS.md), bottom on ``table``."""

    blocks: tuple[str, ...]
    table: str

    def supports(self) -> dict[str, str]:
        """What each block of the tower must stand on."""
        below = [*self.blocks[1:], self.table]
        return dict(zip(self.blocks, below, strict=True))

    def __str__(self) -> str:
        return f"[{', '.join(self.blocks)}] on {self.table}"


def towers_stand(on: Mapping[str, str], goals: Iterable[GoalTower]) -> bool:
    """Whether every goal tower stands alone: each block on the next, the bottom
    on its table and the top clear (blocks in no goal tower may be anywhere)."""
    covered = set(on.values())
    for goal in goals:
        if any(on.get(block) != support for block, support in goal.supports().items()):
            return False
        if goal.blocks[0] in covered:
            return False
    return True


def goal_reached(world: BlocksWorld, goals: Iterable[GoalTower]) -> bool:
    """BLOCKS.md's finished state: every goal tower stands alone and every arm is empty."""
    return not any(world.holding(arm) for arm in world.kind.arms) and towers_stand(
        world.layout(), goals
    )


# ---------------------------------------------------------------- person edits and events


@dataclass(frozen=True)
class Edit:
    """A scripted person's change to the world: ``move``, ``add`` or ``remove`` a block,
    pass a ``hand`` over a table, or make a ``random`` move.

    The text form is ``move BLOCK to PLACE at TIME``, ``add BLOCK to PLACE at
    TIME``, ``remove BLOCK at TIME`` or ``pass hand over TABLE at TIME for
    SECONDS``. An edit applies only if legal at its time (the block clear and
    not engaged by an arm, the place a table or a clear, unengaged block);
    otherwise it is skipped and reported. A hand changes no block (in the
    symbolic world it does nothing; on the robot it hides the table's blocks
    from its cameras). A ``random`` edit (from a scenario's ``[random_person]``)
    is a legal move drawn when it is due, from its ``seed``.
    """

    time: float
    op: str
    block: str
    place: str | None = None
    note: str = ""
    duration: float = 0.0
    """How long a hand stays (seconds)."""
    seed: int = 0
    """A random move's seed."""

    _PATTERN = re.compile(
        r"\s*(?:(?P<op>move|add)\s+(?P<block>\S+)\s+to\s+(?P<place>\S+)"
        r"|(?P<rm>remove)\s+(?P<rblock>\S+)"
        r"|(?P<hand>pass\s+hand)\s+over\s+(?P<table>\S+))"
        r"\s+at\s+(?P<time>[-+0-9.eE]+)(?:\s+for\s+(?P<duration>[-+0-9.eE]+))?\s*\Z"
    )

    @classmethod
    def parse(cls, text: str, note: str = "") -> Edit:
        """Read the text form; raises ``ValueError`` naming what is wrong."""
        m = cls._PATTERN.match(text)
        if m is None or bool(m["hand"]) != (m["duration"] is not None):
            raise ValueError(
                f"bad person edit {text!r}: expected 'move B to P at T', "
                "'add B to P at T', 'remove B at T' or 'pass hand over TABLE at T for D'"
            )
        try:
            time = float(m["time"])
            duration = float(m["duration"]) if m["duration"] is not None else 0.0
        except ValueError:
            raise ValueError(f"bad time in person edit {text!r}") from None
        if not (math.isfinite(time) and time >= 0.0):
            raise ValueError(f"bad time in person edit {text!r}: must be 0 or more")
        if m["hand"]:
            if not (math.isfinite(duration) and duration > 0.0):
                raise ValueError(f"bad duration in person edit {text!r}: must be positive")
            return cls(time, "hand", "", m["table"], note, duration=duration)
        if m["rm"]:
            return cls(time, "remove", m["rblock"], None, note)
        return cls(time, m["op"], m["block"], m["place"], note)

    def __str__(self) -> str:
        if self.op == "hand":
            return f"pass hand over {self.place} at {self.time:g} for {self.duration:g}"
        if self.op == "random":
            return f"random move at {self.time:g}"
        where = f" to {self.place}" if self.place is not None else ""
        return f"{self.op} {self.block}{where} at {self.time:g}"


def random_move(
    seed: int, on: Mapping[str, str], tables: Iterable[str], untouchable: Iterable[str]
) -> tuple[str, str] | None:
    """A legal move for a random person: a clear block the arms leave alone, to a table
    or a clear block (not where it is), drawn from ``seed``; None if there is none."""
    rng = random.Random(seed)
    busy = set(untouchable)
    covered = set(on.values())
    clear = sorted(b for b in on if b not in covered and b not in busy)
    if not clear:
        return None
    block = rng.choice(clear)
    places = [t for t in sorted(tables) if on[block] != t]
    places += [b for b in clear if b != block and b != on[block]]
    return (block, rng.choice(places)) if places else None


@dataclass(frozen=True)
class WorldEvent:
    """Something the progress output should show.

    ``kind`` is one of ``start``, ``done``, ``stopped``, ``ignored``,
    ``failed``, ``clash``, ``person``, ``person_skipped``.
    """

    time: float
    kind: str
    text: str

    def __str__(self) -> str:
        return f"[{self.time:7.2f}] {self.kind}: {self.text}"


@dataclass(frozen=True)
class _Running:
    arm: str
    action: tuple
    start: float
    end: float
    table: str


# ---------------------------------------------------------------- the world


class BlocksWorld:
    """The world state (where each block is, what each arm holds) and its clock.

    ``on`` maps each block not held to its place (a table or another block);
    ``holding`` maps arms to the block they hold. Raises ``ValueError`` on an
    impossible layout.
    """

    def __init__(
        self,
        kind: WorldKind = TWO_ARM,
        on: Mapping[str, str] | None = None,
        holding: Mapping[str, str] | None = None,
        *,
        duration: float = 1.0,
        time: float = 0.0,
        edits: Iterable[Edit] = (),
    ) -> None:
        if duration <= 0:
            raise ValueError(f"duration must be positive, not {duration}")
        self.kind = kind
        self.duration = float(duration)
        self.time = float(time)
        self._on: dict[str, str] = dict(on or {})
        self._held: dict[str, str | None] = dict.fromkeys(kind.arms)
        for arm, block in (holding or {}).items():
            if arm not in self._held:
                raise ValueError(f"no arm {arm} in the {kind.name} world")
            self._held[arm] = block
        self._check_layout()
        self._running: dict[str, _Running] = {}
        self._commanded: frozenset = frozenset()
        self._done: set = set()  # completed, still commanded: do not run again
        self._reported: set = set()  # reported as ignored, still commanded
        self._edits: list[Edit] = sorted(edits, key=lambda e: e.time)
        self.events: list[WorldEvent] = []
        self._taken = 0
        self.moves = 0
        """Completed putdowns."""
        self.pickups = 0
        """Completed pickups."""
        self.clashes = 0
        """Times an action started on a table the other arm was working on."""

    def _check_layout(self) -> None:
        held = [b for b in self._held.values() if b is not None]
        if len(set(held)) != len(held):
            raise ValueError("two arms hold the same block")
        for block in [*self._on, *held]:
            if not is_block_name(block):
                raise ValueError(f"{block!r} is not a block name (a letter a to z)")
        both = set(held) & set(self._on)
        if both:
            raise ValueError(f"block {sorted(both)[0]} is both held and on something")
        supporters: dict[str, str] = {}
        for block, place in self._on.items():
            if self.kind.is_table(place):
                continue
            if place not in self._on:
                what = "held" if place in held else "not a table or block of this world"
                raise ValueError(f"{block} is on {place!r}, which is {what}")
            if place in supporters:
                raise ValueError(f"{supporters[place]} and {block} are both on {place}")
            supporters[place] = block
        for block in self._on:
            if self.table_of(block) is None:
                raise ValueError(f"block {block} is in a cycle of blocks")

    # -- queries -----------------------------------------------------------------

    def blocks(self) -> tuple[str, ...]:
        """Every block in the world, held or not, in name order."""
        held = [b for b in self._held.values() if b is not None]
        return tuple(sorted([*self._on, *held]))

    def layout(self) -> dict[str, str]:
        """A copy of the on-relation: block -> place, for blocks not held."""
        return dict(self._on)

    def place_of(self, block: str) -> str | None:
        """What ``block`` stands on, or None if it is held or absent."""
        return self._on.get(block)

    def holding(self, arm: str) -> str | None:
        """The block ``arm`` holds, or None."""
        return self._held.get(arm)

    def table_of(self, place: str) -> str | None:
        """The table a block (or table) stands on, None if held, absent or cyclic."""
        seen = 0
        while not self.kind.is_table(place):
            place = self._on.get(place)
            seen += 1
            if place is None or seen > len(self._on):
                return None
        return place

    def block_on(self, place: str) -> str | None:
        """The block directly on a block ``place`` (None if clear)."""
        for block, under in self._on.items():
            if under == place:
                return block
        return None

    def is_clear(self, block: str) -> bool:
        """Whether ``block`` stands somewhere (is not held) with nothing on it."""
        return block in self._on and self.block_on(block) is None

    def stacks(self) -> dict[str, list[list[str]]]:
        """Per table, its stacks top first, stacks in order of their bottom block."""
        result: dict[str, list[list[str]]] = {t: [] for t in self.kind.tables}
        for bottom in sorted(b for b, p in self._on.items() if self.kind.is_table(p)):
            stack = [bottom]
            while (top := self.block_on(stack[-1])) is not None:
                stack.append(top)
            result[self._on[bottom]].append(stack[::-1])
        return result

    def percepts(self) -> list[Term]:
        """BLOCKS.md's full snapshot: ``on(Block, Place)`` for each block not held
        (in block order), then ``holding(Arm, Block)`` for each arm holding one."""
        facts: list[Term] = [("on", b, self._on[b]) for b in sorted(self._on)]
        facts += [("holding", arm, b) for arm, b in self._held.items() if b is not None]
        return facts

    def running(self) -> dict[str, tuple]:
        """The action each busy arm is carrying out."""
        return {arm: run.action for arm, run in self._running.items()}

    def render(self) -> str:
        """One line for progress output: tables' stacks (top first) and arms."""
        parts = []
        for table, stacks in self.stacks().items():
            shown = " ".join("[" + ",".join(s) + "]" for s in stacks) or "-"
            parts.append(f"{table}: {shown}")
        for arm, block in self._held.items():
            if block is not None:
                parts.append(f"{arm} holds {block}")
        return "  ".join(parts)

    def take_events(self) -> list[WorldEvent]:
        """The events recorded since the last call (all of them are kept in ``events``)."""
        new = self.events[self._taken :]
        self._taken = len(self.events)
        return new

    def copy(self) -> BlocksWorld:
        """A fresh world in the same state at the same time, idle, with the pending edits."""
        return BlocksWorld(
            self.kind,
            self._on,
            {a: b for a, b in self._held.items() if b is not None},
            duration=self.duration,
            time=self.time,
            edits=self._edits,
        )

    def __repr__(self) -> str:
        return f"BlocksWorld(t={self.time:.2f}, {self.render()})"

    # -- commands ----------------------------------------------------------------

    def set_actions(self, actions: Iterable[Term], time: float | None = None) -> None:
        """Command exactly ``actions`` from ``time`` (default: now) on.

        The world first runs up to ``time`` under the previous commands. A
        running action no longer commanded is stopped, leaving the world as
        it was; newly commanded actions start if they can (see the module doc).
        """
        if time is not None:
            self.advance(time)
        new = frozenset(actions)
        for arm, run in list(self._running.items()):
            if run.action not in new:
                del self._running[arm]
                self._event(
                    "stopped",
                    f"{format_term(run.action)} after {self.time - run.start:.2f} s "
                    "of its duration: the world is unchanged",
                )
        self._done &= new
        self._reported &= new
        for action in sorted(new - self._commanded, key=_show):
            problem = self._malformed(action)
            if problem:
                self._report(action, problem)
        self._commanded = new
        self._try_start()

    def schedule(self, edits: Iterable[Edit]) -> None:
        """Add person edits; they apply when the clock reaches their times."""
        self._edits = sorted([*self._edits, *edits], key=lambda e: e.time)

    def pending_edits(self) -> tuple[Edit, ...]:
        return tuple(self._edits)

    def next_event_time(self) -> float | None:
        """When the next completion or person edit happens, None if nothing is due."""
        times = [run.end for run in self._running.values()]
        if self._edits:
            times.append(self._edits[0].time)
        return min(times) if times else None

    def advance(self, to_time: float) -> None:
        """Run the world to ``to_time``, processing every event due by then."""
        if to_time < self.time - EPS:
            raise ValueError(f"time cannot go back from {self.time} to {to_time}")
        while True:
            due = self.next_event_time()
            if due is None or due > to_time + EPS:
                break
            self.time = max(self.time, due)
            for arm in self.kind.arms:
                run = self._running.get(arm)
                if run is not None and run.end <= self.time + EPS:
                    self._complete(run)
            while self._edits and self._edits[0].time <= self.time + EPS:
                self._apply_edit(self._edits.pop(0))
            self._try_start()
        self.time = max(self.time, to_time)

    # -- internals: actions --------------------------------------------------------

    def _event(self, kind: str, text: str) -> None:
        self.events.append(WorldEvent(self.time, kind, text))

    def _report(self, action: Term, problem: str) -> None:
        if action not in self._reported:
            self._reported.add(action)
            self._event("ignored", f"{_show(action)}: {problem}")

    def _malformed(self, action: Term) -> str | None:
        if not (isinstance(action, tuple) and action and action[0] in ("pickup", "putdown")):
            return "not an action of the blocks world (pickup/2, putdown/2)"
        if len(action) != 3 or not all(isinstance(x, str) for x in action[1:]):
            return f"{action[0]} takes an arm and a block or place"
        if action[1] not in self._held:
            return f"no arm {action[1]} in the {self.kind.name} world"
        return None

    def _engaged(self, except_arm: str | None = None) -> dict[str, str]:
        """Blocks engaged by running actions (block -> why), other than ``except_arm``'s."""
        engaged = {}
        for arm, run in self._running.items():
            if arm == except_arm:
                continue
            verb, _, target = run.action
            if verb == "pickup":
                engaged[target] = f"{arm} is picking it up"
            elif not self.kind.is_table(target):
                engaged[target] = f"{arm} is putting a block on it"
        for arm, block in self._held.items():
            if block is not None:
                engaged[block] = f"{arm} holds it"
        return engaged

    def _problem(self, action: tuple) -> str | None:
        """Why ``action`` cannot run now (None if it can)."""
        verb, arm, target = action
        reach = self.kind.reachable(arm)
        held = self._held[arm]
        engaged = self._engaged(except_arm=arm)
        if verb == "pickup":
            if held is not None:
                return f"{arm} is already holding {held}"
            if target in engaged and target not in self._on:
                return f"{target} is held"
            if target not in self._on:
                return f"there is no block {target}"
        else:
            if held is None:
                return f"{arm} is holding nothing"
            if self.kind.is_table(target):
                return None if target in reach else f"{arm} cannot reach {target}"
            if target not in self._on:
                return f"{target} is not a table or a block standing somewhere"
        above = self.block_on(target)
        if above is not None:
            return f"{target} is not clear ({above} is on it)"
        if target in engaged:
            return f"{target} is engaged: {engaged[target]}"
        table = self.table_of(target)
        if table not in reach:
            return f"{arm} cannot reach {table}, where {target} stands"
        return None

    def _work_table(self, action: tuple) -> str:
        target = action[2]
        return target if self.kind.is_table(target) else self.table_of(target)  # type: ignore[return-value]

    def _try_start(self) -> None:
        for arm in self.kind.arms:
            waiting = sorted(
                (
                    a
                    for a in self._commanded
                    if a not in self._done and not self._malformed(a) and a[1] == arm
                ),
                key=format_term,
            )
            run = self._running.get(arm)
            if run is not None:
                for action in waiting:
                    if action != run.action:
                        self._report(action, f"{arm} is busy with {format_term(run.action)}")
                continue
            if len(waiting) > 1:
                others = ", ".join(format_term(a) for a in waiting)
                for action in waiting:
                    self._report(action, f"conflicting commands for {arm}: {others}")
                continue
            if not waiting:
                continue
            action = waiting[0]
            problem = self._problem(action)
            if problem:
                self._report(action, problem)
                continue
            self._start(arm, action)

    def _start(self, arm: str, action: tuple) -> None:
        table = self._work_table(action)
        run = _Running(arm, action, self.time, self.time + self.duration, table)
        self._reported.discard(action)
        self._event("start", format_term(action))
        for other in self._running.values():
            if other.table == table:
                self.clashes += 1
                self._event(
                    "clash",
                    f"{format_term(action)} and {format_term(other.action)} both work on {table}",
                )
        self._running[arm] = run

    def _complete(self, run: _Running) -> None:
        del self._running[run.arm]
        self._done.add(run.action)
        problem = self._problem(run.action)
        if problem:  # cannot happen while engaged blocks are protected; kept as a guard
            self._event("failed", f"{format_term(run.action)}: {problem}")
            return
        verb, arm, target = run.action
        if verb == "pickup":
            del self._on[target]
            self._held[arm] = target
            self.pickups += 1
        else:
            self._on[self._held[arm]] = target  # type: ignore[index]
            self._held[arm] = None
            self.moves += 1
        self._event("done", format_term(run.action))

    # -- internals: the person -------------------------------------------------------

    def _edit_problem(self, edit: Edit) -> str | None:
        engaged = self._engaged()
        block = edit.block
        if edit.op not in ("move", "add", "remove"):
            return f"unknown edit {edit.op!r}"
        if not is_block_name(block):
            return f"{block!r} is not a block name"
        if edit.op == "add":
            if block in self._on or block in engaged:
                return f"{block} is already in the world"
        else:
            if block in engaged:
                return f"{block} is engaged: {engaged[block]}"
            if block not in self._on:
                return f"there is no block {block}"
            above = self.block_on(block)
            if above is not None:
                return f"{block} is not clear ({above} is on it)"
        if edit.op == "remove":
            return None
        place = edit.place
        if place == self._on.get(block):
            return f"{block} is already on {place}"
        if self.kind.is_table(place):
            return None
        if place == block or place not in self._on:
            return f"{place!r} is not a table or a block standing somewhere"
        above = self.block_on(place)
        if above is not None:
            return f"{place} is not clear ({above} is on it)"
        if place in engaged:
            return f"{place} is engaged: {engaged[place]}"
        return None

    def _apply_edit(self, edit: Edit) -> None:
        note = f" ({edit.note})" if edit.note else ""
        if edit.op == "hand":  # nothing here sees a hand
            self._event("person", f"{edit}{note}")
            return
        if edit.op == "random":
            move = random_move(edit.seed, self._on, self.kind.tables, self._engaged())
            if move is None:
                self._event("person_skipped", f"{edit}{note}: no legal move")
                return
            edit = Edit(edit.time, "move", move[0], move[1], edit.note or "random")
            note = f" ({edit.note})"
        problem = self._edit_problem(edit)
        if problem:
            self._event("person_skipped", f"{edit}{note}: {problem}")
            return
        if edit.op == "remove":
            del self._on[edit.block]
        else:
            self._on[edit.block] = edit.place  # type: ignore[assignment]
        self._event("person", f"{edit}{note}")


# ---------------------------------------------------------------- the world as hierarchy node N0


def _idle(world: BlocksWorld) -> frozenset:
    return frozenset()


class BlocksWorldNode(Node[BlocksWorld, Term, Term, object]):
    """The symbolic world as the hierarchy's world node N0.

    The belief *is* the ``BlocksWorld`` object (mutated in place, so a driver
    can keep a reference to it); the task parameters are the commanded
    actions, and the selected policy simply commands them; ``action_update``
    applies them at the world's current time and advances it by ``step``
    seconds. Sense it with ``world_percepts``.
    """

    def __init__(self, world: BlocksWorld, step: float = 0.1, name: str = "world") -> None:
        super().__init__(name)
        if step <= 0:
            raise ValueError(f"step must be positive, not {step}")
        self.world = world
        self.step = step

    def initial_belief(self) -> BlocksWorld:
        return self.world

    def initial_policy(self) -> Policy:
        return _idle

    def select_policy(self, task_parameters: frozenset) -> Policy:
        commanded = frozenset(task_parameters)
        return lambda world: commanded

    def action_update(self, actions: frozenset, belief: BlocksWorld) -> BlocksWorld:
        belief.set_actions(actions, belief.time)
        belief.advance(belief.time + self.step)
        return belief


def world_percepts(world: BlocksWorld) -> frozenset:
    """The sensing function phi from the world node: the percept snapshot as a set."""
    return frozenset(world.percepts())


def world_connection(
    upper: str,
    lower: str = "world",
    task_parameters: Callable[[frozenset], frozenset] = frozenset,
) -> Connection:
    """The connection from the world node to the node above it (a TR node): percepts
    up, its actions down unchanged (the world reports any it does not know)."""
    return Connection(lower, upper, sensing=world_percepts, task_parameters=task_parameters)
