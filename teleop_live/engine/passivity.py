"""The passivity observer at each port of the teleoperator (Hannaford and Ryu, IEEE TRA 18(1),
2002): the energy that has flowed in at the master's port and at the slave's since t = 0.

    PO_m(t) =  sum_k dt F_h(t_k) . q'_m(t_k)     the energy the hand put into the master, J
    PO_s(t) = -sum_k dt F_e(t_k) . q'_s(t_k)     the energy the environment put into the slave, J

one term per step, from the row the step records: ``fh``, ``dqm``, ``fe``, ``dqs``. F_e is the
torque the slave applies to its environment (the row's ``fe``; the slave's dynamics take
tau_s - F_e, so -F_e . q'_s is the power the environment gives the slave). The teleoperator
(both arms, their controllers and the channel) can be passive over [0, t] only if
PO_m + PO_s >= -E(0), E(0) the energy it held at the start (its arms' kinetic energy; 0 from
rest): a sum that falls below is energy the loop made itself, the mark of a delay-induced
instability.

Computed here, by the live loop (:meth:`~teleop_live.live.server.SimServer._steps` calls
:meth:`PassivityObserver.observe` after each step), and zeroed by the simulation's reset; a
split deployment's node observes its own port (the other half of its row is zero). A
recording gives the same sums with :func:`port_energy`. The state message carries them as
``po_m``, ``po_s``.
"""

from __future__ import annotations

import numpy as np


def port_energy(force: np.ndarray, velocity: np.ndarray, dt: float) -> np.ndarray:
    """The energy in at a port after each sample, J: ``cumsum(dt * force . velocity)``;
    ``force``, ``velocity`` (samples, n), N m and rad/s. PO_s is ``-port_energy(fe, dqs, dt)``."""
    force, velocity = np.asarray(force, dtype=float), np.asarray(velocity, dtype=float)
    assert force.shape == velocity.shape and force.ndim == 2, (force.shape, velocity.shape)
    return np.cumsum(dt * np.einsum("kj,kj->k", force, velocity))  # (samples,)


class PassivityObserver:
    """PO_m and PO_s of one simulation, summed from its row (views of it: nothing is copied).

    ``row`` is the simulation's flat sample row, ``layout`` its name -> slice map; the base
    blocks it reads (``fh dqm fe dqs``) keep their place whatever the law, so the views hold
    for the simulation's life.
    """

    def __init__(self, row: np.ndarray, layout: dict[str, slice], dt: float) -> None:
        self.dt = float(dt)
        self._fh, self._dqm = row[layout["fh"]], row[layout["dqm"]]
        self._fe, self._dqs = row[layout["fe"]], row[layout["dqs"]]
        self.po_m = 0.0
        """The energy the hand has put into the master, J."""
        self.po_s = 0.0
        """The energy the environment has put into the slave, J."""

    def observe(self) -> None:
        """Add the last step's terms (the live loop calls it after each step: 1.3 us, beside
        a step of 20-30 us on the wall presets)."""
        dt = self.dt
        self.po_m += dt * float(self._fh.dot(self._dqm))
        self.po_s -= dt * float(self._fe.dot(self._dqs))

    def reset(self) -> None:
        """Back to zero (the simulation's reset)."""
        self.po_m = 0.0
        self.po_s = 0.0
