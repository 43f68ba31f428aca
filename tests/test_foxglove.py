"""Runs recorded for Foxglove (``--mcap``, ``--foxglove``) and ``--trace`` with ``--world``.

The MCAP files are read back with the ``mcap`` package (and its protobuf
decoder for Foxglove's well-known messages), not with the SDK that wrote them.
The PyBullet runs are a few simulated seconds of ``two_small``; the paper's
demonstration read back is ``-m slow``.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import socket
import struct
import threading
import time
import types
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from robot.pybullet_run import Demo
from robot.run import run_world
from robot.run_log import ROBOT_ONLY, TOPICS
from trlang.cli import main
from trlang.program import load_program

SYMBOLIC_TOPICS = [t for t in TOPICS if t not in ROBOT_ONLY]


class JsonDecoders(McapDecoderFactory):
    """Decodes the JSON channels (the ``mcap`` package decodes none by itself)."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Any:
        return json.loads if message_encoding == "json" else None


def read_mcap(path: Path) -> dict[str, list[tuple[float, Any]]]:
    """Topic -> [(log time in seconds, decoded message)]: JSON as dicts, Foxglove's
    well-known messages (protobuf) as messages."""
    out: dict[str, list[tuple[float, Any]]] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[JsonDecoders(), DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out[channel.topic].append((message.log_time / 1e9, decoded))
    return dict(out)


def entities(update: Any) -> dict[str, Any]:
    return {e.id: e for e in update.entities}


def symbolic_args(**changes: Any) -> types.SimpleNamespace:
    args = dict(
        world="symbolic",
        scenario="paper_labcot",
        quiet=True,
        mcap=None,
        foxglove=False,
        foxglove_port=None,
        trace=None,
        engine="fast",
    )
    args.update(changes)
    return types.SimpleNamespace(**args)


# ---------------------------------------------------------------- the symbolic world


def test_symbolic_run_recorded_and_traced(tmp_path: Path) -> None:
    """Every topic of the symbolic world, in simulated time; the scene's stacks are the
    world's; /tr/trace is the --trace file; /tr/actions replays as the agent protocol."""
    mcap, trace = tmp_path / "run.mcap", tmp_path / "trace.jsonl"
    program = load_program("programs/towers.tr")
    assert run_world(program, None, symbolic_args(mcap=str(mcap), trace=str(trace))) == 0
    got = read_mcap(mcap)
    assert sorted(got) == sorted(SYMBOLIC_TOPICS)
    for topic, messages in got.items():
        times = [t for t, _ in messages]
        assert times == sorted(times), topic
    assert got["/tr/trace"][-1][0] == 18.0  # the run's last instant, simulated

    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert events and [m for _, m in got["/tr/trace"]] == events

    # the final scene: LAB on the right table (l on a on b), COT on the left
    final = entities(got["/world/scene"][-1][1])
    z = {b: final[f"block_{b}"].cubes[0].pose.position.z for b in "labcot"}
    y = {b: final[f"block_{b}"].cubes[0].pose.position.y for b in "labcot"}
    assert z["l"] > z["a"] > z["b"] and z["c"] > z["o"] > z["t"]
    assert y["l"] == y["a"] == y["b"] < 0 < y["c"] == y["o"] == y["t"]
    assert [t.text for t in final["block_l"].texts] == ["L"]
    assert got["/tr/percepts"][-1][1]["percepts"] == [
        "on(a, b)",
        "on(b, right_table)",
        "on(c, o)",
        "on(l, a)",
        "on(o, t)",
        "on(t, left_table)",
    ]
    edits = [m for _, m in got["/person/edits"]]
    assert len(edits) == 3 and all(e["applied"] for e in edits)
    assert {t for t, _ in got["/person/edits"]} == {e["time"] for e in edits}

    # the program's action lines, fed its recorded percepts, are /tr/actions
    lines = [{"time": m["time"], "percepts": m["percepts"]} for _, m in got["/tr/percepts"]]
    percepts = tmp_path / "percepts.jsonl"
    percepts.write_text("".join(json.dumps(line) + "\n" for line in lines))
    with contextlib.redirect_stdout(io.StringIO()) as out:
        assert main(["run", "programs/towers.tr", "--percepts", str(percepts), *TASKS]) == 0
    replayed = [json.loads(line) for line in out.getvalue().splitlines()]
    assert replayed == [m for _, m in got["/tr/actions"]]


TASKS = [
    "--task",
    "lab=build([l, a, b], right_table)",
    "--task",
    "cot=build([c, o, t], left_table)",
]


def test_tasks_topic_shows_stacks_rules_and_resources(tmp_path: Path) -> None:
    mcap = tmp_path / "run.mcap"
    program = load_program("programs/towers.tr")
    assert run_world(program, None, symbolic_args(mcap=str(mcap))) == 0
    tasks = read_mcap(mcap)["/tr/tasks"]
    source = program.source.splitlines()
    waiting = False
    for _, message in tasks:
        names = [t["name"] for t in message["tasks"]]
        # the two towers, then each arm's courier once it is hired
        assert names[:2] == ["lab", "cot"] and set(names[2:]) <= {"left_hand", "right_hand"}
        for task in message["tasks"]:
            frames = task["stack"]
            assert frames[0]["call"] == task["call"]
            for frame in frames:
                if frame["line"]:  # the rule from its line on, comments dropped
                    first = " ".join(source[frame["line"] - 1].split("#")[0].split())
                    assert frame["text"].startswith(first) and "~>" in frame["text"]
                    assert "#" not in frame["text"]
            waiting |= task["state"] == "waiting"
    assert waiting, "the two towers never queued for an arm"
    held = {r for _, m in tasks for t in m["tasks"] for f in t["stack"] for r in f["holds"]}
    assert {"left", "right", "shared_table"} <= held


# ---------------------------------------------------------------- the PyBullet robot


def test_pybullet_recording_matches_the_world(tmp_path: Path, monkeypatch, capsys) -> None:
    """``trc run --world pybullet --mcap --trace``: every topic; each block's pose in
    /world/scene is the real one at that instant; the images decode; the detections
    outline blocks; /tr/actions are the TR node's action changes; the --trace file
    (which --world pybullet did not write before) is /tr/trace."""
    from robot import pybullet_run

    real: dict[float, dict[str, tuple]] = {}
    outputs: list[dict] = []
    simulate = pybullet_run.simulate_pybullet

    def watched(demo: Demo, *, time_limit: float, on_update: Any) -> Any:
        """The real loop, the ground truth noted after each update."""

        def also_note(d: Demo) -> None:
            on_update(d)
            real[d.world.time] = {
                b: d.world.sim.getBasePositionAndOrientation(body)
                for b, body in d.world.blocks.items()
            }

        result = simulate(demo, time_limit=time_limit, on_update=also_note)
        outputs.extend(o.as_dict() for o in demo.tr.outputs)
        return result

    monkeypatch.setattr(pybullet_run, "simulate_pybullet", watched)
    path, trace = tmp_path / "robot.mcap", tmp_path / "trace.jsonl"
    args = types.SimpleNamespace(
        scenario="two_small",
        seed=0,
        quiet=False,  # (the progress output drains the mind's eye's events)
        person_scale=0.2,  # (the person's hindrance at 0.8 s)
        time_limit=7.0,  # (the first command at 6.15 s: the survey, and a look under c)
        trace=str(trace),
        mcap=str(path),
    )
    assert pybullet_run.run_pybullet(load_program("programs/towers.tr"), None, args) == 1
    out = capsys.readouterr().out
    assert f"mcap: {path}" in out
    got = read_mcap(path)
    assert sorted(got) == sorted(TOPICS)

    scenes = got["/world/scene"]
    checked = 0
    for t, update in scenes:
        if t not in real:
            continue  # (the scene at the start, before the first update)
        shown = entities(update)
        for label, (pos, quat) in real[t].items():
            cube = shown[f"block_{label}"].cubes[0].pose
            p, q = cube.position, cube.orientation
            assert math.dist((p.x, p.y, p.z), pos) < 1e-9, (t, label)
            assert math.dist((q.x, q.y, q.z, q.w), quat) < 1e-9, (t, label)
            checked += 1
        assert {"left_arm", "right_arm", "left_table", "shared_table"} <= set(shown)
        assert len(shown["left_arm"].cubes) == 3  # the hand and its two fingers
    assert checked >= 4 * 40

    believed = entities(got["/minds_eye/scene"][-1][1])
    end = real[max(real)]
    # the blocks the cameras have seen by then: d standing, c in the left hand
    # (the spatial node took it off b to look under it), a in the right (its
    # courier takes it to the shared table on its way to the left tower)
    p = believed["block_d"].cubes[0].pose.position
    assert math.dist((p.x, p.y, p.z), end["d"][0]) < 0.01
    assert {"held_a", "held_c"} <= set(believed) and "block_a" not in believed
    for label in ("a", "c"):
        p = believed[f"held_{label}"].cubes[0].pose.position
        assert math.dist((p.x, p.y, p.z), end[label][0]) < 0.03, label

    images = got["/left_camera/image"]
    assert len(images) >= 40 and images[0][1].format == "jpeg"
    picture = cv2.imdecode(np.frombuffer(images[-1][1].data, np.uint8), cv2.IMREAD_COLOR)
    assert picture.shape == (240, 320, 3)
    labels = {text.text.split()[0] for _, a in got["/left_camera/detections"] for text in a.texts}
    assert {"A", "C"} <= labels  # the left camera looks over the left and shared tables
    for _, a in got["/left_camera/detections"]:
        for outline in a.points:
            corners = np.array([(p.x, p.y) for p in outline.points])
            u, v = corners.mean(axis=0)
            assert len(corners) == 4 and 0 < u < 320 and 0 < v < 240  # (a face in view)
            sides = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)
            assert sides.max() < 1.2 * sides.min()  # (a square seen from above)

    assert [m for _, m in got["/tr/actions"]] == outputs
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert {"task_start", "fired", "start"} <= {e["event"] for e in events}
    assert [m for _, m in got["/tr/trace"]] == events
    assert got["/person/edits"] and got["/person/edits"][0][1]["edit"].startswith("move a")
    spatial = [f"[{t:7.2f}] {m.message}" for t, m in got["/log"] if m.name == "spatial"]
    printed = [
        line for line in out.splitlines() if "] mind's eye: " in line or "] spatial: " in line
    ]
    assert spatial and spatial == printed  # (each of the spatial node's events, once)


