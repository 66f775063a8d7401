"""rmw_zenoh's wire format, against its design document (ros2/rmw_zenoh docs/design.md).

The expected strings below are copied from the design document's examples (sections "Topic
and Service name mapping to Zenoh key expressions", "Graph Cache" and "Publishers"), not
derived from this project's code; hashes come from rosbags' type store; CDR bytes are
compared with rosbags' serializer and decoded back with its deserializer.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from teleop_live.ros2 import cdr
from teleop_live.ros2 import format as fmt
from teleop_live.ros2 import types as rt
from teleop_live.ros2.tf import ArmFrames, quat_matrix
from teleop_live.spec.urdf_tree import parse_urdf

TS = get_typestore(Stores.ROS2_JAZZY)
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
STRING = "std_msgs::msg::dds_::String_"


# --- key expressions (design.md's examples, character for character) ------------------------
def test_topic_keys_of_the_design_document():
    assert fmt.dds_type_name("std_msgs/msg/String") == STRING
    chatter = fmt.fully_qualified("chatter", "/")
    assert fmt.topic_key(0, chatter, STRING, STRING_HASH) == (
        "0/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    assert fmt.topic_key(0, fmt.fully_qualified("chatter", "/robot1"), STRING, STRING_HASH) == (
        "0/robot1/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    srv = fmt.dds_type_name("example_interfaces/srv/AddTwoInts")
    assert fmt.topic_key(2, "/add_two_ints", srv, ADD_TWO_INTS_HASH) == (
        "2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/"
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
    )


def test_liveliness_tokens_of_the_design_document():
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert fmt.node_token(2, zid, 0, "/", "listener") == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )
    listener_qos = fmt.QoS(depth=10)  # rclcpp's default: reliable, volatile, keep last 10
    assert fmt.entity_token(
        2, zid, 0, 10, fmt.SUBSCRIPTION, "/", "listener", "/chatter", STRING, STRING_HASH,
        listener_qos,
    ) == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        "std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
    )  # fmt: skip
    talker_qos = fmt.QoS(depth=7)  # demo_nodes_cpp's talker: KeepLast(7)
    assert fmt.entity_token(
        2, "8b20917502ee955ac4476e0266340d5c", 0, 10, fmt.PUBLISHER, "/", "talker",
        "/chatter", STRING, STRING_HASH, talker_qos,
    ) == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        "std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
    )  # fmt: skip
    srv = fmt.dds_type_name("example_interfaces/srv/AddTwoInts")
    assert fmt.entity_token(
        2, "f9980ee0495eaafb3e38f0d19e2eae12", 0, 10, fmt.SERVICE, "/", "add_two_ints_server",
        "/add_two_ints", srv, ADD_TWO_INTS_HASH, listener_qos,
    ) == (
        "@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/"
        "%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/"
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a/::,10:,:,:,,"
    )  # fmt: skip


def test_qos_strings_follow_qos_to_keyexpr():
    # each field equal to rmw_zenoh's default (reliable, volatile, keep last 42) is empty
    assert fmt.qos_to_keyexpr(fmt.QoS(depth=42)) == "::,:,:,:,,"
    assert fmt.qos_to_keyexpr(fmt.LATCHED_QOS) == ":1:,1:,:,:,,"  # transient local = 1
    assert fmt.qos_to_keyexpr(fmt.QoS(reliability=fmt.BEST_EFFORT, depth=5)) == "2::,5:,:,:,,"


def test_namespaces_and_names_are_mangled_and_checked():
    assert fmt.mangle("/robot1/arm") == "%robot1%arm"
    assert fmt.check_namespace("") == "/" and fmt.check_namespace("lab/") == "/lab"
    assert fmt.fully_qualified("/clock", "/lab") == "/clock"
    assert fmt.fully_qualified("teleop/x", "/lab") == "/lab/teleop/x"
    token = fmt.node_token(0, "ab", 0, "/lab/one", "teleop_live")
    assert token == "@ros2_lv/0/ab/0/0/NN/%/%lab%one/teleop_live"
    for bad in ("a b", "1x", "a//b", "x*"):
        with pytest.raises(fmt.FormatError):
            fmt.fully_qualified(bad, "/")
    with pytest.raises(fmt.FormatError):
        fmt.check_node_name("no/slash")


# --- the attachment (design.md, "Publishers") -----------------------------------------------
def test_the_attachment_is_33_bytes_little_endian():
    gid = bytes(range(16))
    raw = fmt.encode_attachment(7, 1_700_000_000_123_456_789, gid)
    assert len(raw) == 33
    assert raw[:8] == (7).to_bytes(8, "little")
    assert raw[8:16] == (1_700_000_000_123_456_789).to_bytes(8, "little")
    assert raw[16] == 16 and raw[17:] == gid
    att = fmt.Attachment.decode(raw)
    assert (att.sequence_number, att.source_timestamp, att.gid) == (
        7,
        1_700_000_000_123_456_789,
        gid,
    )
    assert att.encode() == raw
    for bad in (raw[:32], raw + b"\0", raw[:16] + b"\x0f" + raw[17:]):
        with pytest.raises(fmt.FormatError):
            fmt.Attachment.decode(bad)
    assert len(fmt.gid_of("@ros2_lv/0/x")) == 16
    assert fmt.gid_of("a") != fmt.gid_of("b")


# --- type hashes ------------------------------------------------------------------------------
def test_type_hashes_come_from_rosbags():
    js = rt.message_type("sensor_msgs/msg/JointState")
    assert js.hash == TS.hash_rihs01("sensor_msgs/msg/JointState")
    assert js.hash == "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    assert js.dds == "sensor_msgs::msg::dds_::JointState_"
    assert rt.message_type("std_msgs/msg/String").hash == STRING_HASH  # design.md's hash
    assert js.msgdef.startswith("std_msgs/Header header\n")
    assert "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in js.msgdef


# --- CDR, byte for byte against rosbags -------------------------------------------------------
T = TS.types
Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]


@pytest.mark.parametrize(
    "names", [["j1"], ["shoulder_pan", "elbow"], [f"joint_{i}" for i in range(7)]]
)
def test_joint_state_bytes_equal_rosbags(names):
    n = len(names)
    rng = np.random.default_rng(n)
    q, dq, tau = rng.normal(size=(3, n))
    stamp = cdr.stamp_of(12.345678901)
    assert stamp == (12, 345678901)
    raw = cdr.joint_state(names).encode(stamp, q, dq, tau)
    msg = T["sensor_msgs/msg/JointState"](Header(Time(*stamp), ""), names, q, dq, tau)
    assert raw == bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    back = TS.deserialize_cdr(raw, "sensor_msgs/msg/JointState")
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == stamp
    assert back.name == names
    np.testing.assert_array_equal(back.position, q)
    np.testing.assert_array_equal(back.velocity, dq)
    np.testing.assert_array_equal(back.effort, tau)


def test_clock_wrench_multiarray_string_bytes_equal_rosbags():
    stamp = (3, 999_999_999)
    raw = cdr.clock().encode(stamp)
    assert raw == bytes(
        TS.serialize_cdr(T["rosgraph_msgs/msg/Clock"](Time(*stamp)), "rosgraph_msgs/msg/Clock")
    )
    assert TS.deserialize_cdr(raw, "rosgraph_msgs/msg/Clock").clock.nanosec == 999_999_999

    V3, W = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Wrench"]
    raw = cdr.wrench_stamped("master/tool0").encode(stamp, [1.0, -2.0, 3.5], [0.1, 0.2, 0.3])
    msg = T["geometry_msgs/msg/WrenchStamped"](
        Header(Time(*stamp), "master/tool0"), W(V3(1.0, -2.0, 3.5), V3(0.1, 0.2, 0.3))
    )
    assert raw == bytes(TS.serialize_cdr(msg, "geometry_msgs/msg/WrenchStamped"))

    MA, Dim, Layout = (
        T["std_msgs/msg/Float64MultiArray"], T["std_msgs/msg/MultiArrayDimension"],
        T["std_msgs/msg/MultiArrayLayout"],
    )  # fmt: skip
    data = np.arange(10, dtype=float) * 0.5
    raw = cdr.float64_multi_array("e0,e1,x", (2, 3, 5)).encode(
        (0, 0), data[:2], data[2:5], data[5:]
    )
    msg = MA(Layout([Dim("e0,e1,x", 10, 10)], 0), data)
    assert raw == bytes(TS.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray"))
    np.testing.assert_array_equal(
        TS.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray").data, data
    )

    text = "<robot name='r'>é</robot>"
    assert cdr.string(text) == bytes(
        TS.serialize_cdr(T["std_msgs/msg/String"](text), "std_msgs/msg/String")
    )


def test_tf_message_bytes_equal_rosbags():
    pairs = [("world", "master/base"), ("master/base", "master/link_1a"), ("m/l", "m/l2")]
    rng = np.random.default_rng(1)
    values = rng.normal(size=(3, 7))
    stamp = (5, 6)
    raw = cdr.tf_message(pairs).encode(stamp, *values)
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Tr, TSd = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    msg = T["tf2_msgs/msg/TFMessage"]([
        TSd(Header(Time(*stamp), p), c, Tr(V3(*v[:3]), Q(*v[3:])))
        for (p, c), v in zip(pairs, values, strict=True)
    ])  # fmt: skip
    assert raw == bytes(TS.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


def test_encoding_a_joint_state_is_cheap():
    import time

    enc = cdr.joint_state([f"j{i}" for i in range(6)])
    q = np.ones(6)
    t0 = time.perf_counter()
    for _ in range(2000):
        enc.encode((1, 2), q, q, q)
    per = (time.perf_counter() - t0) / 2000
    assert per < 50e-6, f"{per * 1e6:.1f} us per JointState"  # rosbags: ~50 us here
    assert struct.unpack_from("<iI", enc.encode((1, 2), q, q, q), 4) == (1, 2)


# --- the link transforms ----------------------------------------------------------------------
def test_link_transforms_match_pinocchio():
    import pinocchio as pin

    from teleop_live.core import resources
    from teleop_live.spec.robot import RobotModel

    robot = RobotModel.from_urdf(resources.urdf_dir() / "ur5e.urdf")
    assert robot.tree is not None
    frames = ArmFrames("master", robot.tree, tuple(robot.joint_names))
    q = np.linspace(-0.7, 1.1, robot.n)
    # compose the transforms from the root to the end effector and compare with pinocchio
    poses = {robot.tree.root: (np.eye(3), np.zeros(3))}
    moving = dict(zip((j.child for j in frames.moving_joints), frames.moving(q), strict=True))
    fixed = {c.split("/", 1)[1]: v for p, c, v in frames.static()[1:]}
    for j in robot.tree.joints:
        v = moving.get(j.child, fixed.get(j.child))
        R, p = poses[j.parent]
        poses[j.child] = (R @ quat_matrix(v[3:]), p + R @ v[:3])
    pin.framesForwardKinematics(robot.model, robot.data, q)
    ee = robot.data.oMf[robot.ee_frame_id]
    R, p = poses[robot.tree.ee]
    np.testing.assert_allclose(p, ee.translation, atol=1e-9)
    np.testing.assert_allclose(R, ee.rotation, atol=1e-9)
    np.testing.assert_allclose(frames.ee_rotation(q), ee.rotation, atol=1e-9)


def test_a_mimic_joint_follows_its_master():
    urdf = """<robot name="g"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="m" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 0 1"/>
        <limit lower="-3" upper="3" effort="1" velocity="1"/>
        <mimic joint="j" multiplier="-2" offset="0.1"/></joint></robot>"""
    frames = ArmFrames("x", parse_urdf(urdf, "g.urdf", "b"), ("j",))
    np.testing.assert_allclose(frames.angles([0.3]), [0.3, -0.5])


def test_the_rviz_config_shows_both_arms_from_the_published_topics():
    from ruamel.yaml import YAML

    from teleop_live.core import resources
    from teleop_live.ros2 import topics
    from teleop_live.ros2.tf import WORLD

    config = YAML(typ="safe").load(
        (resources.web_config_dir() / "ros2" / "teleop.rviz").read_text()
    )
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == WORLD
    models = [d for d in manager["Displays"] if d["Class"] == "rviz_default_plugins/RobotModel"]
    assert [(m["TF Prefix"], m["Description Topic"]["Value"]) for m in models] == [
        (side, "/" + topics.ROBOT_DESCRIPTION.format(side=side)) for side in ("master", "slave")
    ]
    assert all(m["Description Topic"]["Durability Policy"] == "Transient Local" for m in models)
    wrenches = {d["Topic"]["Value"] for d in manager["Displays"] if d["Class"].endswith("/Wrench")}
    assert wrenches == {"/" + t for t in topics.WRENCH_OUT.values()}


def test_the_options_and_their_checks(monkeypatch):
    import argparse

    from teleop_live.core.errors import ConfigError
    from teleop_live.ros2 import cli
    from teleop_live.ros2.config import Ros2Config

    p = argparse.ArgumentParser()
    cli.add_args(p)
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    args = p.parse_args(["--ros2", "--ros-namespace", "lab", "--ros2-rate", "1000"])
    c = cli.config(args)
    assert c is not None and (c.domain_id, c.namespace, c.rate) == (7, "/lab", 1000.0)
    node = cli.config(args, "slave")
    assert node is not None and node.node_name == "teleop_slave" and node.sides == ("slave",)
    assert not (node.clock or node.inputs or node.pause)
    assert cli.config(p.parse_args([])) is None
    again = p.parse_args(cli.argv(args))
    assert cli.config(again) == c  # serve hands the same options to its children
    for bad in ({"domain_id": 233}, {"namespace": "a b"}, {"rate": 0.0}, {"rate": 2000.0},
                {"sides": ("left",)}, {"node_name": "x/y"}):  # fmt: skip
        with pytest.raises(ConfigError):
            Ros2Config(**bad)
