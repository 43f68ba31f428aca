"""TR against py_trees end to end, through the agent protocol (issue 9).

    python -m bench.bench_protocol          # about a minute

Whole processes: ``trc run PROGRAM --percepts FILE`` against
``python -m bench.pytrees_agent KIND N --percepts FILE`` (bench/pytrees_agent.py),
both reading the same JSON lines (one state change a line, recorded from the
lockstep run of bench/bench_pytrees.py) and writing action lines. Their
outputs must match line by line (time, start, stop, actions; the ``cycle``
numbering may differ).

Each side runs on a script of L lines and of 2L lines (the first L the same);
the per-line cost is the difference divided by L, so process startup (the
interpreter, imports, compiling the program or building the tree) cancels
out. Startup is also shown: a run on an empty script. The times are CPU
time (user + system) of the child process, from ``wait4``, which other load
on the machine inflates far less than wall time (also shown). Each time is
the best of ``--repeat`` runs. The programs are bench/programs/seeker20.tr and
bench/programs/tower10.tr.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.bench_pytrees import SOURCES, lockstep, program_path
from trlang.program import load_program
from trlang.terms import format_term

ROOT = Path(__file__).resolve().parent.parent

#: (behaviour, size, L): the scripts have L and 2L lines after the snapshot
#: (kind, size, L): long enough that a line's cost is not lost in the noise of
#: a process's startup (at L = 1,500 a tower run was 30 ms of work against a
#: startup of 250 ms, and two runs gave 2.8x and 17x)
CASES = [("seeker", 20, 16000), ("tower", 10, 6000)]


def trc_command() -> list[str]:
    beside = Path(sys.executable).parent / "trc"  # the entry point, without a shim
    if beside.exists():
        return [str(beside)]
    found = shutil.which("trc")
    if found is None:
        raise SystemExit("bench_protocol: trc is not installed (pip install -e .)")
    return [found]


def script_lines(initial, updates) -> list[str]:
    lines = [json.dumps({"time": 0.0, "percepts": [format_term(f) for f in initial]})]
    for i, (add, remove) in enumerate(updates, start=1):
        line = {"time": float(i)}
        if add:
            line["add"] = [format_term(f) for f in add]
        if remove:
            line["remove"] = [format_term(f) for f in remove]
        lines.append(json.dumps(line))
    return lines


def run_once(cmd: list[str], out_path: Path) -> tuple[float, float, str]:
    """Run ``cmd`` with its output to a file: (CPU seconds, wall seconds, output).
    CPU time (user + system, from ``wait4``) is the figure that counts: other
    processes on the machine inflate wall time, not CPU time."""
    err_path = out_path.with_suffix(".err")
    with open(out_path, "w", encoding="utf-8") as out, open(err_path, "w") as err:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        errors = err_path.read_text(encoding="utf-8", errors="replace")
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{errors}")
    return usage.ru_utime + usage.ru_stime, wall, out_path.read_text(encoding="utf-8")


def comparable(stdout: str) -> list[tuple]:
    out = []
    for line in stdout.splitlines():
        r = json.loads(line)
        out.append((r["time"], r["start"], r["stop"], r["actions"]))
    return out


def measure(kind: str, n: int, length: int, repeat: int, tmp: Path) -> dict:
    path = program_path(kind, n)
    if path.read_text(encoding="utf-8") != SOURCES[kind](n):
        raise SystemExit(f"{path} is stale: python -m bench.bench_pytrees --write-programs")
    program = load_program(path)
    initial, updates, _ = lockstep(kind, n, 2 * length, seed=1, program=program)
    lines = script_lines(initial, updates)
    files = {}
    for label, count in (("empty", 0), ("L", length + 1), ("2L", 2 * length + 1)):
        f = tmp / f"{kind}{n}.{label}.jsonl"
        f.write_text("".join(line + "\n" for line in lines[:count]), encoding="utf-8")
        files[label] = f
    sides = {
        "tr": lambda f: [*trc_command(), "run", str(path), "--percepts", str(f)],
        "bt": lambda f: [
            sys.executable,
            "-m",
            "bench.pytrees_agent",
            kind,
            str(n),
            "--percepts",
            str(f),
        ],
    }
    cpu: dict[tuple[str, str], float] = {}
    wall: dict[tuple[str, str], float] = {}
    outputs: dict[tuple[str, str], str] = {}
    for _ in range(repeat):
        for side, cmd in sides.items():
            for label, f in files.items():
                key = (side, label)
                c, w, outputs[key] = run_once(cmd(f), tmp / f"out.{side}.{label}")
                cpu[key] = min(cpu.get(key, float("inf")), c)
                wall[key] = min(wall.get(key, float("inf")), w)
    for label in ("L", "2L"):
        tr_lines, bt_lines = comparable(outputs[("tr", label)]), comparable(outputs[("bt", label)])
        if tr_lines != bt_lines:
            first = next(
                (i for i, (a, b) in enumerate(zip(tr_lines, bt_lines, strict=False)) if a != b),
                min(len(tr_lines), len(bt_lines)),
            )
            raise AssertionError(
                f"{kind} {n} ({label}): the outputs differ at action line {first + 1} "
                f"(trc wrote {len(tr_lines)} lines, pytrees_agent {len(bt_lines)})"
            )
    result = {
        "kind": kind,
        "n": n,
        "L": length,
        "out_lines": len(comparable(outputs[("tr", "2L")])),
    }
    for side in sides:
        result[f"{side}_line"] = (cpu[(side, "2L")] - cpu[(side, "L")]) / length
        result[f"{side}_wall_line"] = (wall[(side, "2L")] - wall[(side, "L")]) / length
        result[f"{side}_startup"] = cpu[(side, "empty")]
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_protocol", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--repeat", type=int, default=3, help="runs per script and side; the best counts"
    )
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the script lengths")
    args = ap.parse_args(argv)
    print(
        f"{'behaviour':<9} {'size':>4} {'L':>6} {'out lines':>9} "
        f"{'py_trees us/line':>16} {'trc us/line':>11} {'ratio':>6} "
        f"{'(wall: py_trees':>15} {'trc':>6} {'ratio)':>6} "
        f"{'startup py_trees s':>18} {'trc s':>6}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for kind, n, length in CASES:
            r = measure(kind, n, max(100, int(length * args.scale)), args.repeat, Path(tmp))
            print(
                f"{kind:<9} {n:>4} {r['L']:>6} {r['out_lines']:>9} {r['bt_line'] * 1e6:>16.1f} "
                f"{r['tr_line'] * 1e6:>11.1f} {r['bt_line'] / r['tr_line']:>5.1f}x "
                f"{r['bt_wall_line'] * 1e6:>15.1f} {r['tr_wall_line'] * 1e6:>6.1f} "
                f"{r['bt_wall_line'] / r['tr_wall_line']:>5.1f}x "
                f"{r['bt_startup']:>18.3f} {r['tr_startup']:>6.3f}",
                flush=True,
            )
    print(
        "(CPU time of whole processes, user + system; per line: (2L-line run - L-line run) / L;\n"
        " startup: a run on an empty script; ratio = py_trees / trc; outputs identical line by line)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
