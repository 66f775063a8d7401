"""The paper's four claims, judged from the runs' metrics (pure functions of numbers).

Each judge takes the ``runs`` mapping of metrics.json (key ``<scenario>__<controller>``) and
returns ``{"claim", "verdict", "detail", "numbers"}``; ``verdict`` is "Reproduced" or
"Not reproduced", nothing in between: the detail says what was measured and why.
"""

from __future__ import annotations

from typing import Any

from teleop_live.reproduce.runs import EXP_200, EXP_600, LABELS, SCENARIOS, SIM
from teleop_live.reproduce.window import spans
from teleop_live.sweep.values import show

REPRODUCED = "Reproduced"
NOT_REPRODUCED = "Not reproduced"

Runs = dict[str, dict[str, Any]]


def _run(runs: Runs, scenario: str, controller: str) -> dict[str, Any] | None:
    return runs.get(f"{scenario}__{controller}")


def _outside(run: dict[str, Any]) -> tuple[int, int]:
    m = run["metrics"]
    return m["master"]["outside_samples"], m["slave"]["outside_samples"]


def _status(run: dict[str, Any]) -> str:
    return f"diverged ({run['error']})" if run["error"] else "ran to the end"


def _max_xi(runs: Runs, scenario: str, controller: str) -> float:
    r = _run(runs, scenario, controller)
    return max(r["max_abs_xi"]["master"] + r["max_abs_xi"]["slave"]) if r else float("nan")


def _verdict(ok: bool) -> str:
    return REPRODUCED if ok else NOT_REPRODUCED


def claim_a(runs: Runs) -> dict[str, Any]:
    """(a) Under (16) the constraints -k_a < e < k_b are never violated."""
    parts, ok, numbers = [], True, {}
    for scn in SCENARIOS:
        r = _run(runs, scn, "proposed")
        if r is None:
            continue
        om, os_ = _outside(r)
        clamps = r["barrier_clamps"]
        peak = (r["metrics"]["master"]["peak_xi"], r["metrics"]["slave"]["peak_xi"])
        good = om == 0 and os_ == 0 and not r["error"] and sum(clamps) == 0
        ok = ok and good
        numbers[scn] = {
            "outside_samples": [om, os_],
            "barrier_clamps": clamps,
            "max_abs_xi": r["max_abs_xi"],
            "error": r["error"],
        }
        parts.append(
            f"{scn}: {om} master / {os_} slave samples outside, max |xi_j| "
            f"{max(r['max_abs_xi']['master']):.3f} / {max(r['max_abs_xi']['slave']):.3f} "
            f"(peak ||xi|| {peak[0]:.3f} / {peak[1]:.3f}), D <= 0 clamps {clamps[0]} / "
            f"{clamps[1]}, {_status(r)}"
        )
    why = (
        "every sample of every (16) run keeps |xi_j| < 1"
        if ok
        else "some (16) run left the envelope, crossed the barrier or diverged"
    )
    return {
        "claim": "(a) the constraints are never violated under (16)",
        "verdict": _verdict(ok and bool(parts)),
        "detail": "; ".join(parts) + f". So {why}.",
        "numbers": numbers,
    }


def _listing(values: list[Any], pred: list[bool | None], short: str) -> str:
    picked = [v for v, ok in zip(values, pred, strict=True) if ok]
    return f"{short} = {spans(values, picked)}" if picked else f"no swept {short}"


