"""The hierarchy across processes over Zenoh (docs/distributed.md): the same
moves as in process, ``trc node`` joining from "another machine", the agent
protocol over Zenoh, and faults (a node killed or frozen mid-run).

Runs that fork their nodes happen in a fresh process (``tests.distributed_driver``
or ``trc`` itself): a process must not fork once Zenoh's threads run, and this
one opens a Zenoh session for the agent protocol's test. Every test checks
that no node process is left behind.
"""

from __future__ import annotations

import json
import os
import random
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.test_cli import trc as cli_trc
from trlang.cli import main

ROOT = Path(__file__).resolve().parent.parent
TOWERS = "programs/towers.tr"
SCENARIO = ["--world", "symbolic", "--scenario", "paper_labcot"]


def trc(*args: str, timeout: float = 90) -> subprocess.CompletedProcess:
    return cli_trc(*args, timeout=timeout)


def driver(*args: str) -> tuple[dict, str]:
    done = subprocess.run(
        [sys.executable, "-m", "tests.distributed_driver", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1]), done.stderr


def assert_gone(pids: list[int]) -> None:
    assert pids, "the run started no node process"
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def free_endpoint() -> str:
    return f"tcp/127.0.0.1:{random.Random().randrange(20000, 60000)}"


@pytest.fixture
def in_process_summary(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> str:
    """The summary of the run in one process; its trace in ``tmp_path/alone.jsonl``."""
    trace = str(tmp_path / "alone.jsonl")
    assert main(["run", TOWERS, *SCENARIO, "--quiet", "--trace", trace]) == 0
    out = capsys.readouterr().out
    assert "goal REACHED" in out
    return out


# ---------------------------------------------------------------- the same run


def test_lockstep_run_makes_the_in_process_moves_and_drops_bad_messages() -> None:
    data, err = driver("compare", "paper_labcot")
    ran, alone = data["distributed"], data["in_process"]
    # Every world event (each action started and done, the person's edits) at
    # the same simulated instant, the same number of updates and program cycles.
    assert ran == alone
    assert alone["moves"] > 0 and any(kind == "person" for _, kind, _ in alone["events"])
    # Garbage on the world's input was reported and dropped, and the run went on.
    key = "trlang/default/tr/task_parameters/world"
    assert f"node 'world': dropped an undecodable message on {key}: not UTF-8" in err
    assert "item 'on(a' does not parse" in err
    assert_gone(data["pids"])


@pytest.mark.slow  # (the run itself is test_lockstep_run_makes_the_in_process_moves...)
def test_trc_run_distributed_prints_the_in_process_summary(in_process_summary: str) -> None:
    done = trc("run", TOWERS, *SCENARIO, "--quiet", "--distributed")
    assert done.returncode == 0, done.stderr
    assert done.stdout == in_process_summary


def test_trc_node_joins_a_coordinator_that_waits_for_it(
    in_process_summary: str, tmp_path: Path
) -> None:
    """The two-machine layout of docs/distributed.md, on the loopback; the TR
    node writes the program's trace where it runs."""
    endpoint = free_endpoint()
    trace = tmp_path / "apart.jsonl"
    common = ["--run", "twobox"]
    coordinator = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "run", TOWERS, *SCENARIO, "--quiet"]
        + ["--distributed", "--remote", "tr", "--listen", endpoint, *common],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    node = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "node", "tr", TOWERS, *SCENARIO]
        + ["--connect", endpoint, "--trace", str(trace), *common],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = coordinator.communicate(timeout=90)
        node_out, node_err = node.communicate(timeout=30)
    finally:
        for p in (coordinator, node):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert coordinator.returncode == 0, err
    assert node.returncode == 0, node_err
    assert out == in_process_summary
    alone = (tmp_path / "alone.jsonl").read_text()
    assert alone.count("\n") > 10 and trace.read_text() == alone


