"""Helpers of the split-deployment tests: child processes on a loopback router, a watcher.

Every process is a ``python -m teleop_live.cli.live`` child on a free loopback port, started and
stopped by the test (SIGKILL on the way out if it does not stop); the watcher is a Zenoh
client of the same router that keeps the state messages and events it hears.
"""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from teleop_live.live import bus
from teleop_live.wire import schema

SCENARIO = "paper_sim"


class Procs:
    """Child processes by name; :meth:`close` stops every one still running."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.endpoint = bus.free_endpoint()
        self.client = tmp / "client.json5"
        self.client.write_text(bus.routed_client_json5(self.endpoint), encoding="utf-8")

    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        log = (self.tmp / f"{name}.log").open("ab")
        proc = subprocess.Popen(
            [sys.executable, "-m", "teleop_live.cli.live", *argv], stdout=log, stderr=log
        )
        self.procs[name] = proc
        return proc

    def router(self, name: str = "router", config: Path | None = None) -> subprocess.Popen[bytes]:
        ready = self.tmp / f"{name}.ready"
        ready.unlink(missing_ok=True)
        how = ["--listen", self.endpoint] if config is None else ["--zenoh-config", str(config)]
        proc = self.start(name, ["router", *how, "--ready-file", str(ready)])
        self.wait_file(ready, proc)
        return proc

    def node(
        self, side: str, *extra: str, name: str | None = None, config: Path | None = None,
        scenario: str = SCENARIO,
    ) -> subprocess.Popen[bytes]:  # fmt: skip
        name = name or side
        conf = self.client if config is None else config
        argv = ["node", side, scenario, "--zenoh-config", str(conf), "--quiet"]
        argv += ["--summary-file", str(self.tmp / f"{name}.json"), *extra]
        return self.start(name, argv)

    def wait_file(self, path: Path, proc: subprocess.Popen[bytes], timeout: float = 60) -> None:
        deadline = time.monotonic() + timeout
        while not path.exists():
            assert proc.poll() is None, f"exited {proc.returncode}: {self.logs()}"
            assert time.monotonic() < deadline, f"not ready: {self.logs()}"
            time.sleep(0.05)

    def wait_exit(self, name: str, timeout: float = 60) -> int:
        return self.procs[name].wait(timeout)

    def kill(self, name: str) -> None:
        self.procs[name].send_signal(signal.SIGKILL)
        self.procs[name].wait(10)

    def logs(self) -> str:
        return "\n".join(
            f"--- {p.stem}\n{p.read_text(errors='replace')[-3000:]}"
            for p in sorted(self.tmp.glob("*.log"))
        )

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class Watcher:
    """A client of the router keeping the merged states and the events it hears."""

    def __init__(self, endpoint: str | None, config: Path | None = None) -> None:
        self.session = zenoh.open(bus.routed_client_config(config, endpoint))
        self.lock = threading.Lock()
        self.states: list[tuple[float, dict[str, Any]]] = []
        self.events: list[tuple[float, dict[str, Any]]] = []
        key = schema.key(schema.DEFAULT_PREFIX, schema.STATE)
        self._subs = [
            self.session.declare_subscriber(key, self._on(self.states)),
            self.session.declare_subscriber(
                schema.key(schema.DEFAULT_PREFIX, schema.EVENT), self._on(self.events)
            ),
        ]

    def _on(self, into: list[tuple[float, dict[str, Any]]]) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            msg = schema.decode(sample.payload.to_bytes())
            with self.lock:
                into.append((time.monotonic(), msg))
                del into[:-5000]

        return callback

    def wait(
        self, what: str, test: Callable[[dict[str, Any]], bool], timeout: float, since: float
    ) -> tuple[float, dict[str, Any]]:
        """The first state or event (``what``) heard after ``since`` that passes ``test``."""
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                items = list(self.states if what == "state" else self.events)
            for when, msg in items:
                if when >= since and test(msg):
                    return when, msg
            assert time.monotonic() < deadline, f"no {what} as expected in {timeout} s"
            time.sleep(0.01)

    def command(self, msg: dict[str, Any]) -> None:
        self.session.put(schema.key(schema.DEFAULT_PREFIX, schema.CMD), schema.encode(msg))

    def close(self) -> None:
        self.session.close()


def link_event(node: str, link: str) -> Callable[[dict[str, Any]], bool]:
    return lambda m: m.get("kind") == "link" and m.get("node") == node and m.get("link") == link


def rebuilt_errors(a: dict[str, Any], dt: float) -> dict[str, tuple[int, float]]:
    """The recording checks of a single process on a session recording that may start late
    and hold gaps: e_m = q_m[k] - q_s[k - round(Ts[k]/dt)] and e_s likewise, on the rows
    whose delayed row is in the recording and not a gap; (rows checked, largest error)."""
    k = np.rint(a["t"] / dt).astype(np.int64)
    row_of = {int(s): i for i, s in enumerate(k)}
    out = {}
    for e, own, other, delay in (("em", "qm", "qs", "Ts"), ("es", "qs", "qm", "Tm")):
        pairs = []
        for i in range(k.size):
            if not (np.isfinite(a[delay][i]) and np.isfinite(a[e][i]).all()):
                continue  # a gap of this side
            j = row_of.get(int(k[i] - round(float(a[delay][i]) / dt)))
            if j is not None and np.isfinite(a[other][j]).all():
                pairs.append((i, j))
        if not pairs:
            out[e] = (0, float("nan"))
            continue
        rows, then = (np.array(x) for x in zip(*pairs, strict=True))
        err = np.abs(a[e][rows] - (a[own][rows] - a[other][then])).max()
        out[e] = (rows.size, float(err))
    return out


def fetch_recording(session: zenoh.Session, name: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """A session recording by name, as the dashboard's download gets it (arrays, meta)."""
    replies = list(session.get(f"teleop/recording?name={name}", timeout=10))
    assert len(replies) == 1 and replies[0].ok is not None, "one node answers, the master"
    with np.load(io.BytesIO(replies[0].ok.payload.to_bytes())) as data:
        arrays = {key: data[key] for key in data.files if key != "meta"}
        meta = json.loads(str(data["meta"]))
    return arrays, meta
