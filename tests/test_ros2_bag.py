"""``run --out x.mcap --ros2``: a rosbag2 MCAP recording, decoded by mcap_ros2 (Foxglove's
ROS 2 decoder for Python) and by rosbags, and shaped as rosbag2's mcap storage writes it."""

from __future__ import annotations

import json

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from teleop_live.ros2.bag import Ros2BagRecorder
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import load_scenario

TS = get_typestore(Stores.ROS2_JAZZY)


def test_a_run_writes_a_rosbag2_mcap_that_decodes(tmp_path):
    out = tmp_path / "run.mcap"
    scenario = load_scenario("paper_sim").with_duration(0.3)
    sim, rec, error = simulate(scenario, out, writer=Ros2BagRecorder)
    assert error is None
    arrays = rec.arrays()
    with out.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        decoded: dict[str, list] = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "ros2msg"
            assert channel.message_encoding == "cdr"
            decoded.setdefault(channel.topic, []).append((message, msg))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    topics = {c.topic: c for c in summary.channels.values()}
    assert set(topics) == {
        "/teleop/master/joint_states", "/teleop/slave/joint_states", "/clock", "/tf",
        "/tf_static", "/robot_description", "/teleop/master/robot_description",
        "/teleop/slave/robot_description", "/teleop/master/constraint",
        "/teleop/slave/constraint", "/teleop/delays", "/teleop/master/f_h", "/teleop/slave/f_e",
    }  # fmt: skip
    schemas = {s.id: s for s in summary.schemas.values()}
    js = schemas[topics["/teleop/master/joint_states"].schema_id]
    assert js.name == "sensor_msgs/msg/JointState"
    assert js.data.decode() == TS.generate_msgdef("sensor_msgs/msg/JointState", ros_version=2)[0]
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in js.data.decode()
    for topic, channel in topics.items():
        qos = YAML(typ="safe").load(channel.metadata["offered_qos_profiles"])
        latched = topic.endswith("robot_description") or topic == "/tf_static"
        assert qos[0]["durability"] == ("transient_local" if latched else "volatile"), topic
        assert qos[0]["reliability"] == "reliable" and qos[0]["history"] == "keep_last"
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    # every recorded sample is a joint state, decoded to the recording's values
    states = decoded["/teleop/master/joint_states"]
    assert len(states) == len(arrays["t"])
    q = np.array([m.position for _, m in states])
    np.testing.assert_array_equal(q, arrays["qm"])
    np.testing.assert_array_equal(np.array([m.effort for _, m in states]), arrays["taum"])
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in states])
    np.testing.assert_allclose(stamps, arrays["t"], atol=1e-9)
    assert [message.log_time for message, _ in states] == [round(t * 1e9) for t in arrays["t"]]
    assert list(states[0][1].name) == list(rec.meta["joint_names"])
    # rosbags decodes the same bytes
    with out.open("rb") as f:
        reader = make_reader(f)
        for _, _channel, message in reader.iter_messages(topics=["/tf"]):
            tf = TS.deserialize_cdr(message.data, "tf2_msgs/msg/TFMessage")
            assert {t.header.frame_id.split("/")[0] for t in tf.transforms} == {"master", "slave"}
            break
    info = json.loads(metadata["rosbag2"]["serialized_metadata"])
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
    }
    assert counts == {topic: len(decoded[topic]) for topic in topics}
    assert info["message_count"] == sum(counts.values())