@pytest.mark.slow
def test_paper_demonstration_recorded(tmp_path: Path) -> None:
    """The LAB/COT demonstration on the robot through ``trc run``, read back."""
    mcap = tmp_path / "paper.mcap"
    assert (
        main(
            [
                "run",
                "programs/towers.tr",
                "--world",
                "pybullet",
                "--scenario",
                "paper_labcot",
                "--quiet",
                "--mcap",
                str(mcap),
            ]
        )
        == 0
    )
    got = read_mcap(mcap)
    assert sorted(got) == sorted(TOPICS)
    final = entities(got["/world/scene"][-1][1])
    z = {b: final[f"block_{b}"].cubes[0].pose.position.z for b in "labcot"}
    assert z["l"] > z["a"] > z["b"] and z["c"] > z["o"] > z["t"]
    assert len(got["/person/edits"]) >= 3


# ---------------------------------------------------------------- live, and bad input


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TWO_MOVES = """
name = "two_moves"
description = "b onto c, a onto b: four seconds, which --foxglove paces to four wall seconds"
world = "one_arm"

[layout]
table = [["a"], ["b"], ["c"]]

[[goal]]
tower = ["a", "b", "c"]
"""


def test_foxglove_serves_the_run_live(tmp_path: Path) -> None:
    """A WebSocket client (the Foxglove protocol, no browser) connects during the
    run, sees the topics advertised, subscribes and gets messages; the run ends."""
    from websockets.sync.client import connect

    port = _free_port()
    scenario = tmp_path / "two_moves.toml"
    scenario.write_text(TWO_MOVES)
    args = symbolic_args(scenario=str(scenario), foxglove=True, foxglove_port=port)
    result: dict[str, int] = {}
    run = threading.Thread(
        target=lambda: result.update(rc=run_world(load_program("programs/tower.tr"), None, args))
    )
    run.start()
    try:
        for _ in range(200):
            try:
                ws = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
                break
            except OSError:
                time.sleep(0.02)
        else:
            pytest.fail("the Foxglove server never listened")
        with ws:
            assert json.loads(ws.recv(timeout=5))["op"] == "serverInfo"
            advertised = json.loads(ws.recv(timeout=5))
            assert advertised["op"] == "advertise"
            channels = {c["topic"]: c for c in advertised["channels"]}
            assert set(channels) == set(SYMBOLIC_TOPICS)
            assert channels["/world/scene"]["schemaName"] == "foxglove.SceneUpdate"
            subscribe = [{"id": 1, "channelId": channels["/tr/trace"]["id"]}]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subscribe}))
            while True:
                data = ws.recv(timeout=10)
                if isinstance(data, bytes) and data[0] == 1:  # a message on a subscription
                    _, sub, _log_time = struct.unpack("<BIQ", data[:13])
                    assert sub == 1 and "event" in json.loads(data[13:])
                    break
    finally:
        run.join(timeout=30)
    assert result == {"rc": 0}


