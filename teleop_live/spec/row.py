"""The flat sample row the loop records each step, by name: shared by the engine and the writers.

One row is ``t, Ts, Tm`` then, per block, the master's then the slave's n values (see
:data:`BLOCKS`), then the recovery flags. :class:`~teleop_live.engine.simulation.Simulation` fills
it (both backends, and the compiled kernel writes the same layout); the recorders
(:mod:`teleop_live.run.recordings.npz`, :mod:`teleop_live.run.recordings.mcap`) slice it by name.
Kept apart from the simulation so that a writer (and the dashboard) can use it without pinocchio.
"""

from __future__ import annotations

import numpy as np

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

#: A law with ports adds these blocks after :data:`BLOCKS`, (master name, slave name) pairs:
#: the payload each side sent (its law's payload floats), the payload each side received as
#: delivered, the force each side's sensor read in joint space (n) and at the end effector (3).
PORT_BLOCKS: tuple[tuple[str, str], ...] = (
    ("paym", "pays"), ("pays_delayed", "paym_delayed"),
    ("fh_sensed", "fe_sensed"), ("fh_ee_sensed", "fe_ee_sensed"),
)  # fmt: skip
PORT_RECORDED = (
    "paym", "pays", "paym_delayed", "pays_delayed",
    "fh_sensed", "fe_sensed", "fh_ee_sensed", "fe_ee_sensed",
)  # fmt: skip
"""The recording's arrays of a law with ports, after :data:`RECORDED` (docs/recordings.md)."""


def sample_layout(n: int, payload: int = 0, ports: bool = False) -> dict[str, slice]:
    """Name -> slice of the flat sample row for an arm with n joints (and, for a law with
    ports sending ``payload`` floats a step, the :data:`PORT_BLOCKS` after the others)."""
    layout: dict[str, slice] = {}
    i = 0
    for block in BLOCKS:
        width = 1 if len(block) == 1 else n
        for name in block:
            layout[name] = slice(i, i + width)
            i += width
    if ports:
        for block, width in zip(PORT_BLOCKS, (payload, payload, n, 3), strict=True):
            for name in block:
                layout[name] = slice(i, i + width)
                i += width
    return layout


def row_width(n: int, payload: int = 0, ports: bool = False) -> int:
    """Length of the flat sample row for an arm with n joints (and a law's ports)."""
    return max(sl.stop for sl in sample_layout(n, payload, ports).values())


def layout_of(n: int, width: int) -> dict[str, slice]:
    """The layout of a row of ``width`` values for n joints: :data:`BLOCKS`, and the port
    blocks of the payload the width leaves room for (ValueError if it fits none)."""
    base = row_width(n)
    if width == base:
        return sample_layout(n)
    payload, rest = divmod(width - base - 2 * (n + 3), 4)
    if payload < 0 or rest:
        raise ValueError(f"a row of {width} values is no layout of {n} joints")
    return sample_layout(n, payload, True)


def fit(row, width: int):
    """``row`` as ``width`` values: cut, or padded with zeros. A recording keeps the layout of
    its first row; after a live switch to a law with other ports the base blocks stay right,
    the port blocks of the first law are zero (a law without ports) or the new law's are cut."""
    if row.size >= width:
        return row[:width]
    out = np.zeros(width)
    out[: row.size] = row
    return out


def recorded(layout: dict[str, slice]) -> tuple[str, ...]:
    """The recording's arrays a row of ``layout`` holds: :data:`RECORDED`, then the port
    arrays when there are ports."""
    return RECORDED + PORT_RECORDED if "paym" in layout else RECORDED
