"""The numpy reference of teleop_live/controllers/pd_damping.py.

PD+d: delayed PD coupling plus dissipation (Lee and Spong, IEEE T-RO 2006), in numpy over both
sides at once: the independent version the compiled code is held equal to. The derivation is
documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.pd_damping import PDDampingGains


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
