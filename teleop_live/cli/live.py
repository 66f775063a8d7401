"""``python -m teleop_live.cli.live sim|dashboard|listen|serve|router|node|tls ...``: the live
commands alone (their parsers: :data:`teleop_live.cli.LIVE_COMMAND_MODULES`).

``serve`` starts its children this way, so they load only the live part of the package.
"""

from __future__ import annotations

import argparse
import sys

from teleop_live.cli import LIVE_COMMAND_MODULES, register_all
from teleop_live.core.errors import TeleopError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m teleop_live.cli.live")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    register_all(sub, LIVE_COMMAND_MODULES)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except TeleopError as exc:
        print(f"teleop-live {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
