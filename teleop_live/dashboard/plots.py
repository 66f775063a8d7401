"""Live uPlot charts: e_j(t) inside [-k_a, k_b] per side and joint, ||xi|| against 1, torques,
forces, the passivity observer, delays; violations and recoveries marked on them.

Charts, top to bottom (the first ones are in the first view): ||xi|| of both sides against 1,
the master's e_j for each joint, the slave's (the plot panel's first tab); the torques, the
forces at both ports (||F_h|| against ||F_e||: transparency), the passivity observer (the
energy in at each port and their sum, red where the sum is below 0: energy the loop made) and
the delays (its second tab). The band drawn is the one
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

import math
import threading
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
from viser import uplot

from teleop_live.dashboard.history import History
from teleop_live.dashboard.sync import is_quiet, quiet

#: One colour per joint, the same in every chart (j-th joint: JOINT_COLORS[j % 8]); no red
#: (the marks' and limits' colour) and no grey (the bounds').
JOINT_COLORS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22",
)  # fmt: skip
#: Master and slave are told apart by line style: the master solid, the slave dashed.
SLAVE_DASH = (7.0, 4.0)
LIMIT_DASH = (2.0, 3.0)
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


def joint_color(j: int) -> str:
    """The colour of joint ``j`` (0-based) in every chart."""
    return JOINT_COLORS[j % len(JOINT_COLORS)]


def _series(
    label: str,
    color: str,
    width: float = 1.5,
    dash: bool | tuple[float, float] = False,
) -> uplot.Series:
    series: uplot.Series = {
        "label": label,
        "stroke": color,
        "width": width,
        "points": {"show": False},
    }
    if dash:
        series["dash"] = SLAVE_DASH if dash is True else dash
    return series


def joint_groups(n: int) -> list[tuple[str, tuple[int, ...]]]:
    """The joint selector's choices for an arm of ``n`` joints: (label, joints, 0-based).
    Up to three joints: all of them. More: three at a time, then each joint alone."""
    if n <= 3:
        return [("all", tuple(range(n)))]
    groups = [
        (f"joints {a + 1}-{min(a + 3, n)}", tuple(range(a, min(a + 3, n)))) for a in range(0, n, 3)
    ]
    return groups + [(f"joint {j + 1}", (j,)) for j in range(n)]


def finite_limits(values: Sequence[float | None] | None, n: int) -> list[float | None]:
    """n effort limits (N m), None where a joint has none (or is not finite)."""
    out: list[float | None] = []
    for j in range(n):
        v = values[j] if values is not None and j < len(values) else None
        out.append(float(v) if isinstance(v, (int, float)) and np.isfinite(v) and v > 0 else None)
    return out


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
    joint: int | None = None
    """The joint a per-joint torque chart is of (shown when the selector picks it)."""
    selected: bool = False
    """A chart of the selected joints only (the positions: its series follow the selector)."""
    shared: bool = False
    """A chart of the second tab, always shown, sharing its height with the torque charts."""


#: Vertical space per chart besides its plot: the title, the legend's row, the gaps, px.
CHART_CHROME = 52
#: The torques tab's own rows above its charts (the tab strip, the selector), px.
TORQUES_TAB_CHROME = 110
#: The passivity observer's line of values above its chart, px.
PASSIVITY_LINE = 30


def positions_series(w: Window, joints: Sequence[int]) -> list[np.ndarray]:
    """q_m,j and q_s,j for each of ``joints``."""
    return [w(f"q{side}_{j}") for j in joints for side in ("m", "s")]


def positions_labels(joints: Sequence[int]) -> tuple[uplot.Series, ...]:
    """The positions chart's series for ``joints``: q_m,j solid, q_s,j dashed."""
    series: list[uplot.Series] = []
    for j in joints:
        series.append(_series(f"q{j + 1} master", joint_color(j)))
        series.append(_series(f"q{j + 1} slave", joint_color(j), dash=True))
    return tuple(series)


def forces_series(w: Window) -> list[np.ndarray]:
    """||F_h|| (the hand's joint torque on the master) and ||F_e|| (the slave's on its
    environment, J^T of the wall's force), N m."""
    return [w("fh_norm"), w("fe_norm")]


