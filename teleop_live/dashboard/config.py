"""The dashboard's configuration: plot window, refresh rates, force arrows, handle spring,
panel widths.

Read from ``web_config/dashboard.toml`` (sections ``[plots]``, ``[scene]``, ``[handle]``,
``[layout]``); every field is optional and validated, and a bad value raises
:class:`DashboardConfigError` naming the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from teleop_live.core.params import HANDLE_STIFFNESS_MAX, Param, bound
from teleop_live.core.resources import dashboard_config_path

#: The file shipped with the package (web_config/dashboard.toml).
DEFAULT_CONFIG_PATH = dashboard_config_path()


class DashboardConfigError(ValueError):
    """A dashboard configuration value that is missing its type or out of range."""


# (toml section, toml key) -> dataclass field
_TOML_FIELDS: dict[tuple[str, str], str] = {
    ("plots", "window"): "plot_window",
    ("plots", "rate"): "plot_rate",
    ("plots", "max_points"): "plot_max_points",
    ("plots", "height"): "plot_height",
    ("scene", "rate"): "scene_rate",
    ("scene", "newtons_per_metre"): "newtons_per_metre",
    ("scene", "arrow_cap"): "arrow_cap",
    ("scene", "stale_after"): "stale_after",
    ("handle", "stiffness"): "handle_stiffness",
    ("handle", "rate"): "handle_rate",
    ("handle", "grab_zone"): "grab_zone",
    ("layout", "controls_width"): "controls_width",
    ("layout", "plots_width"): "plots_width",
}

# field -> its bounds (inclusive), in the package's one parameter system (teleop_live.core.params)
_BOUNDS: dict[str, Param] = {
    "plot_window": bound(ge=0.5, le=600.0),
    "plot_rate": bound(ge=1.0, le=60.0),
    "plot_max_points": bound(ge=10, le=100_000),
    "plot_height": bound(ge=60, le=1000),
    "scene_rate": bound(ge=1.0, le=120.0),
    "newtons_per_metre": bound(ge=0.0, le=1e6),
    "arrow_cap": bound(ge=0.05, le=5.0),
    "stale_after": bound(ge=0.1, le=60.0),
    "handle_stiffness": bound(ge=0.0, le=HANDLE_STIFFNESS_MAX),  # 0: the simulation's
    "handle_rate": bound(ge=1.0, le=1000.0),
    "grab_zone": bound(ge=0.0, le=0.5),
    "controls_width": bound(ge=200, le=1000),
    "plots_width": bound(ge=200, le=2000),
}
_INTEGERS = ("plot_max_points", "plot_height", "controls_width", "plots_width")


@dataclass(frozen=True)
class DashboardConfig:
    """Rates and sizes of the dashboard; validated on construction."""

    plot_window: float = 10.0
    """Rolling window of the live plots, s."""
    plot_rate: float = 15.0
    """Plot refresh rate, Hz (what a browser shows is at least 10 Hz on 2 cores)."""
    plot_max_points: int = 300
    """Points drawn per plotted series (the window is decimated to this), count."""
    plot_height: int = 100
    """Height of each chart, CSS px (its axes included; the title comes on top)."""
    scene_rate: float = 40.0
    """3D scene refresh rate, Hz (what a browser shows is at least 30 Hz on 2 cores)."""
    newtons_per_metre: float = 0.0
    """Force arrows' scale: newtons per metre of arrow, N/m. 0: the drag handle's spring
    stiffness (info ``handle_stiffness``, 200 N/m on the 2-DOF arm), so the F_h of a drag is
    drawn as long as the drag, on any arm."""
    arrow_cap: float = 0.5
    """Longest force arrow, as a fraction of the arm's reach; a larger force is drawn at
    this length (its label gives the magnitude and says "capped")."""
    stale_after: float = 1.0
    """Time without a state message before the status shows "not connected", s."""
    handle_stiffness: float = 0.0
    """Default stiffness of the drag handle's virtual spring, N/m; 0: the simulation's, which
    it derives from the arm's inertia (200 N/m on the 2-DOF arm)."""
    handle_rate: float = 50.0
    """Most handle commands sent per second while dragging, Hz."""
    grab_zone: float = 0.15
    """Radius of the grab zone around the drag handle (a press inside it that misses the
    gizmo's parts drags the handle, and does not orbit the camera), as a fraction of the arm's
    reach; 0: none (:mod:`teleop_live.dashboard.handle`)."""
    controls_width: int = 320
    """Width of the control panel, docked left, CSS px (best one of viser's theme widths,
    256, 320 or 384: :mod:`teleop_live.dashboard.layout`)."""
    plots_width: int = 440
    """Width of the plot panel, docked right, CSS px."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _INTEGERS:
                if isinstance(value, bool) or not isinstance(value, int):
                    raise DashboardConfigError(
                        f"{f.name} must be an integer, got {type(value).__name__}"
                    )
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DashboardConfigError(f"{f.name} must be a number, got {type(value).__name__}")
            elif not math.isfinite(value):
                raise DashboardConfigError(f"{f.name} must be finite, got {value}")
            why = _BOUNDS[f.name].violation(value)
            if why is not None:
                raise DashboardConfigError(f"{f.name} {why}")


def config_from_toml(data: dict[str, Any], source: str = "dashboard config") -> DashboardConfig:
    """Build a :class:`DashboardConfig` from parsed TOML, refusing unknown sections or keys."""
    kwargs: dict[str, Any] = {}
    for section, table in data.items():
        if not isinstance(table, dict):
            raise DashboardConfigError(f"{source}: [{section}] must be a table")
        for name, value in table.items():
            field = _TOML_FIELDS.get((section, name))
            if field is None:
                known = ", ".join(f"{s}.{k}" for s, k in _TOML_FIELDS)
                raise DashboardConfigError(
                    f"{source}: unknown key {section}.{name}; known: {known}"
                )
            kwargs[field] = value
    try:
        return DashboardConfig(**kwargs)
    except DashboardConfigError as exc:
        raise DashboardConfigError(f"{source}: {exc}") from None


def load_config(path: str | Path | None = None) -> DashboardConfig:
    """Load and validate the dashboard TOML (the repository's file when ``path`` is None)."""
    path = DEFAULT_CONFIG_PATH if path is None else Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise DashboardConfigError(f"dashboard config {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise DashboardConfigError(f"dashboard config {path} is not valid TOML: {exc}") from None
    return config_from_toml(data, str(path))
