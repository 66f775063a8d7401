"""The numpy reference of teleop_live/controllers/tdpa.py.

The time-domain passivity approach in joint space (Hannaford and Ryu 2002; Ryu, Kwon and
Hannaford 2004; Artigas et al. 2011): the PD coupling computed at the slave, its force displayed
at the master, a passivity observer and controller at each port, in numpy over both sides at
once: the independent version the compiled code is held equal to. The derivation is
documented there. The law's state is ``z`` (2, 6), in the order of the shipped law's ``STATE``
(E_in, E_out, W, alpha, E_0, started), for a test to compare with its ``Controller.z``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.law_base import ControlInput, Controller
from teleop_live.controllers.tdpa import TdpaGains


class TdpaController(Controller):
    """TDPA with gravity compensation; ``per_joint`` (Kp_1..Kp_n, Kd_1..Kd_n, pc) as in force."""

    name: ClassVar[str] = "tdpa"
    Gains: ClassVar[type] = TdpaGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    ports: ClassVar[bool] = True
    per_joint: np.ndarray

    def reset(self) -> None:
        super().reset()
        self.z = np.zeros((2, 6))
        """Per side: E_in, E_out, W, alpha, E_0, started (the shipped law's order)."""

    def torque(self, inp: ControlInput) -> np.ndarray:
        n = inp.q.shape[1]
        Kp, Kd, pc = self.per_joint[:n], self.per_joint[n : 2 * n], self.per_joint[2 * n]
        assert inp.G is not None and inp.recv is not None and inp.send is not None
        z, dt, v = self.z, self.dt, inp.dq
        if z[1, 5] == 0.0:  # E_0: the coupling spring's storage at the slave when the law starts
            z[1, 4] = np.sum(0.5 * Kp * (inp.q_d[1] - inp.q[1]) ** 2)
        F = np.empty_like(inp.q)  # the force the network puts on each arm
        F_s = Kp * (inp.q_d[1] - inp.q[1]) + Kd * (inp.dq_d[1] - inp.dq[1])
        F[1] = F_s
        F[0] = -inp.recv[0, :n]  # the slave's F_s as delivered
        z[:, 5] = 1.0
        P = -np.sum(F * v, axis=1)  # (2,): the power into the network at each port
        remote = inp.recv[:, n] + z[:, 4]  # the other port's E_in as delivered, and E_0
        W = remote - (z[:, 1] - P * dt)  # the observer, were the output let through
        v2 = np.sum(v * v, axis=1)
        act = (P < 0.0) & (W < 0.0) & (pc > 0.0) & (v2 > 0.0)
        alpha = np.where(act, pc * np.minimum(-W, -P * dt) / np.where(act, dt * v2, 1.0), 0.0)
        F = F - alpha[:, None] * v
        P = np.where(act, -np.sum(F * v, axis=1), P)  # counted with the corrected force
        z[:, 0] += dt * np.maximum(P, 0.0)
        z[:, 1] += dt * np.where(P < 0.0, -P, 0.0)
        z[:, 2] = remote - z[:, 1]
        z[:, 3] = alpha
        inp.send[0, :n] = 0.0
        inp.send[1, :n] = F_s
        inp.send[:, n] = z[:, 0]
        return F + inp.G
