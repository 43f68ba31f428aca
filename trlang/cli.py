"""``trc``: check a TR program, run it as an agent, or explore it in a REPL.

trc [-v | -q] [--version] COMMAND ...
trc check PROGRAM.tr
trc run PROGRAM.tr --percepts FILE|- [--task NAME=CALL ...] [--trace FILE] [--ack]
"'trc run PROGRAM.tr --world symbolic|pybullet [--scenario FILE] [--mcap FILE.mcap] [--foxglove]
trc run PROGRAM.tr --world symbolic --distributed | --zenoh KEY  (docs/distributed.md)
trc node NAME PROGRAM.tr --world symbolic [--connect ENDPOINT] [--listen ENDPOINT]
'"trc repl PROGRAM.tr [--world symbolic|pybullet] [--scenario FILE]

Every message on standard error goes through ``logging``, to the logger
``trlang`` and its children: ``trlang.cli`` (trc's own: a file it cannot
read, a bad option), ``trlang.check`` (a program's errors and warnings),
``trlang.run`` (a running program's reports, ``--state``), ``trlang.protocol``
(bad input lines) and ``trlang.worlds`` (finding a world). ``main`` prints
them as they are (``file:line:col: error: message``, LANGUAGE.md 7) at level
INFO and above; ``-v`` adds DEBUG, ``-q`` leaves only errors. An embedder
filters them with the loggers' levels and filters.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from pathlib import Path

from trlang import __version__
from trlang.errors import CompileError, Diagnostic, Report, Span, TermSyntaxError
from trlang.program import Program, load_program

log = logging.getLogger("trlang.cli")
check_log = logging.getLogger("trlang.check")
run_log = logging.getLogger("trlang.run")
protocol_log = logging.getLogger("trlang.protocol")


class StderrHandler(logging.Handler):
    """Each message as it is (``%(message)s``), on whatever ``sys.stderr`` is
    when it is said (a test's capture, a redirection), flushed at once."""

    def __init__(self, level: int = logging.NOTSET) -> None:
        super().__init__(level)
        self.setFormatter(logging.Formatter("%(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        try:
            stream = sys.stderr
            stream.write(self.format(record) + "\n")
            stream.flush()
        except Exception:
            self.handleError(record)


def setup_logging(verbosity: int = 0) -> logging.Logger:
    """Print the ``trlang`` loggers' messages on standard error: at INFO and
    above (``verbosity`` 0), DEBUG too (1 or more: ``-v``), errors only (-1:
    ``-q``), nothing (-2: ``-qq``). Idempotent; returns the ``trlang`` logger."""
    root = logging.getLogger("trlang")
    if not any(isinstance(h, StderrHandler) for h in root.handlers):
        root.addHandler(StderrHandler())
    root.propagate = False  # (trc prints them; a root handler would print them twice)
    if verbosity >= 1:
        root.setLevel(logging.DEBUG)
    elif verbosity == 0:
        root.setLevel(logging.INFO)
    elif verbosity == -1:
        root.setLevel(logging.ERROR)
    else:
        root.setLevel(logging.CRITICAL + 1)
    return root


#: the checker's warning that ``trc run`` without ``--task`` makes an error
NO_TASK = "no task is declared"


def load_or_report(path: str, quiet: tuple[str, ...] = ()) -> Program | None:
    """Load and check a program; print its diagnostics (but the warnings that
    begin with one of ``quiet``); ``None`` on error."""
    started = time.perf_counter()
    try:
        program = load_program(path)
    except OSError as e:
        log.error(f"trc: cannot read {path}: {e.strerror}")
        return None
    except CompileError as e:
        check_log.error(str(e))
        errors = sum(1 for d in e.diagnostics if d.severity == "error")
        check_log.error(f"{errors} error{'s' if errors != 1 else ''}")
        return None
    for w in program.warnings:
        if not w.message.startswith(quiet):
            check_log.warning(w.format(program.source))
    if log.isEnabledFor(logging.DEBUG):
        sizes = [
            (len(program.procs), "procedure"),
            (len(program.relations), "relation"),
            (len(program.tasks), "task"),
            (len(program.warnings), "warning"),
        ]
        counts = ", ".join(_count(n, what) for n, what in sizes)
        taken = (time.perf_counter() - started) * 1000
        log.debug(f"trc: {path}: {counts}; loaded and checked in {taken:.0f} ms")
    return program


def _count(n: int, what: str) -> str:
    return f"{n} {what}{'s' if n != 1 else ''}"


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
        check_log.error(Diagnostic("error", message, where).format(program.source))
        return 1
    try:
        tasks = parse_tasks(program, args.task) if args.task else None
    except TermSyntaxError as e:
        log.error(f"trc: {e}")
        return 2
    if args.distributed or args.zenoh:
        from trlang.distributed.commands import check_run_options  # (distribution, Zenoh)

        problem = check_run_options(args)
        if problem:
            log.error(f"trc run: {problem}")
            return 2
    if args.distributed:
        from trlang.distributed.commands import run_distributed

        return run_distributed(program, tasks, args)
    if args.world:
        from trlang.worlds import WorldError, find_world  # (the worlds' entry points)

        try:
            world = find_world(args.world)
        except WorldError as e:
            log.error(f"trc run: {e}")
            return 2
        return world.run(program, tasks, args)
    if args.mcap or args.foxglove:
        log.error("trc run: --mcap and --foxglove record a run on a world: give --world")
        return 2
    if args.percepts is None and not args.zenoh:
        log.error("trc run: give --percepts FILE (or - for standard input), --zenoh KEY or --world")
        return 2
    log.debug("trc: the %s engine, on the agent protocol from %s", args.engine, args.percepts)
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
    bad = protocol_log.error  # (a bad input line: reported, skipped)
    try:
        if args.zenoh:
            from trlang.distributed.commands import run_zenoh_protocol

            failed = run_zenoh_protocol(agent, args, bad)
            if failed:
                return failed
        elif args.realtime:
            from trlang.runtime.protocol import run_realtime

            if args.percepts == "-":
                run_realtime(agent, sys.stdin.fileno(), sys.stdout, bad, "<stdin>", args.ack)
            else:
                with open(args.percepts, "rb") as f:
                    run_realtime(agent, f.fileno(), sys.stdout, bad, args.percepts, args.ack)
        elif args.percepts == "-":
            run_protocol(agent, sys.stdin, sys.stdout, bad, "<stdin>", ack=args.ack)
        else:
            with open(args.percepts, encoding="utf-8") as lines:
                run_protocol(agent, lines, sys.stdout, bad, args.percepts, ack=args.ack)
    except BrokenPipeError:
        raise  # (standard output's reader is gone: main stops quietly)
    except OSError as e:
        log.error(f"trc: cannot read {args.percepts}: {e.strerror}")
        return 2
    finally:
        if trace_file is not None:
            trace_file.close()
    if args.state:
        run_log.info(agent.describe_tasks())
    return 3 if agent.task_errors else 0


def report_printer(program: Program):
    """An ``on_report`` that prints a running program's reports on standard
    error, an error with its place in the program shown."""

    def say(report: Report) -> None:
        if report.is_error:
            run_log.error(report.format(program.source))
        else:
            run_log.info(str(report))

    return say


def cmd_repl(args: argparse.Namespace) -> int:
    program = load_or_report(args.program)
    if program is None:
        return 1
    from trlang.repl import run_repl

    return run_repl(program, args, plain=not sys.stdin.isatty())


def cmd_lsp(args: argparse.Namespace) -> int:
    from trlang.lsp import main as serve_lsp  # (pygls, the lsp extra, loads only here)

    return serve_lsp()


WORLDS_HELP = (
    "the world to run on: symbolic (the blocks world, no physics), pybullet (the "
    "two-armed robot: it needs the robot extra, pip install 'trlang[robot]'), or any "
    "other world installed in the trlang.worlds entry points"
)
SCENARIO_HELP = (
    "the world's scenario: a scenario file (TOML) or a shipped one's name, "
    "e.g. paper_labcot (robot/scenarios/)"
)
TASK_HELP = (
    "run this task instead of the program's task declarations, e.g. "
    "main=seek or lab='build([l, a, b], right_table)' (repeatable)"
)


def _seconds(text: str) -> float:
    """A positive, finite number of seconds (``--time-limit``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (0.0 < value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds: {text!r}")
    return value


ENGINE_HELP = (
    "the evaluator: the fast one (the default), or the reference evaluator, "
    "which follows LANGUAGE.md with no optimisation (the same output and trace, slower)"
)


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is a number from 0 to 65535, not {text!r}")
    return port


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="trc",
        description="The trlang toolchain: check a TR program, run it, explore it.",
        epilog="trc COMMAND --help says more about each command.",
    )
    parser.add_argument(
        "--version", action="version", version=f"trc {__version__}", help="print trc's version"
    )
    loud = parser.add_mutually_exclusive_group()
    loud.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="say more on standard error (what was loaded, which engine, which world)",
    )
    loud.add_argument(
        "-q",
        "--quiet",
        dest="quiet_log",
        action="count",
        default=0,
        help="say only errors on standard error: no warnings, logs or --state (-qq: nothing)",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", title="commands")

    check = sub.add_parser(
        "check",
        help="parse and check a program",
        description="Parse and check a program: each error and warning as "
        "file:line:col: error: message, with the line; exit 1 on an error.",
    )
    check.add_argument("program", metavar="PROGRAM.tr", help="the TR program to check")
    check.add_argument(
        "--show-code",
        action="store_true",
        help="print the Python functions the fast engine generates for the program",
    )
    check.set_defaults(func=cmd_check)

    run = sub.add_parser(
        "run",
        help="run a program as an agent or on a simulated world",
        description="Run a program: as a stand-alone agent speaking JSON lines "
        "(--percepts), or on a simulated world (--world). Exit 0, 1 on errors in the "
        "program (or a world's goal not reached: stalled or out of time), 2 if it cannot "
        "start, 3 if a task ended with an error, 4 if a node of a --distributed run died or "
        "stopped answering.",
    )
    run.add_argument("program", metavar="PROGRAM.tr", help="the TR program to run")
    run.add_argument("--task", action="append", default=[], metavar="NAME=CALL", help=TASK_HELP)
    protocol = run.add_argument_group(
        "the agent protocol", "sensing updates in, actions out, as JSON lines (LANGUAGE.md 6)"
    )
    protocol.add_argument(
        "--percepts", metavar="FILE", help="JSON lines of sensing updates ('-': stdin)"
    )
    protocol.add_argument(
        "--ack",
        action="store_true",
        help='acknowledge each input line ({"ack": N}), to run in lockstep over a pipe',
    )
    protocol.add_argument(
        "--realtime",
        action="store_true",
        help="use the wall clock: lines happen when they arrive, timers run out in real time",
    )
    world = run.add_argument_group("a simulated world", "the program on a world instead")
    world.add_argument("--world", metavar="WORLD", help=WORLDS_HELP)
    world.add_argument("--scenario", metavar="FILE", help=SCENARIO_HELP)
    world.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="N",
        help="the random seed of the pybullet world (the blocks' placing, the person's "
        "timing); the symbolic world is deterministic (default 0)",
    )
    world.add_argument(
        "--quiet",
        action="store_true",
        help="print the world's summary only, not its progress (trc -q hides warnings)",
    )
    world.add_argument(
        "--time-limit",
        type=_seconds,
        metavar="SECONDS",
        help="end the run after this many simulated seconds (default 600); a run also ends, "
        "with a 'stalled:' line, once nothing has changed for 60 s without the goal",
    )
    output = run.add_argument_group("recording and output")
    output.add_argument(
        "--trace", metavar="FILE", help="write every event as a JSON line (LANGUAGE.md 7)"
    )
    output.add_argument(
        "--trace-continued", action="store_true", help="also trace rules that continue"
    )
    output.add_argument(
        "--state", action="store_true", help="print the tasks and resource queue at the end"
    )
    output.add_argument(
        "--record",
        metavar="FILE.mp4",
        help="the pybullet world: an H.264 video of the world, the mind's eye, the cameras",
    )
    output.add_argument(
        "--snapshot",
        metavar="DIR",
        help="the pybullet world: a PNG of the world in DIR at each intervention",
    )
    foxglove = run.add_argument_group(
        "recording for Foxglove",
        "a --world run as Foxglove sees it, in simulated time (docs/foxglove.md); needs "
        "foxglove-sdk: pip install 'trlang[foxglove]'",
    )
    foxglove.add_argument(
        "--mcap",
        metavar="FILE.mcap",
        help="record the run to an MCAP file: 3D scenes, cameras, percepts, tasks, actions",
    )
    foxglove.add_argument(
        "--foxglove",
        action="store_true",
        help="serve the same live on a WebSocket for Foxglove to connect to",
    )
    foxglove.add_argument(
        "--foxglove-port",
        type=_port,
        default=None,
        metavar="PORT",
        help="the WebSocket's port on 127.0.0.1 (default 8765; 0: any free port)",
    )
    engine = run.add_argument_group("the engine")
    engine.add_argument("--engine", choices=["fast", "reference"], default="fast", help=ENGINE_HELP)
    engine.add_argument(
        "--full-eval",
        dest="engine",
        action="store_const",
        const="reference",
        help="the same as --engine reference",
    )
    from trlang.distributed.options import add_node_subcommand, add_run_options

    add_run_options(run)  # (its own group: distribution (Zenoh))
    run.set_defaults(func=cmd_run)

    repl = sub.add_parser(
        "repl",
        help="query and steer a running program",
        description="Query and steer a running program, alone or on a world (docs/repl.md).",
    )
    repl.add_argument("program", metavar="PROGRAM.tr", help="the TR program to explore")
    repl.add_argument("--world", metavar="WORLD", help=WORLDS_HELP)
    repl.add_argument("--scenario", metavar="FILE", help=SCENARIO_HELP + " (with --world)")
    repl.add_argument("--task", action="append", default=[], metavar="NAME=CALL", help=TASK_HELP)
    repl.add_argument("--engine", choices=["fast", "reference"], default="fast", help=ENGINE_HELP)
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
    add_node_subcommand(sub)

    from trlang import fmt, graph  # (each adds its subcommand, with its arguments and help)

    fmt.add_subcommand(sub)
    graph.add_subcommand(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    sys.setrecursionlimit(20000)
    args = build_parser().parse_args(argv)
    setup_logging(args.verbose - args.quiet_log)
    if getattr(args, "program", None) and not Path(args.program).exists():
        log.error(f"trc: no such file: {args.program}")
        return 2
    try:
        return args.func(args)
    except BrokenPipeError:
        return _reader_gone()


BROKEN_PIPE = 141
"""The exit status when standard output's reader goes away (``trc run ... | head``):
128 + SIGPIPE, what a shell reports for a pipeline's writer that the signal ended."""


def _reader_gone() -> int:
    """Stop quietly once nobody reads standard output: no traceback, and none at exit,
    when Python flushes the dead pipe again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return BROKEN_PIPE


if __name__ == "__main__":
    sys.exit(main())
