"""``teleop-live run``: a scenario as fast as possible, a recording, metrics, figures."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from teleop_live.core.errors import ConfigError


def cmd_run(args: argparse.Namespace) -> int:
    from teleop_live.run.metrics import format_metrics  # noqa: PLC0415 (pinocchio only when run)
    from teleop_live.run.recordings.npz import SUFFIXES  # noqa: PLC0415
    from teleop_live.run.runner import simulate, summary  # noqa: PLC0415
    from teleop_live.spec.scenario import load_scenario  # noqa: PLC0415

    scenario = load_scenario(args.scenario)
    if args.controller:
        scenario = scenario.with_controller(args.controller)
    if args.duration is not None:
        if not (args.duration > 0 and math.isfinite(args.duration)):
            raise ConfigError(f"--duration must be > 0 s, got {args.duration}")
        scenario = scenario.with_duration(args.duration)
    if args.out is not None and Path(args.out).suffix.lower() not in SUFFIXES:
        raise ConfigError(f"--out must end in .npz, .csv or .mcap, got '{args.out}'")
    if args.ros2 and (args.out is None or Path(args.out).suffix.lower() != ".mcap"):
        raise ConfigError("--ros2 writes a rosbag2 recording: it needs --out FILE.mcap")
    from teleop_live.engine.simulation import Simulation  # noqa: PLC0415

    start = Simulation(scenario)
    for note in start.notes():
        print(note, file=sys.stderr)
    try:
        writer = None
        if args.ros2:
            from teleop_live.ros2.bag import Ros2BagRecorder  # noqa: PLC0415

            writer = Ros2BagRecorder
        sim, rec, error = simulate(
            scenario, args.out, progress=sys.stderr.isatty() and not args.json, writer=writer,
            sim=start, annotate=_field if args.field else None,
        )  # fmt: skip
    except KeyboardInterrupt:
        if args.out:
            print(f"\ninterrupted: the recording so far is in {args.out}", file=sys.stderr)
        raise
    m = summary(sim, rec, error)
    if args.field:
        m["field"] = rec.meta["field"]
    if args.json:
        print(json.dumps(m, indent=2))
    else:
        print(
            f"scenario {m['scenario']}, controller {m['controller']}: {m['samples']} samples, "
            f"{m['duration']:.3f} s simulated"
        )
        print(format_metrics(m))
        bc, rc = m["barrier_clamps"], m["robust_capped"]
        if m["recovery"] == "none":
            print(f"barrier crossings (D clamped): master {bc['master']}, slave {bc['slave']}")
        else:
            print(
                f"recovery {m['recovery']}: steps below the barrier floor {bc['master']} / "
                f"{bc['slave']}, robust gain capped {rc['master']} / {rc['slave']} (m / s)"
            )
        if args.field:
            from teleop_live.run.field import format_field  # noqa: PLC0415

            print(format_field(m["field"]))
        if args.out:
            print(f"recording: {args.out}")
    if args.figures:
        from teleop_live.run.figures import write_run_figures  # noqa: PLC0415

        files = write_run_figures(rec.arrays(), rec.meta, Path(args.figures))
        print(
            f"figures: {', '.join(str(f) for f in files)}",
            file=sys.stderr if args.json else sys.stdout,
        )
    if error:
        print(f"teleop-live: error: {error}", file=sys.stderr)
        return 1
    return 0


def _field(arrays: dict[str, Any], meta: dict[str, Any]) -> dict[str, Any]:
    """--field: the field's metrics of the run, for its meta (docs/compare.md)."""
    from teleop_live.run.field import field_metrics  # noqa: PLC0415

    return {"field": field_metrics(arrays, meta)}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario headless, as fast as possible")
    p.add_argument("scenario", help="scenario TOML file, or a preset name (paper_sim, ...)")
    p.add_argument("--controller", help="override the scenario's controller")
    p.add_argument("--duration", type=float, help="override the duration, s")
    p.add_argument("--out", help="write the recording here (.npz, .csv or .mcap)")
    p.add_argument(
        "--ros2",
        action="store_true",
        help="with --out FILE.mcap: a rosbag2 recording (CDR, ros2msg schemas; the live "
        "--ros2 topics; ros2 bag info/play take it; docs/ros2.md)",
    )
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument(
        "--field",
        action="store_true",
        help="also the field's metrics (tracking, force tracking, drift, free speed, contact, "
        "energy; docs/compare.md), printed after the paper's and, with --out, in the "
        'recording\'s meta under "field"',
    )
    p.add_argument("--figures", metavar="DIR", help="write the run's figures (PNG) into DIR")
    p.set_defaults(func=cmd_run)