def claim_b(runs: Runs, window: dict[str, Any] | None = None) -> dict[str, Any]:
    """(b) With the same gains, (38) lets the errors leave the envelope while (16) does not
    (paper_sim, Figs 3-4). Judged from the rows of the K1 sweep (:mod:`.window`): over the
    window and at the preset; the matrix runs at the preset add context only."""
    claim = (
        "(b) (38) violates the constraints with equal gains while (16) does not (Figs 3-4), "
        "over a window of K1 and at the preset"
    )
    if not window or not window["groups"]:
        return {
            "claim": claim,
            "verdict": NOT_REPRODUCED,
            "detail": "the K1 sweep is missing.",
            "numbers": {},
        }
    key, values = window["key"], window["values"]
    short = key.rsplit(".", 1)[-1]
    parts = []
    for g in window["groups"]:
        pts = g["points"]
        held = _listing(values, [pt["proposed_held"] for pt in pts], short)
        viol = _listing(values, [pt["nftsm_violated"] for pt in pts], short)
        missing = [show(pt["value"]) for pt in pts if pt["proposed_held"] is None]
        missing += [show(pt["value"]) for pt in pts if pt["nftsm_violated"] is None]
        at = g["at_preset"]
        where = f" ({g['variant']})" if g["variant"] else ""
        text = (
            f"{where.strip()} (16) held (no sample outside, no barrier clamp, ran to the end) "
            f"at {held}; (38) left the envelope at {viol}. "
        ).lstrip()
        if g["window"]:
            text += (
                f"So the claim holds for {short} = {g['window_text']}: **{g['verdict']}** "
                "over the window"
            )
        else:
            text += f"At no swept {short} do both hold: **{g['verdict']}** over the window"
        if at is None:
            text += f"; the preset {short} = {show(g['preset'])} was not swept."
        else:
            n = at["nftsm"] or {}
            text += (
                f"; at the preset {short} = {show(g['preset'])}: **{g['verdict_at_preset']}** "
                f"((38) {n.get('outside_samples', ['?', '?'])[0]} / "
                f"{n.get('outside_samples', ['?', '?'])[1]} samples outside)."
            )
        if missing:
            text += f" No result (failed run) at {short} = {', '.join(sorted(set(missing)))}."
        parts.append(text)
    first = window["groups"][0]
    detail = (
        f"Swept on {window['scenario']}: {key} = {', '.join(show(v) for v in values)}, (16) and "
        "(38) with equal gains (every row of sweep_claim_b/results.csv). " + " ".join(parts)
    )
    if len(window["groups"]) > 1:
        detail += f" The verdict above is the first variant's ({first['variant']})."
    r = _run(runs, SIM, "nftsm")
    if r is not None:
        om, os_ = _outside(r)
        detail += (
            f" The matrix's (38) run at the preset: {om} / {os_} samples outside, max |xi_j| "
            f"{max(r['max_abs_xi']['master']):.3f} / {max(r['max_abs_xi']['slave']):.3f}, "
            f"{_status(r)}."
        )
    others = []
    for c in ("p_d", "pd_d"):
        rb = _run(runs, SIM, c)
        if rb is not None:
            bm, bs = _outside(rb)
            others.append(f"{LABELS[c]} {bm} / {bs} samples outside")
    extra = []
    for scn in (EXP_200, EXP_600):
        re_ = _run(runs, scn, "nftsm")
        if re_ is not None:
            em, es = _outside(re_)
            extra.append(f"{scn} {em} / {es} samples outside, {_status(re_)}")
    if others:
        detail += " For contrast, the classic laws on the same scenario: " + ", ".join(others) + "."
    if extra:
        detail += (
            " (38) on the experiment presets (not a claim of the paper): " + "; ".join(extra) + "."
        )
    return {
        "claim": claim,
        "verdict": first["verdict"],
        "verdict_at_preset": first["verdict_at_preset"],
        "window_text": f"{short} = {first['window_text']}" if first["window"] else "",
        "preset_text": f"{short} = {show(first['preset'])}",
        "detail": detail,
        "numbers": {"window": window},
    }


