"""Controller registry: name -> class. Adding a controller is one module and one line here."""

from __future__ import annotations

from typing import Any

from teleop_live.config import build
from teleop_live.controllers.base import ControlInput, Controller
from teleop_live.controllers.nftsm import NftsmController
from teleop_live.controllers.p_damping import PDampingController
from teleop_live.controllers.pd_damping import PDDampingController
from teleop_live.controllers.proposed import ProposedController
from teleop_live.errors import ConfigError

REGISTRY: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (ProposedController, NftsmController, PDampingController, PDDampingController)
}
ALIASES = {"p+d": "p_d", "pd+d": "pd_d", "blf": "proposed", "38": "nftsm"}


def resolve_name(name: str) -> str:
    """The registry name for ``name`` (aliases accepted); ConfigError if unknown."""
    key = ALIASES.get(name.lower(), name.lower())
    if key not in REGISTRY:
        raise ConfigError(f"unknown controller '{name}' (known: {', '.join(REGISTRY)})")
    return key


def make_gains(name: str, values: dict[str, Any] | None, base: Any = None) -> Any:
    """Gains for controller ``name`` from a table, over ``base`` (a Gains) or the defaults."""
    import dataclasses

    cls = REGISTRY[resolve_name(name)]
    merged: dict[str, Any] = dataclasses.asdict(base) if base is not None else {}
    merged.update(values or {})
    return build(cls.Gains, merged, f"gains.{cls.name}")


__all__ = [
    "ALIASES",
    "REGISTRY",
    "ControlInput",
    "Controller",
    "make_gains",
    "resolve_name",
]
