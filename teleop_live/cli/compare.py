"""``teleop-live compare``: every shipped law (and any user law named) on the same tasks,
side by side: stability, tracking, force tracking, drift, Z-width, passivity and
transparency, in ``OUT/report.md`` (:mod:`teleop_live.compare`, docs/compare.md)."""

from __future__ import annotations

import argparse

from teleop_live.core.errors import ConfigError


def _floats(text: str | None, what: str) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"{what} must be comma-separated numbers, got {text!r}") from None


def cmd_compare(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    from teleop_live.compare import compare  # noqa: PLC0415 (the simulation: when run)
    from teleop_live.compare.report import table  # noqa: PLC0415

    controllers = [c.strip() for c in args.controllers.split(",")] if args.controllers else None
    results = compare(
        args.out, controllers, _floats(args.delays, "--delays"), quick=args.quick,
        jobs=args.jobs, dask=args.dask,
    )  # fmt: skip
    print("\n".join(table(results)))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare", help="every law on the same tasks: stability and transparency, a report"
    )
    p.add_argument(
        "--controllers", help="comma-separated: user laws (FILE.py:Class) run beside the shipped"
    )
    p.add_argument("--delays", help="comma-separated one-way delays, s (default 0,0.1,0.2,0.5,1)")
    p.add_argument("--quick", action="store_true", help="delays 0, 0.2, 0.5 s, shorter runs")
    p.add_argument("--out", default="compare_out", help="output folder (default ./compare_out)")
    p.add_argument("--jobs", type=int, help="local worker processes (default: the core count)")
    p.add_argument("--dask", metavar="ADDR", help="a Dask scheduler (tcp://host:port) or 'local'")
    p.set_defaults(func=cmd_compare)
