"""Scattering with an impedance-matched slave, a law with a payload that teleop-live does not ship.

Anderson and Spong's scattering formulation ("Bilateral control of teleoperators with time
delay", IEEE TAC 34(5), 1989) in its simplest form, per joint, with one wave impedance b and
r = sqrt(2 b); the slave is terminated by a local damper matched to b (Niemeyer and Slotine,
"Stable adaptive teleoperation", IEEE J. Oceanic Eng. 16(1), 1991). Waves cross (the payload:
n floats per side), u from the master and v from the slave:

    master:  F_m = b q'_m - r v_m    u_m = r q'_m - v_m    tau_m = -F_m + G_o(q_m)
    slave:   F_s = r u_s - b q'_s    v_s = r q'_s - u_s    tau_s =  F_s - match b q'_s + G_o(q_s)

with v_m = v_s(t - T_s) and u_s = u_m(t - T_m) as the channel delivers them (zeros before the
first delivery). At each port q'^T F = 1/2 (|u|^2 - |v|^2) exactly, so the channel stores
E = dt sum [1/2 (|u_m|^2 - |v_m|^2) - 1/2 (|u_s|^2 - |v_s|^2)] >= 0 for any constant delay.

**The match.** In steady free motion the slave's local damper carries F_s, so
q'_s = r u_s / (b + match b) and v_s = (1 - match) / (1 + match) u_s: with match = 1 the slave
reflects nothing (the line ends in its own impedance) and follows q'_s = q'_m(t - T_m); with
match = 0 (plain scattering) it returns the whole wave, which echoes between the ends every
round trip. Against a wall at rest (match = 1) v_s = -F_e / r, so the master feels
F_m = b q'_m + F_e(t - T_s): the line's damping plus the delayed contact force.

Waves carry velocity, not position: an offset, a lost sample or a gravity model error leaves
the arms apart (the shipped ``wave`` adds a correction and a filter; this law has neither).

This one file is the whole law: ``teleop-live run sandbox --controller
path/to/scatter.py:ScatterLaw`` (docs/controllers.md walks through it). :class:`ScatterLawNumpy`
is the same law in plain numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers import ControlInput, Controller, Kernel
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param


@dataclass(frozen=True)
class ScatterGains:
    """Scattering gains."""

    b: float = param(1.0, gt=0.0, unit="N m s/rad")
    """Wave impedance b, the same on every joint, N m s/rad."""
    match: float = param(1.0, ge=0.0, unit="-")
    """The slave's local damping as a multiple of b (1: matched, no reflection; 0: none)."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


# p, the law's parameters on one side, in the order the gains are declared.
B, MATCH = range(2)


@njit(**JIT)
def scatter_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                   M, h, p, z, c, work, tau, f, f_ee, x, J, recv, send):  # fmt: skip
    """The scattering transform of one side; h = G_o(q), recv the other side's wave as
    delivered, send this side's wave (module docstring)."""
    b = p[B]
    r = math.sqrt(2.0 * b)
    for j in range(q.size):
        if side == 0:  # master: v_m arrives, u_m leaves
            F = b * dq[j] - r * recv[j]
            send[j] = r * dq[j] - recv[j]
            tau[j] = -F + h[j]
        else:  # slave: u_s arrives, v_s leaves; the local damper matches the line
            F = r * recv[j] - b * dq[j]
            send[j] = r * dq[j] - recv[j]
            tau[j] = F - p[MATCH] * b * dq[j] + h[j]


class ScatterLaw(Controller):
    """Scattering with a matched slave and gravity compensation (compiled: runs in the step)."""

    name: ClassVar[str] = "scatter"
    Gains: ClassVar[type] = ScatterGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "scattering, matched slave (docs/examples/scatter.py)"
    kernel: ClassVar[Kernel] = Kernel(scatter_torque)
    ports: ClassVar[bool] = True

    @classmethod
    def payload(cls, n: int) -> int:
        return n  # one wave per joint: u from the master, v from the slave


class ScatterLawNumpy(ScatterLaw):
    """The same law in plain numpy: runs in Python between the step's halves."""

    name: ClassVar[str] = "scatter_numpy"
    kernel: ClassVar[Kernel | None] = None

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: ScatterGains = self.gains
        assert inp.recv is not None and inp.send is not None and inp.G is not None
        b, r = g.b, math.sqrt(2.0 * g.b)
        (dq_m, dq_s), (v_m, u_s) = inp.dq, inp.recv  # (n,) each
        F_m = b * dq_m - r * v_m
        F_s = r * u_s - b * dq_s
        inp.send[0] = r * dq_m - v_m  # u_m
        inp.send[1] = r * dq_s - u_s  # v_s
        return np.stack([-F_m + inp.G[0], F_s - g.match * b * dq_s + inp.G[1]])
