"""``trc`` end to end, as a newcomer and a simulator use it."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def trc(*args: str, stdin: str = "", timeout: float = 60) -> subprocess.CompletedProcess:
    """``trc ARGS`` in a process of its own, from the project's root."""
    return subprocess.run(
        [sys.executable, "-m", "trlang.cli", *args],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
    )


SEEKER_LINES = [
    '{"time": 0.0, "percepts": []}',
    '{"time": 1.0, "percepts": ["see(right)"]}',
    '{"time": 1.5, "percepts": ["see(centre)"]}',
    '{"time": 3.0, "percepts": ["see(centre)", "touching"]}',
]


def test_the_readme_seeker_session() -> None:
    assert trc("check", "programs/seeker.tr").returncode == 0
    result = trc("run", "programs/seeker.tr", "--percepts", "-", stdin="\n".join(SEEKER_LINES))
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        '{"time": 0.0, "cycle": 1, "start": ["turn(left)"], "stop": [], "actions": ["turn(left)"]}',
        '{"time": 1.0, "cycle": 2, "start": ["turn(right)"], "stop": ["turn(left)"], "actions": ["turn(right)"]}',
        '{"time": 1.5, "cycle": 3, "start": ["move(4)"], "stop": ["turn(right)"], "actions": ["move(4)"]}',
        '{"time": 3.0, "cycle": 4, "start": ["grab"], "stop": ["move(4)"], "actions": ["grab"]}',
    ]


