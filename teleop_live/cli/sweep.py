"""``teleop-live sweep``: a grid of scenario keys, run on a process pool or a Dask cluster.

    teleop-live sweep SCENARIO --set KEY=VALUES [--set ...] [--controllers a,b]
        [--duration S] [--seeds N] [--jobs N] [--dask ADDRESS|local] [--resume] --out DIR

Every value is validated by the scenario loader before any run starts (exit 2 naming the key
and value). Writes DIR/results.csv (row by row), DIR/sweep.json and, for one or two swept
keys, DIR/sweep.png; prints runs per second and the measured speed-up. Exit status 0, 1 if
some run failed (not diverged: a diverged run is a result), 130 on Ctrl-C (finished rows are
kept; --resume runs the rest).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from teleop_live.core.errors import ConfigError

if TYPE_CHECKING:
    from teleop_live.sweep.grid import SweepPlan

MAX_LISTED = 12
"""Violating points listed per controller in the summary."""


def plan_from_args(args: argparse.Namespace) -> SweepPlan:
    """The validated plan of the command line (ConfigError names the first problem)."""
    from teleop_live.sweep.grid import plan_sweep  # noqa: PLC0415 (the simulation: when run)
    from teleop_live.sweep.values import parse_set  # noqa: PLC0415

    if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
        raise ConfigError(f"--duration must be > 0 s, got {args.duration}")
    axes = [parse_set(s) for s in args.set or []]
    controllers = [c.strip() for c in args.controllers.split(",")] if args.controllers else None
    if controllers is not None and not all(controllers):
        raise ConfigError(f"--controllers '{args.controllers}' has an empty name")
    return plan_sweep(args.scenario, axes, controllers, args.seeds, args.duration)


def violations(plan: SweepPlan, rows: list[dict[str, str]]) -> list[str]:
    """Per controller, the points where some sample left the envelope."""
    from teleop_live.sweep.worker import FINISHED  # noqa: PLC0415

    lines = []
    for ctrl in plan.controllers:
        bad = [
            ", ".join(f"{k}={r[k]}" for k in plan.keys) or "the scenario"
            for r in rows
            if r.get("controller") == ctrl
            and r.get("status") in FINISHED
            and int(r["master.outside_samples"]) + int(r["slave.outside_samples"]) > 0
        ]
        bad = list(dict.fromkeys(bad))  # one entry per point, whatever the seeds
        listed = "; ".join(bad[:MAX_LISTED]) + (
            f"; ... {len(bad) - MAX_LISTED} more" if len(bad) > MAX_LISTED else ""
        )
        lines.append(f"  {ctrl}: {listed if bad else 'none'}")
    return lines


def cmd_sweep(args: argparse.Namespace) -> int:
    from teleop_live.sweep.executors import make_executor  # noqa: PLC0415
    from teleop_live.sweep.run import run_sweep, summary_lines  # noqa: PLC0415

    plan = plan_from_args(args)  # everything validated before any process starts
    if args.speedup_sample < 0:
        raise ConfigError(f"--speedup-sample must be >= 0, got {args.speedup_sample}")
    out = Path(args.out)
    with make_executor(args.jobs, args.dask) as executor:
        outcome = run_sweep(
            plan,
            out,
            executor,
            resume=args.resume,
            speedup_sample=args.speedup_sample,
        )
    for line in summary_lines(outcome):
        print(line)
    if outcome.interrupted:
        return 130
    print("samples outside the envelope (some |xi_j| >= 1) at:")
    for line in violations(plan, outcome.rows):
        print(line)
    from teleop_live.sweep.figures import plot_sweep  # noqa: PLC0415 (matplotlib: when drawing)

    figure = plot_sweep(plan, outcome.rows, out / "sweep.png")
    print(f"results: {out / 'results.csv'}" + (f", figure: {figure}" if figure else ""))
    if figure is None:
        print("(no figure: figures are drawn for one or two swept keys)")
    return 1 if outcome.failed else 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid of scenario keys (process pool or Dask), results.csv and a figure",
        description=(
            "Run the cartesian product of --set values x controllers x seeds, each a normal "
            "run; one row per run in DIR/results.csv."
        ),
    )
    p.add_argument("scenario", help="scenario TOML file, or a preset name (paper_sim, ...)")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUES",
        help="a dotted scenario key and its values: a list (60,70,80), a range "
        'start:stop:step (10:200:10, stop included), TOML values ([1.0,1.2], "x") or bare '
        "words (none,reseed); repeat for more keys",
    )
    p.add_argument("--controllers", help="comma-separated controllers (default the scenario's)")
    p.add_argument("--duration", type=float, help="override every run's duration, s")
    p.add_argument(
        "--seeds", type=int, default=1, help="seeds per point: s0, s0+1, ... (s0 the scenario's)"
    )
    p.add_argument("--jobs", type=int, help="local worker processes (default: the core count)")
    p.add_argument(
        "--dask",
        metavar="ADDRESS|local",
        help="run on a Dask scheduler (tcp://host:port) or on a LocalCluster of --jobs workers",
    )
    p.add_argument("--resume", action="store_true", help="keep DIR's finished rows, run the rest")
    p.add_argument(
        "--speedup-sample",
        type=int,
        default=2,
        metavar="K",
        help="runs re-run alone after the sweep to measure the speed-up (default 2, 0: skip)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=cmd_sweep)
