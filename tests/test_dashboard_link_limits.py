"""What the dashboard process receives is bounded before it is decoded (dashboard/link.py)."""

from __future__ import annotations

import json
import time

import zenoh
from test_live_support import plain_peer

from teleop_live.dashboard.link import MAX_BYTES, RATES, ZenohLink
from teleop_live.live import bus
from teleop_live.wire import schema


def _wait(predicate, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    return predicate()


def test_bad_oversized_and_flooded_messages_are_counted_not_raised(caplog):
    endpoint = bus.free_endpoint()
    states: list[dict] = []

    def on_state(msg: dict) -> None:
        if msg.get("boom"):
            raise RuntimeError("a handler that cannot take it")
        states.append(msg)

    with (
        zenoh.open(plain_peer(listen=endpoint)) as sim,
        zenoh.open(plain_peer(connect=endpoint)) as dash,
    ):
        link = ZenohLink(dash, "teleop", on_state=on_state, on_info=lambda m: None,
                         on_event=lambda m: None)  # fmt: skip
        pub = sim.declare_publisher("teleop/state")
        good = {"v": 1, "type": "state", "t": 0.0}
        assert _wait(lambda: (pub.put(json.dumps(good)), len(states) > 0)[1])
        time.sleep(1.0)  # the budget refills after the puts above (many, on a loaded machine)
        refused, dropped = link.refused, link.dropped
        bad = [
            b"\xff garbage",
            b"[1, 2]",
            json.dumps({"v": 2, "type": "state"}).encode(),
            json.dumps({"v": 1, "type": "info"}).encode(),  # not what the key carries
            json.dumps({**good, "boom": True}).encode(),
            b'{"v": 1, "type": "state", "pad": "' + b"x" * MAX_BYTES[schema.STATE] + b'"}',
            b"[" * 5000,
        ]
        for payload in bad:
            pub.put(payload)
        assert _wait(lambda: link.refused - refused == len(bad)), (
            link.refused - refused,
            link.dropped - dropped,
        )
        rate, burst = RATES[schema.STATE]
        flood = json.dumps(good).encode()
        for _ in range(int(burst + 3 * rate)):  # bounded: a few thousand at once
            pub.put(flood)
        assert _wait(lambda: link.dropped > 0)
        time.sleep(1.0)  # the budget refills: messages are taken again
        before = len(states)
        assert _wait(lambda: (pub.put(flood), len(states) > before)[1])
        link.close()
    assert "Traceback" not in caplog.text
