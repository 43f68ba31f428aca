"""The public API as docs/api.md shows it: its example runs and asserts what it says."""

import re
from pathlib import Path

import pytest

import trlang

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def test_the_example_of_docs_api_runs(capsys) -> None:
    (example,) = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    exec(compile(example, str(DOC), "exec"), {})  # noqa: S102 - the documentation's own code
    printed = capsys.readouterr().out.splitlines()
    # (what its comments say it prints)
    shown = re.findall(r"print\(.*?\)\s+# (.*)", example)
    assert shown and all(line in printed for line in shown), printed


def test_load_takes_a_file_or_a_text_and_tasks_as_text_or_terms(tmp_path) -> None:
    path = tmp_path / "p.tr"
    path.write_text("percept see(atom)\naction go(atom)\nproc p(X: atom) { true ~> go(X) }\n")
    for agent in (
        trlang.load(path, tasks={"a": "p(x)"}),
        trlang.load(source=path.read_text(), tasks=[("a", ("p", "x"))], engine="reference"),
    ):
        assert [o.start for o in agent.sense(0.0, [])] == [["go(x)"]]
    with pytest.raises(trlang.TermSyntaxError):
        trlang.load(path, tasks={"a": "q(x)"})
    with pytest.raises(trlang.CompileError) as error:
        trlang.load(source="proc p { true ~> nothing }")
    assert str(error.value).startswith("<source>:1:")
    with pytest.raises(TypeError):
        trlang.load()


def test_sense_refuses_what_the_protocol_refuses_and_applies_nothing() -> None:
    agent = trlang.load(
        source="type d = {a}\npercept s(d)\naction go\nproc p { s(a) ~> go\n true ~> () }\ntask t = p\n"
    )
    agent.sense(0.0, [])
    with pytest.raises(trlang.PerceptError) as error:
        agent.sense(1.0, add=["s(a)", "s(b)", ("s", 1), "t(a)", "s(a"])
    assert len(error.value.problems) == 4
    assert agent.store.all_facts() == [] and agent.actions == ()
    assert agent.now == 0.0  # (not even the clock moved)
    assert agent.sense(2.0, add=["s(a)"])[0].start == ["go"]
    with pytest.raises(ValueError):
        agent.sense(1.0, [])  # (before the clock)