def claim_c(runs: Runs) -> dict[str, Any]:
    """(c) Finite-time convergence under (16), faster than the other laws (paper_sim)."""
    conv: dict[str, float] = {}
    end: dict[str, float] = {}
    for c in LABELS:
        r = _run(runs, SIM, c)
        if r is not None:
            m = r["metrics"]
            conv[c] = max(m["master"]["convergence_time"], m["slave"]["convergence_time"])
            end[c] = m["duration"]
    if "proposed" not in conv:
        return {
            "claim": "(c) finite-time convergence, faster than the baselines",
            "verdict": NOT_REPRODUCED,
            "detail": "the (16) run is missing.",
            "numbers": {},
        }
    mine = conv["proposed"]
    settled = mine < end["proposed"]
    not_beaten = [c for c in conv if c != "proposed" and conv[c] <= mine]
    ok = settled and not not_beaten
    listing = ", ".join(
        f"{LABELS[c]} {v:.3f} s" + (" (never settled)" if v >= end[c] else "")
        for c, v in conv.items()
    )
    detail = (
        f"{SIM}: time after which every e_j stays inside the final band (-k_a_inf, k_b_inf) = "
        f"(-0.05, 0.05) rad on both sides: {listing}."
    )
    if ok:
        detail += " (16) settles first and stays settled to the end of the run."
    elif not settled:
        detail += " (16) never settles inside the final band."
    else:
        detail += (
            " (16) is not faster than "
            + ", ".join(LABELS[c] for c in not_beaten)
            + ", so the ranking the paper implies does not hold here."
        )
    if "nftsm" in conv:
        detail += (
            f" The margin over (38), which shares the surface and the gains, is "
            f"{conv['nftsm'] - mine:.3f} s."
        )
    exp = []
    for scn in (EXP_200, EXP_600):
        parts = []
        for c in LABELS:
            r = _run(runs, scn, c)
            if r is not None:
                m = r["metrics"]
                worst = max(m["master"]["convergence_time"], m["slave"]["convergence_time"])
                parts.append(f"{LABELS[c]} {worst:.3f} s")
        if parts:
            exp.append(f"{scn}: " + ", ".join(parts))
    if exp:
        detail += (
            " On the experiment presets (not part of this claim in the paper): "
            + "; ".join(exp)
            + "."
        )
    detail += (
        " A simulation cannot prove finite time; it shows a settling time. (16)'s is "
        "partly imposed by the envelope, which shrinks to k_inf + 1.45 exp(-1.6 t), "
        "below 0.1 rad after ~2 s."
    )
    return {
        "claim": "(c) finite-time convergence, faster than the baselines",
        "verdict": _verdict(ok),
        "detail": detail,
        "numbers": {"convergence_time": conv},
    }


def claim_d(runs: Runs) -> dict[str, Any]:
    """(d) In the experiment, |xi_sj| < 1 on every joint at 200 ms and at 600 ms (Figs 11, 14)."""
    parts, ok, numbers = [], True, {}
    for scn in (EXP_200, EXP_600):
        r = _run(runs, scn, "proposed")
        if r is None:
            ok = False
            parts.append(f"{scn}: missing")
            continue
        peak_j = max(r["max_abs_xi"]["slave"])
        good = peak_j < 1.0 and not r["error"]
        ok = ok and good
        numbers[scn] = {
            "max_abs_xi_slave": r["max_abs_xi"]["slave"],
            "peak_norm_xi_slave": r["metrics"]["slave"]["peak_xi"],
        }
        quarters = ", ".join(f"{v:.3f}" for v in r["max_abs_xi_quarters"]["slave"])
        parts.append(
            f"{scn}: max_t |xi_sj| = "
            + ", ".join(f"{v:.3f}" for v in r["max_abs_xi"]["slave"])
            + f" (joints 1-3), peak ||xi_s|| = {r['metrics']['slave']['peak_xi']:.3f}, "
            + f"max_j |xi_sj| by quarter of the run {quarters}, "
            + _status(r)
        )
    detail = "; ".join(parts) + "."
    detail += (
        " The paper's claim is per joint (xi_s1..xi_s3 < 1); the Euclidean norm over "
        "three joints may exceed 1 without any joint leaving its envelope. The quarter "
        "maxima show whether the margin shrinks while k(t) decays to k_inf; the claim is "
        "checked over the run's length only."
    )
    return {
        "claim": "(d) experiment: |xi_s| < 1 at T = 200 ms and 600 ms (Figs 11, 14)",
        "verdict": _verdict(ok),
        "detail": detail,
        "numbers": numbers,
    }


def judge_all(runs: Runs, window: dict[str, Any] | None = None) -> dict[str, dict[str, Any]]:
    """Every claim, keyed a-d; ``window`` is :func:`.window.judge_window` of the K1 sweep."""
    return {
        "a": claim_a(runs),
        "b": claim_b(runs, window),
        "c": claim_c(runs),
        "d": claim_d(runs),
    }
