"""The split deployment end to end: a router, a master node and a slave node as processes on
loopback (teleop_live/nodes/launch.py, node.py), against the single-process loop and through
the faults of a real link: a slave killed and started again, a router killed and restarted.
"""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from split_support import (
    SCENARIO,
    Procs,
    Watcher,
    fetch_recording,
    link_event,
    rebuilt_errors,
)
from test_dashboard_support import free_port

from teleop_live.dashboard import Dashboard, load_config
from teleop_live.live import bus
from teleop_live.run.metrics import run_metrics
from teleop_live.run.recordings.npz import read_recording
from teleop_live.run.recordings.split import merge_recordings
from teleop_live.run.runner import simulate
from teleop_live.spec.row import PORT_RECORDED
from teleop_live.spec.scenario import load_scenario
from teleop_live.wire.commands import Delay, HumanForce

UNTIL = 3.0
"""s of simulated time of the equivalence runs (paper_sim converges in 0.3 s)."""


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.close()


def verdict(m: dict[str, Any], duration: float) -> str:
    """'held' if neither side left the envelope and both converged before the end."""
    sides = (m["master"], m["slave"])
    held = all(s["outside_samples"] == 0 and s["convergence_time"] < duration for s in sides)
    return "held" if held else "violated"


def close(a: float, b: float, rel: float = 0.05) -> bool:
    return abs(a - b) <= rel * max(abs(a), abs(b)) or abs(a - b) < 1e-9


def test_split_run_matches_the_single_process_run(procs: Procs, tmp_path: Path) -> None:
    procs.router()
    # A link timeout below the 600 ms delays: a stall of this busy machine is held over (the
    # delay model still names a sample that has arrived), not taken for a lost link.
    for side in ("slave", "master"):
        out = str(tmp_path / f"{side}.npz")
        procs.node(side, "--until", str(UNTIL), "--out", out, "--link-timeout", "0.5")
    for side in ("master", "slave"):
        assert procs.wait_exit(side) == 0, procs.logs()
    (m, meta), (s, _) = (read_recording(tmp_path / f"{side}.npz") for side in ("master", "slave"))
    split = merge_recordings(m, s, meta["sim"]["dt"])
    steps = int(split["t"].size)
    assert steps >= UNTIL / meta["sim"]["dt"]
    sc = load_scenario(SCENARIO)
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, duration=steps * sc.sim.dt))
    simulate(sc, out=tmp_path / "single.npz")
    single_arrays, single_meta = read_recording(tmp_path / "single.npz")
    got, want = run_metrics(split, meta), run_metrics(single_arrays, single_meta)
    for side in ("master", "slave"):
        for name in ("peak_xi", "convergence_time", "outside_samples"):
            assert close(got[side][name], want[side][name]), (side, name, got, want)
    assert verdict(got, UNTIL) == verdict(want, UNTIL) == "held"
    # The transport was measured and is far below the 600 ms delays: the delivered samples
    # are those of the single-process loop (so here the two runs agree to the bit).
    for side in ("master", "slave"):
        summary = json.loads((tmp_path / f"{side}.json").read_text())
        assert summary["received"] >= steps - 20 and summary["link_changes"]["up"] == 0
        # at most one link-down: at the end, when the other node stopped first
        assert summary["link_changes"]["down"] <= 1, summary["link_changes"]
        assert 0 < summary["transport_p50"] <= summary["transport_p99"] < 0.5  # < 600 ms
        assert not any(summary["dropped"].values()), summary["dropped"]
    # one host, one monotonic clock: the offset the slave estimates from round trips is ~0
    slave = json.loads((tmp_path / "slave.json").read_text())
    assert slave["rtt"] is not None and 0 < slave["rtt"] < 0.05
    assert abs(slave["clock_offset"]) <= max(slave["rtt"], 1e-3)
    # Bit for bit until the first node stops: the other then hears its liveliness token go
    # and runs the safe law for its last few steps (the nodes stop within 50 ms, --until).
    n = min(single_arrays["t"].size, steps) - 100
    for name in ("qm", "qs", "Tm", "Ts"):
        np.testing.assert_allclose(split[name][:n], single_arrays[name][:n], atol=1e-9)


