"""Live uPlot charts: e_j(t) inside [-k_a, k_b] per side and joint, ||xi||, torques, delays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import viser
from viser import uplot

from teleop_live.dashboard.history import History

MASTER_COLOR = "#2f6fd6"
SLAVE_COLOR = "#e8821f"
BOUND_COLOR = "#7a7a7a"
BAND_FILL = "rgba(60, 170, 90, 0.18)"
LIMIT_COLOR = "#d62828"

_SIDES = (("m", "master", MASTER_COLOR), ("s", "slave", SLAVE_COLOR))


@dataclass(frozen=True)
class _Chart:
    """One chart and the history columns it draws (after the x column)."""

    handle: viser.GuiUplotHandle
    columns: tuple[str | float, ...]  # a float is a constant line (e.g. ||xi|| = 1)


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


class PlotPanel:
    """The plots folder of one dashboard, for an arm of ``n`` joints."""

    def __init__(self, server: viser.ViserServer, n: int, max_points: int) -> None:
        self.n = n
        self.max_points = max_points
        self._charts: list[_Chart] = []
        self._folder = server.gui.add_folder("Plots")
        with self._folder:
            for side, name, color in _SIDES:
                for j in range(n):
                    self._add(
                        server,
                        f"{name}: e_{j + 1} in [-k_a, k_b]",
                        (
                            _series("-k_a", BOUND_COLOR, 1.0, dash=True),
                            _series("k_b", BOUND_COLOR, 1.0, dash=True),
                            _series(f"e{side}_{j + 1}", color),
                        ),
                        (f"-ka{side}_{j}", f"kb{side}_{j}", f"e{side}_{j}"),
                        bands=({"series": (2, 1), "fill": BAND_FILL},),
                    )
            self._add(
                server,
                "||xi|| (must stay below 1)",
                (
                    _series("||xi_m||", MASTER_COLOR),
                    _series("||xi_s||", SLAVE_COLOR),
                    _series("1", LIMIT_COLOR, 1.0, dash=True),
                ),
                ("xi_norm_m", "xi_norm_s", 1.0),
            )
            series: list[uplot.Series] = []
            columns: list[str | float] = []
            for side, _, color in _SIDES:
                for j in range(n):
                    series.append(_series(f"tau_{side}{j + 1}", color, dash=j % 2 == 1))
                    columns.append(f"tau{side}_{j}")
            self._add(server, "torques tau (N m)", tuple(series), tuple(columns))
            self._add(
                server,
                "delays in force (s)",
                (_series("T_m", MASTER_COLOR), _series("T_s", SLAVE_COLOR)),
                ("Tm", "Ts"),
            )

    def _add(
        self,
        server: viser.ViserServer,
        title: str,
        series: tuple[uplot.Series, ...],
        columns: tuple[str | float, ...],
        bands: tuple[uplot.Band, ...] | None = None,
    ) -> None:
        empty = tuple(np.zeros(1) for _ in range(len(series) + 1))
        handle = server.gui.add_uplot(
            data=empty,
            series=({"label": "t (s)"}, *series),
            title=title,
            bands=bands,
            scales={"x": {"time": False, "auto": True}, "y": {"auto": True}},
            legend={"show": True},
            aspect=2.0,
        )
        self._charts.append(_Chart(handle, columns))

    @property
    def titles(self) -> list[str]:
        """Chart titles, in order."""
        return [c.handle.title or "" for c in self._charts]

    def update(self, history: History) -> None:
        """Redraw every chart from the history's recent window."""
        rows = history.recent(self.max_points)
        if len(rows) < 2:
            return
        col = history.columns
        t = rows[:, 0]
        for chart in self._charts:
            data = [t]
            for c in chart.columns:
                if not isinstance(c, str):
                    data.append(np.full_like(t, c))  # a constant line
                elif c.startswith("-"):
                    data.append(-rows[:, col[c[1:]]])
                else:
                    data.append(rows[:, col[c]])
            chart.handle.data = tuple(data)

    def remove(self) -> None:
        """Remove the folder and its charts."""
        self._folder.remove()
