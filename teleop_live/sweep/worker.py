"""The work of one sweep point, as any executor runs it (a top-level, picklable function).

A point is a normal run: the scenario is rebuilt from its TOML document by the loader, run by
:func:`teleop_live.run.runner.simulate` and summarised by :func:`teleop_live.run.runner.summary`,
so a row's metrics are exactly what ``teleop-live run --json`` prints for that scenario. The run
is deterministic per scenario and seed, so the executor changes the wall time, never a number.
"""

from __future__ import annotations

import signal
import time
import traceback
from typing import Any

from teleop_live.run.runner import simulate, summary
from teleop_live.spec.scenario import scenario_from_dict

OK = "ok"
"""The run reached its duration."""
DIVERGED = "diverged"
"""The simulation stopped early (the state left the finite range); its metrics are kept."""
FAILED = "failed"
"""The run raised (a bug, a missing file on a remote worker...); no metrics. Rerun on --resume."""
FINISHED = (OK, DIVERGED)
"""Statuses of a run that has its metrics (and that --resume keeps)."""


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one level with dotted keys: {"master": {"peak_xi": x}} -> master.peak_xi."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, f"{name}."))
        else:
            out[name] = v
    return out


def run_point(data: dict[str, Any], path: str) -> dict[str, Any]:
    """Run the scenario ``data`` (a TOML document; ``path`` its file, for relative URDFs).

    Returns ``{"status", "wall_s", "cpu_s", "metrics", "error"}``: ``metrics`` is the
    flattened ``run --json`` summary (None if the run failed, ``error`` saying why); ``cpu_s``
    is the CPU time of the thread that ran it, so ``cpu_s / wall_s`` below 1 shows the run
    waited for a core (a shared or oversubscribed machine).
    """
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        scenario = scenario_from_dict(data, path)
        sim, rec, error = simulate(scenario)
        metrics: dict[str, Any] | None = flatten(summary(sim, rec, error))
        status = DIVERGED if error else OK
    except Exception as exc:  # noqa: BLE001 - reported in the row; the sweep goes on
        metrics, status = None, FAILED
        error = traceback.format_exception_only(exc)[-1].strip()
    return {
        "status": status,
        "wall_s": time.perf_counter() - start,
        "cpu_s": time.thread_time() - cpu,
        "metrics": metrics,
        "error": error,
    }


def ignore_sigint() -> None:
    """Pool initializer: Ctrl-C is the parent's to handle (it stops the workers itself)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
