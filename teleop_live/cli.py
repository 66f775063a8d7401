"""The ``teleop-live`` command line.

Subcommands come from modules that each define ``register(subparsers)``; the handler they set
returns the exit status. A :class:`~teleop_live.errors.TeleopError` (bad scenario, URDF,
argument) prints one line and exits 2; there is no traceback for a user's mistake.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from teleop_live import __version__
from teleop_live.errors import TeleopError

COMMAND_MODULES = (
    "teleop_live.runner",
    "teleop_live.live.commands",
    "teleop_live.reproduce",
    "teleop_live.sweep.command",
    "teleop_live.bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teleop-live",
        description="A live lab for delayed bilateral teleoperation.",
    )
    parser.add_argument("--version", action="version", version=f"teleop-live {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if name.startswith(exc.name or "\0"):
                continue  # that part is not installed in this build
            raise
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except TeleopError as exc:
        print(f"teleop-live: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("teleop-live: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
