"""The split deployment end to end: a router, a master node and a slave node as processes on
loopback (teleop_live/live/split.py, node.py), against the single-process loop and through
the faults of a real link: a slave killed and started again, a router killed and restarted.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from split_support import SCENARIO, Procs, Watcher, link_event
from test_dashboard_support import free_port

from teleop_live.commands import Delay, HumanForce
from teleop_live.dashboard import Dashboard, load_config
from teleop_live.live import bus
from teleop_live.live.merge import merge_recordings
from teleop_live.metrics import run_metrics
from teleop_live.recording import read_recording
from teleop_live.runner import simulate
from teleop_live.scenario import load_scenario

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
        assert summary["received"] >= steps - 20 and summary["link"] == "up"
        assert 0 < summary["transport_p50"] <= summary["transport_p99"] < 0.5  # < 600 ms
        assert not any(summary["dropped"].values()), summary["dropped"]
    # one host, one monotonic clock: the offset the slave estimates from round trips is ~0
    slave = json.loads((tmp_path / "slave.json").read_text())
    assert slave["rtt"] is not None and 0 < slave["rtt"] < 0.05
    assert abs(slave["clock_offset"]) <= max(slave["rtt"], 1e-3)
    n = min(single_arrays["t"].size, steps)
    for name in ("qm", "qs", "Tm", "Ts"):
        np.testing.assert_allclose(split[name][:n], single_arrays[name][:n], atol=1e-9)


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
        procs.node("master", "--link-timeout", "0.05")
        wait_running(watcher, start)
        # commands reach the node they concern, which acknowledges them
        sent = time.monotonic()
        for i, cmd in enumerate((Delay(T_m=0.5), HumanForce(fh=(0.5, 0.0)), Delay(T_s=0.55))):
            watcher.command(cmd.to_json() | {"id": i})
        for i, node in enumerate(("slave", "master", "master")):
            applied = watcher.wait("event", lambda m, i=i: m["id"] == i, 5, sent)[1]
            assert applied["kind"] == "info" and applied["node"] == node, applied
        watcher.wait("state", lambda m: m["Tm_set"] == 0.5 and m["Ts_set"] == 0.55, 5, sent)
        killed = time.monotonic()
        procs.kill("slave")
        heard, event = watcher.wait("event", link_event("master", "down"), 5, killed)
        detection = heard - killed
        print(f"link down heard {detection * 1e3:.1f} ms after SIGKILL: {event['message']}")
        # the master detects it within 100 ms: its silence at detection bounds the time from
        # the kill (the last sample came before it); hearing the event adds the way here
        assert event["silent"] < 0.1, event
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


def test_a_router_killed_and_restarted_leaves_both_nodes_running(procs: Procs) -> None:
    procs.router()
    watcher = Watcher(procs.endpoint)
    try:
        start = time.monotonic()
        procs.node("slave")
        procs.node("master")
        wait_running(watcher, start)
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
        assert summary["link_changes"]["down"] >= 1 and summary["link_changes"]["up"] >= 1


def test_the_dashboard_unchanged_follows_both_arms_of_a_split_deployment(procs: Procs) -> None:
    procs.router()
    session = zenoh.open(bus.routed_client_config(connect=procs.endpoint))
    watcher = Watcher(procs.endpoint)
    dash = None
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
        # The record button: one recording, at the master, fetched by a query as the
        # dashboard's download does; the master's rows, 1 ms apart.
        since = time.monotonic()
        watcher.command({"type": "record", "active": True})
        watcher.wait("event", lambda m: m.get("state") == "started", 10, since)
        time.sleep(1.0)
        watcher.command({"type": "record", "active": False})
        _, saved = watcher.wait("event", lambda m: m.get("state") == "saved", 10, since)
        replies = list(session.get(f"teleop/recording?name={saved['name']}", timeout=10))
        assert len(replies) == 1 and replies[0].ok is not None, "one node answers, the master"
        with np.load(io.BytesIO(replies[0].ok.payload.to_bytes())) as data:
            t = data["t"]
        assert t.size == saved["samples"] and t.size > 500
        assert np.allclose(np.diff(t), 1e-3)
    finally:
        if dash is not None:
            dash.close()
        watcher.close()
        session.close()
