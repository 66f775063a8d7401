"""The numpy reference of teleop_live/controllers/p_damping.py.

P+d: proportional coupling plus damping injection (Nuno, Basanez, Ortega, Automatica 2011), in
numpy over both sides at once: the independent version the compiled code is held equal to. The
derivation is documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.p_damping import PDampingGains


class PDampingController(Controller):
    """P+d with gravity compensation from the nominal model."""

    name: ClassVar[str] = "p_d"
    Gains: ClassVar[type] = PDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "P+d (Nuno et al. 2011)"

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: PDampingGains = self.gains
        assert inp.G is not None
        return -g.Kp * inp.e - g.B * inp.dq + inp.G
