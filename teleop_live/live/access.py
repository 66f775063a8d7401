"""What a Zenoh peer may make the server load: presets by name, files inside scenario dirs.

Any peer on the bus can send ``{"type": "scenario", ...}``. A ``name`` must be one of the
shipped presets; a ``path`` must resolve (symbolic links followed) to a ``.toml`` file inside
one of the directories the server was started with (``--scenario-dir``, default none). Any
other request is refused with one fixed message, the same whether or not the file exists, is
readable or is TOML, so that the answer reveals nothing about the server's file system.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from teleop_live.core.errors import TeleopError
from teleop_live.spec.scenario import PRESETS_DIR, list_presets

PATH_REFUSED = (
    "scenario path refused: only .toml files inside the server's --scenario-dir directories "
    "load by path"
)
"""The one answer to every path outside the scenario dirs (none are allowed by default)."""


class ScenarioRefused(TeleopError):
    """A scenario request a peer may not make (unknown preset, path outside the dirs)."""


def preset_path(name: str) -> Path:
    """The file of preset ``name``; :class:`ScenarioRefused` naming the presets otherwise."""
    presets = list_presets()
    if name not in presets:
        raise ScenarioRefused(
            f"unknown scenario preset {name[:60]!r} (presets: {', '.join(presets)})"
        )
    return PRESETS_DIR / f"{name}.toml"


def allowed_path(path: str, scenario_dirs: Sequence[Path]) -> Path:
    """``path`` resolved, if it is a ``.toml`` file inside one of ``scenario_dirs``.

    Relative paths are taken relative to each directory in turn. Everything else raises
    :class:`ScenarioRefused` with :data:`PATH_REFUSED`, the same text in every case.
    """
    for root in scenario_dirs:
        try:
            root = root.resolve(strict=True)
            candidate = (root / path).resolve(strict=True)
        except (OSError, RuntimeError, ValueError):  # missing, a symlink loop, a NUL byte
            continue
        if candidate.is_relative_to(root) and candidate.suffix == ".toml" and candidate.is_file():
            return candidate
    raise ScenarioRefused(PATH_REFUSED)
