"""The paper's demonstration on the PyBullet robot, this checkout beside an older one:
simulated seconds per wall second, where the time goes, and whether the robot made the
same moves; then the same run recording its video, and the symbolic world's figures.

    python bench/bench_demo.py [--baseline REV] [--scenario paper_labcot] [--seed 0]
        [--no-record] [--no-baseline]

The older checkout (``--baseline``, by default 057abe9, the code before issue 20) is
taken with ``git archive`` into a temporary directory; each run is a subprocess of
``bench/demo_profile.py`` with that checkout (or this one) first on ``PYTHONPATH``,
one after the other in this one invocation, so that their ratio means something on
a machine whose load changes; the world's physics, the same work in every run
that makes the same moves, is also the yardstick of how the load changed between
them. The breakdown is the share of each part in the run's wall time
(``demo_profile.PARTS``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BASELINE = "057abe9"
ORDER = [
    "wrist camera rendering",
    "physics of the world",
    "OpenCV detection",
    "the mind's eye's physics",
    "should_see in the spatial node",
    "inverse kinematics",
    "the TR program",
    "composing and encoding the video",
]


def checkout(rev: str, into: Path) -> Path:
    """The files of ``rev`` (of this repository) under ``into``."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", rev],
        check=True,
        capture_output=True,
    ).stdout
    into.mkdir(parents=True, exist_ok=True)
    tar_path = into / "rev.tar"
    tar_path.write_bytes(archive)
    with tarfile.open(tar_path) as tar:
        tar.extractall(into, filter="data")
    tar_path.unlink()
    return into


def profile(tree: Path, out: Path, args: argparse.Namespace, record: str | None) -> dict[str, Any]:
    """One run of ``demo_profile.py`` on the code of ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(ROOT / "bench" / "demo_profile.py"), str(out)]
    cmd += ["--scenario", args.scenario, "--seed", str(args.seed)]
    cmd += ["--time-limit", str(args.time_limit)]
    if record:
        cmd += ["--record", record]
    subprocess.run(cmd, cwd=tree, env=env, check=True, stderr=subprocess.DEVNULL)
    result: dict[str, Any] = json.loads(out.read_text())
    return result


def moves(run: dict[str, Any]) -> list[tuple[str, ...]]:
    """The spatial node's commands in order, the look of the survey left out."""
    return [tuple(c) for c in run["commands"] if c[0] != "look"]


