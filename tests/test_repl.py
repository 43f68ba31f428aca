"""The REPL: its commands through ``Repl.handle``, and a whole session through
the real prompt_toolkit loop on a pipe."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from prompt_toolkit.application import create_app_session
from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

from trlang.program import load_program
from trlang.repl import COMMANDS, HELP, Repl, _completer, format_event, run_repl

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
    return argparse.Namespace(
        world=kw.get("world"), scenario=kw.get("scenario"), task=kw.get("task", [])
    )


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


def test_why_shows_a_rule_over_several_lines_whole(tmp_path):
    path = tmp_path / "long.tr"
    path.write_text(
        "percept ready, go\naction  act\nbelief  done\n\n"
        "proc main {\n"
        "    ready & go   # both\n"
        "        ~> act ++ remember(done)\n"
        "    true ~> ()\n"
        "}\n\ntask m = main\n"
    )
    repl = Repl(load_program(path))
    repl.handle("+ready")
    repl.handle("+go")
    assert repl.handle("why m").splitlines()[1] == (
        "  main: rule 1 (line 6) fired at t=0.0: ready & go ~> act ++ remember(done)"
    )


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
    assert (
        fair.handle("start d=worker(d)") == "error: a task named d is already running (at time 0)"
    )
    assert fair.handle("start e=nope(1)").startswith("error: nope(1) is not a call")
    assert fair.handle("kill d") == (
        "killed d\nt=0.0: stop work(d, left, left_table)\nactions: (none)"
    )
    assert fair.handle("kill d") == "error: no running task is named d (at time 0)"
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
    for line in ("frob", "step x", "run -1", "?-", "beliefs ((", "start", "kill"):
        out = seeker.handle(line)
        assert out.startswith("error: ") and "\n" not in out, (line, out)
    assert seeker.handle("see((") == (
        "<query>:1:6: error: the file ends before the '(' at line 1, column 5 is closed"
    )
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


# ---------------------------------------------------------------- errors: one line, one prefix


def test_errors_have_one_prefix(seeker):
    """An error with a place in the typed line prints as ``trc check`` prints one,
    once; the columns count from the start of the line typed."""
    cases = {
        "see((": "<query>:1:6: error: the file ends before the '(' at line 1, column 5 is closed",
        "?- see(": "<query>:1:8: error: the file ends before the '(' at line 1, column 7 is closed",
        "?- see(X) & ": "<query>:1:12: error: expected a guard, found the end of the file",
        "?- seee(X)": "<query>:1:4: error: undeclared predicate 'seee' (did you mean 'see'?)",
        "?- see(X, Y)": "<query>:1:4: error: see is declared with 1 argument, not 2",
        "?- seek": "<query>:1:4: error: 'seek' is a procedure, which cannot be tested in a guard",
        "?- see(up)": "<query>:1:8: error: see expects a dir as its 1st argument, not up",
        "?- 'abc": "<query>:1:4: error: unterminated quoted atom: it needs a closing ' on the same line",
        "?- X is Y + 1": "<query>:1:9: error: variable Y is used in arithmetic before the "
        "guard binds it",
        "?- X is 1 / 0": "<query>:1:4: error: division by zero",
        "?- X = f(X) & Y = X": "error: too deep a recursion: a term that contains itself "
        "(as X = f(X) makes), or a relation that calls itself without end",
        "run inf": "error: run takes a number of seconds, not 'inf'",
        "run nan": "error: run takes a number of seconds, not 'nan'",
        "step 1e3": "error: step takes a whole number, not '1e3'",
        "start x": "error: start takes NAME=CALL, not 'x'",
        "start =seek": "error: start takes NAME=CALL, not '=seek'",
        "start": "error: start takes NAME=CALL",
        "start y=seek(": "error: bad call 'seek(': end of text: expected a term",
        "stpe 3": "error: unknown command stpe (did you mean 'step'?); help lists the commands",
        "frob": "error: unknown command frob; help lists the commands",
        "reload now": f"error: reload takes nothing: it reads {seeker.program.file} again",
    }
    for line, expected in cases.items():
        assert seeker.handle(line) == expected, line
    assert seeker.prompt() == "t=0.0> "  # (run inf used to leave the clock at inf)
    assert seeker.handle("?- true") == "true."  # a keyword, not an unknown command
    assert seeker.handle("true") == "true."


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(
            st.sampled_from(
                [
                    "",
                    "?- ",
                    "+",
                    "-",
                    "why ",
                    "step ",
                    "run ",
                    "start ",
                    "kill ",
                    "beliefs ",
                    "listing ",
                    "help ",
                    "trace ",
                    "reload",
                    "tasks",
                    "actions",
                    "see(",
                    "s",
                ]
            ),
            st.text(
                alphabet="seXY_()[]|,&=\\<>~+-*/.:'\"#0159 \tabcdefghijklmnopqrstuvwxyz",
                max_size=25,
            )
            | st.text(max_size=10),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_garbage_never_breaks_the_repl(lines):
    """Whatever is typed, ``handle`` answers: no exception, no traceback, no
    Python exception's name, and no error with two prefixes."""
    repl = Repl(load("seeker.tr"))
    for head, tail in lines:
        typed = head + tail
        out = repl.handle(typed)
        assert "Traceback" not in out.replace(typed, "")
        for ln in out.splitlines():  # (what was typed may come back in a message)
            assert ln.count("error: ") <= 1 + typed.count("error: "), (typed, ln)
            assert not re.match(r"(error: )?[A-Za-z]*(Error|Exception): ", ln), (typed, ln)
        assert re.fullmatch(r"t=\d+(\.\d+)?> ", repl.prompt())


