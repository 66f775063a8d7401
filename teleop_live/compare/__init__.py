"""``teleop-live compare``: every law on the same tasks, side by side (docs/compare.md).

For each law and delay (``T_m = T_s``) the tasks of :mod:`teleop_live.compare.tasks` run on a
sweep executor (this process, a process pool or Dask) and leave their recordings in
``OUT/runs/``; every number of the report is computed from those files
(:mod:`teleop_live.compare.analysis`), and the Z-width by bisection over the wall's stiffness
(:func:`teleop_live.sweep.zwidth.zwidth`). ``OUT/report.md`` holds the table law x delay
(stable, tracking, force tracking, drift, Z-width, passivity, transparency), the Bode and
energy figures, and the list of recordings; ``OUT/results.json`` every number.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.compare import tasks as T
from teleop_live.controllers import SHIPPED, load
from teleop_live.core.errors import ConfigError
from teleop_live.run.field import CONTACT_FORCE
from teleop_live.run.recordings.npz import read_recording
from teleop_live.spec.scenario import scenario_from_dict
from teleop_live.sweep.executors import make_executor
from teleop_live.sweep.run import Progress
from teleop_live.sweep.worker import FAILED

QUICK_DELAYS = (0.0, 0.2, 0.5)
"""s each way: ``--quick``'s delays."""
FULL_DELAYS = (0.0, 0.1, 0.2, 0.5, 1.0)
"""s each way: the full run's delays (the issue's 0 to 1 s)."""
_TONES = T.SETTLE + T.FREE_TONES["period"] + 0.01  # one multisine period, and a step to spare
DURATION = {"contact": 8.0, "network": 8.0, "free": _TONES + 10.0, "wall": _TONES + 10.0}
"""s: each task's run (the preset's 8 s; two multisine periods after the settling)."""
QUICK_DURATION = {"contact": 6.0, "network": 6.0, "free": _TONES, "wall": _TONES}
"""s: ``--quick``'s (one multisine period)."""
ZWIDTH = {"k_lo": 100.0, "k_hi": 1e7, "rtol": 0.1, "duration": 4.0}
ZWIDTH_QUICK = {"k_lo": 100.0, "k_hi": 1e7, "rtol": 0.5, "duration": 3.0}
"""The Z-width search's range, its grid's step and each run's length (``--quick``: coarse)."""

Log = Callable[[str], None]


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def laws_of(controllers: Sequence[str] | None) -> list[str]:
    """Every shipped law, then any other law named (a user's: ``FILE.py:Class``), by registry
    name (a user's law is registered by loading it; :func:`spec_of` gives its file back)."""
    names = [cls.name for cls in SHIPPED]
    for spec in controllers or ():
        name = load(spec).name
        if name not in names:
            names.append(name)
    return names


