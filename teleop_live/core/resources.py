"""The data the package ships: URDFs, scenario presets, Zenoh configs, dashboard settings.

``urdf/`` and ``web_config/`` sit at the top of the repository and are installed inside the
package as ``teleop_live.urdf`` and ``teleop_live.web_config`` (pyproject.toml maps them), so
the same :func:`importlib.resources.files` lookup finds them in a wheel, an editable install
or a Docker image, whatever the working directory. An installed package is a folder on disk
(pip never installs a wheel zipped), so these are plain paths that pinocchio and Zenoh can open.
The installed layout mirrors the repository's (``teleop_live/web_config/scenarios/`` and
``teleop_live/urdf/`` are as far apart as ``web_config/scenarios/`` and ``urdf/``), so a preset's
``urdf = "../../urdf/..."`` resolves the same in both.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def _folder(package: str) -> Path:
    return Path(str(files(package)))


def urdf_dir() -> Path:
    """The shipped URDFs (``urdf/`` of the repository)."""
    return _folder("teleop_live.urdf")


def web_config_dir() -> Path:
    """The shipped configuration (``web_config/`` of the repository)."""
    return _folder("teleop_live.web_config")


def presets_dir() -> Path:
    """The scenario presets, ``web_config/scenarios/<name>.toml``."""
    return web_config_dir() / "scenarios"


def zenoh_dir() -> Path:
    """The Zenoh configurations, ``web_config/zenoh/*.json5``."""
    return web_config_dir() / "zenoh"


def dashboard_config_path() -> Path:
    """The dashboard's settings, ``web_config/dashboard.toml``."""
    return web_config_dir() / "dashboard.toml"
