"""Time-varying constraint envelopes (8) and the transformed errors (9)-(11).

An envelope keeps each synchronization error inside ``-k_a(t) < e_j(t) < k_b(t)``. The
paper's exponential form is

    k(t) = (k0 - k_inf) exp(-l t) + k_inf                                   (8)

with analytic k' and k''; the active bound of (9) is k_b where e > 0, else k_a, and

    xi = e / k,   xi' = e'/k - k' e / k^2                                   (10)-(11)

|xi_j| < 1 holds exactly when the constraint on joint j holds. The paper's ``e/xi`` in
(17)-(18) is this same k, used directly because e/xi is 0/0 at e = 0. Compiled scalar
functions (numba), callable from Python; tests/oracle/envelope.py is the numpy reference.
"""

from __future__ import annotations

import math

from numba import njit

from teleop_live.core.jit import JIT


@njit(**JIT)
def bound(t: float, k0: float, k_inf: float, l: float) -> tuple[float, float, float]:
    """k, k', k'' of (8) at ``t`` s after the envelope's start."""
    decay = (k0 - k_inf) * math.exp(-l * t)
    return decay + k_inf, -l * decay, l * l * decay


@njit(**JIT)
def active(e: float) -> int:
    """Which bound of (9) is active: 1 (k_b) where e > 0, else 0 (k_a)."""
    return 1 if e > 0.0 else 0


@njit(**JIT)
def transformed(e: float, de: float, k: float, dk: float) -> tuple[float, float]:
    """xi and xi' of (10)-(11) with k the active bound."""
    return e / k, de / k - dk * e / (k * k)
