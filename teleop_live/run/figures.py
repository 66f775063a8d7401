"""Figures of one run (``teleop-live run SCENARIO --figures DIR``), in the style of reproduce.

Drawn from the recording alone (arrays and meta), so a saved ``.npz`` can be redrawn:

- ``errors_master.png``, ``errors_slave.png``: each e_j against its band [-k_a, k_b], red where
  it is outside (:func:`fig_errors`, which reproduce draws too);
- ``slave_positions.png``: q_s against the band the constraint allows around q_m(t - T_m)
  (:func:`fig_slave_positions`);
- ``xi_norm.png``: ||xi_m|| and ||xi_s|| against 1, with the peaks written on;
- ``torques.png``: tau_m and tau_s per joint, with the saturation in force (the scenario's
  torque limit, else the URDF's effort limits);
- ``force.png``: F_h (when the run has one) (:func:`fig_force`).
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
    save(fig, path("xi_norm.png"))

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
    save(fig, path("torques.png"))

    if np.abs(arrays["fh"]).max(initial=0.0) > 0.0:
        fig_force(rec, path("force.png"))
    return written


DPI = 110
Rec = tuple[dict[str, np.ndarray], dict[str, Any]]
"""A recording: its arrays by name and its meta."""


def shade(ax: Any, t: np.ndarray, mask: np.ndarray, label: str | None = None) -> None:
    """Shade the time spans where ``mask`` holds, the full height of the axes."""
    if mask.any():
        ax.fill_between(
            t,
            0,
            1,
            where=mask,
            color="red",
            alpha=0.25,
            step="mid",
            transform=ax.get_xaxis_transform(),
            label=label,
            linewidth=0,
        )


def ylim(e: np.ndarray, k: float) -> float:
    finite = np.abs(e[np.isfinite(e)])
    peak = float(finite.max()) if finite.size else k
    return max(1.15 * k, min(1.1 * peak, 3.0 * k))


def save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    for ax in fig.axes:
        ax.title.set_fontsize(10)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def title_suffix(meta: dict[str, Any]) -> str:
    ch = meta["channel"]
    return f"T_m = {ch['T_m']['value'] * 1e3:.0f} ms, T_s = {ch['T_s']['value'] * 1e3:.0f} ms"


def fig_force(rec: Rec, path: Path) -> None:
    import matplotlib.pyplot as plt

    a, meta = rec
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for j in range(a["fh"].shape[1]):
        ax.plot(a["t"], a["fh"][:, j], label=f"F_h{j + 1}")
    ax.set(
        xlabel="time t (s)",
        ylabel="F_h (N m, joint space)",
        title=f"Human force on the master ({meta['sim']['name']})",
    )
    ax.grid(True, alpha=0.4)
    ax.legend()
    save(fig, path)


def fig_errors(rec: Rec, side: str, label: str, path: Path, practice: Rec | None = None,
               practice_label: str = "practice") -> None:  # fmt: skip
    """e_j(t) against [-k_a(t), k_b(t)], one panel per joint; red where |xi_j| >= 1. The
    practice form's run, if given, is drawn thin and dashed beside it."""
    import matplotlib.pyplot as plt

    a, meta = rec
    s = "m" if side == "master" else "s"
    t, e, xi = a["t"], a[f"e{s}"], a[f"xi{s}"]
    n = e.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 2.4 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        out = np.abs(xi[:, j]) >= 1.0
        ax.plot(t, e[:, j], color="tab:blue", label=f"e_{s}{j + 1}")
        if practice is not None:
            b = practice[0]
            ax.plot(b["t"], b[f"e{s}"][:, j], color="tab:orange", ls="--", lw=0.9,
                    label=practice_label)  # fmt: skip
        ax.plot(t, a[f"kb{s}"][:, j], "k--", lw=1, label="k_b (upper bound)")
        ax.plot(t, -a[f"ka{s}"][:, j], "k:", lw=1.2, label="-k_a (lower bound)")
        shade(ax, t, out, label=f"outside envelope ({int(out.sum())} samples)")
        lim = ylim(e[:, j], float(max(a[f"kb{s}"][0, j], a[f"ka{s}"][0, j])))
        ax.set_ylim(-lim, lim)
        # Linear inside the final band, logarithmic outside: the start (k0) and the end
        # (k_inf) of the envelope are both readable.
        k_inf = float(min(a[f"kb{s}"][-1, j], a[f"ka{s}"][-1, j])) if t.size else 0.05
        ax.set_yscale("symlog", linthresh=k_inf, linscale=1.0)
        ticks = [v for v in (0.2, 0.5, 1.0, 2.0, 4.0) if v < lim and v > 2 * k_inf]
        ticks = sorted({0.0, k_inf, -k_inf, *ticks, *(-v for v in ticks)})
        ax.set_yticks(ticks, [f"{v:g}" for v in ticks])
        ax.set_ylabel(f"e_{s}{j + 1} (rad, symlog)")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("time t (s)")
    axes[0, 0].set_title(
        f"{side.capitalize()} position errors and the constraint, {label} ({title_suffix(meta)})",
        fontsize=10,
    )
    save(fig, path)


def fig_slave_positions(rec: Rec, label: str, path: Path, practice: Rec | None = None,
                        practice_label: str = "practice") -> None:  # fmt: skip
    """q_s against the band q_m(t - T_m) + [-k_a, k_b] the constraint allows (and the practice
    form's q_s, thin and dashed, if given)."""
    import matplotlib.pyplot as plt

    a, meta = rec
    t, qs = a["t"], a["qs"]
    ref = qs - a["es"]  # q_m(t - T_m), as the slave received it
    n = qs.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 2.4 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        out = np.abs(a["xis"][:, j]) >= 1.0
        ax.fill_between(
            t,
            ref[:, j] - a["kas"][:, j],
            ref[:, j] + a["kbs"][:, j],
            color="tab:gray",
            alpha=0.25,
            label="allowed: q_m(t-T_m) - k_a .. + k_b",
        )
        ax.plot(t, ref[:, j], "k--", lw=1, label="q_m(t - T_m)")
        ax.plot(t, qs[:, j], color="tab:blue", label=f"q_s{j + 1}")
        if practice is not None:
            b = practice[0]
            ax.plot(b["t"], b["qs"][:, j], color="tab:orange", ls="--", lw=0.9,
                    label=practice_label)  # fmt: skip
        shade(ax, t, out, label=f"outside ({int(out.sum())} samples)")
        ax.set_ylabel(f"q_s{j + 1} (rad)")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t (s)")
    axes[0, 0].set_title(f"Slave joint positions, {label} ({title_suffix(meta)})")
    save(fig, path)
