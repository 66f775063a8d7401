"""A rolling window of state samples, stored as columns for the live plots."""

from __future__ import annotations

from typing import Any

import numpy as np

#: Per-joint vectors kept for the plots (from schema.STATE_VECTORS).
PLOTTED_VECTORS = ("qm", "qs", "em", "es", "kam", "kbm", "kas", "kbs", "taum", "taus", "fh")
#: Scalars kept for the plots (from schema.STATE_SCALARS).
PLOTTED_SCALARS = (
    "Tm", "Ts", "Tm_set", "Ts_set", "xi_norm_m", "xi_norm_s", "fh_norm", "fe_norm", "po_m",
    "po_s",
)  # fmt: skip
#: Flags kept for the plots, 1.0 or 0.0: ``state["recovering"][side]``.
PLOTTED_FLAGS = ("rec_m", "rec_s")


class History:
    """A ring buffer of the plotted columns of the last ``window`` seconds of state.

    Sized for state at up to ``max_rate`` Hz; a simulated time that goes back (a reset) clears it.
    """

    def __init__(self, n: int, window: float, max_rate: float = 1000.0) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self.n = n
        self.window = window
        names = ["t", *PLOTTED_SCALARS, *PLOTTED_FLAGS]
        names += [f"{v}_{j}" for v in PLOTTED_VECTORS for j in range(n)]
        self.columns: dict[str, int] = {name: i for i, name in enumerate(names)}
        self._capacity = int(window * max_rate * 1.2) + 16
        self._data = np.zeros((self._capacity, len(names)))  # (capacity, columns)
        self._start = 0  # index of the oldest row
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def clear(self) -> None:
        """Forget every sample."""
        self._start = 0
        self._count = 0

    def append(self, state: dict[str, Any]) -> None:
        """Add one state message (missing fields are stored as NaN)."""
        t = float(state["t"])
        if self._count and t < self._last_t():
            self.clear()
        row = np.full(len(self.columns), np.nan)
        row[0] = t
        for i, name in enumerate(PLOTTED_SCALARS, start=1):
            value = state.get(name)
            if isinstance(value, (int, float)):
                row[i] = value
        recovering = state.get("recovering") or {}
        for i, name in enumerate(PLOTTED_FLAGS, start=1 + len(PLOTTED_SCALARS)):
            row[i] = 1.0 if recovering.get(name[-1]) else 0.0
        base = 1 + len(PLOTTED_SCALARS) + len(PLOTTED_FLAGS)
        for k, name in enumerate(PLOTTED_VECTORS):
            vec = state.get(name)
            if isinstance(vec, list) and len(vec) == self.n:
                row[base + k * self.n : base + (k + 1) * self.n] = vec
        end = (self._start + self._count) % self._capacity
        self._data[end] = row
        if self._count < self._capacity:
            self._count += 1
        else:
            self._start = (self._start + 1) % self._capacity

    def _last_t(self) -> float:
        return float(self._data[(self._start + self._count - 1) % self._capacity, 0])

    def window_rows(self) -> np.ndarray:
        """Every row of the last ``window`` seconds, oldest first: shape (rows, columns)."""
        if not self._count:
            return np.zeros((0, len(self.columns)))
        idx = (self._start + np.arange(self._count)) % self._capacity
        rows = self._data[idx]
        return rows[rows[:, 0] >= rows[-1, 0] - self.window]

    def recent(self, max_points: int) -> np.ndarray:
        """The rows of the last ``window`` seconds, decimated to at most ``max_points``.

        Returns an array of shape (rows, columns); the newest row is always included.
        """
        rows = self.window_rows()
        if len(rows) > max_points:
            stride = int(np.ceil(len(rows) / max_points))
            keep = np.arange(len(rows) - 1, -1, -stride)[::-1]
            rows = rows[keep]
        return rows
