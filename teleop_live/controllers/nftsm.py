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

from teleop_live.controllers.base import ControlInput, Controller
from teleop_live.controllers.proposed import AdaptiveNN, SlidingGains
from teleop_live.numerics import matvec, solve_sides
from teleop_live.surface import dlam, lam, sig


class NftsmController(Controller):
    """Unconstrained NFTSM with the adaptive RBF network, (38)."""

    name: ClassVar[str] = "nftsm"
    Gains: ClassVar[type] = SlidingGains
    needs: ClassVar[frozenset[str]] = frozenset({"M", "h"})
    equation: ClassVar[str] = "(38)"

    def __init__(
        self,
        gains: SlidingGains,
        n: int,
        dt: float,
        *,
        safe: bool = False,
        inertia: np.ndarray | None = None,
    ) -> None:
        self.nn = AdaptiveNN(gains, n, inertia)
        super().__init__(gains, n, dt, safe=safe, inertia=inertia)

    def reset(self) -> None:
        super().reset()
        self.nn.reset()

    def bind_state(self, floats: dict[str, np.ndarray], ints: dict[str, np.ndarray]) -> None:
        self.nn.bind(floats["W_hat"], floats["psi"])
        super().bind_state(floats, ints)

    def set_gains(self, gains: SlidingGains) -> bool:
        if gains.neurons != self.gains.neurons:
            return False
        self.gains = gains
        self.nn.set_gains(gains)
        return True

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

    def state(self) -> dict[str, np.ndarray]:
        return {"W_hat": self.nn.W.copy(), "psi_hat": self.nn.psi.copy()}
