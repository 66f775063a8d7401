"""PD+d: delayed PD coupling plus dissipation (Lee and Spong, IEEE T-RO 2006).

    tau_m = -Kd (q_m' - q_s'(t - T_s)) - Kp (q_m - q_s(t - T_s)) - (Kdis + Peps) q_m' + G_o(q_m)

and symmetrically for the slave. Lee and Spong's passivity condition asks the extra damping
Peps to dominate the delay-induced energy of the Kd coupling; the defaults are chosen with
margin for T_m = T_s = 0.6 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

from teleop_live.controllers.base import Controller, Kernel
from teleop_live.jit import JIT
from teleop_live.params import check_params, param


@dataclass(frozen=True)
class PDDampingGains:
    """PD+d gains (CHOSEN)."""

    Kp: float = param(10.0, gt=0.0, unit="N m/rad")
    """Proportional coupling Kp, N m/rad."""
    Kd: float = param(1.0, ge=0.0, unit="N m s/rad")
    """Velocity coupling Kd, N m s/rad."""
    Kdis: float = param(4.0, ge=0.0, unit="N m s/rad")
    """Dissipation Kdis, N m s/rad."""
    Peps: float = param(3.0, ge=0.0, unit="N m s/rad")
    """Extra damping P_epsilon that keeps the delayed loop passive, N m s/rad."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


@njit(**JIT)
def pd_d_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                M, h, p, z, c, work, tau):  # fmt: skip
    """PD+d for one side; p = [Kp, Kd, Kdis, Peps] (the gains' fields), h = G_o(q)."""
    for j in range(q.size):
        tau[j] = -p[1] * de[j] - p[0] * e[j] - (p[2] + p[3]) * dq[j] + h[j]


class PDDampingController(Controller):
    """PD+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "pd_d"
    Gains: ClassVar[type] = PDDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "PD+d (Lee and Spong 2006)"
    kernel: ClassVar[Kernel] = Kernel(pd_d_torque)
