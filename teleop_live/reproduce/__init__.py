"""The paper's Section IV, rerun, redrawn and judged (``teleop-live reproduce``,
:mod:`teleop_live.cli.reproduce`).

Runs the matrix of :mod:`.runs` in parallel, reads the recordings back, draws the figures of
:mod:`.figures` and writes ``report.md`` and ``metrics.json`` (:mod:`.report`), with a verdict
per claim of the paper (:mod:`.claims`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any


def reproduce(out: str | Path, quick: bool = False, jobs: int = 2) -> dict[str, Any]:
    """Run everything into ``out``; return the metrics written to ``out/metrics.json``."""
    # Imported here, not at the top: matplotlib and the simulation are slow to load, and a
    # caller may want only claim_b_window or WINDOW_FIGURE.
    from teleop_live.reproduce.figures import make_figures  # noqa: PLC0415
    from teleop_live.reproduce.report import (  # noqa: PLC0415
        build_metrics,
        run_entry,
        write_metrics,
        write_report,
    )
    from teleop_live.reproduce.runs import run_all, run_matrix  # noqa: PLC0415
    from teleop_live.run.recordings.npz import read_recording  # noqa: PLC0415

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = run_matrix(quick)
    start = time.perf_counter()
    results = run_all(specs, out, jobs=jobs)
    sim_wall = time.perf_counter() - start
    sweep_start = time.perf_counter()
    window, window_runs = claim_b_window(out, quick, jobs)
    sweep_wall = time.perf_counter() - sweep_start
    entries, recs, metas = {}, {}, {}
    for r in results:
        arrays, meta = read_recording(r.path)
        entries[r.spec.key] = run_entry(r.spec, arrays, meta, r.error)
        recs[r.spec.key] = (arrays, meta)
        metas[r.spec.key] = meta
    metrics = build_metrics(entries, quick, window)
    write_metrics(out / "metrics.json", metrics)
    fig_start = time.perf_counter()
    figures = make_figures(recs, out / "figures")
    fig_wall = time.perf_counter() - fig_start
    wall = (
        f"{sim_wall + sweep_wall + fig_wall:.1f} s ({sim_wall:.1f} s for {len(specs)} runs "
        f"with {jobs} job(s), {sweep_wall:.1f} s for the {window_runs} runs of the K1 sweep "
        f"and its figure, {fig_wall:.1f} s for {len(figures)} figures); varies per machine."
    )
    write_report(out / "report.md", metrics, metas, figures, wall, WINDOW_FIGURE)
    print(f"reproduce: {wall}", file=sys.stderr)
    print(f"report: {out / 'report.md'}", file=sys.stderr)
    return metrics


WINDOW_FIGURE = "claim_b_window.png"
"""The K1 sweep's figure, in <out>/figures/."""


def claim_b_window(out: Path, quick: bool, jobs: int) -> tuple[dict[str, Any], int]:
    """Run the claim (b) sweep into ``out/sweep_claim_b`` (replacing an earlier one), draw its
    figure, and judge it from the rows read back from its results.csv."""
    from teleop_live.reproduce.window import CLAIM_B, judge_window, preset_value  # noqa: PLC0415
    from teleop_live.spec.scenario import load_scenario  # noqa: PLC0415
    from teleop_live.sweep import InlineExecutor, PoolExecutor, plan_sweep, run_sweep  # noqa: PLC0415
    from teleop_live.sweep.figures import plot_sweep  # noqa: PLC0415
    from teleop_live.sweep.results import RESULTS, read_results  # noqa: PLC0415

    sweep = CLAIM_B
    plan = plan_sweep(
        sweep.scenario,
        sweep.axes(quick),
        controllers=["proposed", "nftsm"],
        duration=sweep.run_duration(quick),
    )
    folder = out / "sweep_claim_b"
    executor = PoolExecutor(jobs) if jobs > 1 else InlineExecutor()
    with executor:
        run_sweep(plan, folder, executor, overwrite=True, speedup_sample=0, progress=False,
                  log=lambda s: print(s, file=sys.stderr, flush=True))  # fmt: skip
    rows = read_results(folder / RESULTS)
    preset = preset_value(load_scenario(sweep.scenario), sweep.key)
    window = judge_window(rows, sweep, quick, preset)
    first = window["groups"][0]
    plot_sweep(
        plan,
        rows,
        out / "figures" / WINDOW_FIGURE,
        highlight=first["window"],
        highlight_label="claim (b) holds",
    )
    return window, len(plan.points)
