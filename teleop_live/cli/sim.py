"""``teleop-live sim``: only the live simulation server, on Zenoh."""

from __future__ import annotations

import argparse

from teleop_live.cli.options import rate_arg, record_dir_arg, scenario_dir_arg, zenoh_args
from teleop_live.ros2 import cli as ros2_cli


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run only the live simulation server (Zenoh)")
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    zenoh_args(p, listen=True)
    rate_arg(p)
    p.add_argument("--speed", type=float, default=1.0, help="initial speed factor")
    scenario_dir_arg(p)
    record_dir_arg(p)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    ros2_cli.add_args(p)
    p.set_defaults(func=cmd_sim)


def cmd_sim(args: argparse.Namespace) -> int:
    from teleop_live.live import bus  # noqa: PLC0415
    from teleop_live.live.children import default_scenario, scenario_dirs  # noqa: PLC0415
    from teleop_live.live.config import ServerConfig  # noqa: PLC0415
    from teleop_live.live.launch import format_sim_summary  # noqa: PLC0415
    from teleop_live.live.processes import run_sim  # noqa: PLC0415 (pinocchio only when run)

    if args.zenoh_config is None:
        bus.ensure_free(bus.embedded_endpoint(args.zenoh_listen))
    conf = bus.sim_config(args.zenoh_config, args.zenoh_listen)
    config = ServerConfig(
        prefix=args.prefix,
        publish_hz=args.rate_hz,
        speed=args.speed,
        scenario_dirs=scenario_dirs(args.scenario_dir),
        record_dir=args.record_dir,
        ros2=ros2_cli.config(args),
    )
    summary = run_sim(
        conf, args.scenario or default_scenario(), config, duration=args.duration,
        ready_file=args.ready_file, summary_file=args.summary_file, quiet=args.quiet,
    )  # fmt: skip
    if not args.quiet:
        print(format_sim_summary(summary), flush=True)
    return 0
