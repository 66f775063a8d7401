"""The nonsingular fast terminal sliding surface (6), (12)-(14) and its derivatives.

    sig(x)^a = |x|^a sign(x)                                                 (6)
    s = xi' + a1 sig(xi)^g1 + a2 beta(xi) = xi' + lambda(xi)                (12)
    beta(x) = sig(x)^g2                      if |x| > mu                     (13)
            = k1 x + k2 sign(x) x^2          if |x| <= mu
    k1 = (2 - g2) mu^(g2 - 1),  k2 = (g2 - 1) mu^(g2 - 2)                    (14)

beta and beta' are continuous at |x| = mu (the switch removes the singularity of
|x|^(g2 - 1) at 0). Compiled scalar functions (numba), callable from Python too; the laws
that use the surface call them element by element. tests/oracle/surface.py is the
independent numpy reference they are checked against, with finite differences.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from teleop_live.core.jit import JIT


@njit(**JIT)
def sig(x: float, a: float) -> float:
    """sig(x)^a = |x|^a sign(x) (6)."""
    return abs(x) ** a * np.sign(x)


@njit(**JIT)
def beta(x: float, g2: float, mu: float) -> float:
    """beta(x) of (13) with the switch coefficients of (14)."""
    k1 = (2.0 - g2) * mu ** (g2 - 1.0)
    k2 = (g2 - 1.0) * mu ** (g2 - 2.0)
    ax = abs(x)
    if ax > mu:
        return max(ax, mu) ** g2 * np.sign(x)
    return k1 * x + k2 * np.sign(x) * x * x


@njit(**JIT)
def dbeta(x: float, g2: float, mu: float) -> float:
    """beta'(x): g2 |x|^(g2-1) outside [-mu, mu], k1 + 2 k2 |x| inside."""
    k1 = (2.0 - g2) * mu ** (g2 - 1.0)
    k2 = (g2 - 1.0) * mu ** (g2 - 2.0)
    ax = abs(x)
    if ax > mu:
        return g2 * max(ax, mu) ** (g2 - 1.0)
    return k1 + 2.0 * k2 * ax


@njit(**JIT)
def lam(x: float, a1: float, a2: float, g1: float, g2: float, mu: float) -> float:
    """lambda(x) = a1 sig(x)^g1 + a2 beta(x) of (12)."""
    return a1 * sig(x, g1) + a2 * beta(x, g2, mu)


@njit(**JIT)
def dlam(x: float, a1: float, a2: float, g1: float, g2: float, mu: float) -> float:
    """lambda'(x) = a1 g1 |x|^(g1-1) + a2 beta'(x)."""
    return a1 * g1 * abs(x) ** (g1 - 1.0) + a2 * dbeta(x, g2, mu)


@njit(**JIT)
def surface(x, dx, a1, a2, g1, g2, mu, s, dl):
    """s = x' + lambda(x) (12) and lambda'(x) into ``s`` and ``dl``, element by element
    (x = xi for (16), the raw error e for (38))."""
    for i in range(x.size):
        s[i] = dx[i] + lam(x[i], a1, a2, g1, g2, mu)
        dl[i] = dlam(x[i], a1, a2, g1, g2, mu)