def _wave_scenario(tmp_path: Path) -> Path:
    """paper_sim under wave variables, as a scenario file."""
    from teleop_live.spec.scenario import PRESETS_DIR

    text = (PRESETS_DIR / f"{SCENARIO}.toml").read_text(encoding="utf-8")
    text = text.replace('name = "proposed"', 'name = "wave"', 1)
    text = text.replace('"../../urdf/', f'"{PRESETS_DIR.parent.parent / "urdf"}/', 1)
    scenario = tmp_path / "wave.toml"
    scenario.write_text(text, encoding="utf-8")
    return scenario


def test_a_law_s_payload_crosses_the_split_deployment(procs: Procs, tmp_path: Path) -> None:
    """Wave variables on two nodes: the waves cross in the binary frames (3 n + n floats a
    sample) and the run's errors and torques are the single process's, and so are the merged
    recording's port arrays (each side's own from that side's node)."""
    scenario = _wave_scenario(tmp_path)
    procs.router()
    for side in ("slave", "master"):
        out = str(tmp_path / f"{side}.npz")
        procs.node(
            side, "--until", str(UNTIL), "--out", out, "--link-timeout", "0.5",
            scenario=str(scenario),
        )  # fmt: skip
    for side in ("master", "slave"):
        assert procs.wait_exit(side) == 0, procs.logs()
    (m, meta), (s, _) = (read_recording(tmp_path / f"{side}.npz") for side in ("master", "slave"))
    assert meta["controller"]["name"] == "wave"
    split = merge_recordings(m, s, meta["sim"]["dt"])
    steps = int(split["t"].size)
    sc = load_scenario(scenario)
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, duration=steps * sc.sim.dt))
    simulate(sc, out=tmp_path / "single.npz")
    single, _ = read_recording(tmp_path / "single.npz")
    for side in ("master", "slave"):
        summary = json.loads((tmp_path / f"{side}.json").read_text())
        assert not any(summary["dropped"].values()), summary["dropped"]  # no frame refused
    n = min(single["t"].size, steps) - 100  # until the first node stops (as above)
    assert np.abs(single["taum"][:n]).max() > 0.1  # the waves drove the arms
    for name in ("em", "es", "taum", "taus", "qm", "qs"):
        np.testing.assert_allclose(split[name][:n], single[name][:n], atol=1e-9, err_msg=name)
    assert not m["pays"].any() and not s["paym"].any()  # each node fills its own side's
    assert np.abs(split["pays"][:n]).max() > 0.01
    for name in PORT_RECORDED:
        np.testing.assert_allclose(split[name][:n], single[name][:n], atol=1e-9, err_msg=name)


def test_a_recording_of_a_law_with_ports_joins_each_side_s_port_arrays(
    procs: Procs, tmp_path: Path
) -> None:
    """The record button under wave variables: the slave streams its halves with its port
    columns (the current law's), so the recording joined at the master holds the port arrays,
    each side's own from its node, equal to the single process's."""
    scenario = _wave_scenario(tmp_path)
    procs.router()
    watcher = Watcher(procs.endpoint)
    try:
        start = time.monotonic()
        for side in ("slave", "master"):
            procs.node(side, "--link-timeout", "0.5", scenario=str(scenario))
        wait_running(watcher, start)
        since = time.monotonic()
        watcher.command({"type": "record", "active": True})
        watcher.wait("event", lambda m: m.get("state") == "started", 10, since)
        time.sleep(1.0)
        watcher.command({"type": "record", "active": False})
        _, saved = watcher.wait("event", lambda m: m.get("state") == "saved", 10, since)
        a, meta = fetch_recording(watcher.session, saved["name"])
    finally:
        watcher.close()
    assert meta["controller"]["name"] == "wave"
    assert "gaps" not in meta and set(PORT_RECORDED) <= set(a)
    dt = meta["sim"]["dt"]
    k = np.rint(a["t"] / dt).astype(np.int64)
    assert k.size > 500 and np.all(np.diff(k) == 1)
    assert np.abs(a["pays"]).max() > 0.01 and np.abs(a["paym_delayed"]).max() > 0.01
    sc = load_scenario(scenario)
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, duration=(k[-1] + 1) * dt))
    _, rec, error = simulate(sc)
    assert error is None
    single = rec.arrays()
    at = np.rint(single["t"] / dt).astype(np.int64)
    _, i_rec, i_single = np.intersect1d(k, at, return_indices=True)
    assert i_rec.size == k.size
    for name in ("qm", "qs", *PORT_RECORDED):
        np.testing.assert_allclose(a[name][i_rec], single[name][i_single], atol=1e-9, err_msg=name)


