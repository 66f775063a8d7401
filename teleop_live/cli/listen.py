"""``teleop-live listen``: count the state messages of a running sim."""

from __future__ import annotations

import argparse
import json

from teleop_live.cli.options import zenoh_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("listen", help="count the state messages of a running sim")
    zenoh_args(p, listen=False)
    p.add_argument("--duration", type=float, default=5.0, help="seconds to count")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for a first state")
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_listen)


def cmd_listen(args: argparse.Namespace) -> int:
    from teleop_live.live import bus  # noqa: PLC0415
    from teleop_live.live.children import be_nice  # noqa: PLC0415
    from teleop_live.live.processes import run_listener  # noqa: PLC0415

    conf = bus.client_config(args.zenoh_config, args.zenoh_connect)
    be_nice(args.nice)
    summary = run_listener(
        conf, args.prefix, args.duration, wait=args.wait, summary_file=args.summary_file
    )
    if args.summary_file is None:
        print(json.dumps(summary), flush=True)
    return 0 if summary["received"] else 1
