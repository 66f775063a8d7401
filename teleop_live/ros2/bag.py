"""rosbag2 recordings: ``run --out x.mcap --ros2`` writes the live node's topics into an MCAP
file as rosbag2 (its ``mcap`` storage plugin, ROS 2 Jazzy) writes them.

- profile ``ros2``; one schema per type, encoding ``ros2msg``, its data the ``.msg`` text with
  each dependency after a line of 80 ``=`` and ``MSG: pkg/Type`` (rosbags' type store);
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (the QoS
  as rosbag2's YAML, version 9) and ``topic_type_hash`` (RIHS01);
- messages: the CDR bytes the live node publishes (:mod:`.messages`), log and publish time
  the simulated time in ns (the recording starts at t = 0, i.e. 1970-01-01 to ``ros2 bag
  info``);
- at the end a metadata record ``rosbag2`` whose ``serialized_metadata`` is the bag's
  metadata (rosbag2's ``metadata.yaml``, version 9; JSON is YAML).

Topics (absolute, no namespace): each side's ``/teleop/<side>/joint_states`` and
``/teleop/<side>/constraint`` and ``/clock``, ``/teleop/delays`` at every recorded sample;
``/tf`` and ``/teleop/master/f_h``, ``/teleop/slave/f_e`` every ``tf_period`` of simulated
time; ``/tf_static`` and the descriptions once, at t = 0, transient local. A law with ports
adds each side's ``/teleop/<side>/port/sent``, ``.../received`` and ``.../f``
(Float64MultiArray: the payload it sent, the other side's as delivered, the sensed joint-space
force) at every recorded sample, and ``/teleop/<side>/port/f_ee`` (WrenchStamped: the sensed
end-effector force in the end effector's frame) with ``/tf``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mcap.writer import CompressionType, Writer

from teleop_live import __version__
from teleop_live.core.errors import TeleopError
from teleop_live.ros2 import format as fmt
from teleop_live.ros2 import types as rt
from teleop_live.ros2.config import SIDES
from teleop_live.ros2.messages import LabMessages, lab_topics, port_topics

if TYPE_CHECKING:
    from teleop_live.engine.simulation import Simulation

PROFILE = "ros2"
BAG_VERSION = 9  # rosbag2's metadata version of Jazzy
_NAMES = {
    "reliability": {fmt.RELIABLE: "reliable", fmt.BEST_EFFORT: "best_effort"},
    "durability": {fmt.TRANSIENT_LOCAL: "transient_local", fmt.VOLATILE: "volatile"},
    "history": {fmt.KEEP_LAST: "keep_last", fmt.KEEP_ALL: "keep_all"},
}


def qos_profiles(qos: fmt.QoS) -> list[dict[str, Any]]:
    """rosbag2's ``offered_qos_profiles`` (version 9: policies by name) of one publisher."""

    def duration(d: tuple[int, int]) -> dict[str, int]:
        return {"sec": d[0], "nsec": d[1]}

    return [{
        "history": _NAMES["history"][qos.history], "depth": qos.depth,
        "reliability": _NAMES["reliability"][qos.reliability],
        "durability": _NAMES["durability"][qos.durability],
        "deadline": duration(qos.deadline), "lifespan": duration(qos.lifespan),
        "liveliness": "automatic", "liveliness_lease_duration": duration(qos.liveliness_lease),
        "avoid_ros_namespace_conventions": False,
    }]  # fmt: skip


def _yaml_list(profiles: list[dict[str, Any]]) -> str:
    """The QoS list as block YAML, as rosbag2 writes it in a channel's metadata."""
    lines = []
    for p in profiles:
        first = True
        for k, v in p.items():
            lead = "- " if first else "  "
            first = False
            if isinstance(v, dict):
                lines.append(f"{lead}{k}:")
                lines += [f"    {kk}: {vv}" for kk, vv in v.items()]
            else:
                lines.append(f"{lead}{k}: {str(v).lower() if isinstance(v, bool) else v}")
    return "\n".join(lines)