@pytest.mark.slow
def test_a_node_of_another_hierarchy_is_refused() -> None:
    endpoint = free_endpoint()
    coordinator = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "run", TOWERS, *SCENARIO, "--quiet"]
        + ["--distributed", "--remote", "tr", "--listen", endpoint],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    other = ["--world", "symbolic", "--scenario", "two_small"]  # (not the coordinator's)
    node = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "node", "tr", TOWERS, *other, "--connect", endpoint],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _, err = coordinator.communicate(timeout=90)
        node.communicate(timeout=30)
    finally:
        for p in (coordinator, node):
            if p.poll() is None:
                p.kill()
                p.wait()
    assert coordinator.returncode == 4
    assert "trc run: node 'tr' runs another hierarchy" in err
    assert node.returncode == 1


# ---------------------------------------------------------------- faults


def test_a_node_killed_mid_run_is_reported_by_name_at_once() -> None:
    data, err = driver("fault", "kill", "world", "5")
    assert data["nodes"] == ["world"]
    assert "node 'world' died" in data["fault"] and "during update 6" in data["fault"]
    # The lockstep clock cannot pass a dead node: reported at the time it died.
    assert data["step"] == 5
    assert data["time"] - data["clock_at_fault"] <= 1.0
    assert data["wall_to_report"] < 5.0  # (seen through Zenoh liveliness, not a timeout)
    assert "node 'tr': stopped, as the coordinator aborted the run" in err
    assert_gone(data["pids"])


def test_a_frozen_node_is_told_from_the_one_waiting_for_it() -> None:
    data, _ = driver("fault", "stop", "tr", "4")
    # The world waits for the program's actions; the program does not answer.
    assert data["nodes"] == ["tr"]
    assert "node 'tr' stopped answering during update 5" in data["fault"]
    assert "it does not answer at all" in data["fault"]
    assert data["time"] - data["clock_at_fault"] <= 1.0
    assert_gone(data["pids"])


def test_free_running_a_killed_node_is_reported_within_two_seconds() -> None:
    data, _ = driver("fault", "kill", "tr", "3", "free")
    assert data["nodes"] == ["tr"]
    # (whichever the coordinator notices first: the Zenoh session vanishing, or
    # the process it started exiting)
    assert re.search(r"node 'tr' (died|exited with status -9)", data["fault"]), data["fault"]
    assert data["wall_to_report"] <= 2.0
    assert_gone(data["pids"])


