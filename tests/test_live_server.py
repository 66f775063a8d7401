"""SimServer over real Zenoh: a plain client (zenoh + json) reads state and info and commands.

Hermetic: the server's peer listens on a free tcp/127.0.0.1 port with multicast off, the client
connects to it; each test starts and stops its own server.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh
from test_live_support import PlainClient, plain_peer

from teleop_live.controllers import REGISTRY
from teleop_live.core import resources
from teleop_live.core.errors import ConfigError
from teleop_live.live import access, bus
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.spec.channel import LinkModel

N = 2  # the sandbox's planar arm
DT = 0.001
RATE = 50.0  # a non-default publish rate, to see that it is honoured
VECTORS = (
    "qm", "dqm", "qs", "dqs", "qm_delayed", "qs_delayed", "em", "es", "kam", "kbm", "kas",
    "kbs", "xim", "xis", "taum", "taus", "fh", "fe",
)  # fmt: skip
SCALARS = (
    "t", "Tm", "Ts", "xi_norm_m", "xi_norm_s", "fh_norm", "fe_norm", "po_m", "po_s", "rtf",
    "lag", "speed",
)  # fmt: skip


@pytest.fixture
def live() -> Iterator[tuple[SimServer, PlainClient]]:
    endpoint = bus.free_endpoint()
    config = ServerConfig(publish_hz=RATE)
    with SimServer.open(plain_peer(listen=endpoint), "sandbox", config) as server:
        with zenoh.open(plain_peer(connect=endpoint)) as session:
            client = PlainClient(session)
            client.state(timeout=10.0)  # the subscription is live
            # F_h from commands only: the sandbox's demo motion off (test_demo_motion has it)
            command(client, {"type": "demo", "active": False})
            yield server, client
            client.close()
        assert server.running, f"the loop thread died: {server.error}"


def applied(client: PlainClient, kind: str, cid: Any, start: int = 0) -> dict[str, Any]:
    return client.event(lambda e: e["kind"] == "info" and e.get("id") == cid, start=start)


def info(client: PlainClient, predicate: Any) -> dict[str, Any]:
    """The first info message (published or queried) satisfying ``predicate``."""
    try:
        return client.wait(client.infos, predicate, timeout=2.0)
    except AssertionError:
        answer = client.query_info()
        assert predicate(answer), answer
        return answer


def command(client: PlainClient, cmd: dict[str, Any]) -> dict[str, Any]:
    """Send ``cmd`` with a fresh id and wait for its acknowledgement."""
    cid = f"c{time.monotonic_ns()}"
    start = len(client.events)
    client.send({**cmd, "id": cid})
    ack = applied(client, cmd["type"], cid, start)
    assert ack == {
        "v": 1,
        "type": "event",
        "kind": "info",
        "message": f"applied {cmd['type']}",
        "command": cmd["type"],
        "id": cid,
    }
    return ack


# --- state and info ---------------------------------------------------------------------------
def test_state_arrives_at_the_configured_rate_and_decodes_as_documented(live):
    server, client = live
    client.state()
    first = len(client.states)
    time.sleep(2.0)
    times = client.state_times[first:]
    rate = (len(times) - 1) / (times[-1] - times[0])
    assert RATE * 0.8 <= rate <= RATE * 1.2
    msgs = client.states[first:]
    assert [m["seq"] for m in msgs] == list(range(msgs[0]["seq"], msgs[0]["seq"] + len(msgs)))
    m = msgs[-1]
    assert m["v"] == 1 and m["type"] == "state"
    for name in VECTORS:
        assert len(m[name]) == N and all(isinstance(x, float) for x in m[name]), name
    for name in SCALARS:
        assert isinstance(m[name], float) and math.isfinite(m[name]), name
    for name in ("ee_m", "ee_s", "fh_cart", "fe_cart"):
        assert len(m[name]) == 3 and all(isinstance(x, float) for x in m[name]), name
    assert isinstance(m["seq"], int) and isinstance(m["deadline_misses"], int)
    assert m["paused"] is False and m["controller"] == "proposed" and m["speed"] == 1.0
    assert set(m["violations"]) == {"m", "s"} == set(m["barrier_clamps"])
    assert 1.5 < m["t"] < 4.0
    assert 0.9 < m["rtf"] < 1.1
    assert 0.0 <= m["lag"] < 0.1
    assert m["Tm"] == pytest.approx(0.2, abs=DT) and m["Ts"] == pytest.approx(0.2, abs=DT)
    # the bound of (8) at t: (k0 - k_inf) exp(-l t) + k_inf with the sandbox's 1.5, 0.1, 1.0
    k = (1.5 - 0.1) * math.exp(-1.0 * m["t"]) + 0.1
    assert m["kbm"] == pytest.approx([k, k], rel=1e-6)


def test_info_is_published_and_answers_queries(live):
    server, client = live
    info = client.query_info()
    assert info["type"] == "info" and info["v"] == 1
    assert info["n"] == N and info["joint_names"] == ["joint1", "joint2"]
    assert info["urdf_master"].lstrip().startswith("<") and "<robot" in info["urdf_slave"]
    assert info["dt"] == DT and info["controller"] == "proposed" and info["scenario"] == "sandbox"
    assert set(info["controllers"]) == set(REGISTRY)
    kp = info["controllers"]["p_d"]["Kp"]
    assert set(kp) == {"value", "default", "doc", "unit", "min", "max", "paper", "practice"}
    assert kp["unit"] == "N m/rad" and kp["value"] == kp["default"]
    assert info["delays"] == {
        "T_m": 0.2,
        "T_s": 0.2,
        "jitter_m": 0.0,
        "jitter_s": 0.0,
        "loss_m": 0.0,
        "loss_s": 0.0,
        "max_delay_rate": 0.4,
        **{f"{k}_{tag}": v for k, v in dataclasses.asdict(LinkModel()).items() for tag in "ms"},
    }
    assert info["envelope"] == {"k0": 1.5, "k_inf": 0.1, "l": 1.0}
    assert info["torque_limit"] == 30.0 and info["speed"] == 1.0 and info["wall"] is None
    assert "sandbox" in info["presets"] and "paper_sim" in info["presets"]
    half = server.sim.scenario.robot.spacing / 2
    assert info["base_offset"] == {"master": [0.0, -half, 0.0], "slave": [0.0, half, 0.0]}


# --- every command over Zenoh -----------------------------------------------------------------
def test_human_force_reaches_fh(live):
    _, client = live
    command(client, {"type": "human_force", "fh": [1.5, -0.5]})
    assert client.state()["fh"] == [1.5, -0.5]
    command(client, {"type": "human_force", "fh": [0.0, 0.0]})
    assert client.state()["fh"] == [0.0, 0.0]


def test_handle_pulls_the_master(live):
    _, client = live
    ee = client.state()["ee_m"]
    command(
        client,
        {
            "type": "handle",
            "active": True,
            "target": [ee[0] + 0.1, ee[1], ee[2]],
            "stiffness": 100.0,
        },
    )
    m = client.state()
    assert m["fh_cart"][0] > 1.0 and any(abs(f) > 0.01 for f in m["fh"])
    command(client, {"type": "handle", "active": False})
    m = client.state()
    assert m["fh_cart"] == [0.0, 0.0, 0.0] and m["fh"] == [0.0, 0.0]


def test_delay_changes_the_age_of_delivered_samples(live):
    _, client = live
    command(client, {"type": "delay", "T_m": 0.05, "T_s": 0.3, "jitter_m": 0.0})
    info(client, lambda i: i["delays"]["T_m"] == 0.05 and i["delays"]["T_s"] == 0.3)
    # a shorter delay takes effect at once; a longer one once the held sample is that old
    m = client.state(lambda m: abs(m["Tm"] - 0.05) <= DT and abs(m["Ts"] - 0.3) <= DT, 3.0)
    assert m["Tm"] == pytest.approx(0.05, abs=DT)


def test_controller_switch_and_gains(live):
    _, client = live
    command(client, {"type": "controller", "name": "p_d"})
    assert client.state()["controller"] == "p_d"
    info(client, lambda i: i["controller"] == "p_d")
    command(client, {"type": "gains", "gains": {"Kp": 12.5}})
    info(client, lambda i: i["controllers"]["p_d"]["Kp"]["value"] == 12.5)
    assert client.query_info()["controllers"]["p_d"]["Kp"]["value"] == 12.5
    command(client, {"type": "controller", "name": "PD+d", "gains": {"Kd": 3.0}})
    assert client.state()["controller"] == "pd_d"
    info(client, lambda i: i["controllers"]["pd_d"]["Kd"]["value"] == 3.0)


def test_envelope_restarts_the_bounds(live):
    _, client = live
    command(client, {"type": "envelope", "k0": 1.0, "k_inf": 0.2, "l": 2.0})
    info(client, lambda i: i["envelope"] == {"k0": 1.0, "k_inf": 0.2, "l": 2.0})
    m = client.state()
    assert 0.2 < m["kam"][0] <= 1.0 and m["kbs"] == m["kam"]


def test_torque_limit_saturates(live):
    _, client = live
    command(client, {"type": "torque_limit", "value": 0.5})
    info(client, lambda i: i["torque_limit"] == 0.5)
    for _ in range(5):
        m = client.state()
        assert max(abs(x) for x in m["taum"] + m["taus"]) <= 0.5
    command(client, {"type": "torque_limit", "value": 0})
    info(client, lambda i: i["torque_limit"] is None)


def test_pause_step_resume_reset(live):
    _, client = live
    command(client, {"type": "pause"})
    t0 = client.state(lambda m: m["paused"])["t"]
    time.sleep(0.3)
    assert client.state()["t"] == t0
    command(client, {"type": "step", "n": 7})
    m = client.state(lambda m: m["t"] != t0)
    assert m["paused"] and round((m["t"] - t0) / DT) == 7
    time.sleep(0.2)
    assert client.state()["t"] == m["t"]  # exactly 7, no more
    command(client, {"type": "resume"})
    m = client.state(lambda m: not m["paused"])
    assert client.state(lambda s: s["t"] > m["t"] + 0.2, 2.0)
    command(client, {"type": "reset"})
    m = client.state()
    assert m["t"] < 0.1 and m["violations"] == {"m": 0, "s": 0}


def test_speed_two_doubles_the_real_time_factor(live):
    _, client = live
    command(client, {"type": "speed", "factor": 2.0})
    info(client, lambda i: i["speed"] == 2.0)
    time.sleep(1.6)  # the rtf is taken over the last second
    m = client.state()
    assert m["speed"] == 2.0 and m["rtf"] == pytest.approx(2.0, rel=0.05)


def test_scenario_by_name(live):
    _, client = live
    command(client, {"type": "scenario", "name": "paper_sim"})
    info(client, lambda i: i["scenario"] == "paper_sim" and i["delays"]["T_m"] == 0.6)
    m = client.state()
    assert m["t"] < 0.5 and m["Tm"] == pytest.approx(0.6, abs=DT)


def test_the_wall_changed_live_is_in_the_info_and_the_step(live):
    """On the wall preset: a wall command's stiffness, damping and offset are the info's and
    the simulation's; the state carries the forces' norms and the passivity observer, which
    a reset zeroes."""
    server, client = live
    command(client, {"type": "scenario", "name": "wall"})
    first = info(client, lambda i: i["scenario"] == "wall")
    assert first["wall"] == {
        "point": [0.68, 0.0, 0.347], "normal": [-1.0, 0.0, 0.0], "stiffness": 20000.0,
        "damping": 20.0, "offset": 0.0,
    }  # fmt: skip
    command(client, {"type": "wall", "stiffness": 5000, "damping": 5, "offset": 0.01})
    wall = info(client, lambda i: (i["wall"] or {}).get("stiffness") == 5000.0)["wall"]
    assert wall["damping"] == 5.0 and wall["offset"] == 0.01
    assert wall["point"] == pytest.approx([0.67, 0.0, 0.347])
    env = server.sim.environment
    assert (env.stiffness, env.damping, env.point) == (5000.0, 5.0, tuple(wall["point"]))
    m = client.state(lambda s: s["t"] > 1.0)  # the hand has pushed for a second
    assert m["fh_norm"] == pytest.approx(math.hypot(*m["fh"]), rel=1e-12)
    assert m["fe_norm"] == pytest.approx(math.hypot(*m["fe"]), rel=1e-12)
    assert m["po_m"] > 0.1 and m["po_s"] <= 0.0
    command(client, {"type": "reset"})
    m = client.state(lambda s: s["t"] < 0.2)
    assert abs(m["po_m"]) < 0.05 and m["po_s"] == 0.0
    assert client.query_info()["wall"]["stiffness"] == 5000.0  # a reset keeps it


def test_publish_every_sample(live):
    _, client = live
    command(client, {"type": "publish", "every_sample": True})
    first = client.state()
    time.sleep(0.5)
    last = client.state()
    sent = last["seq"] - first["seq"]
    steps = round((last["t"] - first["t"]) / DT)
    assert sent >= 0.9 * steps and sent > 300  # about one message per simulated sample
    command(client, {"type": "publish", "every_sample": False})
    first = client.state()
    time.sleep(1.0)
    assert client.state()["seq"] - first["seq"] <= 1.2 * RATE


# --- bad commands: an error event, nothing changes, the server runs on ------------------------
BAD = [
    (b"\xff\xfe garbage", "not UTF-8 JSON"),
    (b"not json", "not UTF-8 JSON"),
    (b"[1, 2, 3]", "must be a JSON object"),
    ({"type": "teleport"}, "unknown command type 'teleport'"),
    ({"type": "human_force", "fh": [1.0]}, "fh must be a list of 2 numbers"),
    ({"type": "human_force", "fh": "strong"}, "fh must be a list of 2 numbers"),
    ({"type": "speed", "factor": "fast"}, "factor must be a number, got str"),
    (b'{"v": 1, "type": "delay", "T_s": NaN, "id": "bad"}', "T_s must be finite, got nan"),
    (b'{"v": 1, "type": "speed", "factor": Infinity}', "factor must be finite, got inf"),
    ({"type": "delay", "T_m": -0.1}, "T_m must be in [0.0, 5.0], got -0.1"),
    ({"type": "gains", "gains": {"nope": 1.0}}, "gains not applied"),
    ({"type": "controller", "name": "lqr"}, "unknown controller 'lqr'"),
    ({"type": "scenario", "name": "no_such_preset"}, "unknown scenario preset 'no_such_preset'"),
    ({"type": "scenario", "path": "/etc/hostname"}, "scenario path refused"),
    ({"type": "step", "n": 3}, "step needs a paused simulation"),
    ({"type": "delay", "T_m": 0.1, "extra": 1}, "unknown field(s) extra"),
    ({"type": "wall", "stiffness": 1000}, "wall not applied: scenario sandbox has no wall"),
    ({"type": "wall", "offset": 0.6}, "offset must be in [-0.5, 0.5], got 0.6"),
]


@pytest.mark.parametrize(("payload", "text"), BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_command_is_an_error_event_and_changes_nothing(live, payload, text):
    server, client = live
    command(client, {"type": "human_force", "fh": [0.25, 0.0]})
    info_before = client.query_info()
    before = client.state()
    start = len(client.events)
    client.send(payload)
    err = client.event(lambda e: e["kind"] == "error", start=start)
    assert text in err["message"]
    if isinstance(payload, bytes) and b'"id": "bad"' in payload:
        assert err["id"] == "bad"
    command(client, {"type": "torque_limit", "value": 30.0})  # the server still obeys
    after = client.state()
    assert client.query_info() == info_before
    for name in ("fh", "controller", "speed", "paused", "Tm", "Ts"):
        assert after[name] == before[name], name
    assert after["t"] > before["t"]
    assert not [e for e in client.events[start:] if e["kind"] == "error" and e is not err]


def test_server_config_is_validated():
    with pytest.raises(ConfigError, match=r"server.publish_hz must be a finite number > 0"):
        ServerConfig(publish_hz=float("nan"))
    with pytest.raises(ConfigError, match=r"server.max_catch_up must be >= 1, got 0"):
        ServerConfig(max_catch_up=0)


def test_leaving_the_envelope_is_a_rate_limited_violation_event(live):
    _, client = live
    command(client, {"type": "controller", "name": "proposed", "recovery": "none"})
    info(client, lambda i: i["recovery"]["method"] == "none")
    start = len(client.events)
    command(client, {"type": "envelope", "k0": 0.001, "k_inf": 0.001, "l": 0.0})
    ev = client.event(lambda e: e["kind"] == "violation", timeout=3.0, start=start)
    assert ev["side"] in ("m", "s") and "left its envelope" in ev["message"]
    assert client.state(lambda m: m["violations"][ev["side"]] > 0, 2.0)
    time.sleep(1.5)
    violations = [e for e in client.events[start:] if e["kind"] == "violation"]
    assert len(violations) <= 2 * 3  # at most one a second per side


def test_reaching_the_barrier_with_recovery_is_a_recovery_event(live):
    """The sandbox recovers: a tight envelope re-seeds it (an event naming side and cause,
    counted in state) instead of leaving it; the recovery ends and the count stays."""
    _, client = live
    first = client.state()
    assert first["recoveries"] == {"m": 0, "s": 0}
    assert first["recovering"] == {"m": False, "s": False}
    start = len(client.events)
    command(client, {"type": "envelope", "k0": 0.002, "k_inf": 0.002, "l": 0.0})
    ev = client.event(lambda e: e["kind"] == "recovery", timeout=3.0, start=start)
    assert ev["side"] in ("m", "s") and ev["cause"] in ("delay_change", "saturation", "excursion")
    assert ev["count"] >= 1 and "envelope re-seeded" in ev["message"]
    side = ev["side"]
    state = client.state(lambda m: m["recoveries"][side] >= 1, 2.0)
    assert state["violations"][side] == 0, "the envelope in force is never left"


# --- scenario loading over Zenoh: presets by name, paths only inside --scenario-dir ------------
def test_a_path_outside_the_scenario_dirs_is_refused_alike_whether_or_not_it_exists(tmp_path):
    allowed = tmp_path / "scenarios"
    allowed.mkdir()
    text = (resources.presets_dir() / "sandbox.toml").read_text(encoding="utf-8")
    text = text.replace("../../urdf/planar_2dof.urdf", "planar_2dof.urdf")  # a shipped name
    (allowed / "mine.toml").write_text(text.replace('name = "sandbox"', 'name = "mine"'))
    outside = tmp_path / "outside.toml"
    outside.write_text(text)  # a perfectly good scenario, but not inside the allowed dir
    (allowed / "escape.toml").symlink_to(outside)
    endpoint = bus.free_endpoint()
    config = ServerConfig(publish_hz=RATE, scenario_dirs=(str(allowed),))
    with SimServer.open(plain_peer(listen=endpoint), "sandbox", config) as server:
        with zenoh.open(plain_peer(connect=endpoint)) as session:
            client = PlainClient(session)
            client.state(timeout=10.0)
            answers = {}
            for path in (
                str(outside),  # exists, valid TOML
                str(tmp_path / "missing.toml"),  # does not exist
                "/etc/hostname",  # exists, not TOML
                "../outside.toml",  # climbs out of the dir
                "escape.toml",  # a symlink inside that points outside
                str(allowed),  # the dir itself
            ):
                start = len(client.events)
                client.send({"type": "scenario", "path": path, "id": path})
                err = client.event(
                    lambda e, p=path: e["kind"] == "error" and e["id"] == p, start=start
                )
                answers[path] = err["message"]
            assert set(answers.values()) == {f"scenario not applied: {access.PATH_REFUSED}"}
            assert client.query_info()["scenario"] == "sandbox"
            command(client, {"type": "scenario", "path": "mine.toml"})
            info(client, lambda i: i["scenario"] == "mine")
            command(client, {"type": "scenario", "path": str(allowed / "mine.toml")})
            command(client, {"type": "scenario", "name": "sandbox"})
            info(client, lambda i: i["scenario"] == "sandbox")
            client.close()
        assert server.running


def test_demo_motion_is_the_scripted_operator_and_the_handle_overrides_it(live):
    _, client = live
    assert client.query_info()["demo"] == {"available": True, "active": False}
    assert client.state()["fh"] == [0.0, 0.0]
    command(client, {"type": "demo", "active": True})
    info(client, lambda i: i["demo"]["active"] is True)
    # the sandbox's operator: kp (q_d - q) + kd (q_d' - q'), q_d = 0.5 + 0.3 sin(0.8 t)
    m = client.state(lambda m: max(abs(f) for f in m["fh"]) > 0.3, 3.0)
    assert max(abs(f) for f in m["fh"]) < 4.0 * 2.0 + 0.4 * 2.0  # a gentle spring
    ee = m["ee_m"]
    command(client, {"type": "handle", "active": True, "target": ee, "stiffness": 1.0})
    held = client.state(lambda s: s["fh_cart"] != [0.0, 0.0, 0.0], 2.0)
    # a 1 N/m handle near the end effector: its spring alone acts, the operator is overridden
    assert max(abs(f) for f in held["fh"]) < 0.1
    command(client, {"type": "handle", "active": False})
    command(client, {"type": "demo", "active": False})
    assert client.state()["fh"] == [0.0, 0.0]
