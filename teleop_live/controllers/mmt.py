"""Model-mediated teleoperation (Mitra and Niemeyer, "Model-mediated telemanipulation", IJRR
27(2), 2008): the slave estimates a model of its environment on line and sends the model's
parameters; the master renders the model locally, so the operator's feel has no delay.

**The slave** tracks the master's delivered position with a PD and gravity compensation,

    tau_s = Kp (q_m(t - T_m) - q_s) + Kd (q'_m(t - T_m) - q'_s) + G_o(q_s) - ff J_s^T f_r,d

and estimates a wall from its sensed end-effector force f_ee (the force it applies to the
environment) and its end effector x. In contact (|f_ee| > ``threshold``) the wall's normal
(into free space) is n_hat = -f_ee / |f_ee|, and the wall model

    |f| = k (c - n_hat . x)        (a spring of stiffness k whose surface is n_hat . x = c)

is linear in theta = [k c, k]. It is estimated by recursive least squares with forgetting
factor lambda = exp(-dt / memory), on the regressor phi = [1, -(n_hat . x - s_0)] with s_0 the
first contact's n_hat . x (theta_1 = k (c - s_0), theta_2 = k: the same model, centred so that
the two columns are not nearly collinear; c = s_0 + theta_1 / theta_2):

    g = P phi / (lambda + phi^T P phi),   theta += g (|f| - phi^T theta),
    P = (P - g phi^T P) / lambda

with P(0) = diag(PRIOR_F^2, PRIOR_K^2) and each diagonal of P held at most its initial value
(forgetting without excitation, a steady push, would wind P up; the cap scales its row and
column, which keeps P positive definite). The slave sends the model (n_hat (3), c_hat, k_hat,
valid) as its payload, 6 floats; valid is 1 from the first contact on, once VALID_AFTER steps
of it are in (the model is kept when contact is lost: the master still feels the wall where it
was).

**The master** renders the model at its own end effector x_m, without delay:

    d = c_hat - n_hat . x_m,    f_r = (k_r d - b_r n_hat . x'_m)^+ n_hat  if d > 0,  else 0
    tau_m = J_m^T f_r - B q'_m + G_o(q_m)

with k_r = min(k_hat, ``k_max``) and b_r = k_r ``render_tau``. f_r points along n_hat, out of
the wall: on the plant M q''_m + C q'_m + G = tau_m + F_h it pushes the master (and the
operator's hand) out of the wall like the wall itself. The master sends f_r (its first 3
payload floats).

**Feed-forward** (CHOSEN, not in Mitra and Niemeyer): a position-tracking slave of gain Kp
against a wall of stiffness K presses with about Kp / (K + Kp) of the force the operator
feels. The slave therefore adds the force the master renders, as delivered (f_r,d): in steady
contact the slave's wall force then equals the master's rendered force (the PD holds only the
model's error), and ``ff`` = 0 gives the paper's position-only slave.

**Default gains (a gain left at its default is derived)** per joint j from the loop's
:class:`ArmContext`, m_j the larger of the arms' M_o[j, j]: Kp_j = m_j OMEGA^2 (under the
torque and sampling caps of :mod:`p_damping`; the one-way position channel needs no delay
condition), Kd_j = 2 sqrt(m_j Kp_j), B_j = m_j OMEGA. CHOSEN: threshold 1 N, memory 1 s,
k_max 1e5 N/m, render_tau 0.01 s (b_r of a 20 kN/m wall 200 N s/m). Without a context
Kp = 10 N m/rad, Kd = 2 N m s/rad, B = 1 N m s/rad.
"""

from __future__ import annotations

import math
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
PRIOR_F = 100.0
"""N, CHOSEN: the prior standard deviation of theta_1 = k (c - s_0) (P(0), module docstring)."""
PRIOR_K = 1e5
"""N/m, CHOSEN: the prior standard deviation of theta_2 = k."""
VALID_AFTER = 10
"""Steps of contact before the model is sent as valid (CHOSEN: 10 ms at 1 kHz)."""
STATE = 13
"""Floats of law state per side: P (4), theta (2), n_hat (3), c_hat, k_hat, s_0 and the steps
of contact so far (the slave's; the master keeps none)."""


