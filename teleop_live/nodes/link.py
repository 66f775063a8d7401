"""SplitTransport: the link of one node of a split deployment (the master or the slave), over
a Zenoh router: the transport of the live loop (:mod:`teleop_live.live.transport`).

Each node runs its own arm (:class:`~teleop_live.engine.arm.ArmSimulation`) in the one live
loop (:class:`~teleop_live.live.server.SimServer`, built by
:class:`~teleop_live.nodes.node.NodeServer`), paced to its own wall clock, and exchanges
samples with the other node through this transport; its role
(:class:`~teleop_live.live.transport.Role`) routes the commands. Its keys (the channel's
frames, the session clock, liveliness, the recording's halves, the ping and the hello, each
node's own state) are the constants below; their table is in docs/split.md, "Keys".

**Clock grid.** Both nodes number steps from one epoch on one clock: step k is taken at
epoch + (k + 1) dt of that clock. The master chooses the epoch (``START_DELAY`` ahead) when
the slave has said hello (or after ``wait_for_slave``) and on reset; a node joining a session
already running starts at the current step (late join). On one host the clock is the
system's monotonic clock (the default); across hosts, ``clock="realtime"`` uses the
synchronised wall clocks (chrony, PTP): the slave estimates the offset from round trips to
the master's ping queryable (NTP's formula, the least round trip of a few) and reports it, a
warning above ``OFFSET_WARNING``. A node that falls more than ``SKIP_AFTER`` behind the grid
skips ahead (the other side holds the gap).

**The link.** A sample is stored at its step index (:meth:`ArmSimulation.receive`): delivered
by the delay model on top of the transport (what has not arrived is held), dropped if it is
a duplicate, overtaken, from another session or outside the history. If no sample arrives
for ``link_timeout`` the link is *down*: the node runs the safe law (gravity compensation and
the P+d damping B: no coupling, no delayed feed-forward, no adaptation) and emits a ``link``
event (the silence is counted while this node runs, not across a stall of its own). When
samples come again the link is *up* once the delivered sample is one sent after the gap: the
node leaves the safe law, its envelope restarts (k0 again) and it emits a ``link`` event. A
node that joins late starts with its link down ("waiting") the same way. The other node's
liveliness token, dropped when its process or its session ends, takes the link down at once
(docs/split.md, "Link health": the rule and the measurements behind ``link_timeout``).

**The loop** wakes at most every ``wake_period`` (a node's CLI: 16 ms), takes the steps due,
and sends them in one frame (:meth:`SplitTransport.after_advance`); it takes the frames
received from a Zenoh ring channel (no Python callback per frame;
:meth:`SplitTransport.before_advance`). A session recording at the master joins the slave's
halves of the rows by step (:mod:`teleop_live.run.recordings.split`).
"""

from __future__ import annotations

import math
import sys
import threading
import time
import uuid
from collections.abc import Callable
from typing import Any

import numpy as np
import zenoh

from teleop_live.core.errors import TeleopError
from teleop_live.core.ratelimit import Budget
from teleop_live.engine.arm import ArmSimulation
from teleop_live.engine.simulation import SIDES
from teleop_live.live.transport import Role, Transport
from teleop_live.nodes.config import CLOCKS, NodeConfig
from teleop_live.run.recordings.session import SessionRecorder
from teleop_live.run.recordings.split import RECORD_LEAD, JoinedRecorder, slave_columns
from teleop_live.spec.scenario import Scenario
from teleop_live.wire import schema
from teleop_live.wire.frames import (
    HEADER_SIZE,
    KIND_ROWS,
    KIND_SAMPLES,
    VERSION,
    FrameError,
    FrameWriter,
    decode,
    describe,
    session_code,
)
from teleop_live.wire.messages import build_state
from teleop_live.wire.node_state import merge as merge_states
from teleop_live.wire.node_state import own_fields

SIDE_KEY = {"master": "m", "slave": "s"}
ROLES = {side: Role(side) for side in SIDES}
"""The role of each node (:class:`~teleop_live.live.transport.Role`)."""
CHANNEL_OUT = {"master": "channel/m2s", "slave": "channel/s2m"}
CHANNEL_IN = {"master": "channel/s2m", "slave": "channel/m2s"}
CLOCK = "node/clock"
PING = "node/master/ping"
HELLO = "node/slave/hello"
NODE_STATE = "node/{side}/state"
ALIVE = "node/{side}/alive"
ROWS = "node/slave/rows"
ROWS_MAX = 64
"""Most recording rows in one frame of the slave's halves."""
ROWS_EVERY = 0.02
"""s: the slave sends its halves of a recording at least this often."""
LIFE_PROOF = 0.1
"""s of the other node's samples that bring the link back after its liveliness token was
dropped, without the token coming back (a restarted router does not replay it): frames
still in flight from a killed node are not taken for it."""
SILENCE_BINS = (0.025, 0.05, 0.1, 0.2, 0.4, 0.8)
"""s: the silences of the link (while up, this node's own stalls excluded) are counted by the
longest of these they reached (the measurements behind ``link_timeout``)."""