def table(runs: list[tuple[str, dict[str, Any]]]) -> None:
    names = [n for n, _ in runs]
    print(f"  {'':34}" + "".join(f"{n:>22}" for n in names))
    rows = [
        ("simulated s", lambda r: f"{r['sim']:.2f}"),
        ("wall s (the run itself)", lambda r: f"{r['wall']:.2f}"),
        ("simulated s per wall s", lambda r: f"{r['sim'] / r['wall']:.2f}"),
        ("hierarchy updates", lambda r: str(r["updates"])),
        ("wall ms per update", lambda r: f"{1000 * r['wall'] / r['updates']:.1f}"),
        ("moves", lambda r: str(r["moves"])),
        ("wrist images rendered", lambda r: str(r["parts"].get(ORDER[0], [0, 0])[1])),
        ("  of them new renders", lambda r: "-" if r.get("renders") is None else str(r["renders"])),
        (
            "mind's eye physics steps",
            lambda r: "-" if r.get("mind_steps") is None else str(r["mind_steps"]),
        ),
    ]
    for label, cell in rows:
        print(f"  {label:34}" + "".join(f"{cell(r):>22}" for _, r in runs))
    print(f"  {'share of the wall time:':34}")
    for part in ORDER:
        if not any(part in r["parts"] for _, r in runs):
            continue
        cells = []
        for _, r in runs:
            seconds, calls = r["parts"].get(part, (0.0, 0))
            cells.append(f"{100 * seconds / r['wall']:5.1f}% {seconds:6.1f} s")
        print(f"    {part:32}" + "".join(f"{c:>22}" for c in cells))
    for _, r in runs:
        known = sum(s for p, (s, _) in r["parts"].items())
        r["_other"] = r["wall"] - known
    cells = [f"{100 * r['_other'] / r['wall']:5.1f}% {r['_other']:6.1f} s" for _, r in runs]
    print(f"    {'the rest (Python between them)':32}" + "".join(f"{c:>22}" for c in cells))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_labcot")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=400.0)
    parser.add_argument("--baseline", default=BASELINE, help="the older revision to compare with")
    parser.add_argument("--no-baseline", action="store_true", help="this checkout only")
    parser.add_argument("--no-record", action="store_true", help="leave out the recorded run")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="bench_demo_") as tmp:
        work = Path(tmp)
        runs: list[tuple[str, dict[str, Any]]] = []
        if not args.no_baseline:
            old = checkout(args.baseline, work / "baseline")
            runs.append((args.baseline, profile(old, work / "old.json", args, None)))
        runs.append(("this checkout", profile(ROOT, work / "new.json", args, None)))
        if not args.no_record:
            video = str(work / "demo.mp4")
            recorded = profile(ROOT, work / "rec.json", args, video)
            runs.append(("this, --record", recorded))
            codec = video_codec(Path(video))
        print(f"{args.scenario} on the PyBullet robot (seed {args.seed}), run one after the other:")
        table(runs)
        new = dict(runs)["this checkout"]
        if not args.no_baseline:
            base = runs[0][1]
            speedup = (new["sim"] / new["wall"]) / (base["sim"] / base["wall"])
            print(f"  this checkout runs {speedup:.2f} times as fast as {args.baseline}")
            print(
                f"  {speedup * physics_yardstick(base, new):.2f} times as fast with the world's "
                "physics as the yardstick of the machine's load (the same work only if both "
                "step the same physics: not against a baseline before f0e7ab5, where blocks "
                "at rest never sleep)"
            )
            same = moves(new) == moves(base)
            print(
                f"  the same moves as {args.baseline}: {'yes' if same else 'NO'} "
                f"({len(moves(new))} commands carried out)"
            )
            if not same:
                for a, b in zip(moves(base), moves(new), strict=False):
                    mark = " " if a == b else "*"
                    print(f"   {mark} {' '.join(a):30} {' '.join(b)}")
        if not args.no_record:
            extra = recorded["wall"] / new["wall"] - 1.0
            video_s = recorded["parts"]["composing and encoding the video"][0]
            within = video_s / (recorded["wall"] - video_s)
            print(
                f"  recording: {100 * extra:+.0f}% wall time against the run without it; "
                f"within its own run {video_s:.1f} s, {100 * within:.0f}% more than the rest "
                "of that run (the load cannot change between the two)"
            )
            print(f"  the video: {codec}")
            print(
                f"  the recorded run made the same moves: {'yes' if moves(recorded) == moves(new) else 'NO'}"
            )

    symbolic(args)
    return 0


def physics_yardstick(a: dict[str, Any], b: dict[str, Any]) -> float:
    """How much faster the machine ran ``a`` than ``b``, judged by the world's physics:
    the same steps, from the same commands, in every run that makes the same moves (a
    rough yardstick: a change of load slows some parts more than others)."""
    part = "physics of the world"
    return float(b["parts"][part][0] / a["parts"][part][0])


def video_codec(path: Path) -> str:
    """The video's codec, tag, pixel format and frame count, as a player reads them."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        ctx = stream.codec_context
        return (
            f"{ctx.name} ({stream.codec_context.codec_tag}), {ctx.pix_fmt}, "
            f"{ctx.width}x{ctx.height}, {stream.frames} frames"
        )


def symbolic(args: argparse.Namespace) -> None:
    """The same scenario in the symbolic world (1 s a move), for its moves and time."""
    from robot.run import name_tasks, simulate
    from robot.scenario import load_scenario
    from trlang.program import load_program

    program = load_program(str(ROOT / "programs" / "towers.tr"))
    scenario = load_scenario(args.scenario)
    world = scenario.make_world()
    t0 = time.perf_counter()
    sym = simulate(program, world, name_tasks(scenario.tasks()), scenario.goals)
    wall = time.perf_counter() - t0
    print(f"{scenario.name} in the symbolic world:")
    print(f"  goal {'reached' if sym.reached else 'NOT reached'}, {sym.moves} moves")
    print(f"  simulated {sym.time:.2f} s, wall {wall:.3f} s")


if __name__ == "__main__":
    sys.exit(main())