#: J: a sum of the passivity observer's this far below 0 is marked (less is the discrete
#: sum's noise, friction's and the integration's, not energy a delay makes).
ENERGY_TOLERANCE = 1e-4


def passivity_series(w: Window) -> list[np.ndarray]:
    """PO_m, PO_s, their sum, the line at 0 and the shading's edge (the sum where it is below
    -ENERGY_TOLERANCE, else 0; its lowest where any sample a point stands for is), J."""
    total = w.full("po_m") + w.full("po_s")
    below = w.any(total < -ENERGY_TOLERANCE)
    drawn = w("po_m") + w("po_s")
    edge = np.where(below, np.minimum(w.min(total), 0.0), 0.0)
    return [w("po_m"), w("po_s"), drawn, np.zeros(len(w.keep)), edge]


def passivity_text(po_m: float, po_s: float) -> str:
    """The observer's values now, one line of markdown."""
    total = po_m + po_s
    if not math.isfinite(total):
        return "now: -"
    text = f"now: PO_m {po_m:.3g} J · PO_s {po_s:.3g} J · sum {total:.3g} J"
    return text if total >= -ENERGY_TOLERANCE else text + " **< 0: the loop made energy**"


def torque_series(w: Window, j: int, limit: float | None) -> list[np.ndarray]:
    """tau_m,j, tau_s,j and (if the joint has one) its limit at -limit and +limit."""
    ones = np.ones(len(w.keep))
    bound = np.nan if limit is None else limit  # NaN: not drawn
    return [w(f"taum_{j}"), w(f"taus_{j}"), -bound * ones, bound * ones]


