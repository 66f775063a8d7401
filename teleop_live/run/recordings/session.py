"""Recordings of the live session, started and stopped by the ``record`` command.

The server names every file itself (``<scenario>-<date>-<time>.npz`` or ``.mcap``) in its
recording directory: the one it was given (``--record-dir``), else a temporary directory it
removes when it stops. A command never gives a path, and a download names a file only among
the ones this server wrote (:meth:`SessionRecorder.path_of`).

Threads: the loop thread calls :meth:`~SessionRecorder.start`, :meth:`~SessionRecorder.append`
(every stepped sample row) and :meth:`~SessionRecorder.stop`; the files are written on a
thread of their own, so the loop only ever copies a row:

- ``.npz``: rows are kept in a :class:`~teleop_live.run.recordings.npz.Recorder` (about 2 us a row);
  on stop a thread writes them with :func:`~teleop_live.run.recordings.npz.write_recording`;
- ``.mcap``: rows are queued; a writer thread streams them into a
  :class:`~teleop_live.run.recordings.mcap.McapRecorder` (about 230 us a row, a chunk a second,
  letting the loop take the interpreter every few rows) and closes it on stop.

When a file is complete, ``on_saved`` is called (on the writer thread) with its
:class:`RecordingFile`, or with the error that stopped it.
"""

from __future__ import annotations

import collections
import re
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.core.errors import TeleopError
from teleop_live.core.params import RECORDING_FORMATS as FORMATS
from teleop_live.run.recordings.mcap import McapRecorder
from teleop_live.run.recordings.npz import Recorder, write_recording

KEEP_FILES = 20
"""Finished recordings listed (and downloadable); older ones are dropped from the list (and
deleted from the server's temporary directory)."""
_MCAP_YIELD_EVERY = 8  # rows the MCAP writer encodes before letting the loop run
_SAFE = re.compile(r"[^A-Za-z0-9_-]+")


@dataclass(frozen=True)
class RecordingFile:
    """A finished recording."""

    name: str
    """File name inside the recording directory."""
    format: str
    """``npz`` or ``mcap``."""
    samples: int
    """Sample rows it holds."""
    bytes: int
    """Size of the file."""
    t0: float
    """Simulated time of its first sample, s (NaN if empty)."""
    t1: float
    """Simulated time of its last sample, s (NaN if empty)."""

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        for key in ("t0", "t1"):
            out[key] = None if not np.isfinite(out[key]) else float(out[key])
        return out


class _Active:
    """One recording in progress (the loop's side)."""

    def __init__(self, path: Path, fmt: str, n: int, meta: dict[str, Any]) -> None:
        self.path, self.format, self.n, self.meta = path, fmt, n, meta
        self.count = 0
        self.t0 = self.t1 = float("nan")
        self.why = ""
        """Why it stopped, if not by a command (a reset, the length limit)."""
        self.failed: BaseException | None = None

    def append(self, row: np.ndarray) -> None:
        raise NotImplementedError

    def finish(self) -> None:
        """Write what remains and close the file (on the writer thread)."""
        raise NotImplementedError


class _Npz(_Active):
    def __init__(self, path: Path, n: int, meta: dict[str, Any], capacity: int) -> None:
        super().__init__(path, "npz", n, meta)
        self.recorder = Recorder(n, meta, capacity=capacity)

    def append(self, row: np.ndarray) -> None:
        self.recorder.append(row)

    def finish(self) -> None:
        write_recording(self.path, self.recorder.arrays(), self.recorder.meta)


class _Mcap(_Active):
    def __init__(
        self,
        path: Path,
        n: int,
        meta: dict[str, Any],
        urdfs: dict[str, str],
        done: Callable[[_Active], None],
    ) -> None:
        super().__init__(path, "mcap", n, meta)
        self.rows: collections.deque[np.ndarray] = collections.deque()
        self.stopping = threading.Event()
        self.writer = McapRecorder(path, n, meta, urdfs=urdfs)
        self.thread = threading.Thread(
            target=self._write, args=(done,), name="teleop-rec-mcap", daemon=True
        )
        self.thread.start()

    def append(self, row: np.ndarray) -> None:
        self.rows.append(row.copy())  # a deque's append is atomic: no lock with the writer

    def _write(self, done: Callable[[_Active], None]) -> None:
        try:
            while True:
                stopping = self.stopping.wait(0.05)
                k = 0
                while self.rows:
                    self.writer.append(self.rows.popleft())
                    k += 1
                    if k % _MCAP_YIELD_EVERY == 0:
                        time.sleep(0)  # let the 1 kHz loop take the interpreter
                if stopping:
                    break
            self.writer.close(self.meta)
        except BaseException as exc:  # reported through on_saved, never raised in a thread
            self.failed = exc
            self.writer.close()
        done(self)

    def finish(self) -> None:
        self.stopping.set()