@pytest.mark.slow
def test_trc_run_exits_4_naming_a_node_killed_mid_run() -> None:
    run = subprocess.Popen(
        [sys.executable, "-m", "trlang.cli", "run", TOWERS, *SCENARIO, "--quiet"]
        + ["--distributed", "--free-running", "--speed", "1"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        nodes: list[str] = []
        while len(nodes) < 2:  # (the world and the TR node, forked by trc run)
            assert time.monotonic() < deadline and run.poll() is None
            time.sleep(0.1)
            pgrep = subprocess.run(["pgrep", "-P", str(run.pid)], capture_output=True, text=True)
            nodes = pgrep.stdout.split()
        time.sleep(2.0)  # (well into the run: 18 s of simulated time at one a second)
        os.kill(int(nodes[0]), 9)  # (the world or the TR node: the message says which)
        _, err = run.communicate(timeout=30)
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    assert run.returncode == 4, err
    assert re.search(r"trc run: node '(world|tr)' died \(its Zenoh session vanished\)", err)
    assert_gone([int(n) for n in nodes])


@pytest.mark.slow
def test_free_running_a_frozen_node_is_reported_within_two_seconds() -> None:
    data, _ = driver("fault", "stop", "tr", "5", "free")
    assert data["nodes"] == ["tr"]
    assert "stopped answering" in data["fault"]
    assert data["wall_to_report"] <= 2.0
    assert_gone(data["pids"])


@pytest.mark.slow
def test_free_running_reaches_the_goal() -> None:
    done = trc("run", TOWERS, *SCENARIO, "--quiet", "--distributed", "--free-running")
    assert done.returncode == 0, done.stderr
    assert "goal REACHED" in done.stdout
    assert "final: left_table: [c,o,t]  shared_table: -  right_table: [l,a,b]" in done.stdout


def test_a_node_whose_plan_fails_is_reported_with_why() -> None:
    data, err = driver("failing")
    assert data["nodes"] == ["world"]
    assert (
        "node 'world' failed: sensing function world -> top: nan is not a ground term"
        in (data["fault"])
    )
    assert "Traceback" not in err
    assert_gone(data["pids"])


# ---------------------------------------------------------------- the wire


def test_terms_cross_the_wire_unchanged_and_in_one_order() -> None:
    from trlang.distributed.wire import decode_items, encode_items
    from trlang.terms import String, make_list, parse_term

    terms = [
        parse_term("on(a, left_table)"),
        ("$clock", 0.1 + 0.2),
        ("f", -3, 2.5e-10, String('say "hi"'), make_list(["a", 10**30])),
        "it's",
    ]
    sent = encode_items(7, terms, "here")
    assert sent == encode_items(7, reversed(terms), "here")  # (sorted: the same bytes)
    assert decode_items(sent) == (7, frozenset(terms))


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"\xff", "not UTF-8"),
        (b"{oops", "not JSON"),
        (b"[1, 2]", "not a JSON object"),
        (b'{"step": "7", "items": []}', 'expected {"step": INT, "items": [TERM, ...]}'),
        (b'{"step": 7, "items": [3]}', "an item must be a term's text, not 3"),
        (b'{"step": 7, "items": ["on(a"]}', "item 'on(a' does not parse"),
    ],
)
def test_a_message_that_does_not_decode_says_why(payload: bytes, why: str) -> None:
    from trlang.distributed.wire import WireError, decode_items

    with pytest.raises(WireError, match=re.escape(why)):
        decode_items(payload)


def test_only_ground_terms_can_be_sent() -> None:
    from trlang.distributed.wire import WireError, encode_items
    from trlang.terms import Var

    for bad in (object(), Var("X"), ("f", float("inf")), ()):
        with pytest.raises(WireError, match="phi of world -> tr: .* is not a ground term"):
            encode_items(0, [bad], "phi of world -> tr")


