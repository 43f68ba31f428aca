"""``trc graph``: the procedure call graph, as DOT and as Mermaid."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from trlang.graph import call_graph, to_dot, to_mermaid
from trlang.program import compile_source, load_program

ROOT = Path(__file__).resolve().parent.parent

SMALL = """\
type arm = {left, right}
type item = {cup, jug}
resource arm
percept free(arm), want(item), on(item, item)
action  hold(arm), idle
rel ready(item), clear(item), unused(item)

ready(X)  <= want(X) & clear(X)
clear(X)  <= not on(_, X)
unused(X) <= clear(X)

atomic proc grab(A: arm, X: item) {
    not want(X) ~> ()
    true        ~> hold(A)
}

proc serve(X: item) {
    ready(X) & free(A) ~> grab(A, X)
    not clear(X)       ~> serve(X) ++ start_task(helper, serve(X))
    forall(on(Y, X) => clear(Y)) ~> grab(left, X)
    true               ~> idle
}

task main = serve(cup)
"""

SMALL_DOT = """\
digraph "small" {
    rankdir=LR;
    node [fontname="Helvetica", fontsize=11];
    edge [fontname="Helvetica", fontsize=9];
    t1 [label="task main\\nserve(cup)", shape=ellipse, style=filled, fillcolor="#fff2cc"];
    p1 [label="atomic grab(A, X)\\nholds arm (A)", shape=box, style="rounded,bold,filled", \
fillcolor="#fde2e2", peripheries=2];
    p2 [label="serve(X)", shape=box, style=rounded];
    r1 [label="ready/1", shape=hexagon, style=dashed];
    r2 [label="clear/1", shape=hexagon, style=dashed];
    t1 -> p2;
    p2 -> p1 [label="rules 1, 3"];
    p2 -> p2 [label="rule 2"];
    p2 -> p2 [style=dotted, label="start_task, rule 2"];
    p2 -> r1 [style=dashed, color=gray40];
    p2 -> r2 [style=dashed, color=gray40];
    r1 -> r2 [style=dashed, color=gray40];
}
"""

SMALL_MERMAID = """\
flowchart LR
    t1(["task main<br/>serve(cup)"])
    p1[["atomic grab(A, X)<br/>holds arm (A)"]]
    p2["serve(X)"]
    r1{{"ready/1"}}
    r2{{"clear/1"}}
    t1 --> p2
    p2 -->|"rules 1, 3"| p1
    p2 -->|"rule 2"| p2
    p2 -.->|"start_task, rule 2"| p2
    p2 -.-> r1
    p2 -.-> r2
    r1 -.-> r2
    classDef task fill:#fff2cc,stroke:#b59f3b
    classDef atomic fill:#fde2e2,stroke:#b03a2e,stroke-width:2px
    classDef rel stroke-dasharray:4 3
    class t1 task
    class p1 atomic
    class r1,r2 rel
"""


def small(relations: str = "all"):
    program = compile_source(SMALL, "small.tr")
    assert program.tree is not None
    return call_graph(program.tree, program.symbols, program.tasks, relations, name="small")


def test_a_small_program_as_dot() -> None:
    assert to_dot(small()) == SMALL_DOT


def test_a_small_program_as_mermaid() -> None:
    assert to_mermaid(small()) == SMALL_MERMAID


def test_the_relations_can_be_left_out_or_kept_to_the_guards() -> None:
    guards = to_mermaid(small("guards"))
    assert "r1 -.-> r2" not in guards and "p2 -.-> r2" in guards
    none = to_mermaid(small("none"))
    assert "{{" not in none and "-.-> r" not in none
    assert 'p2 -.->|"start_task, rule 2"| p2' in none


def test_a_parameter_of_a_wider_type_may_bring_a_resource() -> None:
    """The resources of a call are those of its values, whatever the
    parameter's type: an `atom` or `term` parameter may bring an arm."""
    source = SMALL.replace("atomic proc grab(A: arm, X: item)", "atomic proc grab(A: arm, X: atom)")
    program = compile_source(source, "small.tr")
    assert program.tree is not None
    graph = call_graph(program.tree, program.symbols, program.tasks)
    assert graph.nodes[1].lines == ["atomic grab(A, X)", "holds arm (A, X)"]


def test_labels_are_escaped() -> None:
    source = (
        "percept p\naction go\n"
        "proc greet(X: atom) {\n    p ~> go\n    true ~> ()\n}\n"
        "task main = greet('say \"hi\" <b> #1')\n"
    )
    program = compile_source(source, "odd.tr")
    assert program.tree is not None
    graph = call_graph(program.tree, program.symbols, program.tasks)
    assert "greet('say \\\"hi\\\" <b> #1')" in to_dot(graph)
    assert "greet('say #quot;hi#quot; #lt;b#gt; #35;1')" in to_mermaid(graph)


