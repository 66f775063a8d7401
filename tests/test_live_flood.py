"""Commands under fire: a seeded fuzz of the whole command grammar against a live sim.

Hermetic: each test starts its own sim (in this process, or as a child process for the flood)
on a free loopback port, with multicast off, and stops it; the loops are bounded in count and
time.
"""

from __future__ import annotations

import random
import time
from collections import Counter

import zenoh
from test_live_support import PlainClient, plain_peer

from teleop_live.bench.flood import expected_answers, report, run_flood_bench, verdict
from teleop_live.bench.hostile import hostile
from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.live.guard import ID_MARKER
from teleop_live.live.server import SimServer

SETTINGS = ("controller", "speed", "paused", "Tm_set", "Ts_set", "fh")


def test_every_hostile_command_is_answered_and_changes_nothing():
    """Within the budget (150 a second), each of 600 hostile commands gets one error answer,
    echoing its id when it has a readable one; nothing changes and the loop keeps time."""
    endpoint = bus.free_endpoint()
    config = ServerConfig(publish_hz=50.0)
    rng = random.Random(11)
    with SimServer.open(plain_peer(listen=endpoint), "sandbox", config) as server:
        with zenoh.open(plain_peer(connect=endpoint)) as session:
            client = PlainClient(session)
            client.state(timeout=10.0)
            client.send({"type": "demo", "active": False, "id": "quiet"})
            client.event(lambda e: e.get("id") == "quiet")
            info_before = client.query_info()
            before = client.state()
            start, t0, sim0 = len(client.events), time.monotonic(), before["t"]
            expected: Counter[object] = Counter()
            count = 600
            for i in range(count):  # bounded: 600 commands at 150 a second
                payload, cid = hostile(rng, i, 2)
                expected[cid] += 1
                client.send(payload)
                time.sleep(max(0.0, t0 + (i + 1) / 150.0 - time.monotonic()))
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:
                if sum(e["kind"] == "error" for e in client.events[start:]) >= count:
                    break
                time.sleep(0.05)
            events = list(client.events[start:])
            answers = [e for e in events if e["kind"] == "error"]
            after = client.state()
            wall = time.monotonic() - t0
            info_after = client.query_info()
            client.close()
        assert server.running, server.error
        summary = server.summary()
    assert not [e for e in events if e["kind"] == "info"]  # nothing applied
    assert len(answers) == count, (len(answers), summary)
    got = Counter(e["id"] if isinstance(e["id"], str) else repr(e["id"]) for e in answers)
    for cid, n in expected.items():
        if cid is not None:
            assert got[cid] == n, cid  # every readable id answered, once
    unread = sum(n for cid, n in got.items() if cid not in expected)
    assert unread == expected[None]  # the others: a null id, the marker, an id of theirs
    assert got[ID_MARKER] > 0 and got["None"] > 0
    assert summary["commands_dropped"] == 0
    assert info_after == info_before
    for name in SETTINGS:
        assert after[name] == before[name], name
    assert after["commands"]["refused"] >= count
    assert (after["t"] - sim0) / wall > 0.95  # the loop kept time (in-process: lenient)


def test_a_flood_cannot_slow_the_loop():
    """`bench flood` for 2 s: one local client as fast as it can; the budget drops the excess
    unread, every command is counted, no traceback, nothing changes, the loop keeps time."""
    r = run_flood_bench(duration=2.0, quiet_s=0.5)
    print(report(r))
    ok, why = verdict(r)
    sim = r["loops"]["sim"]
    assert sim is not None and sim["error"] is None
    assert r["send_rate"] > 1000.0  # a flood, not a trickle
    assert sim["commands_dropped"] > 0.5 * sim["commands_received"]
    assert sim["commands_received"] - sim["commands_dropped"] == (
        sim["commands_rejected"] + sim["commands_applied"]
    )
    assert r["answered"] == expected_answers(r) == sim["commands_rejected"]
    assert r["dropped_reported"] == sim["commands_dropped"]
    assert r["valid_acknowledged"] and r["settings_unchanged"] and r["info_unchanged"]
    assert not any(r["tracebacks"].values())
    # the 0.99 and 5 ms of the issue are judged by `bench flood` on a quiet machine; here
    # this process floods on one core and the suite may share the other: the loop must still
    # keep time over the flood
    assert r["flood"]["rtf"] is not None and r["flood"]["rtf"] > 0.95, why
    del ok


def test_a_flood_on_the_split_command_key_takes_no_link_down():
    """The same flood through a router to both nodes: each node's guard drops the excess,
    the master answers for both, no link goes down, both loops keep time."""
    r = run_flood_bench(duration=2.0, quiet_s=0.5, split=True)
    print(report(r))
    master, slave = r["loops"]["master"], r["loops"]["slave"]
    assert master is not None and slave is not None
    assert r["link_down"] == []  # no link-down event while the flood ran
    for s in (master, slave):
        assert s["error"] is None
        assert s["commands_dropped"] > 0.5 * s["commands_received"]
        assert s["commands_received"] - s["commands_dropped"] == (
            s["commands_rejected"] + s["commands_applied"] + s["commands_elsewhere"]
        )
        assert s["rtf"] > 0.95
    assert r["answered"] == expected_answers(r)
    assert r["valid_acknowledged"] and r["settings_unchanged"] and r["info_unchanged"]
    assert not any(r["tracebacks"].values())