# ---------------------------------------------------------------- listing


def test_listing_all_and_one(seeker):
    assert seeker.handle("listing") == "proc seek/0  5 rules, lines 11-17"
    source = (PROGRAMS / "seeker.tr").read_text().splitlines()
    expected = "\n".join(f"{n}  {source[n - 1]}" for n in range(11, 18))
    assert seeker.handle("listing seek") == expected
    assert seeker.handle("listing seek/0") == expected
    assert seeker.handle("listing seek").splitlines()[1] == (
        "12      holding     ~> ()          # the goal: nothing more to do"
    )
    assert seeker.handle("listing sek") == (
        "error: no procedure or relation is named sek (did you mean 'seek'?)"
    )
    assert seeker.handle("listing seek/2") == (
        "error: no procedure or relation seek/2: there is seek/0"
    )
    assert seeker.handle("listing see") == (
        "error: see is a percept, with no rules or clauses (beliefs see(_) lists its facts)"
    )
    assert seeker.handle("listing grab") == "error: grab is an action, with no rules or clauses"
    assert seeker.handle("listing dir") == "error: dir is a type, with no rules or clauses"
    assert seeker.handle("listing seek(") == (
        "error: listing takes a name, or NAME/ARITY, not 'seek('"
    )


def test_listing_relations():
    repl = Repl(load("towers.tr"))
    table = repl.handle("listing").splitlines()
    assert table[0] == "rel reaches/2           4 clauses, lines 54-57"
    assert "rel clear/1             1 clause, line 82" in table
    assert "atomic proc pick_up/4   2 rules, lines 307-311" in table
    assert len(table) == 45
    assert repl.handle("listing clear") == "82  clear(B) <= not on(_, B)"
    waits = repl.handle("listing waits_home").splitlines()  # one clause over three lines
    assert [ln.split()[0] for ln in waits] == ["165", "166", "167"]
    assert waits[0] == "165  " + (PROGRAMS / "towers.tr").read_text().splitlines()[164]


# ---------------------------------------------------------------- reload


@pytest.fixture
def counter_file(tmp_path) -> Path:
    path = tmp_path / "counter.tr"
    path.write_text((PROGRAMS / "counter.tr").read_text())
    return path


