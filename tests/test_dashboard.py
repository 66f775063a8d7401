"""The dashboard against a fake simulation on two in-process Zenoh peers (loopback only)."""

from __future__ import annotations

import asyncio
import threading
import time
import types
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import viser
import zenoh
from test_dashboard_support import BASE, FakeSim, free_port, make_state, peer_config

from teleop_live.dashboard import (
    Dashboard,
    DashboardConfig,
    DashboardConfigError,
    config_from_toml,
    load_config,
    run_dashboard,
)
from teleop_live.dashboard.history import History
from teleop_live.dashboard.status import NOT_CONNECTED
from teleop_live.wire import schema

PREFIX = "test_dash"


def wait_for(predicate, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        time.sleep(0.02)


@pytest.fixture()
def rig() -> Iterator[tuple[Dashboard, FakeSim]]:
    port = free_port()
    sim_session = zenoh.open(peer_config(listen=port))
    sim = FakeSim(sim_session, PREFIX)
    dash_session = zenoh.open(peer_config(connect=port))
    dash = Dashboard(dash_session, PREFIX, port=free_port(), config=load_config())
    try:
        assert dash.ready.wait(10.0), "the dashboard never received the info"
        yield dash, sim
    finally:
        dash.close()
        sim.close()
        dash_session.close()
        sim_session.close()


def test_builds_scene_and_panels_from_info(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, _ = rig
    assert dash.server.get_host() == "127.0.0.1"
    assert dash.scene is not None and dash.panel is not None and dash.gains is not None
    assert set(dash.scene.arms) == {"master", "slave"}
    np.testing.assert_allclose(dash.scene.offsets["slave"], BASE["slave"])
    assert dash.scene.wall is not None
    assert [s.label for s in dash.panel.fh] == ["F_h joint1 (N m)", "F_h joint2 (N m)"]
    assert dash.panel.delays["T_s"].value == pytest.approx(0.3)  # synced from info
    # ranges from the command definitions: the delay slider reaches what the command allows
    assert (dash.panel.delays["T_s"].min, dash.panel.delays["T_s"].max) == (0.0, schema.MAX_DELAY)
    assert (dash.panel.speed.min, dash.panel.speed.max) == (0.1, 10.0)
    assert dash.gains.dropdown.value == "nftsm"
    assert set(dash.gains.inputs) == {"lambda1", "k1"} and len(dash.gains.inputs["k1"]) == 2
    assert dash.plots is not None and "||xi|| of master, slave: below 1" in dash.plots.titles
    wait_for(lambda: dash.connected and dash.connection_badge.label == "connected")
    assert (dash.violation_badge.label, dash.violation_badge.color) == ("no violations", "green")
    # The scene follows the state: the master's EE is drawn at its base offset + ee_m.
    wait_for(lambda: dash.scene.ee_world["master"][2] != 0.0)
    wait_for(lambda: dash.plots is not None and len(dash.plots.charts[0].handle.data[0]) > 5)


def test_drag_sends_handle_in_master_base_frame(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    wait_for(lambda: dash.scene.ee_world["master"][2] != 0.0)
    ee_world = dash.scene.ee_world["master"].copy()
    dash.drag_handle(ee_world + [0.0, 0.0, 0.1])
    time.sleep(0.05)
    dash.drag_handle(ee_world + [0.05, 0.0, 0.1])
    ee_base = ee_world - np.asarray(BASE["master"])
    first = sim.wait_command(lambda c: c["type"] == "handle" and c["active"])
    np.testing.assert_allclose(first["target"], ee_base + [0.0, 0.0, 0.1], atol=1e-9)
    moved = sim.wait_command(
        lambda c: c["type"] == "handle" and c["active"] and c["target"][0] > ee_base[0] + 0.04
    )
    np.testing.assert_allclose(moved["target"], ee_base + [0.05, 0.0, 0.1], atol=1e-9)
    # The config's 0 means the simulation's spring (info["handle_stiffness"]; 200 N/m when the
    # info has none, as this fake's).
    assert load_config().handle_stiffness == 0.0
    assert moved["stiffness"] == pytest.approx(200.0)
    dash.release_handle()
    sim.wait_command(lambda c: c["type"] == "handle" and not c["active"])
    # Released: the gizmo follows the end effector again.
    wait_for(lambda: np.allclose(dash.handle.gizmo.position, dash.scene.ee_world["master"]))


def test_gizmo_callback_drives_the_same_path(rig: tuple[Dashboard, FakeSim]) -> None:
    """The callback viser calls for a browser drag: start, update, end phases."""
    dash, sim = rig
    target = np.asarray(BASE["master"]) + [0.3, 0.0, 0.2]
    # The event carries the pose the client sent (a stand-in for the gizmo, whose shared
    # position the follower thread may move back to the end effector meanwhile).
    dragged = types.SimpleNamespace(position=target)
    for phase in ("start", "update"):
        event = viser.TransformControlsEvent(None, None, dragged, phase)  # type: ignore[arg-type]
        asyncio.run(dash.handle._on_gizmo(event))
    assert dash.handle.dragging
    cmd = sim.wait_command(lambda c: c["type"] == "handle" and c["active"])
    np.testing.assert_allclose(cmd["target"], [0.3, 0.0, 0.2], atol=1e-9)
    asyncio.run(dash.handle._on_gizmo(viser.TransformControlsEvent(None, None, dragged, "end")))  # type: ignore[arg-type]
    sim.wait_command(lambda c: c["type"] == "handle" and not c["active"])
    assert not dash.handle.dragging


def test_handle_commands_are_rate_limited(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    rate = dash.config.handle_rate
    start = np.asarray(BASE["master"]) + [0.5, 0.0, 0.0]
    t0 = time.monotonic()
    for k in range(100):
        dash.drag_handle(start + [0.0, 0.0, 0.001 * k])
        time.sleep(0.002)
    elapsed = time.monotonic() - t0
    # The last target is flushed once its slot comes, even though no drag follows it.
    last = sim.wait_command(
        lambda c: c["type"] == "handle" and c["active"] and abs(c["target"][2] - 0.099) < 1e-9
    )
    assert last["target"][0] == pytest.approx(0.5)
    sent = [c for c in sim.commands if c["type"] == "handle" and c["active"]]
    assert 2 <= len(sent) <= elapsed * rate + 3, (len(sent), elapsed)
    dash.release_handle()


def test_gui_values_send_commands_and_info_does_not_echo(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    time.sleep(0.2)
    assert not [c for c in sim.commands if c["type"] == "delay"], "synced values were echoed"
    dash.panel.delays["T_s"].value = 0.75
    cmd = sim.wait_command(lambda c: c["type"] == "delay" and "T_s" in c)
    assert cmd["T_s"] == pytest.approx(0.75)
    dash.gains.inputs["lambda1"][0].value = 7.5
    cmd = sim.wait_command(lambda c: c["type"] == "gains")
    assert cmd["gains"] == {"lambda1": 7.5}
    dash.panel.fh[1].value = 3.0
    cmd = sim.wait_command(lambda c: c["type"] == "human_force")
    assert cmd["fh"] == [0.0, 3.0]


def test_the_wall_folder_shows_the_wall_in_force_and_sends_wall_commands(
    rig: tuple[Dashboard, FakeSim],
) -> None:
    dash, sim = rig
    panel = dash.panel
    assert panel is not None and panel.wall_folder.visible
    assert panel.wall["stiffness"].value == 2000.0 and panel.wall["offset"].value == 0.0
    assert panel.wall_in_force.content == "in force: k 2000 N/m, c 20 N s/m, through (0.6, 0, 0) m"
    panel.wall["stiffness"].value = 5000.0
    cmd = sim.wait_command(lambda c: c["type"] == "wall")
    assert {k: v for k, v in cmd.items() if k != "id"} == {
        "v": 1, "type": "wall", "stiffness": 5000.0,
    }  # fmt: skip
    wall = {**sim.info["wall"], "stiffness": 5000.0, "offset": 0.01, "point": [0.59, 0.0, 0.0]}
    sim.info = {**sim.info, "wall": wall}
    sim.publish_info()
    wait_for(lambda: "0.59" in panel.wall_in_force.content)
    assert panel.wall["offset"].value == 0.01
    sim.info = {**sim.info, "wall": None}  # a scenario without a wall, on the same arm
    sim.publish_info()
    wait_for(lambda: not panel.wall_folder.visible)
    assert not [c for c in sim.commands if c["type"] == "wall" and "offset" in c], "echoed"


def test_controller_switch_rebuilds_gains(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    dash.gains.dropdown.value = "pd"
    sim.wait_command(lambda c: c["type"] == "controller" and c["name"] == "pd")
    sim.info = {**sim.info, "controller": "pd"}
    sim.publish_info()
    wait_for(lambda: set(dash.gains.inputs) == {"kp", "kd"})


def test_scenario_with_another_arm_rebuilds_everything(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    phantom = (Path(__file__).resolve().parents[1] / "urdf" / "phantom_3dof.urdf").read_text()
    old_scene = dash.scene
    sim.info = {
        **sim.info,
        "n": 3,
        "joint_names": ["yaw", "shoulder", "elbow"],
        "urdf_master": phantom,
        "urdf_slave": phantom,
        "scenario": "wall_contact",
    }
    sim.publish_info()
    wait_for(lambda: dash.info is not None and dash.info["n"] == 3)
    assert dash.scene is not old_scene
    assert dash.scene.n == 3 and len(dash.panel.fh) == 3
    # ||xi||, positions, e per side and joint, a torque chart per joint, forces, energy, delays
    assert len(dash.plots.titles) == 1 + 1 + 2 * 3 + 3 + 3
    assert dash.panel.scenario.value == "wall_contact"
    time.sleep(0.3)  # 2-joint states keep coming: ignored by the 3-joint scene, no crash
    assert dash.scene.n == 3


def test_stale_state_shows_not_connected_then_recovers(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    wait_for(lambda: dash.connected and dash.connection_badge.label == "connected")
    assert NOT_CONNECTED not in dash.status.content
    sim.pause_state()
    wait_for(lambda: NOT_CONNECTED in dash.status.content, timeout=4.0)
    assert not dash.connected
    assert (dash.connection_badge.label, dash.connection_badge.color) == (NOT_CONNECTED, "red")
    sim.info = {**sim.info, "delays": {**sim.info["delays"], "T_s": 0.9}}  # changed meanwhile
    sim.resume_state()
    wait_for(lambda: dash.connected and NOT_CONNECTED not in dash.status.content, timeout=4.0)
    # Recovered: the info was asked for again, so the panels show the sim's current values.
    wait_for(lambda: dash.panel.delays["T_s"].value == pytest.approx(0.9), timeout=4.0)
    wait_for(lambda: dash.connection_badge.color == "green")


def test_violations_turn_the_badge_red(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    sim.violations = {"m": 2, "s": 0}
    wait_for(lambda: dash.violation_badge.color == "red")
    assert dash.violation_badge.label == "VIOLATIONS: master 2, slave 0"
    assert "violations: master 2 · slave 0" in dash.status.content


def test_config_validation_names_the_field(tmp_path) -> None:
    with pytest.raises(DashboardConfigError, match=r"plot_rate must be in \[1.0, 60.0\], got 0.0"):
        DashboardConfig(plot_rate=0.0)
    with pytest.raises(DashboardConfigError, match="unknown key plots.windo;"):
        config_from_toml({"plots": {"windo": 3.0}})
    bad = tmp_path / "dash.toml"
    bad.write_text("[handle]\nstiffness = 'stiff'\n")
    with pytest.raises(DashboardConfigError, match="handle_stiffness must be a number, got str"):
        load_config(bad)
    assert config_from_toml({"plots": {"window": 3.0}}).plot_window == 3.0


def test_history_window_and_reset() -> None:
    history = History(n=2, window=1.0, max_rate=100.0)
    for k in range(300):
        history.append(make_state(k, 0.01 * k))
    rows = history.recent(max_points=1000)
    assert rows[-1, 0] == pytest.approx(2.99) and rows[0, 0] >= 1.99 - 1e-9
    assert len(history.recent(max_points=10)) <= 10
    history.append(make_state(0, 0.0))  # time went back: a reset
    assert len(history) == 1


def test_run_dashboard_serves_until_stopped() -> None:
    zport, hport = free_port(), free_port()
    sim_session = zenoh.open(peer_config(listen=zport))
    sim = FakeSim(sim_session, PREFIX)
    stop = threading.Event()
    thread = threading.Thread(
        target=run_dashboard,
        args=(peer_config(connect=zport), PREFIX),
        kwargs={"port": hport, "stop_event": stop},
    )
    thread.start()
    try:

        def serving() -> bool:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{hport}/", timeout=1.0) as r:
                    return r.status == 200
            except OSError:
                return False

        wait_for(serving, timeout=10.0)
    finally:
        stop.set()
        thread.join(timeout=10.0)
        sim.close()
        sim_session.close()
    assert not thread.is_alive(), "run_dashboard did not return after stop_event"
    with pytest.raises(OSError):
        urllib.request.urlopen(f"http://127.0.0.1:{hport}/", timeout=1.0)


def test_split_deployment_disables_what_it_cannot_do(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, sim = rig
    panel = dash.panel
    assert panel is not None and not panel.split and not panel.speed.disabled
    sim.extra = {"link": {"m": "up", "s": "up"}}  # a split deployment's state
    wait_for(lambda: panel.split)
    assert panel.run.options == ("reset",)
    for handle in (panel.speed, panel.steps, panel.step_button):
        assert handle.disabled and "split deployment" in (handle.hint or "")
    assert "pause and resume" in (panel.run.hint or "")
    sim.extra = {}
    wait_for(lambda: not panel.split)
    assert not panel.split and panel.run.options == ("pause", "resume", "reset")
    assert not panel.speed.disabled and panel.speed.hint is None


def test_fh_sliders_span_the_limits_in_force(rig: tuple[Dashboard, FakeSim]) -> None:
    dash, _ = rig
    assert dash.panel is not None and dash.info is not None
    assert dash.panel.limits_in_force.content.startswith("in force:")
    assert all(s.max == -s.min > 0 for s in dash.panel.fh)
