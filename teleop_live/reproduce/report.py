"""metrics.json and report.md, computed only from the recordings on disk.

Every number comes from :func:`teleop_live.run.metrics.run_metrics` applied to the recording a
run wrote (plus the per-joint max |xi_j| the claims need), so anyone can recompute it. No
timestamps or wall times enter metrics.json; the wall time is one separate line of report.md.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.reproduce.claims import judge_all
from teleop_live.reproduce.runs import LABELS, QUICK_DURATION, SCENARIOS, SIM, RunSpec
from teleop_live.run.metrics import run_metrics

COLUMNS = (
    ("peak norm xi", "peak_xi", 4),
    ("samples outside", "outside_samples", None),
    ("time outside (s)", "outside_time", 3),
    ("convergence (s)", "convergence_time", 3),
    ("steady RMS e (rad)", "rms_steady", 5),
    ("peak torque (N m)", "peak_torque", 3),
    ("effort (N^2 m^2 s)", "effort", 3),
)
"""(header, run_metrics key, decimals or None for an integer) of the metrics table."""

TABLE_HEAD = ("scenario", "controller", "side") + tuple(h for h, _, _ in COLUMNS) + ("status",)


def fmt_cell(value: float | int, decimals: int | None) -> str:
    return f"{int(value):d}" if decimals is None else f"{float(value):.{decimals}f}"


def run_entry(
    spec: RunSpec, arrays: dict[str, np.ndarray], meta: dict[str, Any], error: str | None
) -> dict[str, Any]:
    """One run's entry of metrics.json (``error``: the simulation's divergence message)."""
    dt = float(meta["sim"]["dt"])
    done = int(meta.get("completed_steps", arrays["t"].size))
    finite = np.isfinite(arrays["xim"]).all() and np.isfinite(arrays["xis"]).all()
    return {
        "scenario": spec.scenario,
        "controller": spec.controller,
        "recovery": meta["controller"].get("recovery", "none"),
        "practice": spec.practice,
        "requested_duration": spec.duration,
        "recording": f"runs/{spec.key}.npz",
        "error": error,
        "simulated_time": round(done * dt, 9),
        "barrier_clamps": [int(c) for c in meta.get("barrier_clamps", [0, 0])],
        "finite": bool(finite),
        "max_abs_xi": {
            side: [float(v) for v in np.abs(arrays[f"xi{side[0]}"]).max(axis=0, initial=0.0)]
            for side in ("master", "slave")
        },
        "max_abs_xi_quarters": {
            side: _quarter_max(arrays["t"], np.abs(arrays[f"xi{side[0]}"]))
            for side in ("master", "slave")
        },
        "slave_tail_swing": _tail_swing(arrays["t"], arrays["qs"]),
        "master_qmd_rms": _qmd_rms(arrays, meta),
        "metrics": run_metrics(arrays, meta),
    }


def _quarter_max(t: np.ndarray, x: np.ndarray) -> list[float]:
    """max over joints and time of x in each quarter of the run (shows a trend)."""
    if t.size == 0:
        return [0.0] * 4
    edges = np.linspace(t[0], t[-1] + 1e-12, 5)
    out = []
    for i in range(4):
        sel = (t >= edges[i]) & (t < edges[i + 1])
        out.append(float(x[sel].max()) if sel.any() else 0.0)
    return out


def _tail_swing(t: np.ndarray, q: np.ndarray) -> list[float]:
    """max - min of each joint of q over the last 20 % of the run (rad): how far it still moves."""
    if t.size == 0:
        return []
    tail = t >= t[0] + 0.8 * (t[-1] - t[0])
    return [float(v) for v in q[tail].max(axis=0) - q[tail].min(axis=0)]


def _qmd_rms(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> list[float] | None:
    """RMS of q_m - q_md per joint (rad) when a virtual operator drives the master, else None."""
    h = meta["human"]
    if h["kind"] != "operator" or arrays["t"].size == 0:
        return None
    qmd = h["offset"] + h["amplitude"] * np.sin(h["omega"] * arrays["t"])
    return [float(v) for v in np.sqrt(np.mean((arrays["qm"] - qmd[:, None]) ** 2, axis=0))]


def build_metrics(
    entries: dict[str, dict[str, Any]], quick: bool, window: dict[str, Any] | None = None
) -> dict[str, Any]:
    """metrics.json: the runs, and the claims judged from them and from the K1 sweep."""
    return {
        "mode": "quick" if quick else "full",
        "runs": entries,
        "claims": judge_all(entries, window),
    }


def _clean(x: Any) -> Any:
    """JSON has no NaN/inf: write them as strings so the file stays standard JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    path.write_text(json.dumps(_clean(metrics), indent=2, sort_keys=True) + "\n", encoding="utf-8")


