"""``teleop-live serve``, ``sim`` and ``listen`` as real processes on free loopback ports."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from teleop_live.core.errors import TeleopError
from teleop_live.live import bus

CLI = [sys.executable, "-m", "teleop_live"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children_of(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"


def test_headless_serve_runs_and_prints_a_summary():
    endpoint = bus.free_endpoint()
    out = subprocess.run(
        [*CLI, "serve", "--headless", "--duration", "3", "--zenoh-listen", endpoint],
        check=False, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    sim = re.search(
        r"sim: (\d+) steps, [\d.]+ s simulated in [\d.]+ s \(rtf ([\d.]+)\), (\d+) state messages "
        r"sent, (\d+) deadline misses, lag p99 [\d.]+ ms, violations m (\d+) s (\d+)",
        out.stdout,
    )
    sub = re.search(r"subscriber: (\d+) state messages received \(([\d.]+) Hz\)", out.stdout)
    assert sim and sub, out.stdout
    assert int(sim[1]) > 2500 and 0.95 < float(sim[2]) < 1.05
    sent, received = int(sim[3]), int(sub[1])
    assert 150 <= received <= sent
    assert 50.0 <= float(sub[2]) <= 70.0


def test_serve_stops_both_processes_on_sigint():
    port = free_port()
    endpoint = bus.free_endpoint()
    proc = subprocess.Popen(
        [*CLI, "serve", "--port", str(port), "--zenoh-listen", endpoint],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 45
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1) as r:
                    assert r.status == 200
                break
            except OSError:
                assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
                assert time.monotonic() < deadline, "the dashboard never answered"
                time.sleep(0.2)
        kids = children_of(proc.pid)
        assert len(kids) == 2  # the sim and the dashboard
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        assert time.monotonic() - t0 < 8
        assert all(gone(k) for k in kids)
        output = proc.stdout.read() if proc.stdout else ""
        assert f"dashboard at http://127.0.0.1:{port}" in output
        assert re.search(r"sim: \d+ steps", output), output
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_sim_refuses_a_port_in_use():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        out = subprocess.run([*CLI, "sim", "--zenoh-listen", endpoint, "--duration", "1"],
                             check=False, capture_output=True, text=True, timeout=30)  # fmt: skip
    assert out.returncode == 2
    assert out.stderr.strip() == (
        f"teleop-live: error: zenoh port in use: {endpoint} (another teleop-live sim?); "
        "pick another with --zenoh-listen tcp/127.0.0.1:PORT"
    )


def test_bad_zenoh_config_is_one_line(tmp_path):
    bad = tmp_path / "bad.json5"
    bad.write_text("{mode: }")
    with pytest.raises(TeleopError, match=r"^zenoh config bad.json5 is not valid: .+") as exc:
        bus.load_config(bad)
    assert "\n" not in str(exc.value)
    with pytest.raises(TeleopError, match=r"^zenoh config not found: /nonexistent.json5$"):
        bus.load_config("/nonexistent.json5")


def test_shipped_zenoh_configs_are_loopback_without_multicast():
    for path in (bus.EMBEDDED, bus.ROUTER):
        conf = bus.load_config(path)
        assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    embedded = bus.load_config(bus.EMBEDDED)
    assert json.loads(embedded.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    router = bus.load_config(bus.ROUTER)
    assert json.loads(router.get_json("mode")) == "client"
    assert json.loads(router.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
