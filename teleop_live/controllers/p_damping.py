"""P+d: proportional coupling plus damping injection (Nuno, Basanez, Ortega, Automatica 2011).

    tau_m = -Kp (q_m - q_s(t - T_s)) - B q_m' + G_o(q_m), and symmetrically for the slave.

Nuno et al. show the delayed loop is stable for constant delays when
4 B_m B_s > (T_m^2 + T_s^2) Kp_m Kp_s; the defaults satisfy it up to T_m = T_s = 1.1 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

from teleop_live.controllers.base import Controller, Kernel
from teleop_live.jit import JIT
from teleop_live.params import check_params, param


@dataclass(frozen=True)
class PDampingGains:
    """P+d gains (CHOSEN)."""

    Kp: float = param(10.0, gt=0.0, unit="N m/rad")
    """Proportional coupling Kp, N m/rad."""
    B: float = param(8.0, gt=0.0, unit="N m s/rad")
    """Damping injection B, N m s/rad."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


@njit(**JIT)
def p_d_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
               M, h, p, z, c, work, tau):  # fmt: skip
    """P+d for one side; p = [Kp, B] (the gains' fields), h = G_o(q)."""
    for j in range(q.size):
        tau[j] = -p[0] * e[j] - p[1] * dq[j] + h[j]


class PDampingController(Controller):
    """P+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "p_d"
    Gains: ClassVar[type] = PDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "P+d (Nuno et al. 2011)"
    kernel: ClassVar[Kernel] = Kernel(p_d_torque)