class PlotPanel:
    """The live charts of one dashboard, for an arm of ``n`` joints, in the plot panel's tabs.

    First tab: ||xi|| of both sides against 1; the positions q_m, q_s of the selected joints
    (what the arms do, including what the errors cannot see: a motion both arms make
    together); each e_j of the master, then of the slave, in its band. Second tab: one torque
    chart per selected joint (tau_m solid, tau_s dashed, the effort limit in force drawn at
    +-limit), the forces at the two ports, the passivity observer (its values now above its
    chart: :attr:`passivity`), the delays. An arm of more than three joints has a joint
    selector above the positions and another above the torques, both showing the same choice
    (three joints at a time, or one); with up to three, every joint is shown. Every joint has one
    colour (:data:`JOINT_COLORS`) in every chart, the master a solid line and the slave a
    dashed one, named in each chart's legend. The second tab's charts share its height
    (:meth:`fit_height`).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        n: int,
        max_points: int,
        height: int = 100,
        tabs: Sequence[AbstractContextManager[Any]] | None = None,
        limits: Sequence[float | None] | None = None,
    ) -> None:
        self.n = n
        self.max_points = max_points
        self.height = height
        self.limits = finite_limits(limits, n)
        """The torque limit in force per joint, N m (None: none)."""
        self.charts: list[Chart] = []
        self.groups = joint_groups(n)
        self.selectors: list[viser.GuiDropdownHandle] = []
        """The joint selectors (arms of more than three joints): one above the positions
        chart, one above the torques; both show the same choice."""
        self._server = server
        self._lock = threading.Lock()  # the selection against a redraw (viser's threads)
        self._window: Window | None = None  # the last one drawn
        self._shown: tuple[int, ...] = self.groups[0][1]
        self._view_height = 0
        self.passivity: viser.GuiMarkdownHandle | None = None
        """The passivity observer's values now (above its chart)."""
        first, second = tabs if tabs is not None else (nullcontext(), nullcontext())
        with first:
            self._add_errors(server, n)
        with second:
            self._add_selector(server)
            self._add_torques_delays(server, n)
        self.select(self.groups[0][0])

    def _add_selector(self, server: viser.ViserServer) -> None:
        if len(self.groups) == 1:
            return
        selector = server.gui.add_dropdown(
            "joints", [label for label, _ in self.groups], initial_value=self.groups[0][0]
        )
        selector.on_update(lambda event: None if is_quiet() else self.select(event.target.value))
        self.selectors.append(selector)

    @property
    def selector(self) -> viser.GuiDropdownHandle | None:
        """The torques tab's joint selector (None for an arm of up to three joints)."""
        return self.selectors[-1] if self.selectors else None

    def selector_value(self) -> str:
        return str(self.selectors[0].value) if self.selectors else self.groups[0][0]

    def _add_errors(self, server: viser.ViserServer, n: int) -> None:
        self._add(
            server,
            "||xi|| of master, slave: below 1",
            (
                _series("||xi_m|| master", MASTER_COLOR),  # 1
                _series("||xi_s|| slave", SLAVE_COLOR, dash=True),  # 2
                _series("1", LIMIT_COLOR, 1.0, dash=LIMIT_DASH),  # 3
                _edge("above 1"),  # 4
                _edge("1", FLAG_SCALE),  # 5
                _edge("outside", FLAG_SCALE),  # 6
            ),
            xi_series,
            bands=(_band(4, 3, OUTSIDE_FILL), _band(5, 6, OUTSIDE_COLOR)),
        )
        self._add_selector(server)
        self._add(
            server,
            "positions q (rad): master solid, slave dashed",
            positions_labels(self._shown),
            lambda w: positions_series(w, self._shown),
            legend=True,
            selected=True,
        )
        marks = (_edge("1", FLAG_SCALE), _edge("outside", FLAG_SCALE))
        for side, name, _ in _SIDES:
            for j in range(n):
                self._add(
                    server,
                    f"{name} e{j + 1} (rad) in [-k_a, k_b]",
                    (
                        _series("-k_a", BOUND_COLOR, 1.0, dash=LIMIT_DASH),  # 1
                        _series("k_b", BOUND_COLOR, 1.0, dash=LIMIT_DASH),  # 2
                        _series(f"e{side}{j + 1}", joint_color(j), dash=side == "s"),  # 3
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
        for j in range(n):
            self._add(
                server,
                f"joint {j + 1} torque tau (N m)",
                self._torque_labels(j),
                lambda w, j=j: torque_series(w, j, self.limits[j]),
                legend=True,
                joint=j,
            )
        self._add(
            server,
            "forces (N m): ||F_h|| hand on master, ||F_e|| slave on wall",
            (
                _series("||F_h|| master", MASTER_COLOR),
                _series("||F_e|| slave", SLAVE_COLOR, dash=True),
            ),
            forces_series,
            legend=True,
            shared=True,
        )
        self.passivity = server.gui.add_markdown(passivity_text(0.0, 0.0))
        self._add(
            server,
            "energy in (J): PO_m at the master, PO_s at the slave",
            (
                _series("PO_m master", MASTER_COLOR),  # 1
                _series("PO_s slave", SLAVE_COLOR, dash=True),  # 2
                _series("sum", BOUND_COLOR, 1.0),  # 3
                _series("0", LIMIT_COLOR, 1.0, dash=LIMIT_DASH),  # 4
                _edge("sum below 0"),  # 5
            ),
            passivity_series,
            bands=(_band(4, 5, OUTSIDE_FILL),),
            legend=True,
            shared=True,
        )
        self._add(
            server,
            "delays T_m, T_s (s): delivered, set",
            (
                _series("T_m", MASTER_COLOR),
                _series("T_s", SLAVE_COLOR),
                _series("T_m set", MASTER_COLOR, 1.0, dash=LIMIT_DASH),
                _series("T_s set", SLAVE_COLOR, 1.0, dash=LIMIT_DASH),
            ),
            lambda w: [w("Tm"), w("Ts"), w("Tm_set"), w("Ts_set")],
            legend=True,
            shared=True,
        )

    def _torque_labels(self, j: int) -> tuple[uplot.Series, ...]:
        limit = self.limits[j]
        text = "no limit" if limit is None else f"limit {limit:g}"
        return (
            _series(f"tau{j + 1} master", joint_color(j)),
            _series(f"tau{j + 1} slave", joint_color(j), dash=True),
            _series(f"-{text}", LIMIT_COLOR, 1.0, dash=LIMIT_DASH),
            _series(f"+{text}", LIMIT_COLOR, 1.0, dash=LIMIT_DASH),
        )

    def set_limits(self, limits: Sequence[float | None] | None) -> None:
        """The torque limits in force changed (N m per joint): redraw their lines."""
        new = finite_limits(limits, self.n)
        if new == self.limits:
            return
        self.limits = new
        for chart in self.charts:
            if chart.joint is not None:
                chart.handle.series = ({"label": "t (s)"}, *self._torque_labels(chart.joint))

    def select(self, label: str) -> None:
        """Show the positions and the torque charts of the joints the selector's choice
        ``label`` names (every selector shows it)."""
        joints = dict(self.groups).get(label, self.groups[0][1])
        with self._lock:
            for selector in self.selectors:
                if selector.value != label:
                    with quiet():
                        selector.value = label
            changed, self._shown = joints != self._shown, joints
            for chart in self.charts:
                if chart.joint is not None:
                    chart.handle.visible = chart.joint in joints
                elif chart.selected and changed:
                    self._reselect(chart)
        self._fit()

    def _reselect(self, chart: Chart) -> None:
        """New series for a chart of the selected joints, with data to match, in one batch
        (the page never holds series and data of different lengths)."""
        w = self._window
        data = (w("t"), *chart.build(w)) if w is not None else None
        series = ({"label": "t (s)"}, *positions_labels(self._shown))
        with self._server.atomic():
            if data is None:
                data = tuple(np.zeros(1) for _ in series)
            if len(data) > len(chart.handle.data):  # more series: their data first
                chart.handle.data = data
                chart.handle.series = series
            else:
                chart.handle.series = series
                chart.handle.data = data

    @property
    def shown_joints(self) -> tuple[int, ...]:
        """The joints whose torque charts are shown (0-based)."""
        return self._shown

    def fit_height(self, view_height: int) -> None:
        """Size the torque charts to share a view ``view_height`` px tall (the page's)."""
        if view_height > 0 and abs(view_height - self._view_height) > 4:
            self._view_height = view_height
            self._fit()

    def _fit(self) -> None:
        if self._view_height <= 0:
            return
        shared = [c for c in self.charts if c.joint is not None or c.shared]
        k = len(self._shown) + sum(c.shared for c in shared)  # the torque charts shown, the rest
        free = self._view_height - TORQUES_TAB_CHROME - (0 if self.selector is None else 40)
        each = int(max(self.height, min(320, (free - PASSIVITY_LINE) / k - CHART_CHROME)))
        for chart in shared:
            if chart.handle.height != each:
                chart.handle.height = each

    def _add(
        self,
        server: viser.ViserServer,
        title: str,
        series: tuple[uplot.Series, ...],
        build: Build,
        bands: tuple[uplot.Band, ...] | None = None,
        *,
        legend: bool = False,
        joint: int | None = None,
        selected: bool = False,
        shared: bool = False,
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
            legend={"show": legend, "live": False},
            height=self.height,
            padding=(4, 12, 0, 0),
        )
        self.charts.append(Chart(handle, build, joint, selected, shared))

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
        with self._lock:
            self._window = w
            for chart in self.charts:
                if chart.joint is None or chart.joint in self._shown:
                    chart.handle.data = (t, *chart.build(w))
            po_m, po_s = rows[-1, history.columns["po_m"]], rows[-1, history.columns["po_s"]]
            text = passivity_text(float(po_m), float(po_s))
            if self.passivity is not None and self.passivity.content != text:
                self.passivity.content = text
        return True

    def hide(self) -> None:
        """Hide the charts and the joint selectors (they stay, and take updates, until
        :meth:`remove`)."""
        for selector in self.selectors:
            selector.visible = False
        if self.passivity is not None:
            self.passivity.visible = False
        for chart in self.charts:
            chart.handle.visible = False

    def remove(self) -> None:
        """Remove the charts (and the joint selectors)."""
        for selector in self.selectors:
            selector.remove()
        if self.passivity is not None:
            self.passivity.remove()
        for chart in self.charts:
            chart.handle.remove()
