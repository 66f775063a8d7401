"""NodeServer (teleop_live/nodes/node.py) in process, on an in-process loopback router: bad
samples from a fake slave are dropped or held and never applied out of order; the nodes each
command's declaration names; the merged view (wire/node_state.py) and the transport histogram.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh

from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.nodes.node import (
    CHANNEL_IN,
    CLOCK,
    HELLO,
    NodeConfig,
    NodeServer,
    TransportHistogram,
)
from teleop_live.spec.row import sample_layout
from teleop_live.wire import commands, schema
from teleop_live.wire.frames import KIND_SAMPLES, encode, session_code
from teleop_live.wire.node_state import SIDE_FIELDS, merge, own_fields

CODE = 1e-4
"""rad per step index: the fake slave's q_1 is its sample's index times CODE."""


class ProbedMaster(NodeServer):
    """A master node keeping, per step, the index of the slave sample it applied."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.applied: list[float] = []
        self._col = sample_layout(self.sim.n)["qs_delayed"].start

    def _after_step(self) -> None:
        super()._after_step()
        self.applied.append(self.sim.row[self._col] / CODE)


@pytest.fixture
def router() -> Iterator[str]:
    endpoint = bus.free_endpoint()
    with zenoh.open(bus.router_config(listen=endpoint)):
        yield endpoint


def test_late_out_of_order_and_duplicated_samples_are_dropped_or_held(router: str) -> None:
    config = ServerConfig(publish_hz=20.0)
    node = NodeConfig(side="master", link_timeout=0.5)
    with (
        zenoh.open(bus.routed_client_config(connect=router)) as ms,
        zenoh.open(bus.routed_client_config(connect=router)) as fake,
    ):
        master = ProbedMaster(ms, "paper_sim", config, node)
        clock: dict[str, Any] = {}
        got = threading.Event()

        def on_clock(sample: zenoh.Sample) -> None:
            clock.update(schema.decode(sample.payload.to_bytes()))
            got.set()

        key = master.key
        fake.declare_subscriber(key(CLOCK), on_clock)
        warnings: list[str] = []
        fake.declare_subscriber(
            key(schema.EVENT),
            lambda s: warnings.append(schema.decode(s.payload.to_bytes())["message"]),
        )
        out = fake.declare_publisher(key(CHANNEL_IN["master"]))
        with master:
            for _ in range(100):  # hello until the master announces its session
                fake.put(key(HELLO), schema.encode({"type": "hello", "session": None}))
                if got.wait(0.1):
                    break
            assert got.is_set()
            session, epoch, dt = clock["session"], clock["epoch"], clock["dt"]
            n = master.sim.n

            def sample(j: int, sess: str = session, side: int = 1, width: int = 3 * n) -> bytes:
                row = np.zeros((1, width))
                row[0, :2] = j * CODE, 0.3  # q
                return encode(KIND_SAMPLES, side, n, session_code(sess), j, time.monotonic(), row)

            old_json = {  # a sample of layout 1 (teleop-live before the binary frames)
                "type": "sample", "session": session, "seq": 0, "t": 0.0, "sent": 0.0,
                "q": [0.0] * n, "dq": [0.0] * n, "ddq": [0.0] * n,
            }  # fmt: skip

            sent = -1
            injected: dict[str, int] = dict.fromkeys(("duplicate", "out_of_order", "early"), 0)
            injected.update(other_session=0, malformed=0, version=0, size=0, side=0)
            end = epoch + 1.5  # 1.5 s of the session: the 600 ms delay delivers 0.9 s of it
            burst = 0
            while time.monotonic() < end:
                now_step = int((time.monotonic() - epoch) / dt)
                if now_step > sent:
                    burst += 1
                    lo = sent + 1
                    if burst % 7 == 3 and now_step - lo >= 3:
                        # out of order: the newest first, the rest late (overtaken)
                        out.put(sample(now_step))
                        for j in range(lo, now_step):
                            out.put(sample(j))
                        injected["out_of_order"] += now_step - lo
                    else:
                        for j in range(lo, now_step + 1):
                            out.put(sample(j))
                        if burst % 5 == 0:
                            out.put(sample(now_step))  # duplicated
                            injected["duplicate"] += 1
                    if burst % 11 == 0:
                        out.put(sample(now_step + 5000))  # beyond the lead: early
                        out.put(sample(now_step + 1, "abcdef"))  # another session
                        nan = bytearray(sample(now_step + 1))
                        nan[-8:] = np.array([np.nan]).tobytes()  # a non-finite value
                        out.put(bytes(nan))
                        out.put(schema.encode(old_json))  # layout 1: another version
                        out.put(b"TLCH\x03" + sample(now_step + 1)[5:])  # layout 3
                        out.put(sample(now_step + 1)[:-8])  # a value short
                        out.put(sample(now_step + 1, width=3 * n + 1))  # rows too wide
                        out.put(sample(now_step + 1, side=0))  # from the master itself
                        injected["early"] += 1
                        injected["other_session"] += 1
                        injected["malformed"] += 1
                        injected["version"] += 2
                        injected["size"] += 2
                        injected["side"] += 1
                    sent = now_step
                time.sleep(0.004)
            time.sleep(0.1)
        dropped = master.dropped
        applied = np.array(master.applied)
        layout_warnings = [m for m in warnings if "layout 1" in m]
    for reason, count in injected.items():
        assert count > 0 and dropped[reason] == count, (reason, count, dropped)
    # the old layout is refused by name (and the master's clock says which layout it speaks)
    assert layout_warnings and "this node reads sample layout 2" in layout_warnings[0]
    assert clock["layout"] == 2
    assert dropped["stale"] == 0
    # never applied out of order: the index applied never goes back; it is the rest (q_1 =
    # the initial q_s) before the delay has passed, then the delayed one held through gaps
    rest = master.sim.q0[1, 0] / CODE
    first = int(np.argmax(np.abs(applied - rest) > 0.5))
    assert np.all(np.abs(applied[:first] - rest) < 1e-6)
    started = applied[first:]
    assert started.size > 500 and started[0] < 5
    steps = np.diff(np.rint(started))
    assert np.all(steps >= 0) and np.count_nonzero(steps == 0) > 0  # held, never back
    assert master.link == "up" and master.link_changes["down"] == 0


