"""Claim (b) judged over a window of gains: the sweep ``reproduce`` runs, and its judge.

Claim (b): with the gains of (16), the unconstrained (38) leaves the envelope while (16) does
not. Table I is lost, so the preset's K1 is ours; one gain cannot say how robust the claim
is, a window can. :data:`CLAIM_B` is a sweep of ``gains.proposed.K1`` on ``paper_sim`` under
(16) and (38) (``nftsm`` takes the gains of ``proposed``: equal gains, as the paper compares
them). :func:`judge_window` reads the sweep's rows (results.csv, as strings) and says, for
every K1, whether (16) held and (38) violated, and the verdict over the window and at the
preset.

Further swept keys are data: add them to ``variants`` (e.g. ``{"controller.recovery":
("none", "reseed")}`` once the loader knows that key) and each combination of their values is
judged on its own, with its own window, verdicts and line in the report.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from teleop_live.reproduce.runs import QUICK_DURATION, SIM
from teleop_live.sweep.values import Axis, cell, show
from teleop_live.sweep.worker import DIVERGED, OK

REPRODUCED = "Reproduced"
NOT_REPRODUCED = "Not reproduced"
CONSTRAINED, UNCONSTRAINED = "proposed", "nftsm"


@dataclass(frozen=True)
class WindowSweep:
    """A sweep judging claim (b) over a window of one key, per combination of ``variants``."""

    scenario: str
    """Preset the sweep runs."""
    key: str
    """The window's key (a dotted scenario path)."""
    full: tuple[Any, ...]
    """Its values in a full reproduce."""
    quick: tuple[Any, ...]
    """Its values with --quick (they should include the preset's value)."""
    variants: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    """Further swept keys; every combination of their values gets its own window."""
    duration: float | None = None
    """Run length, s (None: the scenario's own); --quick uses QUICK_DURATION."""

    def axes(self, quick: bool) -> list[Axis]:
        window = Axis(self.key, self.quick if quick else self.full)
        return [window, *(Axis(k, v) for k, v in self.variants.items())]

    def run_duration(self, quick: bool) -> float | None:
        return QUICK_DURATION if quick else self.duration


CLAIM_B = WindowSweep(
    scenario=SIM,
    key="gains.proposed.K1",
    full=(60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 100.0, 110.0, 120.0),
    quick=(80.0, 100.0),
    variants={"controller.recovery": ("none", "reseed")},
)
"""The claim (b) sweep: K1 of (16) = K1 of (38), 60-120, every 5 where the window's edges
were found by hand (``teleop-live sweep paper_sim --set gains.proposed.K1=50:130:5``: (16)
collapses at K1 <= 60, (38) leaves the envelope up to K1 = 85). 20 runs of 20 s."""


def preset_value(scenario: Any, key: str) -> Any:
    """The value of dotted ``key`` in a loaded Scenario (what the preset file resolves to)."""
    parts = key.split(".")
    if parts[0] == "gains":
        obj: Any = scenario.gains_for(parts[1])  # nftsm falls back to proposed's, as in a run
        parts = parts[2:]
    else:
        obj = getattr(scenario, "sim" if parts[0] == "scenario" else parts[0])
        parts = parts[1:]
    for part in parts:
        obj = getattr(obj, part)
    return obj


def _same(a: Any, b: Any) -> bool:
    numbers = all(isinstance(x, int | float) and not isinstance(x, bool) for x in (a, b))
    return float(a) == float(b) if numbers else cell(a) == cell(b)


def _outside(r: dict[str, str]) -> int:
    return int(r["master.outside_samples"]) + int(r["slave.outside_samples"])


def _clamps(r: dict[str, str]) -> int:
    return int(r["barrier_clamps.master"]) + int(r["barrier_clamps.slave"])


def held(r: dict[str, str] | None) -> bool | None:
    """(16) held: ran to the end, no sample outside, no barrier clamp (claim (a)'s test), and
    no recovery (with recovery on, a recovery means the configured envelope was left).
    None when the row is missing or the run failed."""
    if r is None or r.get("status") not in (OK, DIVERGED):
        return None
    recoveries = int(r.get("master.recoveries", 0)) + int(r.get("slave.recoveries", 0))
    return r["status"] == OK and _outside(r) == 0 and _clamps(r) == 0 and recoveries == 0


def violated(r: dict[str, str] | None) -> bool | None:
    """(38) violated: some sample outside the envelope. None when missing or failed."""
    if r is None or r.get("status") not in (OK, DIVERGED):
        return None
    return _outside(r) > 0


def spans(values: list[Any], chosen: list[Any]) -> str:
    """'70-80, 110' : runs of consecutive swept values among ``chosen``."""
    idx = [values.index(v) for v in chosen]
    parts, start = [], None
    for i, k in enumerate(idx):
        if start is None:
            start = k
        if i + 1 == len(idx) or idx[i + 1] != k + 1:
            a, b = show(values[start]), show(values[k])
            parts.append(a if start == k else f"{a}-{b}")
            start = None
    return ", ".join(parts)


def judge_window(
    rows: list[dict[str, str]], sweep: WindowSweep, quick: bool, preset: Any
) -> dict[str, Any]:
    """The verdicts of claim (b) from the sweep's rows (one seed: the scenario's)."""
    values = list(sweep.quick if quick else sweep.full)
    by: dict[tuple[str, ...], dict[str, str]] = {}
    var_keys = list(sweep.variants)
    for r in rows:
        key = (r[sweep.key], *(r[k] for k in var_keys), r["controller"])
        by[key] = r
    groups = []
    for combo in itertools.product(*(sweep.variants[k] for k in var_keys)):
        label = ", ".join(f"{k} = {show(v)}" for k, v in zip(var_keys, combo, strict=True))
        points = []
        for v in values:
            tail = tuple(cell(c) for c in combo)
            p = by.get((cell(v), *tail, CONSTRAINED))
            n = by.get((cell(v), *tail, UNCONSTRAINED))
            h, x = held(p), violated(n)
            points.append(
                {
                    "value": v,
                    "proposed_held": h,
                    "nftsm_violated": x,
                    "claim_holds": bool(h and x),
                    "proposed": _numbers(p),
                    "nftsm": _numbers(n),
                }
            )
        window = [pt["value"] for pt in points if pt["claim_holds"]]
        at = next((pt for pt in points if _same(pt["value"], preset)), None)
        groups.append(
            {
                "variant": label,
                "points": points,
                "window": window,
                "window_text": spans(values, window) if window else "",
                "verdict": REPRODUCED if window else NOT_REPRODUCED,
                "preset": preset,
                "preset_swept": at is not None,
                "verdict_at_preset": REPRODUCED if at and at["claim_holds"] else NOT_REPRODUCED,
                "at_preset": at,
            }
        )
    return {
        "scenario": sweep.scenario,
        "key": sweep.key,
        "values": values,
        "variants": {k: list(v) for k, v in sweep.variants.items()},
        "groups": groups,
    }


def _numbers(r: dict[str, str] | None) -> dict[str, Any] | None:
    if r is None:
        return None
    if r.get("status") not in (OK, DIVERGED):
        return {"status": r.get("status", "missing")}
    return {
        "status": r["status"],
        "peak_xi": [float(r["master.peak_xi"]), float(r["slave.peak_xi"])],
        "outside_samples": [int(r["master.outside_samples"]), int(r["slave.outside_samples"])],
        "barrier_clamps": [int(r["barrier_clamps.master"]), int(r["barrier_clamps.slave"])],
    }