def wait_running(watcher: Watcher, since: float, timeout: float = 60) -> None:
    def both_up(m: dict[str, Any]) -> bool:
        return m.get("link") == {"m": "up", "s": "up"} and m["t"] > 0.2

    watcher.wait("state", both_up, timeout, since)


def inside(m: dict[str, Any]) -> bool:
    return m["link"] == {"m": "up", "s": "up"} and max(m["xi_norm_m"], m["xi_norm_s"]) < 1.0


def test_a_killed_slave_puts_the_master_in_the_safe_law_and_a_new_one_resyncs(
    procs: Procs,
) -> None:
    procs.router()
    watcher = Watcher(procs.endpoint)
    try:
        start = time.monotonic()
        procs.node("slave")
        procs.node("master")  # the default deadline: liveliness sees the kill first
        wait_running(watcher, start)
        # commands reach the node they concern, which acknowledges them
        sent = time.monotonic()
        for i, cmd in enumerate((Delay(T_m=0.5), HumanForce(fh=(0.5, 0.0)), Delay(T_s=0.55))):
            watcher.command(cmd.to_json() | {"id": i})
        for i, node in enumerate(("slave", "master", "master")):
            applied = watcher.wait("event", lambda m, i=i: m["id"] == i, 5, sent)[1]
            assert applied["kind"] == "info" and applied["node"] == node, applied
        watcher.wait("state", lambda m: m["Tm_set"] == 0.5 and m["Ts_set"] == 0.55, 5, sent)
        # a dashboard recording runs across the kill and the restart
        since = time.monotonic()
        watcher.command({"type": "record", "active": True})
        watcher.wait("event", lambda m: m.get("state") == "started", 10, since)
        time.sleep(0.5)
        killed = time.monotonic()
        procs.kill("slave")
        heard, event = watcher.wait("event", link_event("master", "down"), 5, killed)
        detection = heard - killed
        print(f"link down heard {detection * 1e3:.1f} ms after SIGKILL: {event['message']}")
        # The master hears the slave's liveliness token go (the router sees its TCP session
        # close) within a few ms, long before the silence deadline; hearing the event here
        # adds the way to this client.
        assert event["cause"] == "liveliness", event  # not the 2 s silence deadline
        assert detection < 0.25, event
        assert "safe law" in event["message"]
        # the master keeps stepping alone, in the safe law, and says so in the merged state
        _, state = watcher.wait("state", lambda m: m["link"]["m"] == "down", 5, heard)
        t_down = state["t"]
        watcher.wait("state", lambda m: m["t"] > t_down + 0.5, 5, heard)
        assert procs.procs["master"].poll() is None
        again = time.monotonic()
        procs.node("slave", name="slave2")
        watcher.wait("event", link_event("master", "up"), 60, again)
        watcher.wait("event", link_event("slave", "up"), 10, again)
        # both sides resynchronised: the error is back inside the (restarted) envelope
        when, state = watcher.wait("state", inside, 10, again)
        print(f"restarted slave: inside the envelope {when - again:.2f} s after its start")
        watcher.wait("state", lambda m: m["t"] > state["t"] + 1.0, 5, when)
        with watcher.lock:
            later = [m for w, m in watcher.states if w > when]
        # while the link is up it holds there (a stall of this busy machine beyond the 50 ms
        # timeout may take the link down again for a while: the safe law, then a resync)
        linked = [m for m in later if m["link"] == {"m": "up", "s": "up"}]
        bad = [(m["t"], m["xi_norm_m"], m["xi_norm_s"]) for m in linked if not inside(m)]
        assert not bad, bad[:20]
        watcher.wait("state", inside, 10, time.monotonic())  # and the link is up again
        assert procs.procs["master"].poll() is None
        # The recording: every step of the master, the slave's halves where the slave ran,
        # a marked gap (NaN, listed in the meta) where it did not: nothing interpolated.
        stop = time.monotonic()
        watcher.command({"type": "record", "active": False})
        _, saved = watcher.wait("event", lambda m: m.get("state") == "saved", 10, stop)
        a, meta = fetch_recording(watcher.session, saved["name"])
        k = np.rint(a["t"] / 1e-3).astype(np.int64)
        assert np.all(np.diff(k) == 1) and np.isfinite(a["qm"]).all()
        hole = np.isnan(a["qs"]).any(axis=1)
        gaps = [g for g in meta["gaps"] if g["side"] == "slave"]
        assert gaps and meta["split"]["gap_steps"]["slave"] == hole.sum() > 0
        in_gap = np.zeros(k.size, dtype=bool)
        for g in gaps:
            in_gap |= (k >= g["from_step"]) & (k <= g["to_step"])
        assert np.array_equal(in_gap, hole)  # the gap is exactly the rows marked
        for name in ("qs", "dqs", "taus", "es", "Tm"):
            assert np.isnan(a[name][hole]).all() and np.isfinite(a[name][~hole]).all(), name
        t_kill = max(g["t0"] for g in gaps)
        assert a["t"][~hole].min() < t_kill < a["t"][~hole].max()  # halves on both sides
        checked = rebuilt_errors(a, 1e-3)
        print(f"recording across the restart: {k.size} rows, gaps {gaps}, checks {checked}")
        for rows, err in checked.values():
            assert rows > 200 and err < 1e-12
    finally:
        watcher.close()


