"""Figures of a sweep, drawn from results.csv (matplotlib, Agg, PNG).

- One swept key: peak ||xi|| (master solid, slave dashed) and samples outside the envelope
  against the key, one colour per controller, with the ||xi|| = 1 line.
- Two swept keys: one heat map per controller of the peak ||xi|| (the worse side), with the
  cells where some sample left the envelope outlined and marked with a cross.

With several seeds a point shows the worst seed (a constraint holds only if it holds for
every seed). Numeric values are placed by value; other values (strings) in the given order.
Runs that diverged are drawn with an x; failed runs are left out.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from teleop_live.sweep.grid import SweepPlan  # noqa: E402
from teleop_live.sweep.values import Axis, cell, show  # noqa: E402
from teleop_live.sweep.worker import DIVERGED, FINISHED  # noqa: E402

DPI = 110
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red", "tab:brown")


def _numeric(axis: Axis) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in axis.values)


def _positions(axis: Axis) -> list[float]:
    return [float(v) for v in axis.values] if _numeric(axis) else list(range(len(axis.values)))


def _label(axis: Axis) -> list[str]:
    return [show(v) for v in axis.values]


class Cell:
    """The worst seed of one (values, controller) combination."""

    def __init__(self) -> None:
        self.peak = {"master": -math.inf, "slave": -math.inf}
        self.outside = {"master": 0, "slave": 0}
        self.diverged = False
        self.seen = False

    def add(self, row: dict[str, str]) -> None:
        if row.get("status") not in FINISHED:
            return
        self.seen = True
        for side in ("master", "slave"):
            self.peak[side] = max(self.peak[side], float(row[f"{side}.peak_xi"]))
            self.outside[side] = max(self.outside[side], int(row[f"{side}.outside_samples"]))
        self.diverged = self.diverged or row.get("status") == DIVERGED

    @property
    def worst_peak(self) -> float:
        return max(self.peak.values())

    @property
    def violates(self) -> bool:
        return sum(self.outside.values()) > 0


def cells(plan: SweepPlan, rows: list[dict[str, str]]) -> dict[tuple[str, ...], Cell]:
    """(value cells..., controller) -> Cell, over every seed."""
    out: dict[tuple[str, ...], Cell] = {}
    for r in rows:
        key = (*(r.get(k, "") for k in plan.keys), r.get("controller", ""))
        out.setdefault(key, Cell()).add(r)
    return out


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _title(plan: SweepPlan, extra: str = "") -> str:
    name = Path(plan.scenario_path).stem
    seeds = f", worst of {len(plan.seeds)} seeds" if len(plan.seeds) > 1 else ""
    dur = f", {plan.duration:g} s runs" if plan.duration is not None else ""
    return f"{name}{dur}{seeds}{extra}"


def _shade(axes: list[Any], x: np.ndarray, picked: list[bool], label: str) -> None:
    """Shade each run of picked positions, half-way to the neighbours (e.g. a claim's window)."""
    if not any(picked):
        return
    order = np.argsort(x)
    xs, sel = x[order], [picked[i] for i in order]
    gaps = np.diff(xs) if xs.size > 1 else np.array([1.0])
    lo = [xs[i] - (gaps[i - 1] if i > 0 else gaps[0]) / 2 for i in range(xs.size)]
    hi = [xs[i] + (gaps[i] if i < gaps.size else gaps[-1]) / 2 for i in range(xs.size)]
    first = True
    for i, on in enumerate(sel):
        if on:
            for ax in axes:
                ax.axvspan(lo[i], hi[i], color="tab:green", alpha=0.12, lw=0,
                           label=label if first and ax is axes[0] else None)  # fmt: skip
            first = False


def plot_one_key(
    plan: SweepPlan,
    rows: list[dict[str, str]],
    path: Path,
    highlight: list[Any] | None = None,
    highlight_label: str = "",
) -> Path:
    (axis,) = plan.axes
    grid = cells(plan, rows)
    x = np.array(_positions(axis))
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6.4), sharex=True)
    if highlight:
        chosen = {cell(v) for v in highlight}
        _shade([ax1, ax2], x, [cell(v) in chosen for v in axis.values], highlight_label)
    peaks: list[float] = []
    for ci, ctrl in enumerate(plan.controllers):
        color = COLORS[ci % len(COLORS)]
        for side, style, marker in (("master", "-", "o"), ("slave", "--", "s")):
            ys, outs, divs = [], [], []
            for v in axis.values:
                c = grid.get((cell(v), ctrl))
                ok = c is not None and c.seen
                ys.append(c.peak[side] if ok and c is not None else np.nan)
                outs.append(c.outside[side] if ok and c is not None else np.nan)
                divs.append(bool(ok and c is not None and c.diverged))
            y = np.array(ys, dtype=float)
            peaks += [v for v in ys if math.isfinite(v)]
            lab = f"{ctrl}, {side}"
            ax1.plot(x, y, style, marker=marker, color=color, label=lab, markersize=4)
            ax2.plot(x, np.array(outs, dtype=float), style, marker=marker, color=color, label=lab,
                     markersize=4)  # fmt: skip
            d = np.array(divs)
            if d.any():
                ax1.plot(x[d], y[d], "x", color="black", markersize=9, mew=2)
    ax1.axhline(1.0, color="red", lw=1.2, label="||xi|| = 1 (envelope)")
    if peaks and max(peaks) / max(min(peaks), 1e-12) > 20:
        ax1.set_yscale("log")
    ax1.set(ylabel="peak ||xi|| over the run", title=_title(plan, f": peak ||xi|| vs {axis.key}"))
    ax2.set(
        ylabel="samples outside the envelope",
        xlabel=axis.key,
        title="samples with some |xi_j| >= 1 (0 = the constraint held)",
    )
    if not _numeric(axis):
        ax2.set_xticks(x, _label(axis))
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.4)
    ax1.legend(fontsize=7, ncol=2, loc="best")
    if any(c.diverged for c in grid.values()):
        ax1.text(0.01, 0.02, "x: the run diverged", transform=ax1.transAxes, fontsize=8)
    return _save(fig, path)


