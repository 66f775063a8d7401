"""Small dense linear algebra for the compiled step: no allocation, a fixed operation order.

The sliding-mode loop is not Lipschitz at s = 0 (the terminal term sig(s)^rho) and chatters
against the torque limit, so a difference in the last bit of one step can grow to a
different trajectory within a second. These functions fix the order of every operation
(sums in index order from 0.0, Gaussian elimination with partial pivoting) so a run is the
same on every machine numba compiles it for; tests/oracle/numerics.py is the numpy
reference that follows them operation for operation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from teleop_live.core.jit import JIT


@njit(**JIT)
def solve(A: np.ndarray, b: np.ndarray, out: np.ndarray, work: np.ndarray) -> None:
    """out = A^-1 b by Gaussian elimination with partial pivoting (A (n, n) untouched;
    ``work`` (n, n) scratch)."""
    n = b.size
    for i in range(n):
        out[i] = b[i]
        for j in range(n):
            work[i, j] = A[i, j]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(work[r, c]) > abs(work[p, c]):
                p = r
        if p != c:
            for j in range(n):
                work[c, j], work[p, j] = work[p, j], work[c, j]
            out[c], out[p] = out[p], out[c]
        for r in range(c + 1, n):
            f = work[r, c] / work[c, c]
            for j in range(c, n):
                work[r, j] -= f * work[c, j]
            out[r] -= f * out[c]
    for c in range(n - 1, -1, -1):
        acc = out[c]
        for j in range(c + 1, n):
            acc -= work[c, j] * out[j]
        out[c] = acc / work[c, c]


@njit(**JIT)
def inverse_norm(A: np.ndarray, work: np.ndarray, col: np.ndarray, e: np.ndarray) -> float:
    """||A^-1||_F (>= lambda_max(A^-1)), column by column (``col``, ``e``: (n,) scratch)."""
    n = col.size
    total = 0.0
    for c in range(n):
        for i in range(n):
            e[i] = 0.0
        e[c] = 1.0
        solve(A, e, col, work)
        for i in range(n):
            total += col[i] * col[i]
    return math.sqrt(total)


@njit(**JIT)
def interp(t, times, values):
    """Linear interpolation between knots, held outside them."""
    K = times.size
    if t <= times[0]:
        return values[0]
    if t >= times[K - 1]:
        return values[K - 1]
    i = 0
    while times[i + 1] < t:
        i += 1
    w = (t - times[i]) / (times[i + 1] - times[i])
    return values[i] + w * (values[i + 1] - values[i])
