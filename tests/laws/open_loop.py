"""No channel: each arm's law applies tau = G_o(q) (zero with gravity off, or about the
vertical axis of tests/urdf/one_link.urdf), so the master is its own rigid body under the
hand: F_h = M q''_m + B q'_m. tests/test_transparency.py loads it as
``tests/laws/open_loop.py:OpenLoop`` to identify Z_t = M s + B."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleop_live.controllers import ControlInput, Controller, Kernel


@dataclass(frozen=True)
class OpenLoopGains:
    """No gains."""


class OpenLoop(Controller):
    """tau = G_o(q) on both sides: the channel is out of the loop (numpy style)."""

    name: ClassVar[str] = "open_loop"
    Gains: ClassVar[type] = OpenLoopGains
    needs: ClassVar[frozenset[str]] = frozenset({"G"})
    equation: ClassVar[str] = "tau = G_o (tests/laws/open_loop.py)"
    kernel: ClassVar[Kernel | None] = None

    def torque(self, inp: ControlInput) -> np.ndarray:
        assert inp.G is not None
        return inp.G.copy()
