"""The barrier of (16) in discrete time: how close to D = 0 an explicit step can integrate it.

Why (16) collapses at its barrier
---------------------------------
With the nominal model exact, (16) makes the transformed error obey

    xi'' = -( s (xi^T xi') / D + lambda'(xi) * xi' + K1 s + K2 sig(s)^rho D^((1-rho)/2) )

(the envelope terms r cancel), a second-order loop whose gains grow like 1/D. The loop is
sampled: the torque is computed from the state at t_k and held for dt, and the plant is
integrated by semi-implicit Euler. For a loop x'' = -alpha x' - pi x sampled that way the
step map has trace 2 - a - b and determinant 1 - a (a = alpha dt, b = pi dt^2), and Jury's
test gives the stability region

    0 < a < 2,    b + 2 a < 4.                                                   (S)

Linearising the right-hand side above about the current state:

- velocity gain: K1 + lambda'(xi) plus the barrier block (xi^T xi' I + s xi^T) / D, whose
  eigenvalues are (xi^T xi') / D and (xi^T xi' + xi^T s) / D. At the barrier, at rest
  (xi' = 0, s = lambda(xi)), the second one is xi^T lambda(xi) / D ~ (a1 + a2) / D;
- position gain: dominated near D = 0 by 2 (xi^T xi') s xi^T / D^2, plus
  (s xi'^T + (xi^T xi') diag(lambda')) / D;
- the robust term of (19), -(psi_hat / 2 delta1) M_o^-1 (s / k) / D, adds a velocity gain of
  (psi_hat / 2 delta1) lambda_max(M_o^-1)^2 / (k_min^2 D): it grows like 1/D, like 1/k^2
  and like the inverse square of the arm's inertia.

So (S) fails once D < dt (a1 + a2) / (2 - dt (K1 + lambda'_max)) even with the arm at rest:
2.1e-3 with the paper_sim gains at 1 kHz. The old clamp at D = 1e-3 sits below that limit:
one clamped step doubles the loop gain past what the step can hold, and the loop diverges
(no torque limit) or chatters at the limit for good (with one).

The discrete-time-safe law
--------------------------
:func:`barrier_floor` is the smallest D at which the barrier and reaching terms keep
a <= C_VELOCITY and b <= C_POSITION; the safe law uses D_eff = max(D, floor) and is exactly
(16) whenever D is above the floor. :func:`robust_coefficient` caps the robust gain so that
the whole velocity gain stays at a <= A_MAX; with b <= C_POSITION, (S) then holds with room
(b + 2a <= 3.5 < 4, a < 2 for an actual inertia up to 25 % below the nominal one). Each step
at which the law departs from (16) is counted.

The robust gain needs the cap even far from the barrier: psi_hat only grows while s != 0
(it decays at the rate Pi delta3, 1e-4 /s at the paper_sim gains), and on paper_sim as
preset, (16) as written reaches a = 1.5 at t ~ 18 s and is still climbing when the run
ends at 20 s.
"""

from __future__ import annotations

import math

from numba import njit

from teleop_live.core.jit import JIT

C_VELOCITY = 0.5
"""Largest dt times the velocity gain of the barrier and reaching terms."""
C_POSITION = 0.5
"""Largest dt^2 times the position gain of the barrier terms."""
A_MAX = 1.5
"""Largest dt times the whole velocity gain, robust term included (the limit of (S) is 2)."""
D_TINY = 1e-9
"""Absolute floor: D_eff never goes below this, whatever the state."""


@njit(**JIT)
def barrier_floor(xi, dxi, s, dl, K1, dt, c_vel=C_VELOCITY, c_pos=C_POSITION, d_tiny=D_TINY):
    """The smallest D at which one explicit step of ``dt`` integrates (16), for one side.

    ``xi``, ``dxi``, ``s`` and ``dl`` = lambda'(xi) are (n,). Above the returned value the
    sampled loop's gains satisfy a <= C_VELOCITY, b <= C_POSITION (module docstring).
    """
    n = xi.size
    xx = 0.0  # xi^T xi'
    xs = 0.0  # xi^T s
    vs = 0.0  # xi'^T s
    dl_max = dl[0]
    for j in range(n):
        xx += xi[j] * dxi[j]
        xs += xi[j] * s[j]
        vs += dxi[j] * s[j]
        dl_max = max(dl_max, dl[j])
    vs = abs(vs)
    # Velocity: dt (K1 + lambda'_max + B / D) <= C_VELOCITY.
    B = max(abs(xx), abs(xx + xs))
    room = max(c_vel - dt * (K1 + dl_max), 0.1 * c_vel)
    d_vel = dt * B / room
    # Position: dt^2 (2 |xx| |xs| u^2 + (|xi'^T s| + |xx| lambda'_max) u) <= C_POSITION, u = 1/D.
    qa = 2.0 * abs(xx) * abs(xs)
    qb = vs + abs(xx) * dl_max
    qc = c_pos / (dt * dt)
    disc = math.sqrt(qb * qb + 4.0 * qa * qc)
    # D >= 1/u_max with u_max the positive root; written as D = (qb + disc) / (2 qc), which
    # needs no division by qa (zero when the arm is at rest).
    d_pos = (qb + disc) / (2.0 * qc)
    return max(d_vel, d_pos, d_tiny)


@njit(**JIT)
def velocity_gain(xi, dxi, s, dl, K1, D):
    """Upper bound of the velocity gain of (16) without the robust term, 1/s, one side:
    K1 + lambda'_max + max(|xi^T xi'|, |xi^T xi' + xi^T s|) / D."""
    xx = 0.0
    xs = 0.0
    dl_max = dl[0]
    for j in range(xi.size):
        xx += xi[j] * dxi[j]
        xs += xi[j] * s[j]
        dl_max = max(dl_max, dl[j])
    B = max(abs(xx), abs(xx + xs))
    return K1 + dl_max + B / D


@njit(**JIT)
def robust_coefficient(psi_coef, D, k_min, inv_m_max, dt, used, a_max=A_MAX):
    """psi_hat / (2 delta1) capped so that dt times the whole velocity gain stays <= A_MAX.

    The robust term's gain on s is psi_coef lambda_max(M_o^-1)^2 / (k_min^2 D); ``used`` is
    the rest of the velocity gain (:func:`velocity_gain`). Scalars, one side.
    """
    room = max(a_max - dt * used, 0.0)
    cap = room * D * k_min * k_min / (dt * inv_m_max * inv_m_max)
    return min(psi_coef, cap)
