"""The time-domain passivity approach in joint space: a position-computed-force two-port with a
passivity observer and a passivity controller at each of its ports (Hannaford and Ryu, IEEE TRA
18(1), 2002; Ryu, Kwon and Hannaford, IEEE TRA 20(2), 2004; the delayed network's energy
flows of Artigas, Ryu, Preusche and Hirzinger, IROS 2011, the time-domain passivity network).

**The two-port.** The slave tracks the master's delivered position with a PD coupling and sends
the coupling's force back; the master displays it (per joint j, with G_o from the nominal model):

    slave:   F_s = Kp (q_m(t - T_m) - q_s) + Kd (q'_m(t - T_m) - q'_s)     tau_s =  F_s' + G_o
    master:  F_m = -F_s(t - T_s)                                            tau_m =  F_m' + G_o

F_m, F_s are the forces the network puts on each arm, F' the same after the passivity
controller below. The observed ports are the network's own (the channel and the coupling, as
the arms see them), not the hand's or the wall's: the law does not read its force sensor.

**Energy at a port** (sign convention: positive into the network). At each side, each step,

    P = -F' . q'   (W, the power the arm puts into the network; q' at the step's start)
    E_in  += dt max(P, 0),     E_out += dt max(-P, 0)

E_out is counted with the corrected force F'. Each side sends its E_in with the positions.

**The passivity observer** (Artigas et al. 2011: the energy that leaves at one port must
have entered at the other, a delay earlier), with the initial storage E(0) of Hannaford and
Ryu's definition of passivity (the port's energy plus E(0) stays >= 0):

    W_m(k) = E_in,s(delivered) - E_out,m(k)
    W_s(k) = E_in,m(delivered) + E_0 - E_out,s(k),    E_0 = 1/2 sum_j Kp_j (q_m(0) - q_s(0))_j^2

E_0 is the coupling spring's energy when the law starts (at the slave, where the spring is
computed): without it an initial offset could not close before the master put energy in. As
E_in is non-decreasing, W_m, W_s >= 0 bound the network's energy from below at every instant,
E_in,m + E_in,s - E_out,m - E_out,s >= -E_0, for any delay, constant or not, with loss and hold.

**The passivity controller** (Hannaford and Ryu 2002, for a port of impedance causality: a
series damper on the force): when the port outputs energy (P < 0) and the tentative W is below zero,

    alpha = pc min(-W, -P dt) / (dt |q'|^2),     F' = F - alpha q'

which dissipates the excess exactly (W = 0 after it, to rounding). Whenever W >= 0 one step
before (always, with the PC on from the start) min(-W, -P dt) = -W: the literature's
alpha = -W / (dt |q'|^2); the min only keeps F' . q' >= 0 after a live switch from pc = 0.
Then |alpha q'| <= |F|: the controller never pushes harder than the coupling.

**Per side, not per joint.** The port is the arm's n-joint port, power F . q' summed over the
joints: that is the multi-port's passivity (the property asked of it), one observer and one
damping per side, the least conservative (a joint's input pays for another's output, through
the arm's own coupled dynamics). Per joint would be n two-ports, stricter, more drift.

**Known issues.** Position drift: the PC damps the slave while it tracks without energy
from the master, and the master while the coupling returns energy it took at the master
(the observer credits a port only with the other port's input), so the arms come to rest apart;
tests/test_tdpa.py reports it. The observed force is the law's command: a torque limit that
clips it is not seen by the observer.

**Default gains (a gain left at 0 is derived)** from the loop's :class:`ArmContext`, per joint:
Kp_j as P+d's derivation with no delay condition (:func:`p_damping.derived_kp` with c = 0:
m_j OMEGA^2 under the torque cap and the sampling cap) and Kd_j = 2 ZETA sqrt(m_j Kp_j) (the
slave's m_j s^2 + Kd s + Kp critically damped on a held master). The delays do not enter:
the PC keeps the network passive whatever T_m, T_s (the point of the approach). Without a
context Kp = 10 N m/rad and Kd = 1 N m s/rad (CHOSEN). ``pc`` = 1 is the PC as written; 0
leaves the observers running without the controller (for tests and comparison).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import ArmContext, Controller, Kernel
from teleop_live.controllers.p_damping import arm_inertia, arm_limit, derived_damping, derived_kp
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param

FALLBACK = {"Kp": 10.0, "Kd": 1.0}
"""The value of a gain left at 0 when the law has no :class:`ArmContext` (CHOSEN)."""
STATE = ("E_in", "E_out", "W", "alpha", "E_0", "started")
"""The law's state per side (``z``): the port's energies in and out (J), the observer W after
the controller (J), the last damping alpha (N m s/rad), the initial storage credited (J, the
slave's), and whether the law has started (1.0 after the first step)."""


@dataclass(frozen=True)
class TdpaGains:
    """TDPA gains; 0 (the default) derives a gain from the arm (module docstring)."""

    Kp: float = param(0.0, ge=0.0, unit="N m/rad")
    """The coupling's stiffness Kp; 0 (the default): derived per joint from the arm, N m/rad."""
    Kd: float = param(0.0, ge=0.0, unit="N m s/rad")
    """The coupling's damping Kd; 0 (the default): derived per joint, critical, N m s/rad."""
    pc: float = param(1.0, ge=0.0, le=1.0)
    """The passivity controller: 1 on (as written), 0 off (observers only), between: that share."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


def tdpa_gains(gains: TdpaGains, ctx: ArmContext | None, n: int, dt: float) -> np.ndarray:
    """Kp per joint, Kd per joint, then pc, (2 n + 1,): as given, or derived (module
    docstring)."""
    if ctx is None:
        kp = np.full(n, gains.Kp if gains.Kp > 0.0 else FALLBACK["Kp"])
        kd = np.full(n, gains.Kd if gains.Kd > 0.0 else FALLBACK["Kd"])
        return np.concatenate((kp, kd, [gains.pc]))
    m = arm_inertia(ctx)
    kp = np.full(n, gains.Kp) if gains.Kp > 0.0 else derived_kp(m, arm_limit(ctx, n), 0.0, dt)
    kd = np.full(n, gains.Kd) if gains.Kd > 0.0 else derived_damping(m, kp, 0.0)
    return np.concatenate((kp, kd, [gains.pc]))


@njit(**JIT)
def tdpa_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                M, h, p, z, c, work, tau, f, f_ee, x, J, recv, send):  # fmt: skip
    """One side's coupling, observer and controller; p = [Kp_1..Kp_n, Kd_1..Kd_n, pc],
    h = G_o(q), z the :data:`STATE`, recv/send [F_s (the slave's; zeros from the master),
    E_in] (module docstring)."""
    n = q.size
    pc = p[2 * n]
    if side == 1:
        if z[5] == 0.0:  # the coupling spring's storage when the law starts: E_0
            e0 = 0.0
            for j in range(n):
                d = q_d[j] - q[j]
                e0 += 0.5 * p[j] * (d * d)
            z[4] = e0
        for j in range(n):
            F = p[j] * (q_d[j] - q[j]) + p[n + j] * (dq_d[j] - dq[j])
            send[j] = F
            tau[j] = F
    else:
        for j in range(n):
            send[j] = 0.0
            tau[j] = -recv[j]  # the slave's coupling force, as delivered
    z[5] = 1.0
    P = 0.0  # the power into the network, -F . q'
    v2 = 0.0
    for j in range(n):
        P -= tau[j] * dq[j]
        v2 += dq[j] * dq[j]
    remote = recv[n] + z[4]  # the other port's input as delivered, and E_0
    alpha = 0.0
    if P < 0.0:
        W = remote - (z[1] - P * dt)  # the observer, were the output let through
        if W < 0.0 and pc > 0.0 and v2 > 0.0:
            alpha = pc * min(-W, -P * dt) / (dt * v2)
            P = 0.0
            for j in range(n):
                tau[j] -= alpha * dq[j]
                P -= tau[j] * dq[j]
    if P >= 0.0:
        z[0] += P * dt
    else:
        z[1] -= P * dt
    z[2] = remote - z[1]
    z[3] = alpha
    send[n] = z[0]
    for j in range(n):
        tau[j] += h[j]


class TdpaController(Controller):
    """The time-domain passivity approach with gravity compensation from the nominal model."""

    name: ClassVar[str] = "tdpa"
    Gains: ClassVar[type] = TdpaGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "time-domain passivity (Hannaford and Ryu 2002; Artigas et al. 2011)"
    kernel: ClassVar[Kernel] = Kernel(tdpa_torque)
    ports: ClassVar[bool] = True

    @classmethod
    def payload(cls, n: int) -> int:
        return n + 1  # the slave's coupling force F_s (zeros from the master), then E_in

    def state_size(self) -> int:
        return len(STATE)

    def gains_per_joint(self) -> np.ndarray:
        """Kp per joint, Kd per joint, then pc, (2 n + 1,), in force (the derived ones where
        left 0)."""
        return tdpa_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint()
        return np.stack([row, row])

    def state(self) -> dict[str, np.ndarray]:
        return {name: self.z[:, i].copy() for i, name in enumerate(STATE)}

    def note(self) -> str | None:
        g = self.gains_per_joint()
        n = self.n
        kp = ", ".join(f"{x:.3g}" for x in g[:n])
        kd = ", ".join(f"{x:.3g}" for x in g[n : 2 * n])
        on = "on" if g[2 * n] >= 1.0 else ("off" if g[2 * n] <= 0.0 else f"x{g[2 * n]:.3g}")
        return f"tdpa: Kp = [{kp}] N m/rad, Kd = [{kd}] N m s/rad, passivity controller {on}"
