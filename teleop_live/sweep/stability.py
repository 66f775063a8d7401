"""Whether one contact run stayed stable: a verdict from the recording's arrays, and the
worker function that runs a scenario and returns only that verdict (not the recording).

The verdict (:func:`verdict`, pure) is, in this order (the first that applies):

1. ``diverged``: the simulation stopped (:class:`~teleop_live.engine.simulation.
   SimulationDiverged`), or a recorded array holds a non-finite value -> unstable;
2. ``bound``: a joint of either arm moved more than ``Criteria.excursion`` from its first
   sample, or turned faster than ``Criteria.speed`` -> unstable (a runaway, not a ringing);
3. ``sustained``: the wall force's peak-to-peak over the last window (about its
   least-squares line in the window: a slow slide is not an oscillation) is above
   ``Criteria.floor`` and not below ``Criteria.decay`` times the same over the window before
   it (the contact oscillation neither died out nor halved) -> unstable;
4. otherwise ``decayed`` -> stable.

The wall force is the recorded ``fe`` (joint space, N m), its norm over the joints per sample.
Every threshold is CHOSEN (:class:`Criteria`); docs/compare.md, "Z-width" says why.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from teleop_live.core.errors import ConfigError
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import scenario_from_dict
from teleop_live.sweep.worker import DIVERGED, FAILED, OK

ARRAYS = ("t", "fe", "qm", "qs", "dqm", "dqs")
"""The recorded arrays the verdict reads."""


@dataclass(frozen=True)
class Criteria:
    """The verdict's thresholds, all CHOSEN."""

    window: float = 1.0
    """Length of the last window and of the one before it, s (at least a period of the
    delay-induced ringing, about the round trip, at 0.5 s each way)."""
    floor: float = 0.5
    """Wall-force peak-to-peak below which the last window is quiet whatever came before,
    N m (5 % of the 10 N push through about a 1 m lever)."""
    decay: float = 0.5
    """The last window's peak-to-peak must be below this fraction of the one before."""
    excursion: float = math.pi
    """Largest joint excursion from the first sample, rad (half a turn: the arm ran away)."""
    speed: float = 50.0
    """Largest joint speed, rad/s (five times the sandbox URDF's velocity limit)."""

    def __post_init__(self) -> None:
        for name in ("window", "floor", "excursion", "speed"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"stability criteria: {name} must be a number > 0, got {value!r}")
        if not 0.0 < self.decay <= 1.0:
            raise ConfigError(f"stability criteria: decay must be in (0, 1], got {self.decay!r}")


@dataclass(frozen=True)
class Verdict:
    """One run's stability and the numbers it rests on."""

    stable: bool
    """The run stayed stable."""
    reason: str
    """``diverged``, ``bound``, ``sustained`` or ``decayed`` (the module docstring's rules)."""
    late: float
    """Wall-force peak-to-peak about its line over the last window, N m (NaN if diverged)."""
    early: float
    """The same over the window before it, N m (NaN if diverged)."""
    excursion: float
    """Largest joint excursion of either arm from its first sample, rad."""
    speed: float
    """Largest joint speed of either arm, rad/s."""


def _spread(t: np.ndarray, x: np.ndarray, mask: np.ndarray) -> float:
    """Peak-to-peak of ``x`` over ``mask`` about its least-squares line (0 over fewer than
    three samples): a slow slide into a soft wall is a trend, not an oscillation."""
    if mask.sum() < 3:
        return 0.0
    tw, xw = t[mask] - t[mask][0], x[mask]
    slope, offset = np.polyfit(tw, xw, 1)
    return float(np.ptp(xw - (slope * tw + offset)))


def verdict(
    arrays: dict[str, np.ndarray], diverged: bool = False, criteria: Criteria | None = None
) -> Verdict:
    """The stability of one run from its arrays (``t`` (N,); ``fe qm qs dqm dqs`` (N, n)).

    ``diverged``: the run stopped early. The windows end at the last sample: the last is
    ``(t_end - window, t_end]``, the one before ``(t_end - 2 window, t_end - window]``.
    """
    c = criteria or Criteria()
    t = np.asarray(arrays["t"], dtype=float)  # (N,)
    fe = np.asarray(arrays["fe"], dtype=float)  # (N, n)
    assert t.ndim == 1 and fe.shape[0] == t.shape[0], (t.shape, fe.shape)
    q = np.hstack([np.asarray(arrays[k], dtype=float) for k in ("qm", "qs")])  # (N, 2n)
    dq = np.hstack([np.asarray(arrays[k], dtype=float) for k in ("dqm", "dqs")])  # (N, 2n)
    finite = all(np.isfinite(a).all() for a in (t, fe, q, dq))
    if diverged or not finite or t.size == 0:
        return Verdict(False, "diverged", math.nan, math.nan, math.nan, math.nan)
    excursion = float(np.abs(q - q[0]).max())
    speed = float(np.abs(dq).max())
    force = np.linalg.norm(fe, axis=1)  # (N,)
    end = t[-1]
    late = _spread(t, force, t > end - c.window)
    early = _spread(t, force, (t > end - 2 * c.window) & (t <= end - c.window))
    if excursion > c.excursion or speed > c.speed:
        return Verdict(False, "bound", late, early, excursion, speed)
    if late > c.floor and late >= c.decay * early:
        return Verdict(False, "sustained", late, early, excursion, speed)
    return Verdict(True, "decayed", late, early, excursion, speed)


def stability_point(
    data: dict[str, Any], path: str, criteria: Criteria | None = None
) -> dict[str, Any]:
    """Run the scenario ``data`` (a TOML document; ``path`` its file) and judge it here, in
    the worker: only the verdict travels back, not the recording.

    Returns ``{"status", "wall_s", "cpu_s", "verdict", "error"}`` with the statuses of
    :func:`~teleop_live.sweep.worker.run_point`; ``verdict`` is :class:`Verdict` as a dict
    (None if the run failed). Bind ``criteria`` with :func:`functools.partial`.
    """
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        scenario = scenario_from_dict(data, path)
        _, rec, error = simulate(scenario)
        arrays = rec.arrays()
        found: dict[str, Any] | None = asdict(
            verdict({k: arrays[k] for k in ARRAYS}, error is not None, criteria)
        )
        status = DIVERGED if error else OK
    except Exception as exc:  # noqa: BLE001 - reported in the result; the search goes on
        found, status = None, FAILED
        error = traceback.format_exception_only(exc)[-1].strip()
    return {
        "status": status,
        "wall_s": time.perf_counter() - start,
        "cpu_s": time.thread_time() - cpu,
        "verdict": found,
        "error": error,
    }
