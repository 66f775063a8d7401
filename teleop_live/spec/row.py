"""The flat sample row the loop records each step, by name: shared by the engine and the writers.

One row is ``t, Ts, Tm`` then, per block, the master's then the slave's n values (see
:data:`BLOCKS`), then the recovery flags. :class:`~teleop_live.engine.simulation.Simulation` fills
it (both backends, and the compiled kernel writes the same layout); the recorders
(:mod:`teleop_live.run.recordings.npz`, :mod:`teleop_live.run.recordings.mcap`) slice it by name.
Kept apart from the simulation so that a writer (and the dashboard) can use it without pinocchio.
"""

from __future__ import annotations

SIDES = ("master", "slave")

#: Blocks of the flat sample row: (master name, slave name) pairs of n values, or scalars.
BLOCKS: tuple[tuple[str, ...], ...] = (
    ("t",), ("Ts",), ("Tm",),
    ("qm", "qs"), ("dqm", "dqs"), ("ddqm", "ddqs"),
    ("em", "es"), ("dem", "des"),
    ("kam", "kas"), ("kbm", "kbs"),
    ("xim", "xis"), ("taum", "taus"), ("fh", "fe"),
    ("qs_delayed", "qm_delayed"),
    ("recm",), ("recs",),
)  # fmt: skip
#: The recording's arrays, in docs/recordings.md's order (recm, recs: 1 while recovering).
RECORDED = (
    "t", "qm", "dqm", "ddqm", "qs", "dqs", "ddqs", "em", "es", "dem", "des",
    "kam", "kbm", "kas", "kbs", "xim", "xis", "taum", "taus", "fh", "fe", "Tm", "Ts",
    "recm", "recs",
)  # fmt: skip


SCALARS = ("t", "Tm", "Ts", "recm", "recs")
"""Recorded arrays with one value per sample (the others have one per joint)."""


def sample_layout(n: int) -> dict[str, slice]:
    """Name -> slice of the flat sample row for an arm with n joints."""
    layout: dict[str, slice] = {}
    i = 0
    for block in BLOCKS:
        width = 1 if len(block) == 1 else n
        for name in block:
            layout[name] = slice(i, i + width)
            i += width
    return layout


def row_width(n: int) -> int:
    """Length of the flat sample row for an arm with n joints."""
    return max(sl.stop for sl in sample_layout(n).values())
