"""The live server on ROS 2 (``--ros2``), seen by a ROS 2-over-Zenoh client written here.

The client uses only zenoh-python and rosbags and builds every key expression and token from
rmw_zenoh's documented format (docs/design.md of ros2/rmw_zenoh), not from teleop_live.ros2:
a key is ``<domain>/<topic without leading slash>/<pkg>::msg::dds_::<Type>_/<RIHS01 hash>``,
a sample carries the 33-byte attachment (int64 seq, int64 ns, 0x10, 16-byte GID), the graph is
the liveliness tokens under ``@ros2_lv/<domain>``. Hermetic: peers with multicast off on a free
loopback port; each fixture starts and stops its own server.
"""

from __future__ import annotations

import struct
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore
from test_live_support import PlainClient, plain_peer

from teleop_live.core import resources
from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.ros2.config import Ros2Config
from teleop_live.spec.robot import RobotModel

IN_WRENCH = "teleop/cmd/human_wrench"  # the bridge's counters are by relative topic name

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
DOMAIN = 3
NAMESPACE = "/lab"
RATE = 200.0  # joint states and /clock, Hz (not the default 100)
JOINTS = ["joint1", "joint2"]  # urdf/planar_2dof.urdf


def dds(ros_type: str) -> str:
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def key(topic: str, ros_type: str, domain: int = DOMAIN) -> str:
    """The data key of ``topic`` (a fully qualified name) per design.md."""
    return f"{domain}/{topic.strip('/')}/{dds(ros_type)}/{TS.hash_rihs01(ros_type)}"


