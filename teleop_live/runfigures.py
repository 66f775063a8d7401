"""Figures of one run (``teleop-live run SCENARIO --figures DIR``), in the style of reproduce.

Drawn from the recording alone (arrays and meta), so a saved ``.npz`` can be redrawn:

- ``errors_master.png``, ``errors_slave.png``: each e_j against its band [-k_a, k_b], red where
  it is outside (reproduce's :func:`~teleop_live.reproduce.figures.fig_errors`);
- ``slave_positions.png``: q_s against the band the constraint allows around q_m(t - T_m)
  (:func:`~teleop_live.reproduce.figures.fig_slave_positions`);
- ``xi_norm.png``: ||xi_m|| and ||xi_s|| against 1, with the peaks written on;
- ``torques.png``: tau_m and tau_s per joint, with the saturation in force (the scenario's
  torque limit, else the URDF's effort limits);
- ``force.png``: F_h (when the run has one) (:func:`~teleop_live.reproduce.figures.fig_force`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _limits(meta: dict[str, Any], side: int, n: int) -> np.ndarray | None:
    """The saturation each joint of one side ran with, (n,) N m, or None."""
    limit = float(meta["controller"].get("torque_limit") or 0.0)
    if limit > 0:
        return np.full(n, limit)
    models = (meta.get("models") or {}).get("nominal") or []
    if len(models) > side:
        efforts = models[side].get("effort_limits") or []
        values = np.array([np.inf if v is None else float(v) for v in efforts])
        if values.size == n and np.isfinite(values).any():
            return values
    return None


def write_run_figures(arrays: dict[str, np.ndarray], meta: dict[str, Any], out: Path) -> list[Path]:
    """Draw the run's figures into ``out`` (created); returns the files written."""
    import matplotlib.pyplot as plt

    from teleop_live.reproduce.figures import _save, fig_errors, fig_force, fig_slave_positions

    out.mkdir(parents=True, exist_ok=True)
    rec = (arrays, meta)
    controller = str(meta["controller"]["name"])
    name = str(meta["sim"]["name"])
    written: list[Path] = []

    def path(file: str) -> Path:
        written.append(out / file)
        return out / file

    fig_errors(rec, "master", controller, path("errors_master.png"))
    fig_errors(rec, "slave", controller, path("errors_slave.png"))
    fig_slave_positions(rec, controller, path("slave_positions.png"))

    t = arrays["t"]
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for s, side, color in (("m", "master", "tab:blue"), ("s", "slave", "tab:red")):
        norm = np.linalg.norm(arrays[f"xi{s}"], axis=1)
        peak = float(norm.max()) if norm.size else 0.0
        ax.plot(t, norm, color=color, lw=1, label=f"||xi_{s}|| ({side}), peak {peak:.3f}")
    ax.axhline(1.0, color="k", ls="--", lw=1, label="1: the barrier")
    ax.set_ylim(0.0, max(1.2, ax.get_ylim()[1]))
    ax.set(xlabel="time t (s)", ylabel="||xi|| (-)", title=f"||xi|| on {name}, {controller}")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=8)
    _save(fig, path("xi_norm.png"))

    n = arrays["taum"].shape[1]
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    for side, (s, ax) in enumerate(zip("ms", axes, strict=True)):
        tau = arrays[f"tau{s}"]
        for j in range(n):
            ax.plot(t, tau[:, j], lw=1, label=f"tau_{s}{j + 1}")
        lim = _limits(meta, side, n)
        if lim is not None:
            for j in range(n):
                if np.isfinite(lim[j]) and np.abs(tau[:, j]).max(initial=0.0) > 0.5 * lim[j]:
                    ax.axhline(lim[j], color=f"C{j}", ls=":", lw=1)
                    ax.axhline(-lim[j], color=f"C{j}", ls=":", lw=1)
        ax.set(
            ylabel=f"tau_{s} (N m)",
            title=f"{('master', 'slave')[side]} torques (dotted: saturation)",
        )
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("time t (s)")
    _save(fig, path("torques.png"))

    if np.abs(arrays["fh"]).max(initial=0.0) > 0.0:
        fig_force(rec, path("force.png"))
    return written
