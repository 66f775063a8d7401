"""The numpy reference of teleop_live/maths/recovery.py.

Recovery of the constraint after an excursion: the envelope re-seeded from the error, in numpy
over both sides at once: the independent version the compiled code is held equal to. The
derivation is documented there.
"""

from __future__ import annotations

import numpy as np

from oracle.numerics import rowdot

METHODS = ("none", "reseed")
"""``[controller] recovery``: none (the paper's law as written) or reseed (the safe law + (R1))."""

CAUSES = ("delay_change", "saturation", "excursion")
"""Why a recovery started: the delivered delay jumped in the last DELAY_WINDOW s, the torque
limit clipped the side's torque at the previous step, or neither (a push, a disturbance)."""

DELAY_WINDOW = 0.25
"""A recovery that starts within this many seconds of a jump in the delivered delay is
attributed to the delay change, s."""


def reseed_bounds(
    e: np.ndarray, k_a: np.ndarray, k_b: np.ndarray, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """(R1): the re-seeded bounds of one side, (n,) each, from its error and bounds now."""
    need = np.sqrt(e.size) * np.abs(e) / margin
    return np.maximum(k_a, need), np.maximum(k_b, need)


def hand_back(margin: float) -> float:
    """The ||xi|| on the configured envelope below which a recovery ends, (1 + margin) / 2."""
    return 0.5 * (1.0 + margin)


def fits(e: np.ndarray, k_a: np.ndarray, k_b: np.ndarray, margin: float) -> bool:
    """(R2): whether ||e / k|| <= hand_back(margin) with the active bound of (9) of one side."""
    k = np.where(e > 0.0, k_b, k_a)
    xi = e / k
    limit = hand_back(margin)
    return bool(rowdot(xi, xi) <= limit * limit)


def cause(delay_jumped: bool, clipped: bool) -> str:
    """The cause recorded for a recovery (see :data:`CAUSES`)."""
    if delay_jumped:
        return "delay_change"
    if clipped:
        return "saturation"
    return "excursion"
