"""MCAP recordings (``--out run.mcap``) for Foxglove and Rerun, written while the run goes.

Channels (JSON messages, each with a JSON Schema), per side ``<side>`` = ``master``, ``slave``:

- ``/<side>/joint_states`` (``foxglove.JointStates``): for each joint ``name``, ``position`` q
  (rad), ``velocity`` q' (rad/s), ``acceleration`` q'' (rad/s^2), ``effort`` tau (the
  control torque, N m);
- ``/<side>/errors`` (``teleop_live.Errors``): ``e`` (rad), ``de`` (rad/s), n values each;
  e_m = q_m - q_s(t - T_s), e_s = q_s - q_m(t - T_m);
- ``/<side>/envelope`` (``teleop_live.Envelope``): ``k_a``, ``k_b`` (rad): -k_a < e < k_b;
- ``/<side>/xi`` (``teleop_live.Xi``): ``xi`` = e / k, and ``xi_norm`` = ||xi||;
- ``/<side>/torques`` (``teleop_live.Torques``): ``tau`` (N m);
- ``/<side>/forces`` (``teleop_live.Forces``): ``f``, F_h at the master, F_e at the slave (N m);
- ``/delays`` (``teleop_live.Delays``): ``T_m``, ``T_s`` (s), for both sides;
- a law with ports only: ``/<side>/port`` (``teleop_live.Port``): ``sent`` the payload the side
  sent, ``received`` the other side's as delivered to it (its law's payload floats each),
  ``f`` the force its sensor read in joint space (n) and ``f_ee`` at the end effector (3, N,
  in the arm's base frame): the recording's ``paym pays_delayed fh_sensed fh_ee_sensed`` at
  the master, ``pays paym_delayed fe_sensed fe_ee_sensed`` at the slave. The channels are
  registered when the first row appended has the port blocks
  (:func:`~teleop_live.spec.row.layout_of`), after the others.

Every message has ``timestamp`` ({sec, nsec}, simulated time) and our channels also ``t``
(simulated time, s, a float: exactly the recording's ``t``); the log time is the simulated
time. Attachments: ``master.urdf``, ``slave.urdf`` and ``scenario.json`` (the resolved
scenario, as the npz's ``meta``); metadata ``teleop_live`` (version, scenario, controller,
joints) and, on close, ``teleop_live.final`` (``meta``: the final meta as JSON).

The file is written incrementally: every ``flush_period`` seconds of wall time the messages
so far become a compressed chunk with its message index, flushed to the file; closing adds
the summary (chunk, attachment and metadata indexes, statistics). A run killed before it
closes leaves every chunk flushed so far: :func:`read_mcap` (and any MCAP stream reader)
reads it, and ``mcap recover`` rebuilds its index. :class:`McapRecorder` is the streaming
writer (open, :meth:`~McapRecorder.append` sample rows, :meth:`~McapRecorder.close`); it
needs no simulation, only the sample layout (:mod:`teleop_live.spec.row`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import msgspec
import numpy as np
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from teleop_live import __version__
from teleop_live.core.errors import TeleopError
from teleop_live.spec.row import (
    PORT_RECORDED,
    RECORDED,
    SCALARS,
    fit,
    layout_of,
    row_width,
    sample_layout,
)

SIDES = {"master": "m", "slave": "s"}
PROFILE = ""  # no ROS profile: plain JSON channels
LIBRARY = f"teleop-live {__version__}"

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
    "description": "Simulated time",
}


def _vector(doc: str) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number"}, "description": doc}


def _own_schema(name: str, doc: str, fields: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {
        "title": f"teleop_live.{name}",
        "description": doc,
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "t": {"type": "number", "description": "Simulated time, s"},
            **fields,
        },
        "required": ["timestamp", "t", *fields],
    }


#: foxglove.JointStates as Foxglove documents it (a timestamp and a list of joints, each with
#: a name and optional position, velocity, acceleration and effort); the name makes Foxglove
#: recognise the schema.
JOINT_STATES_SCHEMA: dict[str, Any] = {
    "title": "foxglove.JointStates",
    "description": "The state of a set of joints at a given time",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "joints": {
            "type": "array",
            "items": {
                "title": "foxglove.JointState",
                "description": "The state of one joint",
                "type": "object",
                "properties": {
                    "name": {"type": "string", "description": "Joint name"},
                    "position": {"type": "number", "description": "q, rad"},
                    "velocity": {"type": "number", "description": "q', rad/s"},
                    "acceleration": {"type": "number", "description": "q'', rad/s^2"},
                    "effort": {"type": "number", "description": "Control torque tau, N m"},
                },
                "required": ["name"],
            },
            "description": "Joint states",
        },
    },
    "required": ["timestamp", "joints"],
}

#: Our channels: topic (per side) -> (schema, {message field: (array of the master, of the
#: slave)}). ``/delays`` is one channel for both sides.
CHANNELS: dict[str, tuple[dict[str, Any], dict[str, tuple[str, str]]]] = {
    "errors": (
        _own_schema(
            "Errors",
            "Synchronization error e = q - q_other(t - T) (7) and its rate",
            {"e": _vector("e, rad"), "de": _vector("e', rad/s")},
        ),
        {"e": ("em", "es"), "de": ("dem", "des")},
    ),
    "envelope": (
        _own_schema(
            "Envelope",
            "Bounds of (8) in force: -k_a(t) < e(t) < k_b(t); re-seeded while recovering",
            {
                "k_a": _vector("k_a, rad"),
                "k_b": _vector("k_b, rad"),
                "recovering": {
                    "type": "number",
                    "description": "1 while a recovery's re-seeded envelope is in force",
                },
            },
        ),
        {"k_a": ("kam", "kas"), "k_b": ("kbm", "kbs"), "recovering": ("recm", "recs")},
    ),
    "xi": (
        _own_schema(
            "Xi",
            "Transformed error xi = e / k (10); |xi_j| < 1 is the constraint",
            {"xi": _vector("xi"), "xi_norm": {"type": "number", "description": "||xi||"}},
        ),
        {"xi": ("xim", "xis")},
    ),
    "torques": (
        _own_schema("Torques", "Control torques", {"tau": _vector("tau, N m")}),
        {"tau": ("taum", "taus")},
    ),
    "forces": (
        _own_schema(
            "Forces",
            "External joint torques: F_h at the master, F_e at the slave",
            {"f": _vector("F_h (master) or F_e (slave) in joint space, N m")},
        ),
        {"f": ("fh", "fe")},
    ),
}
DELAYS_SCHEMA = _own_schema(
    "Delays",
    "Delays in force: the age of the sample each side used (7)",
    {
        "T_m": {"type": "number", "description": "master-to-slave delay, s"},
        "T_s": {"type": "number", "description": "slave-to-master delay, s"},
    },
)
PORT = "port"
"""A law with ports' channel, ``/<side>/port``."""
PORT_SCHEMA = _own_schema(
    "Port",
    "A law with ports: the payload it sent and received, and the force its sensor read",
    {
        "sent": _vector("the payload this side sent (the law's payload floats)"),
        "received": _vector("the other side's payload as delivered to this side"),
        "f": _vector("F_h (master) or F_e (slave) as sensed, joint space, N m"),
        "f_ee": _vector("the same sensed force at the end effector, base frame, N"),
    },
)
PORT_FIELDS = {
    "sent": ("paym", "pays"),
    "received": ("pays_delayed", "paym_delayed"),
    "f": ("fh_sensed", "fe_sensed"),
    "f_ee": ("fh_ee_sensed", "fe_ee_sensed"),
}
"""``/<side>/port`` field -> (array of the master, of the slave)."""
JOINT_FIELDS = {"position": "q", "velocity": "dq", "acceleration": "ddq", "effort": "tau"}
"""foxglove.JointState field -> recorded array prefix (+ m or s)."""


