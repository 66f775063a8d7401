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
``<p>/cmd``           * -> sim   a command: one dataclass per type in :mod:`teleop_live.commands`
====================  =========  ============================================================
"""

from __future__ import annotations

import json
from typing import Any

from teleop_live.commands import (
    COMMAND_TYPES,
    COMMANDS,
    MAX_DELAY,
    SCHEMA_VERSION,
    Command,
    CommandError,
    command_table,
)
from teleop_live.commands import parse_command as parse_object

__all__ = [
    "CMD", "COMMANDS", "COMMAND_TYPES", "DEFAULT_PREFIX", "EVENT", "EVENT_KINDS", "INFO",
    "MAX_DELAY", "SCHEMA_VERSION", "STATE", "STATE_SCALARS", "STATE_VECTORS", "Command",
    "CommandError", "command_table", "decode", "encode", "key", "parse_command",
]  # fmt: skip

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
    "xi_norm_m", "xi_norm_s",  # ||xi|| per side
    "rtf",  # real-time factor over the last second
    "lag",  # wall time minus simulated time (speed-corrected), s
    "speed",  # commanded speed factor
)  # fmt: skip

EVENT_KINDS = ("error", "violation", "warning", "info")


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
