"""The flat sample row the loop records each step, by name: shared by the engine and the writers.

One row is ``t, Ts, Tm`` then, per block, the master's then the slave's n values (see
:data:`BLOCKS`). :class:`~teleop_live.sim.Simulation` fills it; the recorders
(:mod:`teleop_live.recording`, :mod:`teleop_live.mcap_recording`) slice it by name. Kept apart
from the simulation so that a writer (and the dashboard) can use it without pinocchio.
"""

from __future__ import annotations

#: Blocks of the flat sample row: (master name, slave name) pairs of n values, or scalars.
BLOCKS: tuple[tuple[str, ...], ...] = (
    ("t",), ("Ts",), ("Tm",),
    ("qm", "qs"), ("dqm", "dqs"), ("ddqm", "ddqs"),
    ("em", "es"), ("dem", "des"),
    ("kam", "kas"), ("kbm", "kbs"),
    ("xim", "xis"), ("taum", "taus"), ("fh", "fe"),
    ("qs_delayed", "qm_delayed"),
)  # fmt: skip
#: The recording's arrays, in product.md's order.
RECORDED = (
    "t", "qm", "dqm", "ddqm", "qs", "dqs", "ddqs", "em", "es", "dem", "des",
    "kam", "kbm", "kas", "kbs", "xim", "xis", "taum", "taus", "fh", "fe", "Tm", "Ts",
)  # fmt: skip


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
