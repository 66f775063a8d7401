"""Commands defined once (teleop_live/wire/commands.py): the parser, the server's dispatch, the
dashboard's ranges, the info message's bounds and the table in docs/zenoh.md all derive from them.

Hypothesis fuzzes the parser with arbitrary JSON (it raises nothing but CommandError), and the
server's command path with near-valid commands (a refused command changes nothing). The
server is driven without Zenoh here: its callback and drain are called directly.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleop_live.controllers import REGISTRY
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import field_docs, params
from teleop_live.engine.simulation import SimulationDiverged
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.spec.scenario import load_scenario
from teleop_live.wire import commands, schema
from teleop_live.wire.commands import COMMAND_TYPES, CommandError, command_params, command_table
from teleop_live.wire.messages import build_info, controllers_info

ROOT = Path(__file__).resolve().parent.parent
N = 2


# --- the table in docs/zenoh.md -----------------------------------------------------------------
def _docs_table() -> str:
    text = (ROOT / "docs" / "zenoh.md").read_text(encoding="utf-8")
    start = text.index("<!-- command table:")
    start = text.index("\n", start) + 1
    return text[start : text.index("<!-- end of command table -->")]


def test_docs_command_table_is_the_derived_one():
    assert _docs_table() == command_table()


def test_every_command_is_in_the_table_with_its_bounds():
    table = command_table()
    for kind, cls in COMMAND_TYPES.items():
        assert f"| `{kind}` |" in table
        for name, spec in command_params(cls).items():
            assert f"`{name}`" in table
            if spec.interval():
                assert spec.interval() in table


# --- the parser -----------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", list(COMMAND_TYPES))
def test_each_example_parses_to_its_class_and_back(kind):
    cls = COMMAND_TYPES[kind]
    wire = {"v": 1, "type": kind, **cls.example, "id": 7}
    cmd = schema.parse_command(json.dumps(wire).encode(), N)
    assert type(cmd) is cls and cmd.id == 7
    assert cmd.to_json() == {k: v for k, v in wire.items() if k != "v"}


def test_bounds_come_from_the_field_metadata():
    hi = command_params(commands.Delay)["T_s"].hi
    assert hi == schema.MAX_DELAY == 5.0
    assert isinstance(schema.parse_command({"type": "delay", "T_s": hi}, N), commands.Delay)
    with pytest.raises(CommandError, match=r"^T_s must be in \[0.0, 5.0\], got 5.01$"):
        schema.parse_command({"type": "delay", "T_s": 5.01}, N)
    with pytest.raises(CommandError, match=r"^factor must be in \(0.0, 10.0\], got 0.0$"):
        schema.parse_command({"type": "speed", "factor": 0}, N)
    with pytest.raises(CommandError, match=r"^fh\[1\] must be in \[-1000.0, 1000.0\], got 2000.0$"):
        schema.parse_command({"type": "human_force", "fh": [0, 2000]}, N)
    with pytest.raises(CommandError, match=r"^n must be in \[1, 100000\], got 0$"):
        schema.parse_command({"type": "step", "n": 0}, N)


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"[" * 100_000, "payload is not UTF-8 JSON: nested too deeply"),
        (b'{"type": "step", "n": ' + b"9" * 5000 + b"}", "payload is not UTF-8 JSON"),
        ({"type": "speed", "factor": 10**400}, "factor must be finite, got an integer of 401"),
        ({"type": "gains", "gains": {"K1": 10**400}}, "gain K1 must be finite"),
        ({"type": "gains", "gains": {"K1": []}}, "gain K1 must be finite numbers"),
        ({"v": True, "type": "pause"}, "schema version True is not supported"),
        ({"type": "delay"}, "delay needs at least one of T_m, T_s, jitter_m"),
        ({"type": "scenario", "name": "a", "path": "b"}, "exactly one of name or path"),
        ({"type": "handle", "active": True}, "an active handle needs target"),
        ({"type": "publish", "every_sample": "yes"}, "every_sample must be true or false"),
    ],
)
def test_bad_payloads_are_command_errors(payload, message):
    with pytest.raises(CommandError, match=message.replace("[", r"\[")):
        schema.parse_command(payload, N)


JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
FIELDS = sorted(
    {name for cls in COMMAND_TYPES.values() for name in command_params(cls)} | {"v", "id"}
)
#: Objects that look like commands: a known type, known field names, arbitrary values.
NEAR = st.builds(
    lambda kind, body: {"type": kind, **body},
    st.sampled_from(list(COMMAND_TYPES)),
    st.dictionaries(
        st.sampled_from(FIELDS), JSON | st.floats(-20, 20) | st.just([0.5, -0.5]), max_size=4
    ),
)


@settings(max_examples=400, deadline=None)
@given(st.one_of(JSON, NEAR))
def test_parser_raises_nothing_but_command_error_on_any_json(obj):
    payload = json.dumps(obj).encode()  # NaN and Infinity become JSON's NaN/Infinity tokens
    try:
        cmd = schema.parse_command(payload, N)
    except CommandError:
        return
    assert type(cmd) in COMMAND_TYPES.values()
    for value in cmd.changes().values():  # whatever it accepted is finite and in range
        for x in np.ravel(value if not isinstance(value, dict) else []):
            assert math.isfinite(float(x))


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=64))
def test_parser_raises_nothing_but_command_error_on_any_bytes(payload):
    try:
        schema.parse_command(payload, N)
    except CommandError:
        pass


# --- the server: dispatch by class, and a refused command changes nothing ----------------------
class _Sample:
    def __init__(self, payload: bytes) -> None:
        self.payload = self
        self._bytes = payload

    def to_bytes(self) -> bytes:
        return self._bytes


@pytest.fixture(scope="module")
def server() -> SimServer:
    """The sandbox with 1 s of channel history, so that the simulation (not the parser)
    refuses delays in (1, 5] s. Never started: no Zenoh. Its command budget is the widest
    allowed: these tests drive the handlers directly, hundreds of commands in a fraction of a
    second, and a command over the budget would be dropped unread, unchecked (the budget has
    its own tests, tests/test_command_guard.py)."""
    sc = load_scenario("sandbox")
    sc = dataclasses.replace(sc, channel=dataclasses.replace(sc.channel, max_delay=1.0))
    config = ServerConfig(command_rate=1e5, command_burst=100_000)
    return SimServer(None, sc, config)  # type: ignore[arg-type]


def test_every_command_declares_its_effect(server):
    from teleop_live.wire.commands import Command

    for cls in COMMAND_TYPES.values():
        assert cls.apply is not Command.apply, cls.type
    assert not server.handlers  # only in-process inputs (the ROS 2 bridge's) register one


def _fingerprint(server: SimServer) -> str:
    sim = server.sim
    state = {
        "info": build_info(sim, server.pacer.speed),
        "k": sim.k,
        "q": sim.q.tolist(),
        "dq": sim.dq.tolist(),
        "extra_fh": sim.extra_fh.tolist(),
        "handle": None if sim.handle_target is None else sim.handle_target.tolist(),
        "stiffness": sim.handle_stiffness,
        "paused": server.paused,
        "every_sample": server.every_sample,
        "pending": server._pending_steps,
        "controller_state": {k: v.tolist() for k, v in sim.controller.state().items()},
    }
    return json.dumps(state, sort_keys=True)


#: Near-valid commands for the server: known types and fields, plausible and hostile values.
VALUES = (
    st.floats(-2, 7)
    | st.integers(-3, 200_000)
    | st.sampled_from([0, 1, 0.5, -0.1, 5.0, 1e300, 10**30, True, "p_d", "nftsm", "lqr", "sandbox"])
    | st.lists(st.floats(-30, 30), min_size=0, max_size=4)
    | st.dictionaries(
        st.sampled_from(["K1", "Kp", "neurons", "g2", "nope", "Kd", "q_range"]),
        st.one_of(
            st.floats(-5, 2000), st.integers(-2, 2000), st.lists(st.floats(0, 2), max_size=2)
        ),
        max_size=3,
    )
)
SERVER_CMDS = st.builds(
    lambda kind, body: {"type": kind, **body},
    st.sampled_from([k for k in COMMAND_TYPES if k != "scenario"]),
    st.dictionaries(st.sampled_from(FIELDS), VALUES, max_size=3),
) | st.sampled_from([
    {"type": "scenario", "name": "no_such"},
    {"type": "scenario", "path": "/etc/passwd"},
    {"type": "scenario", "path": "sandbox.toml"},
    {"type": "delay", "T_m": 0.1, "T_s": 3.0},
    {"type": "delay", "loss_s": 0.5, "T_m": 2.0},
    {"type": "step", "n": 3},
])  # fmt: skip


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(SERVER_CMDS, min_size=1, max_size=4))
def test_a_refused_command_changes_nothing(server, cmds):
    for obj in cmds:
        before = _fingerprint(server)
        rejected = server.commands_rejected
        server._on_command(_Sample(json.dumps(obj).encode()))
        server._drain()
        if server.commands_rejected > rejected:
            assert _fingerprint(server) == before, obj
        try:
            server.sim.step()  # time goes on between commands
        except SimulationDiverged:  # wild but valid gains: start again
            server.sim.reset()


def test_a_delay_beyond_the_scenarios_history_changes_nothing(server):
    before = _fingerprint(server)
    server._on_command(_Sample(b'{"type": "delay", "T_m": 0.05, "T_s": 3.0}'))
    server._drain()
    assert _fingerprint(server) == before


def test_the_server_applies_what_the_parser_accepts(server):
    applied = server.commands_applied
    server._on_command(_Sample(b'{"type": "delay", "T_s": 0.25, "loss_m": 0.1}'))
    server._drain()
    assert server.commands_applied == applied + 1
    assert build_info(server.sim, 1.0)["delays"]["T_s"] == 0.25


# --- gains: bounds declared once, sent in the info message ------------------------------------
@pytest.mark.parametrize("name", list(REGISTRY))
def test_gain_bounds_and_units_in_info_are_the_declared_ones(name):
    cls = REGISTRY[name].Gains
    info = controllers_info({})[name]
    docs = field_docs(cls)
    for field, spec in params(cls).items():
        assert (info[field]["min"], info[field]["max"], info[field]["unit"]) == (
            spec.min,
            spec.max,
            spec.unit,
        )
        assert spec.lo is not None or spec.hi is not None, f"{field} declares no bound"
        if spec.unit:
            assert docs[field].rstrip(".").endswith(spec.unit), (field, docs[field])


@pytest.mark.parametrize("name", list(REGISTRY))
def test_a_gain_just_outside_its_declared_bound_is_refused(name):
    cls = REGISTRY[name].Gains
    for f in dataclasses.fields(cls):
        spec = params(cls)[f.name]
        if spec.lo is None:
            continue
        below: Any = spec.lo if spec.lo_open else spec.lo - 1
        if isinstance(f.default, int):
            below = int(below)
        with pytest.raises(ConfigError, match=rf"^{f.name} must be "):
            cls(**{f.name: below})


def test_the_dashboard_ranges_are_the_command_bounds():
    from teleop_live.dashboard import panels

    assert panels.DELAY["T_s"].gui_range()[1] == command_params(commands.Delay)["T_s"].hi == 5.0
    assert panels.SPEED.gui_range() == (0.1, 10.0, 0.1)
    assert panels.ENVELOPE["k0"].gui_range()[0] == pytest.approx(0.01)
