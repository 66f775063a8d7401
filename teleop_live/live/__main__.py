"""``python -m teleop_live.live sim|dashboard|listen|serve ...``: the live commands alone.

``serve`` starts its children this way, so they load only the live part of the package.
"""

from __future__ import annotations

import argparse
import sys

from teleop_live.errors import TeleopError
from teleop_live.live.commands import register


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m teleop_live.live")
    register(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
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
