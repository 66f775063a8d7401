"""The one parameter system: fields declared once with their bounds, unit and doc, and the
converters that build frozen dataclasses from a TOML table or a JSON object.

``x: float = param(2.0, gt=0.0, unit="1/s")`` declares a field and its :class:`Param`. Everything
else derives from that one declaration: validation on construction (:func:`check_params`), the
parsing of a Zenoh command (:mod:`teleop_live.wire.schema`), the ``min``/``max``/``unit`` of the
info message, the dashboard's input ranges (:meth:`Param.gui_range`) and the tables of docs/
(:meth:`Param.describe`).

A quantity that several places accept (a loss probability, a delay's slew rate, the recovery
methods, an envelope bound) is declared once below as a :class:`Param` (:data:`LOSS`,
:data:`DELAY_RATE`, :data:`RECOVERY_METHODS` ...) and every field of it says
``param(..., like=LOSS)``: the scenario's sections, the commands and the dashboard then refuse
and accept the same values.

Two converters, one per source, since the sources differ: :func:`build` takes a TOML table (a
number for a one-element list, nested tables for nested dataclasses; errors prefixed by the
table's dotted path) and :func:`from_json` a JSON command (lists of exactly n, a gains object;
errors naming the field). The checks of hand-written ``__post_init__`` rules (:func:`check`,
:func:`in_range` ...) raise :class:`~teleop_live.core.errors.ConfigError` in the same words as
:meth:`Param.violation`.

This module imports nothing of the package but the errors: the simulation side and the
dashboard side may both use it.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math
import textwrap
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from teleop_live.core.errors import ConfigError

META_KEY = "teleop_live.param"
"""The key of a field's metadata under which its :class:`Param` is stored."""

_MISSING: Any = dataclasses.MISSING
T = TypeVar("T")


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
    paper: Any = None
    """For a practice option (a remedy the paper does not have): the value that gives the
    paper's law as written; None for every other field. The dashboard shows such a field as a
    switch between this value and :attr:`practice`."""
    practice: Any = None
    """For a practice option: the value its switch turns on (None: the field's default)."""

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


def bound(
    *,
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
    paper: Any = None,
    practice: Any = None,
) -> Param:
    """A :class:`Param` (``gt``/``ge`` and ``lt``/``le``: the bounds), for a field or a quantity
    several fields share."""
    if gt is not None and ge is not None or lt is not None and le is not None:
        raise TypeError("give at most one lower bound (gt or ge) and one upper bound (lt or le)")
    return Param(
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
        paper=paper,
        practice=practice,
    )


def param(
    default: Any = _MISSING,
    *,
    like: Param | None = None,
    default_factory: Callable[[], Any] | None = None,
    **spec: Any,
) -> Any:
    """A dataclass field carrying a :class:`Param`: the keywords of :func:`bound`, or a shared
    quantity ``like`` (its bounds, unit, choices), of which ``spec`` may set the doc, slider,
    step or length (not the bounds: a quantity has one)."""
    if like is None:
        made = bound(**spec)
    else:
        if spec.keys() & {"gt", "ge", "lt", "le", "choices"}:
            raise TypeError("a field like a shared quantity takes its bounds and choices")
        made = dataclasses.replace(like, **spec)
    metadata = {META_KEY: made}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


