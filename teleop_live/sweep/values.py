"""Parsing ``--set KEY=VALUES``: a dotted scenario key and a list or range of values.

``VALUES`` is a comma-separated list of items; each item is a TOML value (``70``, ``0.6``,
``true``, ``"none"``, ``[1.0, 1.2]``), a bare word taken as a string (``none``,
``arm.urdf``: no spaces, commas, quotes, brackets, ``=`` or ``:``), or a range
``start:stop:step`` with ``stop`` included when the steps land on it (``10:200:10`` is 10, 20,
..., 200). Commas inside brackets or quotes do not split. These are pure functions: whether a
value is *valid* for its key is for the scenario loader to say (:mod:`.grid`).
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass
from typing import Any

from teleop_live.core.errors import ConfigError

MAX_VALUES = 10_000
"""Most values one ``--set`` may expand to (a guard against a mistyped range)."""

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+$")
_NUMBER = r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?"
_RANGE = re.compile(rf"^\s*({_NUMBER})\s*:\s*({_NUMBER})\s*:\s*({_NUMBER})\s*$")


@dataclass(frozen=True)
class Axis:
    """One swept scenario key and its values, in the order given."""

    key: str
    """Dotted scenario path, e.g. ``gains.proposed.K1`` or ``channel.T_s``."""
    values: tuple[Any, ...]
    """The values, as the TOML loader would receive them (int, float, str, bool, list)."""

    @property
    def path(self) -> tuple[str, ...]:
        return tuple(self.key.split("."))


def cell(value: Any) -> str:
    """How a swept value is written in results.csv (and matched on ``--resume``)."""
    return value if isinstance(value, str) else json.dumps(value)


def show(value: Any) -> str:
    """A swept value for people: 80.0 as 80, 0.30000000000000004 as 0.3."""
    if isinstance(value, float):
        return f"{value:g}"
    return cell(value)


def _split(text: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    items, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [s.strip() for s in items]


def _number(text: str) -> int | float:
    return int(text) if re.fullmatch(r"[+-]?\d+", text) else float(text)


def expand_range(text: str, where: str) -> list[int | float]:
    """``start:stop:step`` as a list; integers stay integers, floats are rounded to 12
    significant digits so that 0.1:0.5:0.1 gives 0.3, not 0.30000000000000004."""
    m = _RANGE.match(text)
    if m is None:
        raise ConfigError(f"{where}: '{text}' is not a range start:stop:step")
    start, stop, step = (_number(m.group(i)) for i in (1, 5, 9))
    if step == 0 or (stop - start) * step < 0:
        raise ConfigError(f"{where}: the range '{text}' never reaches its stop")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_VALUES:
        raise ConfigError(f"{where}: the range '{text}' has {count} values (at most {MAX_VALUES})")
    if all(isinstance(v, int) for v in (start, stop, step)):
        return [int(start + i * step) for i in range(count)]
    return [float(f"{start + i * step:.12g}") for i in range(count)]


def parse_item(text: str, where: str) -> list[Any]:
    """One comma-separated item: a range (several values) or a single value."""
    if not text:
        raise ConfigError(f"{where}: empty value")
    if _RANGE.match(text):
        return expand_range(text, where)
    try:
        return [tomllib.loads(f"v = {text}")["v"]]
    except tomllib.TOMLDecodeError:
        pass
    if re.fullmatch(r"[^\s,\"'\[\]{}=:]+", text):
        return [text]  # a bare word: a string such as none, reseed, planar_2dof.urdf
    raise ConfigError(f"{where}: cannot read the value '{text}'")


def parse_set(text: str) -> Axis:
    """``KEY=VALUES`` as an :class:`Axis` (values are not validated here)."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep:
        raise ConfigError(f"--set '{text}' must be KEY=VALUES, e.g. gains.proposed.K1=60,70,80")
    if not _KEY.match(key):
        raise ConfigError(
            f"--set {key}: the key must be a dotted scenario path such as "
            "gains.proposed.K1 or channel.T_s"
        )
    where = f"--set {key}"
    values: list[Any] = []
    for item in _split(rest):
        values.extend(parse_item(item, where))
    if len(values) > MAX_VALUES:
        raise ConfigError(f"{where}: {len(values)} values (at most {MAX_VALUES})")
    seen: set[str] = set()
    for v in values:
        c = cell(v)
        if c in seen:
            raise ConfigError(f"{where}: the value {c} appears twice")
        seen.add(c)
    return Axis(key, tuple(values))