CLOCK_EVERY = 1.0
"""s between two announcements of the clock."""
HELLO_EVERY = 0.25
"""s between two hellos of the slave."""
SKIP_AFTER = 0.5
"""s behind the clock grid beyond which a node skips ahead instead of catching up."""
SYNC_EVERY = 10.0
"""s between two clock-offset estimates of the slave."""
PINGS = 5
"""Round trips per offset estimate (the least one is kept)."""
OFFSET_WARNING = 0.002
"""s: a clock offset above this is warned about (the grid assumes synchronised clocks)."""
STALL = 0.02
"""s between two loop iterations that count as this node stalling (its process starved), or
three wake periods if that is longer: the silence of the link is measured from when the node
runs again, not across its own stall."""
HISTOGRAM_BIN = 1e-5
"""s: the transport-delay histogram's bin (1 s range: bounded memory for any run length)."""
DROP_REASONS = (
    "duplicate", "out_of_order", "stale", "early", "malformed", "other_session", "version",
    "size", "side",
)  # fmt: skip
"""Why a received sample was dropped: the channel's (duplicate ... early), non-finite values
(malformed), another session's, and frames refused by their header (:mod:`wire`): another
layout version (a JSON sample of layout 1 among them), another size or joint count, the
wrong sender side."""
SLAVE_STATES = 4
"""The master's ring of the slave's node states (the loop reads the newest)."""
TX_MAX = 64
"""Most samples in one frame (a catch-up after a stall sends its steps in frames this big)."""
CONTROL_RATES = {
    "hello": (50.0, 50), "slave_state": (500.0, 200), "clock": (100.0, 100),
    "clock_query": (100.0, 100), "ping": (200.0, 100),
}  # fmt: skip
"""Messages a second and burst per node-to-node control key (each is sent at a few to 60 Hz):
a flood on one of them is dropped unread and counted, as the commands are."""
CONTROL_MAX_BYTES = 65536
"""Largest control message read, bytes."""
RX_CAPACITY = 4096
"""Frames the channel subscriber's ring holds for the loop (the oldest are dropped beyond)."""
LINK_STATES = ("up", "down", "waiting")


_NATIVE_LE = sys.byteorder == "little"


def _finite(data: bytes, rows: np.ndarray) -> bool:
    """Whether a frame's values are all finite: on a little-endian host over a memoryview
    of the payload (plain CPython, cheaper than numpy's calls on a cold cache)."""
    if _NATIVE_LE:
        return all(map(math.isfinite, memoryview(data)[HEADER_SIZE:].cast("d")))
    return bool(np.isfinite(rows).all())


def _record_window(value: Any) -> dict[str, int | None] | None:
    """The ``record`` entry of a clock message: {"from": step, "until": step or None}."""
    if not isinstance(value, dict):
        return None
    first, until = value.get("from"), value.get("until")
    if not isinstance(first, int) or not (until is None or isinstance(until, int)):
        return None
    return {"from": first, "until": until}


class TransportHistogram:
    """Transport delays in fixed bins (bounded memory for any run length): percentiles, s.

    Bins of ``width`` up to ``span`` (delays beyond it count in the last bin); percentiles
    are recomputed at most every ``refresh`` s of wall time (they are read at the state rate).
    """

    def __init__(
        self, span: float = 0.2, width: float = HISTOGRAM_BIN, refresh: float = 0.5
    ) -> None:
        self.width = width
        self.counts = np.zeros(int(round(span / width)) + 1, dtype=np.int64)
        self.total = 0
        self.refresh = refresh
        self._cache: dict[float, float | None] = {}
        self._cached_at = -math.inf

    def add(self, delay: float) -> None:
        i = min(max(int(delay / self.width), 0), self.counts.size - 1)
        self.counts[i] += 1
        self.total += 1

    def percentile(self, q: float) -> float | None:
        """The upper edge of the bin holding the q-th percentile (None if empty)."""
        now = time.monotonic()
        if now - self._cached_at > self.refresh:
            self._cache, self._cached_at = {}, now
        if q not in self._cache:
            self._cache[q] = self._percentile(q)
        return self._cache[q]

    def _percentile(self, q: float) -> float | None:
        if self.total == 0:
            return None
        i = int(np.searchsorted(np.cumsum(self.counts), q / 100.0 * self.total))
        return (min(i, self.counts.size - 1) + 1) * self.width