def test_reload_keeps_what_fits(counter_file):
    repl = Repl(load_program(counter_file))
    repl.handle("+parcel(p1)")
    repl.handle("start two=gate")
    assert repl.handle("beliefs") == ("belief  count(1)\npercept parcel(p1)\nbelief  seen(p1)")
    source = counter_file.read_text()
    counter_file.write_text(
        source.replace("percept parcel(atom)", "percept parcel(int), light")
        .replace(
            "belief  seen(atom), count(int)",
            "belief  seen(int), count(int), mode(atom)\nmode(slow)",
        )
        .replace(
            "    true                                            ~> wait\n",
            "    light & mode(slow) ~> wait\n    true ~> wait\n",
        )
    )
    out = repl.handle("reload")
    assert out.splitlines() == [
        f"reloaded {counter_file} at t=0.0",
        "dropped percept parcel(p1): argument 1 of parcel(p1), p1, is not of the declared type int",
        "dropped belief seen(p1): argument 1 of seen(p1), p1, is not of the declared type int",
        "kept 0 percepts and 1 belief",
        "restarted the tasks as declared: main = start",
        "not restarted: two = gate (start them again with start NAME=CALL)",
        "t=0.0: stop wait",
        "t=0.0: start wait",
        "actions: wait",
    ]
    # the kept belief, and the stated belief of a belief predicate the old program lacked
    assert repl.handle("beliefs") == "belief  mode(slow)\nbelief  count(1)"
    assert repl.handle("tasks").startswith("task main (running): start\n")
    assert "task two" not in repl.handle("tasks")
    assert repl.handle("+light") == "no action change\nactions: wait"  # the new percept
    assert "    light & mode(slow) ~> wait" in repl.handle("listing gate")  # the new source
    assert repl.handle("?- mode(M)") == "M = slow"
    completer = _completer(lambda: repl.program)
    doc = Document("?- mo", 5)
    assert [c.text for c in completer.get_completions(doc, CompleteEvent())] == ["mode"]


def test_reload_with_errors_keeps_the_old_program(counter_file):
    repl = Repl(load_program(counter_file))
    repl.handle("+count(3)")
    before = (repl.program, repl.agent, repl.handle("beliefs"))
    counter_file.write_text(counter_file.read_text().replace("~> ring", "~> rign"))
    assert repl.handle("reload").splitlines() == [
        f"{counter_file}:6:9: warning: action 'ring' is declared but never used",
        "    action  ring, wait",
        "            ^~~~",
        f"{counter_file}:9:56: error: undeclared action or procedure 'rign' (did you mean 'ring'?)",
        "        count(N) & N >= 3                               ~> rign",
        "                                                           ^~~~",
        "1 error: not reloaded; the old program runs on unchanged",
    ]
    assert (repl.program, repl.agent, repl.handle("beliefs")) == before
    assert repl.handle("actions") == "ring"
    counter_file.unlink()
    assert repl.handle("reload") == (
        f"error: cannot read {counter_file}: No such file or directory; "
        "the old program runs on unchanged"
    )


def test_reload_keeps_the_clock_and_drops_percepts(tmp_path):
    path = tmp_path / "patrol.tr"
    path.write_text((PROGRAMS / "patrol.tr").read_text())
    repl = Repl(load_program(path))
    repl.handle("+door_open")
    repl.handle("+alarm")
    repl.handle("run 5")
    assert repl.prompt() == "t=5.0> "
    path.write_text(
        path.read_text()
        .replace("percept alarm, door_open", "percept door_open")
        .replace("    alarm     ~> [(beep, stop_all) : 1, stop_all]", "")
    )
    assert repl.handle("reload").splitlines() == [
        f"reloaded {path} at t=5.0",
        f"{path}:6:32: warning: action 'beep' is declared but never used",
        "    action  move(num), turn(atom), beep, stop_all",
        "                                   ^~~~",
        f"{path}:6:38: warning: action 'stop_all' is declared but never used",
        "    action  move(num), turn(atom), beep, stop_all",
        "                                         ^~~~~~~~",
        "dropped percept alarm: alarm/0 is not a declared percept",
        "kept 1 percept and 0 beliefs",
        "restarted the tasks as declared: guard = patrol",
        "t=5.0: stop stop_all",
        "t=5.0: start turn(left)",
        "actions: turn(left)",
    ]
    assert repl.prompt() == "t=5.0> "
    assert repl.handle("step") == "t=7.0: stop turn(left), start move(1)\nactions: move(1)"


