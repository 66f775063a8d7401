"""The processes ``teleop-live serve`` starts, each runnable alone: sim, listener, dashboard.

Each one runs until its duration ends or SIGINT/SIGTERM arrives, then shuts down cleanly (Zenoh
declarations undeclared, session closed). The parent learns that a child is up from a *ready
file* the child writes, and reads its figures from a JSON *summary file*: no pipes to drain.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import zenoh

from teleop_live.core.errors import TeleopError
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.wire import schema


@contextmanager
def stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGINT or SIGTERM while inside the block (main thread only)."""
    stop = threading.Event()

    def handler(signum: int, frame: object) -> None:
        stop.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def write_json(path: str | Path | None, data: dict[str, Any]) -> None:
    """Write ``data`` atomically (a reader never sees half a file)."""
    if path is None:
        return
    p = Path(path)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(json.dumps(data), encoding="utf-8")
    tmp.replace(p)


def run_sim(
    zenoh_config: zenoh.Config,
    scenario: str,
    config: ServerConfig,
    *,
    duration: float | None = None,
    ready_file: str | None = None,
    summary_file: str | None = None,
    quiet: bool = False,
) -> dict[str, Any]:
    """Serve the simulation until ``duration`` s have passed or a signal; returns the summary."""
    with stop_on_signals() as stop, SimServer.open(zenoh_config, scenario, config) as server:
        if not quiet:
            print(
                f"teleop-live sim: {server.sim.scenario.sim.name} at {1 / server.sim.dt:.0f} Hz, "
                f"state on {server.key(schema.STATE)} at {config.publish_hz:g} Hz",
                flush=True,
            )
        write_json(ready_file, {"pid_ready": True})
        deadline = None if duration is None else time.monotonic() + duration
        while not stop.is_set() and server.running:
            left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if left <= 0:
                break
            stop.wait(left)
        summary = server.summary()
    write_json(summary_file, summary)
    if summary["error"]:
        raise TeleopError(f"the simulation loop stopped: {summary['error']}")
    return summary


class StateCounter:
    """A plain subscriber counting state messages (and events) on ``<prefix>/*``."""

    def __init__(self, session: zenoh.Session, prefix: str) -> None:
        self.received = 0
        self.events: dict[str, int] = {}
        self.last: dict[str, Any] | None = None
        self.first_at: float | None = None
        self.last_at: float | None = None
        self.seq_gaps = 0
        self._lock = threading.Lock()
        self._subs = [
            session.declare_subscriber(schema.key(prefix, schema.STATE), self._on_state),
            session.declare_subscriber(schema.key(prefix, schema.EVENT), self._on_event),
        ]

    def _on_state(self, sample: zenoh.Sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        now = time.monotonic()
        with self._lock:
            if self.last is not None and msg["seq"] != self.last["seq"] + 1:
                self.seq_gaps += 1
            self.received += 1
            self.last = msg
            self.first_at = now if self.first_at is None else self.first_at
            self.last_at = now

    def _on_event(self, sample: zenoh.Sample) -> None:
        kind = json.loads(sample.payload.to_bytes()).get("kind", "?")
        with self._lock:
            self.events[kind] = self.events.get(kind, 0) + 1

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

    def summary(self) -> dict[str, Any]:
        with self._lock:
            span = (self.last_at - self.first_at) if self.first_at and self.last_at else 0.0
            return {
                "received": self.received,
                "rate": (self.received - 1) / span if span > 0 else 0.0,
                "seq_gaps": self.seq_gaps,
                "events": dict(self.events),
                "last_t": self.last["t"] if self.last else None,
            }


def run_listener(
    zenoh_config: zenoh.Config,
    prefix: str,
    duration: float,
    *,
    wait: float = 30.0,
    summary_file: str | None = None,
) -> dict[str, Any]:
    """Wait up to ``wait`` s for the first state, then count state messages for ``duration`` s."""
    with stop_on_signals() as stop, zenoh.open(zenoh_config) as session:
        counter = StateCounter(session, prefix)
        give_up = time.monotonic() + wait
        while counter.received == 0 and time.monotonic() < give_up and not stop.is_set():
            stop.wait(0.02)
        stop.wait(duration if counter.received else 0.0)
        counter.close()
        summary = counter.summary()
    write_json(summary_file, summary)
    return summary


def run_dashboard_process(zenoh_config: zenoh.Config, prefix: str, host: str, port: int) -> None:
    """The viser dashboard until a signal (imported here: the sim side never loads it)."""
    try:
        from teleop_live.dashboard import run_dashboard  # noqa: PLC0415 (the sim never loads viser)
    except ImportError as exc:
        raise TeleopError(f"the dashboard is not available in this build: {exc}") from None
    with stop_on_signals() as stop:
        run_dashboard(zenoh_config, prefix, host=host, port=port, stop_event=stop)
