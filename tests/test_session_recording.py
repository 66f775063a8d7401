"""Recordings of the live session (teleop_live/run/recordings/session.py) and the server's
``record`` command and ``<prefix>/recording`` queryable (driven without a browser)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from test_dashboard_support import free_port
from test_live_support import PlainClient

from teleop_live.core.errors import TeleopError
from teleop_live.engine.simulation import Simulation
from teleop_live.live.bus import peer_config
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.run.recordings.npz import read_recording
from teleop_live.run.recordings.session import SessionRecorder
from teleop_live.spec.scenario import load_scenario


def _saved() -> tuple[list[Any], threading.Event, Any]:
    got: list[Any] = []
    done = threading.Event()

    def on_saved(saved: Any, why: str) -> None:
        got.append((saved, why))
        done.set()

    return got, done, on_saved


def test_npz_rows_saved_and_served_by_name_only(tmp_path: Path) -> None:
    sim = Simulation(load_scenario("sandbox"))
    got, done, on_saved = _saved()
    rec = SessionRecorder(tmp_path, 1.0, on_saved)
    name = rec.start("npz", n=sim.n, dt=sim.dt, meta=sim.meta(), urdfs={}, label="sandbox")
    assert rec.info()["active"] and rec.info()["name"] == name
    with pytest.raises(TeleopError, match="already recording"):
        rec.start("npz", n=sim.n, dt=sim.dt, meta=sim.meta(), urdfs={}, label="sandbox")
    rows = [sim.step() for _ in range(250)]
    assert all(rec.append(row) for row in rows)
    assert rec.stop() == name
    assert done.wait(10.0)
    saved, why = got[0]
    assert why == "" and saved.samples == 250 and saved.t0 == rows[0][0]
    arrays, meta = read_recording(rec.path_of(name))
    np.testing.assert_allclose(arrays["t"], [r[0] for r in rows])
    assert meta["recording"]["started"] and meta == {**sim.meta(), "recording": meta["recording"]}
    assert rec.path_of(None) == tmp_path / name  # the newest
    for bad in ("../etc/passwd", "other.npz", str(tmp_path / name)):
        with pytest.raises(TeleopError, match="no recording named"):
            rec.path_of(bad)
    rec.close()
    assert (tmp_path / name).exists()  # a directory the user gave keeps its files


def test_length_limit_stops_appending(tmp_path: Path) -> None:
    sim = Simulation(load_scenario("sandbox"))
    _, done, on_saved = _saved()
    rec = SessionRecorder(None, 0.01, on_saved)  # 10 samples at 1 kHz
    rec.start("npz", n=sim.n, dt=sim.dt, meta=sim.meta(), urdfs={}, label="x")
    ok = [rec.append(sim.step()) for _ in range(10)]
    assert ok == [True] * 9 + [False]
    rec.stop("limit")
    assert done.wait(10.0)
    own = rec.directory
    rec.close()
    assert not own.exists()  # the server's temporary directory goes with it


def test_record_command_and_query_over_zenoh(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = ServerConfig(prefix="test_rec", record_dir=str(tmp_path))
    server = SimServer.open(peer_config(listen=[endpoint]), "sandbox", config)
    session = zenoh.open(peer_config(connect=[endpoint]))
    plain = PlainClient(session, "test_rec")
    server.start()
    try:
        plain.state(timeout=10.0)
        plain.send({"type": "record", "active": False, "id": 1})
        plain.event(lambda e: e.get("id") == 1 and e["kind"] == "error", 10.0)
        plain.send({"type": "record", "active": True, "format": "npz", "id": 2})
        started = plain.event(lambda e: e.get("state") == "started", 10.0)
        plain.state(lambda s: s["t"] > started["t"] + 0.3, timeout=10.0, fresh=False)
        plain.send({"type": "record", "active": False, "id": 3})
        saved = plain.event(lambda e: e.get("state") == "saved", 10.0)
        assert saved["name"] == started["name"] and saved["samples"] >= 300
        replies = list(session.get(f"test_rec/recording?name={saved['name']}", timeout=10.0))
        assert replies and replies[0].ok is not None
        data = replies[0].ok.payload.to_bytes()
        assert data == (tmp_path / saved["name"]).read_bytes()
        refused = list(session.get("test_rec/recording?name=../x.npz", timeout=10.0))
        assert refused and refused[0].err is not None
        assert b"no recording named" in refused[0].err.payload.to_bytes()
        info = plain.query_info()
        assert info["recording"]["files"][-1]["name"] == saved["name"]
    finally:
        plain.close()
        server.stop()
        session.close()
