"""The golden cases: each program in programs/ with a percept script beside it.

``python -m tests.golden_cases --write`` regenerates tests/golden/; read the
diff before committing it (a golden file is a reviewed expectation, not a
recording)."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

from trlang.program import load_program
from trlang.runtime.agent import Agent
from trlang.runtime.protocol import run_protocol
from trlang.runtime.trace import Trace

ROOT = Path(__file__).resolve().parent.parent
PROGRAMS = ROOT / "programs"
GOLDEN = ROOT / "tests" / "golden"


def cases() -> list[str]:
    """Each percept script ``programs/NAME.jsonl`` or ``programs/NAME.VARIANT.jsonl``
    beside a program ``programs/NAME.tr``."""
    return sorted(p.stem for p in PROGRAMS.glob("*.jsonl") if _program_of(p.stem).exists())


def _program_of(case: str) -> Path:
    return PROGRAMS / f"{case.split('.')[0]}.tr"


def run_case(name: str, engine: str = "fast") -> tuple[str, str, str]:
    """(action lines, trace lines, stderr) of a case, as text."""
    program = load_program(_program_of(name))
    trace = Trace(keep=True)
    errors: list[str] = []
    agent = Agent(program, trace=trace, on_report=lambda r: errors.append(str(r)), engine=engine)
    out = io.StringIO()
    script = PROGRAMS / f"{name}.jsonl"
    with script.open(encoding="utf-8") as lines:
        run_protocol(agent, lines, out, errors.append, f"programs/{name}.jsonl")
    trace_text = "".join(json.dumps(e) + "\n" for e in trace.events)
    return out.getvalue(), trace_text, "".join(e + "\n" for e in errors)


def write_all() -> None:
    GOLDEN.mkdir(exist_ok=True)
    for name in cases():
        actions, trace, errors = run_case(name)
        (GOLDEN / f"{name}.actions.jsonl").write_text(actions, encoding="utf-8")
        (GOLDEN / f"{name}.trace.jsonl").write_text(trace, encoding="utf-8")
        (GOLDEN / f"{name}.stderr.txt").write_text(errors, encoding="utf-8")
        print(f"wrote golden files for {name}")


if __name__ == "__main__":
    if "--write" in sys.argv:
        write_all()
    else:
        print("\n".join(cases()))
