"""Parameters declared once: a dataclass field whose metadata carries its bounds, unit and doc.

``x: float = param(2.0, gt=0.0, unit="1/s")`` declares a field and its :class:`Param`. Everything
else derives from that one declaration: validation on construction (:func:`check_params`), the
parsing of a Zenoh command (:mod:`teleop_live.schema`), the ``min``/``max``/``unit`` of the info
message, the dashboard's input ranges (:meth:`Param.gui_range`) and the tables of docs/
(:meth:`Param.describe`). This module imports nothing of the package but the errors: the
simulation side and the dashboard side may both use it.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from teleop_live.errors import ConfigError

META_KEY = "teleop_live.param"
"""The key of a field's metadata under which its :class:`Param` is stored."""

_MISSING: Any = dataclasses.MISSING


@dataclass(frozen=True)
class Param:
    """What a field accepts and means: bounds, unit, choices, a one-line doc, GUI hints."""

    unit: str = ""
    """Unit of the value (SI, as docs/ writes it: "N m/rad", "s"); empty if none."""
    lo: float | None = None
    """Lower bound (None: unbounded)."""
    hi: float | None = None
    """Upper bound (None: unbounded)."""
    lo_open: bool = False
    """Whether ``lo`` itself is excluded (x > lo rather than x >= lo)."""
    hi_open: bool = False
    """Whether ``hi`` itself is excluded."""
    choices: tuple[str, ...] = ()
    """The accepted strings of a string field (empty: any string)."""
    length: int | str | None = None
    """A list field's length: a number, or "n" for one value per joint."""
    doc: str = ""
    """One line for the docs and the GUI (a field's docstring may say more)."""
    slider: tuple[float, float] | None = None
    """The GUI's range when the useful span is narrower than the bounds (F_h, speed)."""
    step: float | None = None
    """The GUI's increment."""

    @property
    def min(self) -> float | None:
        """The lower bound as the info message sends it (None if unbounded)."""
        return self.lo

    @property
    def max(self) -> float | None:
        """The upper bound as the info message sends it (None if unbounded)."""
        return self.hi

    def interval(self) -> str:
        """The bounds in words: "in [0.0, 5.0]", "> 0", "<= 10", or ""."""
        if self.lo is not None and self.hi is not None:
            left, right = ("(" if self.lo_open else "["), (")" if self.hi_open else "]")
            return f"in {left}{self.lo}, {self.hi}{right}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return ""

    def violation(self, value: float) -> str | None:
        """Why ``value`` is refused ("must be > 0, got -1.0"), or None if it is accepted."""
        if isinstance(value, float) and not math.isfinite(value):
            return f"must be finite, got {value}"  # (an int is finite, however large)
        lo, hi = self.lo, self.hi
        low = lo is not None and (value <= lo if self.lo_open else value < lo)
        high = hi is not None and (value >= hi if self.hi_open else value > hi)
        return f"must be {self.interval()}, got {value}" if low or high else None

    def gui_range(self, default_step: float = 0.01) -> tuple[float | None, float | None, float]:
        """(min, max, step) for a GUI input: the slider range if declared, else the bounds,
        with an open lower bound moved in by one step."""
        step = self.step if self.step is not None else default_step
        if self.slider is not None:
            return self.slider[0], self.slider[1], step
        lo = None if self.lo is None else self.lo + (step if self.lo_open else 0.0)
        hi = None if self.hi is None else self.hi - (step if self.hi_open else 0.0)
        return lo, hi, step

    def describe(self) -> str:
        """Unit, bounds and choices in a few words, for the docs ("s, in [0.0, 5.0]")."""
        parts = [self.unit] if self.unit else []
        if self.choices:
            parts.append(" / ".join(f"`{c}`" for c in self.choices))
        if self.interval():
            parts.append(self.interval())
        return ", ".join(parts)


def param(
    default: Any = _MISSING,
    *,
    default_factory: Callable[[], Any] | None = None,
    unit: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] = (),
    length: int | str | None = None,
    doc: str = "",
    slider: tuple[float, float] | None = None,
    step: float | None = None,
) -> Any:
    """A dataclass field carrying a :class:`Param` (``gt``/``ge`` and ``lt``/``le``: the bounds)."""
    if gt is not None and ge is not None or lt is not None and le is not None:
        raise TypeError("give at most one lower bound (gt or ge) and one upper bound (lt or le)")
    spec = Param(
        unit=unit,
        lo=gt if gt is not None else ge,
        hi=lt if lt is not None else le,
        lo_open=gt is not None,
        hi_open=lt is not None,
        choices=tuple(choices),
        length=length,
        doc=doc,
        slider=slider,
        step=step,
    )
    metadata = {META_KEY: spec}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def param_of(field: dataclasses.Field) -> Param:
    """The :class:`Param` of a dataclass field (an empty one if it declares none)."""
    return field.metadata.get(META_KEY, Param())