def test_reload_with_tasks_given_and_in_a_world():
    repl = Repl(load("fair.tr"), tasks=[("z", ("worker", "z"))])
    repl.handle("+job(z, right, right_table)")
    out = repl.handle("reload").splitlines()
    assert out[2] == "restarted the tasks given with --task: z = worker(z)"
    assert out[-1] == "actions: work(z, right, right_table)"
    world = Repl(load("towers.tr"), world="symbolic", scenario="two_small")
    assert world.handle("reload") == (
        "error: reload works without --world only: in a world session, "
        "quit and start trc repl again"
    )
    assert world.handle("help reload") == (
        "reload           (without --world only: in a world, quit and start again)"
    )
    assert world.handle("listing clear") == "82  clear(B) <= not on(_, B)"


def test_reload_drops_a_task_given_that_no_longer_fits(tmp_path):
    path = tmp_path / "fair.tr"
    path.write_text((PROGRAMS / "fair.tr").read_text())
    repl = Repl(load_program(path), tasks=[("z", ("worker", "z"))])
    repl.handle("+job(z, left, left_table)")
    path.write_text(path.read_text().replace("worker", "employee"))
    assert repl.handle("reload").splitlines() == [
        f"reloaded {path} at t=0.0",
        "dropped task z = worker(z): worker(z) is not a call of a procedure of the program",
        "kept 1 percept and 0 beliefs",
        "no task is declared: start one with start NAME=CALL",
        "t=0.0: stop work(z, left, left_table)",
        "actions: (none)",
    ]
    assert repl.handle("tasks").startswith("resources:")
    assert repl.handle("start z=employee(z)").startswith(
        "started z = employee(z)\nt=0.0: start work(z, left, left_table)"
    )


def test_the_docs_describe_every_command():
    docs = (PROGRAMS.parent / "docs" / "repl.md").read_text()
    table = docs[: docs.index("\n\n", docs.index("| command |"))]
    for command in HELP:  # (the world's commands in the table of a world session)
        if command not in ("?-", "+", "-", "move", "world"):
            assert f"`{command}" in table, command
    assert "| `move BLOCK PLACE` |" in docs and "| `world` |" in docs
    assert "| `reload` | not in a world session" in docs


def test_help_lists_the_new_commands(seeker):
    lines = seeker.handle("help").splitlines()
    assert lines[lines.index(HELP["world"]) + 1 : lines.index(HELP["world"]) + 3] == [
        "reload           read the program's file again: keep the clock, the percepts "
        "and beliefs that fit; restart the tasks",
        "listing [NAME]   a procedure's or relation's source lines; or all of them, "
        "with their arities",
    ]
    assert seeker.handle("help listing").startswith("listing [NAME]   ")
    assert {"reload", "listing"} <= set(COMMANDS)
    completer = _completer(load("seeker.tr"))
    assert [c.text for c in completer.get_completions(Document("lis", 3), CompleteEvent())] == [
        "listing"
    ]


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
    errors = [ln for ln in lines if "error: " in ln]
    assert errors == [
        "<query>:1:17: error: no space is allowed between 'garbage' and '(': write 'garbage(...)'",
        "error: argument 1 of see(nowhere), nowhere, is not of the declared type dir",
    ]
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


# ---------------------------------------------------------------- with a world


