"""``OUT/report.md`` of ``teleop-live compare``: the table law x delay, the figures, the runs.

The table's columns, each from the run named (docs/compare.md says how each is computed):

- **stable**: the ``contact`` and ``network`` runs' verdicts (:mod:`teleop_live.sweep.stability`);
- **tracking**: the end effectors' RMS error, ``contact`` run, mm;
- **force**: F_h / F_e in steady contact while the hand pushes, ``contact`` run;
- **drift**: the end effectors' offset at rest after contact, mm; "(moving)": the pair never
  rested, the offset it ends with;
- **free speed (bound)**: the master's mean joint speed under the hand before contact, and the
  bound a synchronization error held inside the envelope puts on it, k_inf / (T_m + T_s +
  2 beta) (docs/compare.md, "Free-motion speed"), ``contact`` run;
- **Z-width**: the stiffest wall held stably, N/m (bisection);
- **passivity**: the least PO of each side, J (``contact`` run; negative: that port gave out
  more energy than it took);
- **Z_t error**: the mean |Z_t - Z_e| / |Z_e| over 0.1-5 Hz, ``wall`` run (with the share of
  it the slave was in contact, when it left the wall: Z_t is then no linear identification).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.compare.analysis import BAND
from teleop_live.run.field import energy_series
from teleop_live.run.recordings.npz import read_recording


def _run(results: dict[str, Any], law: str, delay: float, task: str) -> dict[str, Any]:
    return results["runs"].get(f"{law}|{delay:g}|{task}", {})


def _stable(run: dict[str, Any]) -> str:
    v = run.get("verdict")
    if v is None:
        return "failed"
    return "yes" if v["stable"] else f"no ({v['reason']})"


def _get(run: dict[str, Any], *keys: str) -> Any:
    x: Any = run.get("field")
    for key in keys:
        if not isinstance(x, dict):
            return None
        x = x.get(key)
    return x


def _num(x: Any, scale: float = 1.0, spec: str = ".3g") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return format(x * scale, spec)


def _z_error(run: dict[str, Any]) -> str:
    err = run.get("Z_error")
    if err is None:
        return "-"
    frac = run.get("contact_fraction", 1.0)
    note = "" if frac >= 0.99 else f" (in contact {frac:.0%} of it)"
    return f"{err['mean']:.2f}{note}"


def _drift(run: dict[str, Any]) -> str:
    at_rest = _get(run, "drift", "ee_mean")
    if at_rest is not None:
        return _num(at_rest, 1e3)
    end = run.get("end_offset_ee")
    return "-" if end is None else f"{end * 1e3:.3g} (moving)"


def _zwidth(results: dict[str, Any], law: str, delay: float) -> str:
    z = results["zwidth"].get(f"{law}|{delay:g}")
    if z is None:
        return "-"
    if z["relation"] == "<":
        text = "0"
    elif z["relation"] == ">=":
        text = f">= {z['k']:.3g}"
    else:
        text = f"{z['k']:.3g}"
    return text + (" (non-monotonic)" if z["non_monotonic"] else "")


def table(results: dict[str, Any]) -> list[str]:
    """The report's table, one row per law and delay (markdown lines)."""
    lines = [
        "| law | delay s | stable (contact / network) | tracking mm | force F_h/F_e | "
        "drift mm | free speed (bound) rad/s | Z-width N/m | passivity: min PO_m / PO_s J "
        "| Z_t error |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for law in results["laws"]:
        for delay in results["delays"]:
            c = _run(results, law, delay, "contact")
            n = _run(results, law, delay, "network")
            w = _run(results, law, delay, "wall")
            lines.append(
                f"| {law} | {delay:g} | {_stable(c)} / {_stable(n)} "
                f"| {_num(_get(c, 'tracking', 'rms_ee'), 1e3)} "
                f"| {_num(_get(c, 'force_tracking', 'ratio_pushing'))} "
                f"| {_drift(c)} "
                f"| {_num(_get(c, 'free_motion', 'mean'))} "
                f"({_num(_get(c, 'free_motion', 'bound'))}) "
                f"| {_zwidth(results, law, delay)} "
                f"| {_num(_get(c, 'energy', 'po_master_min'))} / "
                f"{_num(_get(c, 'energy', 'po_slave_min'))} "
                f"| {_z_error(w)} |"
            )
    return lines


def _complex(pairs: list[list[float]]) -> np.ndarray:
    return np.array([complex(a, b) for a, b in pairs])


def bode(out: Path, results: dict[str, Any], law: str) -> Path | None:
    """|Z_t| and its phase at each delay, free and against the wall, beside the wall's Z_e."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 6.0))
    drawn = False
    ref = None
    for delay in results["delays"]:
        for task, style in (("free", ":"), ("wall", "-")):
            run = _run(results, law, delay, task)
            if "Z_t" not in run:
                continue
            f, z = np.array(run["freqs"]), _complex(run["Z_t"])
            label = f"{task}, T = {delay:g} s"
            ax_m.loglog(f, np.abs(z), style, marker="o", markersize=2.5, label=label)
            ax_p.semilogx(f, np.degrees(np.angle(z)), style, marker="o", markersize=2.5)
            drawn = True
            if task == "wall" and "Z_e" in run:
                ref = (f, _complex(run["Z_e"]))
    if not drawn:
        plt.close(fig)
        return None
    if ref is not None:
        ax_m.loglog(ref[0], np.abs(ref[1]), "k--", label="Z_e (the wall)")
        ax_p.semilogx(ref[0], np.degrees(np.angle(ref[1])), "k--")
    for ax in (ax_m, ax_p):
        ax.axvspan(*BAND, color="0.9", zorder=0)
        ax.grid(True, which="both", alpha=0.3)
    ax_m.set_ylabel("|Z_t|, N s/m")
    ax_p.set_ylabel("phase, deg")
    ax_p.set_ylim(-190, 190)
    ax_p.set_xlabel("frequency, Hz (shaded: the band of the Z_t error)")
    ax_m.legend(fontsize=7, ncol=2)
    ax_m.set_title(f"{law}: transmitted impedance at the hand, along +x")
    path = out / "figures" / f"bode_{law}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def energies(out: Path, results: dict[str, Any], law: str) -> Path | None:
    """PO_m, PO_s and the controllers' energy over the ``contact`` run, each delay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.0, 6.5))
    drawn = False
    for delay in results["delays"]:
        run = _run(results, law, delay, "contact")
        file = out / run.get("recording", "")
        if "field" not in run or not file.is_file():
            continue
        arrays, meta = read_recording(file)
        e = energy_series(arrays, meta)
        for ax, key in zip(axes, ("hand", "environment", "controllers"), strict=True):
            ax.plot(e["t"], e[key], label=f"T = {delay:g} s")
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    titles = ("PO_m = int F_h . q'_m dt, J", "PO_s = -int F_e . q'_s dt, J",
              "controllers and channel, J")  # fmt: skip
    for ax, title in zip(axes, titles, strict=True):
        ax.set_ylabel(title, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"{law}: energy through the contact task (push 3 s, release)")
    axes[-1].set_xlabel("t, s")
    path = out / "figures" / f"energy_{law}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(out: Path, results: dict[str, Any], log: Callable[[str], None]) -> Path:
    """``out/report.md`` (and its figures) from ``results``."""
    lines = [
        "# teleop-live compare",
        "",
        f"{len(results['laws'])} laws, delays {', '.join(f'{d:g}' for d in results['delays'])} s "
        f"each way{' (--quick)' if results['quick'] else ''}, on {results['executor']}: "
        f"{len(results['runs'])} recorded runs ({results['task_runs_per_s']:.2f} runs/s) and "
        f"the Z-width's ({results['zwidth_runs_per_s']:.2f} runs/s), {results['wall_s']:.0f} s.",
        "",
        "Every task is the `wall` preset (the sandbox's 2-DOF arms, a 20 kN/m wall 3 cm in front "
        "of the slave) at the delay: `contact` pushes 10 N for 3 s and lets go; `network` adds "
        "normal jitter (20 ms) and Gilbert-Elliott bursty loss both ways; `free` and `wall` "
        "drive a multisine at the master's end effector, without and against the wall. How "
        "each number is computed: docs/compare.md. Each is recomputable from the recordings "
        "below (`teleop_live.compare.analysis`).",
        "",
        *table(results),
        "",
        f"Z-width grid: {results['zwidth_grid']['k_lo']:g} to {results['zwidth_grid']['k_hi']:g} "
        f"N/m, neighbours {1 + results['zwidth_grid']['rtol']:g}x apart.",
        "",
        "## Figures",
        "",
    ]
    for law in results["laws"]:
        for kind, draw in (("transparency", bode), ("energy", energies)):
            path = draw(out, results, law)
            if path is not None:
                lines.append(f"![{law}, {kind}]({path.relative_to(out)})")
        lines.append("")
    lines += ["## Recordings", ""]
    for key, run in results["runs"].items():
        note = "" if run["status"] == "ok" else f" ({run['status']}: {run.get('error')})"
        lines.append(f"- `{run['recording']}`: {key.replace('|', ', ')}{note}")
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
