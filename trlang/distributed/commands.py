"""``trc run --world W --distributed``, ``trc node NAME`` and ``trc run --zenoh KEY``:
the command-line ends of the modules of this package."""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
from typing import Any

from trlang.distributed.options import INSTALL
from trlang.errors import TermSyntaxError, TRError
from trlang.program import Program

log = logging.getLogger("trlang.distributed")

FAULT = 4
"""``trc run --distributed``'s exit status when a node died or stopped answering."""


def _zenoh_missing() -> str | None:
    import importlib.util

    if importlib.util.find_spec("zenoh") is None:
        return f"Zenoh is not installed: {INSTALL}"
    return None


def _plan(
    program: Program, tasks: list[tuple[str, object]] | None, args: argparse.Namespace
) -> Any:
    """The world's plan for these arguments, or ``None`` (reported)."""
    from trlang.worlds import WorldError, find_world

    try:
        world = find_world(args.world)
        make = getattr(world, "plan", None)
        if make is None:
            raise WorldError(f"the {args.world} world cannot run distributed (it has no plan)")
        return make(program, tasks, args)
    except (WorldError, TRError, ValueError) as e:
        log.error(f"trc: {e}")
        return None


def _node_command(name: str, args: argparse.Namespace, connect: list[str]) -> list[str]:
    command = [sys.executable, "-m", "trlang.cli", "node", name, args.program]
    command += ["--world", args.world, "--run", args.run_name, "--engine", args.engine]
    if args.scenario:
        command += ["--scenario", args.scenario]
    for spec in args.task:
        command += ["--task", spec]
    if args.trace:
        command += ["--trace", args.trace]
    for option in ("seed", "time_limit"):  # (the pybullet world's, where given)
        value = getattr(args, option, None)
        if value is not None:
            command += [f"--{option.replace('_', '-')}", str(value)]
    for endpoint in connect:
        command += ["--connect", endpoint.replace("0.0.0.0", "127.0.0.1")]
    if args.free_running:
        command += ["--free-running", "--period", str(args.period), "--speed", str(args.speed)]
    return command


def run_distributed(
    program: Program, tasks: list[tuple[str, object]] | None, args: argparse.Namespace
) -> int:
    """``trc run PROGRAM --world W --distributed``: start each node in its own
    process (but the ``--remote`` ones), coordinate the run, print its summary."""
    plan = _plan(program, tasks, args)
    if plan is None:
        return 2
    import multiprocessing

    from trlang.distributed.launch import LocalRun, node_names
    from trlang.distributed.plan import NodeFault
    from trlang.distributed.session import SessionError
    from trlang.distributed.wire import COORDINATOR, Keys, WireError

    names = node_names(plan, args.free_running)
    unknown = [n for n in args.remote if n not in names]
    if unknown or COORDINATOR in names:
        bad = unknown[0] if unknown else COORDINATOR
        log.error(f"trc run: no node {bad!r} to wait for: the nodes are {', '.join(names)}")
        return 2
    spawn = None
    if "fork" not in multiprocessing.get_all_start_methods():

        def spawn(name: str, endpoints: list[str]) -> Any:
            command = _node_command(name, args, endpoints)
            return subprocess.Popen(command, stdin=subprocess.DEVNULL)

    run = LocalRun(
        plan,
        run_name=args.run_name,
        free_running=args.free_running,
        period=args.period,
        node_timeout=args.node_timeout,
        listen=args.listen,
        connect=args.connect,
        remote=args.remote,
        spawn=spawn,
    )
    try:
        Keys(args.run_name)
        endpoints = run.start()
    except (SessionError, WireError) as e:
        log.error(f"trc run: {e}")
        run.close(grace=0.0)
        return 2
    try:
        if args.remote:
            log.info(f"trc run: waiting for {', '.join(args.remote)} on {', '.join(endpoints)}")
        try:
            finals = run.run()
        except NodeFault as fault:
            log.error(f"trc run: {fault}")
            return FAULT
        except KeyboardInterrupt:
            log.error("trc run: interrupted; the nodes were told to stop")
            return 130
        return int(plan.summarise(finals, run.steps, sys.stdout))
    finally:
        run.close()


def cmd_node(args: argparse.Namespace) -> int:
    """``trc node NAME PROGRAM.tr --world W ...``: run one node until the run ends."""
    from trlang.cli import load_or_report, parse_tasks

    missing = _zenoh_missing()
    if missing:
        log.error(f"trc node: {missing}")
        return 2
    program = load_or_report(args.program, quiet=("no task is declared",))
    if program is None:
        return 2
    try:
        tasks = parse_tasks(program, args.task) if args.task else None
    except TermSyntaxError as e:
        log.error(f"trc node: {e}")
        return 2
    plan = _plan(program, tasks, args)
    if plan is None:
        return 2
    from trlang.distributed.node import NodeRunner
    from trlang.distributed.session import SessionError, open_session
    from trlang.distributed.wire import WireError
    from trlang.runtime.hierarchy import HierarchyError

    try:
        session = open_session(args.listen, args.connect)
    except SessionError as e:
        log.error(f"trc node: {e}")
        return 2
    try:
        runner = NodeRunner(
            plan,
            args.name,
            session,
            args.run_name,
            free_running=args.free_running,
            period=args.period,
            report=log.warning,
        )
        return runner.run()
    except (HierarchyError, WireError) as e:
        log.error(f"trc node: {e}")
        return 2
    except KeyboardInterrupt:
        return 1
    finally:
        session.close()


def check_run_options(args: argparse.Namespace) -> str | None:
    """What is wrong with ``trc run``'s distribution options together, if anything."""
    if args.distributed and args.zenoh:
        return "--distributed runs a world's nodes, --zenoh one agent: not both"
    if args.distributed and not args.world:
        return "--distributed runs a world's hierarchy: give --world"
    if args.zenoh and (args.world or args.percepts):
        return "--zenoh takes the sensing updates from Zenoh: no --world or --percepts with it"
    if args.zenoh and args.free_running:
        return "--free-running is for --distributed; --zenoh takes --realtime for the wall clock"
    if args.period <= 0 or args.speed <= 0:
        return "--period and --speed must be positive"
    if args.node_timeout is not None and args.node_timeout <= 0:
        return "--node-timeout must be positive"
    missing = _zenoh_missing()
    if missing:
        return missing
    if args.zenoh:
        import zenoh

        try:
            zenoh.KeyExpr(args.zenoh)
        except zenoh.ZError:
            return f"--zenoh {args.zenoh!r} is not a Zenoh key (chunks separated by '/')"
        if any(c in args.zenoh for c in "*$?#"):
            return f"--zenoh {args.zenoh!r}: a key to publish on has no wildcards"
    return None


def run_zenoh_protocol(agent: Any, args: argparse.Namespace, err: Any) -> int | None:
    """``trc run PROGRAM --zenoh KEY``: serve ``agent`` on Zenoh until a delete on
    ``KEY/percepts``; ``None`` when it ended so, 2 if it could not start."""
    from trlang.distributed.agent_protocol import serve_agent
    from trlang.distributed.session import SessionError, open_session

    try:
        session = open_session(args.listen, args.connect)
    except SessionError as e:
        log.error(f"trc run: {e}")
        return 2
    try:
        serve_agent(agent, session, args.zenoh, err, ack=args.ack, realtime=args.realtime)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    return None
