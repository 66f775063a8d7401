"""Named blocks in one flat array: :class:`Layout`, the offsets and shapes of each block.

The loop's persistent state lives in one float64 array ``F`` and one int64 array ``I`` so that
the numpy reference path (:mod:`teleop_live.engine.simulation`) and the compiled kernel
(:mod:`teleop_live.engine.kernel`) read and write the same memory; each object holds views of
its blocks (``sim.q`` is ``F[o:o + 2n].reshape(2, n)``) and the kernel takes the arrays and the
offsets. Nothing is copied between the two paths.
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