def test_check_reports_errors_with_location_and_exits_1(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tr"
    bad.write_text(
        "type dir = {left, right}\npercept see(dir)\naction turn(dir)\n"
        "proc p {\n    see(X) ~> turn(Y)\n    true ~> turn(up)\n}\n"
    )
    result = trc("check", str(bad))
    assert result.returncode == 1
    lines = result.stderr.splitlines()
    assert f"{bad}:5:20: error: variable Y in the action is not bound by the guard" in lines
    assert any(line.startswith(f"{bad}:6:18: error:") and "up" in line for line in lines)
    # the source line and a caret under the column
    at = lines.index(f"{bad}:5:20: error: variable Y in the action is not bound by the guard")
    assert lines[at + 1].strip() == "see(X) ~> turn(Y)"
    assert lines[at + 2].index("^") == lines[at + 1].index("Y)")


def test_check_prints_warnings_and_exits_0(tmp_path: Path) -> None:
    prog = tmp_path / "warn.tr"
    prog.write_text("percept p\naction a\nproc main {\n    p ~> a\n}\n")
    result = trc("check", str(prog))
    assert result.returncode == 0
    assert f"{prog}:4:5: warning:" in result.stderr


def test_run_refuses_a_program_with_errors_before_running(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tr"
    bad.write_text("proc p { true ~> nothing_declared }\ntask t = p\n")
    result = trc("run", str(bad), "--percepts", "-", stdin=SEEKER_LINES[0])
    assert result.returncode == 1
    assert result.stdout == ""
    assert f"{bad}:1:18: error:" in result.stderr


def test_ack_after_every_line_even_rejected_ones() -> None:
    lines = [SEEKER_LINES[0], "garbage", SEEKER_LINES[1]]
    result = trc("run", "programs/seeker.tr", "--percepts", "-", "--ack", stdin="\n".join(lines))
    out = [json.loads(line) for line in result.stdout.splitlines()]
    assert out[0]["cycle"] == 1
    assert out[1] == {"ack": 1}
    assert out[2] == {"ack": 2}
    assert out[3]["start"] == ["turn(right)"]
    assert out[4] == {"ack": 3}
    assert "<stdin>:2: error:" in result.stderr


def test_task_option_replaces_the_declared_tasks_and_trace_file(tmp_path: Path) -> None:
    trace = tmp_path / "trace.jsonl"
    lines = '{"time": 0, "percepts": ["job(x, left, left_table)"]}'
    result = trc(
        "run",
        "programs/fair.tr",
        "--percepts",
        "-",
        "--task",
        "solo=worker(x)",
        "--trace",
        str(trace),
        stdin=lines,
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["actions"] == ["work(x, left, left_table)"]
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    assert [e["task"] for e in events if e["event"] == "task_start"] == ["solo"]
    fired = [e for e in events if e["event"] == "fired"]
    assert fired[0] == {
        "cycle": 1,
        "time": 0.0,
        "event": "fired",
        "task": "solo",
        "proc": "worker",
        "args": ["x"],
        "rule": 1,
        "line": 18,
    }


def test_bad_task_option_is_a_clear_error() -> None:
    result = trc("run", "programs/fair.tr", "--percepts", "-", "--task", "t=nosuch(x)")
    assert result.returncode == 2
    assert "nosuch(x) is not a call of a procedure" in result.stderr


def test_percepts_from_a_file_and_timers_after_the_last_line_do_not_fire(tmp_path: Path) -> None:
    script = tmp_path / "p.jsonl"
    script.write_text('{"time": 0.0, "percepts": ["door_open"]}\n{"time": 2.5}\n')
    result = trc("run", "programs/patrol.tr", "--percepts", str(script))
    times = [json.loads(line)["time"] for line in result.stdout.splitlines()]
    assert times == [0.0, 2.0]  # the 5.0 step change lies after the last line


def test_realtime_driver_fires_timers_on_the_wall_clock() -> None:
    """With --realtime a timer runs out while no line arrives."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "trlang.cli",
            "run",
            "programs/persist.tr",
            "--percepts",
            "-",
            "--realtime",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write('{"percepts": ["battery(80)", "obstacle"]}\n')
    proc.stdin.flush()
    first = json.loads(proc.stdout.readline())
    proc.stdin.write('{"percepts": ["battery(80)"]}\n')  # obstacle gone: min_time 2 holds on
    proc.stdin.flush()
    second = json.loads(proc.stdout.readline())  # written by the timer, ~2 s after the first
    proc.stdin.close()
    proc.wait(timeout=30)
    assert first["actions"] == ["reverse"]
    assert second["actions"] == ["forward"]
    assert 1.9 <= second["time"] - first["time"] <= 5.0  # a loaded machine may be late, never early


def test_run_without_any_task_is_an_error(tmp_path: Path) -> None:
    program = tmp_path / "none.tr"
    program.write_text("action go\nproc p {\n  true ~> go\n}\n")
    done = trc("run", str(program), "--percepts", "-", stdin='{"time": 0, "percepts": []}\n')
    assert done.returncode == 1 and done.stdout == ""
    assert done.stderr == (
        f"{program}:1:1: error: no task to run: declare one ('task NAME = CALL') or give "
        "--task NAME=CALL\n    action go\n    ^\n"
    )
    given = trc(
        "run",
        str(program),
        "--task",
        "t=p",
        "--percepts",
        "-",
        stdin='{"time": 0, "percepts": []}\n',
    )
    assert given.returncode == 0 and given.stderr == ""


def test_runtime_errors_name_the_place_the_variable_and_the_bindings(tmp_path: Path) -> None:
    program = tmp_path / "late.tr"
    program.write_text(
        "rel late(num)\nlate(X) <= X > 1\npercept battery(num)\naction wait, go(num)\n"
        "proc patrol(Limit: num) {\n  battery(B) & late(C) & B < Limit ~> go(C)\n"
        "  true ~> wait\n}\ntask patroller = patrol(20)\n"
    )
    done = trc(
        "run", str(program), "--percepts", "-", stdin='{"time": 2, "percepts": ["battery(5)"]}\n'
    )
    assert done.returncode == 3
    assert done.stderr == (
        f"{program}:2:12: error: arithmetic on the unbound variable X "
        "(task patroller, in patrol(20), at time 2)\n"
        "    late(X) <= X > 1\n"
        "               ^~~~~\n"
    )


# ---------------------------------------------------------------- the command line itself


def test_version_is_the_package_version() -> None:
    import trlang

    done = trc("--version")
    assert done.returncode == 0 and done.stdout == f"trc {trlang.__version__}\n"


def test_every_option_and_argument_has_help() -> None:
    import argparse

    from trlang.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    parsers = {"trc": parser, **{f"trc {name}": p for name, p in sub.choices.items()}}
    assert {"trc check", "trc run", "trc repl"} <= set(parsers)
    bare = [
        f"{where}: {action.dest}"
        for where, p in parsers.items()
        for action in p._actions
        if not isinstance(action, argparse._SubParsersAction)
        and (action.help is None or not action.help.strip())
    ]
    assert bare == []
    for name in sub.choices:  # (each command in trc --help says what it is)
        assert any(c.dest == name and c.help for c in sub._choices_actions), name


def test_run_help_groups_its_options() -> None:
    text = trc("run", "--help").stdout
    groups = ["the agent protocol:", "a simulated world:", "recording and output:", "the engine:"]
    at = [text.index(f"\n{g}\n") for g in groups]
    assert at == sorted(at)
    ends = [*at[1:], len(text)]
    sections = {g: text[a:b] for g, a, b in zip(groups, at, ends, strict=True)}
    assert "--percepts FILE" in sections["the agent protocol:"]
    assert "--ack" in sections["the agent protocol:"]
    assert "--world WORLD" in sections["a simulated world:"]
    assert "--scenario FILE" in sections["a simulated world:"]
    assert "--trace FILE" in sections["recording and output:"]
    assert "--record FILE.mp4" in sections["recording and output:"]
    assert "--engine {fast,reference}" in sections["the engine:"]


def test_quiet_and_verbose(tmp_path: Path) -> None:
    prog = tmp_path / "warn.tr"
    prog.write_text("percept p\naction a\nproc main {\n    p ~> a\n}\n")
    plain = trc("check", str(prog))
    assert f"{prog}:4:5: warning:" in plain.stderr
    quiet = trc("-q", "check", str(prog))
    assert quiet.returncode == 0 and quiet.stderr == ""  # errors only
    bad = tmp_path / "bad.tr"
    bad.write_text("proc p { true ~> nothing_declared }\ntask t = p\n")
    assert trc("-q", "check", str(bad)).stderr == trc("check", str(bad)).stderr != ""
    assert trc("-qq", "check", str(bad)).stderr == ""
    loud = trc("-v", "check", "programs/seeker.tr")
    assert loud.returncode == 0
    assert loud.stderr.startswith("trc: programs/seeker.tr: 1 procedure, 0 relations, 1 task")
    assert trc("-v", "-q", "check", "programs/seeker.tr").returncode == 2  # one or the other


def test_messages_go_through_logging_an_embedder_can_filter(tmp_path: Path, capsys) -> None:
    import logging

    from trlang import cli

    prog = tmp_path / "warn.tr"
    prog.write_text("percept p\naction a\nproc main {\n    p ~> a\n}\n")
    assert cli.main(["check", str(prog)]) == 0
    warned = capsys.readouterr().err
    assert f"{prog}:4:5: warning:" in warned
    seen: list[logging.LogRecord] = []

    def keep(record: logging.LogRecord) -> bool:
        seen.append(record)
        return False  # (said nowhere)

    checks = logging.getLogger("trlang.check")
    checks.addFilter(keep)
    try:
        assert cli.main(["check", str(prog)]) == 0
    finally:
        checks.removeFilter(keep)
    assert capsys.readouterr().err == ""
    assert {(r.name, r.levelname) for r in seen} == {("trlang.check", "WARNING")}
    assert "".join(r.getMessage() + "\n" for r in seen) == warned
    assert cli.main(["run", "programs/seeker.tr", "--percepts", str(tmp_path / "none")]) == 2
    assert (
        capsys.readouterr().err
        == f"trc: cannot read {tmp_path / 'none'}: No such file or directory\n"
    )


def test_a_world_not_installed_says_what_to_install(monkeypatch, capsys) -> None:
    import robot.worlds
    from trlang import cli

    installed = robot.worlds._installed
    monkeypatch.setattr(robot.worlds, "_installed", lambda m: m != "pybullet" and installed(m))
    assert cli.main(["run", "programs/towers.tr", "--world", "pybullet"]) == 2
    assert capsys.readouterr().err == (
        "trc run: the pybullet world needs the robot extra: pip install 'trlang[robot]'\n"
    )
    assert cli.main(["run", "programs/towers.tr", "--world", "moon"]) == 2
    assert capsys.readouterr().err.startswith(
        "trc run: no world 'moon' is installed (the worlds installed: pybullet, symbolic"
    )


def test_the_repl_on_piped_input_prints_its_answers_alone() -> None:
    """``trc repl P.tr < script``: standard input is not a terminal, so lines
    are read as they come, without prompt_toolkit (whose prompts and
    terminal escapes were printed around every answer)."""
    script = "?- see(X)\n+see(left)\nactions\n?- X is 2 * 21\nquit\nactions\n"
    done = trc("repl", "programs/seeker.tr", stdin=script)
    assert done.returncode == 0, done.stderr
    assert "\x1b" not in done.stdout and "?-" not in done.stdout
    assert done.stdout.splitlines() == [
        "trlang REPL on programs/seeker.tr; help for the commands, quit or Ctrl-D to leave",
        "t=0.0: start turn(left)",
        "actions: turn(left)",
        "false.",
        "no action change",
        "actions: turn(left)",
        "turn(left)",
        "X = 42",
    ]  # (nothing after quit)


def test_a_reader_that_goes_away_stops_trc_quietly(tmp_path: Path) -> None:
    """`trc run ... | head -1`: once nobody reads standard output, trc stops with
    128 + SIGPIPE, as a shell reports for such a writer, and no traceback. (The
    output, an ack a line, is far more than a pipe holds, so trc must notice.)"""
    lines = tmp_path / "quiet.jsonl"
    lines.write_text("".join(f'{{"time": {t}, "percepts": []}}\n' for t in range(40_000)))
    proc = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "run", "programs/seeker.tr"]
        + ["--percepts", str(lines), "--ack"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    assert proc.stdout.readline()  # the first line, then the reader goes
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and "Broken pipe" not in err, err
