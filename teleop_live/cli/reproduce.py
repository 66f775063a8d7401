"""``teleop-live reproduce``: the paper's Section IV, rerun, redrawn and judged
(:mod:`teleop_live.reproduce`)."""

from __future__ import annotations

import argparse

from teleop_live.core.errors import ConfigError


def cmd_reproduce(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    from teleop_live.reproduce import reproduce  # noqa: PLC0415 (the simulation: when run)

    metrics = reproduce(args.out, quick=args.quick, jobs=args.jobs)
    for c in metrics["claims"].values():
        if "verdict_at_preset" in c:  # claim (b): over its window, and at the preset
            where = f" for {c['window_text']}" if c["window_text"] else " over the window"
            print(
                f"{c['verdict']}{where}, {c['verdict_at_preset']} at the preset "
                f"{c['preset_text']}: {c['claim']}"
            )
        else:
            print(f"{c['verdict']}: {c['claim']}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's Section IV: figures and a report")
    p.add_argument("--out", default="reproduce_out", help="output folder (default ./reproduce_out)")
    p.add_argument("--quick", action="store_true", help="2 s runs (a pipeline check, for tests)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    p.set_defaults(func=cmd_reproduce)