def test_serve_split_runs_the_router_both_nodes_and_a_subscriber() -> None:
    endpoint = bus.free_endpoint()
    out = subprocess.run(
        [sys.executable, "-m", "teleop_live", "serve", "--split", "--headless", "--duration",
         "3", "--zenoh-listen", endpoint],
        check=False, capture_output=True, text=True, timeout=90,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    for side in ("master", "slave"):
        line = re.search(rf"{side}: (\d+) steps, .* \(rtf ([\d.]+)\).* (\d+) received", out.stdout)
        assert line and int(line[1]) > 2500 and float(line[2]) > 0.95, out.stdout
    sub = re.search(r"subscriber: (\d+) state messages received \(([\d.]+) Hz\)", out.stdout)
    assert sub and int(sub[1]) > 150 and 50 <= float(sub[2]) <= 70, out.stdout


def test_a_router_stopped_or_killed_and_restarted_leaves_both_nodes_running(
    procs: Procs,
) -> None:
    procs.router()
    watcher = Watcher(procs.endpoint)
    try:
        start = time.monotonic()
        timeout = "0.3"
        procs.node("slave", "--link-timeout", timeout)
        procs.node("master", "--link-timeout", timeout)
        wait_running(watcher, start)
        # A silent cut: the router frozen (SIGSTOP), its TCP sessions open: no liveliness
        # change for the Zenoh lease (10 s), so the silence deadline takes each link down.
        frozen = time.monotonic()
        procs.procs["router"].send_signal(signal.SIGSTOP)
        time.sleep(float(timeout) + 0.7)
        procs.procs["router"].send_signal(signal.SIGCONT)
        for side in ("master", "slave"):
            _, down = watcher.wait("event", link_event(side, "down"), 10, frozen)
            print(f"{side}: silent cut detected: {down['message']}")
            assert down["cause"] == "silence" and float(timeout) < down["silent"] < 0.5, down
            watcher.wait("event", link_event(side, "up"), 10, frozen)
        wait_running(watcher, time.monotonic(), timeout=20)
        killed = time.monotonic()
        procs.kill("router")
        time.sleep(1.0)
        for side in ("master", "slave"):
            assert procs.procs[side].poll() is None, procs.logs()
        procs.router(name="router2")
        back = time.monotonic()
        for side in ("master", "slave"):
            watcher.wait("event", link_event(side, "up"), 20, killed)
        wait_running(watcher, back, timeout=20)
        watcher.wait("state", inside, 10, back)
        for side in ("master", "slave"):
            assert procs.procs[side].poll() is None, procs.logs()
    finally:
        watcher.close()
    procs.close()
    for side in ("master", "slave"):
        summary = json.loads((procs.tmp / f"{side}.json").read_text())
        assert summary["error"] is None
        assert summary["link_changes"]["down"] >= 2 and summary["link_changes"]["up"] >= 2
        # the frozen router by the silence, the killed one by the liveliness tokens
        causes = summary["down_causes"]
        assert causes["silence"] >= 1 and causes["liveliness"] >= 1, causes


LOADED_S = 6.0
"""How long the busy loops run beside the nodes, s (the 60 s version: bench split --load 2)."""


def test_the_dashboard_follows_a_split_deployment_that_stays_linked_beside_busy_loops(
    procs: Procs,
) -> None:
    """One deployment, two checks in turn. The dashboard, unchanged, follows both arms and
    records them. Then the overload test, short (bench split --load 2 runs it for 60 s): two
    busy loops at normal priority beside the router and both nodes; no link-down, so no
    safe law."""
    procs.router()
    session = zenoh.open(bus.routed_client_config(connect=procs.endpoint))
    watcher = Watcher(procs.endpoint)
    dash = None
    busy: list[subprocess.Popen[bytes]] = []
    try:
        start = time.monotonic()
        procs.node("slave")
        procs.node("master")
        dash = Dashboard(session, "teleop", port=free_port(), config=load_config())
        assert dash.ready.wait(60), "the dashboard never received the info"
        wait_running(watcher, start)
        deadline = time.monotonic() + 10
        while not dash.connected:
            assert time.monotonic() < deadline, "the dashboard never showed connected"
            time.sleep(0.05)
        # the merged state carries both arms, each from its own node: the slave's moves
        _, first = watcher.wait("state", lambda m: m["t"] > 0.3, 10, start)
        _, later = watcher.wait("state", lambda m: m["t"] > first["t"] + 0.5, 10, start)
        assert later["qs"] != first["qs"] and later["qm"] != first["qm"]
        # The record button: one recording of both arms, at the master (the slave streams
        # its halves), fetched by a query as the dashboard's download does: every step,
        # 1 ms apart, each with both halves, passing the single process's checks.
        since = time.monotonic()
        watcher.command({"type": "record", "active": True})
        watcher.wait("event", lambda m: m.get("state") == "started", 10, since)
        time.sleep(2.0)
        watcher.command({"type": "record", "active": False})
        _, saved = watcher.wait("event", lambda m: m.get("state") == "saved", 10, since)
        a, meta = fetch_recording(session, saved["name"])
        t = a["t"]
        assert t.size == saved["samples"] and t.size > 1500
        assert np.allclose(np.diff(t), 1e-3)
        assert "gaps" not in meta and meta["split"]["gap_steps"] == {"slave": 0, "master": 0}
        for name in ("qm", "qs", "taum", "taus", "es", "em", "Tm", "Ts"):
            assert np.isfinite(a[name]).all(), name
        assert np.ptp(a["qs"], axis=0).max() > 0 and np.ptp(a["taus"], axis=0).max() > 0
        checked = rebuilt_errors(a, 1e-3)
        print(f"recording of both arms: {t.size} rows, e_m/e_s rebuilt: {checked}")
        for rows, err in checked.values():
            assert rows > 500 and err < 1e-12
        dash.close()
        dash = None
        # the overload: both nodes beside two busy loops
        loaded = time.monotonic()
        _, before = watcher.wait("state", lambda m: True, 5, loaded)
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
        time.sleep(LOADED_S)
        for proc in busy:
            proc.kill()
        with watcher.lock:
            downs = [m for w, m in watcher.events if w > loaded and m.get("link") == "down"]
        ran = before["t"] + LOADED_S  # the simulation kept time under the load
        watcher.wait("state", lambda m: m["t"] > ran, 5, loaded)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
        if dash is not None:
            dash.close()
        watcher.close()
        session.close()
    procs.close()
    assert not downs, downs
    for side in ("master", "slave"):
        s = json.loads((procs.tmp / f"{side}.json").read_text())
        print(
            f"{side} beside 2 busy loops: rtf {s['rtf']:.4f}, lag p99 {s['lag_p99'] * 1e3:.1f} "
            f"ms, longest silence {s['silence_max'] * 1e3:.0f} ms, {s['silences']}"
        )
        assert s["rtf"] > 0.98 and s["error"] is None