@dataclass(frozen=True)
class MmtGains:
    """Model-mediated teleoperation gains (module docstring); a gain left at its default is
    derived."""

    Kp: float = param(0.0, ge=0.0, unit="N m/rad")
    """The slave's position gain; 0 (the default): derived per joint, N m/rad."""
    Kd: float = param(0.0, ge=0.0, unit="N m s/rad")
    """The slave's velocity gain; 0 (the default): derived, 2 sqrt(m_j Kp_j), N m s/rad."""
    B: float = param(-1.0, ge=-1.0, unit="N m s/rad")
    """The master's damping; -1 (the default): derived per joint, m_j OMEGA; 0: none, N m s/rad."""
    threshold: float = param(1.0, gt=0.0, unit="N")
    """The slave's end-effector force above which it is in contact, N."""
    memory: float = param(1.0, gt=0.0, unit="s")
    """The estimator's memory: forgetting factor lambda = exp(-dt / memory), s."""
    k_max: float = param(1e5, gt=0.0, unit="N/m")
    """The largest stiffness the master renders, N/m."""
    render_tau: float = param(0.01, ge=0.0, unit="s")
    """The rendered wall's damping over its stiffness, b_r / k_r, s."""
    ff: float = param(1.0, ge=0.0, le=1.0, unit="-")
    """Share of the master's rendered force the slave feeds forward; 0: position only, -."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


def mmt_gains(gains: MmtGains, ctx: ArmContext | None, n: int, dt: float) -> np.ndarray:
    """Kp.., Kd.., B.. per joint, then threshold, lambda, k_max, render_tau, ff, (3 n + 5,)."""
    if ctx is None:
        kp = np.full(n, gains.Kp if gains.Kp > 0.0 else FALLBACK["Kp"])
        kd = np.full(n, gains.Kd if gains.Kd > 0.0 else FALLBACK["Kd"])
        b = np.full(n, gains.B if gains.B >= 0.0 else FALLBACK["B"])
    else:
        m = arm_inertia(ctx)
        kp = np.full(n, gains.Kp) if gains.Kp > 0.0 else derived_kp(m, arm_limit(ctx, n), 0.0, dt)
        kd = np.full(n, gains.Kd) if gains.Kd > 0.0 else 2.0 * ZETA * np.sqrt(m * kp)
        b = np.full(n, gains.B) if gains.B >= 0.0 else m * OMEGA
    lam = math.exp(-dt / gains.memory)
    rest = [gains.threshold, lam, gains.k_max, gains.render_tau, gains.ff]
    return np.concatenate([kp, kd, b, rest])


@njit(**JIT)
def _estimate(f_ee, x, threshold, lam, z):
    """One step of the slave's wall estimate (module docstring), in z = [P (4), theta (2),
    n_hat (3), c_hat, k_hat, s_0, steps]."""
    mag = math.sqrt(f_ee[0] ** 2 + f_ee[1] ** 2 + f_ee[2] ** 2)
    if mag <= threshold:
        return
    for i in range(3):
        z[6 + i] = -f_ee[i] / mag  # n_hat: the wall's push on the slave, into free space
    s = z[6] * x[0] + z[7] * x[1] + z[8] * x[2]
    if z[12] == 0.0:  # the first contact: the prior
        z[0], z[1], z[2], z[3] = PRIOR_F**2, 0.0, 0.0, PRIOR_K**2
        z[4], z[5] = mag, 0.0
        z[11] = s
    z[12] += 1.0
    p0, p1 = 1.0, -(s - z[11])  # phi
    P00, P01, P10, P11 = z[0], z[1], z[2], z[3]
    Pp0 = P00 * p0 + P01 * p1
    Pp1 = P10 * p0 + P11 * p1
    den = lam + p0 * Pp0 + p1 * Pp1
    g0, g1 = Pp0 / den, Pp1 / den
    err = mag - (p0 * z[4] + p1 * z[5])
    z[4] += g0 * err
    z[5] += g1 * err
    pP0 = p0 * P00 + p1 * P10  # phi^T P
    pP1 = p0 * P01 + p1 * P11
    P00 = (P00 - g0 * pP0) / lam
    P01 = (P01 - g0 * pP1) / lam
    P10 = (P10 - g1 * pP0) / lam
    P11 = (P11 - g1 * pP1) / lam
    P01 = P10 = 0.5 * (P01 + P10)  # symmetric
    s0 = math.sqrt(PRIOR_F**2 / P00) if P00 > PRIOR_F**2 else 1.0  # the cap on P's diagonal
    s1 = math.sqrt(PRIOR_K**2 / P11) if P11 > PRIOR_K**2 else 1.0
    z[0], z[1], z[2], z[3] = P00 * s0 * s0, P01 * s0 * s1, P10 * s0 * s1, P11 * s1 * s1
    if z[5] > 0.0:
        z[10] = z[5]  # k_hat
        z[9] = z[11] + z[4] / z[5]  # c_hat = s_0 + theta_1 / theta_2


@njit(**JIT)
def mmt_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
               M, h, p, z, c, work, tau, f, f_ee, x, J, recv, send):  # fmt: skip
    """One side of model-mediated teleoperation; p = [Kp.., Kd.., B.., threshold, lambda,
    k_max, render_tau, ff], h = G_o(q) (module docstring)."""
    n = q.size
    threshold, lam, k_max, tau_r, ff = p[3 * n : 3 * n + 5]
    if side == 0:  # the master renders the delivered model
        fr0 = fr1 = fr2 = 0.0
        if recv[5] > 0.5:
            kr = min(recv[4], k_max)
            d = recv[3] - (recv[0] * x[0] + recv[1] * x[1] + recv[2] * x[2])
            if d > 0.0:
                v = 0.0
                for j in range(n):
                    v += (recv[0] * J[0, j] + recv[1] * J[1, j] + recv[2] * J[2, j]) * dq[j]
                push = max(kr * d - kr * tau_r * v, 0.0)
                fr0, fr1, fr2 = push * recv[0], push * recv[1], push * recv[2]
        for j in range(n):
            tau[j] = J[0, j] * fr0 + J[1, j] * fr1 + J[2, j] * fr2 - p[2 * n + j] * dq[j] + h[j]
        send[0], send[1], send[2] = fr0, fr1, fr2
        send[3] = send[4] = send[5] = 0.0
    else:  # the slave tracks, estimates and sends the model
        _estimate(f_ee, x, threshold, lam, z)
        for j in range(n):
            ffj = J[0, j] * recv[0] + J[1, j] * recv[1] + J[2, j] * recv[2]
            tau[j] = p[j] * (q_d[j] - q[j]) + p[n + j] * (dq_d[j] - dq[j]) + h[j] - ff * ffj
        for i in range(6):
            send[i] = 0.0
        if z[12] >= VALID_AFTER and z[10] > 0.0:
            send[0], send[1], send[2] = z[6], z[7], z[8]
            send[3], send[4], send[5] = z[9], z[10], 1.0


class MmtController(Controller):
    """Model-mediated teleoperation: a wall estimated at the slave, rendered at the master."""

    name: ClassVar[str] = "mmt"
    Gains: ClassVar[type] = MmtGains
    needs: ClassVar[frozenset[str]] = frozenset({"G", "X"})
    equation: ClassVar[str] = "model-mediated teleoperation (Mitra and Niemeyer 2008)"
    kernel: ClassVar[Kernel] = Kernel(mmt_torque)
    ports: ClassVar[bool] = True

    @classmethod
    def payload(cls, n: int) -> int:
        return 6  # the slave's model (n_hat, c_hat, k_hat, valid); the master's f_r (3, 0, 0, 0)

    def state_size(self) -> int:
        return STATE

    def gains_per_joint(self) -> np.ndarray:
        """Kp.., Kd.., B.. per joint, then threshold, lambda, k_max, render_tau, ff, in force."""
        return mmt_gains(self.gains, self.context, self.n, self.dt)

    def params(self) -> np.ndarray:
        row = self.gains_per_joint()
        return np.stack([row, row])

    def state(self) -> dict[str, np.ndarray]:
        z = self.z[1]
        return {"n_hat": z[6:9].copy(), "c_hat": z[9:10].copy(), "k_hat": z[10:11].copy()}

    def note(self) -> str | None:
        g, n = self.gains_per_joint(), self.n
        fmt = lambda v: ", ".join(f"{x:.3g}" for x in v)  # noqa: E731
        return (
            f"mmt: slave Kp = [{fmt(g[:n])}] N m/rad, Kd = [{fmt(g[n : 2 * n])}] N m s/rad; "
            f"master B = [{fmt(g[2 * n : 3 * n])}] N m s/rad; contact above {g[3 * n]:.3g} N, "
            f"lambda = {g[3 * n + 1]:.6g}, k_max = {g[3 * n + 2]:.3g} N/m"
        )