def test_world_session_on_a_pipe(capsys, monkeypatch, tmp_path):
    """The symbolic blocks world under towers.tr, driven through the real terminal loop."""
    out = drive(
        "towers.tr",
        [
            "?- on(c, X)",
            "why ab",
            "step",
            "?- holding(left, B)",
            "step",
            "why ab",
            "+on(a, b)",
            "-holding(left, c)",
            "move a b",
            "why ab",
            "move c b",
            "move zz left_table",
            "world",
            "kill cd",
            "start cd=build([c, d], right_table)",
            "this is garbage ((",
            "step x",
            "run",
            "step",
            "quit",
        ],
        capsys,
        monkeypatch,
        tmp_path,
        world="symbolic",
        scenario="two_small",
    )
    lines = out.splitlines()
    assert lines[1].startswith("symbolic world, scenario two_small: Two towers")
    assert "tasks: ab = build([a, b], left_table), cd = build([c, d], right_table)" in lines
    assert "t=0.0: world: left_table: [c,b]  shared_table: [a]  right_table: [d]" in lines
    assert "t=0.0: start pickup(left, c)" in lines
    assert "X = b" in lines  # the percepts come from the world
    # ab first clears b: c goes to the shared table (unpile, rule 6)
    assert any("unpile(b, left_table, [], [a, b]): rule 6 (line 283)" in ln for ln in lines)
    # the first step: the pickup runs for its second, and the program goes on
    i = lines.index("t=0.0: world: started pickup(left, c)")
    assert lines[i + 1 : i + 4] == [
        "t=1.0: world: done pickup(left, c)",
        "t=1.0: layout: left_table: [b]  shared_table: [a]  right_table: [d]  left holds c",
        "t=1.0: stop pickup(left, c), start putdown(left, shared_table)",
    ]
    assert "B = c" in lines
    # once c is lifted b is clear: ab has changed rule, it carries a onto b (the
    # left arm starts on it once it has put c down)
    assert "t=2.0: stop putdown(left, shared_table), start pickup(left, a)" in lines
    assert any(
        "carry(a, b, left_table, [a, b]): rule 1 (line 290) fired at t=1.0" in ln for ln in lines
    )
    percept_errors = [ln for ln in lines if "percepts come from the world" in ln]
    assert len(percept_errors) == 2 and percept_errors[0].startswith("error: on/2 is a percept")
    # the person's hand puts a on b: the program drops its pickup, ab's tower stands
    # and cd goes on with the right arm
    i = lines.index("t=2.0: person: moved a onto b")
    assert lines[i + 1 : i + 4] == [
        "t=2.0: layout: left_table: [a,b]  shared_table: [c]  right_table: [d]",
        "t=2.0: stop pickup(left, a), start pickup(right, c)",
        "actions: pickup(right, c)",
    ]
    assert any("build([a, b], left_table): rule 2 (line 233) fired at t=2.0" in ln for ln in lines)
    assert "error: cannot move c onto b: b is not clear (a is on it)" in lines
    assert "error: cannot move zz onto left_table: 'zz' is not a block name" in lines
    assert "goal not reached: [a, b] on left_table; [c, d] on right_table" in lines
    assert "killed cd" in lines and "started cd = build([c, d], right_table)" in lines
    assert "t=2.0: stop pickup(right, c)" in lines  # killing cd stopped its pickup
    errors = [ln for ln in lines if "error: " in ln]
    assert len(errors) == 6  # two percepts, two illegal moves, the garbage, step x
    assert errors[4] == (
        "<query>:1:17: error: no space is allowed between 'garbage' and '(': write 'garbage(...)'"
    )
    assert errors[5] == "error: step takes a whole number, not 'x'"
    # run: the scripted person knocks a off at t=4, the program repairs it
    assert any(ln.startswith("t=4.0: person: move a to right_table at 4") for ln in lines)
    assert "t=8.0: goal reached" in lines and "t=8.0: all is quiet" in lines
    assert lines[-2:] == [
        "t=8.0: nothing changes any more: move a block, or start a task",
        "actions: (none)",
    ]