def compare(
    out: str | Path,
    controllers: Sequence[str] | None = None,
    delays: Sequence[float] | None = None,
    quick: bool = False,
    jobs: int | None = None,
    dask: str | None = None,
    progress: bool | None = None,
    log: Log = _stderr,
    only: Sequence[str] | None = None,
) -> dict[str, Any]:
    """Run the comparison into ``out`` (module docstring); returns the results (as
    ``results.json``). ``only``: these laws and no others (tests, a quick look)."""
    from teleop_live.compare import report
    from teleop_live.sweep.zwidth import zwidth

    out = Path(out)
    laws = laws_of(controllers) if only is None else [load(s).name for s in only]
    delays = tuple(float(d) for d in (delays or (QUICK_DELAYS if quick else FULL_DELAYS)))
    if any(not math.isfinite(d) or d < 0.0 for d in delays):
        raise ConfigError(f"--delays must be >= 0 s, got {delays}")
    durations = QUICK_DURATION if quick else DURATION
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    data, path = T.base()
    plan: list[tuple[str, float, str, dict[str, Any], Path]] = []
    for law in laws:
        for delay in delays:
            for task in T.TASKS:
                doc = T.document(data, path, task, law, delay, durations[task])
                stem = f"{law}_{delay:g}s_{task}"
                plan.append((law, delay, task, doc, runs_dir / f"{stem}.npz"))
    start = time.perf_counter()
    tty = sys.stderr.isatty() if progress is None else progress
    with make_executor(jobs, dask) as executor:
        log(
            f"compare: {len(laws)} laws x {len(delays)} delays x {len(T.TASKS)} tasks = "
            f"{len(plan)} runs on {executor.name}, then the Z-width"
        )
        bar = Progress(len(plan), 0, tty, log, label="compare")
        tasks = [(i, (doc, path, str(file))) for i, (_, _, _, doc, file) in enumerate(plan)]
        status: dict[int, dict[str, Any]] = {}
        t0 = time.perf_counter()
        for i, result in executor.run(tasks, T.record_point):
            status[i] = result
            bar.update(len(status))
        bar.close()
        task_wall = time.perf_counter() - t0
        settings = ZWIDTH_QUICK if quick else ZWIDTH
        zw = zwidth(laws, delays, executor, progress=progress, log=log, **settings)
    results: dict[str, Any] = {
        "laws": laws, "delays": list(delays), "quick": quick, "tasks": list(T.TASKS),
        "executor": zw["executor"], "runs": {},
        "task_runs_per_s": len(plan) / task_wall if task_wall > 0 else math.nan,
    }  # fmt: skip
    log("compare: computing the numbers from the recordings")
    for i, (law, delay, task, doc, file) in enumerate(plan):
        results["runs"][f"{law}|{delay:g}|{task}"] = _analyse(
            law, delay, task, doc, path, file, status[i], out
        )
    results["zwidth"] = {
        f"{z.law}|{z.delay:g}": {"k": z.k, "relation": z.relation, "k_unstable": z.k_unstable,
                                 "runs": z.runs, "non_monotonic": z.non_monotonic}
        for z in zw["results"].values()
    }  # fmt: skip
    results["zwidth_runs_per_s"] = zw["runs_per_s"]
    results["zwidth_grid"] = {key: settings[key] for key in ("k_lo", "k_hi", "rtol")}
    results["wall_s"] = time.perf_counter() - start
    (out / "results.json").write_text(json.dumps(results, indent=1, allow_nan=True) + "\n")
    report.write(out, results, log)
    log(f"compare: {out / 'report.md'} in {results['wall_s']:.0f} s")
    return results


def _analyse(
    law: str, delay: float, task: str, doc: dict[str, Any], path: str, file: Path,
    status: dict[str, Any], out: Path,
) -> dict[str, Any]:  # fmt: skip
    """The numbers of one run, from its recording."""
    from teleop_live.compare import analysis

    entry: dict[str, Any] = {
        "law": law, "delay": delay, "task": task, "status": status["status"],
        "error": status["error"], "wall_s": status["wall_s"],
        "recording": str(file.relative_to(out)),
    }  # fmt: skip
    if status["status"] == FAILED or not file.is_file():
        return entry
    arrays, meta = read_recording(file)
    entry.update(analysis.summarise(arrays, meta, status["status"] != "ok"))
    if task in ("free", "wall"):
        human = scenario_from_dict(doc, path).human
        try:
            freqs, Z = analysis.cartesian_impedance(arrays, meta, human, T.SETTLE)
        except ValueError as exc:  # a run that stopped before a whole period
            entry["transparency_error"] = str(exc)
        else:
            entry["freqs"] = freqs.tolist()
            entry["Z_t"] = [[z.real, z.imag] for z in Z]
            if task == "wall":
                kept = arrays["t"] >= T.SETTLE  # Z_t is a linear identification in contact
                touching = np.linalg.norm(arrays["fe"][kept], axis=1) > CONTACT_FORCE
                entry["contact_fraction"] = float(touching.mean()) if touching.size else 0.0
                env = scenario_from_dict(doc, path).environment
                Z_e = analysis.wall_impedance_along(env, human.force, freqs)
                entry["Z_e"] = [[z.real, z.imag] for z in Z_e]
                entry["Z_error"] = analysis.band_error(freqs, Z, Z_e)
    return entry
