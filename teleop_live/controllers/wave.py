"""Wave variables in joint space (Anderson and Spong, IEEE TAC 34(5), 1989; Niemeyer and
Slotine, IEEE J. Oceanic Eng. 16(1), 1991, and "Telemanipulation with time delays", IJRR
23(9), 2004), with the energy-limited position correction of the 2004 paper.

Waves cross, not positions: per joint j, with the wave impedance b_j > 0 and r_j = sqrt(2 b_j),

    u = (b q' + F) / r   leaves the master,    v = (b q' - F) / r   leaves the slave,

and each side solves its own port from the wave it receives and its own velocity:

    master:  F_m = b q'_m - r v_m            u_m = r q'_m - v_m       tau_m = -F_m + G_o(q_m)
    slave:   F_s = r u'_s - b q'_s           v_s = r q'_s - u'_s      tau_s =  F_s + G_o(q_s)

with v_m and u_s the waves v_s(t - T_s) and u_m(t - T_m) the channel delivers (the law's
payload: n floats per side), filtered (below). F_m is the force the channel puts against the
master's motion (the operator feels -F_m), F_s the one it drives the slave with. At each port
the power into the channel is q'^T F = 1/2 (|u|^2 - |v|^2) exactly, sample by sample (the
transform is algebraic), so the channel stores

    E_ch(t) = dt sum [1/2 (|u_m|^2 - |v_m|^2) - 1/2 (|u_s|^2 - |v_s|^2)]
            = dt/2 (sum of |u|^2 over the master's waves in flight + |v|^2 over the slave's)

which is never negative for any constant delay: the channel is passive whatever T. The test
is tests/test_wave.py (for delays 0.01 to 1 s).

**Position drift** (the 2004 paper, section 5). Waves carry velocity: a lost or held sample, a
varying delay or an initial offset leaves the slave off the master's position for good. The
slave corrects the wave it received towards the master's delivered position q_m(t - T_m) (it
crosses anyway, for the envelope and the dashboard), by a velocity lambda (q_m(t - T_m) - q_s)
in wave terms, but never lets the corrected wave carry more energy than the received one:

    u'_s = u_s + sqrt(b / 2) lambda (q_m(t - T_m) - q_s),    |u'_s,j| <= |u_s,j| (clipped)

so the correction only dissipates (1/2 (|u_s|^2 - |u'_s|^2) >= 0) and the channel stays
passive. It acts while the master moves (a wave to correct); at rest an offset stays.

**Wave filtering** (Niemeyer and Slotine 2004, section 4). The ends are not matched, so a wave
is reflected back and forth at every round trip; across a short delay (T below about 50 ms
here) the echo's frequency is high, the arms barely absorb it and the sampled loop rings up
(measured: 2-DOF sandbox arms, T = 10 ms, unfiltered: |q'| grows past 100 rad/s in 3 s, b
halved or tripled alike). Each side therefore low-passes the wave it receives (first order,
``cutoff``, default 5 Hz): a filter with |H| <= 1 in the wave domain only takes energy out, so
the loop stays passive; the filtered wave is the law's state z.

**Known trade-offs** (Niemeyer and Slotine 2004): a large b feels stiff and heavy, a small one
light and loose; a wall feels soft across a long delay (the wave's compliance is about T / b);
the wave filter adds lag (a softer feel at high frequency).

**Default gains (a gain left at 0 is derived)**, per joint, from the loop's
:class:`ArmContext`: b_j = m_j OMEGA (the slave's velocity follows its command with time
constant m_j / b_j = 1 / OMEGA, OMEGA = 10 rad/s of :mod:`p_damping`), under the sampling cap
b_j dt / m_j <= STEP; lambda = 1 / (T_m + T_s + 0.2 s) (CHOSEN: the correction closes an
offset over about a round trip). Without a context b = 1 N m s/rad and lambda = 1 1/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import ArmContext, Controller, Kernel
from teleop_live.controllers.p_damping import OMEGA, STEP, arm_inertia
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param

FALLBACK = {"b": 1.0, "drift": 1.0}
"""The value of a gain left at its default when the law has no :class:`ArmContext`."""
DRIFT_LAG = 0.2
"""s, CHOSEN: added to the round trip in the derived lambda = 1 / (T_m + T_s + DRIFT_LAG)."""


@dataclass(frozen=True)
class WaveGains:
    """Wave-variable gains (module docstring)."""

    b: float = param(0.0, ge=0.0, unit="N m s/rad")
    """Wave impedance b; 0 (the default): derived per joint, m_j OMEGA, N m s/rad."""
    drift: float = param(-1.0, ge=-1.0, unit="1/s")
    """Position-correction rate lambda; -1 (the default): derived from the delays; 0: off, 1/s."""
    cutoff: float = param(5.0, ge=0.0, unit="Hz")
    """Cut-off of the first-order low-pass on the received wave (damps the echoes between the
    unmatched ends); 0: unfiltered, Hz."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


