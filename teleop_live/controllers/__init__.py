"""The laws, by name: the shipped four, installed plugins and a user's own file.

A law is a :class:`~teleop_live.controllers.base.Controller` subclass (see there for the
interface). :func:`load` finds one from

- a registry name or alias: ``proposed`` (``blf``), ``nftsm`` (``38``), ``p_d`` (``p+d``),
  ``pd_d`` (``pd+d``);
- an installed package's entry point in the group ``teleop_live.controllers``
  (``name = "package.module:ClassName"``);
- a file or a module: ``path/to/law.py:ClassName`` or ``package.module:ClassName``.

A loaded law joins the registry under its ``name``, and :func:`spec_of` gives back the string
it was loaded from, so another process (a sweep's worker, a split node) loads the same law.
This package and :mod:`teleop_live.reproduce` are the only places that name a law.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from teleop_live.controllers.base import ArmContext, ControlInput, Controller, Kernel, check_law
from teleop_live.controllers.four_channel import FourChannelController
from teleop_live.controllers.mmt import MmtController
from teleop_live.controllers.nftsm import NftsmController
from teleop_live.controllers.p_damping import PDampingController
from teleop_live.controllers.pd_damping import PDDampingController
from teleop_live.controllers.proposed import ProposedController
from teleop_live.controllers.tdpa import TdpaController
from teleop_live.controllers.wave import WaveController
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import build

SHIPPED: tuple[type[Controller], ...] = (
    ProposedController, NftsmController, PDampingController, PDDampingController,
    WaveController, TdpaController, FourChannelController, MmtController,
)  # fmt: skip
REGISTRY: dict[str, type[Controller]] = {cls.name: cls for cls in SHIPPED}
"""Every law known to this process, by name (the shipped ones, then those loaded)."""
ALIASES = {"p+d": "p_d", "pd+d": "pd_d", "blf": "proposed", "38": "nftsm"}
DEFAULT = "proposed"
"""The law a scenario runs when it names none."""
SAFE_LAW_GAINS = ("p_d", "B")
"""Where the safe law of a split node (tau = G_o - B q', link down) takes its damping B."""
ENTRY_POINTS = "teleop_live.controllers"
"""The entry-point group an installed package registers its laws in."""
SPECS: dict[str, str] = {}
"""name -> the spec a law outside the package was loaded from."""


def _from_file(path: Path, attr: str) -> Any:
    """The attribute ``attr`` of the Python file ``path``, imported under a name made from its
    content: numba's on-disk cache of a step compiled with this law names the law's module,
    and the next process (or a copy of the file elsewhere) imports it under the same name."""
    path = path.resolve()
    tag = hashlib.sha1(path.read_bytes()).hexdigest()[:12]
    modname = f"teleop_live_law_{path.stem}_{tag}"
    module = sys.modules.get(modname)
    if module is None:
        spec = importlib.util.spec_from_file_location(modname, path)
        if spec is None or spec.loader is None:
            raise ConfigError(f"cannot import a law from {path}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[modname]
            raise ConfigError(f"importing the law file {path} failed: {exc}") from exc
    if not hasattr(module, attr):
        raise ConfigError(f"{path} has no '{attr}'")
    return getattr(module, attr)


def _from_spec(spec: str, base: Path | None) -> tuple[type[Controller], str]:
    """The law class ``spec`` names, and the spec another process loads it from."""
    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise ConfigError(
            f"controller '{spec}': expected path/to/law.py:ClassName or module:ClassName"
        )
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser()
        if not path.is_absolute() and not path.exists() and base is not None:
            path = base / path
        if not path.is_file():
            raise ConfigError(f"controller '{spec}': no such file {path}")
        cls = _from_file(path, attr)
        spec = f"{path.resolve()}:{attr}"  # another process, another folder: the same file
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ConfigError(f"controller '{spec}': cannot import {target}: {exc}") from exc
        if not hasattr(module, attr):
            raise ConfigError(f"controller '{spec}': {target} has no '{attr}'")
        cls = getattr(module, attr)
    try:
        check_law(cls, f"controller '{spec}'")
    except TypeError as exc:
        raise ConfigError(str(exc)) from None
    return cls, spec


def _entry_point(name: str) -> str | None:
    for ep in entry_points(group=ENTRY_POINTS):
        if ep.name.lower() == name:
            return ep.value
    return None


def load(spec: str, base: Path | None = None) -> type[Controller]:
    """The law ``spec`` names (see the module docstring); ConfigError if there is none.
    ``base`` is where a relative file path is also looked for (a scenario's folder)."""
    if spec in REGISTRY:
        return REGISTRY[spec]
    key = ALIASES.get(spec.lower(), spec.lower())
    if key in REGISTRY:
        return REGISTRY[key]
    if ":" not in spec:
        target = _entry_point(key)
        if target is None:
            raise ConfigError(
                f"unknown controller '{spec}' (known: {', '.join(REGISTRY)}; or give "
                "path/to/law.py:ClassName or module:ClassName)"
            )
        cls, spec = _from_spec(target, None)
    else:
        cls, spec = _from_spec(spec, base)
    known = REGISTRY.get(cls.name)
    if known is not None and known is not cls and SPECS.get(cls.name) != spec:
        raise ConfigError(f"controller '{spec}': the name '{cls.name}' is taken by another law")
    REGISTRY[cls.name] = cls
    if cls not in SHIPPED:
        SPECS[cls.name] = spec
    return cls


def resolve_name(name: str, base: Path | None = None) -> str:
    """The registry name of the law ``name`` names (loading it if needed)."""
    return load(name, base).name


def loaded(spec: str) -> bool:
    """Whether ``spec`` names a law without importing a new file or module: a registry name
    or alias, an installed plugin, or a spec this process has loaded already. A remote
    command may switch only to such a law: importing code is the operator's choice (the
    command line, a scenario file), never a network message's."""
    if spec in REGISTRY or ALIASES.get(spec.lower(), spec.lower()) in REGISTRY:
        return True
    if ":" not in spec:
        return _entry_point(spec.lower()) is not None
    target, _, attr = spec.rpartition(":")
    if target.endswith(".py") or "/" in target or "\\" in target:
        spec = f"{Path(target).expanduser().resolve()}:{attr}"
    return spec in SPECS.values()


def spec_of(name: str) -> str:
    """What another process passes to :func:`load` to get the law ``name``."""
    return SPECS.get(name, name)


def make_gains(name: str, values: dict[str, Any] | None, base: Any = None) -> Any:
    """Gains for law ``name`` from a table, over ``base`` (a Gains) or the defaults."""
    cls = load(name)
    merged: dict[str, Any] = dataclasses.asdict(base) if base is not None else {}
    merged.update(values or {})
    return build(cls.Gains, merged, f"gains.{cls.name}")


__all__ = [
    "ALIASES",
    "DEFAULT",
    "REGISTRY",
    "ArmContext",
    "ControlInput",
    "Controller",
    "Kernel",
    "load",
    "loaded",
    "make_gains",
    "resolve_name",
    "spec_of",
]