def test_each_command_declares_the_nodes_that_apply_and_answer_it() -> None:
    def where(cmd: commands.Command) -> tuple[tuple[str, ...], str]:
        return cmd.at, cmd.answerer()

    assert where(commands.HumanForce(fh=(1.0, 0.0))) == (("master",), "master")
    # both apply a delay (the laws' default gains follow both); its receiver answers
    assert where(commands.Delay(T_m=0.3)) == (("master", "slave"), "slave")
    assert where(commands.Delay(T_s=0.3)) == (("master", "slave"), "master")
    assert where(commands.Delay(T_m=0.3, T_s=0.2)) == (("master", "slave"), "master")
    assert where(commands.Reset()) == (("master", "slave"), "master")
    # the wall acts at the slave, which answers; the master keeps it for the info message
    assert where(commands.Wall(stiffness=1000.0)) == (("master", "slave"), "slave")
    # The dashboard's record button: one recording, at the master (which answers the query).
    assert where(commands.Record(active=True)) == (("master",), "master")
    assert not commands.Pause.split and commands.Reset.split


def test_the_merged_state_takes_each_side_from_its_node() -> None:
    def full(value: float) -> dict[str, Any]:
        state: dict[str, Any] = {"seq": 1, "t": 2.0, "rtf": 1.0}
        for side in SIDE_FIELDS.values():
            state.update(dict.fromkeys(side, value))
        counts = {"m": int(value), "s": int(value)}
        state.update(violations=counts, barrier_clamps=counts, recoveries=counts)
        return {**state, "recovering": counts}

    master, slave = full(1.0), own_fields(full(2.0), "s")
    merged = merge(master, slave)
    assert all(merged[name] == 1.0 for name in SIDE_FIELDS["m"])
    assert all(merged[name] == 2.0 for name in SIDE_FIELDS["s"])
    assert merged["violations"] == {"m": 1, "s": 2} and merged["t"] == 2.0
    assert merge(master, None) == master


def test_the_transport_histogram_gives_bin_edges_in_bounded_memory() -> None:
    h = TransportHistogram(span=0.01, width=1e-4, refresh=0.0)
    assert h.percentile(50) is None
    for d in (0.00011, 0.00012, 0.00035, 5.0, -1.0):
        h.add(d)
    assert len(h.counts) == 101 and h.total == 5
    assert h.percentile(50) == pytest.approx(2e-4)
    assert h.percentile(99) == pytest.approx(0.0101)


def test_the_live_commands_parser_does_not_import_the_simulation() -> None:
    # the dashboard process builds this parser: it must not import the simulation (nor
    # pinocchio, numba) for the split deployment's commands
    code = (
        "import argparse, sys\n"
        "from teleop_live.cli import LIVE_COMMAND_MODULES, register_all\n"
        "register_all(argparse.ArgumentParser().add_subparsers(), LIVE_COMMAND_MODULES)\n"
        "heavy = ('teleop_live.engine.simulation', 'pinocchio', 'numba')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
