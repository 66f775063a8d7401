"""The numpy reference of teleop_live/controllers/four_channel.py.

Lawrence's 4-channel architecture with local force feedback (Lawrence 1993; Hashtrudi-Zaad
and Salcudean 2001), in numpy over both sides at once: the independent version the compiled
code is held equal to. The derivation is documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.four_channel import FourChannelGains


class FourChannelController(Controller):
    """4-channel; ``per_joint`` (Kp.., Kd.., B.., C5, C6, a) as in force."""

    name: ClassVar[str] = "four_channel"
    Gains: ClassVar[type] = FourChannelGains
    needs: ClassVar[frozenset[str]] = frozenset({"M", "h"})
    ports: ClassVar[bool] = True
    per_joint: np.ndarray

    def torque(self, inp: ControlInput) -> np.ndarray:
        n = inp.q.shape[1]
        g = self.per_joint
        Kp, Kd, B = g[:n], g[n : 2 * n], g[2 * n : 3 * n]
        C5, C6, a = g[3 * n], g[3 * n + 1], g[3 * n + 2]
        assert inp.M is not None and inp.h is not None and inp.f is not None
        assert inp.recv is not None and inp.send is not None
        Z = np.einsum("sij,sj->si", inp.M, inp.ddq_d)  # M_o q''_other(t - T), each arm's own M
        local = Kd * (inp.dq_d - inp.dq) + Kp * (inp.q_d - inp.q) - B * inp.dq  # Cm, Cs
        F_h, F_e = inp.f[0], inp.f[1]
        F_e_d, F_h_d = inp.recv[0], inp.recv[1]
        C2, C3 = 1.0 + C6, 1.0 + C5  # the transparency conditions
        force = np.stack([-C2 * F_e_d + C6 * F_h, C3 * F_h_d - C5 * F_e])
        inp.send[:] = inp.f
        return a * Z + local + force + inp.h