def plot_two_keys(plan: SweepPlan, rows: list[dict[str, str]], path: Path) -> Path:
    ax_x, ax_y = plan.axes
    grid = cells(plan, rows)
    n = len(plan.controllers)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 1.4, 4.4), squeeze=False)
    # log10 of the peak, white at ||xi|| = 1: blue cells stayed inside, red ones did not.
    logs = [math.log10(max(c.worst_peak, 1e-6)) for c in grid.values() if c.seen]
    span = max([abs(v) for v in logs] + [0.05])
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span)
    image: Any = None
    small = len(ax_x.values) * len(ax_y.values) <= 150
    for ci, ctrl in enumerate(plan.controllers):
        ax = axes[0][ci]
        z = np.full((len(ax_y.values), len(ax_x.values)), np.nan)
        for i, vy in enumerate(ax_y.values):
            for j, vx in enumerate(ax_x.values):
                c = grid.get((cell(vx), cell(vy), ctrl))
                if c is None or not c.seen:
                    continue
                z[i, j] = math.log10(max(c.worst_peak, 1e-6))
                if c.violates:
                    box = Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="black", lw=2.5)
                    ax.add_patch(box)
                    ax.plot(j, i - 0.18, "x", color="black", markersize=9, mew=2)
                if small:
                    text = f"{c.worst_peak:.3g}" + (" (div.)" if c.diverged else "")
                    ax.text(j, i + 0.2, text, ha="center", va="center", fontsize=7)
        image = ax.imshow(z, origin="lower", norm=norm, cmap="coolwarm", aspect="auto")
        ax.set_xticks(range(len(ax_x.values)), _label(ax_x), rotation=45, fontsize=7)
        ax.set_yticks(range(len(ax_y.values)), _label(ax_y), fontsize=7)
        ax.set(xlabel=ax_x.key, ylabel=ax_y.key, title=f"{ctrl}: peak ||xi|| (worse side)")
        ax.title.set_fontsize(9)
    if image is not None:
        bar = fig.colorbar(image, ax=axes[0].tolist(), shrink=0.9)
        bar.set_label("log10 peak ||xi||  (0: ||xi|| = 1, the envelope)")
    fig.suptitle(
        _title(plan, ": boxed x = some sample outside the envelope; div. = diverged"), fontsize=9
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_sweep(
    plan: SweepPlan,
    rows: list[dict[str, str]],
    out: Path,
    highlight: list[Any] | None = None,
    highlight_label: str = "",
) -> Path | None:
    """The sweep's figure at ``out``; None with more than two swept keys. With one key,
    ``highlight`` values are shaded (``highlight_label`` in the legend)."""
    if len(plan.axes) == 1:
        return plot_one_key(plan, rows, out, highlight, highlight_label)
    if len(plan.axes) == 2:
        return plot_two_keys(plan, rows, out)
    return None
