"""The split deployment's binary frames: channel samples and recording rows (layout version 2).

A frame is a fixed 40-byte header (magic ``TLCH``, layout version, kind, side, n, count,
width, session, first step, send time) followed by ``count`` rows of ``width`` float64
values, all little-endian, no padding. The table of its fields is in
docs/split.md, "The channel's binary layout"; :data:`HEADER` is its struct.

So a frame of ``count`` samples of an n-joint arm is 40 + 24 n count bytes (88 for one sample
of a 2-joint arm, against about 220 for the JSON sample of layout 1), and a reader in any
language takes the header with one unpack and the rows as a float64 array (here
``numpy.frombuffer``, no copy). A frame of another size, version, kind, side or joint count
is refused (:class:`FrameError` names why); a JSON sample of layout 1 starts with ``{`` and
is named as such (:func:`describe`).

Pure functions and a frozen dataclass, apart from :class:`FrameWriter`, the send path's
preallocated buffers.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

MAGIC = b"TLCH"
VERSION = 2
"""The layout version this code reads and writes (1 was the JSON sample)."""
KIND_SAMPLES = 1
KIND_ROWS = 2
HEADER = struct.Struct("<4sBBBBHHIQqd")
"""magic, version, kind, side, reserved, n, count, width, session, step, sent."""
HEADER_SIZE = HEADER.size  # 40
VALUE = np.dtype("<f8")
MAX_COUNT = 0xFFFF


class FrameError(ValueError):
    """A refused frame; ``reason`` is the drop counter it counts in: size, version or side."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


class Frame(NamedTuple):
    """A decoded frame (``rows`` is a read-only view into the payload: no copy). A named
    tuple, not a dataclass: one is made per frame received, and a tuple is the cheapest."""

    kind: int
    side: int
    n: int
    session: int
    step: int
    sent: float
    rows: np.ndarray
    """(count, width) float64, count >= 1 (checked by :func:`decode`)."""


def frame_size(count: int, width: int) -> int:
    """Bytes of a frame of ``count`` rows of ``width`` values."""
    return HEADER_SIZE + VALUE.itemsize * count * width


def session_code(session: str) -> int:
    """The uint64 a frame carries for a session id (16 hex digits, or fewer)."""
    code = int(session, 16)
    if not 0 <= code < 1 << 64:
        raise ValueError(f"a session id is at most 16 hex digits, got {session!r}")
    return code


def encode(
    kind: int, side: int, n: int, session: int, step: int, sent: float, rows: np.ndarray
) -> bytes:
    """A frame as bytes (allocates: tests and tools; the node uses :class:`FrameWriter`)."""
    rows = np.ascontiguousarray(rows, dtype=VALUE)
    if rows.ndim != 2:
        raise ValueError("rows must be (count, width)")
    count, width = rows.shape
    head = HEADER.pack(MAGIC, VERSION, kind, side, 0, n, count, width, session, step, sent)
    return head + rows.tobytes()


def decode(data: bytes, *, kind: int, sender: int, n: int, width: int) -> Frame:
    """The frame in ``data``, checked against what the receiver expects: this ``kind``
    from the ``sender`` side (0 master, 1 slave) of an ``n``-joint arm, rows of ``width``.
    Raises :class:`FrameError` (reason "version", "size" or "side")."""
    size = len(data)
    if size < HEADER_SIZE:
        raise FrameError("version", f"not a layout-{VERSION} frame: {describe(data)}")
    magic, version, got_kind, side, _, got_n, count, got_width, session, step, sent = (
        HEADER.unpack_from(data)
    )
    if magic != MAGIC:
        raise FrameError("version", f"not a layout-{VERSION} frame: {describe(data)}")
    if version != VERSION:
        raise FrameError("version", f"layout version {version}, this node reads {VERSION}")
    if got_kind != kind:
        raise FrameError("version", f"frame kind {got_kind}, expected {kind}")
    if side != sender:
        raise FrameError("side", f"a frame from side {side}, expected {sender}")
    values = count * width
    if got_n != n or got_width != width or count < 1 or size != HEADER_SIZE + 8 * values:
        raise FrameError(
            "size", f"{size} bytes: {count} rows of {got_width} values for {got_n} joints, "
            f"expected rows of {width} for {n} ({frame_size(count, width)} bytes)",
        )  # fmt: skip
    rows = np.ndarray((count, width), VALUE, data, HEADER_SIZE)  # a view of the payload
    return Frame(got_kind, side, got_n, session, step, sent, rows)


def describe(data: bytes) -> str:
    """What a payload that is not a layout-2 frame looks like, for the operator."""
    head = bytes(data[:1])
    if head == b"{":
        return "a JSON sample (layout 1, teleop-live before the binary channel)"
    if len(data) >= 5 and data[:4] == MAGIC:
        return f"a frame of layout version {data[4]}"
    return f"{len(data)} bytes without the {MAGIC.decode()} magic"


class FrameWriter:
    """The send path's frames of one kind and side: one preallocated buffer per row count
    (made once, then reused: no allocation per frame), filled in place with
    ``struct.pack_into`` and a numpy view of its values."""

    def __init__(self, kind: int, side: int, n: int, width: int, max_count: int) -> None:
        if not 1 <= max_count <= MAX_COUNT:
            raise ValueError(f"max_count must be in [1, {MAX_COUNT}], got {max_count}")
        self.kind, self.side, self.n, self.width, self.max_count = kind, side, n, width, max_count
        self._buffers: dict[int, tuple[bytearray, np.ndarray]] = {}

    def buffer(self, count: int) -> tuple[bytearray, np.ndarray]:
        """The buffer of a ``count``-row frame and the (count, width) view of its rows."""
        got = self._buffers.get(count)
        if got is None:
            if not 1 <= count <= self.max_count:
                raise ValueError(f"count must be in [1, {self.max_count}], got {count}")
            buf = bytearray(frame_size(count, self.width))
            view = np.frombuffer(buf, dtype=VALUE, offset=HEADER_SIZE).reshape(count, self.width)
            got = self._buffers[count] = (buf, view)
        return got

    def seal(self, buf: bytearray, count: int, session: int, step: int, sent: float) -> bytearray:
        """Write the header of a frame whose rows are filled; returns the buffer to put."""
        HEADER.pack_into(
            buf, 0, MAGIC, VERSION, self.kind, self.side, 0, self.n, count, self.width,
            session, step, sent,
        )  # fmt: skip
        return buf
