"""The viser dashboard: both arms in 3D, live plots, sliders; talks to the sim only over Zenoh.

It imports :mod:`teleop_live.wire.schema` and nothing else of the package (never the simulation).
"""

from teleop_live.dashboard.app import Dashboard, run_dashboard
from teleop_live.dashboard.config import (
    DashboardConfig,
    DashboardConfigError,
    config_from_toml,
    load_config,
)

__all__ = [
    "Dashboard",
    "DashboardConfig",
    "DashboardConfigError",
    "config_from_toml",
    "load_config",
    "run_dashboard",
]