def metrics_table(runs: dict[str, dict[str, Any]]) -> list[str]:
    """The markdown table: one row per run and side."""
    lines = ["| " + " | ".join(TABLE_HEAD) + " |", "|" + "|".join("---" for _ in TABLE_HEAD) + "|"]
    for r in runs.values():
        status = "ok" if not r["error"] else f"diverged at {r['simulated_time']:.3f} s"
        for side in ("master", "slave"):
            m = r["metrics"][side]
            law = r["controller"] + (" + reseed" if r.get("recovery") == "reseed" else "")
            law += " + practice" if r.get("practice") else ""
            cells = [r["scenario"], law, side]
            cells += [fmt_cell(m[k], d) for _, k, d in COLUMNS]
            cells.append(status)
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def notes(runs: dict[str, dict[str, Any]], metas: dict[str, dict[str, Any]]) -> list[str]:
    """Plain remarks the table alone hides, each computed from the numbers."""
    out = ["### Notes", ""]
    sat = []
    for key, r in runs.items():
        limit = float(metas[key]["controller"]["torque_limit"])
        hit = [s for s in ("master", "slave") if r["metrics"][s]["peak_torque"] >= limit - 1e-9]
        if hit:
            sat.append(f"{r['scenario']} / {r['controller']} ({', '.join(hit)}, {limit:g} N m)")
    if sat:
        out.append(
            "- Runs whose torque reaches the limit (saturated at some instant): "
            + "; ".join(sat)
            + "."
        )
    base = sorted(
        {
            f"{LABELS[c]} {_num(metas[k]['gains'].get(c))}"
            for k in metas
            for c in ("p_d", "pd_d")
            if metas[k]["controller"]["name"] == c
        }
    )
    same = len(base) <= 2
    out.append(
        "- P+d and PD+d gains (from each run's meta, listed under Parameters): "
        + "; ".join(base)
        + (", the same on every preset" if same else "")
        + ". A gain of 0 is derived per joint from the arm's inertia, the delays and the "
        'torque limit (docs/findings.md, "The baselines"); a gain a preset '
        "sets is used as given. The paper makes no baseline claim on the experiment."
    )
    for scn in SCENARIOS[1:]:
        p, n = runs.get(f"{scn}__proposed"), runs.get(f"{scn}__nftsm")
        if p and n:
            better = [
                k
                for k in ("peak_xi", "rms_steady")
                if n["metrics"]["slave"][k] < p["metrics"]["slave"][k]
            ]
            if better:
                out.append(
                    f"- On {scn}, (38) beats (16) on the slave's "
                    + " and ".join(better)
                    + f" ({n['metrics']['slave']['peak_xi']:.3f} "
                    f"vs {p['metrics']['slave']['peak_xi']:.3f} peak norm xi, "
                    f"{n['metrics']['slave']['rms_steady']:.5f} vs "
                    f"{p['metrics']['slave']['rms_steady']:.5f} rad steady RMS)."
                )
    return out


# --- parameters ------------------------------------------------------------------------


def _num(x: Any, digits: int = 6) -> str:
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    if isinstance(x, list | tuple):
        return "[" + ", ".join(_num(v, digits) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{k}: {_num(v, digits)}" for k, v in x.items()) + "}"
    return str(x)


def _paper_keys(scenario: str) -> set[str]:
    """The parameters the paper's text gives; everything else (Table I is lost) is chosen."""
    keys = {"channel.T_m", "channel.T_s", "envelope.k0", "envelope.k_inf", "envelope.l"}
    if scenario == SIM:
        keys |= {"initial.q_m", "initial.q_s", "initial.dq_m", "initial.dq_s"}
    else:
        keys |= {"human.offset", "human.amplitude", "human.omega"}
    return keys


def _delay(d: dict[str, Any]) -> str:
    if d.get("kind") == "constant":
        return f"{d['value'] * 1e3:g} ms (constant)"
    return _num(d)


