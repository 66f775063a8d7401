"""Options shared by several subcommands: Zenoh, ``--rate-hz``, ``--scenario-dir``,
``--record-dir``."""

from __future__ import annotations

import argparse

from teleop_live.live.config import ServerConfig
from teleop_live.wire import schema


def zenoh_args(p: argparse.ArgumentParser, *, listen: bool) -> None:
    """``--zenoh-config``, ``--zenoh-listen`` (the sim) or ``--zenoh-connect`` (a client),
    and ``--prefix``."""
    p.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="Zenoh JSON5 config used as is "
        "(default: the embedded loopback peer, web_config/zenoh/embedded.json5)",
    )
    if listen:
        p.add_argument(
            "--zenoh-listen",
            metavar="ENDPOINT",
            help="endpoint the embedded sim listens on (default tcp/127.0.0.1:7447)",
        )
    else:
        p.add_argument(
            "--zenoh-connect",
            metavar="ENDPOINT",
            help="endpoint of the sim to connect to (default tcp/127.0.0.1:7447)",
        )
    p.add_argument("--prefix", default=schema.DEFAULT_PREFIX, help="key-expression prefix")


def scenario_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="a directory whose .toml files a Zenoh 'scenario' command may load by path "
        "(repeatable; default none: only presets load, by name)",
    )


def record_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--record-dir",
        metavar="DIR",
        help="where recordings started from the dashboard (a Zenoh 'record' command) are "
        "written (default: a temporary directory, removed when the sim stops)",
    )


def rate_arg(p: argparse.ArgumentParser, default: float | None = ServerConfig.publish_hz) -> None:
    """``--rate-hz``: the server's state messages a second (its default: ServerConfig's; a
    split node's: NODE_RATE_HZ; serve's: None, each process its own)."""
    shown = "" if default is None else f" (default {default:g})"
    p.add_argument(
        "--rate-hz", type=float, default=default, help=f"state messages per second{shown}"
    )
