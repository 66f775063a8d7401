"""``teleop-live bench``: performance figures: the core step cost of every law against
the bare pinocchio loop (:mod:`teleop_live.bench.core`), or the live server, the split nodes, a
command flood, the encoders (:mod:`teleop_live.bench.live` and its siblings)."""

from __future__ import annotations

import argparse
import json
import sys


def cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "live":
        from teleop_live.bench.live import main as live_main  # noqa: PLC0415

        return live_main(args)
    if args.what == "split":
        from teleop_live.bench.split import main as split_main  # noqa: PLC0415

        return split_main(args)
    if args.what == "flood":
        from teleop_live.bench.flood import main as flood_main  # noqa: PLC0415

        return flood_main(args)
    if args.what == "encode":
        from teleop_live.bench.encode import main as encode_main  # noqa: PLC0415

        return encode_main(args)
    from teleop_live.bench.core import ARMS, report, run_core  # noqa: PLC0415 (pinocchio: when run)

    extra = tuple(c for c in (args.controllers or "").split(",") if c.strip())
    arms = tuple(a for a in args.arms.split(",") if a.strip()) if args.arms else ARMS
    unknown = sorted(set(arms) - set(ARMS))
    if unknown:
        print(f"bench: unknown arm {unknown[0]} (known: {', '.join(ARMS)})", file=sys.stderr)
        return 2
    results = run_core(args.steps, args.repeats, not args.json, extra, arms)
    if args.json:
        print(json.dumps(results, indent=2, default=str))
    else:
        print(report(results))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="performance figures (core step cost, or the live server)")
    p.add_argument(
        "what", nargs="?", choices=("core", "live", "encode", "split", "flood"), default="core"
    )
    p.add_argument("--steps", type=int, default=2000, help="steps per measurement (core)")
    p.add_argument("--repeats", type=int, default=3, help="repeats, best kept (core)")
    p.add_argument("--duration", type=float, default=60.0, help="seconds of live run (live, split)")
    p.add_argument("--scenario", default="sandbox", help="scenario of the live run (live, split)")
    p.add_argument(
        "--load", type=int, default=0, metavar="N",
        help="busy-loop processes beside the deployment (split; 2: the overload test)",
    )  # fmt: skip
    p.add_argument("--speed", type=float, default=1.0, help="speed factor of the live run (live)")
    p.add_argument("--split", action="store_true", help="flood: the split deployment's command key")
    p.add_argument(
        "--quiet-s", type=float, default=10.0, help="flood: seconds of the quiet phase before"
    )
    p.add_argument(
        "--ros2", action="store_true",
        help="the live run with --ros2, measured by a ROS 2 subscriber too (live)",
    )  # fmt: skip
    p.add_argument(
        "--ros2-rate", type=float, default=100.0, help="the --ros2 rate, Hz (live; default 100)"
    )
    p.add_argument(
        "--controllers", default="", metavar="SPECS",
        help="core: comma-separated laws to measure beside the default one (instead of "
        "every shipped law): path/to/law.py:ClassName, module:ClassName or a plugin's name",
    )  # fmt: skip
    p.add_argument(
        "--arms", default="", metavar="NAMES",
        help="core: comma-separated arms (default all: planar_2dof,phantom_3dof,so101,ur5e; "
        "the growth table needs all)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_bench)