def parameter_rows(scenario: str, meta: dict[str, Any]) -> list[tuple[str, str]]:
    """(name, value) of every scenario-level parameter of a run's meta."""
    rows: list[tuple[str, str]] = []
    sim = meta["sim"]
    rows += [
        ("sim.duration (s)", _num(sim["duration"])),
        ("sim.dt (s)", _num(sim["dt"])),
        ("sim.seed", _num(sim["seed"])),
        ("sim.integrator", meta.get("integrator", "?")),
    ]
    rows += [
        ("robot.urdf", Path(meta["robot"]["urdf"]).name),
        ("robot.gravity (m/s^2)", _num(meta["robot"]["gravity"])),
    ]
    models = meta.get("models", {})
    for kind in ("nominal", "actual"):
        if models.get(kind):
            mm = models[kind][0]
            rows.append((f"models.{kind}.masses (kg)", _num(mm["masses"])))
            rows.append((f"models.{kind}.joint_offsets (m)", _num(mm["joint_offsets"])))
    for k, v in meta["plant"].items():
        rows.append((f"plant.{k}", _num(v)))
    for k, v in meta["initial"].items():
        rows.append(
            (f"initial.{k} (rad{'/s' if k.startswith('dq') else ''})", _num(v) if v else "zero")
        )
    ch = meta["channel"]
    rows += [("channel.T_m", _delay(ch["T_m"])), ("channel.T_s", _delay(ch["T_s"]))]
    for k in ("jitter_m", "jitter_s", "loss_m", "loss_s", "accel_cutoff"):
        rows.append((f"channel.{k}", _num(ch[k])))
    for k in ("k0", "k_inf", "l"):
        rows.append((f"envelope.{k}", _num(meta["envelope"][k])))
    rows.append(("controller.torque_limit (N m)", _num(meta["controller"]["torque_limit"])))
    h = meta["human"]
    keep = (
        ("kind", "times", "forces")
        if h["kind"] == "profile"
        else ("kind", "offset", "amplitude", "omega", "kp", "kd")
        if h["kind"] == "operator"
        else tuple(h)
    )
    for k in keep:
        rows.append((f"human.{k}", _num(h[k])))
    env = meta["environment"]
    rows.append(("environment.wall", _num(env["wall"])))
    return rows


def _source(scenario: str, name: str) -> str:
    base = name.split(" ", maxsplit=1)[0]
    return "paper" if base in _paper_keys(scenario) else "**CHOSEN**"


def parameters_section(metas: dict[str, dict[str, Any]]) -> list[str]:
    lines = [
        "## Parameters",
        "",
        "Read from each run's recording meta. *paper* = stated in the paper's text; "
        "**CHOSEN** = ours (Table I, with the plant values and gains, did not survive the "
        "extraction; the F_h profile, durations and torque limits are ours too).",
        "",
    ]
    for scn in SCENARIOS:
        keys = [k for k in metas if k.startswith(f"{scn}__")]
        if not keys:
            continue
        meta = metas[keys[0]]
        lines += [f"### {scn}", "", "| parameter | value | source |", "|---|---|---|"]
        for name, value in parameter_rows(scn, meta):
            lines.append(f"| {name} | {value} | {_source(scn, name)} |")
        g = meta["gains"]
        shared = g.get("nftsm") is None or g.get("nftsm") == g.get("proposed")
        same = "(38) uses the gains of (16)" if shared else "(38) and (16) gains DIFFER"
        lines += [
            "",
            f"Gains (all **CHOSEN**; {same}):",
            "",
            "| controller | gains |",
            "|---|---|",
        ]
        for k in keys:
            m = metas[k]
            c = m["controller"]["name"]
            gains = m["gains"].get(c) or (m["gains"].get("proposed") if c == "nftsm" else None)
            lines.append(f"| {LABELS.get(c, c)} | {_num(gains) if gains else 'defaults'} |")
        lines.append("")
    return lines


# --- claim (b) over its window -----------------------------------------------------------


def _pair(x: list[Any] | None, digits: int | None) -> str:
    if x is None:
        return "-"
    return " / ".join(fmt_cell(v, digits) for v in x)


def _side(n: dict[str, Any] | None) -> tuple[str, str, str]:
    """(status, peak norm xi m / s, samples outside m / s) of one sweep row's numbers."""
    if n is None:
        return "missing", "-", "-"
    if "peak_xi" not in n:
        return n["status"], "-", "-"
    return n["status"], _pair(n["peak_xi"], 3), _pair(n["outside_samples"], None)


