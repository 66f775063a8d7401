"""Recordings: the arrays of docs/recordings.md by name, in ``.npz`` or ``.csv`` (or ``.mcap``).

``t`` (N,); ``qm dqm ddqm qs dqs ddqs em es dem des kam kbm kas kbs xim xis taum taus fh fe``
(N, n); ``Tm Ts`` (N,) (the age of the sample each side was using); ``meta`` a JSON string
of the fully resolved scenario. A CSV has one column per scalar (``qm_1``, ``qm_2``, ...) and
the meta JSON on its first line after ``# meta: ``.

Files are written to a temporary name and renamed into place, so a reader never sees half a
file; :class:`Recorder` saves a checkpoint every few seconds of wall time, so a run that is
interrupted (Ctrl-C, or killed) still leaves a readable recording of what it simulated.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.core.errors import TeleopError
from teleop_live.run.recordings.mcap import read_mcap, write_mcap
from teleop_live.spec.row import (
    PORT_RECORDED,
    RECORDED,
    SCALARS,
    fit,
    layout_of,
    recorded,
    row_width,
    sample_layout,
)

SUFFIXES = (".npz", ".csv", ".mcap")
"""The recording formats, by file suffix (``.mcap``: :mod:`teleop_live.run.recordings.mcap`)."""


class Recorder:
    """Collects flat sample rows and writes them as a recording."""

    def __init__(self, n: int, meta: dict[str, Any], capacity: int = 1024) -> None:
        self.n = n
        self.meta = meta
        self.layout = sample_layout(n)
        """The rows' layout: that of the first row appended (a law with ports adds blocks)."""
        self._capacity = max(capacity, 16)
        self.data = np.zeros((self._capacity, row_width(n)))
        self.count = 0

    def append(self, row: np.ndarray) -> None:
        if self.count == 0 and row.size != self.data.shape[1]:  # a law with ports: its blocks
            self.layout = layout_of(self.n, row.size)
            self.data = np.zeros((self._capacity, row.size))
        if self.count == self.data.shape[0]:
            self.data = np.concatenate([self.data, np.zeros_like(self.data)])
        self.data[self.count] = fit(row, self.data.shape[1])  # a live law switch: spec/row.py
        self.count += 1

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded arrays by name (copies), without ``meta``."""
        rows = self.data[: self.count]
        out: dict[str, np.ndarray] = {}
        for name in recorded(self.layout):
            block = rows[:, self.layout[name]]
            out[name] = block[:, 0].copy() if name in SCALARS else block.copy()
        return out

    def save(self, path: str | Path) -> Path:
        return write_recording(path, self.arrays(), self.meta)


def write_recording(path: str | Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write arrays + meta to ``.npz`` or ``.csv`` (atomically), or ``.mcap``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise TeleopError(f"recording must end in .npz, .csv or .mcap, got '{path.name}'")
    gaps = bool(meta.get("gaps"))  # a split recording's marked gaps are NaN (split.py)
    for name, arr in arrays.items():
        if np.isinf(arr).any() if gaps else not np.isfinite(arr).all():
            raise TeleopError(f"refusing to record non-finite values in {name}")
    if suffix == ".mcap":
        return write_mcap(path, arrays, meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    meta_json = json.dumps(meta, allow_nan=False)
    if suffix == ".npz":
        with open(tmp, "wb") as fh:
            contents: dict[str, Any] = {"meta": np.array(meta_json), **arrays}
            np.savez(fh, **contents)
    else:
        names, cols = [], []
        for name in (*RECORDED, *(p for p in PORT_RECORDED if p in arrays)):
            arr = arrays[name]
            if arr.ndim == 1:
                names.append(name)
                cols.append(arr[:, None])
            else:
                names.extend(f"{name}_{j + 1}" for j in range(arr.shape[1]))
                cols.append(arr)
        table = np.hstack(cols) if cols else np.zeros((0, 0))
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(f"# meta: {meta_json}\n")
            fh.write(",".join(names) + "\n")
            np.savetxt(fh, table, delimiter=",", fmt="%.10g")
    os.replace(tmp, path)
    return path


def read_recording(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a recording back: (arrays by name, meta)."""
    path = Path(path)
    if not path.is_file():
        raise TeleopError(f"recording not found: {path}")
    if path.suffix.lower() == ".mcap":
        return read_mcap(path)
    if path.suffix.lower() == ".npz":
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "meta"}
            meta = json.loads(str(z["meta"]))
        return arrays, meta
    with open(path, encoding="utf-8") as fh:
        first = fh.readline()
        header = fh.readline().strip().split(",")
        table = np.loadtxt(fh, delimiter=",", ndmin=2)
    meta = json.loads(first.removeprefix("# meta: "))
    arrays: dict[str, np.ndarray] = {}
    ports = any(h.startswith("paym_") for h in header)
    for name in RECORDED + PORT_RECORDED if ports else RECORDED:
        if name in header:
            arrays[name] = table[:, header.index(name)]
        else:
            idx = [i for i, h in enumerate(header) if h.rsplit("_", 1)[0] == name]
            arrays[name] = table[:, idx]
    return arrays, meta


class Checkpointer:
    """Saves a recorder every ``period`` seconds of wall time (and on demand)."""

    def __init__(self, recorder: Recorder, path: str | Path | None, period: float = 2.0) -> None:
        self.recorder, self.path, self.period = recorder, path, period
        self._last = time.monotonic()

    def maybe_save(self) -> None:
        if self.path is not None and time.monotonic() - self._last > self.period:
            self.save()

    def save(self) -> None:
        if self.path is not None and self.recorder.count:
            self.recorder.save(self.path)
            self._last = time.monotonic()