class SessionRecorder:
    """The recordings of one live server (see the module docstring)."""

    def __init__(
        self,
        directory: str | Path | None,
        max_seconds: float,
        on_saved: Callable[[RecordingFile | BaseException, str], None],
    ) -> None:
        self._own_dir = directory is None
        self.directory = Path(
            tempfile.mkdtemp(prefix="teleop-live-rec-") if directory is None else directory
        )
        self.directory.mkdir(parents=True, exist_ok=True)
        self.max_seconds = max_seconds
        self._on_saved = on_saved
        self._lock = threading.Lock()
        self._files: collections.OrderedDict[str, RecordingFile] = collections.OrderedDict()
        self._threads: list[threading.Thread] = []
        self.active: _Active | None = None
        """The recording in progress (loop thread), or None."""
        self._max_rows = 0

    # --- the loop thread -----------------------------------------------------------------
    def start(
        self,
        fmt: str,
        *,
        n: int,
        dt: float,
        meta: dict[str, Any],
        urdfs: dict[str, str],
        label: str,
    ) -> str:
        """Start a recording of ``n``-joint rows; returns its file name."""
        if self.active is not None:
            raise TeleopError(f"already recording {self.active.path.name}; stop it first")
        if fmt not in FORMATS:
            raise TeleopError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        path = self._new_path(label, fmt)
        self._max_rows = max(1, int(round(self.max_seconds / dt)))
        meta = {**meta, "recording": {"started": datetime.now().isoformat(timespec="seconds")}}
        if fmt == "npz":
            self.active = _Npz(path, n, meta, capacity=min(self._max_rows, 60_000))
        else:
            self.active = _Mcap(path, n, meta, urdfs, self._saved)
        return path.name

    def append(self, row: np.ndarray) -> bool:
        """Record one sample row; False once the recording has reached ``max_seconds``
        (the caller then stops it)."""
        active = self.active
        if active is None:
            return True
        active.append(row)
        t = float(row[0])
        if active.count == 0:
            active.t0 = t
        active.t1 = t
        active.count += 1
        return active.count < self._max_rows

    def stop(self, why: str = "") -> str:
        """Stop the recording in progress (its file is finished on another thread);
        returns its file name."""
        active = self.active
        if active is None:
            raise TeleopError("not recording")
        self.active = None
        active.why = why
        if isinstance(active, _Mcap):
            active.finish()
            self._threads.append(active.thread)
        else:
            thread = threading.Thread(
                target=self._write_npz, args=(active,), name="teleop-rec-npz", daemon=True
            )
            self._threads.append(thread)
            thread.start()
        return active.path.name

    # --- the writer threads ---------------------------------------------------------------
    def _write_npz(self, active: _Active) -> None:
        try:
            active.finish()
        except BaseException as exc:  # reported through on_saved, never raised in a thread
            active.failed = exc
        self._saved(active)

    def _saved(self, active: _Active) -> None:
        if active.failed is not None:
            self._on_saved(active.failed, active.why)
            return
        size = active.path.stat().st_size
        done = RecordingFile(
            active.path.name, active.format, active.count, size, active.t0, active.t1
        )
        with self._lock:
            self._files[done.name] = done
            while len(self._files) > KEEP_FILES:
                old, _ = self._files.popitem(last=False)
                if self._own_dir:  # a directory the user gave keeps every file
                    (self.directory / old).unlink(missing_ok=True)
        self._on_saved(done, active.why)

    # --- any thread -----------------------------------------------------------------------
    def files(self) -> list[RecordingFile]:
        """The finished recordings, oldest first."""
        with self._lock:
            return list(self._files.values())

    def path_of(self, name: str | None) -> Path:
        """The file of a finished recording by its name (the newest if None); TeleopError
        for any name this server did not write (so a query learns nothing of the disk)."""
        with self._lock:
            if name is None:
                if not self._files:
                    raise TeleopError("no recording yet")
                name = next(reversed(self._files))
            if name not in self._files:
                raise TeleopError(f"no recording named {name!r}")
        return self.directory / name

    def info(self) -> dict[str, Any]:
        """The ``recording`` entry of the info message."""
        active = self.active
        return {
            "active": active is not None,
            "name": None if active is None else active.path.name,
            "format": None if active is None else active.format,
            "t0": None if active is None or not np.isfinite(active.t0) else float(active.t0),
            "max_seconds": self.max_seconds,
            "files": [f.to_json() for f in self.files()],
        }

    def close(self, timeout: float = 10.0) -> None:
        """Stop a recording in progress, wait for the files being written, and remove the
        directory if it is the server's temporary one."""
        if self.active is not None:
            self.stop("the server stopped")
        for thread in self._threads:
            thread.join(timeout)
        if self._own_dir:
            shutil.rmtree(self.directory, ignore_errors=True)

    def _new_path(self, label: str, fmt: str) -> Path:
        stem = f"{_SAFE.sub('_', label) or 'session'}-{datetime.now():%Y%m%d-%H%M%S}"
        path = self.directory / f"{stem}.{fmt}"
        k = 1
        while path.exists() or path.name in self._files:
            k += 1
            path = self.directory / f"{stem}-{k}.{fmt}"
        return path
