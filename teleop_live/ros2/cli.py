"""The ``--ros2`` options of ``sim``, ``serve`` and ``node``, and how serve forwards them."""

from __future__ import annotations

import argparse

from teleop_live.ros2.config import Ros2Config, default_domain_id


def add_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("ROS 2 (rmw_zenoh; docs/ros2.md)")
    g.add_argument(
        "--ros2",
        action="store_true",
        help="also join the ROS 2 graph on the same Zenoh session, in rmw_zenoh's format: "
        "joint states, /clock, /tf, the descriptions and the constraint signals out; the "
        "human wrench, delays and pause in",
    )
    g.add_argument(
        "--ros-domain-id",
        type=int,
        default=None,
        metavar="N",
        help="ROS_DOMAIN_ID (default: the ROS_DOMAIN_ID environment variable, else 0)",
    )
    g.add_argument(
        "--ros-namespace", default="/", metavar="NS", help="the node's namespace (default /)"
    )
    g.add_argument(
        "--ros2-rate",
        type=float,
        default=Ros2Config.rate,
        metavar="HZ",
        help="joint states and /clock per wall second (default 100; at most "
        "one per step: 1000 at speed 1)",
    )
    g.add_argument(
        "--ros2-signal-rate",
        type=float,
        default=Ros2Config.signal_rate,
        metavar="HZ",
        help="/tf, the F_h and F_e wrenches, the constraint signals and the delays per "
        "wall second (default 50)",
    )
    g.add_argument(
        "--ros2-input-timeout",
        type=float,
        default=Ros2Config.input_timeout,
        metavar="S",
        help="a human wrench or effort that stops arriving gives zero force after this "
        "(default 0.5 s)",
    )


def config(args: argparse.Namespace, side: str | None = None) -> Ros2Config | None:
    """The Ros2Config of the parsed options (None without ``--ros2``); ``side``: a split
    node's (it publishes its own arm; the master node /clock and takes the inputs)."""
    if not args.ros2:
        return None
    common = {
        "domain_id": default_domain_id() if args.ros_domain_id is None else args.ros_domain_id,
        "namespace": args.ros_namespace,
        "rate": args.ros2_rate,
        "signal_rate": args.ros2_signal_rate,
        "input_timeout": args.ros2_input_timeout,
    }
    if side is None:
        return Ros2Config(**common)
    return Ros2Config(
        **common, node_name=f"teleop_{side}", sides=(side,), clock=side == "master",
        inputs=side == "master", pause=False,
    )  # fmt: skip


def argv(args: argparse.Namespace) -> list[str]:
    """The options again, for a child process (empty without ``--ros2``)."""
    if not args.ros2:
        return []
    out = [
        "--ros2", "--ros-namespace", args.ros_namespace, "--ros2-rate", str(args.ros2_rate),
        "--ros2-signal-rate", str(args.ros2_signal_rate),
        "--ros2-input-timeout", str(args.ros2_input_timeout),
    ]  # fmt: skip
    if args.ros_domain_id is not None:
        out += ["--ros-domain-id", str(args.ros_domain_id)]
    return out
