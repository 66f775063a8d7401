"""One arm of a split deployment: the half of the loop one node runs (teleop_live/nodes/node.py).

The other arm is neither integrated nor controlled here. The channel delivers only the
direction into this side, from samples that arrive over the network (:meth:`ArmSimulation.
receive`, capped at the newest one received, see :mod:`teleop_live.spec.channel`); the own
arm's sample is pushed for the node to send. The other side's half of the state stays as it
was (its law state too) and its half of the recorded row is zero. While
:meth:`~ArmSimulation.set_link_safe` is on, the own arm runs the *safe law* instead of the
controller: tau = G_o(q) - B q' (gravity compensation and the P+d damping B of the scenario's
``[gains.p_d]``): no coupling, no delayed feed-forward, no adaptation, no envelope recovery.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from teleop_live.core.errors import ConfigError
from teleop_live.engine.compiles import StepCompiles
from teleop_live.engine.simulation import Simulation
from teleop_live.engine.stepping import Kernels, side_stepper
from teleop_live.spec.row import SIDES
from teleop_live.spec.scenario import Scenario


class ArmSimulation(Simulation):
    """One arm (``side``: "master" or "slave") of the delayed loop, for a split node: the
    same state, packing and compiled step as :class:`Simulation`, its own arm stepped."""

    side: int

    def __init__(self, scenario: Scenario, side: str, compiles: StepCompiles | None = None) -> None:
        if side not in SIDES:
            raise ConfigError(f"side must be master or slave, got '{side}'")
        self.side = SIDES.index(side)
        super().__init__(scenario, compiles)

    def _bind(self, fns: Kernels) -> Callable[[], np.ndarray]:
        return side_stepper(self, fns)

    # --- the split node's API (called from the loop's thread) -------------------------------
    @property
    def incoming(self) -> int:
        """The channel direction this side receives (0: master to slave); side mode only."""
        return 1 - self.side

    def receive(self, step: int, sample: np.ndarray) -> str:
        """The other arm's sample [q, q', q'', the law's payload] (:attr:`sample_width`,) of
        step ``step``, from the network. Returns "ok" or why it was dropped
        (:meth:`teleop_live.spec.channel.Channel.receive`)."""
        sample = np.asarray(sample, dtype=float)
        if sample.shape != (self.sample_width,) or not np.isfinite(sample).all():
            return "malformed"
        return self.channel.receive(self.incoming, int(step), self.k, sample)

    @property
    def delivered(self) -> int:
        """The step index of the other arm's sample delivered at the last step (negative:
        the rest before the run)."""
        return int(self.channel.last[self.incoming])

    @property
    def newest_received(self) -> int:
        """The newest step index received from the other arm (-1: none yet)."""
        return int(self.channel.newest[self.incoming])

    @property
    def link_safe(self) -> bool:
        """Whether the safe law acts (the node's link is down)."""
        return bool(self._link_safe[0])

    def set_link_safe(self, on: bool) -> None:
        """Run the safe law (on) or the controller (off); side mode only. The law's state is
        kept, frozen, while the safe law acts."""
        self._link_safe[0] = int(bool(on))

    def restart_envelope(self) -> None:
        """The configured envelope restarts now (as an ``envelope`` command without
        changes): what a node does when its link comes back."""
        self.env_t0 = self.t
        self._reset_recovery()

    def skip_to(self, k: int) -> None:
        """Move the clock to step ``k`` without stepping (the arm holds its state): a node
        joining a running session, or one that fell too far behind the clock grid."""
        if k < self.k:
            raise ConfigError(f"cannot skip back from step {self.k} to {k}")
        self._k[0] = int(k)
