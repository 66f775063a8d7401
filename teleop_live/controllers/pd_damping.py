"""PD+d: delayed PD coupling plus dissipation (Lee and Spong, IEEE T-RO 2006).

    tau_m = -Kd (q_m' - q_s'(t - T_s)) - Kp (q_m - q_s(t - T_s)) - (Kdis + Peps) q_m' + G_o(q_m)

and symmetrically for the slave. The delayed velocity coupling Kd is passive for any constant
delay (with V_d = Kd/2 (int_{t-T_s}^t |q_s'|^2 + int_{t-T_m}^t |q_m'|^2) its power is
-Kd/2 (|q_m' - q_s'(t - T_s)|^2 + |q_s' - q_m'(t - T_m)|^2) <= 0); the delayed position
coupling Kp is not, and Lee and Spong's extra damping P_epsilon is there to dissipate the
energy it makes. Bounding that energy as for P+d gives Nuno's condition on the own-velocity
damping, 4 (Kdis + Peps)^2 > (T_m^2 + T_s^2) Kp^2 with the same gains on both sides.

**Default gains (a gain left at 0 is derived)**, per joint j and the same on both sides, from
the loop's :class:`ArmContext` as in :mod:`teleop_live.controllers.p_damping` (m_j, c =
sqrt(T_m^2 + T_s^2) / 2, OMEGA, MARGIN, ZETA, the torque and sampling caps):

    Kp_j   = min(m_j OMEGA^2, TORQUE_SHARE limit_j / ERROR, the sampling cap,
                 (Kdis + Peps) / (MARGIN c) when both are given)
    Peps_j = MARGIN c Kp_j                                    (the delay condition alone)
    Kd_j   = sqrt(m_j Kp_j)                                   (damping ratio 1/2 of coupling)
    Kdis_j = max(0, 2 ZETA sqrt(m_j Kp_j) - Kd_j - Peps_j,    (tops up to critical damping,
                 MARGIN c Kp_j - Peps_j)                       and to the condition)

so the own-velocity damping Kd + Kdis + Peps is at least critical for m_j s^2 + (.) s + Kp_j
and Kdis + Peps >= MARGIN c Kp_j whatever Kdis is. The sampling cap keeps
(Kd_j + Kdis_j + Peps_j) dt / m_j <= STEP. A gain given explicitly (> 0) is kept as given;
with Kp derived and only one of Kdis, Peps given the condition is met by the derived other.
Without a context a gain left at 0 takes its ``FALLBACK`` value (the fixed defaults of before:
Kp = 10, Kd = 1, Kdis = 4, Peps = 3). A term cannot be switched off exactly: give it a tiny
value (or use P+d for Kd = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import ArmContext, Controller, Kernel
from teleop_live.controllers.p_damping import (
    MARGIN,
    STEP,
    ZETA,
    arm_inertia,
    arm_limit,
    delay_ratio,
    derived_kp,
)
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param

FALLBACK = {"Kp": 10.0, "Kd": 1.0, "Kdis": 4.0, "Peps": 3.0}
"""The value of a gain left at 0 when the law has no :class:`ArmContext`."""


@dataclass(frozen=True)
class PDDampingGains:
    """PD+d gains; 0 (the default) derives a gain from the arm and the delays (module
    docstring)."""

    Kp: float = param(0.0, ge=0.0, unit="N m/rad")
    """Proportional coupling Kp; 0 (the default): derived per joint from the arm, N m/rad."""
    Kd: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Velocity coupling Kd; 0 (the default): derived per joint, sqrt(m_j Kp_j), N m s/rad."""
    Kdis: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Dissipation Kdis; 0 (the default): derived, tops the damping up to critical, N m s/rad."""
    Peps: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Extra damping P_epsilon for passivity; 0 (the default): derived from Kp, T, N m s/rad."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


def pd_d_kp_cap(m: np.ndarray, c: float, dt: float) -> np.ndarray:
    """The largest Kp_j whose derived damping Kd + Kdis + Peps = max(MARGIN c Kp + sqrt(m Kp),
    2 ZETA sqrt(m Kp)) keeps the sampling cap STEP m_j / dt, (n,), N m/rad."""
    b_max = STEP * m / dt
    x = b_max / (2.0 * ZETA * np.sqrt(m))  # sqrt(Kp) at 2 ZETA sqrt(m Kp) = b_max
    a = MARGIN * c  # the positive root of a x^2 + sqrt(m) x = b_max (no cancellation at a ~ 0)
    x = np.minimum(x, 2.0 * b_max / (np.sqrt(m + 4.0 * a * b_max) + np.sqrt(m)))
    return x**2


def pd_d_gains(gains: PDDampingGains, ctx: ArmContext | None, n: int, dt: float) -> np.ndarray:
    """(Kp, Kd, Kdis, Peps) per joint, (4, n): a gain > 0 as given, one left at 0 derived from
    ``ctx`` (or its FALLBACK without a context)."""
    g = {name: getattr(gains, name) for name in FALLBACK}
    if ctx is None:
        return np.array([np.full(n, v if v > 0.0 else FALLBACK[k]) for k, v in g.items()])
    m = arm_inertia(ctx)
    c = delay_ratio(ctx.T_m, ctx.T_s)
    if g["Kp"] > 0.0:
        kp = np.full(n, g["Kp"])
    else:
        given = g["Kdis"] + g["Peps"] if g["Kdis"] > 0.0 and g["Peps"] > 0.0 else 0.0
        kp = np.minimum(derived_kp(m, arm_limit(ctx, n), c, dt, given), pd_d_kp_cap(m, c, dt))
    crit = 2.0 * ZETA * np.sqrt(m * kp)
    peps = np.full(n, g["Peps"]) if g["Peps"] > 0.0 else MARGIN * c * kp
    kd = np.full(n, g["Kd"]) if g["Kd"] > 0.0 else np.sqrt(m * kp)
    if g["Kdis"] > 0.0:
        kdis = np.full(n, g["Kdis"])
    else:
        kdis = np.maximum(np.maximum(0.0, crit - kd - peps), MARGIN * c * kp - peps)
    return np.array([kp, kd, kdis, peps])


@njit(**JIT)
def pd_d_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                M, h, p, z, c, work, tau):  # fmt: skip
    """PD+d for one side; p = [Kp_1..Kp_n, Kd_1..Kd_n, Kdis_1..Kdis_n, Peps_1..Peps_n]
    (:meth:`PDDampingController.params`), h = G_o(q)."""
    n = q.size
    for j in range(n):
        tau[j] = -p[n + j] * de[j] - p[j] * e[j] - (p[2 * n + j] + p[3 * n + j]) * dq[j] + h[j]


class PDDampingController(Controller):
    """PD+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "pd_d"
    Gains: ClassVar[type] = PDDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "PD+d (Lee and Spong 2006)"
    kernel: ClassVar[Kernel] = Kernel(pd_d_torque)

    def gains_per_joint(self) -> np.ndarray:
        """The gains in force, (Kp, Kd, Kdis, Peps) per joint, (4, n) (the derived ones where a
        gain is 0)."""
        return pd_d_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint().ravel()  # (4 n,): Kp_j.., Kd_j.., Kdis_j.., Peps_j..
        return np.stack([row, row])