def params(cls: Any) -> dict[str, Param]:
    """Field name -> :class:`Param` of a dataclass (class or instance), in field order."""
    return {f.name: param_of(f) for f in dataclasses.fields(cls)}


def check_params(obj: Any, error: type[Exception] = ConfigError) -> None:
    """Check every field of dataclass ``obj`` against its :class:`Param`: numbers (also each
    element of a list) against the bounds, strings against the choices. None is skipped (an
    optional field left out). Raises ``error('<field> must be ...')`` on the first failure."""
    for f in dataclasses.fields(obj):
        spec = f.metadata.get(META_KEY)
        if spec is None:
            continue
        value = getattr(obj, f.name)
        if value is None:
            continue
        message = violation_of(spec, value, f.name)
        if message is not None:
            raise error(message)


def violation_of(spec: Param, value: Any, name: str) -> str | None:
    """``'<name> must be ...'`` if ``value`` breaks ``spec``, else None."""
    if isinstance(value, str):
        if spec.choices and value not in spec.choices:
            return f"{name} must be one of {', '.join(spec.choices)}, got {value!r}"
        return None
    if isinstance(value, (list, tuple)):
        for i, x in enumerate(value):
            why = violation_of(spec, x, f"{name}[{i}]")
            if why is not None:
                return why
        return None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        why = spec.violation(value)
        return None if why is None else f"{name} {why}"
    return None


# --- a dataclass from a JSON object, by its type hints and params ---------------------------
def short_repr(value: Any) -> str:
    """``repr(value)``, cut at 40 characters (error messages echo what they refuse)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _number(value: Any, name: str, error: type[Exception]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{name} must be a number, got {type(value).__name__}")
    try:
        x = float(value)
    except OverflowError:
        raise error(f"{name} must be finite, got an integer of {len(str(value))} digits") from None
    if not math.isfinite(x):
        raise error(f"{name} must be finite, got {x}")
    return x


def json_value(
    value: Any, hint: Any, spec: Param, name: str, n: int, error: type[Exception]
) -> Any:
    """Convert one JSON value to a field of type ``hint`` (float, int, bool, str, a tuple of
    floats, a ``dict`` of gains, an optional of these); ``error`` names ``name`` otherwise.
    A list of length "n" must have ``n`` elements."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return json_value(value, inner[0], spec, name, n, error)
    if hint is float:
        return _number(value, name, error)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise error(f"{name} must be an integer, got {type(value).__name__}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise error(f"{name} must be true or false, got {short_repr(value)}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise error(f"{name} must be a string, got {type(value).__name__}")
        return value
    if typing.get_origin(hint) is tuple:
        want = n if spec.length == "n" else spec.length
        if not isinstance(value, list) or (want is not None and len(value) != want):
            count = "" if want is None else f"{want} "
            raise error(f"{name} must be a list of {count}numbers")
        out = []
        for i, x in enumerate(value):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise error(f"{name}[{i}] must be a finite number, got {short_repr(x)}")
            out.append(_number(x, f"{name}[{i}]", error))
        return tuple(out)
    if typing.get_origin(hint) is dict or hint is dict:
        return gain_values(value, name, error)
    return value  # Any: passed through (a command's id)


def gain_values(value: Any, name: str, error: type[Exception]) -> dict[str, Any]:
    """``{field: number or non-empty list of numbers}`` (the gains' own dataclass checks the
    fields and bounds later); an integer stays an integer (e.g. ``neurons``)."""
    if not isinstance(value, dict):
        raise error(f"{name} must be an object {{field: value}}")
    out: dict[str, Any] = {}
    for key, x in value.items():
        if isinstance(x, list):
            if not x:
                raise error(f"gain {key} must be finite numbers")
            out[key] = tuple(_number(v, f"gain {key}", error) for v in x)
        elif isinstance(x, int) and not isinstance(x, bool):
            _number(x, f"gain {key}", error)
            out[key] = x
        else:
            out[key] = _number(x, f"gain {key}", error)
    return out


def from_json(
    cls: Any,
    obj: dict[str, Any],
    *,
    n: int,
    error: type[Exception],
    label: str,
    skip: tuple[str, ...] = (),
    **extra: Any,
) -> Any:
    """Build dataclass ``cls`` from JSON object ``obj``: unknown fields, missing required
    ones, wrong types and shapes raise ``error`` (prefixed by nothing: the message names the
    field; ``label`` names the whole, e.g. the command type). Fields in ``skip`` are left to
    ``extra``. Bounds are checked by the class itself on construction (:func:`check_params`)."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name not in skip}
    unknown = sorted(set(obj) - set(fields) - set(skip))
    if unknown:
        raise error(f"{label}: unknown field(s) {', '.join(short_repr(u)[1:-1] for u in unknown)}")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in obj:
            if f.default is _MISSING and f.default_factory is _MISSING:
                raise error(f"{label} needs {name}")
            continue
        kwargs[name] = json_value(obj[name], hints[name], param_of(f), name, n, error)
    return cls(**kwargs, **extra)