def test_recording_needs_a_world(tmp_path: Path, capsys) -> None:
    assert main(["run", "programs/seeker.tr", "--mcap", str(tmp_path / "x.mcap")]) == 2
    assert "--world" in capsys.readouterr().err


def test_unwritable_mcap_is_refused(tmp_path: Path, capsys) -> None:
    where = tmp_path / "no" / "such" / "dir" / "x.mcap"
    argv = ["run", "programs/towers.tr", "--world", "symbolic", "--scenario", "sussman"]
    assert main([*argv, "--mcap", str(where)]) == 2
    err = capsys.readouterr().err
    assert f"cannot write {where}" in err and "Traceback" not in err


def test_taken_port_is_refused(capsys) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        argv = ["run", "programs/tower.tr", "--world", "symbolic", "--scenario", "sussman"]
        assert main([*argv, "--foxglove", "--foxglove-port", str(port)]) == 2
    assert f"cannot serve Foxglove on 127.0.0.1:{port}" in capsys.readouterr().err


def test_bad_port_is_refused(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        main(["run", "programs/tower.tr", "--world", "symbolic", "--foxglove-port", "http"])
    assert e.value.code == 2
    assert "a port is a number from 0 to 65535, not 'http'" in capsys.readouterr().err


def test_missing_foxglove_sdk_says_what_to_install(tmp_path: Path, monkeypatch, capsys) -> None:
    import sys

    import robot

    monkeypatch.setitem(sys.modules, "foxglove", None)  # (as if not installed)
    monkeypatch.delitem(sys.modules, "robot.run_log")
    monkeypatch.delattr(robot, "run_log")
    argv = ["run", "programs/tower.tr", "--world", "symbolic", "--scenario", "sussman"]
    assert main([*argv, "--mcap", str(tmp_path / "x.mcap")]) == 2
    assert not (tmp_path / "x.mcap").exists()
    assert "pip install 'trlang[foxglove]'" in capsys.readouterr().err