# --- the quantities several places accept, each declared once ---------------------------------
# The scenario's sections (teleop_live/spec/scenario.py), the commands
# (teleop_live/wire/commands.py), the
# server's settings and the dashboard declare their fields ``like`` these; a test
# (tests/test_params_shared.py) feeds the edges of each to the scenario and to the commands.
MAX_DELAY = 5.0
"""s: the longest delay a command may set, and the default ``[channel] max_delay`` (the
history the channel keeps); a scenario may raise its max_delay, the simulation refuses a
delay above the scenario's."""
DELAY = bound(unit="s", ge=0.0, le=MAX_DELAY)
"""A delay or a jitter a command sets."""
LOSS = bound(ge=0.0, le=0.99)
"""Probability that a sample is lost: [0, 0.99]. Closed, as DELAY_RATE, so that the bounds the
info message sends (min, max) are values the channel takes; 1 would be no link at all (the
split deployment's link-down, not a channel setting)."""
LOSS_MODELS = ("bernoulli", "gilbert_elliott")
"""How a direction loses samples: independently (``loss_m``), or in bursts (Gilbert-Elliott)."""
LOSS_MODEL = bound(choices=LOSS_MODELS)
"""``[channel] loss_model_m`` / ``loss_model_s`` and the delay command's."""
GE_P = bound(ge=0.0, le=1.0)
"""Gilbert-Elliott: probability per step of going from the good state to the bad one."""
GE_R = bound(gt=0.0, le=1.0)
"""Gilbert-Elliott: probability per step of leaving the bad state (> 0: bursts end; mean
burst 1/r steps)."""
GE_LOSS_BAD = bound(ge=0.0, le=1.0)
"""Gilbert-Elliott: loss probability in the bad state (1, Gilbert's model, is allowed: the
bad state ends)."""
JITTER_DISTS = ("uniform", "normal", "pareto")
"""The distributions of a jitter's extra delay (netem's)."""
JITTER_DIST = bound(choices=JITTER_DISTS)
"""``[channel] jitter_dist_m`` / ``jitter_dist_s`` and the delay command's."""
JITTER_ALPHA = bound(gt=1.0, le=100.0)
"""The shape alpha of a Pareto jitter (> 1: the mean J / (alpha - 1) is finite)."""
DELAY_RATE = bound(unit="s/s", ge=0.0, le=0.99)
"""The rate at which a delivered delay follows a change (0: at once); below 1, or a delay
could grow faster than time passes and the samples would arrive out of order."""
RECOVERY_METHODS = ("none", "reseed")
"""What the barrier law does at its barrier (teleop_live/maths/recovery.py)."""
RECOVERY = bound(choices=RECOVERY_METHODS)
"""``[controller] recovery`` and the controller command's ``recovery``."""
RECOVERY_MARGIN = bound(gt=0.0, lt=1.0)
"""||xi|| a recovery re-seeds the envelope to."""
ENVELOPE_BOUND = bound(unit="rad", gt=0.0, le=100.0)
"""k0 and k_inf of an envelope bound (8): > 0, and at most 100 rad (16 turns: no arm's)."""
ENVELOPE_RATE = bound(unit="1/s", ge=0.0, le=100.0)
"""l, the decay rate of an envelope bound (8)."""
TORQUE_LIMIT = bound(unit="N m", ge=0.0, le=1e4)
"""The saturation of every joint torque (0: none)."""
HUMAN_FORCE_MAX = 1000.0
"""N m (N for a ROS 2 wrench): the largest component of F_h set from outside."""
HUMAN_FORCE = bound(unit="N m", ge=-HUMAN_FORCE_MAX, le=HUMAN_FORCE_MAX)
"""A component of F_h set from outside (the sliders, ROS 2)."""
HANDLE_STIFFNESS_MAX = 1e4
"""N/m: the stiffest drag handle (the command's, and the dashboard's default)."""
HANDLE_STIFFNESS = bound(unit="N/m", gt=0.0, le=HANDLE_STIFFNESS_MAX)
"""K of the drag handle's spring."""
SPEED = bound(gt=0.0, le=10.0)
"""Simulated seconds per wall second."""
RECORDING_FORMATS = ("npz", "mcap")
"""The formats of a live session's recording (the ``record`` command)."""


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


# --- the checks of a hand-written __post_init__ (the words of Param.violation) ---------------
def check(ok: bool, field: str, message: str) -> None:
    """Raise ConfigError('<field> <message>') unless ``ok``."""
    if not ok:
        raise ConfigError(f"{field} {message}")


def finite(field: str, value: float) -> None:
    """Raise ConfigError unless ``value`` is finite."""
    check(math.isfinite(value), field, f"must be finite, got {value}")


def positive(field: str, *values: float) -> None:
    """Raise ConfigError unless every value is finite and > 0."""
    for v in values:
        finite(field, v)
        check(v > 0, field, f"must be > 0, got {v}")


def non_negative(field: str, *values: float) -> None:
    """Raise ConfigError unless every value is finite and >= 0."""
    for v in values:
        finite(field, v)
        check(v >= 0, field, f"must be >= 0, got {v}")


def in_range(field: str, value: float, lo: float, hi: float, *, open_lo=False, open_hi=False):
    """Raise ConfigError unless ``value`` lies in the interval."""
    finite(field, value)
    ok = (value > lo if open_lo else value >= lo) and (value < hi if open_hi else value <= hi)
    left, right = ("(" if open_lo else "["), (")" if open_hi else "]")
    check(ok, field, f"must be in {left}{lo}, {hi}{right}, got {value}")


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


# --- a dataclass from a TOML table, by its type hints -----------------------------------------
def _toml_value(value: Any, hint: Any, where: str) -> Any:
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
                return _toml_value(value, arg, where)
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
        return tuple(_toml_value(v, inner, f"{where}[{i}]") for i, v in enumerate(value))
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
    kwargs = {name: _toml_value(v, hints[name], f"{where}.{name}") for name, v in table.items()}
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
