"""Live uPlot charts: e_j(t) inside [-k_a, k_b] per side and joint, ||xi|| against 1, torques,
delays; violations and recoveries marked on them.

Charts, top to bottom (the first ones are in the first view): ||xi|| of both sides against 1,
the master's e_j for each joint, the slave's (the plot panel's first tab); the torques and the
delays (its second tab). The band drawn is the one
in force (the state's ``kam kbm kas kbs``: re-seeded while a recovery lasts). Marks, drawn as
uPlot bands (fills between two series, so nothing needs a gap in the data):

- **outside** (red): the area between e_j and the bound it crossed is shaded, and a red strip
  runs along the top of the chart for as long as it is out (||xi|| >= 1 likewise);
- **recovering** (orange): a strip under it while that side's envelope recovery is in force.

The window is decimated to ``max_points`` per series, newest sample kept; a mark survives the
decimation (a point drawn is marked if any sample it stands for is, at the extreme reached),
so a one-sample excursion still shows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
from viser import uplot

from teleop_live.dashboard.history import History

MASTER_COLOR = "#2f6fd6"
SLAVE_COLOR = "#e8821f"
BOUND_COLOR = "#7a7a7a"
BAND_FILL = "rgba(60, 170, 90, 0.18)"
LIMIT_COLOR = "#d62828"
OUTSIDE_COLOR = "#d62828"
OUTSIDE_FILL = "rgba(214, 40, 40, 0.45)"
RECOVERING_COLOR = "#f59f00"

_SIDES = (("m", "master", MASTER_COLOR), ("s", "slave", SLAVE_COLOR))


@dataclass(frozen=True)
class Window:
    """The plotted rows and how they were decimated."""

    rows: np.ndarray  # (N, columns): every row of the window
    keep: np.ndarray  # (K,): indices of the rows drawn, ascending, the newest included
    starts: np.ndarray  # (K,): first row each drawn point stands for (np.*.reduceat offsets)
    col: dict[str, int]

    def __call__(self, name: str) -> np.ndarray:
        """A column at the drawn points."""
        return self.rows[self.keep, self.col[name]]

    def full(self, name: str) -> np.ndarray:
        """A column at every row."""
        return self.rows[:, self.col[name]]

    def any(self, flags: np.ndarray) -> np.ndarray:
        """Per drawn point: whether any row it stands for is flagged."""
        return np.maximum.reduceat(flags.astype(np.int8), self.starts).astype(bool)

    def max(self, values: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(values, self.starts)

    def min(self, values: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(values, self.starts)


def decimate(rows: np.ndarray, col: dict[str, int], max_points: int) -> Window:
    """The drawn points of ``rows``: every ``ceil(N / max_points)``-th, ending at the newest."""
    n = len(rows)
    stride = max(1, int(np.ceil(n / max_points)))
    keep = np.arange(n - 1, -1, -stride)[::-1]
    starts = np.concatenate([[0], keep[:-1] + 1])
    return Window(rows, keep, starts, col)


#: The marks' strips, on their own scale "flag" fixed to [0, 1]: the outside strip spans
#: [1 - STRIP, 1], the recovering strip the STRIP below it.
STRIP = 0.07
FLAG_SCALE = "flag"


def strips(outside: np.ndarray, recovering: np.ndarray | None = None) -> list[np.ndarray]:
    """The strip series (one, out_lo[, rec_lo]) for flags per drawn point: the red band lies
    between the first two, the orange one between the last two; each is zero-height where
    its flag is off."""
    one = np.ones(len(outside))
    out_lo = np.where(outside, 1.0 - STRIP, 1.0)
    if recovering is None:
        return [one, out_lo]
    return [one, out_lo, np.where(recovering, out_lo - STRIP, out_lo)]


def error_series(w: Window, side: str, j: int) -> list[np.ndarray]:
    """The series of side ``side``'s e_j chart: -k_a, k_b, e, the shading's edges (e above
    k_b, e below -k_a, else the bound) and the strips."""
    e, ka, kb = w.full(f"e{side}_{j}"), w.full(f"ka{side}_{j}"), w.full(f"kb{side}_{j}")
    above, below = w.any(e >= kb), w.any(e <= -ka)
    kb_drawn, ka_drawn = w(f"kb{side}_{j}"), w(f"ka{side}_{j}")
    hi = np.where(above, np.maximum(w.max(e), kb_drawn), kb_drawn)
    lo = np.where(below, np.minimum(w.min(e), -ka_drawn), -ka_drawn)
    recovering = w.any(w.full(f"rec_{side}") > 0.5)
    return [-ka_drawn, kb_drawn, w(f"e{side}_{j}"), hi, lo, *strips(above | below, recovering)]


def xi_series(w: Window) -> list[np.ndarray]:
    """||xi_m||, ||xi_s||, the line at 1, the shading's edge (the larger ||xi|| where it
    reached 1, else 1) and the strip."""
    xm, xs = w.full("xi_norm_m"), w.full("xi_norm_s")
    worst = np.maximum(xm, xs)
    out = w.any(worst >= 1.0)
    hi = np.where(out, np.maximum(w.max(worst), 1.0), 1.0)
    return [w("xi_norm_m"), w("xi_norm_s"), np.ones(len(w.keep)), hi, *strips(out)]


def _series(label: str, color: str, width: float = 1.5, dash: bool = False) -> uplot.Series:
    series: uplot.Series = {
        "label": label,
        "stroke": color,
        "width": width,
        "points": {"show": False},
    }
    if dash:
        series["dash"] = (6.0, 4.0)
    return series


def _edge(label: str, scale: str = "y") -> uplot.Series:
    """A series that is not drawn (no stroke): the edge of a band."""
    return {"label": label, "scale": scale, "points": {"show": False}}


def _band(upper: int, lower: int, fill: str) -> uplot.Band:
    return {"series": (upper, lower), "fill": fill}


Build = Callable[[Window], list[np.ndarray]]


@dataclass(frozen=True)
class Chart:
    """One chart and how its series are computed from the window."""

    handle: viser.GuiUplotHandle
    build: Build


class PlotPanel:
    """The live charts of one dashboard, for an arm of ``n`` joints, in the current container
    (the plot panel's tab)."""

    def __init__(
        self,
        server: viser.ViserServer,
        n: int,
        max_points: int,
        height: int = 100,
        tabs: Sequence[AbstractContextManager[Any]] | None = None,
    ) -> None:
        self.n = n
        self.max_points = max_points
        self.height = height
        self.charts: list[Chart] = []
        first, second = tabs if tabs is not None else (nullcontext(), nullcontext())
        with first:
            self._add_errors(server, n)
        with second:
            self._add_torques_delays(server, n)

    def _add_errors(self, server: viser.ViserServer, n: int) -> None:
        self._add(
            server,
            "||xi|| of master, slave: below 1",
            (
                _series("||xi_m||", MASTER_COLOR),  # 1
                _series("||xi_s||", SLAVE_COLOR),  # 2
                _series("1", LIMIT_COLOR, 1.0, dash=True),  # 3
                _edge("above 1"),  # 4
                _edge("1", FLAG_SCALE),  # 5
                _edge("outside", FLAG_SCALE),  # 6
            ),
            xi_series,
            bands=(_band(4, 3, OUTSIDE_FILL), _band(5, 6, OUTSIDE_COLOR)),
        )
        marks = (_edge("1", FLAG_SCALE), _edge("outside", FLAG_SCALE))
        for side, name, color in _SIDES:
            for j in range(n):
                self._add(
                    server,
                    f"{name} e{j + 1} (rad) in [-k_a, k_b]",
                    (
                        _series("-k_a", BOUND_COLOR, 1.0, dash=True),  # 1
                        _series("k_b", BOUND_COLOR, 1.0, dash=True),  # 2
                        _series(f"e{side}{j + 1}", color),  # 3
                        _edge("above k_b"),  # 4
                        _edge("below -k_a"),  # 5
                        *marks,  # 6, 7
                        _edge("recovering", FLAG_SCALE),  # 8
                    ),
                    lambda w, side=side, j=j: error_series(w, side, j),
                    bands=(
                        _band(2, 1, BAND_FILL),
                        _band(4, 2, OUTSIDE_FILL),
                        _band(1, 5, OUTSIDE_FILL),
                        _band(6, 7, OUTSIDE_COLOR),
                        _band(7, 8, RECOVERING_COLOR),
                    ),
                )

    def _add_torques_delays(self, server: viser.ViserServer, n: int) -> None:
        series: list[uplot.Series] = []
        for side, _, color in _SIDES:
            for j in range(n):
                series.append(_series(f"tau_{side}{j + 1}", color, dash=j % 2 == 1))
        self._add(
            server,
            "torques tau (N m): master, slave",
            tuple(series),
            lambda w: [w(f"tau{side}_{j}") for side, _, _ in _SIDES for j in range(n)],
        )
        self._add(
            server,
            "delays T_m, T_s (s): delivered, set",
            (
                _series("T_m", MASTER_COLOR),
                _series("T_s", SLAVE_COLOR),
                _series("T_m set", MASTER_COLOR, 1.0, dash=True),
                _series("T_s set", SLAVE_COLOR, 1.0, dash=True),
            ),
            lambda w: [w("Tm"), w("Ts"), w("Tm_set"), w("Ts_set")],
        )

    def _add(
        self,
        server: viser.ViserServer,
        title: str,
        series: tuple[uplot.Series, ...],
        build: Build,
        bands: tuple[uplot.Band, ...] | None = None,
    ) -> None:
        empty = tuple(np.zeros(1) for _ in range(len(series) + 1))
        handle = server.gui.add_uplot(
            data=empty,
            series=({"label": "t (s)"}, *series),
            title=title,
            bands=bands,
            scales={
                "x": {"time": False, "auto": True},
                "y": {"auto": True},
                FLAG_SCALE: {"auto": False, "range": (0.0, 1.0)},
            },
            axes=(
                {"space": 50, "size": 30, "ticks": {"size": 3}},
                {"space": 16, "size": 48, "ticks": {"size": 3}},
            ),
            legend={"show": False},
            height=self.height,
            padding=(4, 12, 0, 0),
        )
        self.charts.append(Chart(handle, build))

    @property
    def titles(self) -> list[str]:
        """Chart titles, in order."""
        return [c.handle.title or "" for c in self.charts]

    def update(self, history: History) -> bool:
        """Redraw every chart from the history's window; False if it has too few samples."""
        rows = history.window_rows()
        if len(rows) < 2:
            return False
        w = decimate(rows, history.columns, self.max_points)
        t = w("t")
        for chart in self.charts:
            chart.handle.data = (t, *chart.build(w))
        return True

    def remove(self) -> None:
        """Remove the charts."""
        for chart in self.charts:
            chart.handle.remove()
