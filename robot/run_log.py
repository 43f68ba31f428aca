"""Recording a run for Foxglove: ``trc run ... --world W --mcap FILE.mcap`` and ``--foxglove``.

``RunLog`` owns one ``foxglove.Context`` with the run's named channels
(``TOPICS``; docs/foxglove.md says which panel shows each) and sends them to
an MCAP file, a live WebSocket server, or both. Every message's ``log_time``
is the *simulated* time at which it was true, in nanoseconds, so a replay
runs on the run's own clock.

The recorders are observers: they never change what runs. They watch the
hierarchy's sensing (``ActiveHierarchy.observers``: the TR node's percepts),
the controllers' vision, the program's trace (``Trace.listeners``) and the
runner's per-update callback, and log what they see:

- ``PybulletRecorder``: the real world and the mind's eye as 3D scenes, each
  wrist camera's image with what the controller's vision found in it (its
  ``detection_listeners``), the spatial node's events and the person's edits;
- ``SymbolicRecorder``: the symbolic world as a schematic 3D scene, its
  events and the person's edits;
- both: the TR node's percepts, each task's stack and rules, the actions
  started and stopped (LANGUAGE.md section 6's lines) and every trace event
  (section 7's).
"""

from __future__ import annotations

import time as wallclock
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
from foxglove import channels as fc
from foxglove import messages as fm

from robot import foxglove_scene as fs
from robot.run import without_markers
from trlang.errors import TRError
from trlang.terms import format_term

if TYPE_CHECKING:
    from robot.blocks import BlocksWorld
    from robot.camera import CameraPose
    from robot.pybullet_run import Demo
    from robot.vision import Detection
    from robot.world import Frame
    from trlang.runtime.agent import Agent

__all__ = ["TOPICS", "PybulletRecorder", "RunLog", "RunLogError", "SymbolicRecorder"]

DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port (``--foxglove-port``)."""

TOPICS: dict[str, str] = {
    "/world/scene": "SceneUpdate: the world (tables, blocks with their letters, the arms and grippers)",
    "/minds_eye/scene": "SceneUpdate: the spatial node's mind's eye (the blocks it believes in)",
    "/left_camera/image": "CompressedImage: the left wrist camera (JPEG)",
    "/left_camera/detections": "ImageAnnotations: what OpenCV found in the left camera's image",
    "/right_camera/image": "CompressedImage: the right wrist camera (JPEG)",
    "/right_camera/detections": "ImageAnnotations: what OpenCV found in the right camera's image",
    "/tr/percepts": "JSON: the TR node's percepts, on every change",
    "/tr/tasks": "JSON: each task's call stack, current rules, resources and actions, on every change",
    "/tr/actions": "JSON: the actions started and stopped, one message per cycle (LANGUAGE.md 6)",
    "/tr/trace": "JSON: every trace event of the TR node (LANGUAGE.md 7)",
    "/person/edits": "JSON: the person's edits, applied or skipped",
    "/log": "Log: the person's edits, the world's or spatial node's events, the program's reports",
}
"""Every topic a recording has, and what it carries."""

ROBOT_ONLY = (
    "/minds_eye/scene",
    "/left_camera/image",
    "/left_camera/detections",
    "/right_camera/image",
    "/right_camera/detections",
)
"""Topics of the PyBullet robot alone (the symbolic world has no cameras, no mind's eye)."""

_STRINGS = {"type": "array", "items": {"type": "string"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "/tr/percepts": {
        "title": "trlang.Percepts",
        "type": "object",
        "properties": {"time": {"type": "number"}, "percepts": _STRINGS},
    },
    "/tr/tasks": {
        "title": "trlang.Tasks",
        "type": "object",
        "properties": {
            "time": {"type": "number"},
            "cycle": {"type": "integer"},
            "tasks": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "name": {"type": "string"},
                        "call": {"type": "string"},
                        "state": {"type": "string", "enum": ["running", "waiting"]},
                        "stack": {
                            "type": "array",
                            "items": {
                                "type": "object",
                                "properties": {
                                    "call": {"type": "string"},
                                    "rule": {"type": ["integer", "null"]},
                                    "line": {"type": ["integer", "null"]},
                                    "text": {"type": "string"},
                                    "holds": _STRINGS,
                                },
                            },
                        },
                        "actions": _STRINGS,
                    },
                },
            },
        },
    },
    "/tr/actions": {
        "title": "trlang.ActionChange",
        "type": "object",
        "properties": {
            "time": {"type": "number"},
            "cycle": {"type": "integer"},
            "start": _STRINGS,
            "stop": _STRINGS,
            "actions": _STRINGS,
        },
    },
    "/tr/trace": {
        "title": "trlang.TraceEvent",
        "type": "object",
        "properties": {
            "cycle": {"type": "integer"},
            "time": {"type": "number"},
            "event": {"type": "string"},
        },
        "additionalProperties": True,
    },
    "/person/edits": {
        "title": "trlang.PersonEdit",
        "type": "object",
        "properties": {
            "time": {"type": "number"},
            "edit": {"type": "string"},
            "applied": {"type": "boolean"},
            "text": {"type": "string"},
        },
    },
}


