"""The split deployment's binary frames (teleop_live/wire/frames.py): the documented layout field
by field, the refusals (size, version, side; the JSON sample of layout 1 named; a layout-1
node refusing a layout-2 frame), the channel's block receive, and the join of a recording's
two halves (teleop_live/run/recordings/split.py)."""

from __future__ import annotations

import struct

import msgspec
import numpy as np
import pytest

from teleop_live.run.recordings.split import RowJoiner, slave_columns
from teleop_live.spec.channel import Channel, DelaySpec
from teleop_live.spec.row import row_width
from teleop_live.wire import frames as wire
from teleop_live.wire import schema


def test_the_frame_layout_is_the_documented_one() -> None:
    rows = np.arange(12, dtype=float).reshape(2, 6) / 7
    data = wire.encode(wire.KIND_SAMPLES, 1, 2, 0xDEADBEEF01234567, 4242, 12.5, rows)
    assert len(data) == 40 + 8 * 12 == wire.frame_size(2, 6)
    # field by field, little-endian, as docs/split.md's table gives them
    assert data[0:4] == b"TLCH"
    assert data[4] == 2 and data[5] == 1 and data[6] == 1 and data[7] == 0
    assert struct.unpack_from("<H", data, 8)[0] == 2  # n
    assert struct.unpack_from("<H", data, 10)[0] == 2  # count
    assert struct.unpack_from("<I", data, 12)[0] == 6  # width
    assert struct.unpack_from("<Q", data, 16)[0] == 0xDEADBEEF01234567  # session
    assert struct.unpack_from("<q", data, 24)[0] == 4242  # step
    assert struct.unpack_from("<d", data, 32)[0] == 12.5  # sent
    np.testing.assert_array_equal(np.frombuffer(data, "<f8", offset=40).reshape(2, 6), rows)
    frame = wire.decode(data, kind=wire.KIND_SAMPLES, sender=1, n=2, width=6)
    assert (frame.session, frame.step, frame.sent) == (0xDEADBEEF01234567, 4242, 12.5)
    np.testing.assert_array_equal(frame.rows, rows)
    assert wire.session_code("00000000000000ff") == 255


def test_a_frame_of_another_size_version_or_side_is_refused_by_name() -> None:
    good = wire.encode(wire.KIND_SAMPLES, 1, 2, 7, 1, 0.0, np.zeros((1, 6)))

    def reason(data: bytes, **kw: int) -> str:
        expect = {"kind": wire.KIND_SAMPLES, "sender": 1, "n": 2, "width": 6, **kw}
        with pytest.raises(wire.FrameError) as info:
            wire.decode(data, **expect)
        return info.value.reason

    assert reason(good[:-1]) == "size"
    assert reason(good + b"\0" * 8) == "size"
    assert reason(good[:20]) == "version"  # shorter than a header
    assert reason(good, n=3, width=9) == "size"  # another arm
    assert reason(good, sender=0) == "side"  # a master's frame at the master
    assert reason(b"TLCH\x03" + good[5:]) == "version"
    assert reason(good, kind=wire.KIND_ROWS) == "version"
    old = schema.encode({"type": "sample", "session": "a", "seq": 1, "q": [0.0, 0.0]})
    assert reason(old) == "version"
    assert "JSON sample (layout 1" in wire.describe(old)
    assert "layout version 3" in wire.describe(b"TLCH\x03" + good[5:])


def test_a_layout_1_node_refuses_a_layout_2_frame() -> None:
    # What a node of layout 1 does with every sample (node.py before the binary frames):
    # msgspec's JSON decoder, a DecodeError counted as "malformed".
    frame = wire.encode(wire.KIND_SAMPLES, 0, 2, 7, 1, 0.0, np.zeros((3, 6)))
    with pytest.raises(msgspec.DecodeError):
        msgspec.json.Decoder().decode(frame)


def test_the_writer_fills_preallocated_buffers_in_place() -> None:
    w = wire.FrameWriter(wire.KIND_SAMPLES, 0, 2, 6, 64)
    buf, rows = w.buffer(3)
    assert w.buffer(3)[0] is buf  # made once, reused
    rows[:] = 1.5
    out = w.seal(buf, 3, 9, 100, 2.0)
    assert out is buf
    assert bytes(out) == wire.encode(wire.KIND_SAMPLES, 0, 2, 9, 100, 2.0, np.full((3, 6), 1.5))


def _channel() -> Channel:
    spec = DelaySpec("constant", 0.1)
    return Channel(2, 1e-3, np.zeros(4), (spec, spec), max_delay=0.5, side=1, lead=1000)


def test_the_block_receive_stores_what_receive_would() -> None:
    a, b = _channel(), _channel()
    rng = np.random.default_rng(1)
    for j0, count, k in ((0, 4, 2), (4, 4, 6), (8, 3, 10), (20, 4, 22), (22, 4, 25)):
        rows = rng.normal(size=(count, 6))
        fast = a.receive_rows(0, j0, k, rows)
        if fast < 0:  # not the usual case (a gap, a repeat): row by row
            for i in range(count):
                a.receive(0, j0 + i, k, rows[i])
        else:
            assert fast == count
        for i in range(count):
            b.receive(0, j0 + i, k, rows[i])
    np.testing.assert_array_equal(a.ring, b.ring)
    np.testing.assert_array_equal(a.stamp, b.stamp)
    np.testing.assert_array_equal(a.newest, b.newest)


def test_the_join_records_both_halves_and_marks_a_gap_without_inventing_rows() -> None:
    n, width = 2, row_width(2)
    cols = slave_columns(n)
    joiner = RowJoiner(n, width, k0=10, wait=5, margin=64)
    out: list[np.ndarray] = []

    def row(k: int) -> np.ndarray:
        r = np.full(width, float(k))
        r[0] = k * 1e-3
        return r

    for k in range(10, 40):
        if k == 25:
            continue  # the master skipped this step
        joiner.add_master(k, row(k))
        if not 20 <= k < 30:  # the slave's halves of 20..29 never come
            joiner.add_slave(k, np.full((1, cols.size), -float(k)))
        joiner.ready(k + 1, lambda r: out.append(r.copy()))
    joiner.add_slave(12, np.zeros((1, cols.size)))  # long recorded: late
    joiner.finish(lambda r: out.append(r.copy()))
    steps = [int(round(r[0] * 1e3)) for r in out]
    assert steps == [k for k in range(10, 40) if k != 25]
    for r, k in zip(out, steps, strict=True):
        master = np.delete(r, cols)[1:]
        assert np.all(master == k)
        if 20 <= k < 30:
            assert np.isnan(r[cols]).all()  # marked, not interpolated
        else:
            assert np.all(r[cols] == -k)
    gaps = joiner.gap_meta(1e-3)
    assert [(g["side"], g["from_step"], g["to_step"]) for g in gaps] == [
        ("slave", 20, 24), ("master", 25, 25), ("slave", 26, 29)
    ]  # fmt: skip
    assert joiner.late_rows == 1
