"""Hostile commands: a seeded generator over the whole command grammar, every one of them bad.

Used by ``teleop-live bench flood`` and by the fuzz test (``tests/test_live_flood.py``). Each
payload breaks the grammar of :mod:`teleop_live.wire.commands` in at least one way, so a server
that applies nothing it should refuse changes no setting under any number of them:

- not JSON: binary garbage, invalid UTF-8, truncated text, ``NaN``/``Infinity`` literals;
- not a command: arrays, numbers, strings, ``null`` at the top; 5,000-deep nesting;
- oversized: arrays of up to 20,000 numbers, strings of 100 kB (over the size limit);
- wrong version, unknown type, unknown fields, missing required fields;
- each field of each command type given a value of the wrong type or shape, out of its
  bounds, non-finite (``1e999``), or too long;
- path tricks for ``scenario`` (``../``, absolute paths, NUL bytes, 10 kB names);
- hostile ``id`` values (NaN, infinity, 10 kB strings, deep structures) on otherwise bad
  commands.

:func:`hostile` returns ``(payload, id)``: the ``id`` the answer should echo (a string unique
to the payload), or None when the payload cannot carry a readable one.
"""

from __future__ import annotations

import dataclasses
import json
import random
import typing
from collections.abc import Iterator
from typing import Any

from teleop_live.live.guard import LENIENT_BYTES
from teleop_live.wire.commands import (
    COMMAND_TYPES,
    SCHEMA_VERSION,
    CommandError,
    command_params,
    parse_command,
)

_BAD_VALUES: tuple[Any, ...] = (
    "abc", "", True, False, None, {}, {"x": 1}, [], [[1]], [None], ["1"], -1, 0, 1e308,
    -1e308, 10**40, 2**63, "NaN", [1.0] * 300, "x" * 300,
)  # fmt: skip
_RAW_NON_FINITE = ("NaN", "Infinity", "-Infinity", "1e999", "-1e999")


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode()


def _with_raw(obj: dict[str, Any], field: str, raw: str) -> bytes:
    """``obj`` with ``field`` set to the raw (non-JSON) text ``raw``."""
    body = dict(obj)
    body[field] = "__RAW__"
    return _dumps(body).replace(b'"__RAW__"', raw.encode())


def _length(spec_length: int | str | None, n: int) -> int:
    """A list field's length: n for "n", else the declared one (3 if none)."""
    if spec_length == "n":
        return n
    return spec_length if isinstance(spec_length, int) else 3


