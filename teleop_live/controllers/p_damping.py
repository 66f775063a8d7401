"""P+d: proportional coupling plus damping injection (Nuno, Basanez, Ortega, Automatica 2011).

    tau_m = -Kp (q_m - q_s(t - T_s)) - B q_m' + G_o(q_m), and symmetrically for the slave.

Nuno et al. show the delayed loop is stable for constant delays when
4 B_m B_s > (T_m^2 + T_s^2) Kp_m Kp_s. With the same gains on both sides (as here) that is
B > c Kp, c = sqrt(T_m^2 + T_s^2) / 2; with diagonal gains it holds joint by joint (the
Lyapunov-Krasovskii terms of the proof separate per joint).

**Default gains (a gain left at 0 is derived)** from the loop's :class:`ArmContext`, per joint
j, the same on both sides, with m_j the larger of the two arms' M_o[j, j] at the initial pose
and T_m, T_s the largest configured delays (refreshed when the delays change live):

    Kp_j = min(m_j OMEGA^2,  TORQUE_SHARE limit_j / ERROR,  the sampling cap,  B / (MARGIN c))
    B_j  = max(MARGIN c Kp_j,  2 ZETA sqrt(m_j Kp_j))

- ``m_j OMEGA^2``: a coupling of natural frequency OMEGA on every joint, light or heavy.
- ``MARGIN c Kp_j``: Nuno's condition with MARGIN on B (MARGIN^2 on the product).
- ``2 ZETA sqrt(m_j Kp_j)``: at least critical damping of m_j s^2 + B s + Kp (short delays).
- ``TORQUE_SHARE limit_j / ERROR``: an error of ERROR rad asks at most TORQUE_SHARE of the
  joint's torque limit (the rest is left to gravity compensation and damping); no cap without
  a limit.
- The sampling cap: B_j / m_j <= STEP / dt, so that the explicit 1 ms step integrates the
  damping (M_o's off-diagonal terms raise the stiffest mode by up to ~8x on the shipped arms,
  which keeps the step's B dt / M below 2).
- ``B / (MARGIN c)`` only when B is given and Kp derived: Kp then keeps the condition.

Why OMEGA does not follow the delay: once B satisfies the delay condition the loop is
overdamped once OMEGA T >= 2 sqrt(2) ZETA / MARGIN (T_m = T_s = T >= 0.14 s at 10 rad/s), and
its slow (synchronising) pole sits at about 2 Kp / B = 2 / (MARGIN c): the round trip, not
OMEGA, sets how fast the two arms meet. OMEGA sets only how stiffly each arm holds the other
against friction, model error and the operator (the error ~ disturbance / Kp), bounded by the
torque limit and the sampling cap above.
The numbers: docs/findings.md, "The baselines' default gains".

Without a context (a law built outside a simulation) a gain left at 0 takes its
``FALLBACK`` value (the fixed defaults of before: Kp = 10, B = 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import ArmContext, Controller, Kernel
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param

OMEGA = 10.0
"""rad/s, CHOSEN: the coupling's natural frequency sqrt(Kp_j / m_j) before the caps."""
MARGIN = 2.0
"""CHOSEN: B over the least B Nuno's condition allows (MARGIN^2 on 4 B_m B_s / ...)."""
ZETA = 1.0
"""The least damping ratio of m_j s^2 + B s + Kp (critical)."""
ERROR = 0.5
"""rad, CHOSEN: the error the torque cap is sized for (the presets start 0.1-0.3 rad apart)."""
TORQUE_SHARE = 0.5
"""CHOSEN: the share of a joint's torque limit Kp_j ERROR may take."""
STEP = 0.1
"""CHOSEN: the largest B_j dt / m_j (the sampling cap)."""
FALLBACK = {"Kp": 10.0, "B": 8.0}
"""The value of a gain left at 0 when the law has no :class:`ArmContext`."""


@dataclass(frozen=True)
class PDampingGains:
    """P+d gains; 0 (the default) derives a gain from the arm and the delays (module
    docstring)."""

    Kp: float = param(0.0, ge=0.0, unit="N m/rad")
    """Proportional coupling Kp; 0 (the default): derived per joint from the arm, N m/rad."""
    B: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Damping injection B; 0 (the default): derived per joint from Kp and the delays, N m s/rad."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