class RunLogError(TRError):
    """A recording that cannot start: the file cannot be written, the port is taken."""


class RunLog:
    """A run's channels, sent to an MCAP file (``mcap``) and/or served live on a
    WebSocket (``serve``); ``close()`` finishes the file and stops the server."""

    def __init__(
        self,
        mcap: str | Path | None = None,
        *,
        serve: bool = False,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        topics: Iterable[str] = TOPICS,
    ) -> None:
        self.context = foxglove.Context()
        self.host = host
        self.path = Path(mcap) if mcap is not None else None
        self.topics = tuple(topics)
        self._scene = {
            t: fc.SceneUpdateChannel(t, context=self.context)
            for t in ("/world/scene", "/minds_eye/scene")
            if t in self.topics
        }
        self._image = {
            t: fc.CompressedImageChannel(t, context=self.context)
            for t in self.topics
            if t.endswith("/image")
        }
        self._annotations = {
            t: fc.ImageAnnotationsChannel(t, context=self.context)
            for t in self.topics
            if t.endswith("/detections")
        }
        self._json = {
            t: foxglove.Channel(t, schema=schema, context=self.context)
            for t, schema in SCHEMAS.items()
            if t in self.topics
        }
        self._log = fc.LogChannel("/log", context=self.context)
        self.counts: dict[str, int] = dict.fromkeys(self.topics, 0)
        """Messages logged per topic."""
        self.writer: Any = None
        self.server: Any = None
        self._start: tuple[float, float] | None = None
        if self.path is not None:
            try:
                self.writer = foxglove.open_mcap(
                    self.path, allow_overwrite=True, context=self.context
                )
            except OSError as e:
                raise RunLogError(f"cannot write {self.path}: {e.strerror or e}") from e
        if serve:
            try:
                self.server = foxglove.start_server(
                    name="trlang", host=host, port=port, context=self.context
                )
            except RuntimeError as e:
                self.close()
                raise RunLogError(f"cannot serve Foxglove on {host}:{port}: {e}") from e

    def pace(self, time: float) -> None:
        """When serving live, wait until the wall clock has caught up with simulated
        ``time`` (from the first call), so that a viewer watches the run at its own
        speed; a recording alone never waits."""
        if self.server is None:
            return
        now = wallclock.perf_counter()
        if self._start is None:
            self._start = (now, time)
        wall0, sim0 = self._start
        ahead = (time - sim0) - (now - wall0)
        if ahead > 0:
            wallclock.sleep(ahead)

    @property
    def url(self) -> str | None:
        """The WebSocket address a Foxglove client connects to, if serving."""
        return f"ws://{self.host}:{self.server.port}" if self.server is not None else None

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- logging, each at a simulated time (seconds) -----------------------------------

    def _count(self, topic: str) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def scene(self, topic: str, update: fm.SceneUpdate, time: float) -> None:
        self._scene[topic].log(update, log_time=fs.nanoseconds(time))
        self._count(topic)

    def image(self, arm: str, image: fm.CompressedImage, time: float) -> None:
        topic = f"/{arm}_camera/image"
        self._image[topic].log(image, log_time=fs.nanoseconds(time))
        self._count(topic)

    def annotations(self, arm: str, annotations: fm.ImageAnnotations, time: float) -> None:
        topic = f"/{arm}_camera/detections"
        self._annotations[topic].log(annotations, log_time=fs.nanoseconds(time))
        self._count(topic)

    def json(self, topic: str, message: dict[str, Any], time: float) -> None:
        self._json[topic].log(message, log_time=fs.nanoseconds(time))
        self._count(topic)

    def text(self, name: str, message: str, time: float, warning: bool = False) -> None:
        """A line for the Log panel, from ``name`` (``person``, ``spatial``, ``world``, ``tr``)."""
        level = fm.LogLevel.Warning if warning else fm.LogLevel.Info
        entry = fm.Log(timestamp=fs.timestamp(time), level=level, message=message, name=name)
        self._log.log(entry, log_time=fs.nanoseconds(time))
        self._count("/log")


