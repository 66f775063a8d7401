"""The live server on the ROS 2 graph: rmw_zenoh publications and subscriptions on its session.

:class:`Ros2Bridge` is attached to a :class:`~teleop_live.live.server.SimServer` (or a split
node) when ``--ros2`` is given. It declares, on the server's own Zenoh session, a ROS 2 node
(its liveliness token) with a publisher or subscription (token + Zenoh declaration) per topic
(table in docs/ros2.md), all in rmw_zenoh's format (:mod:`.format`).

Threads, as for the Zenoh commands: the loop thread publishes (:meth:`after_step`, once per
simulated step; a message goes out every k-th step, k chosen so that the wall rate is the
configured one at the current speed) and applies inputs; Zenoh's callback threads only decode
and check a received sample, then put a command on the server's queue (:meth:`SimServer.submit`).
A sample over the input budget (:data:`INPUT_RATE`) is dropped unread and counted; one over
:data:`INPUT_MAX_BYTES` is refused unread. A sample that cannot be decoded, has the wrong type,
fails a check or is stale is refused:
counted (:meth:`summary`, the server's ``commands_rejected``) and reported by an ``error``
event (at most one a second per topic), and nothing changes.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np
import pinocchio as pin
import zenoh
import zenoh.ext as zext

from teleop_live.core.errors import TeleopError
from teleop_live.core.params import HUMAN_FORCE_MAX
from teleop_live.core.ratelimit import Budget
from teleop_live.ros2 import format as fmt
from teleop_live.ros2 import types as rt
from teleop_live.ros2.config import Ros2Config
from teleop_live.ros2.messages import LabMessages, lab_topics
from teleop_live.ros2.tf import WORLD
from teleop_live.ros2.topics import IN_DELAYS, IN_EFFORT, IN_PAUSE, IN_WRENCH
from teleop_live.wire import commands
from teleop_live.wire.commands import Command, CommandError

if TYPE_CHECKING:
    from teleop_live.core.pacer import Pacer
    from teleop_live.engine.simulation import Simulation

MAX_FORCE = HUMAN_FORCE_MAX  # N: the largest wrench force component taken (human_force's bound)
REPORT_INTERVAL = 1.0  # s between two refusal events of one topic


@dataclass(frozen=True, kw_only=True)
class Ros2Input(Command):
    """F_h from ROS 2 (loop thread applies it): a Cartesian force at the master's end
    effector, or joint efforts. Not a wire command (not in docs/zenoh.md's table)."""

    type: ClassVar[str] = "ros2_input"
    force: tuple[float, float, float] | None = None
    """N, in the master's base frame (or its end-effector frame if ``in_ee``)."""
    in_ee: bool = False
    effort: tuple[float, ...] | None = None
    """N m per joint."""


class Refused(Exception):
    """A received sample that is not taken; the message says why."""


@dataclass
class _Pub:
    topic: str
    type: rt.MessageType
    key: str
    token: str
    gid: bytes
    publisher: Any
    seq: int = 0


INPUT_RATE = (2000.0, 500)
"""Samples a second and burst per input topic (a haptic device streams at 1 kHz): over it a
sample is dropped unread and counted, as the Zenoh commands are (:mod:`teleop_live.live.guard`)."""
INPUT_MAX_BYTES = 65536
"""Largest input sample read, bytes (a WrenchStamped is ~90 bytes)."""


def _round_every(rate: float, speed: float, dt: float) -> int:
    """Steps between two messages for ``rate`` wall Hz at ``speed`` (at least 1)."""
    return max(1, round(speed / (rate * dt)))


class Host(Protocol):
    """What the bridge uses of the server it is attached to: a
    :class:`~teleop_live.live.server.SimServer`, or a split node (the bridge depends on this,
    not on the server's module: the server imports the bridge)."""

    session: zenoh.Session
    sim: Simulation
    pacer: Pacer
    handlers: dict[type, Callable[..., Any]]
    commands_rejected: int

    def event(self, kind: str, message: str, command_id: Any = None, **extra: Any) -> None: ...

    def submit(self, command: Command, *, quiet: bool = False) -> None: ...


class Ros2Bridge:
    """The ROS 2 node of one live server (see the module docstring)."""

    def __init__(self, server: Host, config: Ros2Config) -> None:
        self.server = server
        self.config = config
        self.session: zenoh.Session = server.session
        self.session_id = str(self.session.zid())
        self.node_id = 0
        self._next_id = 1
        self._tokens: list[Any] = []
        self._subs: list[Any] = []
        self._pubs: dict[str, _Pub] = {}
        self._latched: dict[str, tuple[bytes, bytes] | None] = {}
        """Transient local topics: their last sample (payload, attachment) for queries."""
        self.dropped: Counter[str] = Counter()
        """topic -> samples dropped unread over the input budget (:data:`INPUT_RATE`)."""
        self.refused: Counter[str] = Counter()
        """(topic: reason) -> samples refused."""
        self.accepted: Counter[str] = Counter()
        self.sent: Counter[str] = Counter()
        self.other_hash: Counter[str] = Counter()
        """Samples taken whose key had the right type name but another type hash."""
        self._reported: dict[str, float] = {}
        self._last_seq: dict[bytes, tuple[int, int]] = {}
        self._lock = threading.Lock()
        self._sim: Simulation | None = None
        self._input: Ros2Input | None = None
        self._input_at = 0.0
        self._every = self._tf_every = 1
        self._count = self._tf_count = 0
        self._speed = -1.0
        self.encode_ns: list[int] = []
        """ns spent building and putting each state group (the last 10,000)."""

    # --- names ---------------------------------------------------------------------------
    def fq(self, topic: str) -> str:
        return fmt.fully_qualified(topic, self.config.namespace)

    def _entity_token(self, kind: str, fq: str, mtype: rt.MessageType, qos: fmt.QoS) -> str:
        eid = self._next_id
        self._next_id += 1
        c = self.config
        return fmt.entity_token(
            c.domain_id, self.session_id, self.node_id, eid, kind, c.namespace, c.node_name,
            fq, mtype.dds, mtype.hash, qos,
        )  # fmt: skip

    def _declare_token(self, token: str) -> None:
        self._tokens.append(self.session.liveliness().declare_token(token))

    # --- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        c = self.config
        self._declare_token(
            fmt.node_token(c.domain_id, self.session_id, self.node_id, c.namespace, c.node_name)
        )
        for topic, type_name, qos in lab_topics(c.sides, c.clock):
            self._publisher(topic, type_name, qos)
        self.server.handlers[Ros2Input] = self._apply_input
        self._bind(self.server.sim)
        if c.inputs:
            self._subscription(IN_WRENCH, rt.WRENCH_STAMPED, self._on_wrench)
            self._subscription(IN_EFFORT, rt.FLOAT64_MULTI_ARRAY, self._on_effort)
        self._subscription(IN_DELAYS, rt.FLOAT64_MULTI_ARRAY, self._on_delays)
        if c.pause:
            self._subscription(IN_PAUSE, rt.BOOL, self._on_pause)

    def stop(self) -> None:
        for decl in [*self._subs, *(p.publisher for p in self._pubs.values()), *self._tokens]:
            try:
                decl.undeclare()
            except Exception:  # already gone with a closed session
                pass
        self._subs, self._pubs, self._tokens = [], {}, []

    def _publisher(self, topic: str, type_name: str, qos: fmt.QoS = fmt.STATE_QOS) -> None:
        fq = self.fq(topic)
        mtype = rt.message_type(type_name)
        key = fmt.topic_key(self.config.domain_id, fq, mtype.dds, mtype.hash)
        token = self._entity_token(fmt.PUBLISHER, fq, mtype, qos)
        if qos.durability == fmt.TRANSIENT_LOCAL:  # as rmw_zenoh: an advanced publisher's cache
            pub = zext.declare_advanced_publisher(
                self.session, key, reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.DROP,
                cache=zext.CacheConfig(qos.depth), publisher_detection=True,
                sample_miss_detection=zext.MissDetectionConfig(
                    heartbeat=None, sporadic_heartbeat=0.5
                ),
            )  # fmt: skip
            # and a queryable on the key itself, answering with the last sample: what a
            # querying subscriber (rmw_zenoh before the advanced subscriber) asks
            self._subs.append(self.session.declare_queryable(key, self._latched_query(topic)))
        else:
            pub = self.session.declare_publisher(
                key, reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.DROP,
            )  # fmt: skip
        self._declare_token(token)
        self._pubs[topic] = _Pub(topic, mtype, key, token, fmt.gid_of(token), pub)

    def _subscription(
        self, topic: str, type_name: str, handler: Callable[[Any, fmt.Attachment | None], None]
    ) -> None:
        fq = self.fq(topic)
        mtype = rt.message_type(type_name)
        token = self._entity_token(fmt.SUBSCRIPTION, fq, mtype, fmt.STATE_QOS)
        # every type on this topic: a sample of another type is refused and counted
        key = f"{self.config.domain_id}/{fq.strip('/')}/*/*"

        budget = Budget(*INPUT_RATE)

        def callback(sample: zenoh.Sample) -> None:
            if not budget.admit_now():  # over the budget: dropped unread, counted
                self.dropped[topic] += 1
                return
            size = len(sample.payload)
            if size > INPUT_MAX_BYTES:
                self._refuse(topic, f"too large: {size} bytes, over {INPUT_MAX_BYTES}; not read")
                return
            self._receive(topic, mtype, sample, handler)

        self._subs.append(self.session.declare_subscriber(key, callback))
        self._declare_token(token)

    # --- publishing (loop thread) ----------------------------------------------------------
    def _put(self, topic: str, payload: bytes) -> None:
        pub = self._pubs[topic]
        pub.seq += 1
        attachment = fmt.encode_attachment(pub.seq, time.time_ns(), pub.gid)
        pub.publisher.put(payload, attachment=attachment)
        if topic in self._latched:
            self._latched[topic] = (payload, attachment)
        self.sent[topic] += 1

    def _latched_query(self, topic: str) -> Callable[[zenoh.Query], None]:
        self._latched[topic] = None

        def reply(query: zenoh.Query) -> None:
            last = self._latched.get(topic)
            if last is not None:
                query.reply(self._pubs[topic].key, last[0], attachment=last[1])

        return reply

    def _bind(self, sim: Simulation) -> None:
        """Encoders for ``sim`` (at start and when a scenario is loaded); the latched
        messages (descriptions, /tf_static) again, and the initial state."""
        self._sim = sim
        self._input = None  # a new arm may have another number of joints: inputs start over
        self.messages = LabMessages(sim, self.config.sides, self.config.clock)
        self._frames = self.messages.frames
        self._speed = -1.0
        for topic, payload in (
            *self.messages.latched(),
            *self.messages.state(),
            *self.messages.tf(),
        ):
            self._put(topic, payload)

    def after_step(self) -> None:
        """Once per simulated step (the loop thread): apply the ROS input, publish what is
        due."""
        sim = self.server.sim
        if sim is not self._sim:
            self._bind(sim)
        if self._input is not None:
            self._apply_input_now(sim)
        speed = self.server.pacer.speed
        if speed != self._speed:
            self._speed = speed
            self._every = _round_every(self.config.rate, speed, sim.dt)
            self._tf_every = _round_every(self.config.signal_rate, speed, sim.dt)
        self._count += 1
        if self._count >= self._every:
            self._count = 0
            t0 = time.perf_counter_ns()
            put = self._put
            for topic, payload in self.messages.joints():
                put(topic, payload)
            if len(self.encode_ns) < 10_000:
                self.encode_ns.append(time.perf_counter_ns() - t0)
        self._tf_count += 1
        if self._tf_count >= self._tf_every:
            self._tf_count = 0
            for topic, payload in (*self.messages.signals(), *self.messages.tf()):
                self._put(topic, payload)

    # --- inputs (loop thread) --------------------------------------------------------------
    def _apply_input(self, cmd: Ros2Input) -> bool:
        """The handler of :class:`Ros2Input` (the server's dispatch)."""
        n = self.server.sim.n
        if cmd.effort is not None and len(cmd.effort) != n:  # the arm changed since receipt
            raise TeleopError(f"effort needs {n} values, got {len(cmd.effort)}")
        self._input = cmd
        self._input_at = time.monotonic()
        self._apply_input_now(self.server.sim)
        return False

    def _apply_input_now(self, sim: Simulation) -> None:
        cmd = self._input
        if cmd is None:
            return
        if time.monotonic() - self._input_at > self.config.input_timeout:
            self._input = None
            sim.set_human_force(np.zeros(sim.n))
            if sim.handle_target is None:
                sim.fh_cart[:] = 0.0
            self.server.event(
                "warning",
                f"ros2: no human wrench or effort for {self.config.input_timeout:g} s; "
                "F_h from ROS 2 back to zero",
            )
            return
        if cmd.effort is not None:
            sim.set_human_force(np.asarray(cmd.effort, dtype=float))
            return
        assert cmd.force is not None
        model, data, ee = self.messages.model("master")
        q = sim.q[0]
        J = pin.computeFrameJacobian(model, data, q, ee, pin.LOCAL_WORLD_ALIGNED)[:3, :]
        force = np.asarray(cmd.force, dtype=float)
        if cmd.in_ee:
            pin.framesForwardKinematics(model, data, q)
            force = data.oMf[ee].rotation @ force
        sim.set_human_force(J.T @ force)  # J^T f, as the drag handle maps its spring force
        if sim.handle_target is None:
            sim.fh_cart[:] = force

    # --- receiving (Zenoh's threads: never touch the simulation) ----------------------------
    def _receive(
        self,
        topic: str,
        mtype: rt.MessageType,
        sample: zenoh.Sample,
        handler: Callable[[Any, fmt.Attachment | None], None],
    ) -> None:
        try:
            chunks = str(sample.key_expr).split("/")
            if chunks[-2] != mtype.dds:
                raise Refused(
                    f"wrong type {fmt.ros_type_name(chunks[-2])} ({chunks[-1][:14]}...), "
                    f"expected {mtype.name}"
                )
            if chunks[-1] != mtype.hash:  # same type name, another hash (another definition,
                # or a publisher that cannot compute RIHS01): taken if it decodes as ours
                self.other_hash[topic] += 1
            attachment = self._check_attachment(sample)
            try:
                msg = rt.deserialize(sample.payload.to_bytes(), mtype.name)
            except Exception as exc:
                raise Refused(f"malformed {mtype.name} ({type(exc).__name__})") from None
            handler(msg, attachment)
        except (Refused, CommandError) as exc:
            self._refuse(topic, str(exc))
            return
        self.accepted[topic] += 1

    def _check_attachment(self, sample: zenoh.Sample) -> fmt.Attachment | None:
        """The sample's attachment, checked: 33 bytes, not stale, not a repeat (None: a
        sample without one, taken as it is)."""
        raw = sample.attachment
        if raw is None:
            return None
        try:
            att = fmt.Attachment.decode(raw.to_bytes())
        except fmt.FormatError as exc:
            raise Refused(f"bad attachment: {exc}") from None
        age = (time.time_ns() - att.source_timestamp) * 1e-9
        if abs(age) > self.config.max_age:
            raise Refused(f"stale: source timestamp {age:+.3f} s from this host's clock")
        with self._lock:  # an older sample of the same publisher than one already taken
            last = self._last_seq.get(att.gid)
            now = (att.sequence_number, att.source_timestamp)
            if last is not None and now[0] <= last[0] and now[1] < last[1]:
                raise Refused(
                    f"stale: sequence number {now[0]} from before {last[0]} of the same GID"
                )
            if last is None or now[1] >= last[1]:
                self._last_seq[att.gid] = now
        return att

    def _refuse(self, topic: str, why: str) -> None:
        reason = why.split(":", maxsplit=1)[0].split(" (", maxsplit=1)[0]
        with self._lock:
            self.refused[f"{topic}: {reason}"] += 1
            total = sum(v for k, v in self.refused.items() if k.startswith(f"{topic}: "))
            now = time.monotonic()
            report = now - self._reported.get(topic, -math.inf) >= REPORT_INTERVAL
            if report:
                self._reported[topic] = now
        self.server.commands_rejected += 1
        if report:
            self.server.event(
                "error", f"ros2: {self.fq(topic)} sample refused: {why} ({total} so far)",
                ros2_topic=self.fq(topic), refused=total,
            )  # fmt: skip

    def _submit(self, command: Command, *, quiet: bool) -> None:
        self.server.submit(command, quiet=quiet)

    def _on_wrench(self, msg: Any, att: fmt.Attachment | None) -> None:
        w = msg.wrench
        force = (float(w.force.x), float(w.force.y), float(w.force.z))
        if not all(math.isfinite(f) and abs(f) <= MAX_FORCE for f in force):
            raise Refused(f"force must be finite and within +-{MAX_FORCE:g} N, got {force}")
        frame = msg.header.frame_id
        master = self._frames["master"]
        # world and the master's base differ by a translation only: the same force axes
        base = {"", WORLD, master.root_frame, master.tree.root}
        ee = {master.ee_frame, master.tree.ee}
        if frame not in base and frame not in ee:
            raise Refused(
                f"frame_id {frame!r}: the force must be in {master.root_frame!r} (or world, "
                f"or an empty frame_id) or {master.ee_frame!r}"
            )
        self._submit(Ros2Input(force=force, in_ee=frame in ee), quiet=True)

    def _on_effort(self, msg: Any, att: fmt.Attachment | None) -> None:
        data = [float(v) for v in msg.data]
        n = self.server.sim.n
        if len(data) != n:
            raise Refused(f"effort needs {n} values (one per joint), got {len(data)}")
        if not all(math.isfinite(v) for v in data):
            raise Refused("effort values must be finite")
        commands.HumanForce(fh=tuple(data))  # the human_force command's bounds
        self._submit(Ros2Input(effort=tuple(data)), quiet=True)

    def _on_delays(self, msg: Any, att: fmt.Attachment | None) -> None:
        data = [float(v) for v in msg.data]
        if len(data) != 2 or not all(math.isfinite(v) for v in data):
            raise Refused(f"delays need 2 finite values [T_m, T_s] (s), got {data}")
        self._submit(commands.Delay(T_m=data[0], T_s=data[1], id="ros2"), quiet=False)

    def _on_pause(self, msg: Any, att: fmt.Attachment | None) -> None:
        cmd = commands.Pause(id="ros2") if msg.data else commands.Resume(id="ros2")
        self._submit(cmd, quiet=False)

    # --- figures ---------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        enc = np.asarray(self.encode_ns[-10_000:], dtype=float)
        return {
            "node": fmt.fully_qualified(self.config.node_name, self.config.namespace),
            "domain_id": self.config.domain_id,
            "sent": dict(self.sent),
            "accepted": dict(self.accepted),
            "refused": dict(self.refused),
            "dropped": dict(self.dropped),
            "other_type_hash": dict(self.other_hash),
            "publish_us_p50": float(np.percentile(enc, 50)) / 1e3 if enc.size else None,
            "publish_us_p99": float(np.percentile(enc, 99)) / 1e3 if enc.size else None,
        }
