"""Does checking and compiling a program cost time linear in its size? (issue 25)

    python -m bench.bench_compile_size              # 10 KB, 100 KB, 1 MB
    python -m bench.bench_compile_size --sizes 10000 100000 --repeat 3
    python -m bench.bench_compile_size --trc        # also time `trc check` as a process

The programs are ``programs/towers.tr`` with its procedures repeated, each
copy's procedures renamed (``build_1``, ``put_1``, ... calling each other),
until the text is about the size asked for. Each stage is timed on its own,
the best of ``--repeat`` runs:

- *parse*: ``parse_program``, the text to a syntax tree;
- *check*: ``checker.check`` of that tree;
- *compile*: ``compile_source``, the whole front end (parse, check, compile),
  what ``trc check`` and ``trc run`` do before anything runs;
- *fast*: the fast engine's compilation of the program (``trlang.fast.accelerate``,
  done when the first fast agent is made);
- *trc check*: the whole process, with ``--trc`` (its startup included).

Each is shown in seconds and in microseconds per byte of program; the cost
grows linearly when the µs per byte stays flat from one size to the next
(the last column: the compile stage's µs per byte against the smallest
program's).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from trlang.checker import check
from trlang.grammar.parser import parse_program
from trlang.limits import ensure_recursion_limit
from trlang.program import compile_source

TOWERS = Path(__file__).resolve().parent.parent / "programs" / "towers.tr"
#: the procedures of towers.tr, renamed in each copy
PROCS = ("build", "put", "unpile", "carry", "move", "pick_up", "courier", "deliver", "put_down")
MARK = "# -------------------------------------------------------------- procedures"


def program_of_size(size: int) -> str:
    """towers.tr with its procedures repeated, renamed, to about ``size`` bytes."""
    text = TOWERS.read_text(encoding="utf-8")
    head, _, rest = text.partition(MARK)
    procs, _, tasks = rest.partition("# The paper's demonstration")
    tasks = "# The paper's demonstration" + tasks
    parts = [head, MARK, procs]
    copy = 0
    total = sum(len(p.encode("utf-8")) for p in parts) + len(tasks.encode("utf-8"))
    pattern = re.compile(r"\b(" + "|".join(PROCS) + r")\(")
    while total < size:
        copy += 1
        renamed = pattern.sub(lambda m, k=copy: f"{m.group(1)}_{k}(", procs)
        parts.append(renamed)
        total += len(renamed.encode("utf-8"))
    parts.append(tasks)
    return "".join(parts)


def best(run: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def trc_command() -> list[str]:
    beside = Path(sys.executable).parent / "trc"
    if beside.exists():
        return [str(beside)]
    found = shutil.which("trc")
    return [found] if found else [sys.executable, "-m", "trlang.cli"]


def measure(size: int, repeat: int, with_trc: bool) -> dict[str, float]:
    from trlang.fast import accelerate

    source = program_of_size(size)
    n = len(source.encode("utf-8"))
    figures: dict[str, float] = {"bytes": n}
    tree = parse_program(source, "big.tr")
    figures["parse"] = best(lambda: parse_program(source, "big.tr"), repeat)
    figures["check"] = best(lambda: check(tree), repeat)
    figures["compile"] = best(lambda: compile_source(source, "big.tr"), repeat)

    def fast() -> None:
        accelerate(compile_source(source, "big.tr"))

    figures["fast"] = max(0.0, best(fast, repeat) - figures["compile"])
    if with_trc:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "big.tr"
            path.write_text(source, encoding="utf-8")

            def run_trc() -> None:
                done = subprocess.run(
                    [*trc_command(), "check", str(path)], capture_output=True, text=True
                )
                if done.returncode not in (0, 1):
                    raise SystemExit(f"trc check failed: {done.stderr[-2000:]}")

            figures["trc check"] = best(run_trc, repeat)
    return figures


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000], help="bytes"
    )
    parser.add_argument("--repeat", type=int, default=2, help="runs of each stage (the best)")
    parser.add_argument("--trc", action="store_true", help="also time `trc check` (a process)")
    args = parser.parse_args(argv)
    ensure_recursion_limit()
    stages = ["parse", "check", "compile", "fast"] + (["trc check"] if args.trc else [])
    header = f"{'bytes':>9}  " + "  ".join(f"{s:>10} {'µs/B':>6}" for s in stages) + "  growth"
    print(header)
    print("-" * len(header))
    first = None
    for size in args.sizes:
        f = measure(size, args.repeat, args.trc)
        n = f["bytes"]
        per_byte = {s: f[s] / n * 1e6 for s in stages}
        if first is None:
            first = per_byte["compile"]
        cells = "  ".join(f"{f[s]:>9.3f}s {per_byte[s]:>6.2f}" for s in stages)
        print(f"{int(n):>9}  {cells}  {per_byte['compile'] / first:>5.2f}x", flush=True)


if __name__ == "__main__":
    main()