class _ProgramRecorder:
    """What both worlds record of the TR node: its trace, percepts, tasks and actions."""

    def __init__(self, log: RunLog, tr_node: str = "tr") -> None:
        self.log = log
        self.tr_node = tr_node
        self._percepts: list[str] | None = None
        self._tasks: list[dict[str, Any]] | None = None
        self._tasks_cycle = -1
        self._actions: list[str] = []
        self._change: dict[str, Any] | None = None
        self.sensed = 0.0
        """When the TR node last sensed: the time its tasks' state is of."""

    def trace_event(self, event: dict[str, Any]) -> None:
        """A ``Trace`` listener: each event on ``/tr/trace``; start and stop events
        gathered into one section-6 line per cycle on ``/tr/actions``."""
        time = float(event["time"])
        self.log.json("/tr/trace", event, time)
        kind = event["event"]
        if kind not in ("start", "stop"):
            return
        change = self._change
        if change is None or change["cycle"] != event["cycle"]:
            self.flush_actions()
            change = self._change = {"time": time, "cycle": event["cycle"], "start": [], "stop": []}
        change[kind].append(event["action"])
        if kind == "stop":
            if event["action"] in self._actions:
                self._actions.remove(event["action"])
        else:
            self._actions.append(event["action"])

    def flush_actions(self) -> None:
        """Log the cycle's action change gathered so far (the runner calls this after
        each hierarchy update, and at the end)."""
        if self._change is None:
            return
        change, self._change = self._change, None
        self.log.json("/tr/actions", {**change, "actions": list(self._actions)}, change["time"])

    def observe_percepts(self, name: str, observations: frozenset, time: float) -> None:
        if name != self.tr_node:
            return
        self.sensed = time
        facts = sorted(format_term(f) for f in without_markers(observations))
        if facts != self._percepts:
            self._percepts = facts
            self.log.json("/tr/percepts", {"time": time, "percepts": facts}, time)

    def tasks(self, agent: Agent) -> None:
        """Each task's stack and rules, logged when they change, at the time the TR
        node last sensed (its cycles run then)."""
        if agent.cycle_no == self._tasks_cycle:
            return  # (no cycle since: nothing changed)
        self._tasks_cycle = agent.cycle_no
        tasks = [self._task(agent, task) for task in agent.tasks]
        if tasks != self._tasks:
            self._tasks = tasks
            time = self.sensed
            self.log.json(
                "/tr/tasks", {"time": time, "cycle": agent.cycle_no, "tasks": tasks}, time
            )

    def _task(self, agent: Agent, task: Any) -> dict[str, Any]:
        stack = []
        for frame in task.stack:
            choice = frame.choice
            line = choice.rule.line if choice is not None else None
            text = agent.program.rule_text(line)
            stack.append(
                {
                    "call": format_term(frame.call),
                    "rule": choice.rule.index if choice is not None else None,
                    "line": line,
                    "text": text,
                    "holds": [format_term(r) for r in frame.held],
                }
            )
        return {
            "name": task.name,
            "call": format_term(task.call),
            "state": "waiting" if agent.resources.is_waiting(task.name) else "running",
            "stack": stack,
            "actions": [format_term(a) for a in task.actions],
        }

    def edit(self, time: float, edit: str, applied: bool, text: str) -> None:
        self.log.json(
            "/person/edits", {"time": time, "edit": edit, "applied": applied, "text": text}, time
        )
        self.log.text("person", text if applied else f"skipped: {text}", time, not applied)


