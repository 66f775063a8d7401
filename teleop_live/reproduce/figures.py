"""The paper's figures, redrawn from our recordings (matplotlib, Agg, PNG).

Figs 2-8 come from paper_sim (Fig 2 F_h; 3-5 under (38); 6-8 under (16)), Figs 10-15 from the
experiment presets under (16), plus one comparison of every controller per scenario. Samples
outside the envelope are shaded red on every error plot, so a violation cannot hide.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from teleop_live.reproduce.runs import EXP_200, EXP_600, LABELS, SCENARIOS, SIM  # noqa: E402

DPI = 110
COLORS = {"proposed": "tab:blue", "nftsm": "tab:orange", "p_d": "tab:green", "pd_d": "tab:purple"}
Rec = tuple[dict[str, np.ndarray], dict[str, Any]]


def _shade(ax: Any, t: np.ndarray, mask: np.ndarray, label: str | None = None) -> None:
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


def _ylim(e: np.ndarray, k: float) -> float:
    finite = np.abs(e[np.isfinite(e)])
    peak = float(finite.max()) if finite.size else k
    return max(1.15 * k, min(1.1 * peak, 3.0 * k))


def _save(fig: Any, path: Path) -> None:
    for ax in fig.axes:
        ax.title.set_fontsize(10)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _title_suffix(meta: dict[str, Any]) -> str:
    ch = meta["channel"]
    return f"T_m = {ch['T_m']['value'] * 1e3:.0f} ms, T_s = {ch['T_s']['value'] * 1e3:.0f} ms"


def fig_force(rec: Rec, path: Path) -> None:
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
    _save(fig, path)


def _practice_label(rec: Rec) -> str:
    name = rec[1].get("controller", {}).get("name", "")
    law = rec[1].get("gains", {}).get(name, {})
    common = f"net_accel {law.get('net_accel', '?')}, ref_lag {law.get('ref_lag', '?')} s"
    if name == "nftsm":  # (38) has no barrier: hold does not apply to it
        return f"practice (c = {law.get('ff_gain', '?')}, {common})"
    return f"practice (c = {law.get('ff_gain', '?')}, hold {law.get('hold', '?')} N m, {common})"


def fig_errors(rec: Rec, side: str, controller: str, path: Path,
               practice: Rec | None = None) -> None:  # fmt: skip
    """e_j(t) against [-k_a(t), k_b(t)], one panel per joint; red where |xi_j| >= 1. The
    practice form's run, if given, is drawn thin and dashed beside it."""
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
                    label=_practice_label(practice))  # fmt: skip
        ax.plot(t, a[f"kb{s}"][:, j], "k--", lw=1, label="k_b (upper bound)")
        ax.plot(t, -a[f"ka{s}"][:, j], "k:", lw=1.2, label="-k_a (lower bound)")
        _shade(ax, t, out, label=f"outside envelope ({int(out.sum())} samples)")
        lim = _ylim(e[:, j], float(max(a[f"kb{s}"][0, j], a[f"ka{s}"][0, j])))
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
        f"{side.capitalize()} position errors and the constraint, "
        f"{LABELS[controller]} ({_title_suffix(meta)})",
        fontsize=10,
    )
    _save(fig, path)


def fig_slave_positions(rec: Rec, controller: str, path: Path,
                        practice: Rec | None = None) -> None:  # fmt: skip
    """q_s against the band q_m(t - T_m) + [-k_a, k_b] the constraint allows (and the practice
    form's q_s, thin and dashed, if given)."""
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
                    label=_practice_label(practice))  # fmt: skip
        _shade(ax, t, out, label=f"outside ({int(out.sum())} samples)")
        ax.set_ylabel(f"q_s{j + 1} (rad)")
        ax.grid(True, alpha=0.4)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time t (s)")
    axes[0, 0].set_title(f"Slave joint positions, {LABELS[controller]} ({_title_suffix(meta)})")
    _save(fig, path)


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
    fig.suptitle(f"Joint positions of the master and the slave, (16) ({_title_suffix(meta)})")
    _save(fig, path)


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
    _shade(ax, t, out, label=f"some |xi_sj| >= 1 ({int(out.sum())} samples)")
    lim = max(1.2, min(1.1 * float(np.nanmax(np.abs(xi))) if xi.size else 1.2, 3.0))
    ax.set_ylim(-lim, lim)
    ax.set(
        xlabel="time t (s)",
        ylabel="xi_sj = e_sj / k_j (-)",
        title=f"Transformed slave errors with the constraint, (16) ({_title_suffix(meta)})",
    )
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    _save(fig, path)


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
        title=f"Control torque at the slave side, (16) ({_title_suffix(meta)})",
    )
    ax.grid(True, alpha=0.4)
    ax.legend(loc="upper right", fontsize=8)
    _save(fig, path)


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
        fig.suptitle(f"All controllers on {scenario} ({_title_suffix(meta0)})")
    _save(fig, path)


