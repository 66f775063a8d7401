"""The numpy reference of teleop_live/controllers/wave.py.

Wave variables in joint space with the energy-limited position correction (Niemeyer and
Slotine 1991, 2004), in numpy over both sides at once: the independent version the compiled
code is held equal to. The derivation is documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.wave import WaveGains


class WaveController(Controller):
    """Wave variables with gravity compensation; ``per_joint`` (b_1..b_n, lambda) as in force."""

    name: ClassVar[str] = "wave"
    Gains: ClassVar[type] = WaveGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    ports: ClassVar[bool] = True
    per_joint: np.ndarray

    def reset(self) -> None:
        super().reset()
        self.filtered = np.zeros((2, self.n))
        """The wave each side received, low-passed."""

    def torque(self, inp: ControlInput) -> np.ndarray:
        n = inp.q.shape[1]
        b, lam, a = self.per_joint[:n], self.per_joint[n], self.per_joint[n + 1]
        r = np.sqrt(2.0 * b)
        assert inp.G is not None and inp.recv is not None and inp.send is not None
        self.filtered += a * (inp.recv - self.filtered)
        tau = np.zeros_like(inp.q)
        v_m = self.filtered[0]  # the master: the slave's wave v as delivered, filtered
        F_m = b * inp.dq[0] - r * v_m
        inp.send[0] = r * inp.dq[0] - v_m
        tau[0] = -F_m + inp.G[0]
        u_s = self.filtered[1]  # the slave: the master's wave u, corrected towards q_m(t - T_m)
        u_c = u_s + np.sqrt(b / 2.0) * lam * (inp.q_d[1] - inp.q[1])
        u_c = np.where(np.abs(u_c) > np.abs(u_s), np.sign(u_c) * np.abs(u_s), u_c)
        F_s = r * u_c - b * inp.dq[1]
        inp.send[1] = r * inp.dq[1] - u_c
        tau[1] = F_s + inp.G[1]
        return tau
