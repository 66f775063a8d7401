"""CDR payloads of the messages the lab publishes, written by hand for the 1 kHz loop.

``rosbags`` serializes any ROS 2 message, but builds and walks a message object each time
(~50 us for a JointState here): too slow for several topics at 1 kHz. The lab's messages have
a fixed layout once the joint names are known, so each encoder here lays the message out once
(a *template*: the CDR header, strings and sequence lengths) and records where the stamps and
the float64 values go; encoding a sample copies the template and writes those in place
(~3 us). tests/test_ros2_format.py checks every encoder byte for byte against rosbags'
serializer and decodes the bytes back with rosbags' deserializer.

CDR here is what ROS 2 writes (plain CDR, little endian): a 4-byte encapsulation header
``00 01 00 00``, then each primitive aligned to its size counted from the end of the header,
strings as uint32 length (with the NUL) + bytes + NUL, sequences as uint32 count + elements.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

CDR_LE_HEADER = b"\x00\x01\x00\x00"
_STAMP = struct.Struct("<iI")


def stamp_of(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a time in seconds (builtin_interfaces/Time), rounded to 1 ns."""
    ns = round(t * 1e9)
    sec, nsec = divmod(ns, 1_000_000_000)
    return int(sec), int(nsec)


class _Layout:
    """Builds a template; records the offsets of the stamps and float64 runs."""

    def __init__(self) -> None:
        self.buf = bytearray(CDR_LE_HEADER)
        self.stamps: list[int] = []
        self.floats: list[tuple[int, int]] = []

    def align(self, n: int) -> None:
        self.buf += b"\x00" * (-(len(self.buf) - 4) % n)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", value)

    def string(self, s: str) -> None:
        data = s.encode("utf-8") + b"\x00"
        self.u32(len(data))
        self.buf += data

    def stamp(self) -> None:
        self.align(4)
        self.stamps.append(len(self.buf))
        self.buf += b"\x00" * 8

    def header(self, frame_id: str) -> None:
        self.stamp()
        self.string(frame_id)

    def doubles(self, count: int) -> None:
        """``count`` float64 in a row (a fixed array or the fields of a struct)."""
        self.align(8)
        self.floats.append((len(self.buf), count))
        self.buf += b"\x00" * (8 * count)

    def double_seq(self, count: int) -> None:
        self.u32(count)
        if count:
            self.doubles(count)
        else:
            self.floats.append((len(self.buf), 0))


class FixedEncoder:
    """A message whose only varying parts are stamps and float64 runs."""

    def __init__(self, layout: _Layout) -> None:
        self.template = bytes(layout.buf)
        self.stamps = tuple(layout.stamps)
        self.floats = tuple(layout.floats)
        self.size = len(self.template)
        self._runs = tuple((off, struct.Struct(f"<{count}d")) for off, count in self.floats)

    def encode(self, stamp: tuple[int, int], *values: Any) -> bytes:
        """The message with every stamp set to ``stamp`` and the float runs to ``values``
        (one sequence per run, in layout order, each of the run's length)."""
        buf = bytearray(self.template)
        pack = _STAMP.pack_into
        for off in self.stamps:
            pack(buf, off, *stamp)
        for (off, run), v in zip(self._runs, values, strict=True):
            run.pack_into(buf, off, *(v.tolist() if isinstance(v, np.ndarray) else v))
        return bytes(buf)


def joint_state(names: Sequence[str], frame_id: str = "") -> FixedEncoder:
    """sensor_msgs/msg/JointState: header, name[], then position[], velocity[], effort[]
    (encode(stamp, position, velocity, effort))."""
    lay = _Layout()
    lay.header(frame_id)
    lay.u32(len(names))
    for name in names:
        lay.string(name)
    for _ in range(3):
        lay.double_seq(len(names))
    return FixedEncoder(lay)


def clock() -> FixedEncoder:
    """rosgraph_msgs/msg/Clock (encode(stamp))."""
    lay = _Layout()
    lay.stamp()
    return FixedEncoder(lay)


def float64_multi_array(label: str, runs: Sequence[int]) -> FixedEncoder:
    """std_msgs/msg/Float64MultiArray of ``sum(runs)`` values with one dimension labelled
    ``label`` (size and stride the count), data_offset 0; ``data`` is written in runs of
    the given lengths (encode(stamp_ignored, run0, run1, ...): no concatenation)."""
    count = sum(runs)
    lay = _Layout()
    lay.u32(1)  # layout.dim: one MultiArrayDimension
    lay.string(label)
    lay.u32(count)  # size
    lay.u32(count)  # stride
    lay.u32(0)  # data_offset
    lay.u32(count)
    for run in runs:
        lay.doubles(run)
    return FixedEncoder(lay)


def wrench_stamped(frame_id: str) -> FixedEncoder:
    """geometry_msgs/msg/WrenchStamped (encode(stamp, [fx, fy, fz], [tx, ty, tz]))."""
    lay = _Layout()
    lay.header(frame_id)
    lay.doubles(3)
    lay.doubles(3)
    return FixedEncoder(lay)


def tf_message(frames: Sequence[tuple[str, str]]) -> FixedEncoder:
    """tf2_msgs/msg/TFMessage of (parent frame, child frame) transforms, one stamp for all
    (encode(stamp, [x, y, z, qx, qy, qz, qw] per transform))."""
    lay = _Layout()
    lay.u32(len(frames))
    for parent, child in frames:
        lay.header(parent)
        lay.string(child)
        lay.doubles(7)  # Vector3 translation then Quaternion rotation: 7 float64 in a row
    return FixedEncoder(lay)


def string(text: str) -> bytes:
    """std_msgs/msg/String."""
    lay = _Layout()
    lay.string(text)
    return bytes(lay.buf)
