"""``teleop-live node master|slave [SCENARIO]``: one side of a split deployment.

One arm, its half of the controller and its end of the delayed channel
(:class:`~teleop_live.nodes.node.NodeServer`), a client of the router, paced to this machine's
clock.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from teleop_live.cli.options import rate_arg, record_dir_arg, scenario_dir_arg
from teleop_live.core.errors import TeleopError
from teleop_live.nodes.config import CLOCKS, NODE_RATE_HZ, NODE_WAKE_PERIOD, NodeConfig
from teleop_live.ros2 import cli as ros2_cli
from teleop_live.spec.row import SIDES
from teleop_live.wire import schema


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "node",
        help="run one side (master or slave) of a split deployment",
        description="One arm, its half of the controller and its end of the delayed channel, "
        "paced to this machine's clock, exchanging samples with the other node over Zenoh.",
    )
    p.add_argument("side", choices=SIDES)
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    p.add_argument(
        "--zenoh-connect", metavar="ENDPOINT",
        help="the router to connect to (default tcp/127.0.0.1:7447)",
    )  # fmt: skip
    p.add_argument(
        "--zenoh-config", metavar="FILE",
        help="Zenoh client config used as is (e.g. web_config/zenoh/tls/master.json5)",
    )  # fmt: skip
    p.add_argument("--prefix", default=schema.DEFAULT_PREFIX, help="key-expression prefix")
    rate_arg(p, NODE_RATE_HZ)
    p.add_argument(
        "--link-timeout", type=float, default=NodeConfig.link_timeout, metavar="S",
        help="s without a sample before the link is down and the safe law acts (2; a node "
        "that dies is seen at once by its liveliness token)",
    )  # fmt: skip
    p.add_argument(
        "--wake-period", type=float, default=NODE_WAKE_PERIOD, metavar="S",
        help="the loop wakes at most this often, taking the steps due and sending them in "
        f"one frame ({NODE_WAKE_PERIOD:g})",
    )  # fmt: skip
    p.add_argument(
        "--wait-for-slave", type=float, default=NodeConfig.wait_for_slave, metavar="S",
        help="master: s to wait for the slave before starting alone (30)",
    )  # fmt: skip
    p.add_argument(
        "--clock", choices=tuple(CLOCKS), default=NodeConfig.clock,
        help="the clock grid: monotonic (one host, default) or realtime (synchronised hosts)",
    )  # fmt: skip
    p.add_argument("--out", metavar="FILE.npz", help="record this side's samples (.npz, .csv)")
    ros2_cli.add_args(p)
    scenario_dir_arg(p)
    record_dir_arg(p)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument(
        "--until", type=float, metavar="S", help="stop once the session's simulated time is S"
    )
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_node)


def cmd_node(args: argparse.Namespace) -> int:
    from teleop_live.live import bus  # noqa: PLC0415
    from teleop_live.live.children import default_scenario, scenario_dirs  # noqa: PLC0415
    from teleop_live.live.config import ServerConfig  # noqa: PLC0415
    from teleop_live.live.processes import stop_on_signals, write_json  # noqa: PLC0415
    from teleop_live.nodes.launch import format_node_summary, node_channel, open_client  # noqa: PLC0415
    from teleop_live.nodes.node import NodeServer  # noqa: PLC0415 (pinocchio only when run)

    if args.out is not None and Path(args.out).suffix.lower() not in (".npz", ".csv"):
        raise TeleopError(f"--out must end in .npz or .csv, got '{args.out}'")
    conf = bus.routed_client_config(args.zenoh_config, args.zenoh_connect)
    config = ServerConfig(
        prefix=args.prefix, publish_hz=args.rate_hz, scenario_dirs=scenario_dirs(args.scenario_dir),
        record_dir=args.record_dir, ros2=ros2_cli.config(args, args.side),
        wake_period=args.wake_period,
        deadline_tolerance=max(ServerConfig.deadline_tolerance, 2 * args.wake_period),
    )  # fmt: skip
    node_config = NodeConfig(
        side=args.side, link_timeout=args.link_timeout, wait_for_slave=args.wait_for_slave,
        clock=args.clock,
    )  # fmt: skip
    scenario = args.scenario or default_scenario()
    with stop_on_signals() as stop:
        session = open_client(conf)
        try:
            server = NodeServer(session, scenario, config, node_config, owns_session=True)
        except BaseException:
            session.close()
            raise
        if args.out:
            server.record()
        with server:
            if not args.quiet:
                sim = server.sim
                print(
                    f"teleop-live node {args.side}: {sim.scenario.sim.name} at "
                    f"{1 / sim.dt:.0f} Hz, samples on {server.key(node_channel(args.side))}",
                    flush=True,
                )
            write_json(args.ready_file, {"ready": True})
            deadline = None if args.duration is None else time.monotonic() + args.duration
            while not stop.is_set() and server.running:
                if args.until is not None and server.sim.t >= args.until:
                    break
                left = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
                if left <= 0:
                    break
                stop.wait(left)
        summary = server.summary()
    if args.out:
        server.save_recording(args.out)
    write_json(args.summary_file, summary)
    if not args.quiet:
        print(format_node_summary(summary), flush=True)
    if summary["error"]:
        raise TeleopError(f"the {args.side} loop stopped: {summary['error']}")
    return 0
