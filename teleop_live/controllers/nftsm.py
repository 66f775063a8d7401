"""The comparison controller (38): NFTSM with the RBF network, no constraint.

The same surface on the raw error (xi := e, k := 1, no barrier):

    s   = e' + a1 sig(e)^g1 + a2 beta(e)
    tau = M_o [ q''_other(t - T) - lambda'(e) e' - K1 s - K2 sig(s)^rho ] + C_o q' + G_o
          - W_hat^T phi(X) - (psi_hat / (2 delta1)) w,      w = M_o^-1 s          (38)

with the adaptation (20). It takes the proposed law's gains (the paper compares them with
equal gains).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from teleop_live.controllers.base import ControlInput
from teleop_live.controllers.proposed import NetworkLaw, SlidingGains
from teleop_live.numerics import matvec, solve_sides
from teleop_live.surface import dlam, lam, sig


class NftsmController(NetworkLaw):
    """Unconstrained NFTSM with the adaptive RBF network, (38)."""

    name: ClassVar[str] = "nftsm"
    equation: ClassVar[str] = "(38)"

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: SlidingGains = self.gains
        assert inp.M is not None and inp.h is not None
        e, de = inp.e, inp.de
        s = de + lam(e, g.a1, g.a2, g.g1, g.g2, g.mu)
        v = -dlam(e, g.a1, g.a2, g.g1, g.g2, g.mu) * de - g.K1 * s - g.K2 * sig(s, g.rho)
        w = solve_sides(inp.M, s)
        phi = self.nn.features(inp)
        tau = matvec(inp.M, inp.ddq_d + v) + inp.h + self.nn.torque(phi, w)
        self.nn.adapt(phi, w, self.dt)
        return tau
