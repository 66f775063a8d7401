"""PI+d: proportional-integral coupling plus damping injection, a law teleop-live does not ship.

    sigma' = e - leak sigma                                   (a leaky integral of e)
    tau    = -Kp e - Ki sigma - B q' + G_o(q)

on each side, with e = q - q_other(t - T) the synchronization error the loop hands every law.
The integral removes the steady error a constant load leaves under P+d (a payload, an
uncompensated friction, a model error in G_o); the leak bounds the integral's memory (1/leak
seconds) so that a long excursion does not wind it up. B injects the damping that keeps the
delayed loop passive, as in P+d.

This one file is the whole law: run it with
``teleop-live run paper_sim --controller path/to/pi_damping.py:PIDamping`` (docs/controllers.md
walks through it). :class:`PIDampingNumpy` is the same law in plain numpy, to compare the two
styles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers import ControlInput, Controller, Kernel
from teleop_live.params import check_params, param


@dataclass(frozen=True)
class PIDampingGains:
    """PI+d gains."""

    Kp: float = param(10.0, gt=0.0, unit="N m/rad")
    """Proportional coupling Kp, N m/rad."""
    Ki: float = param(5.0, ge=0.0, unit="N m/(rad s)")
    """Integral coupling Ki, N m/(rad s)."""
    B: float = param(8.0, gt=0.0, unit="N m s/rad")
    """Damping injection B, N m s/rad."""
    leak: float = param(0.5, ge=0.0, unit="1/s")
    """Leak of the integral, 1/s (0: a pure integral)."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


# p, the law's parameters on one side: Controller.params() packs the gains' fields in the
# order they are declared above.
KP, KI, B, LEAK = range(4)


@njit(cache=True, nogil=True)
def pi_d_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                M, h, p, z, c, work, tau):  # fmt: skip
    """PI+d on one side. z[j] is sigma_j (the state: kept between steps); h is G_o(q)."""
    for j in range(q.size):
        z[j] += dt * (e[j] - p[LEAK] * z[j])  # explicit Euler of sigma'
        tau[j] = -p[KP] * e[j] - p[KI] * z[j] - p[B] * dq[j] + h[j]


class PIDamping(Controller):
    """PI+d with gravity compensation from the nominal model (compiled: runs in the step)."""

    name: ClassVar[str] = "pi_d"
    Gains: ClassVar[type] = PIDampingGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "PI+d (docs/examples/pi_damping.py)"
    kernel: ClassVar[Kernel] = Kernel(pi_d_torque)

    def state_size(self) -> int:
        return self.n  # sigma, one per joint

    def state(self) -> dict[str, np.ndarray]:
        return {"sigma": self.z[:, : self.n].copy()}


class PIDampingNumpy(PIDamping):
    """The same law in plain numpy: runs in Python between the step's halves."""

    name: ClassVar[str] = "pi_d_numpy"
    kernel: ClassVar[Kernel | None] = None

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: PIDampingGains = self.gains
        sigma = self.z[:, : self.n]
        sigma += self.dt * (inp.e - g.leak * sigma)
        assert inp.G is not None
        return -g.Kp * inp.e - g.Ki * sigma - g.B * inp.dq + inp.G
