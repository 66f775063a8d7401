"""The command guard (teleop_live/live/guard.py): budget, size, grammar, ids, no exception."""

from __future__ import annotations

import json
import random
from pathlib import Path

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleop_live.bench.hostile import hostile, hostile_stream
from teleop_live.live.guard import (
    ID_MARKER,
    MAX_COMMAND_BYTES,
    MAX_ID_BYTES,
    MAX_LIST,
    CommandGuard,
    Refusal,
    echoable_id,
)
from teleop_live.wire import commands, schema


def refused(payload: bytes | str, n: int = 2) -> Refusal:
    data = payload.encode() if isinstance(payload, str) else payload
    out = CommandGuard(n).parse(data)
    assert isinstance(out, Refusal), out
    return out


# --- what is accepted is what parse_command accepts -------------------------------------------
@pytest.mark.parametrize("kind", list(commands.COMMAND_TYPES))
def test_every_documented_example_passes(kind):
    body = {"type": kind, **commands.COMMAND_TYPES[kind].example, "id": "e1"}
    n = len(body.get("fh", [0.0, 0.0]))
    out = CommandGuard(n).parse(json.dumps(body).encode())
    assert not isinstance(out, Refusal), out
    assert out == schema.parse_command(json.dumps(body).encode(), n)


# --- size -------------------------------------------------------------------------------------
def test_an_oversized_payload_is_refused_unread():
    payload = json.dumps({"type": "human_force", "fh": [0.1] * 20_000, "id": "big"}).encode()
    assert len(payload) > MAX_COMMAND_BYTES
    r = refused(payload)
    assert r.message == (
        f"bad command: {len(payload)} bytes, over the limit of {MAX_COMMAND_BYTES}; not read"
    )
    assert r.id is None  # not read: no id to echo


def test_the_size_given_by_the_caller_decides_without_the_bytes():
    r = CommandGuard(2).parse(b"", size=MAX_COMMAND_BYTES + 1)
    assert isinstance(r, Refusal) and "over the limit" in r.message


# --- grammar: nesting, lengths, non-finite numbers --------------------------------------------
def test_deep_nesting_is_refused_without_recursion_error():
    assert "nested too deeply" in refused(b'{"a":' + b"[" * 1500 + b"]" * 1500 + b"}").message
    long = refused(b'{"a":' + b"[" * 5000 + b"]" * 5000 + b"}")  # over LENIENT_BYTES
    assert long.message.startswith("bad command: outside the command grammar")
    assert long.message.endswith("over 4096 to name the field")
    r = refused('{"type": "pause", "x": ' + "[" * 40 + "]" * 40 + ', "id": "d"}')
    assert r.message.startswith("bad command: x is outside the grammar")
    assert r.id == "d"


def test_a_list_longer_than_the_limit_names_the_field():
    r = refused(json.dumps({"type": "human_force", "fh": [0.0] * (MAX_LIST + 1), "id": 3}))
    assert r.message.startswith("bad command: fh is outside the grammar")
    assert f"length <= {MAX_LIST}" in r.message
    assert r.id == 3


def test_non_finite_literals_name_the_field_and_echo_the_id():
    r = refused(b'{"v": 1, "type": "delay", "T_s": NaN, "id": "bad"}')
    assert (r.message, r.id) == ("bad command: T_s must be finite, got nan", "bad")
    r = refused(b'{"type": "speed", "factor": 1e999, "id": "inf"}')
    assert (r.message, r.id) == ("bad command: factor must be finite, got inf", "inf")


def test_not_json_and_not_an_object():
    assert refused(b"\xff\xfe garbage").message.startswith("bad command: payload is not UTF-8 JSON")
    assert refused(b"not json").message.startswith("bad command: payload is not UTF-8 JSON")
    assert refused(b"[1, 2, 3]").message == "bad command: payload must be a JSON object"
    assert refused(b"").message.startswith("bad command: payload is not UTF-8 JSON")


# --- ids: echoed when they can be, a marker when not -------------------------------------------
@pytest.mark.parametrize(
    ("raw", "why"),
    [
        ("NaN", "its id nan is not a JSON number"),
        ("Infinity", "its id inf is not a JSON number"),
        ("-1e999", "its id -inf is not a JSON number"),
        (json.dumps("x" * 300), f"over the limit of {MAX_ID_BYTES}"),
        ('"\\ud800"', "its id cannot be encoded"),
    ],
)
def test_an_id_that_cannot_be_echoed_is_replaced_by_the_marker(raw, why):
    r = refused('{"type": "pause", "id": ' + raw + "}")
    assert r.id == ID_MARKER
    assert why in r.message
    msgspec.json.encode({"id": r.id, "message": r.message})  # the answer encodes


