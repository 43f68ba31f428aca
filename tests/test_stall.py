"""A stall is an error (issue 19, item 6): a run that can no longer reach its goal ends
with a ``stalled:`` line naming what each task waits for, and a non-zero exit."""

from __future__ import annotations

from pathlib import Path

import pytest

from robot.run import name_tasks, simulate
from robot.scenario import load_scenario
from robot.stall import StallWatch
from trlang import cli
from trlang.program import load_program
from trlang.terms import make_list

ROOT = Path(__file__).resolve().parents[1]
TOWERS = str(ROOT / "programs/towers.tr")


def trc(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``trc ARGS`` in this process: exit status, standard output, standard error."""
    try:
        status = cli.main(list(args))
    except SystemExit as e:  # (argparse's errors)
        status = int(e.code or 0)
    out, err = capsys.readouterr()
    return status, out, err


def test_watch_counts_quiet_time_from_the_last_change() -> None:
    watch = StallWatch(0.0, after=60.0)
    watch.observe(1.0, frozenset({"a"}), person_edits=0)
    watch.observe(50.0, frozenset({"a"}), person_edits=0)
    assert not watch.stalled(60.9, reached=False, edits_to_come=False)
    assert watch.stalled(61.0, reached=False, edits_to_come=False)
    assert not watch.stalled(61.0, reached=True, edits_to_come=False)
    assert not watch.stalled(61.0, reached=False, edits_to_come=True)
    watch.observe(70.0, frozenset({"a"}), person_edits=1)  # the person counts as a change
    assert not watch.stalled(100.0, reached=False, edits_to_come=False)
    watch.observe(101.0, frozenset(), person_edits=1)  # and so does a new action set
    assert watch.since == 101.0
    assert watch.stalled(161.0, reached=False, edits_to_come=False)


def test_a_missing_block_stalls_the_symbolic_world_and_names_each_task() -> None:
    program = load_program(str(ROOT / "programs/towers.tr"))
    scenario = load_scenario("two_small")
    tasks = name_tasks([("build", make_list(["a", "q"]), "left_table")])
    tasks += name_tasks(scenario.tasks())[1:]
    result = simulate(program, scenario.make_world(), tasks, scenario.goals)
    assert not result.reached
    assert result.stalled is not None
    assert result.stalled.startswith("stalled: ")
    assert "aq rests in carry(q, left_table" in result.stalled
    assert "cd rests in build([c, d], right_table)" in result.stalled
    assert result.time < 60.0  # idle at once: no need to wait a minute


def test_trc_run_exits_non_zero_with_the_stalled_line(capsys) -> None:
    status, out, err = trc(
        capsys,
        "run", TOWERS, "--world", "symbolic", "--scenario", "two_small",
        "--task", "aq=build([a, q], left_table)", "--task", "cd=build([c, d], right_table)",
        "--quiet",
    )  # fmt: skip
    assert status == 1, err
    last = out.strip().splitlines()[-1]
    assert last.startswith("stalled: "), out
    assert "aq rests in carry(q, left_table" in last


def test_a_reached_goal_is_no_stall(capsys) -> None:
    status, out, _ = trc(capsys, "run", TOWERS, "--world", "symbolic", "--scenario", "paper_labcot")
    assert status == 0
    assert "goal REACHED" in out
    assert "stalled" not in out


def test_time_limit_bounds_the_run(capsys) -> None:
    status, out, _ = trc(
        capsys,
        "run", TOWERS, "--world", "symbolic", "--scenario", "two_small",
        "--time-limit", "2", "--quiet",
    )  # fmt: skip
    assert status == 1
    assert "goal NOT reached at 2.00 s simulated" in out
    assert out.strip().splitlines()[-1].startswith("time limit: 2.00 s")


@pytest.mark.parametrize("bad", ["0", "-3", "soon", "inf", "nan"])
def test_a_bad_time_limit_is_a_clear_error(capsys, bad: str) -> None:
    status, _, err = trc(
        capsys,
        "run", TOWERS, "--world", "symbolic", "--scenario", "two_small",
        f"--time-limit={bad}",
    )  # fmt: skip
    assert status == 2
    assert "argument --time-limit" in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_the_robot_stalls_on_a_missing_block_and_says_what_it_waits_for() -> None:
    from robot.pybullet_run import Demo, simulate_pybullet

    program = load_program(TOWERS)
    scenario = load_scenario("two_small")
    tasks = [("aq", ("build", make_list(["a", "q"]), "left_table"))]
    with Demo(program, scenario, tasks, seed=0, person=False) as demo:
        result = simulate_pybullet(demo, time_limit=200.0, stall_after=10.0)
    assert not result.reached
    assert result.stalled is not None
    assert result.stalled.startswith("stalled: nothing changed for 10.0 s")
    assert "aq rests in carry(q, left_table" in result.stalled
    assert result.sim_time < 100.0