# --- the derivation (pure) --------------------------------------------------------------------
def delay_ratio(T_m: float, T_s: float) -> float:
    """c = sqrt(T_m^2 + T_s^2) / 2, s: the least B / Kp Nuno's condition allows with the same
    gains on both sides."""
    return 0.5 * math.hypot(T_m, T_s)


def arm_inertia(ctx: ArmContext) -> np.ndarray:
    """m_j: the larger of the two arms' nominal M_o[j, j] at the initial pose, (n,), kg m^2."""
    return np.asarray(ctx.inertia_diag, dtype=float).max(axis=0)


def arm_limit(ctx: ArmContext, n: int) -> np.ndarray:
    """The smaller of the two arms' torque limit per joint, (n,), N m (inf if none)."""
    if ctx.torque_limit is None:
        return np.full(n, np.inf)
    return np.asarray(ctx.torque_limit, dtype=float).min(axis=0)


def torque_cap(limit: np.ndarray) -> np.ndarray:
    """The largest Kp_j for which an error of ERROR takes TORQUE_SHARE of the limit, (n,)."""
    return TORQUE_SHARE * limit / ERROR


def derived_kp(m: np.ndarray, limit: np.ndarray, c: float, dt: float, B: float = 0.0) -> np.ndarray:
    """Kp_j (module docstring), (n,), N m/rad: m_j OMEGA^2 under the torque cap, the sampling
    cap of the derived B and, when B is given (> 0), the delay condition with that B."""
    kp = np.minimum(m * OMEGA**2, torque_cap(limit))
    b_max = STEP * m / dt  # the sampling cap on B_j
    kp = np.minimum(kp, (b_max / (2.0 * ZETA)) ** 2 / m)  # 2 ZETA sqrt(m Kp) <= b_max
    if c > 0.0:
        kp = np.minimum(kp, b_max / (MARGIN * c))  # MARGIN c Kp <= b_max
        if B > 0.0:
            kp = np.minimum(kp, B / (MARGIN * c))
    return kp


def derived_damping(m: np.ndarray, kp: np.ndarray, c: float) -> np.ndarray:
    """B_j = max(MARGIN c Kp_j, 2 ZETA sqrt(m_j Kp_j)), (n,), N m s/rad."""
    return np.maximum(MARGIN * c * kp, 2.0 * ZETA * np.sqrt(m * kp))


def p_d_gains(gains: PDampingGains, ctx: ArmContext | None, n: int, dt: float) -> np.ndarray:
    """(Kp, B) per joint, (2, n): a gain > 0 as given, one left at 0 derived from ``ctx`` (or
    its FALLBACK without a context)."""
    if ctx is None:
        kp = gains.Kp if gains.Kp > 0.0 else FALLBACK["Kp"]
        b = gains.B if gains.B > 0.0 else FALLBACK["B"]
        return np.array([np.full(n, kp), np.full(n, b)])
    m = arm_inertia(ctx)
    c = delay_ratio(ctx.T_m, ctx.T_s)
    if gains.Kp > 0.0:
        kp = np.full(n, gains.Kp)
    else:
        kp = derived_kp(m, arm_limit(ctx, n), c, dt, gains.B)
    b = np.full(n, gains.B) if gains.B > 0.0 else derived_damping(m, kp, c)
    return np.array([kp, b])


# --- the law ----------------------------------------------------------------------------------
@njit(**JIT)
def p_d_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
               M, h, p, z, c, work, tau):  # fmt: skip
    """P+d for one side; p = [Kp_1..Kp_n, B_1..B_n] (:meth:`PDampingController.params`),
    h = G_o(q)."""
    n = q.size
    for j in range(n):
        tau[j] = -p[j] * e[j] - p[n + j] * dq[j] + h[j]


class PDampingController(Controller):
    """P+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "p_d"
    Gains: ClassVar[type] = PDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "P+d (Nuno et al. 2011)"
    kernel: ClassVar[Kernel] = Kernel(p_d_torque)

    def gains_per_joint(self) -> np.ndarray:
        """The gains in force, (Kp, B) per joint, (2, n) (the derived ones where a gain is 0)."""
        return p_d_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint().ravel()  # (2 n,): Kp_1..Kp_n, B_1..B_n
        return np.stack([row, row])
