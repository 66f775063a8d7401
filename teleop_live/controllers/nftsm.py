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

from numba import njit

from teleop_live.controllers.base import Kernel
from teleop_live.controllers.proposed import (
    A1,
    A2,
    DELTA1,
    G1,
    G2,
    K1,
    K2,
    MU,
    NEURONS,
    RHO,
    NetworkLaw,
    _scratch,
    network_step,
)  # fmt: skip
from teleop_live.core.jit import JIT
from teleop_live.maths.linalg import solve
from teleop_live.maths.surface import sig, surface


@njit(**JIT)
def nftsm_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                 M, h, p, z, c, work, tau):  # fmt: skip
    """(38) for one side."""
    n = q.size
    N = int(p[NEURONS])
    s, dl, v, w, _, _, _, _, _, mat = _scratch(work, n, N)
    surface(e, de, p[A1], p[A2], p[G1], p[G2], p[MU], s, dl)  # (12) on the raw error
    for j in range(n):
        v[j] = -dl[j] * de[j] - p[K1] * s[j] - p[K2] * sig(s[j], p[RHO])
    solve(M, s, w, mat)  # w = M_o^-1 s
    coef = z[N * n] / (2.0 * p[DELTA1])
    network_step(dt, q, dq, ddq, ddq_d, M, h, p, z, work, v, w, coef, False, tau)


class NftsmController(NetworkLaw):
    """Unconstrained NFTSM with the adaptive RBF network, (38)."""

    name: ClassVar[str] = "nftsm"
    equation: ClassVar[str] = "(38)"
    kernel: ClassVar[Kernel] = Kernel(nftsm_torque)
    gains_from: ClassVar[str | None] = "proposed"
