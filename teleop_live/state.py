"""The loop's persistent state as named views into two flat arrays.

The numpy reference path (:mod:`teleop_live.sim` and the objects it drives) and the compiled
kernel (:mod:`teleop_live.kernel`) must read and write the same memory, so every piece of
state that outlives a step lives in one float64 array ``F`` and one int64 array ``I``; the
objects hold views of it (``sim.q`` is ``F[o:o + 2n].reshape(2, n)``) and the kernel takes
the two arrays and the offsets. Nothing is copied between the two paths.

:class:`RandomStream` draws the channel's random numbers in blocks so that both paths see
the same sequence without handing a numpy Generator to compiled code each step (unboxing one
costs ~20 us, more than the step).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


class Layout:
    """Offsets of named blocks in one flat array, in declaration order."""

    def __init__(self, blocks: Iterable[tuple[str, tuple[int, ...]]]) -> None:
        self.offsets: dict[str, int] = {}
        self.shapes: dict[str, tuple[int, ...]] = {}
        size = 0
        for name, shape in blocks:
            self.offsets[name] = size
            self.shapes[name] = shape
            size += math.prod(shape)
        self.size = size

    def views(self, array: np.ndarray) -> dict[str, np.ndarray]:
        """Each block of ``array`` by name, shaped (views: writing them writes ``array``)."""
        out = {}
        for name, start in self.offsets.items():
            shape = self.shapes[name]
            out[name] = array[start : start + math.prod(shape)].reshape(shape)
        return out

    def table(self, names: Iterable[str]) -> np.ndarray:
        """The offsets of ``names`` in that order, for the kernel (int64)."""
        return np.array([self.offsets[name] for name in names], dtype=np.int64)


BLOCK = 1024
"""Random numbers drawn per refill, of each kind."""
DRAWS_PER_STEP = 4
"""Most uniforms (and normals) one step can take: jitter and loss per direction."""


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

    def refill_if_low(self) -> None:
        if self.index[0] > self.U.size - DRAWS_PER_STEP or self.index[1] > self.Z.size - 2:
            self._refill()

    def uniform(self) -> float:
        i = int(self.index[0])
        self.index[0] = i + 1
        return float(self.U[i])

    def normal(self) -> float:
        i = int(self.index[1])
        self.index[1] = i + 1
        return float(self.Z[i])
