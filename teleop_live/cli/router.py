"""``teleop-live router``: a Zenoh router for a split deployment (loopback by default).

zenoh-python's ``mode: "router"``; no zenohd needed.
"""

from __future__ import annotations

import argparse

from teleop_live.core.errors import TeleopError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "router",
        help="run a Zenoh router for a split deployment (loopback by default)",
        description="A Zenoh router the master and slave nodes and the dashboard connect to.",
    )
    p.add_argument(
        "--listen", metavar="ENDPOINT", help="endpoint to listen on (default tcp/127.0.0.1:7447)"
    )
    p.add_argument(
        "--zenoh-config", metavar="FILE", help="the router's Zenoh config, used as is "
        "(e.g. web_config/zenoh/tls/router.json5)",
    )  # fmt: skip
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_router)


def cmd_router(args: argparse.Namespace) -> int:
    import zenoh  # noqa: PLC0415

    from teleop_live.live import bus  # noqa: PLC0415
    from teleop_live.live.processes import stop_on_signals, write_json  # noqa: PLC0415
    from teleop_live.nodes.launch import ensure_listenable  # noqa: PLC0415

    if args.zenoh_config is None:
        ensure_listenable(bus.check_endpoint(args.listen or bus.DEFAULT_ENDPOINT))
    conf = bus.router_config(args.zenoh_config, args.listen)
    endpoints = conf.get_json("listen/endpoints")
    try:
        session = zenoh.open(conf)
    except Exception as exc:  # zenoh.ZError: a port in use, a bad certificate path
        raise TeleopError(f"cannot open the router: {' '.join(str(exc).split())[:200]}") from None
    with stop_on_signals() as stop, session:
        if not args.quiet:
            print(f"teleop-live router: listening on {endpoints}", flush=True)
        write_json(args.ready_file, {"ready": True})
        stop.wait(args.duration)
    return 0