def test_world_session_api():
    from robot.session import WorldSession

    said: list[str] = []
    session = WorldSession.open(load("towers.tr"), "symbolic", "two_small", person=False)
    assert session.backlog == ["t=0.0: start pickup(left, c)"]
    session.say = said.append
    assert session.describe().splitlines() == [
        "left_table: [c,b]  shared_table: [a]  right_table: [d]",
        "running: nothing",
    ]
    assert session.step(2) == 2 and session.time == 2.0
    assert session.agent.now == 2.0 and ("on", "c", "shared_table") in session.agent.store.percepts
    assert session.move("a", "right_table") == "t=2.0: person: moved a onto right_table"
    assert session.agent.store.percepts.get(("on", "a", "right_table")) is None  # not yet sensed
    session.sense()
    assert ("on", "a", "right_table") in session.agent.store.percepts
    calls = iter(range(3))
    assert not session.run(100, should_stop=lambda: next(calls, None) is None)
    assert session.time < 100 and session.updates == 5
    assert session.run(0.5) and session.time % 1 == 0.5  # stopped between two events
    assert session.run() and session.reached() and session.finished()
    assert said[-1].endswith("goal reached")
    assert session.step() == 0  # nothing changes any more
    with pytest.raises(ValueError, match="no world 'moon'"):
        WorldSession.open(load("towers.tr"), "moon", "two_small")


def test_world_run_stops_on_ctrl_c():
    """Ctrl-C during run stops the world between two steps, not in the middle of one."""
    import os
    import signal

    repl = Repl(load("towers.tr"), world="symbolic", scenario="paper_labcot")
    session = repl.session
    update = session._update
    count = 0

    def update_then_interrupt():
        nonlocal count
        count += 1
        if count == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return update()

    session._update = update_then_interrupt
    out = repl.handle("run 100")
    assert f"interrupted at t={session.time:.1f}" in out.splitlines()
    assert count == 3 and session.time < 100
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert repl.handle("step").endswith(f"actions: {repl.handle('actions')}")


def test_world_help_and_no_world(seeker, capsys):
    repl = Repl(load("towers.tr"), world="symbolic", scenario="two_small")
    assert "percepts come from the world" in repl.handle("help +")
    assert repl.handle("help move").startswith("move BLOCK PLACE")
    assert repl.handle("+lifted(a, [a, b])") == "no action change\nactions: pickup(left, c)"
    assert "belief  lifted(a, [a, b])" in repl.handle("beliefs lifted(_, _)")  # beliefs still work
    assert repl.handle("move a") == "error: move takes a block and a place: move a left_table"
    assert repl.handle("pause").startswith("paused at t=0.0 (the world moves")
    assert seeker.handle("move a b").startswith("error: move is the person's hand in a world")
    assert seeker.handle("world").startswith("error: no world")
    with create_pipe_input() as pipe, create_app_session(input=pipe, output=DummyOutput()):
        assert run_repl(load("seeker.tr"), args(scenario="two_small")) == 2
        assert run_repl(load("towers.tr"), args(world="symbolic", scenario="nowhere")) == 2
    out = capsys.readouterr().out
    assert "--scenario needs --world" in out
    assert "trc repl: cannot read scenario nowhere" in out


def test_pybullet_world_opens(capsys, monkeypatch, tmp_path):
    """The PyBullet robot under the REPL: it opens, steps and shows both layouts (~3 s)."""
    out = drive(
        "towers.tr",
        ["step 8", "world", "+on(a, b)", "move a right_table", "step", "quit"],
        capsys,
        monkeypatch,
        tmp_path,
        world="pybullet",
        scenario="two_small",
    )
    lines = out.splitlines()
    assert any(ln.startswith("pybullet world, scenario two_small") for ln in lines)
    assert "t=0.6: mind's eye: c seen by the left camera, created" in lines
    # c is seen on top of b, which no camera sees: the program is not told that c
    # stands on the table (it does not), and does not pick it up on that falsehood
    assert not any("start pickup(left, c)" in ln for ln in lines)
    assert any(ln.startswith("t=0.7: real world: left_table: [c,b]") for ln in lines)
    assert "mind's eye: left_table: -  shared_table: [a]  right_table: [d]" in lines
    assert any(ln.startswith("error: on/2 is a percept") for ln in lines)
    assert any(ln.startswith("t=0.7: person: moved a onto right_table") for ln in lines)
