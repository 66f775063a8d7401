"""The flat sample row one step produces, and the recording's arrays, by name.

The loop (both backends), the recorder, the live state message and the kernel share this
layout; it depends on nothing else.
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
#: The recording's arrays, in product.md's order (recm, recs: 1 while a recovery is in force).
RECORDED = (
    "t", "qm", "dqm", "ddqm", "qs", "dqs", "ddqs", "em", "es", "dem", "des",
    "kam", "kbm", "kas", "kbs", "xim", "xis", "taum", "taus", "fh", "fe", "Tm", "Ts",
    "recm", "recs",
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


def row_width(n: int) -> int:
    """Length of the flat sample row for an arm with n joints."""
    return max(sl.stop for sl in sample_layout(n).values())
