"""``teleop-live reproduce``: the paper's Section IV, rerun, redrawn and judged.

Runs the matrix of :mod:`.runs` in parallel, reads the recordings back, draws the figures of
:mod:`.figures` and writes ``report.md`` and ``metrics.json`` (:mod:`.report`), with a verdict
per claim of the paper (:mod:`.claims`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from teleop_live.errors import ConfigError


def reproduce(out: str | Path, quick: bool = False, jobs: int = 2) -> dict[str, Any]:
    """Run everything into ``out``; return the metrics written to ``out/metrics.json``."""
    # Imported here, not at the top: the CLI imports this package for every command, and
    # matplotlib and the simulation are too slow to load for `teleop-live --help`.
    from teleop_live.recording import read_recording  # noqa: PLC0415
    from teleop_live.reproduce.figures import make_figures  # noqa: PLC0415
    from teleop_live.reproduce.report import (  # noqa: PLC0415
        build_metrics,
        run_entry,
        write_metrics,
        write_report,
    )
    from teleop_live.reproduce.runs import run_all, run_matrix  # noqa: PLC0415

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = run_matrix(quick)
    start = time.perf_counter()
    results = run_all(specs, out, jobs=jobs)
    sim_wall = time.perf_counter() - start
    entries, recs, metas = {}, {}, {}
    for r in results:
        arrays, meta = read_recording(r.path)
        entries[r.spec.key] = run_entry(r.spec, arrays, meta, r.error)
        recs[r.spec.key] = (arrays, meta)
        metas[r.spec.key] = meta
    metrics = build_metrics(entries, quick)
    write_metrics(out / "metrics.json", metrics)
    fig_start = time.perf_counter()
    figures = make_figures(recs, out / "figures")
    fig_wall = time.perf_counter() - fig_start
    wall = (
        f"{sim_wall + fig_wall:.1f} s ({sim_wall:.1f} s for {len(specs)} runs with "
        f"{jobs} job(s), {fig_wall:.1f} s for {len(figures)} figures); varies per machine."
    )
    write_report(out / "report.md", metrics, metas, figures, wall)
    print(f"reproduce: {wall}", file=sys.stderr)
    print(f"report: {out / 'report.md'}", file=sys.stderr)
    return metrics


def cmd_reproduce(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    metrics = reproduce(args.out, quick=args.quick, jobs=args.jobs)
    for c in metrics["claims"].values():
        print(f"{c['verdict']}: {c['claim']}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's Section IV: figures and a report")
    p.add_argument("--out", default="reproduce_out", help="output folder (default ./reproduce_out)")
    p.add_argument("--quick", action="store_true", help="2 s runs (a pipeline check, for tests)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    p.set_defaults(func=cmd_reproduce)
