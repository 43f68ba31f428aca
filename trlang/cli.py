"""``trc``: check a TR program, run it as an agent, or explore it in a REPL.

trc check PROGRAM.tr
trc run PROGRAM.tr --percepts FILE|- [--task NAME=CALL ...] [--trace FILE] [--ack]
trc run PROGRAM.tr --world symbolic|pybullet [--scenario FILE]
trc repl PROGRAM.tr [--world symbolic|pybullet] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trlang.errors import CompileError, Diagnostic, Report, Span, TermSyntaxError
from trlang.program import Program, load_program


def _err(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


#: the checker's warning that ``trc run`` without ``--task`` makes an error
NO_TASK = "no task is declared"


def load_or_report(path: str, quiet: tuple[str, ...] = ()) -> Program | None:
    """Load and check a program; print its diagnostics (but the warnings that
    begin with one of ``quiet``); ``None`` on error."""
    try:
        program = load_program(path)
    except OSError as e:
        _err(f"trc: cannot read {path}: {e.strerror}")
        return None
    except CompileError as e:
        _err(str(e))
        errors = sum(1 for d in e.diagnostics if d.severity == "error")
        _err(f"{errors} error{'s' if errors != 1 else ''}")
        return None
    for w in program.warnings:
        if not w.message.startswith(quiet):
            _err(w.format(program.source))
    return program


def cmd_check(args: argparse.Namespace) -> int:
    program = load_or_report(args.program)
    if program is None:
        return 1
    if args.show_code:
        from trlang.fast import accelerate
        from trlang.fast.codegen import collect_code

        with collect_code() as written:
            accelerate(program)
        for where, code in written:
            print(f"# {where}\n{code}")
    return 0


def parse_tasks(program: Program, specs: list[str]) -> list[tuple[str, object]]:
    tasks = []
    for spec in specs:
        name, sep, call = spec.partition("=")
        if not sep or not name.strip():
            raise TermSyntaxError(f"--task takes NAME=CALL, not {spec!r}")
        tasks.append((name.strip(), program.parse_call(call.strip())))
    return tasks


def cmd_run(args: argparse.Namespace) -> int:
    no_task_given = not args.task and not args.world  # (a world's scenario gives its tasks)
    program = load_or_report(args.program, quiet=(NO_TASK,))  # (an error below, if it matters)
    if program is None:
        return 1
    if no_task_given and not program.tasks:
        where = Span(args.program, 1, 1, 1, 1)
        message = "no task to run: declare one ('task NAME = CALL') or give --task NAME=CALL"
        _err(Diagnostic("error", message, where).format(program.source))
        return 1
    try:
        tasks = parse_tasks(program, args.task) if args.task else None
    except TermSyntaxError as e:
        _err(f"trc: {e}")
        return 2
    if args.world:
        from trlang.worlds import WorldError, find_world  # (the worlds' entry points)

        try:
            world = find_world(args.world)
        except WorldError as e:
            _err(f"trc run: {e}")
            return 2
        return world.run(program, tasks, args)
    if args.percepts is None:
        _err("trc run: give --percepts FILE (or - for standard input), or --world")
        return 2
    from trlang.runtime.agent import Agent
    from trlang.runtime.protocol import run_protocol
    from trlang.runtime.trace import Trace, json_writer

    trace = Trace(continued=args.trace_continued)
    trace_file = None
    if args.trace:
        trace_file = open(args.trace, "w", encoding="utf-8")  # noqa: SIM115
        trace.listeners.append(json_writer(trace_file))
    agent = Agent(
        program,
        tasks=tasks,
        trace=trace,
        on_report=report_printer(program),
        engine=args.engine,
    )
    try:
        if args.realtime:
            from trlang.runtime.protocol import run_realtime

            if args.percepts == "-":
                run_realtime(agent, sys.stdin.fileno(), sys.stdout, _err, "<stdin>", args.ack)
            else:
                with open(args.percepts, "rb") as f:
                    run_realtime(agent, f.fileno(), sys.stdout, _err, args.percepts, args.ack)
        elif args.percepts == "-":
            run_protocol(agent, sys.stdin, sys.stdout, _err, "<stdin>", ack=args.ack)
        else:
            with open(args.percepts, encoding="utf-8") as lines:
                run_protocol(agent, lines, sys.stdout, _err, args.percepts, ack=args.ack)
    except OSError as e:
        _err(f"trc: cannot read {args.percepts}: {e.strerror}")
        return 2
    finally:
        if trace_file is not None:
            trace_file.close()
    if args.state:
        _err(agent.describe_tasks())
    return 3 if agent.task_errors else 0


def report_printer(program: Program):
    """An ``on_report`` that prints a running program's reports on standard
    error, an error with its place in the program shown."""

    def say(report: Report) -> None:
        _err(report.format(program.source) if report.is_error else str(report))

    return say


def cmd_repl(args: argparse.Namespace) -> int:
    program = load_or_report(args.program)
    if program is None:
        return 1
    from trlang.repl import run_repl

    return run_repl(program, args)


def cmd_lsp(args: argparse.Namespace) -> int:
    from trlang.lsp import main as serve_lsp  # (pygls, the lsp extra, loads only here)

    return serve_lsp()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="trc", description="The trlang toolchain.")
    sub = parser.add_subparsers(dest="command", required=True)

    check = sub.add_parser("check", help="parse and check a program")
    check.add_argument("program")
    check.add_argument(
        "--show-code",
        action="store_true",
        help="print the Python functions the fast engine generates for the program",
    )
    check.set_defaults(func=cmd_check)

    run = sub.add_parser("run", help="run a program as an agent or on a simulated world")
    run.add_argument("program")
    run.add_argument(
        "--percepts", metavar="FILE", help="JSON lines of sensing updates ('-': stdin)"
    )
    run.add_argument("--task", action="append", default=[], metavar="NAME=CALL")
    run.add_argument("--trace", metavar="FILE", help="write every event as a JSON line")
    run.add_argument(
        "--trace-continued", action="store_true", help="also trace rules that continue"
    )
    run.add_argument("--ack", action="store_true", help="acknowledge each input line")
    run.add_argument(
        "--realtime",
        action="store_true",
        help="use the wall clock: lines happen when they arrive, timers run out in real time",
    )
    run.add_argument(
        "--state", action="store_true", help="print the tasks and resource queue at the end"
    )
    run.add_argument(
        "--engine",
        choices=["fast", "reference"],
        default="fast",
        help="the evaluator: the fast one (the default), or the reference evaluator, "
        "which follows LANGUAGE.md with no optimisation (the same output and trace, slower)",
    )
    run.add_argument(
        "--full-eval",
        dest="engine",
        action="store_const",
        const="reference",
        help="the same as --engine reference",
    )
    run.add_argument("--world", choices=["symbolic", "pybullet"])
    run.add_argument("--scenario", metavar="FILE")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--record", metavar="FILE.mp4")
    run.add_argument("--snapshot", metavar="DIR")
    run.add_argument("--quiet", action="store_true")
    run.set_defaults(func=cmd_run)

    repl = sub.add_parser("repl", help="query and steer a running program")
    repl.add_argument("program")
    repl.add_argument("--world", choices=["symbolic", "pybullet"])
    repl.add_argument("--scenario", metavar="FILE")
    repl.add_argument("--task", action="append", default=[], metavar="NAME=CALL")
    repl.add_argument("--engine", choices=["fast", "reference"], default="fast")
    repl.set_defaults(func=cmd_repl)

    lsp = sub.add_parser(
        "lsp",
        help="serve the Language Server Protocol on stdin and stdout",
        description="A language server for editors (docs/editors.md): diagnostics, hover, "
        "go to definition, completion and document symbols. Needs pygls: "
        "pip install 'trlang[lsp]'.",
    )
    lsp.add_argument(
        "--stdio", action="store_true", help="talk over stdin and stdout (the only transport)"
    )
    lsp.set_defaults(func=cmd_lsp)
    return parser


def main(argv: list[str] | None = None) -> int:
    sys.setrecursionlimit(20000)
    args = build_parser().parse_args(argv)
    if getattr(args, "program", None) and not Path(args.program).exists():
        _err(f"trc: no such file: {args.program}")
        return 2
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
