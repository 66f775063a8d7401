"""rmw_zenoh's wire format: key expressions, liveliness tokens, QoS strings, the attachment.

As ros2/rmw_zenoh's ``docs/design.md`` describes it (and ``liveliness_utils.cpp``,
``qos.cpp`` and ``attachment_helpers.cpp`` write it), for ROS 2 Jazzy and newer:

- a topic's data travel on ``<domain_id>/<fully qualified name, no leading slash>/<DDS type
  name>/<type hash>``, e.g. ``0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``;
- every entity declares a liveliness token under the hermetic prefix ``@ros2_lv``: a node
  ``@ros2_lv/<domain>/<session id>/<node id>/<node id>/NN/<enclave>/<namespace>/<name>``, a
  publisher (``MP``) or subscription (``MS``) ``@ros2_lv/<domain>/<session id>/<node id>/
  <entity id>/MP/<enclave>/<namespace>/<node>/<topic>/<type>/<hash>/<qos>``, where names are
  *mangled* (each ``/`` replaced by ``%``) and the QoS is the compact string of
  ``qos_to_keyexpr`` (a field equal to rmw_zenoh's default is left empty);
- every sample carries a 33-byte attachment: the sequence number (int64 LE), the source
  timestamp (ns since the UNIX epoch, int64 LE), the GID's length (one byte, 16) and the GID.

Pure functions and frozen dataclasses; nothing here opens a session.
"""

from __future__ import annotations

import hashlib
import re
import struct
from dataclasses import dataclass

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT = "NN", "MP", "MS", "SS", "SC"
ENTITY_KINDS = (NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT)
SLASH_REPLACEMENT = "%"

# rmw's enums (rmw/types.h), as their numbers appear in the QoS string
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
AUTOMATIC = 1
INFINITE = (9223372036, 854775807)
"""RMW_DURATION_INFINITE as (sec, nsec)."""

GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
_ATTACHMENT = struct.Struct(f"<qqB{GID_SIZE}s")

_NAME_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class FormatError(ValueError):
    """A name, token or attachment that rmw_zenoh's format does not allow."""


