"""The wire schema shared by the simulation server and the dashboard (and any Zenoh client).

Everything on the bus is a UTF-8 JSON object with a schema version ``"v"`` and a ``"type"``.
This module is the only thing the simulation side and the dashboard side share: it imports
neither. docs/zenoh.md documents the same keys and fields.

The keys (``<prefix>/state``, ``info``, ``event``, ``cmd``, ``recording``; the prefix is
``teleop`` by default), their directions and payloads are documented in docs/zenoh.md, "Keys";
:func:`key` builds them.
"""

from __future__ import annotations

import json
from typing import Any

import msgspec

from teleop_live.core.params import MAX_DELAY, RECOVERY_METHODS
from teleop_live.wire.commands import (
    COMMAND_TYPES,
    COMMANDS,
    SCHEMA_VERSION,
    Command,
    CommandError,
    command_table,
)
from teleop_live.wire.commands import parse_command as parse_object

__all__ = [
    "CMD", "COMMANDS", "COMMAND_TYPES", "DEFAULT_PREFIX", "EVENT", "EVENT_KINDS", "INFO",
    "MAX_DELAY", "RECORDING", "RECOVERY_METHODS", "SCHEMA_VERSION", "STATE", "STATE_SCALARS",
    "STATE_VECTORS", "Command", "CommandError", "command_table", "decode", "encode", "key",
    "parse_command",
]  # fmt: skip

DEFAULT_PREFIX = "teleop"

STATE = "state"
INFO = "info"
EVENT = "event"
CMD = "cmd"
RECORDING = "recording"

#: Arrays in a state message, each a list of n floats (joint order of the URDF).
STATE_VECTORS = (
    "qm", "dqm", "qs", "dqs",
    "qm_delayed",  # q_m(t - T_m), the master as the slave sees it (its lagged reference r
    # when ref_lag > 0: what e_s is taken against)
    "qs_delayed",  # q_s(t - T_s), the slave as the master sees it (or its lagged r)
    "em", "es", "kam", "kbm", "kas", "kbs", "xim", "xis",
    "taum", "taus", "fh", "fe",
)  # fmt: skip
#: Scalars in a state message.
STATE_SCALARS = (
    "t",  # simulated time, s
    "Tm", "Ts",  # delays in force (age of the delivered sample), s
    "Tm_set", "Ts_set",  # the configured delays the delivered ones slew towards, s
    "xi_norm_m", "xi_norm_s",  # ||xi|| per side
    "fh_norm", "fe_norm",  # ||F_h||, ||F_e||: the hand's and the slave's joint torques, N m
    "po_m", "po_s",  # the passivity observer: energy in at the master's, the slave's port, J
    "rtf",  # real-time factor over the last second
    "lag",  # wall time minus simulated time (speed-corrected), s
    "speed",  # commanded speed factor
)  # fmt: skip

EVENT_KINDS = ("error", "violation", "recovery", "warning", "info", "recording", "link")


def key(prefix: str, name: str) -> str:
    """The key expression ``<prefix>/<name>``."""
    return f"{prefix.rstrip('/')}/{name}"


def _enc_hook(obj: Any) -> Any:
    """What msgspec cannot encode itself but json could: numpy scalars (np.float64 is a float
    subclass), other float and int subclasses."""
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, int):
        return int(obj)
    item = getattr(obj, "item", None)  # a numpy scalar
    if callable(item) and getattr(obj, "shape", None) == ():
        return item()
    raise TypeError(f"Object of type {type(obj).__name__} is not JSON serializable")


_ENCODER = msgspec.json.Encoder(enc_hook=_enc_hook)


def encode(msg: dict[str, Any]) -> bytes:
    """JSON-encode a message, adding the schema version. NaN is not valid JSON: refused
    (ValueError).

    msgspec writes the same JSON as ``json.dumps(..., separators=(",", ":"))``, some ten
    times faster (``teleop-live bench encode``): the same keys in the same order, the same
    types, and every float parses back to the same double; only the spelling of some floats
    differs (``0.0000648`` for ``6.48e-05``) and non-ASCII text is UTF-8, not ``\\u`` escapes.
    msgspec writes NaN and infinities as ``null``, so a message that has a ``null`` is
    checked with ``json`` (the state message has none: the check costs nothing there).
    """
    body = {"v": SCHEMA_VERSION, **msg}
    out = _ENCODER.encode(body)
    if b"null" in out:
        json.dumps(body, allow_nan=False, default=_enc_hook)  # ValueError on NaN or infinity
    return out


def decode(payload: bytes | bytearray | memoryview) -> dict[str, Any]:
    """Decode one message; raises :class:`CommandError` if it is not a JSON object."""
    try:
        obj = json.loads(bytes(payload).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:  # JSONDecodeError; an int of 4300+ digits
        raise CommandError(f"payload is not UTF-8 JSON: {exc}") from None
    except RecursionError:
        raise CommandError("payload is not UTF-8 JSON: nested too deeply") from None
    if not isinstance(obj, dict):
        raise CommandError("payload must be a JSON object")
    return obj


def parse_command(payload: bytes | bytearray | memoryview | dict[str, Any], n: int) -> Command:
    """Decode (if bytes) and validate a command for an arm with ``n`` joints.

    Returns an instance of its class in :data:`COMMAND_TYPES`; raises nothing but
    :class:`CommandError`, whatever the payload.
    """
    obj = payload if isinstance(payload, dict) else decode(payload)
    return parse_object(obj, n)
