"""The wire encoding: msgspec writes what json wrote, value for value; NaN is still refused."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import load_scenario
from teleop_live.wire import schema
from teleop_live.wire.messages import LoopStatus, build_info, build_state


def _json(msg: dict[str, Any]) -> bytes:
    """The encoding before msgspec (schema version 1 has not changed)."""
    body = {"v": schema.SCHEMA_VERSION, **msg}
    return json.dumps(body, allow_nan=False, separators=(",", ":")).encode()


def _same(a: Any, b: Any) -> bool:
    """Equal, with the same types, and floats equal to the bit (the sign of zero too)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, float):
        return a.hex() == b.hex()
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=10),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=6), inner, max_size=5)
    ),
    max_leaves=15,
)


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(max_size=8), VALUES, max_size=8))
def test_msgspec_output_decodes_to_what_json_wrote(msg):
    msg = {k: v for k, v in msg.items() if k != "v"}
    assert _same(json.loads(schema.encode(msg)), json.loads(_json(msg)))


def test_real_state_and_info_messages_decode_the_same():
    sim = Simulation(load_scenario("paper_exp_600ms"))
    sim.run(300)
    for msg in (build_state(sim, LoopStatus(seq=3, rtf=0.99)), build_info(sim, 1.0)):
        new, old = schema.encode(msg), _json(msg)
        assert _same(json.loads(new), json.loads(old))
        assert list(json.loads(new)) == ["v", *msg]  # same keys, same order


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_non_finite_numbers_are_still_refused(bad):
    with pytest.raises(ValueError):
        schema.encode({"type": "state", "t": 0.0, "x": [1.0, bad]})


def test_numpy_scalars_encode_as_json_numbers():
    out = json.loads(schema.encode({"a": np.float64(0.25), "b": np.int64(3), "c": None}))
    assert out == {"v": 1, "a": 0.25, "b": 3, "c": None}
