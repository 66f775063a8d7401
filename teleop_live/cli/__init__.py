"""The ``teleop-live`` command line: one module per subcommand.

Each module of :data:`COMMAND_MODULES` defines ``register(subparsers)``, which adds its
subcommand's parser (and imports nothing heavy: the simulation is imported by the handler);
the handler it sets returns the exit status. A :class:`~teleop_live.core.errors.TeleopError` (bad
scenario, URDF, argument) prints one line and exits 2; there is no traceback for a user's
mistake.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from teleop_live import __version__
from teleop_live.core.errors import TeleopError

LIVE_COMMAND_MODULES = (
    "teleop_live.cli.serve",
    "teleop_live.cli.sim",
    "teleop_live.cli.dashboard",
    "teleop_live.cli.listen",
    "teleop_live.cli.router",
    "teleop_live.cli.node",
    "teleop_live.cli.tls",
)
"""The live subcommands (also ``python -m teleop_live.cli.live``, how ``serve`` starts its
children)."""

COMMAND_MODULES = (
    "teleop_live.cli.run",
    *LIVE_COMMAND_MODULES,
    "teleop_live.cli.reproduce",
    "teleop_live.cli.compare",
    "teleop_live.cli.sweep",
    "teleop_live.cli.bench",
)


def register_all(sub: argparse._SubParsersAction, modules: tuple[str, ...]) -> None:
    """Add the subcommands of ``modules`` (one left out if it needs a part not installed)."""
    for name in modules:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if name.startswith(exc.name or "\0"):
                continue  # that part is not installed in this build
            raise
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="teleop-live",
        description="A live lab for delayed bilateral teleoperation.",
    )
    parser.add_argument("--version", action="version", version=f"teleop-live {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    register_all(sub, COMMAND_MODULES)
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