def wave_gains(gains: WaveGains, ctx: ArmContext | None, n: int, dt: float) -> np.ndarray:
    """b per joint, lambda and the wave filter's coefficient a, (n + 2,): as given, or
    derived (module docstring)."""
    fc = gains.cutoff
    a = 1.0 if fc <= 0.0 else dt / (dt + 1.0 / (2.0 * math.pi * fc))
    if ctx is None:
        b = np.full(n, gains.b if gains.b > 0.0 else FALLBACK["b"])
        lam = gains.drift if gains.drift >= 0.0 else FALLBACK["drift"]
        return np.append(b, [lam, a])
    m = arm_inertia(ctx)
    b = np.full(n, gains.b) if gains.b > 0.0 else np.minimum(m * OMEGA, STEP * m / dt)
    lam = gains.drift if gains.drift >= 0.0 else 1.0 / (ctx.T_m + ctx.T_s + DRIFT_LAG)
    return np.append(b, [lam, a])


@njit(**JIT)
def wave_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                M, h, p, z, c, work, tau, f, f_ee, x, J, recv, send):  # fmt: skip
    """The wave transform of one side; p = [b_1..b_n, lambda, a], h = G_o(q), recv the other
    side's wave as delivered, z the received wave low-passed (coefficient a), send this
    side's wave (module docstring)."""
    n = q.size
    lam = p[n]
    a = p[n + 1]
    for j in range(n):
        z[j] += a * (recv[j] - z[j])  # |H| <= 1: the filter only takes energy out of the wave
    for j in range(n):
        b = p[j]
        r = math.sqrt(2.0 * b)
        if side == 0:
            v = z[j]
            F = b * dq[j] - r * v
            send[j] = r * dq[j] - v
            tau[j] = -F + h[j]
        else:
            u = z[j]
            uc = u + math.sqrt(0.5 * b) * lam * (q_d[j] - q[j])
            if abs(uc) > abs(u):  # the correction may only take energy out of the wave
                uc = math.copysign(abs(u), uc)
            F = r * uc - b * dq[j]
            send[j] = r * dq[j] - uc
            tau[j] = F + h[j]


class WaveController(Controller):
    """Wave variables with gravity compensation from the nominal model."""

    name: ClassVar[str] = "wave"
    Gains: ClassVar[type] = WaveGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "wave variables (Niemeyer and Slotine 1991, 2004)"
    kernel: ClassVar[Kernel] = Kernel(wave_torque)
    ports: ClassVar[bool] = True

    @classmethod
    def payload(cls, n: int) -> int:
        return n  # the wave: u from the master, v from the slave

    def state_size(self) -> int:
        return self.n  # the received wave, low-passed

    def gains_per_joint(self) -> np.ndarray:
        """b per joint, lambda, the filter's a, (n + 2,), in force (derived where left)."""
        return wave_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint()
        return np.stack([row, row])

    def note(self) -> str | None:
        g = self.gains_per_joint()
        b = ", ".join(f"{x:.3g}" for x in g[: self.n])
        return (
            f"wave: b = [{b}] N m s/rad, drift correction lambda = {g[self.n]:.3g} 1/s, "
            f"received waves low-passed at {self.gains.cutoff:g} Hz"
        )