# ---------------------------------------------------------------- bad options


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", TOWERS, "--distributed"], "--distributed runs a world's hierarchy: give --world"),
        (
            ["run", TOWERS, "--world", "pybullet", "--scenario", "nowhere", "--distributed"],
            "cannot read scenario nowhere",
        ),
        (["run", TOWERS, *SCENARIO, "--distributed", "--remote", "arm"], "no node 'arm'"),
        (["run", TOWERS, *SCENARIO, "--distributed", "--zenoh", "k"], "not both"),
        (["run", TOWERS, "--zenoh", "a/*/b"], "a key to publish on has no wildcards"),
        (["run", TOWERS, "--zenoh", "a//b"], "is not a Zenoh key"),
        (["run", TOWERS, *SCENARIO, "--distributed", "--run", "a/b"], "one Zenoh key chunk"),
        (["node", "arm", TOWERS, *SCENARIO], "no node named 'arm'"),
    ],
)
def test_bad_distribution_options_are_errors_not_tracebacks(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


# ---------------------------------------------------------------- the agent protocol over Zenoh


def test_the_agent_protocol_over_zenoh_is_the_protocol_over_lines() -> None:
    from trlang.distributed.session import Inbox, has_subscriber, open_session

    program, lines_file = "programs/seeker.tr", "programs/seeker.bad_input.jsonl"
    by_lines = trc("run", program, "--percepts", lines_file, "--ack")
    expected = by_lines.stdout.splitlines()
    lines = (ROOT / lines_file).read_text().splitlines()
    endpoint = free_endpoint()
    session = open_session([endpoint])
    agent = None
    try:
        inbox = Inbox()
        inbox.subscribe(session, "lab/seeker/actions")
        percepts = session.declare_publisher("lab/seeker/percepts")
        agent = subprocess.Popen(
            [sys.executable, "-m", "trlang.cli", "run", program]
            + ["--zenoh", "lab/seeker", "--ack", "--connect", endpoint],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 60
        while not has_subscriber(percepts):
            assert time.monotonic() < deadline and agent.poll() is None, "the agent never joined"
            time.sleep(0.02)
        got: list[str] = []
        for number, line in enumerate(lines, start=1):  # each once the last is acknowledged
            percepts.put(line)
            while not got or got[-1] != json.dumps({"ack": number}):
                received = inbox.get(timeout=30)
                assert received is not None, f"no answer to {line!r}"
                got.append(received.payload.decode())
        percepts.delete()
        _, err = agent.communicate(timeout=30)
    finally:
        if agent is not None and agent.poll() is None:
            agent.kill()
            agent.wait()
        session.close()
    assert agent.returncode == 0, err
    assert got == expected
    # The bad lines were reported as on stdin, named by their key and number.
    assert "lab/seeker/percepts:2: error: not a JSON object" in err
    assert err.count("error:") == by_lines.stderr.count("error:") > 0


# ---------------------------------------------------------------- the PyBullet robot


def _pybullet_runs(tmp_path: Path, *options: str) -> tuple[str, str, str, str]:
    """``trc run`` of the towers on the robot in one process and with
    ``--distributed`` (five processes): each summary less its wall-time line,
    each trace."""
    out = []
    for mode, extra in (("alone", []), ("apart", ["--distributed"])):
        trace = tmp_path / f"{mode}.jsonl"
        done = trc(
            "run", TOWERS, "--world", "pybullet", "--scenario", "two_small", "--quiet",
            "--trace", str(trace), *options, *extra, timeout=600,
        )  # fmt: skip
        assert done.returncode in (0, 1), done.stderr
        summary = [line for line in done.stdout.splitlines() if "wall " not in line]
        out += ["\n".join(summary), trace.read_text(encoding="utf-8")]
    return out[0], out[1], out[2], out[3]


def test_the_robot_distributed_starts_as_in_one_process(tmp_path: Path) -> None:
    """The first 3 s of the robot's run, each node in its own process:
    the world's frames (joints, colour and depth images), the commands, the
    reports and goals cross as ``robot.pybullet_distributed.WIRE`` carries
    them, and the program sees what it sees in one process, at the same
    instants (its trace, to the byte)."""
    alone, alone_trace, apart, apart_trace = _pybullet_runs(tmp_path, "--time-limit", "3")
    assert "goal NOT reached at 2.70 s simulated" in alone and "hierarchy updates" in alone
    assert apart == alone
    assert apart_trace == alone_trace and '"event": "fired"' in alone_trace


@pytest.mark.slow
def test_the_robot_distributed_makes_the_moves_it_makes_in_one_process(tmp_path: Path) -> None:
    alone, alone_trace, apart, apart_trace = _pybullet_runs(tmp_path)
    assert "goal REACHED" in alone and " 3 moves (4 pickups)" in alone
    assert apart == alone
    assert apart_trace == alone_trace


def test_a_stalled_run_apart_ends_as_it_does_in_one_process() -> None:
    """A task for a block that is not there: the symbolic run stalls; across
    processes the coordinator's stall watch and stop rule end it at the same
    update, with the same ``stalled:`` line (each task's state, from the TR
    node's final word) and exit 1."""
    args = [
        "run", TOWERS, "--world", "symbolic", "--scenario", "two_small", "--quiet",
        "--task", "aq=build([a, q], left_table)", "--task", "cd=build([c, d], right_table)",
    ]  # fmt: skip
    alone, apart = trc(*args), trc(*args, "--distributed")
    assert alone.returncode == apart.returncode == 1, apart.stderr
    assert apart.stdout == alone.stdout
    last = alone.stdout.strip().splitlines()[-1]
    # (at 4 s the person takes a to the right table; its courier brings it back by 6 s)
    assert last.startswith("stalled: at 6.00 s nothing can change any more, without the goal: ")
    assert "aq rests in carry(q, left_table, left_table, [a, q])" in last
