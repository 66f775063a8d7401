"""``teleop-live dashboard``: only the web dashboard, a Zenoh client of a running sim."""

from __future__ import annotations

import argparse

from teleop_live.cli.options import zenoh_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dashboard", help="run only the web dashboard (connects over Zenoh)")
    p.add_argument("--host", default="127.0.0.1", help="bind address (loopback)")
    p.add_argument("--port", type=int, default=8080, help="HTTP port")
    zenoh_args(p, listen=False)
    p.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_dashboard)


def cmd_dashboard(args: argparse.Namespace) -> int:
    from teleop_live.live import bus  # noqa: PLC0415
    from teleop_live.live.children import be_nice  # noqa: PLC0415
    from teleop_live.live.processes import run_dashboard_process  # noqa: PLC0415

    conf = bus.client_config(args.zenoh_config, args.zenoh_connect)
    be_nice(args.nice)
    run_dashboard_process(conf, args.prefix, args.host, args.port)
    return 0
