"""The tower demonstration end to end on the PyBullet robot (Figure 3's hierarchy).

``two_small`` (two towers of two blocks, one hindrance) runs in CI; the paper's
LAB/COT demonstration is marked slow (and is what ``bench/bench_demo.py`` times).
"""

from __future__ import annotations

import math
import types

import cv2
import pytest

from robot import scene
from robot.pybullet_run import PERSON_SCALE, Demo, run_pybullet, simulate_pybullet
from robot.scenario import load_scenario, scenario_names
from trlang.program import load_program

PERSON_GRACE = 15.0
"""Seconds after the person moves a block during which the mind's eye may still be
catching up with it (it learns of the move only when a camera next looks there)."""


def _check_agreement(demo: Demo, seen: dict[str, int], failures: list[str]) -> None:
    """After each completed move: the mind's eye holds the same blocks as the world,
    each within 1 cm of where it really is, but for blocks under a stack whose bottom it
    has not yet seen (its top anchored: the robot has not looked under it yet, busy on
    another table)."""
    eye = demo.eye
    if eye.moves == seen["moves"]:
        return
    seen["moves"] = eye.moves
    now = demo.world.time
    fresh = {i.edit.block for i in demo.person.log if i.applied and now - i.time < PERSON_GRACE}
    # A block being picked up stays where it was in the mind's eye until the pick is
    # done (BLOCKS.md: an action's effect comes at its end), though it is rising.
    fresh |= {
        j.command[2]
        for j in eye.jobs.values()
        if j and j.command[0] == "pickup" and j.phase == "act"
    }
    believed = set(eye.blocks) | {b for b in eye.held.values() if b}
    real = {b: demo.world.block_pose(b)[0] for b in demo.world.blocks}
    columns = [eye.pose(b)[0] for b in eye.anchored]  # and the stacks being looked under:
    columns += [job.at for job in eye.peeks.values() if job is not None]
    hidden = {
        b
        for b, (x, y, z) in real.items()
        if any(math.hypot(x - cx, y - cy) < 0.02 and z < cz for cx, cy, cz in columns)
    }
    if not (believed <= set(real) and set(real) - believed <= hidden):
        failures.append(
            f"{now:.2f}: believes {sorted(believed)}, world {sorted(demo.world.blocks)}"
        )
    for label in sorted(set(eye.blocks) - fresh):
        if label not in demo.world.blocks:
            continue
        d = math.dist(eye.pose(label)[0], demo.world.block_pose(label)[0])
        if d > 0.01:
            failures.append(f"{now:.2f}: {label} is {d * 100:.1f} cm off in the mind's eye")


def _demo(name: str, limit: float, person_scale: float = PERSON_SCALE) -> None:
    scenario = load_scenario(name)
    program = load_program(scenario.program())
    seen = {"moves": 0}
    failures: list[str] = []
    with Demo(program, scenario, seed=0, person_scale=person_scale) as demo:
        result = simulate_pybullet(
            demo, time_limit=limit, on_update=lambda d: _check_agreement(d, seen, failures)
        )
        assert result.reached, f"{name}: not reached in {limit} s: {result.layout}"
        assert not failures, failures
        assert result.moves >= len(scenario.goals)
        assert result.interventions or not scenario.edits, "the person never acted"
        assert all(h is None for h in demo.eye.held.values())
    print(
        f"\n{name}: {result.moves} moves, {result.sim_time:.1f} s simulated, "
        f"{result.wall_time:.1f} s wall ({result.ratio:.2f}x)"
    )


def test_two_small_completes_on_the_robot() -> None:
    # The hindrance (a to the far table) once the towers stand: at the usual scale it
    # comes while the left arm is taking a, and is rightly skipped.
    _demo("two_small", 120.0, person_scale=9.0)


@pytest.mark.slow
def test_paper_demonstration_completes_on_the_robot() -> None:
    _demo("paper_labcot", 400.0)


ROBOT_SCENARIOS = [n for n in scenario_names() if n not in ("two_small", "paper_labcot")]


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOT_SCENARIOS)
def test_every_scenario_completes_on_the_robot(name: str) -> None:
    """Every shipped scenario, one-arm ones included. Stacks seen only from the top
    (independent_sides: 3 high; shared_start: 6 high on the shared table, taller than the
    old fixed travel height; five_high; buried_eight) are looked under first."""
    _demo(name, 400.0)


