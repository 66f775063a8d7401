"""What the arms do that the errors do not show, in words for the status line.

The errors e_m, e_s compare each arm with the other's *delayed* position, so a motion both
arms make in step with the delay is invisible to them: with no force on either arm they can
sink together under gravity (nothing holds the common mode: T = 0.05 s on the sandbox, both
arms drifting about 0.05 rad/s until they hang) or swing with a period of 2T, each following
the other's past (T = 1 s: q1 over 0.32 rad, e near 0.002 rad). :func:`drift_note` looks at
the last few seconds of the history and says so when the arms move, nobody pushes, and the
errors stay small next to the motion.
"""

from __future__ import annotations

import numpy as np

WINDOW = 2.0
"""Seconds of history judged, s."""
MOVED = 0.03
"""A joint range (either arm) under this is no motion, rad."""
ERROR_RATIO = 8.0
"""The motion must be this many times the largest |e| in the window."""
FORCE = 1e-3
"""A human torque above this on any joint is a push: motion is expected, N m."""


def drift_note(rows: np.ndarray, col: dict[str, int], n: int) -> str | None:
    """One sentence when both arms move unforced with errors that stay small, else None.

    ``rows``: the history's rows (oldest first), ``col``: its column indices (``t``,
    ``qm_j``, ``qs_j``, ``em_j``, ``es_j``, ``fh_j``)."""
    if len(rows) < 10:
        return None
    t = rows[:, col["t"]]
    rows = rows[t >= t[-1] - WINDOW]
    t = rows[:, col["t"]]
    span = float(t[-1] - t[0])
    if span < 0.75 * WINDOW:
        return None

    def block(name: str) -> np.ndarray:
        return rows[:, [col[f"{name}_{j}"] for j in range(n)]]  # (rows, n)

    fh = block("fh")
    if np.any(np.abs(np.nan_to_num(fh)) > FORCE):
        return None  # someone pushes (the demo, a slider, the handle)
    qm, qs = block("qm"), block("qs")
    err = float(np.nanmax(np.abs(np.concatenate([block("em"), block("es")], axis=1))))
    ranges = np.maximum(np.ptp(qm, axis=0), np.ptp(qs, axis=0))  # (n,)
    j = int(np.argmax(ranges))
    moved = float(ranges[j])
    if not np.isfinite(moved) or moved < MOVED or moved < ERROR_RATIO * err:
        return None
    net_m, net_s = float(qm[-1, j] - qm[0, j]), float(qs[-1, j] - qs[0, j])
    together = net_m * net_s > 0 and min(abs(net_m), abs(net_s)) > 0.6 * moved
    if together:
        return (
            f"arms drifting together: q{j + 1} {0.5 * (net_m + net_s):+.2f} rad in "
            f"{span:.0f} s on both, e under {err:.3f} rad: nothing holds the common mode"
        )
    return (
        f"arms swinging unforced: q{j + 1} spans {moved:.2f} rad in {span:.0f} s, e under "
        f"{err:.3f} rad: each arm follows the other's delayed past, the errors cannot see it"
    )
