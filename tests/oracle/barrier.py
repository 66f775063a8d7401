"""The numpy reference of teleop_live/maths/barrier.py.

The barrier of (16) in discrete time: how close to D = 0 an explicit step can integrate it, in
numpy over both sides at once: the independent version the compiled code is held equal to. The
derivation is documented there.
"""

from __future__ import annotations

import numpy as np

from oracle.numerics import rowdot

C_VELOCITY = 0.5
"""Largest dt times the velocity gain of the barrier and reaching terms."""
C_POSITION = 0.5
"""Largest dt^2 times the position gain of the barrier terms."""
A_MAX = 1.5
"""Largest dt times the whole velocity gain, robust term included (the limit of (S) is 2)."""
D_TINY = 1e-9
"""Absolute floor: D_eff never goes below this, whatever the state."""


def barrier_floor(
    xi: np.ndarray, dxi: np.ndarray, s: np.ndarray, dl: np.ndarray, K1: float, dt: float
) -> np.ndarray:
    """The smallest D at which one explicit step of ``dt`` integrates (16), per side, (2,).

    ``xi``, ``dxi``, ``s`` and ``dl`` = lambda'(xi) are (2, n). Above the returned value the
    sampled loop's gains satisfy a <= C_VELOCITY, b <= C_POSITION (module docstring).
    """
    xx = rowdot(xi, dxi)  # xi^T xi'
    xs = rowdot(xi, s)  # xi^T s
    vs = np.abs(rowdot(dxi, s))  # |xi'^T s|
    dl_max = dl.max(axis=1)
    # Velocity: dt (K1 + lambda'_max + B / D) <= C_VELOCITY.
    B = np.maximum(np.abs(xx), np.abs(xx + xs))
    room = np.maximum(C_VELOCITY - dt * (K1 + dl_max), 0.1 * C_VELOCITY)
    d_vel = dt * B / room
    # Position: dt^2 (2 |xx| |xs| u^2 + (|xi'^T s| + |xx| lambda'_max) u) <= C_POSITION, u = 1/D.
    qa = 2.0 * np.abs(xx) * np.abs(xs)
    qb = vs + np.abs(xx) * dl_max
    qc = C_POSITION / (dt * dt)
    disc = np.sqrt(qb * qb + 4.0 * qa * qc)
    # D >= 1/u_max with u_max the positive root; written as D = (qb + disc) / (2 qc), which
    # needs no division by qa (zero when the arm is at rest).
    d_pos = (qb + disc) / (2.0 * qc)
    return np.maximum(np.maximum(d_vel, d_pos), D_TINY)


def velocity_gain(
    xi: np.ndarray, dxi: np.ndarray, s: np.ndarray, dl: np.ndarray, K1: float, D: np.ndarray
) -> np.ndarray:
    """Upper bound of the velocity gain of (16) without the robust term, 1/s, (2,):
    K1 + lambda'_max + max(|xi^T xi'|, |xi^T xi' + xi^T s|) / D."""
    xx = rowdot(xi, dxi)
    xs = rowdot(xi, s)
    B = np.maximum(np.abs(xx), np.abs(xx + xs))
    return K1 + dl.max(axis=1) + B / D


def robust_coefficient(
    psi_coef: np.ndarray,
    D: np.ndarray,
    k_min: np.ndarray,
    inv_m_max: np.ndarray,
    dt: float,
    used: np.ndarray,
) -> np.ndarray:
    """psi_hat / (2 delta1) capped so that dt times the whole velocity gain stays <= A_MAX.

    The robust term's gain on s is psi_coef lambda_max(M_o^-1)^2 / (k_min^2 D); ``used`` is
    the rest of the velocity gain (:func:`velocity_gain`). All arguments are (2,).
    """
    room = np.maximum(A_MAX - dt * used, 0.0)
    cap = room * D * k_min * k_min / (dt * inv_m_max * inv_m_max)
    return np.minimum(psi_coef, cap)
