"""The numpy reference of teleop_live/maths/envelope.py.

Time-varying constraint envelopes (8) and the transformed errors (9)-(11), in numpy over both
sides at once: the independent version the compiled code is held equal to. The derivation is
documented there.
"""

from __future__ import annotations

import numpy as np

from oracle.numerics import exp, rowdot


def exp_envelope(
    t: float | np.ndarray, k0: np.ndarray, k_inf: np.ndarray, l: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """k, k', k'' of (8) at time ``t`` (seconds, or an array); all broadcast elementwise."""
    decay: np.ndarray = (k0 - k_inf) * exp(-l * t)
    return decay + k_inf, -l * decay, l * l * decay


def active_bound(e: np.ndarray, k_a: np.ndarray, k_b: np.ndarray) -> np.ndarray:
    """The active bound of (9): k_b where e > 0 (p_j = 1), k_a elsewhere."""
    return np.where(e > 0.0, k_b, k_a)


def transformed_error(
    e: np.ndarray, de: np.ndarray, k: np.ndarray, dk: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """xi = e / k and xi' = e'/k - k' e / k^2 of (10)-(11), with k the active bound.

    |xi_j| < 1 holds exactly when the constraint on joint j holds. The paper's ``e/xi`` in
    (17)-(18) is this same k, used directly because e/xi is 0/0 at e = 0.
    """
    xi = e / k
    return xi, de / k - dk * e / (k * k)


def barrier_margin(xi: np.ndarray) -> np.ndarray:
    """D = 1 - xi^T xi over the last axis: the BLF keeps it in (0, 1]."""
    return 1.0 - rowdot(xi, xi)
