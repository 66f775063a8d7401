"""Building frozen configuration dataclasses from TOML tables, with errors that name the key.

Each section of a scenario is a frozen dataclass whose fields carry a one-line docstring (with
the unit) and whose ``__post_init__`` validates values through :func:`check`. :func:`build`
turns a TOML table into such a dataclass: unknown keys, wrong types and failed checks raise
:class:`~teleop_live.errors.ConfigError` prefixed with the table's dotted path.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, TypeVar

from teleop_live.errors import ConfigError

T = TypeVar("T")


def check(ok: bool, field: str, message: str) -> None:
    """Raise ConfigError('<field> <message>') unless ``ok``."""
    if not ok:
        raise ConfigError(f"{field} {message}")


def finite(field: str, value: float) -> None:
    check(math.isfinite(value), field, f"must be finite, got {value}")


def positive(field: str, *values: float) -> None:
    for v in values:
        finite(field, v)
        check(v > 0, field, f"must be > 0, got {v}")


def non_negative(field: str, *values: float) -> None:
    for v in values:
        finite(field, v)
        check(v >= 0, field, f"must be >= 0, got {v}")


def in_range(field: str, value: float, lo: float, hi: float, *, open_lo=False, open_hi=False):
    finite(field, value)
    ok = (value > lo if open_lo else value >= lo) and (value < hi if open_hi else value <= hi)
    left, right = ("(" if open_lo else "["), (")" if open_hi else "]")
    check(ok, field, f"must be in {left}{lo}, {hi}{right}, got {value}")


def _convert(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[-1] if errors else f"{where} has the wrong type")
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite, got {value}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    if origin is tuple:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]  # a scalar stands for a one-element (broadcast) tuple
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        inner = args[0]
        return tuple(_convert(v, inner, f"{where}[{i}]") for i, v in enumerate(value))
    if dataclasses.is_dataclass(hint):
        if isinstance(value, typing.cast(type, hint)):  # already built (a delay as a number)
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a table, got {value!r}")
        return build(hint, value, where)  # type: ignore[arg-type]
    return value


def build(cls: type[T], table: dict[str, Any] | None, where: str) -> T:
    """Construct dataclass ``cls`` from a TOML table; errors name ``where.key``."""
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    unknown = sorted(set(table) - set(fields))
    if unknown:
        known = ", ".join(fields)
        raise ConfigError(f"unknown key {where}.{unknown[0]} (known keys: {known})")
    kwargs = {name: _convert(v, hints[name], f"{where}.{name}") for name, v in table.items()}
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        text = str(exc)
        raise ConfigError(text if text.startswith(where) else f"{where}.{text}") from None


def to_dict(obj: Any) -> Any:
    """A JSON-able view of a (nested) dataclass."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def field_docs(cls: type) -> dict[str, str]:
    """The one-line docstring under each field of ``cls`` (read from its source)."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    docs: dict[str, str] = {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for a, b in zip(body, body[1:], strict=False):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(a.target, ast.Name)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
            and isinstance(b.value.value, str)
        ):
            docs[a.target.id] = b.value.value.strip()
    return docs
