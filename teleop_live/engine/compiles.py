"""The compile lifecycle of the step: which compiled steps a process holds, and which law's
step compiles in another process meanwhile (:mod:`teleop_live.engine.kernel.warm`).

A :class:`StepCompiles` is owned, not global: every :class:`~teleop_live.engine.simulation.
Simulation` takes one, by default the process's own (:func:`process_compiles`), so that a
second simulation of the same law neither checks the cache again nor starts a second compile.
A test can give a simulation a fresh one.
"""

from __future__ import annotations

import functools
from collections.abc import Hashable
from typing import Any


class StepCompiles:
    """The steps compiled or loaded here, and the compile process of each law (by spec)."""

    def __init__(self) -> None:
        self._ready: set[Hashable] = set()
        self._compilers: dict[str, Any] = {}

    def is_ready(self, kernels: Hashable) -> bool:
        """Whether this set of compiled functions was compiled or loaded here already (a
        command's repack then skips the cache check)."""
        return kernels in self._ready

    def mark_ready(self, kernels: Hashable) -> None:
        """This set of compiled functions is compiled (or loaded from the cache) here."""
        self._ready.add(kernels)

    def compiler(self, spec: str) -> Any:
        """The process compiling (or that compiled) law ``spec``'s step, or None."""
        return self._compilers.get(spec)

    def start(self, spec: str) -> Any:
        """Start compiling law ``spec``'s step in another process; the
        :class:`~teleop_live.engine.kernel.warm.Compiler`, kept for every simulation here."""
        from teleop_live.engine.kernel import warm

        compiler = self._compilers[spec] = warm.Compiler(spec)
        return compiler


@functools.cache
def process_compiles() -> StepCompiles:
    """This process's compile lifecycle, shared by every simulation that is given none."""
    return StepCompiles()