class Ros2BagRecorder:
    """Streams a run's samples as a rosbag2 MCAP file; the interface of
    :class:`~teleop_live.run.recordings.mcap.McapRecorder` (append after each step, close)."""

    def __init__(self, path: str | Path, sim: Simulation, tf_period: float = 0.02) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".mcap":
            raise TeleopError(f"a rosbag2 recording must end in .mcap, got '{self.path.name}'")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.sim = sim
        self.messages = LabMessages(sim)
        self.tf_every = max(1, round(tf_period / (sim.dt * sim.scenario.sim.record_every)))
        self.count = 0
        self._stream = open(self.path, "wb")  # noqa: SIM115 (closed in close())  # fmt: skip
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=f"teleop-live {__version__}")
        self._channels: dict[str, int] = {}
        self._topics: list[tuple[str, str, fmt.QoS]] = lab_topics(SIDES, True)
        if self.messages.has_ports:
            self._topics += port_topics(SIDES)
        self._counts: dict[str, int] = {}
        schemas: dict[str, int] = {}
        for topic, type_name, qos in self._topics:
            mtype = rt.message_type(type_name)
            if type_name not in schemas:
                data = mtype.msgdef.encode()
                schemas[type_name] = self._writer.register_schema(type_name, "ros2msg", data)
            self._channels[topic] = self._writer.register_channel(
                "/" + topic.lstrip("/"), "cdr", schemas[type_name],
                {"offered_qos_profiles": _yaml_list(qos_profiles(qos)),
                 "topic_type_hash": mtype.hash},
            )  # fmt: skip
            self._counts[topic] = 0
        self._t0: int | None = None
        self._t1 = 0
        self._write(self.messages.latched(), 0)
        self._closed = False

    def _write(self, pairs: list[tuple[str, bytes]], log_time: int) -> None:
        for topic, payload in pairs:
            channel = self._channels[topic]
            self._writer.add_message(channel, log_time, payload, log_time, self._counts[topic])
            self._counts[topic] += 1
        self._t0 = log_time if self._t0 is None else min(self._t0, log_time)
        self._t1 = max(self._t1, log_time)

    def append(self, row: Any = None) -> None:
        """Record the simulation's last step (``row``: ignored; the sim's own row is read)."""
        if self._closed:
            raise TeleopError(f"the rosbag2 recording {self.path.name} is closed")
        log_time = max(0, round(float(self.sim.row[0]) * 1e9))
        tf = self.count % self.tf_every == 0
        self._write(self.messages.state(), log_time)
        if tf:
            self._write(self.messages.tf(), log_time)
        if self.messages.has_ports:
            self._write(self.messages.ports(wrench=tf), log_time)
        self.count += 1

    def close(self, meta: Any = None) -> Path:
        """Write the bag's metadata and the summary; returns the path."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            self._writer.add_metadata("rosbag2", {"serialized_metadata": self._metadata()})
            self._writer.finish()
        finally:
            self._stream.close()
        return self.path

    def _metadata(self) -> str:
        t0 = self._t0 or 0
        duration = self._t1 - t0
        total = sum(self._counts.values())
        info = {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": t0},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": "/" + topic.lstrip("/"),
                        "type": type_name,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": qos_profiles(qos),
                        "type_description_hash": rt.message_type(type_name).hash,
                    },
                    "message_count": self._counts[topic],
                }
                for topic, type_name, qos in self._topics
            ],  # fmt: skip
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [
                {
                    "path": self.path.name,
                    "starting_time": {"nanoseconds_since_epoch": t0},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],  # fmt: skip
            "custom_data": {"teleop_live": __version__},
            "ros_distro": "jazzy",
        }
        assert math.isfinite(duration)
        return json.dumps(info)  # JSON is valid YAML: rosbag2 reads it as its metadata
