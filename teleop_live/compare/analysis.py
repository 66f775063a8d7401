"""What ``teleop-live compare`` computes from each recording it keeps: pure functions of the
recording's arrays and meta (and of the task's hand), so a number of the report can be
recomputed from the file (tests/test_compare.py does).

- :func:`summarise`: the field's metrics (:func:`teleop_live.run.field.field_metrics`) and the
  stability verdict (:func:`teleop_live.sweep.stability.verdict`) of a run;
- :func:`cartesian_impedance`: the transmitted impedance along the hand's direction at the end
  effector, Z_t = F / v (N s/m) at the multisine's tones: F the least-norm Cartesian force with
  J^T F = F_h (the master's nominal J at each sample) along the direction, v = (J q'_m) along
  it, both by the DFT of :mod:`teleop_live.run.transparency` over whole periods;
- :func:`wall_impedance_along`: the wall's own Z_e = (d . n)^2 (b + k / (j w)) along the same
  direction d (the spring-damper of ``[environment]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from teleop_live.run.field import arms, field_metrics, least_norm_force
from teleop_live.run.transparency import tone_dft, tones_of, window
from teleop_live.spec.scenario import EnvironmentSection, HumanSection
from teleop_live.sweep.stability import ARRAYS, verdict

BAND = (0.1, 5.0)
"""Hz: the band the report's transparency error is taken over (issue: 0.1 to 5 Hz)."""


def summarise(arrays: dict[str, np.ndarray], meta: dict[str, Any], diverged: bool) -> dict:
    """The field's metrics of a run and its stability verdict (as dicts)."""
    v = verdict({k: arrays[k] for k in ARRAYS}, diverged)
    out: dict[str, Any] = {"verdict": {"stable": v.stable, "reason": v.reason}}
    if arrays["t"].size > 1:
        models = arms(meta)  # built once: pinocchio models from the meta's URDFs
        out["field"] = field_metrics(arrays, meta, models)
        out["end_offset_ee"] = end_offset(arrays, meta, models)
    return out


def end_offset(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list] | None = None
) -> float:
    """|x(q_m) - x(q_s)| at the run's last sample, m (each side's nominal model): the offset
    the run ends with, at rest or not (the report's drift when the pair never rests)."""
    nominal = (arms(meta) if models is None else models)["nominal"]
    x_m = nominal[0].ee_position(arrays["qm"][-1])
    x_s = nominal[1].ee_position(arrays["qs"][-1])
    return float(np.linalg.norm(x_m - x_s))


def cartesian_impedance(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], human: HumanSection, settle: float
) -> tuple[np.ndarray, np.ndarray]:
    """(tones Hz (N,), Z_t (N,) complex, N s/m) along the multisine's Cartesian direction."""
    freqs, period = tones_of(human)
    d = np.asarray(human.force, dtype=float)
    d = d / np.linalg.norm(d)
    master = arms(meta)["nominal"][0]
    q, dq, fh = arrays["qm"], arrays["dqm"], arrays["fh"]
    force = np.empty(q.shape[0])
    speed = np.empty(q.shape[0])
    for k in range(q.shape[0]):
        J = master.ee_jacobian(q[k])
        force[k] = d @ least_norm_force(J, fh[k])
        speed[k] = d @ (J @ dq[k])
    t = arrays["t"]
    sl = window(t, period, settle)
    F = tone_dft(t, force, freqs, sl)
    V = tone_dft(t, speed, freqs, sl, midstep=True)
    return freqs, F / V


def wall_impedance_along(env: EnvironmentSection, direction, freqs: np.ndarray) -> np.ndarray:
    """Z_e (N,) complex, N s/m, of the ``[environment]`` wall along ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    n = np.asarray(env.normal, dtype=float)
    n = n / np.linalg.norm(n)
    w = 2.0 * np.pi * np.asarray(freqs, dtype=float)
    return (d @ n) ** 2 * (env.damping + env.stiffness / (1j * w))


def band_error(freqs: np.ndarray, Z: np.ndarray, Z_ref: np.ndarray) -> dict[str, float]:
    """The mean and largest |Z - Z_ref| / |Z_ref| over :data:`BAND`."""
    inside = (freqs >= BAND[0]) & (freqs <= BAND[1])
    err = np.abs(Z - Z_ref)[inside] / np.abs(Z_ref)[inside]
    return {"mean": float(err.mean()), "max": float(err.max())}