def window_section(claim: dict[str, Any], figure: str | None) -> list[str]:
    """The K1 table of claim (b), its figure, and the verdicts over the window and at the
    preset, every cell read from the sweep's rows (metrics.json claims.b.numbers.window)."""
    window = claim.get("numbers", {}).get("window")
    if not window:
        return []
    key = window["key"]
    short = key.rsplit(".", 1)[-1]
    lines = [
        f"## Claim (b) over a window of {short}",
        "",
        f"A sweep of `{key}` on {window['scenario']} under (16) and (38) with equal gains "
        f"(`teleop-live sweep {window['scenario']} --set {key}=...  --controllers "
        "proposed,nftsm`; rows in `sweep_claim_b/results.csv`). (16) *holds* when it runs to "
        "the end with no sample outside the envelope, no barrier clamp and (with recovery "
        "on) no recovery; (38) *violates* when some sample leaves the envelope.",
        "",
    ]
    for g in window["groups"]:
        if g["variant"]:
            lines += [f"### {g['variant']}", ""]
        lines += [
            f"| {short} | (16) status | (16) peak norm xi m / s | (16) samples outside m / s "
            "| (38) status | (38) peak norm xi m / s | (38) samples outside m / s "
            "| (16) holds | (38) violates | claim (b) |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        yes = {True: "yes", False: "no", None: "no result"}
        for pt in g["points"]:
            ps, pp, po = _side(pt["proposed"])
            ns, np_, no = _side(pt["nftsm"])
            mark = " (preset)" if pt == g["at_preset"] else ""
            lines.append(
                f"| {_num(pt['value'])}{mark} | {ps} | {pp} | {po} | {ns} | {np_} | {no} | "
                f"{yes[pt['proposed_held']]} | {yes[pt['nftsm_violated']]} | "
                f"{'holds' if pt['claim_holds'] else '-'} |"
            )
        where = f" ({g['variant']})" if g["variant"] else ""
        inside = (
            f"holds for {short} = {g['window_text']}"
            if g["window"]
            else f"holds at no swept {short}"
        )
        lines += [
            "",
            f"Claim (b){where} {inside}. Verdict (b) over the window{where}: **{g['verdict']}**.",
            "",
            f"Verdict (b) at the preset {short} = {_num(g['preset'])}{where}: "
            + (f"**{g['verdict_at_preset']}**." if g["at_preset"] else "not swept."),
            "",
        ]
    if figure:
        caption = (
            f"Top: peak ||xi|| (master solid, slave dashed) against {short}, with the envelope "
            "at ||xi|| = 1; bottom: samples outside the envelope; shaded green: where claim "
            "(b) holds."
            if not window["variants"]
            else f"One heat map per controller of log10 peak ||xi|| over {short} and "
            f"{', '.join(window['variants'])}; boxed cells left the envelope."
        )
        lines += [f"![claim (b) over {short}](figures/{figure})", "", caption, ""]
    return lines


# --- the report ------------------------------------------------------------------------


def practical_section(runs: dict[str, dict[str, Any]]) -> list[str]:
    """(16) as the paper writes it (the presets, recovery "none") beside the practical law
    (recovery "reseed": the discrete-time-safe form and the re-seeded envelope), per scenario."""
    pairs = []
    for scn in SCENARIOS:
        paper, practical = runs.get(f"{scn}__proposed"), runs.get(f"{scn}__proposed__reseed")
        if paper and practical:
            both = [paper, practical]
            if f"{scn}__proposed__reseed__practice" in runs:
                both.append(runs[f"{scn}__proposed__reseed__practice"])
            pairs.append((scn, *both))
    if not pairs:
        return []
    lines = [
        "## (16) as written and with recovery on",
        "",
        'The presets run the paper\'s (16) (`[controller] recovery = "none"`); each is run '
        'once more with `recovery = "reseed"`: the law departs from (16) only where a 1 ms '
        "step cannot integrate it (steps below the barrier floor, robust gain capped) and "
        "re-seeds the envelope if an error reaches its barrier (teleop_live/maths/barrier.py, "
        "teleop_live/maths/recovery.py). Samples outside are counted against the envelope in "
        "force. "
        "On paper_sim the practice forms run too (`reseed + practice`: a share ff_gain of the "
        "other arm's acceleration fed forward, reaching gains sized to hold a hand, the "
        "network without q'' in its input, and the errors taken against the other arm's "
        "delayed position through a 0.1 s lag, so their e is q - r; "
        'docs/findings.md, "The law in practice"); Figs 3-8 draw them dashed.',
        "",
        "| scenario | recovery | peak norm xi m / s | samples outside m / s | "
        "convergence (s) m / s | departures from (16) m / s | recoveries m / s | status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scn, *both in pairs:
        for r in both:
            m, s = r["metrics"]["master"], r["metrics"]["slave"]
            status = "ok" if not r["error"] else f"diverged at {r['simulated_time']:.3f} s"
            law = r.get("recovery", "none") + (" + practice" if r.get("practice") else "")
            lines.append(
                f"| {scn} | {law} | {m['peak_xi']:.3f} / "
                f"{s['peak_xi']:.3f} | {m['outside_samples']} / {s['outside_samples']} | "
                f"{m['convergence_time']:.2f} / {s['convergence_time']:.2f} | "
                f"{r['barrier_clamps'][0]} / {r['barrier_clamps'][1]} | "
                f"{m.get('recoveries', 0)} / {s.get('recoveries', 0)} | {status} |"
            )
    lines.append("")
    return lines


def write_report(
    path: Path,
    metrics: dict[str, Any],
    metas: dict[str, dict[str, Any]],
    figures: list[tuple[str, str]],
    wall_line: str,
    window_figure: str | None = None,
) -> None:
    runs, claims = metrics["runs"], metrics["claims"]
    quick = metrics["mode"] == "quick"
    lines = ["# Reproduction of Yang, Hua, Guan (IEEE T-Cyb), Section IV", ""]
    if quick:
        lines += [
            f"> **Quick mode**: every run is {QUICK_DURATION:g} s long. The numbers check "
            "the pipeline; the verdicts below do not test the paper.",
            "",
        ]
    lines += [
        "Command: `teleop-live reproduce" + (" --quick" if quick else "") + "`. Every number "
        "below is `run_metrics` of the recording in `runs/` (also in `metrics.json`); the "
        "simulation is deterministic per scenario and seed.",
        "",
        f"Wall time: {wall_line}",
        "",
        "## Claims",
        "",
    ]
    for key in "abcd":
        c = claims[key]
        lines += [
            f"- **{c['claim']}**",
            f"  Verdict ({key}): **{c['verdict']}**. {c['detail']}",
            "",
        ]
    lines += window_section(claims["b"], window_figure)
    lines += practical_section(runs)
    lines += [
        "## Metrics",
        "",
        "Per side: peak ||xi|| over time; samples (and seconds) with some |xi_j| >= 1; "
        "convergence = the last time some e_j is outside the final band (-k_a_inf, "
        "k_b_inf), the run's end if it never settles; RMS of e over the last 20 % of the "
        "run; peak |tau_j|; effort = integral of ||tau||^2 dt.",
        "",
    ]
    lines += metrics_table(runs)
    lines += [
        "",
        "Per-joint max_t |xi_j| (the constraint holds on joint j iff < 1):",
        "",
        "| scenario | controller | master | slave | D <= 0 clamps (m / s) |",
        "|---|---|---|---|---|",
    ]
    for r in runs.values():
        mx = r["max_abs_xi"]
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {_num(mx['master'])} | "
            f"{_num(mx['slave'])} | {r['barrier_clamps'][0]} / "
            f"{r['barrier_clamps'][1]} |"
        )
    lines += [
        "",
        "Beyond the metrics: max |xi_j| in each quarter of the run (a trend), how far "
        "each slave joint still swings over the last 20 % (max - min), and, on the "
        "experiment, how well the master follows q_md (RMS of q_m - q_md):",
        "",
        "| scenario | controller | max abs xi by quarter, master | ... slave | "
        "slave swing, last 20 % (rad) | RMS q_m - q_md (rad) |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs.values():
        qx = r["max_abs_xi_quarters"]
        qmd = r["master_qmd_rms"]
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {_num(qx['master'], 3)} | "
            f"{_num(qx['slave'], 3)} | {_num(r['slave_tail_swing'], 3)} | "
            f"{_num(qmd, 3) if qmd is not None else '-'} |"
        )
    lines += ["", *notes(runs, metas)]
    lines += [
        "",
        "## Figures",
        "",
        "Red shading marks samples outside the envelope. The experiment figures use a "
        "serial 3-DOF approximation of the PHANToM Premium 1.5 (urdf/phantom_3dof.urdf) and "
        "a virtual operator (a PD spring pulling the master to q_md), not the real "
        "devices.",
        "",
    ]
    for name, caption in figures:
        lines += [f"### {caption}", "", f"![{caption}](figures/{name})", ""]
    lines += parameters_section(metas)
    if SIM not in {r["scenario"] for r in runs.values()}:
        lines.append("(paper_sim was not run.)")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
