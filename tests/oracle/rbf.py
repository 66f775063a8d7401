"""The numpy reference of teleop_live/maths/rbf.py.

The Gaussian RBF network of (3)-(4) and its adaptation law (20), in numpy over both sides at
once: the independent version the compiled code is held equal to. The derivation is documented
there.
"""

from __future__ import annotations

import numpy as np

from oracle.numerics import exp, rowdot


def rbf_centres(n: int, neurons: int, q_range: float, dq_range: float, ddq_range: float):
    """Centres (N, 3n): evenly spaced in [-1, 1] along each input, scaled per input group."""
    scale = np.concatenate([np.full(n, q_range), np.full(n, dq_range), np.full(n, ddq_range)])
    grid = np.linspace(-1.0, 1.0, neurons) if neurons > 1 else np.zeros(1)
    return grid[:, None] * scale[None, :]


def rbf_features(X: np.ndarray, centres: np.ndarray, inv_two_b2: np.ndarray) -> np.ndarray:
    """phi(X) of (4): X (..., 3n), centres (N, 3n), 1/(2 b^2) per input (3n,) -> (..., N)."""
    d = X[..., None, :] - centres
    acc = np.zeros(d.shape[:-1])
    for j in range(d.shape[-1]):
        acc = acc + d[..., j] * d[..., j] * inv_two_b2[j]
    return exp(-acc)


def adapt(
    W: np.ndarray,
    psi: np.ndarray,
    phi: np.ndarray,
    w: np.ndarray,
    dt: float,
    gamma: float | np.ndarray,
    pi: float,
    delta1: float | np.ndarray,
    delta2: float,
    delta3: float,
) -> None:
    """One explicit-Euler step of (20), in place. W (2, N, n), psi (2,), phi (2, N), w (2, n);
    gamma broadcasts against W (e.g. (2, 1, 1)), delta1 against psi."""
    W += dt * gamma * (phi[:, :, None] * w[:, None, :] - delta2 * W)
    psi += dt * pi * (rowdot(w, w) / (2.0 * delta1) - delta3 * psi)