@dataclass(frozen=True)
class QoS:
    """A ROS 2 QoS profile, as rmw_zenoh puts it in a liveliness token."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: int = AUTOMATIC
    liveliness_lease: tuple[int, int] = INFINITE

    def __post_init__(self) -> None:
        if self.reliability not in (0, 1, 2, 3, 4) or self.durability not in (0, 1, 2, 3, 4):
            raise FormatError(f"QoS: unknown reliability/durability in {self}")
        if self.history not in (0, 1, 2, 3) or not (0 <= self.depth < 2**31):
            raise FormatError(f"QoS: bad history or depth in {self}")


RMW_ZENOH_DEFAULT = QoS(depth=42)
"""rmw_zenoh's default profile (qos.cpp): reliable, volatile, keep last 42, infinite
durations, automatic liveliness. The QoS string leaves a field empty when equal to it."""

STATE_QOS = QoS()
"""What the lab publishes state with: reliable, volatile, keep last 10."""
LATCHED_QOS = QoS(durability=TRANSIENT_LOCAL, depth=1)
"""Transient local, keep last 1: ``robot_description`` and ``/tf_static``."""


def qos_to_keyexpr(qos: QoS) -> str:
    """The compact QoS string of a liveliness token (rmw_zenoh's ``qos_to_keyexpr``):
    ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:
    <liveliness>,<lease s>,<ns>``, each field empty when equal to rmw_zenoh's default."""
    d = RMW_ZENOH_DEFAULT

    def f(value: int, default: int) -> str:
        return "" if value == default else str(value)

    return (
        f"{f(qos.reliability, d.reliability)}:"
        f"{f(qos.durability, d.durability)}:"
        f"{f(qos.history, d.history)},{f(qos.depth, d.depth)}:"
        f"{f(qos.deadline[0], d.deadline[0])},{f(qos.deadline[1], d.deadline[1])}:"
        f"{f(qos.lifespan[0], d.lifespan[0])},{f(qos.lifespan[1], d.lifespan[1])}:"
        f"{f(qos.liveliness, d.liveliness)},"
        f"{f(qos.liveliness_lease[0], d.liveliness_lease[0])},"
        f"{f(qos.liveliness_lease[1], d.liveliness_lease[1])}"
    )


def mangle(name: str) -> str:
    """A name inside a liveliness token: each ``/`` replaced by ``%``."""
    return name.replace("/", SLASH_REPLACEMENT)


def demangle(name: str) -> str:
    return name.replace(SLASH_REPLACEMENT, "/")


def dds_type_name(ros_type: str) -> str:
    """``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    parts = ros_type.split("/")
    if len(parts) != 3 or not all(_NAME_TOKEN.fullmatch(p) for p in parts):
        raise FormatError(f"not a ROS 2 type name (pkg/msg/Type): {ros_type!r}")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_type: str) -> str:
    """``sensor_msgs::msg::dds_::JointState_`` -> ``sensor_msgs/msg/JointState`` (the name as
    is when it is not a DDS type name)."""
    parts = dds_type.split("::")
    if len(parts) == 4 and parts[2] == "dds_" and parts[3].endswith("_"):
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
    return dds_type


def check_namespace(namespace: str) -> str:
    """A node namespace, normalised: ``""`` or ``"/"`` -> ``"/"``; ``"robot1"`` ->
    ``"/robot1"``; FormatError if a token is not a ROS name (letters, digits, ``_``)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else "/"
    if ns != "/" and not all(_NAME_TOKEN.fullmatch(t) for t in ns[1:].split("/")):
        raise FormatError(f"not a ROS 2 namespace: {namespace!r}")
    return ns


def check_node_name(name: str) -> str:
    if not _NAME_TOKEN.fullmatch(name):
        raise FormatError(f"not a ROS 2 node name: {name!r}")
    return name


def fully_qualified(name: str, namespace: str = "/") -> str:
    """The fully qualified name of topic ``name`` for a node in ``namespace``: an absolute
    name (``/clock``) as is, a relative one (``teleop/joint_states``) under the namespace."""
    ns = check_namespace(namespace)
    fq = name if name.startswith("/") else (ns.rstrip("/") + "/" + name)
    if not all(_NAME_TOKEN.fullmatch(t) for t in fq[1:].split("/")):
        raise FormatError(f"not a ROS 2 topic name: {name!r}")
    return fq


def topic_key(domain_id: int, fq_name: str, dds_type: str, type_hash: str) -> str:
    """The key expression a topic's samples travel on (design.md, "Topic and Service name
    mapping to Zenoh key expressions")."""
    return f"{int(domain_id)}/{fq_name.strip('/')}/{dds_type}/{type_hash}"


def node_token(
    domain_id: int, session_id: str, node_id: int, namespace: str, node_name: str,
    enclave: str = "/",
) -> str:  # fmt: skip
    """A node's liveliness token (entity kind ``NN``)."""
    return "/".join((
        ADMIN_SPACE, str(int(domain_id)), session_id, str(node_id), str(node_id), NODE,
        mangle(enclave), mangle(check_namespace(namespace)), mangle(node_name),
    ))  # fmt: skip


def entity_token(
    domain_id: int, session_id: str, node_id: int, entity_id: int, kind: str,
    namespace: str, node_name: str, fq_name: str, dds_type: str, type_hash: str, qos: QoS,
    enclave: str = "/",
) -> str:  # fmt: skip
    """A publisher's (``MP``), subscription's (``MS``), service's (``SS``) or client's
    (``SC``) liveliness token."""
    if kind not in ENTITY_KINDS or kind == NODE:
        raise FormatError(f"not a topic or service entity kind: {kind!r}")
    return "/".join((
        ADMIN_SPACE, str(int(domain_id)), session_id, str(node_id), str(entity_id), kind,
        mangle(enclave), mangle(check_namespace(namespace)), mangle(node_name),
        mangle(fq_name), mangle(dds_type), mangle(type_hash), qos_to_keyexpr(qos),
    ))  # fmt: skip


@dataclass(frozen=True)
class Attachment:
    """The attachment of every rmw_zenoh sample: sequence number, source timestamp, GID."""

    sequence_number: int
    source_timestamp: int
    """ns since the UNIX epoch (the publisher's system clock)."""
    gid: bytes

    def __post_init__(self) -> None:
        if len(self.gid) != GID_SIZE:
            raise FormatError(f"a GID has {GID_SIZE} bytes, got {len(self.gid)}")

    def encode(self) -> bytes:
        return _ATTACHMENT.pack(self.sequence_number, self.source_timestamp, GID_SIZE, self.gid)

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        if len(data) != ATTACHMENT_SIZE:
            raise FormatError(f"an attachment has {ATTACHMENT_SIZE} bytes, got {len(data)}")
        seq, stamp, size, gid = _ATTACHMENT.unpack(data)
        if size != GID_SIZE:
            raise FormatError(f"the attachment's GID length is {size}, not {GID_SIZE}")
        return cls(seq, stamp, gid)


def encode_attachment(sequence_number: int, source_timestamp: int, gid: bytes) -> bytes:
    """The 33 bytes without building an :class:`Attachment` (the publishing hot path)."""
    return _ATTACHMENT.pack(sequence_number, source_timestamp, GID_SIZE, gid)


def gid_of(token: str) -> bytes:
    """A 16-byte GID for the entity with liveliness token ``token``. rmw_zenoh hashes the
    token with XXH3-128; any stable 16 bytes unique per entity serve (the GID is opaque to
    the receiver), so this is BLAKE2b-128 of the same string (no xxhash dependency)."""
    return hashlib.blake2b(token.encode(), digest_size=GID_SIZE).digest()