class Ros2Client:
    """A minimal ROS 2 participant: subscriptions record (arrival, attachment, message)."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.got: dict[str, list[tuple[float, bytes, Any]]] = defaultdict(list)
        self._subs: list[Any] = []
        self._topics: set[str] = set()
        self._seq = 0
        self.gid = bytes(range(100, 116))
        self.lock = threading.Lock()

    def subscribe(self, topic: str, ros_type: str) -> None:
        if topic in self._topics:
            return  # one subscription per topic (the module's tests share the client)
        self._topics.add(topic)

        def callback(sample: zenoh.Sample) -> None:
            arrived = time.time_ns()
            att = sample.attachment.to_bytes() if sample.attachment is not None else b""
            msg = TS.deserialize_cdr(sample.payload.to_bytes(), ros_type)
            with self.lock:
                self.got[topic].append((arrived, att, msg))

        self._subs.append(self.session.declare_subscriber(key(topic, ros_type), callback))

    def publish(
        self, topic: str, ros_type: str, payload: bytes, *, stamp_ns: int | None = None,
        type_in_key: str | None = None,
    ) -> None:  # fmt: skip
        self._seq += 1
        att = struct.pack("<qqB16s", self._seq, stamp_ns or time.time_ns(), 16, self.gid)
        self.session.put(key(topic, type_in_key or ros_type), payload, attachment=att)

    def graph(self) -> list[list[str]]:
        return [
            str(r.ok.key_expr).split("/")
            for r in self.session.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=2.0)
            if r.ok is not None
        ]

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def wrench(fx: float, fy: float, fz: float, frame: str = "") -> bytes:
    V3, W = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Wrench"]
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    msg = T["geometry_msgs/msg/WrenchStamped"](
        Header(Time(0, 0), frame), W(V3(fx, fy, fz), V3(0.0, 0.0, 0.0))
    )
    return bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))


@pytest.fixture(scope="module")
def lab() -> Iterator[tuple[SimServer, PlainClient, Ros2Client]]:
    endpoint = bus.free_endpoint()
    ros2 = Ros2Config(domain_id=DOMAIN, namespace=NAMESPACE, rate=RATE, input_timeout=0.4)
    config = ServerConfig(ros2=ros2)
    with SimServer.open(plain_peer(listen=endpoint), "sandbox", config) as server:
        with zenoh.open(plain_peer(connect=endpoint)) as session:
            client = PlainClient(session)
            client.state(timeout=10.0)
            cid = "demo-off"
            client.send({"type": "demo", "active": False, "id": cid})
            client.event(lambda e: e.get("id") == cid)
            ros = Ros2Client(session)
            yield server, client, ros
            ros.close()
            client.close()
        assert server.running, f"the loop thread died: {server.error}"


def test_joint_states_and_clock_arrive_at_the_configured_rate(lab):
    server, _, ros = lab
    topics = {
        "/lab/teleop/master/joint_states": "sensor_msgs/msg/JointState",
        "/lab/teleop/slave/joint_states": "sensor_msgs/msg/JointState",
        "/clock": "rosgraph_msgs/msg/Clock",
    }
    for topic, ros_type in topics.items():
        ros.subscribe(topic, ros_type)
    time.sleep(0.3)
    with ros.lock:
        for topic in topics:
            ros.got[topic].clear()
    time.sleep(1.5)
    with ros.lock:
        got = {topic: list(ros.got[topic]) for topic in topics}
    for topic, samples in got.items():
        span = (samples[-1][0] - samples[0][0]) * 1e-9
        rate = (len(samples) - 1) / span
        # at the configured rate (a loaded machine's loop may drop steps: a lower bound with
        # room; the 1 kHz loop cannot exceed it)
        assert 0.6 * RATE < rate < 1.2 * RATE, f"{topic}: {rate:.1f} Hz"
        seqs = []
        for arrived, att, _ in samples:
            assert len(att) == 33 and att[16] == 16
            seq, source = struct.unpack_from("<qq", att)
            seqs.append(seq)
            assert 0 <= arrived - source < 0.5e9  # the source timestamp is this host's clock
        gaps = np.diff(seqs)  # +1 each (congestion control drop may lose one under load)
        assert np.all(gaps >= 1) and np.mean(gaps == 1) > 0.9, f"{topic}: {seqs[:8]}..."
    for side in ("master", "slave"):
        msgs = [m for _, _, m in got[f"/lab/teleop/{side}/joint_states"]]
        assert all(m.name == JOINTS for m in msgs)
        assert all(len(m.position) == len(m.velocity) == len(m.effort) == 2 for m in msgs)
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
        steps = np.diff(stamps) * RATE  # simulated time: one message every 5 steps of 1 ms
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-3)
        assert np.all(np.round(steps) >= 1) and np.mean(np.round(steps) == 1) > 0.9
    clock = np.array([m.clock.sec + 1e-9 * m.clock.nanosec for _, _, m in got["/clock"]])
    assert np.all(np.diff(clock) > 0)
    latency = [(a - struct.unpack_from("<qq", att)[1]) * 1e-6 for a, att, _ in got["/clock"]]
    print(f"\n/clock latency p50 {np.percentile(latency, 50):.3f} ms, "
          f"p99 {np.percentile(latency, 99):.3f} ms")  # fmt: skip


def test_the_graph_shows_the_node_and_its_topics(lab):
    _, _, ros = lab
    tokens = ros.graph()
    nodes = [t for t in tokens if t[5] == "NN"]
    assert [(t[6], t[7], t[8]) for t in nodes] == [("%", "%lab", "teleop_live")]
    pubs = {t[9].replace("%", "/"): t for t in tokens if t[5] == "MP"}
    subs = {t[9].replace("%", "/"): t for t in tokens if t[5] == "MS"}
    expected_pubs = {
        "/lab/teleop/master/joint_states": "sensor_msgs/msg/JointState",
        "/lab/teleop/slave/joint_states": "sensor_msgs/msg/JointState",
        "/clock": "rosgraph_msgs/msg/Clock",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/lab/robot_description": "std_msgs/msg/String",
        "/lab/teleop/master/robot_description": "std_msgs/msg/String",
        "/lab/teleop/master/f_h": "geometry_msgs/msg/WrenchStamped",
        "/lab/teleop/slave/f_e": "geometry_msgs/msg/WrenchStamped",
        "/lab/teleop/master/constraint": "std_msgs/msg/Float64MultiArray",
        "/lab/teleop/delays": "std_msgs/msg/Float64MultiArray",
    }
    for topic, ros_type in expected_pubs.items():
        t = pubs[topic]
        assert t[:2] == ["@ros2_lv", str(DOMAIN)] and t[8] == "teleop_live"
        assert (t[10], t[11]) == (dds(ros_type), TS.hash_rihs01(ros_type)), topic
        latched = topic.endswith(("robot_description", "/tf_static"))
        assert t[12] == (":1:,1:,:,:,," if latched else "::,10:,:,:,,"), topic
    assert subs["/lab/teleop/cmd/human_wrench"][10] == dds("geometry_msgs/msg/WrenchStamped")
    assert set(subs) >= {"/lab/teleop/cmd/human_effort", "/lab/teleop/cmd/delays",
                         "/lab/teleop/cmd/pause"}  # fmt: skip
    ids = [t[4] for t in tokens]
    assert len(ids) == len(set(ids)), "entity ids are unique within the node"


def test_a_late_transient_local_subscriber_gets_the_description(lab):
    _, _, ros = lab
    got: list[str] = []
    sub = zext.declare_advanced_subscriber(
        ros.session, key("/lab/robot_description", "std_msgs/msg/String"),
        lambda s: got.append(TS.deserialize_cdr(s.payload.to_bytes(), "std_msgs/msg/String").data),
        history=zext.HistoryConfig(detect_late_publishers=True),
    )  # fmt: skip
    deadline = time.monotonic() + 5.0
    while not got and time.monotonic() < deadline:
        time.sleep(0.05)
    sub.undeclare()
    urdf = (resources.urdf_dir() / "planar_2dof.urdf").read_text(encoding="utf-8")
    assert got == [urdf]  # once: the cache answers, nothing else does
    # a querying subscriber (the older rmw_zenoh) asks the key itself: answered too
    replies = [r.ok for r in ros.session.get(key("/lab/teleop/slave/robot_description",
                                                  "std_msgs/msg/String"), timeout=2.0)]  # fmt: skip
    assert len(replies) == 1 and replies[0] is not None
    assert TS.deserialize_cdr(replies[0].payload.to_bytes(), "std_msgs/msg/String").data == urdf
    assert replies[0].attachment is not None and len(replies[0].attachment.to_bytes()) == 33


def test_tf_carries_both_arms(lab):
    _, _, ros = lab
    ros.subscribe("/tf", "tf2_msgs/msg/TFMessage")
    deadline = time.monotonic() + 3.0
    while not ros.got["/tf"] and time.monotonic() < deadline:
        time.sleep(0.05)
    msg = ros.got["/tf"][-1][2]
    children = {t.child_frame_id for t in msg.transforms}
    assert any(c.startswith("master/") for c in children)
    assert any(c.startswith("slave/") for c in children)


def _state_after(client: PlainClient, t0: float) -> dict[str, Any]:
    return client.state(lambda s: s["t"] > t0, timeout=3.0)


def test_a_wrench_moves_the_master_as_the_handle_does(lab):
    server, client, ros = lab
    robot = RobotModel.from_urdf(resources.urdf_dir() / "planar_2dof.urdf")
    force = np.array([0.0, 8.0, -5.0])
    topic = "/lab/teleop/cmd/human_wrench"
    start = client.state()
    for _ in range(30):  # a 100 Hz stream for 0.3 s
        ros.publish(topic, "geometry_msgs/msg/WrenchStamped", wrench(*force))
        time.sleep(0.01)
    state = _state_after(client, client.state()["t"])
    fh_expected = robot.ee_jacobian(np.asarray(state["qm"])).T @ force
    np.testing.assert_allclose(state["fh"], fh_expected, rtol=0.05, atol=0.05)
    np.testing.assert_allclose(state["fh_cart"], force)  # the handle's J^T fh_cart, as dragged
    assert np.linalg.norm(np.subtract(state["qm"], start["qm"])) > 1e-3
    # the stream stops: after the timeout F_h is zero again
    time.sleep(0.6)
    state = _state_after(client, client.state()["t"])
    np.testing.assert_allclose(state["fh"], 0.0, atol=1e-12)


def test_bad_wrenches_are_refused_counted_and_change_nothing(lab):
    server, client, ros = lab
    topic = "/lab/teleop/cmd/human_wrench"
    bridge = server.ros2
    refused0 = sum(bridge.refused.values())
    rejected0 = server.commands_rejected
    events0 = len(client.events)
    before = client.state()
    ros.publish(topic, "geometry_msgs/msg/WrenchStamped", b"\x00\x01\x00\x00\x07")  # malformed
    string = bytes(TS.serialize_cdr(T["std_msgs/msg/String"]("push"), "std_msgs/msg/String"))
    ros.publish(topic, "std_msgs/msg/String", string)  # wrong type, on the topic's own name
    ros.publish(topic, "geometry_msgs/msg/WrenchStamped", wrench(1e9, 0, 0))  # out of range
    ros.publish(topic, "geometry_msgs/msg/WrenchStamped", wrench(5, 0, 0, "slave/base"))
    old = time.time_ns() - 5_000_000_000
    ros.publish(topic, "geometry_msgs/msg/WrenchStamped", wrench(5, 0, 0), stamp_ns=old)
    deadline = time.monotonic() + 3.0
    while sum(bridge.refused.values()) < refused0 + 5 and time.monotonic() < deadline:
        time.sleep(0.02)
    refused = {k: v for k, v in bridge.refused.items()}
    assert sum(refused.values()) == refused0 + 5, refused
    assert server.commands_rejected == rejected0 + 5
    assert any("wrong type std_msgs/msg/String" in k for k in refused), refused
    assert any("malformed" in k for k in refused) and any("stale" in k for k in refused)
    err = client.event(lambda e: e["kind"] == "error" and "ros2" in e["message"], start=events0)
    assert err["ros2_topic"] == topic
    after = _state_after(client, before["t"])
    np.testing.assert_allclose(after["fh"], 0.0, atol=1e-12)


def test_delays_and_pause_from_ros2(lab):
    server, client, ros = lab
    MA, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    delays = MA(Layout([], 0), np.array([0.2, 0.15]))
    start = len(client.events)
    ros.publish("/lab/teleop/cmd/delays", "std_msgs/msg/Float64MultiArray",
                bytes(TS.serialize_cdr(delays, "std_msgs/msg/Float64MultiArray")))  # fmt: skip
    client.event(lambda e: e.get("command") == "delay" and e["kind"] == "info", start=start)
    state = _state_after(client, client.state()["t"])
    assert (state["Tm_set"], state["Ts_set"]) == (0.2, 0.15)
    too_long = MA(Layout([], 0), np.array([50.0, 0.1]))
    ros.publish("/lab/teleop/cmd/delays", "std_msgs/msg/Float64MultiArray",
                bytes(TS.serialize_cdr(too_long, "std_msgs/msg/Float64MultiArray")))  # fmt: skip
    client.event(lambda e: e["kind"] == "error" and "T_m" in e["message"], start=start)
    Bool = T["std_msgs/msg/Bool"]
    ros.publish("/lab/teleop/cmd/pause", "std_msgs/msg/Bool",
                bytes(TS.serialize_cdr(Bool(True), "std_msgs/msg/Bool")))  # fmt: skip
    client.state(lambda s: s["paused"], timeout=3.0)
    ros.publish("/lab/teleop/cmd/pause", "std_msgs/msg/Bool",
                bytes(TS.serialize_cdr(Bool(False), "std_msgs/msg/Bool")))  # fmt: skip
    client.state(lambda s: not s["paused"], timeout=3.0)
    assert server.ros2.summary()["accepted"]["teleop/cmd/pause"] == 2


def test_clock_follows_the_simulation_at_speed_10(lab):
    _, client, ros = lab
    ros.subscribe("/clock", "rosgraph_msgs/msg/Clock")
    start = len(client.events)
    client.send({"type": "speed", "factor": 10, "id": "fast"})
    client.event(lambda e: e.get("id") == "fast", start=start)
    time.sleep(0.3)
    with ros.lock:
        ros.got["/clock"].clear()
    time.sleep(1.0)
    with ros.lock:
        samples = list(ros.got["/clock"])
    client.send({"type": "speed", "factor": 1, "id": "slow"})
    client.event(lambda e: e.get("id") == "slow", start=start)
    wall = (samples[-1][0] - samples[0][0]) * 1e-9
    sim = [m.clock.sec + 1e-9 * m.clock.nanosec for _, _, m in samples]
    rate = (len(samples) - 1) / wall
    # the wall rate stays the configured one (a message every 10 / (RATE dt) steps), and
    # simulated time runs ~10x wall time (less if a loaded machine's loop cannot keep up)
    assert 0.4 * RATE < rate < 1.3 * RATE, f"{rate:.1f} Hz of /clock at speed 10"
    speed = (sim[-1] - sim[0]) / wall
    assert 4.0 < speed < 11.0, f"{speed:.2f} simulated seconds per wall second"
    steps = np.round(np.diff(sim) * RATE / 10.0)  # 50 simulated ms between two messages
    assert np.mean(steps == 1) > 0.9


def test_an_effort_stream_and_another_hash(lab):
    server, client, ros = lab
    MA, Layout = T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayLayout"]
    effort = bytes(
        TS.serialize_cdr(MA(Layout([], 0), np.array([1.5, -0.5])), "std_msgs/msg/Float64MultiArray")
    )
    for _ in range(10):
        ros.publish("/lab/teleop/cmd/human_effort", "std_msgs/msg/Float64MultiArray", effort)
        time.sleep(0.01)
    state = _state_after(client, client.state()["t"])
    np.testing.assert_allclose(state["fh"], [1.5, -0.5])
    # the right type name under another hash (a publisher without RIHS01): taken, counted
    hashless = f"{DOMAIN}/lab/teleop/cmd/human_effort/{dds('std_msgs/msg/Float64MultiArray')}/"
    att = struct.pack("<qqB16s", 1, time.time_ns(), 16, bytes(16))
    ros.session.put(hashless + "TypeHashNotSupported", effort, attachment=att)
    deadline = time.monotonic() + 2.0
    while not server.ros2.other_hash and time.monotonic() < deadline:
        time.sleep(0.02)
    assert server.ros2.summary()["other_type_hash"] == {"teleop/cmd/human_effort": 1}
    wrong = bytes(
        TS.serialize_cdr(MA(Layout([], 0), np.array([1.0])), "std_msgs/msg/Float64MultiArray")
    )
    refused0 = sum(server.ros2.refused.values())
    ros.publish("/lab/teleop/cmd/human_effort", "std_msgs/msg/Float64MultiArray", wrong)
    deadline = time.monotonic() + 2.0
    while sum(server.ros2.refused.values()) == refused0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert any("effort needs 2 values" in k for k in server.ros2.refused)
    time.sleep(0.6)  # the stream stopped: back to zero after the timeout
    state = _state_after(client, client.state()["t"])
    np.testing.assert_allclose(state["fh"], 0.0, atol=1e-12)


def test_replays_are_refused_but_a_constant_sequence_number_is_not(lab):
    server, _, ros = lab
    topic, wt = "/lab/teleop/cmd/human_wrench", "geometry_msgs/msg/WrenchStamped"
    bridge = server.ros2
    gid = bytes(range(200, 216))
    now = time.time_ns()

    def put(seq: int, stamp: int, frame: str = "world") -> None:
        att = struct.pack("<qqB16s", seq, stamp, 16, gid)
        ros.session.put(key(topic, wt), wrench(0.0, 0.0, 0.0, frame), attachment=att)

    accepted0 = bridge.accepted[IN_WRENCH]
    put(0, now)
    put(0, now + 1_000_000)  # a client that never counts: taken
    put(5, now + 2_000_000)
    stale0 = bridge.refused[f"{IN_WRENCH}: stale"]
    put(4, now + 1_500_000)  # an older sample of the same publisher: refused
    deadline = time.monotonic() + 2.0
    while bridge.refused[f"{IN_WRENCH}: stale"] == stale0 and time.monotonic() < deadline:
        time.sleep(0.02)
    assert bridge.accepted[IN_WRENCH] == accepted0 + 3  # "world" is the master's base axes
    assert bridge.refused[f"{IN_WRENCH}: stale"] == stale0 + 1
