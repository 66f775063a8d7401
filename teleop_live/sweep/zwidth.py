"""Z-width per law and delay: the largest wall stiffness at which the contact stays stable.

Colgate and Brown (ICRA 1994) call the range of impedances a haptic loop renders stably its
Z-width; here it is, per (law, delay), the stiffest wall of the scenario the loop holds
without a sustained oscillation (:func:`~teleop_live.sweep.stability.verdict`).

The search runs on a log grid of stiffnesses from ``k_lo`` to ``k_hi`` (neighbours a factor
``1 + rtol`` apart at most), so a boundary is a grid step and a brute-force grid finds the
same one. Every (law, delay) pair searches at once: each round submits, for every pair still
searching, ``m = max(1, slots // pairs searching)`` grid points evenly spaced inside its
bracket (a k-section: m = 1 is a bisection), waits for the round, and narrows each bracket to
(the largest stable point below the smallest unstable one, that unstable one). Round 0 runs
both ends (and m - 2 points between them). A pair ends when its bracket is one grid step, or
when ``k_lo`` is already unstable (Z-width 0), or ``k_hi`` is still stable (">= k_hi").
Stability need not be monotonic in the stiffness; a stable point found above the bracket's
unstable end is kept and reported (``non_monotonic``), the bracket is the lowest boundary.
"""

from __future__ import annotations

import copy
import functools
import math
import sys
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teleop_live.controllers import resolve_name, spec_of
from teleop_live.core.errors import ConfigError, TeleopError
from teleop_live.spec.scenario import load_scenario, scenario_from_dict
from teleop_live.sweep.executors import Executor
from teleop_live.sweep.grid import apply
from teleop_live.sweep.run import Log, Progress
from teleop_live.sweep.stability import Criteria, stability_point
from teleop_live.sweep.worker import FAILED

EXACT, BELOW, AT_LEAST = "=", "<", ">="
"""How a Z-width relates to its number: bracketed by a grid step, below ``k_lo`` (reported
0), at least ``k_hi``."""


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def log_grid(k_lo: float, k_hi: float, rtol: float) -> tuple[float, ...]:
    """Stiffnesses from ``k_lo`` to ``k_hi``, evenly spaced in log, neighbours at most a
    factor ``1 + rtol`` apart (both ends included), N/m."""
    if not (0 < k_lo < k_hi and math.isfinite(k_hi)):
        raise ConfigError(f"z-width: need 0 < k_lo < k_hi, got {k_lo!r} and {k_hi!r}")
    if not rtol > 0:
        raise ConfigError(f"z-width: rtol must be > 0, got {rtol!r}")
    steps = max(1, math.ceil(math.log(k_hi / k_lo) / math.log1p(rtol) - 1e-9))
    return tuple(k_lo * (k_hi / k_lo) ** (i / steps) for i in range(steps + 1))


def next_points(known: dict[int, bool], n: int, m: int) -> list[int]:
    """The grid indices (of ``n``) a pair runs next, given its verdicts so far
    (index -> stable), ``m`` at most; [] once it is done (see :func:`bracket`)."""
    if 0 not in known or n - 1 not in known:
        inner = _spaced(0, n - 1, m - 2)
        return sorted({0, n - 1, *inner} - set(known))
    lo, hi = bracket(known, n)
    if lo is None or hi is None or hi - lo <= 1:
        return []
    return [i for i in _spaced(lo, hi, m) if i not in known]


def _spaced(lo: int, hi: int, m: int) -> list[int]:
    """Up to ``m`` distinct integers strictly between ``lo`` and ``hi``, evenly spaced."""
    m = min(m, hi - lo - 1)
    return sorted({lo + round(j * (hi - lo) / (m + 1)) for j in range(1, m + 1)})


def bracket(known: dict[int, bool], n: int) -> tuple[int | None, int | None]:
    """(largest stable index below the smallest unstable one, that unstable one).

    (None, 0): the lowest point is unstable; (n - 1, None): the highest is stable.
    """
    if not known[0]:
        return None, 0
    if known[n - 1]:
        return n - 1, None
    hi = min(i for i, stable in known.items() if not stable)
    lo = max(i for i, stable in known.items() if stable and i < hi)
    return lo, hi


