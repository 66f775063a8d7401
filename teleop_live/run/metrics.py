"""Metrics of a run, computed from a recording's arrays and meta (so anyone can recompute).

Per side (m, s):

- ``peak_xi``: max over t of ||xi(t)||;
- ``outside_samples`` / ``outside_time``: samples (and seconds) with some |xi_j| >= 1, i.e.
  some e_j outside (-k_a, k_b);
- ``convergence_time``: the last time any e_j is outside (-k_a_inf, k_b_inf) (the final
  envelope), 0 if never; NaN-free: equals the run's end if the errors never settle;
- ``rms_steady``: RMS of e over the last 20 % of the run;
- ``peak_torque``: max |tau_j|; ``effort``: integral of ||tau||^2 dt;
- ``recoveries`` / ``recovery_time``: recoveries started (rising edges of ``recm``/``recs``)
  and the time spent with a re-seeded envelope in force, s.

``xi`` and the envelope are those in force: with recovery on, a recovery re-seeds the
envelope, so ``outside_samples`` counts what the law could not hold even then, and
``recoveries`` counts the excursions from the configured envelope.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teleop_live.spec.plant import per_joint

STEADY_FRACTION = 0.2


def _final_bounds(meta: dict[str, Any], side: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    env = meta["envelope"]
    out = []
    for bound in ("a", "b"):
        override = env.get(f"{side}_{bound}")
        k_inf = override["k_inf"] if override else env["k_inf"]
        out.append(per_joint(tuple(k_inf), n, "envelope.k_inf"))
    return out[0], out[1]


def side_metrics(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], side: str
) -> dict[str, float]:
    """Metrics of one side, 'master' or 'slave'."""
    s = "m" if side == "master" else "s"
    t = arrays["t"]
    e, xi, tau = arrays[f"e{s}"], arrays[f"xi{s}"], arrays[f"tau{s}"]
    n = e.shape[1]
    dt = float(t[1] - t[0]) if t.size > 1 else float(meta["sim"]["dt"])
    outside = (np.abs(xi) >= 1.0).any(axis=1)
    ka_inf, kb_inf = _final_bounds(meta, side, n)
    unsettled = ((e >= kb_inf) | (e <= -ka_inf)).any(axis=1)
    idx = np.flatnonzero(unsettled)
    convergence = float(t[idx[-1]] + dt) if idx.size else 0.0
    tail = t >= t[0] + (1.0 - STEADY_FRACTION) * (t[-1] + dt - t[0])
    rec = arrays.get(f"rec{s}")
    flags = np.zeros(t.size, dtype=bool) if rec is None else np.asarray(rec) > 0.5
    starts = int(np.count_nonzero(flags[1:] & ~flags[:-1]) + (flags[0] if flags.size else 0))
    return {
        "peak_xi": float(np.linalg.norm(xi, axis=1).max()) if t.size else 0.0,
        "outside_samples": int(outside.sum()),
        "outside_time": float(outside.sum() * dt),
        "convergence_time": convergence,
        "rms_steady": float(np.sqrt(np.mean(e[tail] ** 2))) if tail.any() else 0.0,
        "peak_torque": float(np.abs(tau).max()) if t.size else 0.0,
        "effort": float(np.sum(tau * tau) * dt),
        "recoveries": starts,
        "recovery_time": float(flags.sum() * dt),
    }


def run_metrics(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> dict[str, Any]:
    """Both sides' metrics, plus the run's length."""
    t = arrays["t"]
    return {
        "samples": int(t.size),
        "duration": float(t[-1] - t[0] + (t[1] - t[0])) if t.size > 1 else 0.0,
        "master": side_metrics(arrays, meta, "master"),
        "slave": side_metrics(arrays, meta, "slave"),
    }


def format_metrics(m: dict[str, Any]) -> str:
    """A small aligned table for the terminal."""
    rows = [
        ("peak ||xi||", "peak_xi", "{:.4f}"),
        ("samples outside envelope", "outside_samples", "{:d}"),
        ("time outside envelope (s)", "outside_time", "{:.3f}"),
        ("convergence time (s)", "convergence_time", "{:.3f}"),
        ("steady-state RMS error (rad)", "rms_steady", "{:.5f}"),
        ("peak torque (N m)", "peak_torque", "{:.3f}"),
        ("control effort (N^2 m^2 s)", "effort", "{:.3f}"),
        ("recoveries", "recoveries", "{:d}"),
        ("time recovering (s)", "recovery_time", "{:.3f}"),
    ]
    lines = [f"{'':30s}{'master':>14s}{'slave':>14s}"]
    for label, key, fmt in rows:
        lines.append(
            f"{label:30s}{fmt.format(m['master'][key]):>14s}{fmt.format(m['slave'][key]):>14s}"
        )
    return "\n".join(lines)