class PybulletRecorder(_ProgramRecorder):
    """Records a ``robot.pybullet_run.Demo`` (made with a ``Trace``, for the program's
    events and actions): ``attach`` it before the run, call ``update`` after every
    hierarchy update, ``finish`` at the end. ``drained``: the runner empties the
    mind's eye's ``events`` after each update (as ``trc run``'s progress output
    does, after ``update``), so each update's are all new."""

    def __init__(self, log: RunLog, demo: Demo, *, drained: bool = False) -> None:
        super().__init__(log, demo.tr.name)
        self.demo = demo
        self.drained = drained
        self._seen_person = 0
        self._seen_events = 0

    def attach(self) -> None:
        self.demo.rig.active.observers.append(self.observe)
        for controller in self.demo.rig.controllers.values():
            controller.detection_listeners.append(self.camera)
        if self.demo.tr.trace is not None:
            self.demo.tr.trace.listeners.append(self.trace_event)
        self.update(self.demo)

    def observe(self, name: str, observations: frozenset) -> None:
        """A hierarchy observer: the TR node's percepts."""
        self.observe_percepts(name, observations, self.demo.world.time)

    def camera(self, frame: Frame, pose: CameraPose, detections: list[Detection]) -> None:
        """A controller's detection listener: its camera's image and what vision found."""
        spec = frame.spec or self.demo.rig.controllers[frame.arm].spec
        self.log.image(frame.arm, fs.camera_image(frame), frame.time)
        annotations = fs.detection_annotations(detections, spec, pose, frame.time)
        self.log.annotations(frame.arm, annotations, frame.time)

    def update(self, demo: Demo) -> None:
        time = demo.world.time
        self.log.pace(time)
        self.flush_actions()
        self.log.scene("/world/scene", fs.world_scene(demo.world), time)
        self.log.scene("/minds_eye/scene", fs.minds_eye_scene(demo.eye, time), time)
        self.tasks(demo.agent)
        for i in demo.person.log[self._seen_person :]:
            self.edit(i.time, str(i.edit), i.applied, i.text)
        self._seen_person = len(demo.person.log)
        for text in demo.eye.events[0 if self.drained else self._seen_events :]:
            self.log.text("spatial", text, time)
        self._seen_events = len(demo.eye.events)

    def finish(self) -> None:
        self.flush_actions()


class SymbolicRecorder(_ProgramRecorder):
    """Records ``robot.run.simulate`` on the symbolic world: pass ``observe`` in its
    ``observers`` and ``trace_event`` to the trace, call ``update`` after every
    hierarchy update and ``finish`` at the end."""

    def __init__(self, log: RunLog, world: BlocksWorld) -> None:
        super().__init__(log)
        self.world = world
        self._seen = 0

    def observe(self, name: str, observations: frozenset) -> None:
        self.observe_percepts(name, observations, self.world.time)

    def update(self, world: BlocksWorld, agent: Agent | None) -> None:
        self.log.pace(world.time)
        self.flush_actions()
        self.log.scene("/world/scene", fs.symbolic_scene(world), world.time)
        if agent is not None:
            self.tasks(agent)
        for event in world.events[self._seen :]:
            if event.kind in ("person", "person_skipped"):
                applied = event.kind == "person"
                self.edit(event.time, event.text, applied, event.text)
            else:
                warn = event.kind in ("ignored", "failed", "clash")
                self.log.text("world", f"{event.kind}: {event.text}", event.time, warn)
        self._seen = len(world.events)

    def finish(self) -> None:
        self.flush_actions()
