"""The numpy reference of teleop_live/maths/surface.py.

The nonsingular fast terminal sliding surface (6), (12)-(14) and its derivatives, in numpy over
both sides at once: the independent version the compiled code is held equal to. The derivation
is documented there.
"""

from __future__ import annotations

import numpy as np

from oracle.numerics import power


def sig(x: np.ndarray, a: float) -> np.ndarray:
    """sig(x)^a = |x|^a sign(x), elementwise (6)."""
    return power(np.abs(x), a) * np.sign(x)


def _switch_coefficients(g2: float, mu: float) -> tuple[float, float]:
    """k1, k2 of (14)."""
    return (2.0 - g2) * mu ** (g2 - 1.0), (g2 - 1.0) * mu ** (g2 - 2.0)


def beta(x: np.ndarray, g2: float, mu: float) -> np.ndarray:
    """beta(x) of (13): sig(x)^g2 outside [-mu, mu], a quadratic patch inside."""
    k1, k2 = _switch_coefficients(g2, mu)
    ax = np.abs(x)
    outside = ax > mu
    # ax ** g2 is evaluated where it is not used too; max() keeps it finite at 0.
    far = power(np.maximum(ax, mu), g2) * np.sign(x)
    near = k1 * x + k2 * np.sign(x) * x * x
    return np.where(outside, far, near)


def dbeta(x: np.ndarray, g2: float, mu: float) -> np.ndarray:
    """beta'(x): g2 |x|^(g2-1) outside [-mu, mu], k1 + 2 k2 |x| inside."""
    k1, k2 = _switch_coefficients(g2, mu)
    ax = np.abs(x)
    far = g2 * power(np.maximum(ax, mu), g2 - 1.0)
    return np.where(ax > mu, far, k1 + 2.0 * k2 * ax)


def lam(x: np.ndarray, a1: float, a2: float, g1: float, g2: float, mu: float) -> np.ndarray:
    """lambda(x) = a1 sig(x)^g1 + a2 beta(x) of (12)."""
    return a1 * sig(x, g1) + a2 * beta(x, g2, mu)


def dlam(x: np.ndarray, a1: float, a2: float, g1: float, g2: float, mu: float) -> np.ndarray:
    """lambda'(x) = a1 g1 |x|^(g1-1) + a2 beta'(x)."""
    return a1 * g1 * power(np.abs(x), g1 - 1.0) + a2 * dbeta(x, g2, mu)