def _valid_value(spec_length: Any, hint: Any, n: int) -> Any:
    """A value of the right type (used beside a broken field, so that the break decides)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)] or [hint]
    inner = args[0]
    if inner is bool:
        return True
    if inner is float:
        return 0.1
    if inner is int:
        return 1
    if inner is str:
        return "no_such_preset"  # a scenario name the server refuses (no preset of that name)
    if typing.get_origin(inner) is tuple:
        return [0.0] * _length(spec_length, n)
    if typing.get_origin(inner) is dict or inner is dict:
        return {}
    return None


def _broken_field(rng: random.Random, kind: str, n: int) -> tuple[dict[str, Any], str]:
    """A command of type ``kind`` with one field broken; (body, what was broken)."""
    cls = COMMAND_TYPES[kind]
    specs = command_params(cls)
    hints = typing.get_type_hints(cls)
    body: dict[str, Any] = {"type": kind}
    fields = [f for f in dataclasses.fields(cls) if f.name in specs]
    for f in fields:
        body[f.name] = _valid_value(specs[f.name].length, hints[f.name], n)
    if not fields:  # pause, resume, reset: only an unknown field can break them
        body[rng.choice(["x", "T_m", "__proto__", "id2"])] = rng.choice(_BAD_VALUES)
        return body, "unknown field"
    f = rng.choice(fields)
    spec, hint = specs[f.name], hints[f.name]
    choice = rng.randrange(6)
    if choice == 0 and (spec.lo is not None or spec.hi is not None):
        lo = spec.lo if spec.lo is not None else 0.0
        hi = spec.hi if spec.hi is not None else lo
        value: Any = rng.choice([lo - 1.0, hi + 1.0, lo - 1e9, hi * 10 + 1])
        if spec.lo is None:
            value = hi + 1.0
        if spec.hi is None:
            value = lo - 1.0
        if typing.get_origin(hint) is tuple or "tuple" in str(hint):
            value = [value] * _length(spec.length, n)
        body[f.name] = value
        return body, f"{f.name} out of bounds"
    if choice == 1 and spec.length is not None:
        want = _length(spec.length, n)
        body[f.name] = [0.0] * rng.choice([0, max(0, want - 1), want + 1, 200])
        return body, f"{f.name} of the wrong length"
    if choice == 2 and spec.choices:
        body[f.name] = rng.choice(["", "NONE", "reseed ", "x" * 100, "../none"])
        return body, f"{f.name} not a choice"
    if choice == 3:
        del body[f.name]
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            return body, f"{f.name} missing"
        body["unknown_" + f.name] = 1  # an optional field left out is fine: add a wrong one
        return body, "unknown field"
    if choice == 4 and kind == "scenario":
        body.pop("name", None)
        body["path"] = rng.choice([
            "../../etc/passwd", "/etc/shadow", "..", "/", "a\x00b.toml", "~/.ssh/id_rsa",
            "x" * 10_000, "web_config/../../../etc/hosts", "\\\\server\\share\\x.toml",
        ])  # fmt: skip
        return body, "path trick"
    wrong = rng.choice(_BAD_VALUES)
    base = typing.get_args(hint)[0] if typing.get_args(hint) else hint
    right = _valid_value(spec.length, hint, n)
    if wrong == right or (
        base is float and type(wrong) in (int, float) and not isinstance(wrong, bool)
    ):
        wrong = "abc"
    if base is str and isinstance(wrong, str) and len(wrong) < 300:
        wrong = 12
    if kind in ("gains", "controller") and f.name == "gains":
        wrong = rng.choice([{"K1": "abc"}, {"K1": []}, {"K1": None}, {"K1": [[1]]}, "K1", [1]])
    body[f.name] = wrong
    return body, f"{f.name} of the wrong type"


def _refused_body(rng: random.Random, kinds: list[str], n: int) -> dict[str, Any]:
    """A broken command the parser refuses, or a ``scenario`` one the server refuses (a name
    that is no preset, a path outside every ``--scenario-dir``)."""
    while True:
        body, _ = _broken_field(rng, rng.choice(kinds), n)
        if body["type"] == "scenario":
            return body
        try:
            parse_command(body, n)
        except CommandError:
            return body


def hostile(rng: random.Random, i: int, n: int) -> tuple[bytes, str | None]:
    """The ``i``-th hostile payload for an arm of ``n`` joints; (payload, echoed id or None)."""
    cid = f"flood-{i}"
    kinds = list(COMMAND_TYPES)
    pick = rng.randrange(100)
    if pick < 50:  # a broken field of a real command type: the grammar's bulk
        body = _refused_body(rng, kinds, n)
        body["id"] = cid
        payload = _dumps(body)
        # a long wrong string (a str field's) makes it too long to read again for the id
        return payload, (cid if len(payload) <= LENIENT_BYTES else None)
    if pick < 56:  # a non-finite literal somewhere (not JSON; the id stays readable, in a
        # payload short enough for the guard to read again leniently)
        body = _refused_body(rng, kinds, n)
        body["id"] = cid
        field = rng.choice([k for k in body if k != "id"] + ["extra"])
        payload = _with_raw(body, field, rng.choice(_RAW_NON_FINITE))
        return payload, (cid if len(payload) <= LENIENT_BYTES else None)
    if pick < 62:  # a hostile id on a bad command: answered with a marker
        body = {"type": rng.choice(kinds + ["nope"]), "bogus": 1}
        raw = rng.choice(["NaN", "Infinity", "-Infinity", "1e999"])
        return _with_raw(body, "id", raw), None
    if pick < 66:
        body = {"type": "pause", "bogus": 1}
        body["id"] = rng.choice(["x" * 10_000, [[[[[1]]]]], {"a": {"b": {"c": [1]}}}, [0] * 500])
        return _dumps(body), None
    if pick < 70:  # wrong version or type
        body = {"type": rng.choice(kinds), "v": rng.choice([0, 2, "1", True, None, 1.5]),
                "id": cid}  # fmt: skip
        if rng.random() < 0.5:
            body = {"type": rng.choice(["", "PAUSE", "pause ", "__init__", 7, None, ["pause"]]),
                    "id": cid}  # fmt: skip
        return _dumps(body), cid
    if pick < 74:  # not an object at the top
        return _dumps(rng.choice([[], [1, 2], 3, "pause", None, True, [{"type": "pause"}]])), None
    if pick < 78:  # deep nesting
        depth = rng.choice([50, 1000, 5000])
        if rng.random() < 0.5:
            return b"[" * depth + b"]" * depth, None
        body = b'{"type":"pause","id":"' + cid.encode() + b'","x":'
        nested = body + b"[" * depth + b"]" * depth + b"}"
        return nested, (cid if depth < 500 else None)  # deeper: no parser reads the id
    if pick < 83:  # oversized
        count = rng.choice([2_000, 5_000, 20_000])
        return _dumps({"type": "human_force", "fh": [rng.random() for _ in range(count)],
                       "id": cid}), None  # fmt: skip
    if pick < 86:
        return _dumps({"type": "scenario", "name": "x" * 100_000, "id": cid}), None
    if pick < 92:  # binary garbage, invalid UTF-8, truncated JSON, empty
        which = rng.randrange(4)
        if which == 0:
            return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))), None
        if which == 1:
            return b'{"type":"pause","id":"\xff\xfe"}', None
        if which == 2:
            text = _dumps({"type": "delay", "T_m": 0.3, "id": cid})
            return text[: rng.randrange(1, len(text) - 1)], None
        return b"", None
    # a string with a lone surrogate escape, a duplicate key, a huge integer
    which = rng.randrange(3)
    if which == 0:
        return b'{"type":"pause","x":"\\ud800","id":"' + cid.encode() + b'"}', None
    if which == 1:
        return b'{"type":"speed","factor":2,"factor":"abc","id":"' + cid.encode() + b'"}', cid
    return _dumps({"type": "step", "n": 10**400, "id": cid}), cid


def hostile_stream(seed: int, n: int) -> Iterator[tuple[bytes, str | None]]:
    """Hostile payloads without end, reproducible from ``seed``."""
    rng = random.Random(seed)
    i = 0
    while True:
        yield hostile(rng, i, n)
        i += 1


assert SCHEMA_VERSION == 1  # the generator's version cases assume it
