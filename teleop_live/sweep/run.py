"""Driving a sweep: skip what is done, run the rest, write each row, measure the speed-up.

:func:`run_sweep` is the whole sweep for the CLI and for ``reproduce``. Rows go to
``results.csv`` as runs finish (flushed line by line), so Ctrl-C keeps every finished run;
``--resume`` keeps the finished rows of an earlier session (``ok`` and ``diverged``; a
``failed`` run is run again) and runs only the rest. ``sweep.json`` records what the rows
depend on; a resume against another scenario file or duration is refused.

The speed-up from 1 to N jobs is measured, not assumed: once the sweep is over, a few of its
runs are run again *alone* on the same executor (nothing else running). Their wall time alone
over their wall time in the sweep is the contention factor c (< 1 when parallel runs slowed
each other); the 1-job time of the sweep is estimated as the sum of every run's wall time in
the sweep times c, and the speed-up is that over the sweep's measured wall time (which
includes starting the pool's workers). The re-runs double as a determinism check: their
metrics must equal their rows bit for bit.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from teleop_live import __version__
from teleop_live.core.errors import ConfigError
from teleop_live.sweep.executors import Executor
from teleop_live.sweep.grid import Point, SweepPlan
from teleop_live.sweep.results import (
    RESULTS,
    ResultsWriter,
    clean_tail,
    head_columns,
    header_of,
    read_results,
    rewrite_in_order,
    row_key,
    row_of,
)
from teleop_live.sweep.values import cell
from teleop_live.sweep.worker import FAILED, FINISHED, OK

Log = Callable[[str], None]


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


@dataclass
class SpeedUp:
    """How the 1-to-N-jobs speed-up was measured (see the module docstring)."""

    sample: int
    """Runs re-run alone."""
    alone_s: float
    """Their summed wall time alone, s."""
    in_sweep_s: float
    """Their summed wall time in the sweep, s."""
    estimated_one_job_s: float
    """Sum of every run's wall time in the sweep times alone_s / in_sweep_s, s."""
    sweep_s: float
    """The sweep's wall time with N jobs, s."""
    identical: bool
    """Whether the re-runs' metrics equal their rows bit for bit."""

    @property
    def factor(self) -> float:
        return self.estimated_one_job_s / self.sweep_s if self.sweep_s > 0 else math.nan


