"""The 4-channel architecture (Lawrence, "Stability and transparency in bilateral
teleoperation", IEEE TRA 9(5), 1993; Hashtrudi-Zaad and Salcudean, "Analysis of control
architectures for teleoperation systems with impedance/admittance master and slave
manipulators", IJRR 20(6), 2001) in joint space, with local force feedback.

Four signals cross: the master's motion (C1) and the hand's force F_h (C3) to the slave, the
slave's motion (C4) and its environment force F_e (C2) to the master. The motion crosses
anyway (q_d, q'_d, q''_d: the other side's delayed q, q', q''); the sensed force is the
payload (n floats per side). With the arms' impedance Z = M_o(q) s, the local controllers
Cm = Cs = Kd + Kp / s and the ideal transparency gains of Lawrence (1993) and
Hashtrudi-Zaad and Salcudean (2001), C1 = Zs + Cs, C4 = -(Zm + Cm), C2 = 1 + C6, C3 = 1 + C5
(C5, C6 the local force feedback gains), the torques are

    slave:   tau_s = a M_o,s q''_m,d + Kd (q'_m,d - q'_s) + Kp (q_m,d - q_s) - B q'_s
                     + C3 F_h,d - C5 F_e + h_s
    master:  tau_m = a M_o,m q''_s,d + Kd (q'_s,d - q'_m) + Kp (q_s,d - q_m) - B q'_m
                     - C2 F_e,d + C6 F_h + h_m

with h = C_o q' + G_o, a = 1 for the ideal C1, C4 (``accel``, the share of Z s fed forward)
and a damping to ground - B q' on both sides (``damping``; see below for both).

**The signs, from the plant** M q'' + C q' + G = tau + F_h at the master and tau - F_e at the
slave (F_h the torque the hand applies to the master, F_e the one the slave applies to its
environment). Take a = 1, B = 0, no delay, the exact model and equal arms (M_o,m = M_o,s = M,
Cm = Cs), and e = q_m - q_s. The master's equation is M q''_m = M q''_s - Kd e' - Kp e
- C2 F_e + (1 + C6) F_h, i.e.

    M e'' + Kd e' + Kp e = (1 + C6) F_h - C2 F_e = (1 + C6) (F_h - F_e)        (C2 = 1 + C6)

and the slave's, M q''_s = M q''_m + Kd e' + Kp e + C3 F_h - (1 + C5) F_e, i.e.

    M e'' + Kd e' + Kp e = (1 + C5) F_e - C3 F_h = -(1 + C5) (F_h - F_e)       (C3 = 1 + C5)

Subtracting, (2 + C5 + C6) (F_h - F_e) = 0: F_h = F_e (transparency: the hand feels the
environment's torque and nothing else), and then M e'' + Kd e' + Kp e = 0: e -> 0.

**What it costs.** The two equations leave the arms' common acceleration free: ideal
transparency cancels both arms' inertia, so the operator holds the environment alone (the
sum of the two equations is 0 = (2 + C5 + C6)(F_h - F_e), with no q'' in it) and with a
force-source hand the problem is not proper. The sampled loop closes it one step late (the
other side's q'' of the last step): the common acceleration becomes a sum of past force
mismatches, and measured on the sandbox's arms against a 20 kN/m wall a = 1 swings for good
even at zero delay, as does any a without damping to ground. Hence two CHOSEN departures
from the ideal gains, which keep F_h = F_e in steady contact (the arms at rest, for any a and
B): a = ``accel`` = 0.5 of Z s fed forward (the operator feels (1 - a) of each arm's inertia)
and a damping to ground on both sides, B_j = ``damping`` m_j OMEGA (a part of Zm, Zs that
Lawrence leaves to the designer). With these defaults the contact run stays stable at every
delay of [0, 0.5] s (its oscillation decays more slowly as T grows); at a = 0.6 it is stable
at zero delay and swings for good from T_m = T_s = 3 ms on (the delayed acceleration channel,
not the force channels: the constant hand leaves the force loop open). The measurements and
how they were taken: docs/controllers.md ("### four_channel"), tests/test_four_channel_mmt.py.

**Default gains (a gain left at its default is derived)** per joint j from the loop's
:class:`ArmContext`, with m_j the larger of the two arms' M_o[j, j] at the initial pose:
Kp_j = m_j OMEGA^2 (under the torque and sampling caps of :mod:`p_damping`, without its delay
condition: this law has none), Kd_j = 2 sqrt(m_j Kp_j) (critical damping of the error
equation m_j e'' + Kd e' + Kp e = 0), B_j = damping m_j OMEGA. Without a context Kp = 10
N m/rad, Kd = 2 N m s/rad, B = damping 1 N m s/rad.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import ArmContext, Controller, Kernel
from teleop_live.controllers.p_damping import OMEGA, ZETA, arm_inertia, arm_limit, derived_kp
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param

FALLBACK = {"Kp": 10.0, "Kd": 2.0, "B": 1.0}
"""The value of a gain left at its default when the law has no :class:`ArmContext`."""


@dataclass(frozen=True)
class FourChannelGains:
    """4-channel gains (module docstring); a gain left at its default is derived."""

    Kp: float = param(0.0, ge=0.0, unit="N m/rad")
    """Position gain of the local controllers Cm = Cs; 0 (the default): derived, N m/rad."""
    Kd: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Velocity gain of Cm = Cs; 0 (the default): derived, 2 sqrt(m_j Kp_j), N m s/rad."""
    damping: float = param(1.0, ge=0.0, le=10.0, unit="-")
    """Damping to ground on both sides, B_j = damping m_j OMEGA; 0: none, -."""
    C5: float = param(0.0, ge=-0.9, le=10.0, unit="-")
    """Local force feedback at the slave (C3 = 1 + C5), -."""
    C6: float = param(0.0, ge=-0.9, le=10.0, unit="-")
    """Local force feedback at the master (C2 = 1 + C6), -."""
    accel: float = param(0.5, ge=0.0, le=1.0, unit="-")
    """Share a of M_o q''_other fed forward; 1: the ideal C1 = Zs + Cs, C4 = -(Zm + Cm), -."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


def four_channel_gains(
    gains: FourChannelGains, ctx: ArmContext | None, n: int, dt: float
) -> np.ndarray:
    """Kp_1..Kp_n, Kd_1..Kd_n, B_1..B_n, C5, C6, a, (3 n + 3,): as given or derived."""
    if ctx is None:
        kp = np.full(n, gains.Kp if gains.Kp > 0.0 else FALLBACK["Kp"])
        kd = np.full(n, gains.Kd if gains.Kd > 0.0 else FALLBACK["Kd"])
        b = np.full(n, gains.damping * FALLBACK["B"])
    else:
        m = arm_inertia(ctx)
        kp = np.full(n, gains.Kp) if gains.Kp > 0.0 else derived_kp(m, arm_limit(ctx, n), 0.0, dt)
        kd = np.full(n, gains.Kd) if gains.Kd > 0.0 else 2.0 * ZETA * np.sqrt(m * kp)
        b = gains.damping * m * OMEGA
    return np.concatenate([kp, kd, b, [gains.C5, gains.C6, gains.accel]])


@njit(**JIT)
def four_channel_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                        M, h, p, z, c, work, tau, f, f_ee, x, J, recv, send):  # fmt: skip
    """One side of the 4-channel law; p = [Kp.., Kd.., B.., C5, C6, a], h = C_o q' + G_o,
    f the own port's force (F_h or F_e), recv the other side's (module docstring)."""
    n = q.size
    C5, C6, a = p[3 * n], p[3 * n + 1], p[3 * n + 2]
    for j in range(n):
        ff = 0.0
        for i in range(n):
            ff += M[j, i] * ddq_d[i]  # Z q'' of the other side, in the own arm's inertia
        pd = p[n + j] * (dq_d[j] - dq[j]) + p[j] * (q_d[j] - q[j]) - p[2 * n + j] * dq[j]
        if side == 0:  # master: - C2 F_e,d + C6 F_h
            force = -(1.0 + C6) * recv[j] + C6 * f[j]
        else:  # slave: C3 F_h,d - C5 F_e
            force = (1.0 + C5) * recv[j] - C5 * f[j]
        tau[j] = a * ff + pd + force + h[j]
        send[j] = f[j]


class FourChannelController(Controller):
    """Lawrence's 4-channel architecture with local force feedback, in joint space."""

    name: ClassVar[str] = "four_channel"
    Gains: ClassVar[type] = FourChannelGains
    needs: ClassVar[frozenset[str]] = frozenset({"M", "h"})
    equation: ClassVar[str] = "4-channel (Lawrence 1993; Hashtrudi-Zaad and Salcudean 2001)"
    kernel: ClassVar[Kernel] = Kernel(four_channel_torque)
    ports: ClassVar[bool] = True

    @classmethod
    def payload(cls, n: int) -> int:
        return n  # the own port's sensed force: F_h from the master, F_e from the slave

    def gains_per_joint(self) -> np.ndarray:
        """Kp.., Kd.., B.. per joint, then C5, C6, a, (3 n + 3,), in force."""
        return four_channel_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint()
        return np.stack([row, row])

    def note(self) -> str | None:
        g, n = self.gains_per_joint(), self.n
        fmt = lambda v: ", ".join(f"{x:.3g}" for x in v)  # noqa: E731
        return (
            f"four_channel: Kp = [{fmt(g[:n])}] N m/rad, Kd = [{fmt(g[n : 2 * n])}] N m s/rad, "
            f"B = [{fmt(g[2 * n : 3 * n])}] N m s/rad, C5 = {g[3 * n]:.3g}, "
            f"C6 = {g[3 * n + 1]:.3g}, accel = {g[3 * n + 2]:.3g}"
        )
