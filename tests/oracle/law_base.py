"""The numpy reference of teleop_live/controllers/base.py.

The controller interface shared by every law, and the inputs the loop hands it, in numpy over
both sides at once: the independent version the compiled code is held equal to. The derivation
is documented there.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from teleop_live.controllers.base import ControlInput


class Controller(ABC):
    """A bilateral teleoperation law for both sides.

    Subclasses set ``name``, ``Gains`` (a frozen, validated dataclass) and ``needs`` (which
    nominal-model terms of 'M', 'h', 'G' the loop must compute), and implement :meth:`torque`.
    Stateful laws (adaptation) integrate their state inside :meth:`torque` with step ``dt``.

    Options every law accepts (and may ignore): ``safe`` asks for the discrete-time-safe form
    of a barrier law (:mod:`teleop_live.maths.barrier`); ``inertia`` is the smallest eigenvalue of
    each arm's nominal M_o at its initial pose, (2,), for laws whose constants scale with it.
    A law that uses the envelope's barrier sets ``uses_barrier`` and implements
    :meth:`barrier_floor`; only such a law gets the envelope recovery of
    :mod:`teleop_live.maths.recovery`.
    """

    name: ClassVar[str]
    Gains: ClassVar[type]
    needs: ClassVar[frozenset[str]] = frozenset()
    equation: ClassVar[str] = ""
    uses_barrier: ClassVar[bool] = False

    def __init__(
        self,
        gains: Any,
        n: int,
        dt: float,
        *,
        safe: bool = False,
        inertia: np.ndarray | None = None,
    ) -> None:
        if not isinstance(gains, self.Gains):
            raise TypeError(f"{self.name} takes {self.Gains.__name__}, got {type(gains).__name__}")
        self.gains = gains
        self.n = n
        self.dt = dt
        self.safe = safe
        self.inertia = inertia
        self.barrier_clamps = np.zeros(2, dtype=np.int64)
        """Steps at which the law departed from its equation at the barrier, per side: D <= 0
        clamped (paper form) or D below the sampled loop's floor (safe form)."""
        self.robust_capped = np.zeros(2, dtype=np.int64)
        """Steps at which the safe form capped the adaptive robust gain, per side."""
        self.reset()

    def reset(self) -> None:
        """Forget adaptive state (called on construction and on simulation reset)."""
        self.barrier_clamps[:] = 0
        self.robust_capped[:] = 0

    def bind_state(self, floats: dict[str, np.ndarray], ints: dict[str, np.ndarray]) -> None:
        """Keep the law's state in the loop's state arrays (views, teleop_live/core/blocks.py), so
        the compiled step and the numpy path share it; the state starts fresh."""
        self.barrier_clamps = ints["barrier_clamps"]
        self.robust_capped = ints["robust_capped"]
        self.reset()

    def set_gains(self, gains: Any) -> bool:
        """Take new gains, keeping the adaptive state; False if the law must be rebuilt
        instead (e.g. the network changed size)."""
        self.gains = gains
        return True

    def barrier_floor(self, inp: ControlInput) -> np.ndarray:
        """The smallest barrier margin D the sampled loop integrates the law at, (2,)."""
        raise NotImplementedError(f"{self.name} has no barrier")

    @abstractmethod
    def torque(self, inp: ControlInput) -> np.ndarray:
        """Control torques tau, (2, n), N m."""

    def state(self) -> dict[str, np.ndarray]:
        """Adaptive state for display and checkpoints (empty for static laws)."""
        return {}
