"""The numpy reference of teleop_live/maths/linalg.py.

Elementary operations with one defined result, for the numpy reference path, in numpy over both
sides at once: the independent version the compiled code is held equal to. The derivation is
documented there.
"""

from __future__ import annotations

import math

import numpy as np

_exp = np.frompyfunc(math.exp, 1, 1)
_tanh = np.frompyfunc(math.tanh, 1, 1)
_sin = np.frompyfunc(math.sin, 1, 1)
_pow = np.frompyfunc(math.pow, 2, 1)


def _float(x: object) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def exp(x: np.ndarray | float) -> np.ndarray:
    """e^x with the C library, elementwise."""
    return _float(_exp(x))


def tanh(x: np.ndarray | float) -> np.ndarray:
    return _float(_tanh(x))


def sin(x: np.ndarray | float) -> np.ndarray:
    return _float(_sin(x))


def power(x: np.ndarray | float, a: np.ndarray | float) -> np.ndarray:
    """x^a with the C library's pow, elementwise (x >= 0 here)."""
    return _float(_pow(x, a))


def rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum_j a[..., j] b[..., j], accumulated in index order from 0.0."""
    acc = np.zeros(np.broadcast_shapes(a.shape, b.shape)[:-1])
    for j in range(a.shape[-1]):
        acc = acc + a[..., j] * b[..., j]
    return acc


def matvec(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M x over the last two axes of M ((..., m, n) @ (..., n) -> (..., m)), in index order."""
    acc = np.zeros(M.shape[:-1])
    for j in range(M.shape[-1]):
        acc = acc + M[..., j] * x[..., None, j]
    return acc


def tmatvec(J: np.ndarray, f: np.ndarray) -> np.ndarray:
    """J^T f for J (m, n), f (m,) -> (n,), in index order."""
    acc = np.zeros(J.shape[1])
    for c in range(J.shape[0]):
        acc = acc + J[c] * f[c]
    return acc


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A^-1 b for A (n, n), b (n,): Gaussian elimination with partial pivoting (the first
    largest pivot), then back substitution."""
    n = b.size
    work = np.array(A, dtype=np.float64)
    out = np.array(b, dtype=np.float64)
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(work[r, c]) > abs(work[p, c]):
                p = r
        if p != c:
            work[[c, p]] = work[[p, c]]
            out[[c, p]] = out[[p, c]]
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
    return out


def solve_sides(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`solve` for each side: M (2, n, n), b (2, n) -> (2, n)."""
    return np.stack([solve(M[s], b[s]) for s in range(M.shape[0])])


def inverse_norm(A: np.ndarray) -> float:
    """||A^-1||_F (an upper bound of lambda_max(A^-1)), column by column."""
    n = A.shape[0]
    total = 0.0
    for c in range(n):
        col = solve(A, np.eye(n)[c])
        for i in range(n):
            total += col[i] * col[i]
    return math.sqrt(total)


def interp(t: float, times: np.ndarray, values: np.ndarray) -> float:
    """values at t, linear between the knots ``times`` (increasing), held outside them."""
    K = times.size
    if t <= times[0]:
        return float(values[0])
    if t >= times[K - 1]:
        return float(values[K - 1])
    i = 0
    while times[i + 1] < t:
        i += 1
    w = (t - times[i]) / (times[i + 1] - times[i])
    return float(values[i] + w * (values[i + 1] - values[i]))