def topics(ports: bool = False) -> list[str]:
    """Every topic a recording has (``ports``: a law with ports' recording)."""
    out = [f"/{side}/joint_states" for side in SIDES]
    out += [f"/{side}/{name}" for side in SIDES for name in CHANNELS]
    return [*out, "/delays", *(f"/{side}/{PORT}" for side in SIDES if ports)]


def _stamp(t: float) -> dict[str, int]:
    ns = max(0, round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


class McapRecorder:
    """Streams sample rows into an MCAP file: open, :meth:`append` rows, :meth:`close`.

    ``n`` joints; ``meta`` the resolved scenario (the npz's ``meta``); ``urdfs`` the URDF
    texts by side, attached to the file. A chunk is flushed every ``flush_period`` s of wall
    time (and every ``max_chunk`` samples), always on a sample boundary, so that a killed
    run's file ends on a whole sample. Use as a context manager, or call :meth:`close`.
    The rows' layout is that of the first row appended: a law with ports' rows add the
    ``/<side>/port`` channels then.
    """

    def __init__(
        self,
        path: str | Path,
        n: int,
        meta: Mapping[str, Any],
        *,
        urdfs: Mapping[str, str] | None = None,
        flush_period: float = 1.0,
        max_chunk: int = 4096,
    ) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".mcap":
            raise TeleopError(f"an MCAP recording must end in .mcap, got '{self.path.name}'")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.n = n
        self.layout = sample_layout(n)
        """The rows' layout: that of the first row appended (a law with ports adds blocks)."""
        self._width = row_width(n)
        """The rows' width this recording keeps (its first row's)."""
        self.flush_period = flush_period
        self.max_chunk = max_chunk
        names = meta.get("joint_names") or [f"joint{j + 1}" for j in range(n)]
        self.joint_names = [str(name) for name in names]
        self.count = 0
        """Samples appended so far."""
        self._encode = msgspec.json.Encoder().encode
        self._stream: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._writer = Writer(
            self._stream,
            chunk_size=1 << 40,  # chunks end where flush() says, on a sample boundary
            compression=CompressionType.ZSTD,
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._channels = self._register()
        self._attach(meta, urdfs or {})
        self._writer.flush()  # header, schemas, channels, attachments: on disk now
        self._in_chunk = 0
        self._last_flush = time.monotonic()
        self._closed = False

    # --- set-up --------------------------------------------------------------------------
    def _register(self) -> dict[str, int]:
        w = self._writer
        ids: dict[str, int] = {}
        js = w.register_schema("foxglove.JointStates", "jsonschema", _dump(JOINT_STATES_SCHEMA))
        own = {
            name: w.register_schema(schema["title"], "jsonschema", _dump(schema))
            for name, (schema, _) in CHANNELS.items()
        }
        for side in SIDES:
            ids[f"/{side}/joint_states"] = w.register_channel(f"/{side}/joint_states", "json", js)
            for name in CHANNELS:
                ids[f"/{side}/{name}"] = w.register_channel(f"/{side}/{name}", "json", own[name])
        delays = w.register_schema(DELAYS_SCHEMA["title"], "jsonschema", _dump(DELAYS_SCHEMA))
        ids["/delays"] = w.register_channel("/delays", "json", delays)
        return ids

    def _register_ports(self) -> None:
        """The ``/<side>/port`` channels (after the others: a recording without ports is the
        same file as before)."""
        w = self._writer
        schema = w.register_schema(PORT_SCHEMA["title"], "jsonschema", _dump(PORT_SCHEMA))
        for side in SIDES:
            self._channels[f"/{side}/{PORT}"] = w.register_channel(
                f"/{side}/{PORT}", "json", schema
            )

    def _attach(self, meta: Mapping[str, Any], urdfs: Mapping[str, str]) -> None:
        now = time.time_ns()
        for side, text in urdfs.items():
            self._writer.add_attachment(now, 0, f"{side}.urdf", "application/xml", text.encode())
        meta_json = json.dumps(meta, allow_nan=False)
        self._writer.add_attachment(now, 0, "scenario.json", "application/json", meta_json.encode())
        sim, controller = _section(meta, "sim"), _section(meta, "controller")
        self._writer.add_metadata(
            "teleop_live",
            {
                "package_version": str(meta.get("package_version", __version__)),
                "scenario": str(sim.get("name", "")),
                "controller": str(controller.get("name", "")),
                "dt": str(sim.get("dt", "")),
                "n": str(self.n),
                "joint_names": json.dumps(self.joint_names),
            },
        )

    # --- samples -------------------------------------------------------------------------
    def append(self, row: np.ndarray) -> None:
        """Write one sample row (the :mod:`teleop_live.spec.row` layout) on every channel."""
        if self._closed:
            raise TeleopError(f"the MCAP recording {self.path.name} is closed")
        if self.count == 0 and row.size != row_width(self.n):  # a law with ports: its blocks
            self.layout = layout_of(self.n, row.size)
            self._width = row.size
            self._register_ports()
        lay = self.layout
        if row.size != self._width:  # a live law switch: spec/row.py
            row = fit(row, self._width)
        values = {name: row[sl].tolist() for name, sl in lay.items()}
        t = values["t"][0]
        log_time = max(0, round(t * 1e9))
        stamp = _stamp(t)
        add, enc, ids = self._writer.add_message, self._encode, self._channels
        for side, s in SIDES.items():
            cols = [values[f"{prefix}{s}"] for prefix in JOINT_FIELDS.values()]
            joints = [
                {"name": name, **dict(zip(JOINT_FIELDS, vals, strict=True))}
                for name, *vals in zip(self.joint_names, *cols, strict=True)
            ]
            msg: dict[str, Any] = {"timestamp": stamp, "joints": joints}
            add(ids[f"/{side}/joint_states"], log_time, enc(msg), log_time, self.count)
            pick = 0 if s == "m" else 1
            for name, (_, fields) in CHANNELS.items():
                msg = {"timestamp": stamp, "t": t}
                for field, arrays in fields.items():
                    v = values[arrays[pick]]
                    msg[field] = v[0] if arrays[pick] in SCALARS else v
                if name == "xi":
                    msg["xi_norm"] = float(np.linalg.norm(row[lay[fields["xi"][pick]]]))
                add(ids[f"/{side}/{name}"], log_time, enc(msg), log_time, self.count)
            if "paym" in lay:
                msg = {"timestamp": stamp, "t": t}
                for field, arrays in PORT_FIELDS.items():
                    msg[field] = values[arrays[pick]]
                add(ids[f"/{side}/{PORT}"], log_time, enc(msg), log_time, self.count)
        msg = {"timestamp": stamp, "t": t, "T_m": values["Tm"][0], "T_s": values["Ts"][0]}
        add(ids["/delays"], log_time, enc(msg), log_time, self.count)
        self.count += 1
        self._in_chunk += 1
        if self._in_chunk >= self.max_chunk or (
            time.monotonic() - self._last_flush >= self.flush_period
        ):
            self.flush()

    def flush(self) -> None:
        """End the chunk in progress and push it (with its index) to the file."""
        self._writer.flush()
        self._in_chunk = 0
        self._last_flush = time.monotonic()

    def close(self, meta: Mapping[str, Any] | None = None) -> Path:
        """Write the last chunk, ``meta`` (the final resolved scenario, if given) and the
        summary with every index; returns the path. Closing twice does nothing."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            if meta is not None:
                self._writer.add_metadata(
                    "teleop_live.final", {"meta": json.dumps(meta, allow_nan=False)}
                )
            self._writer.finish()
        finally:
            self._stream.close()
        return self.path

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _section(meta: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = meta.get(key)
    return value if isinstance(value, Mapping) else {}


def _dump(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, indent=1).encode()


def write_mcap(
    path: str | Path,
    arrays: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
    urdfs: Mapping[str, str] | None = None,
) -> Path:
    """Write a whole recording (arrays by name, as :func:`read_mcap` returns them) at once."""
    t = np.asarray(arrays["t"])
    n = int(np.asarray(arrays["qm"]).reshape(len(t), -1).shape[1])
    ports = "paym" in arrays
    payload = int(np.asarray(arrays["paym"]).reshape(len(t), -1).shape[1]) if ports else 0
    layout = sample_layout(n, payload, ports)
    rows = np.zeros((len(t), row_width(n, payload, ports)))
    for name in RECORDED + PORT_RECORDED if ports else RECORDED:
        rows[:, layout[name]] = np.asarray(arrays[name]).reshape(len(t), -1)
    with McapRecorder(path, n, meta, urdfs=urdfs) as rec:
        for row in rows:
            rec.append(row)
        rec.close(meta)
    return Path(path)


# --- reading ------------------------------------------------------------------------------------
class _Contents:
    """Messages by topic, attachments and metadata of a file, closed or not."""

    def __init__(self) -> None:
        self.messages: dict[str, list[bytes]] = {}
        self.attachments: dict[str, bytes] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.indexed = False
        """Whether the file has its summary (the run closed it)."""


def _indexed(stream: IO[bytes], out: _Contents) -> bool:
    """Read through the summary's indexes; False if the file has none (not closed)."""
    try:
        reader = make_reader(stream)
        if reader.get_summary() is None:
            return False
        for _, channel, message in reader.iter_messages(log_time_order=False):
            out.messages.setdefault(channel.topic, []).append(message.data)
        out.attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
        out.metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except (McapError, EndOfFile, ValueError, OSError):  # no footer at the end
        out.messages, out.attachments, out.metadata = {}, {}, {}
        return False
    out.indexed = True
    return True


def _streamed(stream: IO[bytes], out: _Contents) -> None:
    """Read record by record from the start, up to the last whole record (a killed run)."""
    channels: dict[int, str] = {}
    try:
        for record in StreamReader(stream).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message) and record.channel_id in channels:
                out.messages.setdefault(channels[record.channel_id], []).append(record.data)
            elif isinstance(record, Attachment):
                out.attachments[record.name] = bytes(record.data)
            elif isinstance(record, Metadata):
                out.metadata[record.name] = dict(record.metadata)
    except (EndOfFile, McapError, ValueError):
        return  # the tail after the last whole chunk (zstd of a cut chunk: ValueError)


def read_contents(path: str | Path) -> _Contents:
    """Every message, attachment and metadata record of an MCAP file; a file without its
    summary (the run was killed) is read straight through up to its last whole chunk."""
    path = Path(path)
    if not path.is_file():
        raise TeleopError(f"recording not found: {path}")
    out = _Contents()
    with open(path, "rb") as stream:
        if not _indexed(stream, out):
            stream.seek(0)
            _streamed(stream, out)
    return out


def read_mcap(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read an MCAP recording back as (arrays by name, meta), like
    :func:`~teleop_live.run.recordings.npz.read_recording` reads an npz. A killed run's file gives
    the whole samples it holds and the meta attached at the start."""
    contents = read_contents(path)
    decode = msgspec.json.Decoder().decode
    ports = f"/master/{PORT}" in contents.messages
    msgs = {topic: [decode(d) for d in contents.messages.get(topic, [])] for topic in topics(ports)}
    count = min(len(v) for v in msgs.values())  # whole samples only
    columns: dict[str, list[Any]] = {}
    for side, s in SIDES.items():
        states = msgs[f"/{side}/joint_states"][:count]
        for field, prefix in JOINT_FIELDS.items():
            columns[f"{prefix}{s}"] = [[j[field] for j in m["joints"]] for m in states]
        pick = 0 if s == "m" else 1
        for name, (_, fields) in CHANNELS.items():
            for field, pair in fields.items():
                columns[pair[pick]] = [m[field] for m in msgs[f"/{side}/{name}"][:count]]
        if ports:
            for field, pair in PORT_FIELDS.items():
                columns[pair[pick]] = [m[field] for m in msgs[f"/{side}/{PORT}"][:count]]
    delays = msgs["/delays"][:count]
    columns["t"] = [m["t"] for m in delays]
    columns["Tm"] = [m["T_m"] for m in delays]
    columns["Ts"] = [m["T_s"] for m in delays]
    final = contents.metadata.get("teleop_live.final")
    if final is not None:
        meta = json.loads(final["meta"])
    else:
        meta = json.loads(contents.attachments.get("scenario.json", b"{}"))
    n = int(meta.get("n") or (len(columns["qm"][0]) if columns["qm"] else 0))
    arrays: dict[str, np.ndarray] = {}
    for name in RECORDED:
        shape = (count,) if name in SCALARS else (count, n)
        arrays[name] = np.asarray(columns[name], dtype=float).reshape(shape)
    for name in PORT_RECORDED if ports else ():
        width = len(columns[name][0]) if count else 0
        arrays[name] = np.asarray(columns[name], dtype=float).reshape(count, width)
    return arrays, meta
