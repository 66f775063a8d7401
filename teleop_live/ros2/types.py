"""The ROS 2 message types the lab uses, named and hashed by ``rosbags``' type store.

A type's RIHS01 hash (REP-2016) is part of every key expression and liveliness token; its
``ros2msg`` definition (the ``.msg`` text, then each dependency after a line of 80 ``=`` and
``MSG: pkg/Type``) is the schema of a rosbag2 MCAP channel. Both come from rosbags' type store
of ROS 2 Jazzy (the hashes are those of Jazzy's and newer distributions' message packages).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

from teleop_live.ros2.format import dds_type_name

JOINT_STATE = "sensor_msgs/msg/JointState"
CLOCK = "rosgraph_msgs/msg/Clock"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
BOOL = "std_msgs/msg/Bool"


@functools.cache
def typestore() -> Any:
    """rosbags' type store of ROS 2 Jazzy (built once; ~0.1 s)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class MessageType:
    """A ROS 2 message type: its name, DDS name, RIHS01 hash and ros2msg definition."""

    name: str
    """``pkg/msg/Type``."""
    dds: str
    """``pkg::msg::dds_::Type_``: the type segment of key expressions and tokens."""
    hash: str
    """``RIHS01_<64 hex digits>``."""
    msgdef: str
    """The ros2msg schema text (with dependencies) a rosbag2 MCAP channel declares."""


@functools.cache
def message_type(name: str) -> MessageType:
    store = typestore()
    msgdef, _ = store.generate_msgdef(name, ros_version=2)
    return MessageType(name, dds_type_name(name), store.hash_rihs01(name), msgdef)


def deserialize(data: bytes, name: str) -> Any:
    """A CDR payload decoded by rosbags (raises on a malformed one)."""
    return typestore().deserialize_cdr(data, name)


def serialize(message: Any, name: str) -> bytes:
    """A message object serialized by rosbags (the low-rate messages)."""
    return bytes(typestore().serialize_cdr(message, name))


def types() -> Any:
    """The type store's message classes by name (``types()["std_msgs/msg/String"]``)."""
    return typestore().types
