"""The paper's figures, redrawn from our recordings (matplotlib, Agg, PNG).

Figs 2-8 come from paper_sim (Fig 2 F_h; 3-5 under (38); 6-8 under (16)), Figs 10-15 from the
experiment presets under (16), plus one comparison of every controller per scenario. Samples
outside the envelope are shaded red on every error plot, so a violation cannot hide.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from teleop_live.reproduce.runs import EXP_200, EXP_600, LABELS, SCENARIOS, SIM  # noqa: E402
from teleop_live.run.figures import (  # noqa: E402
    Rec,
    fig_errors,
    fig_force,
    fig_slave_positions,
    save,
    shade,
    title_suffix,
)

COLORS = {"proposed": "tab:blue", "nftsm": "tab:orange", "p_d": "tab:green", "pd_d": "tab:purple"}


def fig_exp_positions(rec: Rec, path: Path) -> None:
    a, meta = rec
    t = a["t"]
    h = meta["human"]
    qmd = h["offset"] + h["amplitude"] * np.sin(h["omega"] * t)
    n = a["qm"].shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t, qmd, color="0.6", lw=1, ls="--", label="q_md = 0.1 + 0.2 sin(0.2 t)")
        ax.plot(t, a["qm"][:, j], color="tab:blue", label=f"q_m{j + 1}")
        ax.plot(t, a["qs"][:, j], color="tab:red", label=f"q_s{j + 1}")
        ax.set_ylabel(f"joint {j + 1} (rad)")
        ax.grid(True, alpha=0.4)
    axes[-1, 0].set_xlabel("time t (s)")
    # One legend above the panels: inside, it would hide the curves.
    axes[0, 0].legend(
        ["q_md = 0.1 + 0.2 sin(0.2 t) (virtual operator's target)", "q_m (master)", "q_s (slave)"],
        loc="lower center",
        bbox_to_anchor=(0.5, 1.0),
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(f"Joint positions of the master and the slave, (16) ({title_suffix(meta)})")
    save(fig, path)


def fig_exp_xi(rec: Rec, path: Path) -> None:
    """xi_s1..xi_sn on one axis against +-1 (the paper's 'ebs1-ebs3')."""
    a, meta = rec
    t, xi = a["t"], a["xis"]
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for j in range(xi.shape[1]):
        ax.plot(t, xi[:, j], label=f"xi_s{j + 1}")
    ax.axhline(1.0, color="k", ls="--", lw=1, label="+1 / -1 (constraint)")
    ax.axhline(-1.0, color="k", ls="--", lw=1)
    out = np.asarray((np.abs(xi) >= 1.0).any(axis=1))
    shade(ax, t, out, label=f"some |xi_sj| >= 1 ({int(out.sum())} samples)")
    lim = max(1.2, min(1.1 * float(np.nanmax(np.abs(xi))) if xi.size else 1.2, 3.0))
    ax.set_ylim(-lim, lim)
    ax.set(
        xlabel="time t (s)",
        ylabel="xi_sj = e_sj / k_j (-)",
        title=f"Transformed slave errors with the constraint, (16) ({title_suffix(meta)})",
    )
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    save(fig, path)


def fig_exp_torque(rec: Rec, path: Path) -> None:
    a, meta = rec
    t, tau = a["t"], a["taus"]
    lim = float(meta["controller"]["torque_limit"])
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for j in range(tau.shape[1]):
        ax.plot(t, tau[:, j], lw=1, label=f"tau_s{j + 1}")
    if np.abs(tau).max(initial=0.0) > 0.5 * lim:
        ax.axhline(lim, color="k", ls=":", lw=1, label=f"torque limit +-{lim:g} N m")
        ax.axhline(-lim, color="k", ls=":", lw=1)
    ax.set(
        xlabel="time t (s)",
        ylabel="tau_s (N m)",
        title=f"Control torque at the slave side, (16) ({title_suffix(meta)})",
    )
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=8)
    save(fig, path)


