"""A ROS 2 subscriber for the benches: rate, latency and size of the lab's ROS 2 samples.

It subscribes, by rmw_zenoh's key format, to the master's joint states and /clock of domain
``domain_id``, and measures at the subscriber: the rate, the latency from the sample's source
timestamp (the attachment's, taken when the loop publishes right after the step) to arrival,
and the payload and attachment bytes per sample.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import zenoh

from teleop_live.ros2 import format as fmt
from teleop_live.ros2 import types as rt
from teleop_live.ros2.topics import CLOCK, JOINT_STATES

WARMUP = 1.0  # s ignored at the start


class Ros2Probe:
    def __init__(self, session: zenoh.Session, domain_id: int = 0, namespace: str = "/") -> None:
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self.samples: dict[str, list[tuple[float, float, int, int]]] = {}
        self._subs = []
        for topic, type_name in ((JOINT_STATES.format(side="master"), rt.JOINT_STATE),
                                 (CLOCK, rt.CLOCK)):  # fmt: skip
            mtype = rt.message_type(type_name)
            fq = fmt.fully_qualified(topic, namespace)
            key = fmt.topic_key(domain_id, fq, mtype.dds, mtype.hash)
            self.samples[fq] = []
            self._subs.append(session.declare_subscriber(key, self._callback(fq)))

    def _callback(self, fq: str) -> Any:
        store = self.samples[fq]

        def callback(sample: zenoh.Sample) -> None:
            now_ns, mono = time.time_ns(), time.monotonic()
            if mono - self._t0 < WARMUP:
                return
            att = sample.attachment.to_bytes() if sample.attachment is not None else b""
            latency = (now_ns - fmt.Attachment.decode(att).source_timestamp) * 1e-9
            with self._lock:
                store.append((mono, latency, len(sample.payload.to_bytes()), len(att)))

        return callback

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

    def figures(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        with self._lock:
            for fq, s in self.samples.items():
                if len(s) < 2:
                    out[fq] = {"received": len(s)}
                    continue
                arr = np.asarray(s)
                out[fq] = {
                    "received": len(s),
                    "rate": (len(s) - 1) / (arr[-1, 0] - arr[0, 0]),
                    "latency_p50": float(np.percentile(arr[:, 1], 50)),
                    "latency_p99": float(np.percentile(arr[:, 1], 99)),
                    "latency_max": float(arr[:, 1].max()),
                    "payload_bytes": int(arr[:, 2].max()),
                    "attachment_bytes": int(arr[:, 3].max()),
                }
        return out


def report(figures: dict[str, Any]) -> list[str]:
    lines = []
    for fq, f in figures.items():
        if "rate" not in f:
            lines.append(f"ros2 {fq}: {f['received']} samples")
            continue
        lines.append(
            f"ros2 {fq}: {f['rate']:.1f} Hz at the subscriber; source timestamp to arrival "
            f"p50 {f['latency_p50'] * 1e3:.3f} ms, p99 {f['latency_p99'] * 1e3:.3f} ms, max "
            f"{f['latency_max'] * 1e3:.2f} ms; {f['payload_bytes']} B CDR + "
            f"{f['attachment_bytes']} B attachment per sample"
        )
    return lines