class SplitTransport(Transport):
    """The link of one node (see the module docstring): the loop's hooks, as
    :mod:`teleop_live.live.transport` orders them, and the role's part of the session (the
    master announces its clock, the slave joins it)."""

    drops_backlog = False  # a node catches up; far behind the grid, it skips (skip_behind)

    def __init__(self, node: NodeConfig) -> None:
        self.node = node
        self.role = ROLES[node.side]
        self.side = node.side
        self.own = SIDES.index(self.side)
        self.key_side = SIDE_KEY[self.side]
        self.clock = CLOCKS[node.clock]

    def bind(self, loop: Any) -> None:
        """The link's state, once the loop and its simulation are built."""
        super().bind(loop)
        wake = loop.config.wake_period
        self.early = 0.5 * wake
        self._stall = max(STALL, 3.0 * wake)
        self.session_id: str | None = None
        """The session this node steps in (None: waiting for one)."""
        self.epoch = 0.0  # the session's t = 0 on the grid's clock
        self._stepping = False
        self.link = "up"
        self._resume: int | None = None  # first step received after a gap
        self._last_rx = time.monotonic()
        self._woke = self._last_rx  # the last time the loop ran again after a stall
        self._rx_sub: Any = None  # the channel's subscriber (a ring the loop drains)
        self._session_code = 0  # the session id as frames carry it
        self._tx: FrameWriter | None = None
        self._tx_first = 0  # the first step not sent yet
        self._tx_count = 0  # steps taken and not sent yet (consecutive from _tx_first)
        self.received = 0
        self.dropped: dict[str, int] = dict.fromkeys(DROP_REASONS, 0)
        self.control_dropped: dict[str, int] = dict.fromkeys(("budget", "size", "malformed"), 0)
        """Control messages (hello, the slave's state, the clock) refused unread, by why."""
        self._control_budgets = {name: Budget(*rate) for name, rate in CONTROL_RATES.items()}
        self.delays = TransportHistogram()
        """The samples' transport delays (the receiver's clock minus the sender's)."""
        self.link_changes = {"down": 0, "up": 0}
        self.down_causes = {"liveliness": 0, "silence": 0}
        """Link-downs by what took the link down."""
        self.peer_alive: bool | None = None
        """The other node's liveliness token: True there, False dropped, None not heard."""
        self._peer_dropped_at: float | None = None
        self._token_sub: Any = None
        self.silence_max = 0.0
        """The longest silence of the link while up, s (own stalls excluded)."""
        self.silences = dict.fromkeys(SILENCE_BINS, 0)
        """Silences by the longest of SILENCE_BINS they reached."""
        self._silence_peak = 0.0  # of the silence going on
        self.silence_causes = {"peer_stalled": 0, "transport": 0}
        """Silences of SILENCE_BINS[0] or more by what the other node's clock says."""
        self._peer_lag = 0.0  # the other's lag behind the grid when it sent its newest frame
        self.samples_sent = 0
        self.frames_sent = 0
        self.frame_bytes = 0
        self.skipped_steps = 0
        # master: the slave's hello and node state; slave: the clock
        self._hello: tuple[float, str | None] | None = None
        self._slave_state: dict[str, Any] | None = None
        self._clock_msg: dict[str, Any] | None = None
        self._clock_payload = b""
        self._clock_sent = -math.inf
        self._hello_sent = -math.inf
        self.clock_offset: float | None = None
        """The master's clock minus this node's, s (the slave's estimate; None: not yet)."""
        self.rtt: float | None = None
        """The round trip of that estimate, s."""
        self._sync_thread: threading.Thread | None = None
        self._born = time.monotonic()
        self.side_recorder: Any = None
        """A :class:`~teleop_live.run.recordings.npz.Recorder` of the rows, once :meth:`record`
        ran."""
        # a session recording of both arms (recordings/split.py): the master joins, the slave sends
        self._record: dict[str, int | None] | None = None  # {"from", "until"} as announced
        self._rows_sub: Any = None
        self._slave_sub: Any = None  # master: the slave's node states (a ring the loop reads)
        self._rows_tx: FrameWriter | None = None
        self._rows_cols = slave_columns(loop.sim.n, loop.sim.row.size)
        """The slave's columns of the row (the current law's: its port blocks with it)."""
        self._rows_of = (loop.sim.n, loop.sim.row.size)  # (n, row width) of those columns
        self._rows_first = 0
        self._rows_count = 0
        self._rows_sent_at = 0.0
        self.rows_sent = 0

    def make_simulation(self, scenario: Scenario) -> ArmSimulation:
        return ArmSimulation(scenario, side=self.side)

    def make_recorder(
        self, record_dir: Any, max_s: float, on_saved: Callable[..., None]
    ) -> SessionRecorder:
        """The master's joins the slave's halves of the rows (its session recording)."""
        if self.role.leads:
            return JoinedRecorder(record_dir, max_s, on_saved)
        return super().make_recorder(record_dir, max_s, on_saved)

    # --- life cycle -----------------------------------------------------------------------
    def declare(self) -> None:
        """The node's keys: its frames, node state, liveliness token and the commands; the
        master's the merged view, the clock and the slave's messages; the slave's its hello
        and its halves of a recording."""
        loop, side = self.loop, self.side
        s, key = loop.session, loop.key
        loop._pubs = {schema.EVENT: s.declare_publisher(key(schema.EVENT))}
        # A sample the link cannot take is dropped, not waited for (the receiver holds the
        # last one); DATA_HIGH has its own queue of two batches, REAL_TIME's one batch lost
        # samples here under load.
        loop._pubs["sample"] = s.declare_publisher(
            key(CHANNEL_OUT[side]), congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.DATA_HIGH,
            encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema(f"teleop/frame/{VERSION}"),
        )  # fmt: skip
        loop._pubs["node_state"] = s.declare_publisher(key(NODE_STATE.format(side=side)))
        # Frames wait in Zenoh's ring for the loop, which takes them between steps: no Python
        # callback (and no hand-over of the interpreter) per frame on Zenoh's threads.
        self._rx_sub = s.declare_subscriber(
            key(CHANNEL_IN[side]), zenoh.handlers.RingChannel(RX_CAPACITY)
        )
        loop._decls = [loop._declare_commands(), self._rx_sub]
        # Liveliness: this node's token, and the other's, whose drop (its process or its
        # session gone: the router sees the TCP session close) takes the link down at once.
        loop._decls.append(s.liveliness().declare_token(key(ALIVE.format(side=side))))
        self._watch_token()
        if self.role.leads:
            for name in (schema.STATE, schema.INFO, CLOCK):
                loop._pubs[name] = s.declare_publisher(key(name))
            loop._decls += [
                s.declare_queryable(key(schema.INFO), loop._on_query),
                s.declare_queryable(key(schema.RECORDING), loop._on_recording_query),
                s.declare_queryable(key(CLOCK), self._on_clock_query),
                s.declare_queryable(key(PING), self._on_ping),
                s.declare_subscriber(key(HELLO), self._on_hello),
            ]
            # the slave's states wait in a ring too: the loop takes the newest before it
            # publishes (no callback thread woken 60 times a second)
            self._slave_sub = s.declare_subscriber(
                key(NODE_STATE.format(side="slave")), zenoh.handlers.RingChannel(SLAVE_STATES)
            )
            loop._decls.append(self._slave_sub)
            self._rows_sub = s.declare_subscriber(key(ROWS), zenoh.handlers.RingChannel(1024))
            loop._decls.append(self._rows_sub)
        else:
            loop._pubs[HELLO] = s.declare_publisher(key(HELLO))
            loop._pubs[ROWS] = s.declare_publisher(key(ROWS))
            loop._decls.append(s.declare_subscriber(key(CLOCK), self._on_clock))

    def started(self) -> None:
        """The slave's clock thread (its queries block: off the loop)."""
        if not self.role.leads:
            self._sync_thread = threading.Thread(
                target=self._sync, name="teleop-clock-sync", daemon=True
            )
            self._sync_thread.start()

    def stopping(self, timeout: float) -> None:
        if self._sync_thread is not None:
            self._sync_thread.join(timeout)

    # --- Zenoh callbacks (Zenoh's threads: never touch the simulation) --------------------
    def _watch_token(self) -> None:
        """(Re)subscribe to the other node's liveliness token, with the tokens there now: a
        subscriber is not told of tokens that come back through a restarted router, so it
        is declared again whenever the link comes back after a drop."""
        if self._token_sub is not None:
            try:
                self._token_sub.undeclare()
            except Exception:  # a closed session
                pass
            self.loop._decls.remove(self._token_sub)
        other = SIDES[1 - self.own]
        self._token_sub = self.loop.session.liveliness().declare_subscriber(
            self.loop.key(ALIVE.format(side=other)), self._on_peer_token, history=True
        )
        self.loop._decls.append(self._token_sub)

    def _on_peer_token(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.DELETE:
            self._peer_dropped_at = time.monotonic()
            self.peer_alive = False
        else:
            self.peer_alive = True

    def _control(self, sample: zenoh.Sample, name: str) -> dict[str, Any] | None:
        """A node-to-node control message (hello, the slave's state, the clock), bounded as
        the commands are: a budget per key (the excess dropped unread and counted), 64 KiB,
        a JSON object; None if it is refused (counted in ``control_dropped``)."""
        if not self._control_budgets[name].admit_now():
            self.control_dropped["budget"] += 1
            return None
        payload = sample.payload
        if len(payload) > CONTROL_MAX_BYTES:
            self.control_dropped["size"] += 1
            return None
        try:
            return schema.decode(payload.to_bytes())
        except schema.CommandError:
            self.control_dropped["malformed"] += 1
            return None

    def _on_hello(self, sample: zenoh.Sample) -> None:
        msg = self._control(sample, "hello")
        if msg is not None:
            self._hello = (time.monotonic(), msg.get("session"))

    def _take_slave_state(self) -> None:
        """Master: the newest of the slave's states waiting in the ring (older ones are
        superseded, not read)."""
        sub, newest = self._slave_sub, None
        while sub is not None and (sample := sub.try_recv()) is not None:
            newest = sample
        if newest is not None:
            msg = self._control(newest, "slave_state")
            if msg is not None:
                self._slave_state = msg

    def _on_clock(self, sample: zenoh.Sample) -> None:
        msg = self._control(sample, "clock")
        if msg is not None and msg.get("type") == "clock":
            self._clock_msg = msg

    def _on_clock_query(self, query: zenoh.Query) -> None:
        if self._clock_payload and self._control_budgets["clock_query"].admit_now():
            query.reply(self.loop.key(CLOCK), self._clock_payload)

    def _on_ping(self, query: zenoh.Query) -> None:
        if self._control_budgets["ping"].admit_now():
            query.reply(self.loop.key(PING), schema.encode({"type": "pong", "clock": self.clock()}))

    # --- the slave's clock thread (blocking queries, off the loop) ------------------------
    def _sync(self) -> None:
        """Ask for the clock until one arrives, then estimate the offset every SYNC_EVERY."""
        next_sync = time.monotonic()
        while not self.loop._stop.is_set():
            try:
                if self._clock_msg is None:
                    for reply in self.loop.session.get(self.loop.key(CLOCK), timeout=0.5):
                        if reply.ok is not None:
                            self._on_clock(reply.ok)
                if time.monotonic() >= next_sync and self.session_id is not None:
                    self._estimate_offset()
                    next_sync = time.monotonic() + SYNC_EVERY
            except Exception:  # a session closing under us, a router away: try again later
                pass
            self.loop._stop.wait(0.2)

    def _estimate_offset(self) -> None:
        best: tuple[float, float] | None = None
        for _ in range(PINGS):
            t0 = self.clock()
            for reply in self.loop.session.get(self.loop.key(PING), timeout=0.5):
                t1 = self.clock()
                if reply.ok is None:
                    continue
                master = float(schema.decode(reply.ok.payload.to_bytes())["clock"])
                rtt = t1 - t0
                if best is None or rtt < best[1]:
                    best = (master - 0.5 * (t0 + t1), rtt)
        if best is None:
            return
        self.clock_offset, self.rtt = best
        if abs(best[0]) > OFFSET_WARNING:
            self.loop.event(
                "warning",
                f"clock offset to the master {best[0] * 1e3:.2f} ms (round trip "
                f"{best[1] * 1e3:.2f} ms): the clock grid assumes synchronised clocks",
                clock_offset=best[0],
            )

    # --- publishing (the loop thread) -----------------------------------------------------
    def _subscribed(self, name: str) -> bool:
        """Whether some subscriber matches publisher ``name`` (Zenoh's matching status, which
        a client learns from the router): a state nobody takes is not built."""
        pub = self.loop._pubs.get(name)
        return pub is not None and bool(pub.matching_status.matching)

    def publish_state(self, now: float) -> None:
        """The node's own state (the slave's: the master takes it) and, at the master, the
        merged view (its side and the slave's newest state); each only if subscribed."""
        status = self.loop._loop_status(now)
        node_wanted = self._subscribed("node_state")  # the slave's: the master takes it
        state_wanted = self.role.serves and self._subscribed(schema.STATE)
        if not (node_wanted or state_wanted):
            return
        if state_wanted:
            self._take_slave_state()
        sim = self.loop.sim
        full = build_state(sim, status)
        other = 1 - self.own
        if self.role.serves and self._slave_state is None:
            full["qs"], full["dqs"] = sim.q[other].tolist(), sim.dq[other].tolist()
        if node_wanted:
            node = {
                **own_fields(full, self.key_side),
                "type": "node_state",
                "side": self.key_side,
                "session": self.session_id,
                "stepping": self._stepping,
                # figures not known yet are left out: a null costs schema.encode a json check
                **{k: v for k, v in self.link_figures().items() if v is not None},
            }
            self.loop._put("node_state", schema.encode(node))
        if state_wanted:
            merged = merge_states(full, self._slave_state)
            slave_link = (self._slave_state or {}).get("link")
            merged["link"] = {"m": self.link, "s": slave_link or "unknown"}
            self.loop._put(schema.STATE, schema.encode(merged))
        self.loop.seq += 1
        self.loop.states_sent += 1

    def link_figures(self) -> dict[str, Any]:
        """The link as this node sees it, for its node state and summary."""
        return {
            "link": self.link,
            "received": self.received,
            "dropped": dict(self.dropped),
            "transport_p50": self.delays.percentile(50),
            "transport_p99": self.delays.percentile(99),
            "clock_offset": self.clock_offset,
            "rtt": self.rtt,
            "peer_alive": self.peer_alive,
            "silence_max": self.silence_max,
            "silences": {f"{edge * 1e3:g}ms": c for edge, c in self.silences.items()},
            "silence_causes": dict(self.silence_causes),
        }

    def after_step(self) -> None:
        """The step's sample, for the wakeup's frame (a frame full, or a skip: sent now);
        the slave's half of a recording's row."""
        sim = self.loop.sim
        if self.side_recorder is not None:
            self.side_recorder.append(sim.row)
        k = sim.k - 1
        if self._record is not None and not self.role.leads:
            self._keep_half(k)
        if self._tx_count and k != self._tx_first + self._tx_count:
            self._send_samples()  # not consecutive (a skip): what is waiting goes first
        if not self._tx_count:
            self._tx_first = k
        self._tx_count += 1
        if self._tx_count >= TX_MAX:
            self._send_samples()

    def _keep_half(self, k: int) -> None:
        """Slave: the slave's columns of step k's row, for the recording (sent in frames)."""
        rec = self._record
        assert rec is not None
        first, until = rec["from"], rec["until"]
        if first is None or k < first or (until is not None and k > until):
            return
        sim, tx = self.loop.sim, self._rows_tx
        if (sim.n, sim.row.size) != self._rows_of:  # the law changed live (its port blocks)
            self._send_halves()  # what is waiting, in the old columns
            self._rows_cols = slave_columns(sim.n, sim.row.size)
            self._rows_of = (sim.n, sim.row.size)
        if tx is None or tx.n != sim.n or tx.width != self._rows_cols.size:
            tx = self._rows_tx = FrameWriter(
                KIND_ROWS, self.own, sim.n, self._rows_cols.size, ROWS_MAX
            )
        if self._rows_count and k != self._rows_first + self._rows_count:
            self._send_halves()
        if not self._rows_count:
            self._rows_first = k
        _, view = tx.buffer(ROWS_MAX)
        np.take(sim.row, self._rows_cols, out=view[self._rows_count])
        self._rows_count += 1
        if self._rows_count >= ROWS_MAX:
            self._send_halves()

    def _send_halves(self) -> None:
        count, tx = self._rows_count, self._rows_tx
        self._rows_count = 0
        self._rows_sent_at = time.monotonic()
        if count == 0 or tx is None:
            return
        full, view = tx.buffer(ROWS_MAX)
        buf, rows = tx.buffer(count)
        if count != ROWS_MAX:
            rows[:] = view[:count]
        frame = tx.seal(buf, count, self._session_code, self._rows_first, self.clock())
        with self.loop._pub_lock:
            pub = self.loop._pubs.get(ROWS)
            if pub is not None:
                pub.put(frame)
        self.rows_sent += count

    def _take_halves(self, now: float) -> None:
        """Master: the slave's halves of the recording, to the joiner; the join goes on."""
        rec = self.loop.recorder
        sub = self._rows_sub
        if not isinstance(rec, JoinedRecorder) or sub is None:
            return
        width = rec.joiner.cols.size if rec.joiner is not None else self._rows_cols.size
        while (sample := sub.try_recv()) is not None:
            data = sample.payload.to_bytes()
            try:
                frame = decode(data, kind=KIND_ROWS, sender=1, n=self.loop.sim.n, width=width)
            except FrameError:
                continue
            if frame.session == self._session_code:
                rec.add_slave(frame.step, frame.rows)
        was = rec.joiner is not None
        rec.pump(self.loop.sim.k, now)
        if was and rec.joiner is None and self._record is not None:
            self._record = None  # the recording's file is being written
            self._announce()

    def _send_samples(self) -> None:
        """Send the steps taken since the last frame, in one frame (the loop's wakeup)."""
        count, first, tx = self._tx_count, self._tx_first, self._tx
        self._tx_count = 0
        if count == 0 or tx is None:
            return
        sim = self.loop.sim
        width = 3 * sim.n + sim.payload  # the sample and the law's payload
        if tx.width != width:  # the law changed live: its payload with it
            tx = self._tx = FrameWriter(KIND_SAMPLES, self.own, sim.n, width, TX_MAX)
        buf, rows = tx.buffer(count)
        channel = sim.channel
        ring, cap, own = channel.ring, channel.capacity, self.own
        start = first % cap
        if start + count <= cap:
            rows[:] = ring[start : start + count, own, :width]
        else:
            for i in range(count):
                rows[i] = ring[(first + i) % cap, own, :width]
        frame = tx.seal(buf, count, self._session_code, first, self.clock())
        with self.loop._pub_lock:  # the buffer as it is: Zenoh copies it once, into its own
            pub = self.loop._pubs.get("sample")
            if pub is not None:
                pub.put(frame)
        self.samples_sent += count
        self.frames_sent += 1
        self.frame_bytes += len(frame)

    # --- the session (the loop thread) ----------------------------------------------------
    def _new_session(self) -> None:
        """Master: a new epoch START_DELAY from now, announced; the simulation restarts."""
        rec = self.loop.recorder
        if isinstance(rec, JoinedRecorder) and rec.stopping:
            rec.complete()  # the rows of the session that ends
        self._record = None
        self.session_id = uuid.uuid4().hex[:16]  # a frame carries it as a uint64
        self._begin(self.clock() + self.node.start_delay, late=False)
        self._announce()

    def _announce(self) -> None:
        sim = self.loop.sim
        msg = {
            "type": "clock", "session": self.session_id, "epoch": self.epoch, "dt": sim.dt,
            "clock": self.node.clock, "scenario": sim.scenario.sim.name, "layout": VERSION,
            "record": self._record,
        }  # fmt: skip
        self._clock_payload = schema.encode(msg)
        self.loop._put(CLOCK, self._clock_payload)
        self._clock_sent = time.monotonic()

    def _join(self, msg: dict[str, Any]) -> None:
        """Slave: step in the master's session ``msg`` (at its start, or late)."""
        loop = self.loop
        try:
            session_code(str(msg["session"]))  # a hex id (frames carry it), else refused
            epoch = float(msg["epoch"])
        except (KeyError, TypeError, ValueError):
            loop._rate_limited("clock", "warning", f"ignored a bad clock message: {msg!r:.200}")
            return
        if msg.get("layout") != VERSION:
            loop._rate_limited(
                "layout", "warning",
                f"the master announces sample layout {msg.get('layout', 1)}, this slave "
                f"speaks {VERSION}: their samples refuse each other (run the same teleop-live "
                "on both nodes)",
            )  # fmt: skip
        self.session_id = str(msg["session"])
        name = loop.sim.scenario.sim.name
        if msg.get("scenario") != name:
            loop.event(
                "warning",
                f"the master runs scenario {msg.get('scenario')!r}, this slave {name!r}",
            )
        self._begin(epoch, late=self.clock() > epoch)

    def _begin(self, epoch: float, *, late: bool) -> None:
        sim = self.loop.sim
        sim.reset()
        self.loop.paused = False
        self.loop._pending_steps = 0
        self.loop._prev_out = [False, False]
        self.epoch = epoch
        self._session_code = session_code(self.session_id) if self.session_id else 0
        self._tx = FrameWriter(KIND_SAMPLES, self.own, sim.n, 3 * sim.n + sim.payload, TX_MAX)
        self._tx_count = 0
        self._rows_cols = slave_columns(sim.n, sim.row.size)
        self._rows_of = (sim.n, sim.row.size)
        self._rows_count = 0
        mono = time.monotonic()
        epoch_mono = epoch - (self.clock() - mono)  # the grid's epoch on this monotonic clock
        self.loop.pacer.rebase(epoch_mono)
        self._drain_channel()
        self._resume = None
        if late:
            step = int(math.floor((mono - epoch_mono) / sim.dt + 1e-9))
            sim.skip_to(step)
            sim.restart_envelope()  # the envelope starts when the node joins
            sim.set_link_safe(True)
            self.loop.pacer.done = step
            self.link = "waiting"
        else:
            self.link = "up"  # the history before t = 0 is the rest, on both sides
        self._last_rx = max(mono, epoch_mono)
        self._stepping = mono >= epoch_mono
        self.loop._publish_info()

    def _lead(self, now: float) -> None:
        """Master: start the session (the slave said hello, or waited enough); announce its
        clock every CLOCK_EVERY, and at once to a slave that says hello from another."""
        hello = self._hello
        if self.session_id is None:
            waited = now - self._born >= self.node.wait_for_slave
            if hello is not None or waited:
                self._new_session()
        elif now - self._clock_sent >= CLOCK_EVERY or (
            hello is not None
            and hello[1] != self.session_id
            and now - hello[0] < HELLO_EVERY * 2
            and now - self._clock_sent > 0.1
        ):
            self._announce()  # a slave that is not in this session hears it now

    def _follow(self, now: float) -> None:
        """Slave: join the session the master's clock announces (and its recording window);
        say hello every HELLO_EVERY."""
        msg = self._clock_msg
        if msg is not None and msg.get("session") != self.session_id:
            self._join(msg)
        if msg is not None and msg.get("session") == self.session_id:
            self._record = _record_window(msg.get("record"))
        if now - self._hello_sent >= HELLO_EVERY:
            hello = {"type": "hello", "session": self.session_id, "layout": VERSION}
            self.loop._put(HELLO, schema.encode(hello))
            self._hello_sent = now

    # --- the link (the loop thread) -------------------------------------------------------
    def _drain_channel(self) -> None:
        """Forget the frames waiting (a new session starts)."""
        sub = self._rx_sub
        while sub is not None and sub.try_recv() is not None:
            pass

    def _take_samples(self) -> None:
        sub = self._rx_sub
        if sub is None:
            return
        sim = self.loop.sim
        n = sim.n
        width = 3 * n + sim.payload  # the sample and the law's payload (docs/split.md)
        other = 1 - self.own
        while (sample := sub.try_recv()) is not None:
            arrived, mono = self.clock(), time.monotonic()
            data = sample.payload.to_bytes()
            try:
                frame = decode(data, kind=KIND_SAMPLES, sender=other, n=n, width=width)
            except FrameError as exc:
                self.dropped[exc.reason] += 1
                if exc.reason == "version":
                    self.loop._rate_limited(
                        "layout", "warning",
                        f"dropped a sample from the {SIDES[other]}: {describe(data)}; this "
                        f"node reads sample layout {VERSION} only (run the same teleop-live "
                        "on both nodes)",
                    )  # fmt: skip
                continue
            count = frame.rows.shape[0]
            if frame.session != self._session_code or self.session_id is None:
                self.dropped["other_session"] += count
                continue
            rows = frame.rows
            if not _finite(data, rows):
                self.dropped["malformed"] += count
                continue
            channel, direction, k = sim.channel, sim.incoming, sim.k
            ok = channel.receive_rows(direction, frame.step, k, rows)  # the usual case
            if ok > 0:
                if self.link != "up" and self._resume is None:
                    self._resume = frame.step + self._proof()
            else:
                ok = 0
                for i in range(count):
                    status = channel.receive(direction, frame.step + i, k, rows[i])
                    if status != "ok":
                        self.dropped[status] += 1
                        continue
                    ok += 1
                    if self.link != "up" and self._resume is None:
                        self._resume = frame.step + i + self._proof()
            if ok:
                self.received += ok
                self.delays.add(arrived - frame.sent)
                self._last_rx = mono
                self._peer_lag = frame.sent - (self.epoch + (frame.step + count) * sim.dt)

    def _proof(self) -> int:
        """Steps of samples the link needs before it is up again (0 unless the other's
        liveliness token was dropped and has not come back)."""
        return 0 if self.peer_alive is not False else int(round(LIFE_PROOF / self.loop.sim.dt))

    def _watch_link(self, now: float) -> None:
        """The link's health (docs/split.md, "Link health"): down at once when the other
        node's liveliness token is dropped, or after ``link_timeout`` s of silence counted
        while this node runs; up again once samples sent after the gap are delivered."""
        sim, other = self.loop.sim, SIDES[1 - self.own]
        silent = now - max(self._last_rx, self._woke)
        self._note_silence(silent)
        if self.link == "up":
            gone = self.peer_alive is False
            if gone or silent > self.node.link_timeout:
                sim.set_link_safe(True)
                self.link = "down"
                self._resume = None
                self.link_changes["down"] += 1
                self.down_causes["liveliness" if gone else "silence"] += 1
                if gone:
                    since = now - (self._peer_dropped_at or now)
                    why = (
                        f"the {other}'s liveliness token was dropped {since * 1e3:.0f} ms ago "
                        f"(its process or its session ended; last sample {silent * 1e3:.0f} ms "
                        "ago)"
                    )
                else:
                    why = f"no sample from the {other} for {silent * 1e3:.0f} ms"
                self.loop.event(
                    "link",
                    f"link down: {why} at t = {sim.t:.3f} s; safe law: gravity "
                    f"compensation and damping B = {sim.safe_damping:g} N m s/rad (no "
                    "coupling, no delayed feed-forward, no adaptation)",
                    link="down", silent=silent, t=sim.t,
                    cause="liveliness" if gone else "silence",
                )  # fmt: skip
        elif self._resume is not None and sim.delivered >= self._resume:
            was = self.link
            if self.peer_alive is False:  # its samples flow again: a router came back
                self.peer_alive = None
                self._watch_token()
            sim.set_link_safe(False)
            sim.restart_envelope()
            self.link = "up"
            self._resume = None
            self._silence_peak = 0.0
            self.link_changes["up"] += 1
            self.loop.event(
                "link",
                f"link up: the {other}'s samples are delivered again at t = {sim.t:.3f} s "
                f"({'joined' if was == 'waiting' else 'resynchronised'}); the controller "
                "acts again and the envelope restarts",
                link="up", t=sim.t,
            )  # fmt: skip

    def _note_silence(self, silent: float) -> None:
        """Count a silence once it ends (the next sample came), by the longest bin reached."""
        peak = self._silence_peak
        if silent >= peak:
            self._silence_peak = silent
            return
        self._silence_peak = silent  # a sample came: the silence that peaked at `peak` ended
        if peak > self.silence_max:
            self.silence_max = peak
        for edge in reversed(SILENCE_BINS):
            if peak >= edge:
                self.silences[edge] += 1
                # The other node's own clock tells why: its frame that ended the silence was
                # sent that late after its step (it was starved: load), or on time (the way
                # held it: the router, the network)
                cause = "peer_stalled" if self._peer_lag >= 0.5 * peak else "transport"
                self.silence_causes[cause] += 1
                break

    # --- the loop's hooks (its thread), in the order it calls them ------------------------
    def begin(self) -> float:
        return time.monotonic()  # the pacer is rebased on the session's epoch (_begin)

    def drained(self, woke: float) -> None:
        pass  # the drop report comes after the info (before_advance)

    def before_advance(self, now: float, last: float) -> bool:
        """The drops report (the master's), a stall of this node, the session (the clock),
        the samples received; whether the node steps (its session has begun)."""
        if self.role.serves:
            self.loop._report_drops(now)
        if now - last > self._stall:
            self._woke = now  # this node was not running: the link is not to blame
        if self.role.leads:
            self._lead(now)
        else:
            self._follow(now)
        if self.session_id is not None and not self._stepping:
            self._stepping = now >= self.loop.pacer.wall0
        self._take_samples()
        return self._stepping

    def skip_behind(self, due: int, lag: float) -> int:
        """More than SKIP_AFTER behind the clock grid: skip to its last step due (the other
        side holds the gap)."""
        sim = self.loop.sim
        if due * sim.dt <= SKIP_AFTER:
            return 0
        skip = due - 1
        sim.skip_to(sim.k + skip)
        self.loop.pacer.done += skip
        self.skipped_steps += skip
        self.loop.dropped_steps += skip
        self.loop._rate_limited(
            "lag", "warning",
            f"{self.side} fell {lag * 1e3:.0f} ms behind the clock grid; skipped {skip} "
            "steps (the other side holds the gap)",
        )  # fmt: skip
        return skip

    def lag_message(self, lag: float) -> str:
        return f"{self.side} lags its clock by {lag * 1e3:.0f} ms"

    def after_advance(self, now: float) -> None:
        """The steps taken, in one frame; the recording's halves (the slave sends them, the
        master joins them)."""
        if self._tx_count:
            self._send_samples()
        if self._rows_count and (now - self._rows_sent_at >= ROWS_EVERY or self._record is None):
            self._send_halves()
        if self._record is not None and self.role.leads:
            self._take_halves(now)

    def watch(self, now: float) -> None:
        self._watch_link(now)

    def idle(self, active: bool) -> bool:
        return not active  # not stepping yet (or diverged): wait for the clock's state

    # --- the effects of commands (the loop thread) ----------------------------------------
    def reset_session(self) -> None:
        """The master starts a new session (the slave follows its clock)."""
        if self.role.leads:
            self.loop._stop_recording("the simulation was reset")
            self._new_session()

    def scenario_loaded(self) -> None:
        """The master starts a new session, the slave joins the one it runs now (a new one
        follows)."""
        if self.role.leads:
            self._new_session()
        elif self._clock_msg is not None:
            self._join(self._clock_msg)
        else:
            self.session_id, self._stepping = None, False

    def recording_started(self) -> None:
        """Master: a recording of both arms, from RECORD_LEAD ahead, announced on the clock
        so that the slave streams its halves (the declaration applies it at the master)."""
        rec = self.loop.recorder
        if isinstance(rec, JoinedRecorder) and rec.active is not None:
            sim = self.loop.sim
            while self._rows_sub is not None and self._rows_sub.try_recv() is not None:
                pass  # halves of an earlier recording
            k0 = sim.k + int(math.ceil(RECORD_LEAD / sim.dt))
            rec.begin(sim.n, sim.row.size, k0, sim.dt)
            self._record = {"from": k0, "until": None}
            self._announce()

    def recording_stopped(self) -> None:
        rec = self.loop.recorder
        if isinstance(rec, JoinedRecorder) and rec.until is not None and self._record:
            self._record = {"from": self._record["from"], "until": rec.until}
            self._announce()  # the slave sends its halves up to the last step, then stops

    # --- this side's rows (the CLI's --out) -----------------------------------------------
    def record(self) -> None:
        """Keep every row this side steps (own half; the other half is zero), from now."""
        from teleop_live.run.recordings.npz import Recorder

        sim = self.loop.sim
        self.side_recorder = Recorder(sim.n, {**sim.meta(), "side": self.side}, 1 << 14)

    def save_recording(self, path: str) -> None:
        """Write the rows kept since :meth:`record` (call once the loop has stopped)."""
        if self.side_recorder is None:
            raise TeleopError("nothing recorded: call record() first")
        sim = self.loop.sim
        rec = self.side_recorder
        rec.meta.update(session=self.session_id, completed_steps=sim.k)
        rec.meta["barrier_clamps"] = sim.barrier_clamps.tolist()
        rec.meta["recoveries"] = sim.recoveries.tolist()
        rec.save(path)

    # --- figures --------------------------------------------------------------------------
    def figures(self) -> dict[str, Any]:
        return {
            "side": self.side,
            "session": self.session_id,
            "samples_sent": self.samples_sent,
            "frames_sent": self.frames_sent,
            "frame_bytes": self.frame_bytes,
            "skipped_steps": self.skipped_steps,
            "link_changes": dict(self.link_changes),
            "control_dropped": dict(self.control_dropped),
            "down_causes": dict(self.down_causes),
            **self.link_figures(),
        }
