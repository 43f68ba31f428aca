"""The REPL: its commands through ``Repl.handle``, and a whole session through
the real prompt_toolkit loop on a pipe."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from prompt_toolkit.application import create_app_session
from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

from trlang.program import load_program
from trlang.repl import Repl, _completer, format_event, run_repl

PROGRAMS = Path(__file__).resolve().parent.parent / "programs"


def load(name: str):
    return load_program(PROGRAMS / name)


@pytest.fixture
def seeker() -> Repl:
    return Repl(load("seeker.tr"))


@pytest.fixture
def fair() -> Repl:
    return Repl(load("fair.tr"))


def args(**kw) -> argparse.Namespace:
    return argparse.Namespace(world=kw.get("world"), scenario=None, task=kw.get("task", []))


# ---------------------------------------------------------------- queries


def test_query_solutions(seeker):
    assert seeker.handle("?- see(X)") == "false."
    seeker.handle("+see(left)")
    seeker.handle("+see(right)")
    assert seeker.handle("?- see(X)") == "X = left\nX = right"
    assert seeker.handle("see(X) & X \\= left") == "X = right"  # a bare guard
    assert seeker.handle("?- see(left)") == "true."
    assert seeker.handle("?- true") == "true."
    assert seeker.handle("?- holding") == "false."


def test_query_two_variables(fair):
    fair.handle("+job(a, left, shared_table)")
    assert fair.handle("?- job(T, A, P)") == "T = a, A = left, P = shared_table"


# ---------------------------------------------------------------- facts and why


def test_percepts_change_the_rule(seeker):
    assert seeker.startup == "t=0.0: start turn(left)\nactions: turn(left)"
    assert "rule 5 (line 16)" in seeker.handle("why main")
    out = seeker.handle("+see(centre)")
    assert out == "t=0.0: stop turn(left), start move(4)\nactions: move(4)"
    why = seeker.handle("why main")
    assert "rule 3 (line 14)" in why and "see(centre)" in why
    seeker.handle("-see(centre)")
    seeker.handle("+see(right)")
    why = seeker.handle("why main")
    assert "rule 4 (line 15)" in why and "with Dir = right" in why
    assert seeker.handle("+see(right)") == "see(right) is already a percept"
    assert seeker.handle("-see(X)").startswith("t=0.0: stop turn(right), start turn(left)")
    assert seeker.handle("-holding") == "no percept matches holding"


def test_bad_facts_are_one_line(seeker):
    for line in ("+see(up)", "+foo", "+see(X)", "+see(", "-nothing(1)", "+move(4)"):
        out = seeker.handle(line)
        assert out.startswith("error: ") and "\n" not in out, (line, out)
    assert seeker.agent.store.percepts == {}


def test_beliefs_cycle_the_agent():
    repl = Repl(load("counter.tr"))
    assert "belief  count(0)" in repl.handle("beliefs")
    out = repl.handle("+count(3)")
    assert "start ring" in out
    assert repl.handle("-count(_)").startswith("t=0.0: stop ring")
    assert repl.handle("+count(x)").startswith("error: argument 1 of count(x)")
    repl.handle("+parcel(p1)")
    assert repl.handle("beliefs seen(_)") == "belief  seen(p1)"
    assert repl.handle("beliefs parcel(P)") == "percept parcel(p1)"


def test_why_with_a_stack(fair):
    fair.handle("+job(b, right, shared_table)")
    why = fair.handle("why b")
    assert "worker(b): rule 1 (line 18)" in why
    assert "with A = right, P = shared_table" in why
    assert "do(b, right, shared_table): rule 2 (line 14)" in why
    assert fair.handle("why nobody").startswith("error: no running task is named nobody")


# ---------------------------------------------------------------- clock, tasks, trace


def test_step_and_run_on_timers():
    repl = Repl(load("patrol.tr"))
    repl.handle("+door_open")
    assert repl.prompt() == "t=0.0> "
    assert repl.handle("step") == "t=2.0: stop turn(left), start move(1)\nactions: move(1)"
    assert repl.prompt() == "t=2.0> "
    out = repl.handle("step 2")
    assert out.splitlines()[:2] == [
        "t=5.0: stop move(1), start turn(left)",
        "t=7.0: stop turn(left), start move(1)",
    ]
    out = repl.handle("run 10")
    assert repl.agent.now == 17.0 and out.count("start") == 4
    repl.handle("-door_open")
    assert repl.handle("step").startswith("no timer pending")
    assert repl.handle("run") == "no action change\nactions: move(2)"
    assert repl.handle("pause").startswith("paused at t=17.0")


def test_tasks_start_kill(fair):
    fair.handle("+job(d, left, left_table)")
    out = fair.handle("start d=worker(d)")
    assert out.startswith("started d = worker(d)\nt=0.0: start work(d, left, left_table)")
    assert "task d (running): worker(d)" in fair.handle("tasks")
    assert fair.handle("start d=worker(d)") == "error: a task named d is already running"
    assert fair.handle("start e=nope(1)").startswith("error: nope(1) is not a call")
    assert fair.handle("kill d") == (
        "killed d\nt=0.0: stop work(d, left, left_table)\nactions: (none)"
    )
    assert fair.handle("kill d") == "error: no running task is named d"
    assert "task d" not in fair.handle("tasks")


def test_trace_lines(seeker):
    assert seeker.handle("trace on") == "trace on"
    out = seeker.handle("+touching")
    assert "[t=0.0 #2] fired seek rule 2 (line 13) [task main]" in out
    assert "[t=0.0 #2] start grab" in out
    seeker.handle("trace off")
    assert "[t=" not in seeker.handle("-touching")
    assert format_event({"time": 1.5, "cycle": 3, "event": "remember", "fact": "x"}) == (
        "[t=1.5 #3] remember x"
    )


def test_help_garbage_and_quit(seeker):
    assert "step [N]" in seeker.handle("help")
    assert seeker.handle("help kill").startswith("kill NAME")
    assert seeker.handle("help frob").startswith("error:")
    for line in ("frob", "step x", "run -1", "see((", "?-", "beliefs ((", "start", "kill"):
        out = seeker.handle(line)
        assert out.startswith("error: ") and "\n" not in out, (line, out)
    assert seeker.handle("actions") == "turn(left)"
    assert seeker.handle("") == ""
    assert not seeker.done
    seeker.handle("quit")
    assert seeker.done


def test_completion():
    completer = _completer(load("seeker.tr"))

    def complete(text):
        doc = Document(text, len(text))
        return sorted(c.text for c in completer.get_completions(doc, CompleteEvent()))

    assert complete("tr") == ["trace"]
    assert complete("se") == ["see", "seek"]
    assert complete("?- hol") == ["holding"]
    assert complete("why st") == []  # after the first word: names only, not commands


# ---------------------------------------------------------------- the real terminal loop


def drive(program: str, lines: list[str], capsys, monkeypatch, tmp_path, **kw) -> str:
    history = tmp_path / "history"
    monkeypatch.setenv("TRLANG_HISTORY", str(history))
    with create_pipe_input() as pipe, create_app_session(input=pipe, output=DummyOutput()):
        pipe.send_text("".join(line + "\r" for line in lines))
        pipe.close()
        code = run_repl(load(program), args(**kw))
    assert code == 0
    return capsys.readouterr().out


def test_session_on_a_pipe(capsys, monkeypatch, tmp_path):
    out = drive(
        "seeker.tr",
        [
            "?- see(X)",
            "why main",
            "+see(left)",
            "?- see(X)",
            "step",
            "why main",
            "start two=seek",
            "tasks",
            "kill two",
            "this is garbage ((",
            "+see(nowhere)",
            "quit",
            "?- see(X)",  # after quit: never read
        ],
        capsys,
        monkeypatch,
        tmp_path,
    )
    lines = out.splitlines()
    assert lines[0].startswith("trlang REPL on ")
    assert lines[1] == "t=0.0: start turn(left)"
    assert lines[3] == "false."
    assert "seek: rule 5 (line 16)" in lines[5]
    assert "X = left" in lines
    assert "no timer pending after 0 event(s)" in lines
    assert any("seek: rule 4 (line 15)" in ln and "Dir = left" in ln for ln in lines)
    assert "started two = seek" in lines
    assert "task two (running): seek" in lines
    assert "killed two" in lines
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert len(errors) == 2 and "not of the declared type dir" in errors[1]
    assert lines.count("X = left") == 1
    history = (tmp_path / "history").read_text()
    assert "+see(left)" in history and "kill two" in history


def test_session_ends_on_eof_with_tasks(capsys, monkeypatch, tmp_path):
    out = drive(
        "fair.tr",
        ["+job(z, right, right_table)", "tasks"],
        capsys,
        monkeypatch,
        tmp_path,
        task=["z=worker(z)"],
    )
    assert "t=0.0: start work(z, right, right_table)" in out
    assert "task z (running): worker(z)" in out and "task a" not in out


def test_worlds_not_available(capsys, monkeypatch, tmp_path):
    with create_pipe_input() as pipe, create_app_session(input=pipe, output=DummyOutput()):
        assert run_repl(load("seeker.tr"), args(world="pybullet")) == 2
        assert run_repl(load("seeker.tr"), args(world="symbolic")) == 2
    out = capsys.readouterr().out
    assert "--world pybullet is not available yet" in out
    assert "--world symbolic is not available yet" in out
