"""The command-line options of distribution (``trc run``'s "distribution
(Zenoh)" group and ``trc node``); importing this module does not import
Zenoh, so ``trc --help`` works without the ``distributed`` extra."""

from __future__ import annotations

import argparse

DEFAULT_RUN = "default"
INSTALL = "pip install 'trlang[distributed]'"


def add_session_options(group: argparse._ArgumentGroup) -> None:
    """The options every Zenoh session takes: where to listen and connect, the run's name."""
    group.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="a Zenoh peer to join, e.g. tcp/192.168.1.10:7447 (repeatable)",
    )
    group.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="where this process accepts Zenoh peers, e.g. tcp/0.0.0.0:7447 (repeatable; "
        "default: a port on the loopback)",
    )
    group.add_argument(
        "--run",
        dest="run_name",
        default=DEFAULT_RUN,
        metavar="NAME",
        help=f"the run's name, the second part of its keys trlang/NAME/... (default {DEFAULT_RUN})",
    )


def add_clock_options(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--free-running",
        action="store_true",
        help="the nodes update on the wall clock with the latest messages, instead of in "
        "lockstep (deterministic, the default)",
    )
    group.add_argument(
        "--period",
        type=float,
        default=0.05,
        metavar="SECONDS",
        help="free-running: the wall time between a node's updates (default 0.05)",
    )
    group.add_argument(
        "--speed",
        type=float,
        default=10.0,
        metavar="X",
        help="free-running on the symbolic world: simulated seconds a wall second (default 10)",
    )


def add_run_options(run: argparse.ArgumentParser) -> None:
    """``trc run``'s group "distribution (Zenoh)"."""
    group = run.add_argument_group(
        "distribution (Zenoh)",
        "the hierarchy's nodes in separate processes, or the agent protocol, over Zenoh "
        f"(docs/distributed.md; needs {INSTALL})",
    )
    group.add_argument(
        "--distributed",
        action="store_true",
        help="with --world: run each node of the hierarchy in its own process over Zenoh",
    )
    group.add_argument(
        "--remote",
        action="append",
        default=[],
        metavar="NODE",
        help="with --distributed: do not start this node, wait for it to join "
        "(trc node NODE ... on another machine; repeatable)",
    )
    group.add_argument(
        "--node-timeout",
        type=float,
        default=None,
        metavar="SECONDS",
        help="the wall time without a word from a node before it is said to have stopped "
        "answering (default 10 in lockstep, 1.5 free-running)",
    )
    group.add_argument(
        "--zenoh",
        metavar="KEY",
        help="the agent protocol over Zenoh: sensing updates from KEY/percepts, output "
        "objects on KEY/actions",
    )
    add_session_options(group)
    add_clock_options(group)


def add_node_subcommand(sub: argparse._SubParsersAction) -> None:
    """``trc node NAME PROGRAM.tr --world WORLD ...``."""
    node = sub.add_parser(
        "node",
        help="run one node of a distributed hierarchy (docs/distributed.md)",
        description="Run one node of a world's hierarchy in this process, over Zenoh, to be "
        "joined by the others and by trc run --distributed (which coordinates). Exit 0 when "
        f"the run ends, 1 if it ends under this node, 2 if it cannot start. Needs {INSTALL}.",
    )
    node.add_argument("name", metavar="NAME", help="the node to run, e.g. world or tr")
    node.add_argument("program", metavar="PROGRAM.tr", help="the TR program of the hierarchy")
    node.add_argument("--world", required=True, metavar="WORLD", help="the world, e.g. symbolic")
    node.add_argument("--scenario", metavar="FILE", help="the world's scenario")
    node.add_argument(
        "--task",
        action="append",
        default=[],
        metavar="NAME=CALL",
        help="the tasks, as trc run takes them: every process of a run must give the same",
    )
    node.add_argument(
        "--engine",
        choices=["fast", "reference"],
        default="fast",
        help="the TR node: the evaluator, as trc run takes it",
    )
    node.add_argument("--trace", metavar="FILE", help="the TR node: write its events here")
    node.add_argument(
        "--seed", type=int, default=0, metavar="N", help="the pybullet world's seed, as trc run's"
    )
    node.add_argument(
        "--time-limit", type=float, metavar="SECONDS", help="the run's time limit, as trc run's"
    )
    group = node.add_argument_group("distribution (Zenoh)")
    add_session_options(group)
    add_clock_options(group)
    node.set_defaults(func=_cmd_node)


def _cmd_node(args: argparse.Namespace) -> int:
    from trlang.distributed.commands import cmd_node  # (Zenoh loads only here)

    return cmd_node(args)
