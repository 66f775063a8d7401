"""The grid of a sweep: every point's scenario, built from the parsed TOML and validated.

A point's scenario is the scenario file's parsed TOML with the point's values written at
their dotted paths, handed to :func:`~teleop_live.spec.scenario.scenario_from_dict`, exactly as if
the file had said so. So any key the loader knows can be swept, including keys added to the
loader later, and a bad key or value fails with the loader's own message before any run.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teleop_live.controllers import resolve_name, spec_of
from teleop_live.core.errors import ConfigError
from teleop_live.spec.scenario import load_scenario, scenario_from_dict
from teleop_live.sweep.values import Axis, cell

RESERVED = {
    "controller.name": "--controllers",
    "scenario.duration": "--duration",
}
"""Keys a sweep sets through its own options (a --set of them would fight the option)."""


@dataclass(frozen=True)
class Point:
    """One run of the sweep: a combination of values, a controller and a seed."""

    index: int
    """Position in the grid (results.csv is written in this order once the sweep ends)."""
    values: tuple[Any, ...]
    """One value per axis, in the axes' order."""
    controller: str
    """Controller registry name."""
    seed: int
    """The run's [scenario] seed."""
    data: dict[str, Any]
    """The scenario's TOML document with this point's values applied (what the worker loads)."""

    @property
    def key(self) -> tuple[str, ...]:
        """Identity of the row in results.csv: the value cells, the controller, the seed."""
        return (*(cell(v) for v in self.values), self.controller, str(self.seed))


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the axes, the controllers, the seeds and every point."""

    scenario_path: str
    """The scenario file (resolved; URDF paths are relative to it)."""
    scenario_sha256: str
    """Hash of the file's bytes: a resumed sweep must run the same file."""
    axes: tuple[Axis, ...]
    """The swept keys, in --set order."""
    controllers: tuple[str, ...]
    """Controllers run at every point."""
    seeds: tuple[int, ...]
    """Seeds run at every point."""
    duration: float | None
    """--duration, s, or None for the scenario's own."""
    points: tuple[Point, ...]
    """The cartesian product of the axes, times the controllers, times the seeds."""

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def describe(self) -> dict[str, Any]:
        """What ``sweep.json`` records (everything the rows depend on)."""
        return {
            "scenario": self.scenario_path,
            "scenario_sha256": self.scenario_sha256,
            "axes": {a.key: list(a.values) for a in self.axes},
            "controllers": list(self.controllers),
            "seeds": list(self.seeds),
            "duration": self.duration,
        }


def apply(data: dict[str, Any], path: tuple[str, ...], value: Any) -> dict[str, Any]:
    """A deep copy of ``data`` with ``value`` at the dotted ``path`` (tables created as needed).

    A path through a value that is not a table (``channel.T_m.amplitude`` when the file gives
    ``T_m = 0.6``) is an error naming both.
    """
    out = copy.deepcopy(data)
    table = out
    for i, part in enumerate(path[:-1]):
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            here = ".".join(path[: i + 1])
            raise ConfigError(
                f"{'.'.join(path)}: {here} is {nxt!r} in the scenario, not a table; "
                f"set {here} itself"
            )
        table = nxt
    table[path[-1]] = copy.deepcopy(value)
    return out


def _validate(data: dict[str, Any], path: str, what: str) -> None:
    """The loader's checks, plus the URDF files' existence (which the loader leaves to the run)."""
    try:
        sc = scenario_from_dict(data, path)
        for side in ("master", "slave"):
            urdf = sc.urdf_path(side)
            if not urdf.is_file():
                raise ConfigError(
                    f"robot.urdf{'_slave' if side == 'slave' else ''}: URDF file not found: {urdf}"
                )
    except ConfigError as exc:
        raise ConfigError(f"{what}: {exc}") from None


def plan_sweep(
    scenario: str | Path,
    axes: list[Axis] | tuple[Axis, ...],
    controllers: list[str] | tuple[str, ...] | None = None,
    seeds: int = 1,
    duration: float | None = None,
) -> SweepPlan:
    """Validate everything and list the points; raises ConfigError naming the first problem.

    ``seeds`` runs seeds s0, s0 + 1, ... with s0 the scenario's own [scenario] seed.
    """
    base = load_scenario(scenario)  # resolves preset names, validates the file itself
    raw = Path(base.path).read_bytes()
    data: dict[str, Any] = tomllib.loads(raw.decode("utf-8"))
    keys = [a.key for a in axes]
    for a in axes:
        if a.key in RESERVED:
            raise ConfigError(f"--set {a.key}: use {RESERVED[a.key]} instead")
        if not a.values:
            raise ConfigError(f"--set {a.key}: no values")
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ConfigError(f"--set {dup[0]} is given twice")
    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    if seeds > 1 and "scenario.seed" in keys:
        raise ConfigError("--seeds and --set scenario.seed both choose the seed; use one")
    if duration is not None:
        data = apply(data, ("scenario", "duration"), float(duration))
        _validate(data, base.path, f"--duration {duration}")
    names = tuple(resolve_name(c) for c in (controllers or [base.controller.name]))
    if len(set(names)) != len(names):
        raise ConfigError(f"--controllers lists a controller twice: {', '.join(names)}")
    # Each value alone first, so the message names the value at fault ...
    for a in axes:
        for v in a.values:
            _validate(apply(data, a.path, v), base.path, f"--set {a.key}={cell(v)}")
    seed0 = base.sim.seed
    seed_list = tuple(range(seed0, seed0 + seeds))
    points: list[Point] = []
    combos = itertools.product(*(a.values for a in axes))
    for combo in combos:
        doc = data
        for a, v in zip(axes, combo, strict=True):
            doc = apply(doc, a.path, v)
        # ... then every combination (two valid values can be invalid together).
        what = ", ".join(f"{a.key}={cell(v)}" for a, v in zip(axes, combo, strict=True))
        if "scenario.seed" in keys:  # the swept seed is the run's seed
            here = (int(doc["scenario"]["seed"]),)
        else:
            here = seed_list
        for name in names:
            for i, seed in enumerate(here):
                law = spec_of(name)  # what a worker process loads the law from
                run = apply(apply(doc, ("controller", "name"), law), ("scenario", "seed"), seed)
                if i == 0:  # seeds s0 + i are as valid as s0
                    _validate(run, base.path, what or "the scenario")
                points.append(Point(len(points), tuple(combo), name, seed, run))
    return SweepPlan(
        scenario_path=base.path,
        scenario_sha256=hashlib.sha256(raw).hexdigest(),
        axes=tuple(axes),
        controllers=names,
        seeds=seed_list,
        duration=duration,
        points=tuple(points),
    )