def fig_compare(recs: dict[str, Rec], scenario: str, path: Path) -> None:
    """||xi_m||, ||xi_s|| (linear, against 1) and ||e_m||, ||e_s|| (log) for every controller."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    meta0 = None
    for c in LABELS:
        rec = recs.get(f"{scenario}__{c}")
        if rec is None:
            continue
        a, meta = rec
        meta0 = meta0 or meta
        for col, s in enumerate("ms"):
            axes[0, col].plot(
                a["t"], np.linalg.norm(a[f"xi{s}"], axis=1), color=COLORS[c], lw=1, label=LABELS[c]
            )
            axes[1, col].semilogy(
                a["t"],
                np.maximum(np.linalg.norm(a[f"e{s}"], axis=1), 1e-6),
                color=COLORS[c],
                lw=1,
                label=LABELS[c],
            )
    for col, side in enumerate(("master", "slave")):
        s = side[0]
        ax = axes[0, col]
        ax.axhline(1.0, color="k", ls="--", lw=1, label="||xi|| = 1")
        top = ax.get_ylim()[1]
        ax.set_ylim(0, min(max(top, 1.2), 4.0))
        ax.set(ylabel=f"||xi_{s}|| (-)", title=f"{side}: ||xi_{s}|| (>= 1 somewhere: a violation)")
        ax = axes[1, col]
        if meta0 is not None:
            k_inf = float(meta0["envelope"]["k_inf"][0])
            ax.axhline(k_inf, color="k", ls=":", lw=1, label=f"k_inf = {k_inf:g} rad")
        ax.set_ylim(1e-4, None)
        ax.set(xlabel="time t (s)", ylabel=f"||e_{s}|| (rad, log)", title=f"{side}: ||e_{s}||")
        for r in range(2):
            axes[r, col].grid(True, which="both", alpha=0.3)
            axes[r, col].legend(loc="upper right", fontsize=8)
    if meta0 is not None:
        fig.suptitle(f"All controllers on {scenario} ({title_suffix(meta0)})")
    save(fig, path)


def practice_label(rec: Rec | None) -> str:
    """The practice form's legend: its gains (the run's own, from its meta)."""
    if rec is None:
        return ""
    name = rec[1].get("controller", {}).get("name", "")
    law = rec[1].get("gains", {}).get(name, {})
    common = f"net_accel {law.get('net_accel', '?')}, ref_lag {law.get('ref_lag', '?')} s"
    if name == "nftsm":  # (38) has no barrier: hold does not apply to it
        return f"practice (c = {law.get('ff_gain', '?')}, {common})"
    return f"practice (c = {law.get('ff_gain', '?')}, hold {law.get('hold', '?')} N m, {common})"


Figure = tuple[str, str, Callable[..., None], tuple[Any, ...], dict[str, Any]]
"""One figure to draw: (file name, caption, draw function, its arguments before the path, its
keyword arguments)."""


def _sim_figures(recs: dict[str, Rec]) -> list[Figure]:
    """Figs 2-8 of paper_sim: F_h, then errors and positions under (38), then under (16)."""
    sim_p, sim_n = recs.get(f"{SIM}__proposed"), recs.get(f"{SIM}__nftsm")
    prac_p = recs.get(f"{SIM}__proposed__reseed__practice")
    prac_n = recs.get(f"{SIM}__nftsm__practice")
    table: list[Figure] = []
    if sim_p is not None:
        table.append(
            (
                "fig02_human_force.png",
                "Fig 2: the human force F_h on the master (paper_sim, profile chosen)",
                fig_force,
                (sim_p,),
                {},
            )
        )
    for law, eq, first, rec, prac in (
        ("nftsm", "(38)", 3, sim_n, prac_n),
        ("proposed", "(16)", 6, sim_p, prac_p),
    ):
        if rec is None:
            continue
        extra = {"practice": prac, "practice_label": practice_label(prac)}
        table += [
            (
                f"fig{first:02d}_master_errors_{law}.png",
                f"Fig {first}: master errors e_m with [-k_a, k_b] under {eq}",
                fig_errors,
                (rec, "master", law),
                extra,
            ),
            (
                f"fig{first + 1:02d}_slave_errors_{law}.png",
                f"Fig {first + 1}: slave errors e_s with [-k_a, k_b] under {eq}",
                fig_errors,
                (rec, "slave", law),
                extra,
            ),
            (
                f"fig{first + 2:02d}_slave_positions_{law}.png",
                f"Fig {first + 2}: slave joint positions under {eq}, with the band the "
                "constraint allows",
                fig_slave_positions,
                (rec, law),
                extra,
            ),
        ]
    return table


def _experiment_figures(recs: dict[str, Rec]) -> list[Figure]:
    """Figs 10-15 of the experiment presets under (16): positions, xi_s, torques."""
    table: list[Figure] = []
    for scn, first in ((EXP_200, 10), (EXP_600, 13)):
        rec = recs.get(f"{scn}__proposed")
        if rec is None:
            continue
        ms = scn.rsplit("_", 1)[-1]
        table += [
            (
                f"fig{first:02d}_exp_{ms}_positions.png",
                f"Fig {first}: experiment, master and slave joint positions, T = {ms}",
                fig_exp_positions,
                (rec,),
                {},
            ),
            (
                f"fig{first + 1:02d}_exp_{ms}_xi_slave.png",
                f"Fig {first + 1}: experiment, xi_s against +-1, T = {ms}",
                fig_exp_xi,
                (rec,),
                {},
            ),
            (
                f"fig{first + 2:02d}_exp_{ms}_torque_slave.png",
                f"Fig {first + 2}: experiment, slave torques, T = {ms}",
                fig_exp_torque,
                (rec,),
                {},
            ),
        ]
    return table


def _compare_figures(recs: dict[str, Rec]) -> list[Figure]:
    """One comparison of every controller per scenario that has a run."""
    return [
        (
            f"compare_{scn}.png",
            f"All controllers on {scn}: ||xi|| and ||e|| of both sides (not a figure of the paper)",
            fig_compare,
            (recs, scn),
            {},
        )
        for scn in SCENARIOS
        if any(f"{scn}__{c}" in recs for c in LABELS)
    ]


def make_figures(recs: dict[str, Rec], fig_dir: Path) -> list[tuple[str, str]]:
    """Draw every figure whose runs exist; return (file name, caption) in report order."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    made: list[tuple[str, str]] = []
    for name, caption, draw, args, extra in (
        *_sim_figures(recs),
        *_experiment_figures(recs),
        *_compare_figures(recs),
    ):
        draw(*args, fig_dir / name, **extra)
        made.append((name, caption))
    return made
