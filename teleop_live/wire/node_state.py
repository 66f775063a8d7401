"""The messages of a split deployment: a node's own-side state, and the merged view.

Each node publishes the fields of its own side of the state message (schema v1, docs/zenoh.md) on
``<prefix>/node/<side>/state`` as a ``node_state`` message; the master node publishes the
merged ``<prefix>/state``: its own fields, the slave's from the slave's latest node state,
the loop figures (``t``, ``rtf``, ``lag``...) of the master, and ``link`` per side. So a
dashboard, or any client of ``<prefix>/state``, works unchanged against a split deployment.

Pure functions of dicts (no Zenoh, no simulation): :func:`own_fields` and :func:`merge`. The two
nodes' recordings are joined by :func:`teleop_live.run.recordings.split.merge_recordings`.
"""

from __future__ import annotations

from typing import Any

#: State fields that belong to one side, "m" or "s": its arm, its errors and envelope, what it
#: receives (the other arm delayed, and the delay it sees), its forces and figures.
SIDE_FIELDS: dict[str, tuple[str, ...]] = {
    "m": (
        "qm", "dqm", "qs_delayed", "em", "kam", "kbm", "xim", "taum", "fh", "Ts", "Ts_set",
        "xi_norm_m", "fh_norm", "po_m", "ee_m", "fh_cart",
    ),
    "s": (
        "qs", "dqs", "qm_delayed", "es", "kas", "kbs", "xis", "taus", "fe", "Tm", "Tm_set",
        "xi_norm_s", "fe_norm", "po_s", "ee_s", "fe_cart",
    ),
}  # fmt: skip
#: Per-side counters, each a {"m": ..., "s": ...} object in the state message.
SIDE_COUNTERS = ("violations", "barrier_clamps", "recoveries", "recovering")
#: Fields of the loop, taken from the node that publishes.
LOOP_FIELDS = (
    "seq", "t", "rtf", "lag", "speed", "paused", "controller", "deadline_misses",
)  # fmt: skip


def own_fields(state: dict[str, Any], side: str) -> dict[str, Any]:
    """The fields of ``side`` ("m" or "s") and of the loop, from a full state message."""
    out = {name: state[name] for name in LOOP_FIELDS if name in state}
    for name in SIDE_FIELDS[side]:
        out[name] = state[name]
    for name in SIDE_COUNTERS:
        out[name] = {side: state[name][side]}
    return out


def merge(master: dict[str, Any], slave: dict[str, Any] | None) -> dict[str, Any]:
    """The merged state: ``master`` (a full state message built by the master node) with the
    slave's own fields taken from ``slave`` (its latest node state, or None: kept as is)."""
    out = dict(master)
    if slave is None:
        return out
    for name in SIDE_FIELDS["s"]:
        if name in slave:
            out[name] = slave[name]
    for name in SIDE_COUNTERS:
        counts = dict(out[name])
        if name in slave and "s" in slave[name]:
            counts["s"] = slave[name]["s"]
        out[name] = counts
    return out