@dataclass
class SweepOutcome:
    """What a sweep did (the rows themselves are in results.csv)."""

    total: int
    """Points in the grid."""
    kept: int
    """Rows kept from an earlier session (--resume)."""
    ran: int = 0
    """Runs finished in this session."""
    failed: int = 0
    """Of those, runs that raised (status failed)."""
    diverged: int = 0
    """Of those, runs that diverged (status diverged)."""
    interrupted: bool = False
    """Ctrl-C stopped the sweep."""
    wall_s: float = 0.0
    """This session's wall time from the first submission to the last result, s."""
    run_wall_s: float = 0.0
    """Sum of this session's runs' wall times in their workers, s."""
    run_cpu_s: float = 0.0
    """Sum of this session's runs' CPU times, s."""
    slots: int = 1
    """Runs at once (jobs, or the cluster's worker threads)."""
    executor: str = ""
    """The executor's description."""
    speedup: SpeedUp | None = None
    """The measured speed-up (None with one slot, after Ctrl-C, or with no sample)."""
    rows: list[dict[str, str]] = field(default_factory=list)
    """The grid's rows of results.csv as read back at the end (strings), in grid order."""

    @property
    def runs_per_s(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else math.nan


class Progress:
    """A bar on a terminal (redrawn per run); a line per 5 % otherwise."""

    def __init__(self, total: int, done: int, tty: bool, log: Log, label: str = "sweep") -> None:
        self.total, self.done0, self.tty, self.log, self.label = total, done, tty, log, label
        self.start = time.perf_counter()
        self.step = max(1, (total - done) // 20)

    def update(self, done: int) -> None:
        ran = done - self.done0
        el = time.perf_counter() - self.start
        rate = ran / el if el > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.inf
        tail = f"{done}/{self.total} runs, {rate:.2f} runs/s, eta {eta:.0f} s"
        if self.tty:
            frac = min(1.0, done / max(self.total, 1))
            bar = "#" * int(25 * frac)
            print(f"\r{self.label} [{bar:<25s}] {tail}   ", end="", file=sys.stderr, flush=True)
        elif ran % self.step == 0 or done == self.total:
            self.log(f"{self.label}: {tail}")

    def close(self) -> None:
        if self.tty:
            print(file=sys.stderr, flush=True)


def _describe(point: Point, plan: SweepPlan) -> str:
    vals = ", ".join(f"{k}={cell(v)}" for k, v in zip(plan.keys, point.values, strict=True))
    return f"{vals + ', ' if vals else ''}{point.controller}, seed {point.seed}"


def _prepare(plan: SweepPlan, out: Path, resume: bool, overwrite: bool) -> list[dict[str, str]]:
    """Check ``out`` against the plan; return the rows to keep."""
    results, meta = out / RESULTS, out / "sweep.json"
    if not results.exists():
        return []
    if overwrite:
        results.unlink()
        return []
    if not resume:
        raise ConfigError(
            f"{results} exists: --resume to finish that sweep, or choose another --out"
        )
    if meta.is_file():
        before = json.loads(meta.read_text(encoding="utf-8"))
        now = plan.describe()
        for what, k in (("scenario file", "scenario_sha256"), ("--duration", "duration")):
            if before.get(k) != now[k]:
                raise ConfigError(
                    f"--resume: {results} was written with another {what}; "
                    "use another --out for this sweep"
                )
    header = header_of(results)
    if header is not None and header[: len(head_columns(plan))] != head_columns(plan):
        swept = header[: header.index("controller")] if "controller" in header else header
        raise ConfigError(
            f"--resume: {results} sweeps {', '.join(swept) or 'nothing'}, "
            f"not {', '.join(plan.keys) or 'nothing'}; use another --out"
        )
    clean_tail(results)
    return read_results(results)


def _sample(rows: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """k rows spread over the runs sorted by wall time (short and long ones alike)."""
    ok = sorted((r for r in rows if r["status"] == OK), key=lambda r: r["wall_s"])
    if not ok or k <= 0:
        return []
    if k >= len(ok):
        return ok
    return [ok[round((i + 0.5) * len(ok) / k - 0.5)] for i in range(k)]


def _measure_speedup(
    plan: SweepPlan,
    executor: Executor,
    session: list[tuple[Point, dict[str, Any]]],
    sweep_s: float,
    k: int,
) -> SpeedUp | None:
    by_index = {p.index: (p, r) for p, r in session}
    picked = _sample([{"index": p.index, **r} for p, r in session], k)
    if not picked:
        return None
    alone = in_sweep = 0.0
    identical = True
    for rec in picked:
        point, result = by_index[rec["index"]]
        ((_, again),) = list(executor.run([(point.index, (point.data, plan.scenario_path))]))
        alone += again["wall_s"]
        in_sweep += result["wall_s"]
        identical = identical and again["metrics"] == result["metrics"]
    total = sum(r["wall_s"] for _, r in session)
    return SpeedUp(len(picked), alone, in_sweep, total * alone / in_sweep, sweep_s, identical)


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    executor: Executor,
    *,
    resume: bool = False,
    overwrite: bool = False,
    speedup_sample: int = 2,
    progress: bool | None = None,
    log: Log = _stderr,
) -> SweepOutcome:
    """Run ``plan`` into ``out`` (results.csv, sweep.json) on ``executor``.

    A Ctrl-C returns with ``interrupted`` set once the finished rows are safe on disk.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kept_rows = _prepare(plan, out, resume, overwrite)
    wanted = {p.key for p in plan.points}
    done = {row_key(r, plan) for r in kept_rows if r.get("status") in FINISHED} & wanted
    (out / "sweep.json").write_text(
        json.dumps({**plan.describe(), "version": __version__}, indent=2) + "\n",
        encoding="utf-8",
    )
    todo = [p for p in plan.points if p.key not in done]
    axes = " x ".join(f"{a.key} ({len(a.values)})" for a in plan.axes) or "no swept key"
    log(
        f"sweep: {len(plan.points)} runs = {axes} x {len(plan.controllers)} controllers "
        f"({', '.join(plan.controllers)}) x {len(plan.seeds)} seeds, on {executor.name}"
    )
    outcome = SweepOutcome(
        total=len(plan.points), kept=len(done), slots=executor.slots, executor=executor.name
    )
    if done:
        log(f"sweep: --resume keeps {len(done)} finished runs, {len(todo)} to run")
    foreign = {row_key(r, plan) for r in kept_rows} - wanted
    if foreign:
        log(f"sweep: {len(foreign)} rows of {RESULTS} are not in this grid; kept at its end")
    results = out / RESULTS
    header = header_of(results) if results.is_file() else None
    writer = ResultsWriter(results, head_columns(plan), header)
    tty = sys.stderr.isatty() if progress is None else progress
    bar = Progress(len(plan.points), len(done), tty, log)
    by_index = {p.index: p for p in todo}
    session: list[tuple[Point, dict[str, Any]]] = []
    start = time.perf_counter()
    try:
        tasks = [(p.index, (p.data, plan.scenario_path)) for p in todo]
        for index, result in executor.run(tasks):
            point = by_index[index]
            writer.write(row_of(point, plan, result))
            session.append((point, result))
            if result["status"] == FAILED:
                log(f"\nsweep: run {_describe(point, plan)} failed: {result['error']}")
            bar.update(len(done) + len(session))
    except KeyboardInterrupt:
        outcome.interrupted = True
        executor.abort()
    finally:
        outcome.wall_s = time.perf_counter() - start
        bar.close()
        writer.close()
        rewrite_in_order(results, plan, read_results(results))
    outcome.ran = len(session)
    outcome.failed = sum(r["status"] == FAILED for _, r in session)
    outcome.diverged = sum(r["status"] not in (OK, FAILED) for _, r in session)
    outcome.run_wall_s = sum(r["wall_s"] for _, r in session)
    outcome.run_cpu_s = sum(r.get("cpu_s", 0.0) for _, r in session)
    if not outcome.interrupted and executor.slots > 1 and session:
        try:
            outcome.speedup = _measure_speedup(
                plan, executor, session, outcome.wall_s, speedup_sample
            )
        except KeyboardInterrupt:
            outcome.interrupted = True
            executor.abort()
    outcome.rows = [r for r in read_results(results) if row_key(r, plan) in wanted]
    return outcome


def summary_lines(o: SweepOutcome) -> list[str]:
    """The closing summary: runs per second and the speed-up, and how it was measured."""
    if o.ran == 0 and not o.interrupted:
        return [f"sweep: nothing to run ({o.kept} of {o.total} runs kept from an earlier session)"]
    lines = [
        f"sweep: {o.ran} runs in {o.wall_s:.1f} s on {o.executor}: {o.runs_per_s:.2f} runs/s"
        + (f" ({o.kept} kept from an earlier session)" if o.kept else "")
        + (f"; {o.diverged} diverged" if o.diverged else "")
        + (f"; {o.failed} FAILED (rerun with --resume)" if o.failed else "")
    ]
    if o.wall_s > 0:
        lines.append(
            f"cpu: the runs used {o.run_cpu_s:.1f} s of CPU in {o.wall_s:.1f} s, "
            f"{o.run_cpu_s / o.wall_s:.2f} cores busy on average for {o.slots} job(s) "
            "(fewer: the runs waited for a core, or for the workers to start)"
        )
    s = o.speedup
    if o.interrupted:
        lines.append(
            f"sweep: interrupted; {o.kept + o.ran} of {o.total} runs are in results.csv "
            "(--resume runs the rest)"
        )
    elif o.slots == 1:
        lines.append("speed-up: 1 job, nothing to compare (the runs/s above is the 1-job rate)")
    elif s is None:
        lines.append("speed-up: not measured (no run finished to re-time)")
    else:
        lines.append(
            f"speed-up 1 -> {o.slots} jobs: {s.factor:.2f}x (measured: {s.sample} of the runs "
            f"re-run alone afterwards on the same executor took {s.alone_s:.2f} s against "
            f"{s.in_sweep_s:.2f} s in the sweep, contention factor "
            f"{s.alone_s / s.in_sweep_s:.2f}; estimated 1-job time = {o.run_wall_s:.1f} s of "
            f"run walls x that factor = {s.estimated_one_job_s:.1f} s, over the "
            f"{s.sweep_s:.1f} s the sweep took, workers' start included)"
        )
        lines.append(
            "determinism: the re-runs' metrics equal their rows bit for bit"
            if s.identical
            else "determinism: WARNING: a re-run's metrics differ from its row"
        )
    return lines
