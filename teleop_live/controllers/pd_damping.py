"""PD+d: delayed PD coupling plus dissipation (Lee and Spong, IEEE T-RO 2006).

    tau_m = -Kd (q_m' - q_s'(t - T_s)) - Kp (q_m - q_s(t - T_s)) - (Kdis + Peps) q_m' + G_o(q_m)

and symmetrically for the slave. Lee and Spong's passivity condition asks the extra damping
Peps to dominate the delay-induced energy of the Kd coupling; the defaults are chosen with
margin for T_m = T_s = 0.6 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleop_live.config import non_negative, positive
from teleop_live.controllers.base import ControlInput, Controller


@dataclass(frozen=True)
class PDDampingGains:
    """PD+d gains (CHOSEN)."""

    Kp: float = 10.0
    """Proportional coupling Kp, N m/rad."""
    Kd: float = 1.0
    """Velocity coupling Kd, N m s/rad."""
    Kdis: float = 4.0
    """Dissipation Kdis, N m s/rad."""
    Peps: float = 3.0
    """Extra damping P_epsilon that keeps the delayed loop passive, N m s/rad."""

    def __post_init__(self) -> None:
        positive("Kp", self.Kp)
        non_negative("Kd", self.Kd)
        non_negative("Kdis", self.Kdis)
        non_negative("Peps", self.Peps)


class PDDampingController(Controller):
    """PD+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "pd_d"
    Gains: ClassVar[type] = PDDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "PD+d (Lee and Spong 2006)"

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: PDDampingGains = self.gains
        assert inp.G is not None
        return -g.Kd * inp.de - g.Kp * inp.e - (g.Kdis + g.Peps) * inp.dq + inp.G
