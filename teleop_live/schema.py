"""The wire schema shared by the simulation server and the dashboard (and any Zenoh client).

Everything on the bus is a UTF-8 JSON object with a schema version ``"v"`` and a ``"type"``.
This module is the only thing the simulation side and the dashboard side share: it imports
neither. The README's "Zenoh interface" section documents the same keys and fields.

Key expressions, under a prefix (default ``teleop``):

====================  =========  ============================================================
key                   direction  payload
====================  =========  ============================================================
``<p>/state``         sim -> *   :data:`STATE` at a fixed rate (60 Hz default)
``<p>/info``          sim -> *   :data:`INFO` on start, reset, scenario or controller change;
                                 also answered as a Zenoh queryable on the same key
``<p>/event``         sim -> *   :data:`EVENT`: error, violation, warning, info
``<p>/cmd``           * -> sim   a command (see :data:`COMMANDS`)
====================  =========  ============================================================
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

SCHEMA_VERSION = 1
DEFAULT_PREFIX = "teleop"

STATE = "state"
INFO = "info"
EVENT = "event"
CMD = "cmd"

#: Arrays in a state message, each a list of n floats (joint order of the URDF).
STATE_VECTORS = (
    "qm", "dqm", "qs", "dqs",
    "qm_delayed",  # q_m(t - T_m): the master as the slave sees it
    "qs_delayed",  # q_s(t - T_s): the slave as the master sees it
    "em", "es", "kam", "kbm", "kas", "kbs", "xim", "xis",
    "taum", "taus", "fh", "fe",
)  # fmt: skip
#: Scalars in a state message.
STATE_SCALARS = (
    "t",  # simulated time, s
    "Tm", "Ts",  # delays in force (age of the delivered sample), s
    "Tm_set", "Ts_set",  # the configured delays the delivered ones slew towards, s
    "xi_norm_m", "xi_norm_s",  # ||xi|| per side
    "rtf",  # real-time factor over the last second
    "lag",  # wall time minus simulated time (speed-corrected), s
    "speed",  # commanded speed factor
)  # fmt: skip

EVENT_KINDS = ("error", "violation", "recovery", "warning", "info")

#: ``[controller] recovery`` methods (teleop_live/recovery.py METHODS, kept equal by a test).
RECOVERY_METHODS = ("none", "reseed")


def key(prefix: str, name: str) -> str:
    """The key expression ``<prefix>/<name>``."""
    return f"{prefix.rstrip('/')}/{name}"


def encode(msg: dict[str, Any]) -> bytes:
    """JSON-encode a message, adding the schema version. NaN is not valid JSON: refused."""
    return json.dumps({"v": SCHEMA_VERSION, **msg}, allow_nan=False, separators=(",", ":")).encode()


def decode(payload: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Decode one message; raises :class:`CommandError` if it is not a JSON object."""
    try:
        obj = json.loads(bytes(payload).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CommandError(f"payload is not UTF-8 JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise CommandError("payload must be a JSON object")
    return obj


class CommandError(ValueError):
    """A command that cannot be applied; the message names the problem."""


# --- commands ---------------------------------------------------------------------------
#: Command type -> one-line description (the README lists the same table).
COMMANDS: dict[str, str] = {
    "human_force": 'F_h from sliders: {"fh": [n floats, N m]} (added to the scenario force)',
    "handle": 'drag handle: {"active": bool, "target": [x, y, z] m, "stiffness": N/m (opt.)}',
    "delay": (
        'any of {"T_m", "T_s", "jitter_m", "jitter_s"} (s), {"loss_m", "loss_s"} in [0, 1), '
        '{"max_delay_rate"} in [0, 0.99] s/s'
    ),
    "controller": (
        '{"name": str, "gains": {field: value} (opt.), "recovery": "none"|"reseed" (opt.)}'
    ),
    "gains": '{"gains": {field: value}} for the active controller',
    "envelope": 'any of {"k0", "k_inf", "l"} (all bounds, both sides)',
    "torque_limit": '{"value": N m, or 0 for none}',
    "pause": "{}",
    "resume": "{}",
    "reset": "{}",
    "step": '{"n": int >= 1} single steps while paused (default 1)',
    "speed": '{"factor": float in (0, 10]}',
    "scenario": '{"name": preset name} or {"path": TOML file}',
    "publish": '{"every_sample": bool} publish every simulated sample instead of 60 Hz',
}

MAX_DELAY = 5.0  # s; the channel's history is sized for it


@dataclass(frozen=True)
class Command:
    """A validated command: its type and its checked arguments."""

    type: str
    args: dict[str, Any]
    id: Any = None


def _number(
    obj: dict[str, Any], name: str, lo: float, hi: float, *, lo_open: bool = False
) -> float:
    value = obj[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CommandError(f"{name} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise CommandError(f"{name} must be finite, got {value}")
    if value < lo or value > hi or (lo_open and value == lo):
        bracket = "(" if lo_open else "["
        raise CommandError(f"{name} must be in {bracket}{lo}, {hi}], got {value}")
    return value


def _vector(obj: dict[str, Any], name: str, n: int, length: int | None = None) -> list[float]:
    value = obj[name]
    want = n if length is None else length
    if not isinstance(value, list) or len(value) != want:
        raise CommandError(f"{name} must be a list of {want} numbers")
    out = []
    for i, x in enumerate(value):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
            raise CommandError(f"{name}[{i}] must be a finite number, got {x!r}")
        out.append(float(x))
    return out


def _only(obj: dict[str, Any], allowed: set[str], kind: str) -> None:
    extra = sorted(set(obj) - allowed - {"v", "type", "id"})
    if extra:
        raise CommandError(f"{kind}: unknown field(s) {', '.join(extra)}")


def parse_command(payload: bytes | bytearray | memoryview | dict[str, Any], n: int) -> Command:
    """Validate a command for an arm with ``n`` joints.

    Checks the schema version, the type, every field's presence, type, shape, finiteness and
    range. Gains and scenario names are checked by the server, which knows them.
    """
    obj = payload if isinstance(payload, dict) else decode(payload)
    version = obj.get("v", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise CommandError(
            f"schema version {version!r} is not supported (this is {SCHEMA_VERSION})"
        )
    kind = obj.get("type")
    if not isinstance(kind, str) or kind not in COMMANDS:
        raise CommandError(f"unknown command type {kind!r}; known: {', '.join(COMMANDS)}")
    args: dict[str, Any] = {}
    if kind == "human_force":
        _only(obj, {"fh"}, kind)
        if "fh" not in obj:
            raise CommandError("human_force needs fh")
        args["fh"] = _vector(obj, "fh", n)
        if max(abs(x) for x in args["fh"]) > 1e3:
            raise CommandError("fh must be within +-1000 N m")
    elif kind == "handle":
        _only(obj, {"active", "target", "stiffness"}, kind)
        active = obj.get("active")
        if not isinstance(active, bool):
            raise CommandError("handle needs active: true or false")
        args["active"] = active
        if active:
            if "target" not in obj:
                raise CommandError("an active handle needs target")
            args["target"] = _vector(obj, "target", n, length=3)
        if "stiffness" in obj:
            args["stiffness"] = _number(obj, "stiffness", 0.0, 1e4, lo_open=True)
    elif kind == "delay":
        fields = {"T_m", "T_s", "jitter_m", "jitter_s", "loss_m", "loss_s", "max_delay_rate"}
        _only(obj, fields, kind)
        if not fields & set(obj):
            raise CommandError("delay needs at least one of " + ", ".join(sorted(fields)))
        for name in ("T_m", "T_s", "jitter_m", "jitter_s"):
            if name in obj:
                args[name] = _number(obj, name, 0.0, MAX_DELAY)
        for name in ("loss_m", "loss_s", "max_delay_rate"):
            if name in obj:
                args[name] = _number(obj, name, 0.0, 0.99)
    elif kind == "controller":
        _only(obj, {"name", "gains", "recovery"}, kind)
        if not isinstance(obj.get("name"), str):
            raise CommandError("controller needs name (a string)")
        args["name"] = obj["name"]
        args["gains"] = _gains(obj.get("gains", {}))
        if "recovery" in obj:
            if obj["recovery"] not in RECOVERY_METHODS:
                raise CommandError(
                    f"recovery must be one of {', '.join(RECOVERY_METHODS)}, "
                    f"got {obj['recovery']!r}"
                )
            args["recovery"] = obj["recovery"]
    elif kind == "gains":
        _only(obj, {"gains"}, kind)
        if "gains" not in obj:
            raise CommandError("gains needs gains")
        args["gains"] = _gains(obj["gains"])
    elif kind == "envelope":
        fields = {"k0", "k_inf", "l"}
        _only(obj, fields, kind)
        if not fields & set(obj):
            raise CommandError("envelope needs at least one of k0, k_inf, l")
        for name in ("k0", "k_inf"):
            if name in obj:
                args[name] = _number(obj, name, 0.0, 100.0, lo_open=True)
        if "l" in obj:
            args["l"] = _number(obj, "l", 0.0, 100.0)
    elif kind == "torque_limit":
        _only(obj, {"value"}, kind)
        if "value" not in obj:
            raise CommandError("torque_limit needs value")
        args["value"] = _number(obj, "value", 0.0, 1e4)
    elif kind in ("pause", "resume", "reset"):
        _only(obj, set(), kind)
    elif kind == "step":
        _only(obj, {"n"}, kind)
        steps = obj.get("n", 1)
        if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 100_000:
            raise CommandError("step n must be an integer in [1, 100000]")
        args["n"] = steps
    elif kind == "speed":
        _only(obj, {"factor"}, kind)
        if "factor" not in obj:
            raise CommandError("speed needs factor")
        args["factor"] = _number(obj, "factor", 0.0, 10.0, lo_open=True)
    elif kind == "scenario":
        _only(obj, {"name", "path"}, kind)
        if ("name" in obj) == ("path" in obj):
            raise CommandError("scenario needs exactly one of name or path")
        field = "name" if "name" in obj else "path"
        if not isinstance(obj[field], str) or not obj[field]:
            raise CommandError(f"scenario {field} must be a non-empty string")
        args[field] = obj[field]
    elif kind == "publish":
        _only(obj, {"every_sample"}, kind)
        if not isinstance(obj.get("every_sample"), bool):
            raise CommandError("publish needs every_sample: true or false")
        args["every_sample"] = obj["every_sample"]
    return Command(kind, args, obj.get("id"))


def _gains(value: Any) -> dict[str, float | list[float]]:
    if not isinstance(value, dict):
        raise CommandError("gains must be an object {field: value}")
    out: dict[str, float | list[float]] = {}
    for name, x in value.items():
        if isinstance(x, list):
            if not x or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in x
            ):
                raise CommandError(f"gain {name} must be finite numbers")
            out[name] = [float(v) for v in x]
        elif isinstance(x, bool) or not isinstance(x, (int, float)):
            raise CommandError(f"gain {name} must be a number, got {type(x).__name__}")
        elif not math.isfinite(float(x)):
            raise CommandError(f"gain {name} must be finite, got {x}")
        else:
            out[name] = int(x) if isinstance(x, int) else float(x)
    return out