@dataclass(frozen=True)
class ZWidth:
    """The Z-width of one (law, delay) pair."""

    law: str
    """Controller registry name."""
    delay: float
    """One-way delay, each way (T_m = T_s), s."""
    k: float
    """The largest stable stiffness of the bracket, N/m (0 when ``k_lo`` is unstable)."""
    relation: str
    """``=``: stable at ``k``, unstable one grid step above; ``<``: unstable at ``k_lo``
    already; ``>=``: still stable at ``k_hi``."""
    k_unstable: float | None
    """The bracket's unstable end, N/m (None when ``k_hi`` is stable)."""
    index: int | None
    """Grid index of ``k`` (None when ``k_lo`` is unstable)."""
    runs: int
    """Runs this pair took."""
    non_monotonic: bool
    """A stable point was found above an unstable one."""
    points: tuple[tuple[float, bool, str], ...]
    """Every run: (stiffness N/m, stable, verdict reason), by stiffness."""


def base_document(
    scenario: str | Path, duration: float, hold: bool = True
) -> tuple[dict[str, Any], str]:
    """The scenario's TOML document for a Z-width run of ``duration`` s, and its path;
    ``hold``: a ``cartesian_profile`` hand keeps its strongest push to the end."""
    base = load_scenario(scenario)
    data: dict[str, Any] = tomllib.loads(Path(base.path).read_text(encoding="utf-8"))
    data = apply(data, ("scenario", "duration"), float(duration))
    human = data.get("human", {})
    if hold and human.get("kind") == "cartesian_profile":
        # The push held to the end: the verdict's windows fall in contact, not after a release.
        forces = human["forces"]
        i = max(range(len(forces)), key=lambda j: math.hypot(*forces[j]))
        times = list(human["times"][: i + 1])
        held = copy.deepcopy(forces[: i + 1])
        data = apply(data, ("human", "times"), [*times, max(times[-1], duration) + 1.0])
        data = apply(data, ("human", "forces"), [*held, forces[i]])
    return data, base.path


def pair_document(data: dict[str, Any], path: str, law: str, delay: float) -> dict[str, Any]:
    """``data`` run by ``law`` with ``delay`` s each way, validated (the stiffness is set per
    run)."""
    doc = apply(data, ("controller", "name"), spec_of(law))
    doc = apply(apply(doc, ("channel", "T_m"), float(delay)), ("channel", "T_s"), float(delay))
    try:
        scenario_from_dict(doc, path)
    except ConfigError as exc:
        raise ConfigError(f"z-width {law} at {delay} s: {exc}") from None
    return doc


def _estimate(known: dict[int, bool], n: int, m: int) -> int:
    """Runs a pair still needs, about (for the progress bar's total)."""
    if 0 not in known or n - 1 not in known:
        return 2 + max(0, m - 2) + m * math.ceil(math.log(max(n - 1, 2)) / math.log(m + 1))
    lo, hi = bracket(known, n)
    if lo is None or hi is None or hi - lo <= 1:
        return 0
    return min(hi - lo - 1, m * math.ceil(math.log(hi - lo) / math.log(m + 1)))


