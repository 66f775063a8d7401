"""``teleop-live serve``: the live simulation and the web dashboard, as processes."""

from __future__ import annotations

import argparse

from teleop_live.cli.options import rate_arg, record_dir_arg, scenario_dir_arg, zenoh_args
from teleop_live.ros2 import cli as ros2_cli


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="run the live simulation and the web dashboard",
        description="Start the simulation and the dashboard as two processes "
        "talking over Zenoh; Ctrl-C stops both.",
    )
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    p.add_argument("--host", default="127.0.0.1", help="dashboard bind address (loopback)")
    p.add_argument("--port", type=int, default=8080, help="dashboard HTTP port")
    zenoh_args(p, listen=True)
    p.add_argument(
        "--headless",
        action="store_true",
        help="no dashboard: a counting subscriber instead; prints a summary",
    )
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    rate_arg(p)
    p.add_argument(
        "--split",
        action="store_true",
        help="the split deployment: a Zenoh router (on --zenoh-listen), the master and the "
        "slave as two nodes, and the dashboard, as processes",
    )
    scenario_dir_arg(p)
    record_dir_arg(p)
    ros2_cli.add_args(p)
    p.set_defaults(func=cmd_serve)


def cmd_serve(args: argparse.Namespace) -> int:
    """The sim and the dashboard (:mod:`teleop_live.live.launch`), or with ``--split`` the
    router, both nodes and the dashboard (:mod:`teleop_live.nodes.launch`)."""
    if args.split:
        from teleop_live.nodes.launch import serve_split  # noqa: PLC0415

        return serve_split(args)
    from teleop_live.live.launch import serve_local  # noqa: PLC0415

    return serve_local(args)
