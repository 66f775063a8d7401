"""Helpers of the live tests: a plain Zenoh client (zenoh + json only, as docs/zenoh.md shows).

It deliberately does not use :mod:`teleop_live.wire.schema` to decode: a client that reads only
docs/zenoh.md must be able to do what this one does.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh


def plain_peer(*, listen: str | None = None, connect: str | None = None) -> zenoh.Config:
    """A Zenoh peer with multicast scouting off on explicit loopback endpoints."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    conf.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    return conf


class PlainClient:
    """Subscribes to state/info/event under ``prefix``, publishes commands, queries info."""

    def __init__(self, session: zenoh.Session, prefix: str = "teleop") -> None:
        self.session = session
        self.prefix = prefix
        self.states: list[dict[str, Any]] = []
        self.state_times: list[float] = []
        self.infos: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self._cond = threading.Condition()
        self._pub = session.declare_publisher(f"{prefix}/cmd")
        self._subs = [
            session.declare_subscriber(f"{prefix}/{name}", self._callback(store))
            for name, store in (
                ("state", self.states),
                ("info", self.infos),
                ("event", self.events),
            )
        ]

    def _callback(self, store: list[dict[str, Any]]) -> Callable[[zenoh.Sample], None]:
        def callback(sample: zenoh.Sample) -> None:
            msg = json.loads(sample.payload.to_bytes())
            with self._cond:
                store.append(msg)
                if store is self.states:
                    self.state_times.append(time.monotonic())
                self._cond.notify_all()

        return callback

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._pub.undeclare()

    def send(self, command: dict[str, Any] | bytes) -> None:
        payload = (
            command if isinstance(command, bytes) else json.dumps({"v": 1, **command}).encode()
        )
        self._pub.put(payload)

    def query_info(self, timeout: float = 2.0) -> dict[str, Any]:
        for reply in self.session.get(f"{self.prefix}/info", timeout=timeout):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_bytes())
        raise AssertionError("no reply to the info query")

    def wait(
        self,
        store: list[dict[str, Any]],
        predicate: Callable[[dict[str, Any]], bool],
        timeout: float = 5.0,
        start: int = 0,
    ) -> dict[str, Any]:
        """The first message in ``store[start:]`` satisfying ``predicate``; fails after timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            i = start
            while True:
                while i < len(store):
                    if predicate(store[i]):
                        return store[i]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0:
                    last = store[-1] if store else None
                    raise AssertionError(f"no matching message after {timeout} s; last: {last!r}")
                self._cond.wait(left)

    def state(
        self,
        predicate: Callable[[dict[str, Any]], bool] = lambda m: True,
        timeout: float = 5.0,
        *,
        fresh: bool = True,
    ) -> dict[str, Any]:
        """The first state satisfying ``predicate`` (only ones arriving from now if fresh)."""
        return self.wait(self.states, predicate, timeout, len(self.states) if fresh else 0)

    def event(
        self, predicate: Callable[[dict[str, Any]], bool], timeout: float = 5.0, start: int = 0
    ) -> dict[str, Any]:
        return self.wait(self.events, predicate, timeout, start)