def zwidth(
    laws: Sequence[str],
    delays: Sequence[float],
    executor: Executor,
    *,
    scenario: str | Path = "wall",
    k_lo: float = 100.0,
    k_hi: float = 1e7,
    rtol: float = 0.1,
    duration: float = 4.0,
    hold: bool = True,
    criteria: Criteria | None = None,
    progress: bool | None = None,
    log: Log = _stderr,
) -> dict[str, Any]:
    """The Z-width of every law at every delay (``T_m = T_s = delay``) on ``executor``.

    ``scenario`` (a file or preset name) is run for ``duration`` s with
    ``[environment] stiffness`` on :func:`log_grid` ``(k_lo, k_hi, rtol)``; ``hold`` keeps a
    ``cartesian_profile`` hand at its strongest push to the end (no release). Returns
    ``{"results": {(law, delay): ZWidth}, "grid": (k, ...), "runs": int, "wall_s": float,
    "runs_per_s": float, "executor": str}``; the rate is measured (runs over the wall time
    from the first submission to the last result) and logged.
    """
    c = criteria or Criteria()
    if duration < 2 * c.window:
        raise ConfigError(
            f"z-width: duration {duration} s is shorter than the verdict's two windows "
            f"({2 * c.window} s)"
        )
    grid = log_grid(k_lo, k_hi, rtol)
    n = len(grid)
    data, path = base_document(scenario, duration, hold)
    names = [resolve_name(law) for law in laws]
    pairs = [(law, float(d)) for law in names for d in delays]
    if len(set(pairs)) != len(pairs):
        raise ConfigError("z-width: a (law, delay) pair is given twice")
    docs = {p: pair_document(data, path, *p) for p in pairs}
    known: dict[tuple[str, float], dict[int, bool]] = {p: {} for p in pairs}
    reasons: dict[tuple[str, float], dict[int, str]] = {p: {} for p in pairs}
    fn = functools.partial(stability_point, criteria=c)
    log(
        f"z-width: {len(pairs)} pairs ({', '.join(names)} x {', '.join(map(str, delays))} s), "
        f"{n} stiffnesses {k_lo:g}..{k_hi:g} N/m (x{(k_hi / k_lo) ** (1 / (n - 1)):.3f} a step), "
        f"on {executor.name}"
    )
    active = list(pairs)
    m = max(1, executor.slots // max(len(active), 1))
    total = sum(_estimate({}, n, m) for _ in pairs)
    tty = sys.stderr.isatty() if progress is None else progress
    bar = Progress(total, 0, tty, log, label="z-width")
    runs = 0
    start = time.perf_counter()
    try:
        while active:
            m = max(1, executor.slots // len(active))
            bar.total = runs + sum(_estimate(known[p], n, m) for p in active)  # about
            wanted = [(p, i) for p in active for i in next_points(known[p], n, m)]
            tasks = [
                (j, (apply(docs[p], ("environment", "stiffness"), grid[i]), path))
                for j, (p, i) in enumerate(wanted)
            ]
            for j, result in executor.run(tasks, fn):
                p, i = wanted[j]
                if result["status"] == FAILED or result.get("verdict") is None:
                    raise TeleopError(
                        f"z-width {p[0]} at {p[1]} s, stiffness {grid[i]:g} N/m: the run "
                        f"failed: {result.get('error')}"
                    )
                known[p][i] = bool(result["verdict"]["stable"])
                reasons[p][i] = str(result["verdict"]["reason"])
                runs += 1
                bar.update(runs)
            active = [p for p in active if next_points(known[p], n, m)]
    except KeyboardInterrupt:
        executor.abort()
        raise
    finally:
        wall = time.perf_counter() - start
        bar.close()
    results = {p: _result(p, known[p], reasons[p], grid) for p in pairs}
    rate = runs / wall if wall > 0 else math.nan
    log(f"z-width: {runs} runs in {wall:.1f} s on {executor.name}: {rate:.2f} runs/s")
    return {
        "results": results,
        "grid": grid,
        "runs": runs,
        "wall_s": wall,
        "runs_per_s": rate,
        "executor": executor.name,
    }


def _result(
    pair: tuple[str, float], known: dict[int, bool], reasons: dict[int, str], grid: Sequence[float]
) -> ZWidth:
    n = len(grid)
    lo, hi = bracket(known, n)
    points = tuple((grid[i], known[i], reasons[i]) for i in sorted(known))
    above = hi is not None and any(s for i, s in known.items() if i > hi)
    if lo is None:
        return ZWidth(*pair, 0.0, BELOW, grid[0], None, len(known), above, points)
    if hi is None:
        return ZWidth(*pair, grid[-1], AT_LEAST, None, n - 1, len(known), False, points)
    return ZWidth(*pair, grid[lo], EXACT, grid[hi], lo, len(known), above, points)


def format_table(outcome: dict[str, Any]) -> list[str]:
    """One line per pair: law, delay, Z-width, the bracket's unstable end and the runs."""
    lines = [f"{'law':<14s} {'delay s':>8s} {'Z-width N/m':>14s} {'unstable at':>12s} runs"]
    for z in outcome["results"].values():
        value = {BELOW: "0", AT_LEAST: f">= {z.k:.4g}"}.get(z.relation, f"{z.k:.4g}")
        unstable = "-" if z.k_unstable is None else f"{z.k_unstable:.4g}"
        notes = [
            *(["unstable at k_lo already"] if z.relation == BELOW else []),
            *(["stable above an unstable point"] if z.non_monotonic else []),
        ]
        note = f"  ({'; '.join(notes)})" if notes else ""
        lines.append(f"{z.law:<14s} {z.delay:>8g} {value:>14s} {unstable:>12s} {z.runs:4d}{note}")
    return lines