def make_figures(recs: dict[str, Rec], fig_dir: Path) -> list[tuple[str, str]]:
    """Draw every figure whose runs exist; return (file name, caption) in report order."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    made: list[tuple[str, str]] = []

    def add(name: str, caption: str, draw: Any, *args: Any, **extra: Any) -> None:
        draw(*args, fig_dir / name, **extra)
        made.append((name, caption))

    sim_p, sim_n = recs.get(f"{SIM}__proposed"), recs.get(f"{SIM}__nftsm")
    prac_p = recs.get(f"{SIM}__proposed__reseed__practice")
    prac_n = recs.get(f"{SIM}__nftsm__practice")
    if sim_p is not None:
        add(
            "fig02_human_force.png",
            "Fig 2: the human force F_h on the master (paper_sim, profile chosen)",
            fig_force,
            sim_p,
        )
    if sim_n is not None:
        add(
            "fig03_master_errors_nftsm.png",
            "Fig 3: master errors e_m with [-k_a, k_b] under (38)",
            fig_errors,
            sim_n,
            "master",
            "nftsm",
            practice=prac_n,
        )
        add(
            "fig04_slave_errors_nftsm.png",
            "Fig 4: slave errors e_s with [-k_a, k_b] under (38)",
            fig_errors,
            sim_n,
            "slave",
            "nftsm",
            practice=prac_n,
        )
        add(
            "fig05_slave_positions_nftsm.png",
            "Fig 5: slave joint positions under (38), with the band the constraint allows",
            fig_slave_positions,
            sim_n,
            "nftsm",
            practice=prac_n,
        )
    if sim_p is not None:
        add(
            "fig06_master_errors_proposed.png",
            "Fig 6: master errors e_m with [-k_a, k_b] under (16)",
            fig_errors,
            sim_p,
            "master",
            "proposed",
            practice=prac_p,
        )
        add(
            "fig07_slave_errors_proposed.png",
            "Fig 7: slave errors e_s with [-k_a, k_b] under (16)",
            fig_errors,
            sim_p,
            "slave",
            "proposed",
            practice=prac_p,
        )
        add(
            "fig08_slave_positions_proposed.png",
            "Fig 8: slave joint positions under (16), with the band the constraint allows",
            fig_slave_positions,
            sim_p,
            "proposed",
            practice=prac_p,
        )
    for scn, first in ((EXP_200, 10), (EXP_600, 13)):
        rec = recs.get(f"{scn}__proposed")
        if rec is None:
            continue
        ms = scn.rsplit("_", 1)[-1]
        add(
            f"fig{first:02d}_exp_{ms}_positions.png",
            f"Fig {first}: experiment, master and slave joint positions, T = {ms}",
            fig_exp_positions,
            rec,
        )
        add(
            f"fig{first + 1:02d}_exp_{ms}_xi_slave.png",
            f"Fig {first + 1}: experiment, xi_s against +-1, T = {ms}",
            fig_exp_xi,
            rec,
        )
        add(
            f"fig{first + 2:02d}_exp_{ms}_torque_slave.png",
            f"Fig {first + 2}: experiment, slave torques, T = {ms}",
            fig_exp_torque,
            rec,
        )
    for scn in SCENARIOS:
        if any(f"{scn}__{c}" in recs for c in LABELS):
            add(
                f"compare_{scn}.png",
                f"All controllers on {scn}: ||xi|| and ||e|| of both "
                "sides (not a figure of the paper)",
                fig_compare,
                recs,
                scn,
            )
    return made