def test_run_pybullet_records_a_readable_video_and_snapshots(tmp_path, capsys) -> None:
    """``--record`` and ``--snapshot``, a short run cut off by its time limit (exit 1)."""
    program = load_program("programs/towers.tr")
    video = tmp_path / "demo.mp4"
    shots = tmp_path / "shots"
    args = types.SimpleNamespace(
        scenario="two_small",
        seed=0,
        record=str(video),
        snapshot=str(shots),
        quiet=True,
        person_scale=0.2,  # the hindrance at 0.8 s, so that a snapshot is taken
        time_limit=3.5,
    )  # 64 updates (from 0.3 s): a video frame every 20
    assert run_pybullet(program, None, args) == 1
    out = capsys.readouterr().out
    assert "goal NOT reached" in out
    assert out.strip().startswith("two_small: goal NOT reached")  # quiet: the summary alone
    import av

    with av.open(str(video)) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.codec_context.codec_tag) == ("h264", "avc1")
        assert stream.codec_context.pix_fmt == "yuv420p"
        frames = [f.to_ndarray(format="bgr24") for f in container.decode(stream)]
    assert len(frames) >= 3 and frames[0].shape == (720, 1280, 3)
    pngs = sorted(shots.glob("*.png"))
    assert len(pngs) == 1
    shot = cv2.imread(str(pngs[0]))
    assert shot is not None and shot.shape == (720, 1280, 3)
    # the overview, the mind's eye and the text panel are not blank
    for part in (shot[60:400, 40:600], shot[60:400, 680:1240], shot[430:660, 650:]):
        assert part.std() > 10


def test_a_video_or_snapshots_that_cannot_be_written_are_refused_before_the_run(
    tmp_path, capsys
) -> None:
    program = load_program("programs/towers.tr")
    args = types.SimpleNamespace(
        scenario="two_small", record=str(tmp_path / "no" / "such" / "dir" / "v.mp4"), quiet=True
    )
    assert run_pybullet(program, None, args) == 2
    err = capsys.readouterr().err
    assert "cannot write video" in err and "Traceback" not in err
    (tmp_path / "file").write_text("")
    args = types.SimpleNamespace(scenario="two_small", snapshot=str(tmp_path / "file" / "shots"))
    assert run_pybullet(program, None, args) == 2
    assert "cannot write snapshots in" in capsys.readouterr().err


def test_unknown_scenario_is_refused(capsys) -> None:
    program = load_program("programs/towers.tr")
    args = types.SimpleNamespace(scenario="no_such_scenario", quiet=True)
    assert run_pybullet(program, None, args) == 2
    assert "no_such_scenario" in capsys.readouterr().err


def test_a_random_person_keeps_to_the_tables_of_a_one_arm_world() -> None:
    """sussman with a random person, seed 4: a block moved to the shared table was out
    of the one-arm program's world (its one table is the left arm's), and the run
    stalled. The person's random moves go to the world's own tables."""
    from robot.blocks import Edit
    from robot.demo_person import ScenarioPerson
    from robot.pybullet_run import ONE_ARM_TABLE, build_world, on_the_robot
    from robot.scenario import load_scenario

    scenario = on_the_robot(load_scenario("sussman"))
    places: dict[tuple[str, ...], set[str]] = {}
    for tables in ((ONE_ARM_TABLE,), tuple(scene.TABLES)):
        with build_world(scenario, seed=4) as world:
            edits = [Edit(0.0, "random", "", None, "r", seed=k) for k in range(12)]
            person = ScenarioPerson(edits, seed=4, tables=tables)
            person.act(world)
            applied = [i.edit for i in person.log if i.applied]
            assert len(applied) >= 6
            places[tables] = {str(e.place) for e in applied}
    assert places[(ONE_ARM_TABLE,)] <= {ONE_ARM_TABLE, "a", "b", "c"}
    assert places[tuple(scene.TABLES)] - {ONE_ARM_TABLE, "a", "b", "c"}  # (the test can fail)