def test_the_towers_graph() -> None:
    program = load_program(ROOT / "programs" / "towers.tr")
    assert program.tree is not None
    graph = call_graph(program.tree, program.symbols, program.tasks, name="towers")
    by_id = {n.id: n for n in graph.nodes}
    labels = {n.lines[0]: n for n in graph.nodes}
    procs = [n.lines[0] for n in graph.nodes if n.kind in ("proc", "atomic")]
    assert procs == [
        "build(Bs, T)",
        "atomic hire(A, H)",
        "put(B, S, T, Bs)",
        "unpile(Y, T, Seen, Bs)",
        "carry(B, S, T, Bs)",
        "move(A, X, P, F, D, Bs)",
        "atomic pick_up(A, X, F, Bs)",
        "courier(A)",
        "deliver(A, X, P)",
        "atomic put_down(A, X, P, D)",
    ]
    # the two tasks are the roots, and call build
    tasks = [n for n in graph.nodes if n.kind == "task"]
    assert [t.lines for t in tasks] == [
        ["task lab", "build([l, a, b], right_table)"],
        ["task cot", "build([c, o, t], left_table)"],
    ]
    targets = {e.src: set() for e in graph.edges}
    for e in graph.edges:
        targets[e.src].add(by_id[e.dst].lines[0])
    assert all(targets[t.id] == {"build(Bs, T)"} for t in tasks)
    assert not any(by_id[e.dst].kind == "task" for e in graph.edges)
    # each phase of a move holds its arm and one table (a place may be a table)
    assert labels["atomic pick_up(A, X, F, Bs)"].lines[1] == "holds arm (A), table (F)"
    assert labels["atomic put_down(A, X, P, D)"].lines[1] == "holds arm (A), table (P, D)"
    assert labels["atomic hire(A, H)"].lines[1] == "holds arm (A)"  # H names a task
    # the calls, by rule, and the couriers started by hire
    calls = {
        (by_id[e.src].lines[0].split("(")[0], by_id[e.dst].lines[0].split("(")[0]): e.label
        for e in graph.edges
        if e.kind in ("call", "start")
    }
    assert calls == {
        ("build", "atomic hire"): "rule 1",
        ("build", "unpile"): "rule 4",
        ("build", "move"): "rules 5, 6",
        ("build", "put"): "rule 7",
        ("atomic hire", "courier"): "start_task, rule 2",
        ("put", "unpile"): "rules 2, 3",
        ("put", "carry"): "rule 4",
        ("unpile", "unpile"): "rules 2, 3",
        ("unpile", "move"): "rules 5, 6",
        ("carry", "move"): "rules 1, 2",
        ("move", "atomic pick_up"): "rule 3",
        ("courier", "deliver"): "rule 1",
        ("courier", "atomic put_down"): "rule 2",
        ("courier", "atomic pick_up"): "rules 4, 5, 6, 8, 9, 10",  # its moves while idle
        ("deliver", "atomic put_down"): "rules 1, 4",
    }
    # relations: those the guards use, and those these call
    used = {by_id[e.dst].lines[0] for e in graph.edges if e.src == labels["carry(B, S, T, Bs)"].id}
    assert used == {"move(A, X, P, F, D, Bs)", "table_of/2", "arm_for/5"}
    arm_for = labels["arm_for/5"].id
    assert {by_id[e.dst].lines[0] for e in graph.edges if e.src == arm_for} == {
        "reaches/2",
        "home/2",
        "wanted/2",  # another tower needs that arm next
        "side_work/1",  # that arm has work on its own table
    }
    # both renderings name every node and edge
    dot, mermaid = to_dot(graph), to_mermaid(graph)
    for n in graph.nodes:
        assert re.search(rf"^    {n.id} \[label=", dot, re.M)
        assert re.search(rf"^    {n.id}[\[({{]", mermaid, re.M)
    assert dot.count(" -> ") == len(graph.edges)
    assert mermaid.count("-->") + mermaid.count("-.->") == len(graph.edges)


def trc(*args: str):
    return subprocess.run(
        [sys.executable, "-m", "trlang.cli", *args], capture_output=True, text=True, cwd=ROOT
    )


def test_trc_graph_writes_dot_or_mermaid(tmp_path: Path) -> None:
    (tmp_path / "small.tr").write_text(SMALL)
    result = trc("graph", str(tmp_path / "small.tr"))
    assert (result.returncode, result.stdout) == (0, SMALL_DOT), result.stderr
    out = tmp_path / "small.mmd"
    result = trc("graph", str(tmp_path / "small.tr"), "--format", "mermaid", "-o", str(out))
    assert (result.returncode, result.stdout) == (0, ""), result.stderr
    assert out.read_text() == SMALL_MERMAID


def test_trc_graph_of_a_program_with_errors_fails(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tr"
    bad.write_text("proc p {\n    q ~> ()\n}\n")
    result = trc("graph", str(bad))
    assert result.returncode == 1
    assert f"{bad}:2:5: error:" in result.stderr
    assert result.stdout == ""


def test_the_readme_shows_the_towers_graph() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    program = load_program(ROOT / "programs" / "towers.tr")
    assert program.tree is not None
    graph = call_graph(program.tree, program.symbols, program.tasks, "guards", name="towers")
    assert f"```mermaid\n{to_mermaid(graph)}```" in readme
