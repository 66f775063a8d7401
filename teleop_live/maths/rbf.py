"""The Gaussian RBF network of (3)-(4) and its adaptation law (20).

    phi_l(X) = exp(-|X - c_l|^2 / (2 b_l^2)),   l = 1..N                     (4)
    f(X) ~ W^T phi(X)                                                       (3)
    W_hat'   = Gamma (phi(X) w^T - delta2 W_hat)                            (20)
    psi_hat' = Pi (|w|^2 / (2 delta1) - delta3 psi_hat)                     (20)

One side at a time: X is (3n,), W_hat is (N, n). The paper does not give its centres
(Table I is lost): here they are N points on the diagonal of the box [-scale, scale] of each
input (q in rad, q' in rad/s, q'' in rad/s^2), a common choice. :func:`rbf_centres` runs in
Python when a law is built; the rest is compiled (numba) and runs in the step.
tests/oracle/rbf.py is the numpy reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from teleop_live.core.jit import JIT


def rbf_centres(n: int, neurons: int, q_range: float, dq_range: float, ddq_range: float):
    """Centres (N, 3n): evenly spaced in [-1, 1] along each input, scaled per input group."""
    scale = np.concatenate([np.full(n, q_range), np.full(n, dq_range), np.full(n, ddq_range)])
    grid = np.linspace(-1.0, 1.0, neurons) if neurons > 1 else np.zeros(1)
    return grid[:, None] * scale[None, :]


@njit(**JIT)
def features(X, centres, inv_two_b2, phi):
    """phi(X) of (4) into ``phi`` (N,): X (3n,), centres (N, 3n), 1/(2 b^2) per input."""
    for i in range(phi.size):
        acc = 0.0
        for j in range(X.size):
            d = X[j] - centres[i, j]
            acc += d * d * inv_two_b2[j]
        phi[i] = math.exp(-acc)


@njit(**JIT)
def output(W, phi, i):
    """(W_hat^T phi)_i of (3), neuron by neuron."""
    acc = 0.0
    for m in range(phi.size):
        acc += W[m, i] * phi[m]
    return acc


@njit(**JIT)
def adapt(W, psi, phi, w, dt, gamma, pi, delta1, delta2, delta3):
    """One explicit-Euler step of (20) for one side: W (N, n) in place; returns the new psi."""
    a = dt * gamma
    for m in range(phi.size):
        for j in range(w.size):
            W[m, j] += a * (phi[m] * w[j] - delta2 * W[m, j])
    ww = 0.0
    for j in range(w.size):
        ww += w[j] * w[j]
    return psi + dt * pi * (ww / (2.0 * delta1) - delta3 * psi)
