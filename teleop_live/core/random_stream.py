"""Random numbers drawn in blocks, so the numpy path and the compiled kernel see one sequence.

:class:`RandomStream` draws the channel's random numbers in blocks so that both paths see the
same sequence without handing a numpy Generator to compiled code each step (unboxing one costs
~20 us, more than the step).
"""

from __future__ import annotations

import numpy as np

BLOCK = 1024
"""Random numbers drawn per refill, of each kind."""
DRAWS_PER_STEP = 4
"""Most uniforms one step of the channel takes without its network models: jitter and loss
per direction (a Gilbert-Elliott chain adds one per direction:
:func:`teleop_live.spec.channel.draws_per_step`)."""
NORMALS_PER_STEP = 2
"""Most normals one step takes without a normal jitter: the random walk of each direction."""


class RandomStream:
    """Uniform and normal draws from one Generator, in blocks, at indices kept in ``index``.

    ``uniform``/``normal`` (numpy path) and the kernel both read ``U[index[0]]`` and
    ``Z[index[1]]`` and advance the index. :meth:`refill_if_low`, called at the start of
    every step by both paths, draws new blocks when fewer than a step's worth are left; so
    the sequence depends only on the seed and the draws made, not on the path.
    """

    def __init__(
        self, seed: int, U: np.ndarray | None = None, Z: np.ndarray | None = None,
        index: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        self.U = np.zeros(BLOCK) if U is None else U
        self.Z = np.zeros(BLOCK) if Z is None else Z
        self.index = np.zeros(2, dtype=np.int64) if index is None else index
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._refill()

    def _refill(self) -> None:
        self.U[:] = self.rng.random(self.U.size)
        self.Z[:] = self.rng.standard_normal(self.Z.size)
        self.index[:] = 0

    def refill_if_low(
        self, uniforms: int = DRAWS_PER_STEP, normals: int = NORMALS_PER_STEP
    ) -> None:
        """Refill unless a step of at most ``uniforms`` uniforms and ``normals`` normals is
        left (the channel's own counts: they decide where the sequence is refilled)."""
        if self.index[0] > self.U.size - uniforms or self.index[1] > self.Z.size - normals:
            self._refill()

    def uniform(self) -> float:
        i = int(self.index[0])
        self.index[0] = i + 1
        return float(self.U[i])

    def normal(self) -> float:
        i = int(self.index[1])
        self.index[1] = i + 1
        return float(self.Z[i])