def test_echoable_ids():
    for value in ("abc", 7, 1.5, True, None, [1, "a"], {"k": 1}):
        assert echoable_id(value) == (value, None)
    assert echoable_id([1.0, float("nan")])[0] == ID_MARKER


# --- the budget -------------------------------------------------------------------------------
def test_the_budget_admits_a_burst_then_its_rate():
    guard = CommandGuard(2, rate=100.0, burst=10)
    guard.tick(0.0)
    assert sum(guard.admit() for _ in range(50)) == 10  # the burst, then nothing until a tick
    guard.tick(0.05)  # 50 ms at 100/s: 5 more
    assert sum(guard.admit() for _ in range(50)) == 5
    guard.tick(10.0)  # a quiet spell refills to the burst, not beyond
    assert sum(guard.admit() for _ in range(50)) == 10
    assert (guard.received, guard.admitted, guard.dropped) == (150, 25, 125)
    assert guard.take_dropped() == 125 and guard.take_dropped() == 0


def test_fractional_tokens_carry_over_ticks():
    guard = CommandGuard(2, rate=100.0, burst=1)
    guard.tick(0.0)
    assert guard.admit() and not guard.admit()
    admitted = 0
    for k in range(1, 101):  # 1 ms ticks for 100 ms: 0.1 token each, 10 commands in all
        guard.tick(k * 0.001)
        admitted += guard.admit()
    assert admitted == 10


# --- nothing raises, whatever arrives ---------------------------------------------------------
def test_the_hostile_generator_is_refused_without_exception():
    guard = CommandGuard(2)
    rng = random.Random(3)
    for i in range(3000):
        payload, cid = hostile(rng, i, 2)
        out = guard.parse(payload)
        if isinstance(out, Refusal):
            msgspec.json.encode({"id": out.id, "message": out.message})
            if cid is not None:
                assert out.id == cid, (payload[:200], out)
        else:  # passes the guard: a scenario that no preset or scenario-dir has
            assert isinstance(out, commands.LoadScenario), payload[:200]
            assert out.name in (None, "no_such_preset") or len(out.name) > 1000


def test_the_generator_is_reproducible():
    a, b = hostile_stream(5, 3), hostile_stream(5, 3)
    assert [next(a) for _ in range(200)] == [next(b) for _ in range(200)]


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda kids: (
        st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.binary(max_size=300))
def test_any_bytes_are_answered_not_raised(data):
    out = CommandGuard(2).parse(data)
    assert isinstance(out, Refusal | commands.Command)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(list(commands.COMMAND_TYPES)), st.dictionaries(st.text(max_size=10), JSON))
def test_any_json_object_is_answered_not_raised(kind, body):
    payload = json.dumps({"type": kind, **body}).encode()  # NaN and Infinity included
    out = CommandGuard(2).parse(payload)
    if isinstance(out, Refusal):
        msgspec.json.encode({"id": out.id, "message": out.message})


def test_the_docs_state_the_limits_in_force():
    from teleop_live.live import guard
    from teleop_live.live.config import ServerConfig

    text = (Path(__file__).resolve().parents[1] / "docs" / "zenoh.md").read_text(encoding="utf-8")
    section = text[text.index("## Limits and budget") :]
    config = ServerConfig()
    assert f"{config.command_rate:.0f} commands a second, bursts of {config.command_burst}" in (
        section
    )
    assert f"limit of {config.command_max_bytes}" in section
    assert f"at most {guard.MAX_FIELDS} fields" in section
    assert f"at most {guard.MAX_LIST} scalars" in section
    assert f"{guard.MAX_STRING:,} characters" in section
    assert f"over {guard.MAX_ID_BYTES} bytes" in section
    assert f'"id": "{guard.ID_MARKER}"' in section
    assert f"over {guard.LENIENT_BYTES:,} bytes is not read again" in section


def test_heavy_commands_have_a_budget_of_their_own():
    guard = CommandGuard(2)
    load = guard.parse(json.dumps({"type": "scenario", "name": "sandbox", "id": "s"}).encode())
    assert isinstance(load, commands.LoadScenario)
    assert commands.LoadScenario.budget is not None  # declared with the command
    burst = commands.LoadScenario.budget[1]
    for _ in range(burst):  # refused ones (not applied) spend nothing
        assert guard.heavy_refusal(load) is None
    for _ in range(burst):
        assert guard.heavy_refusal(load) is None
        guard.heavy_applied(load)
    why = guard.heavy_refusal(load)
    assert why is not None and why.startswith("too many scenario commands: at most 2 a second")
    assert guard.heavy_refusal(commands.Pause()) is None  # light commands: no such budget
