"""``results.csv``: one row per run, written as runs finish, flushed, and read back to resume.

Columns: the swept keys (one column each, named by the key), ``controller``, ``seed``, every
metric of ``run --json`` flattened with dots (``master.peak_xi``, ``barrier_clamps.slave``,
...; ``error`` is the divergence or failure message), ``status`` (ok / diverged / failed),
``wall_s`` and ``cpu_s`` (the run's wall and CPU time in its worker, s). Floats are written
with ``repr``, so a number read back is bit for bit the number computed. While a sweep runs,
rows are appended in the order runs finish, each line flushed to the OS; when it ends, the
file is rewritten in grid order (a temporary file, then a rename), so the same sweep gives
the same file whatever the executor, except ``wall_s`` and ``cpu_s``.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any

from teleop_live.core.errors import TeleopError
from teleop_live.sweep.grid import Point, SweepPlan
from teleop_live.sweep.values import cell
from teleop_live.sweep.worker import FAILED

RESULTS = "results.csv"
TAIL = ("status", "wall_s", "cpu_s")


def head_columns(plan: SweepPlan) -> list[str]:
    return [*plan.keys, "controller", "seed"]


def row_of(point: Point, plan: SweepPlan, result: dict[str, Any]) -> dict[str, Any]:
    """A results.csv row (cells as Python values; the writer formats them)."""
    row: dict[str, Any] = {k: cell(v) for k, v in zip(plan.keys, point.values, strict=True)}
    row["controller"] = point.controller
    row["seed"] = point.seed
    metrics = result.get("metrics") or {}
    for k, v in metrics.items():
        if k != "controller":  # the same name as the point's; already there
            row[k] = v
    row["error"] = result.get("error") or ""
    row["status"] = result["status"]
    row["wall_s"] = result["wall_s"]
    row["cpu_s"] = result.get("cpu_s")
    return row


def _text(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


class ResultsWriter:
    """Appends rows to results.csv, one flushed line each.

    The metric columns are known from the first run with metrics (so they follow whatever
    ``run --json`` prints); rows of failed runs that come before it wait in memory.
    """

    def __init__(self, path: Path, head: list[str], columns: list[str] | None = None) -> None:
        self.path = path
        self.head = head
        self.columns = columns
        self._waiting: list[dict[str, Any]] = []
        self._file: IO[str] | None = None
        self._writer: Any = None
        if columns is not None:  # resuming: the header is there already
            self._open(write_header=False)

    def _open(self, write_header: bool) -> None:
        self._file = self.path.open("a", encoding="utf-8", newline="")
        self._writer = csv.writer(self._file)
        if write_header:
            self._writer.writerow(self.columns)
            self._file.flush()

    def write(self, row: dict[str, Any]) -> None:
        if self.columns is None:
            if row["status"] == FAILED:
                self._waiting.append(row)
                return
            metric = [k for k in row if k not in self.head and k not in TAIL]
            self.columns = [*self.head, *metric, *TAIL]
            self._open(write_header=True)
            for r in self._waiting:
                self._write(r)
            self._waiting.clear()
        self._write(row)

    def _write(self, row: dict[str, Any]) -> None:
        assert self._writer is not None and self._file is not None and self.columns is not None
        unknown = sorted(set(row) - set(self.columns))
        if unknown:
            raise TeleopError(
                f"{self.path}: a run reported columns the file does not have ({unknown[0]}); "
                "it was started by another version: use another --out"
            )
        self._writer.writerow([_text(row.get(c)) for c in self.columns])
        self._file.flush()

    def close(self) -> None:
        if self.columns is None and self._waiting:  # every run failed: no metric columns
            self.columns = [*self.head, "error", *TAIL]
            self._open(write_header=True)
            for r in self._waiting:
                self._write(r)
        if self._file is not None:
            self._file.close()
            self._file = None


def read_results(path: str | Path) -> list[dict[str, str]]:
    """Every complete row of a results.csv, as strings (a line cut by a kill is dropped)."""
    p = Path(path)
    if not p.is_file():
        return []
    text = p.read_text(encoding="utf-8")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # a line without its end was cut short
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None:
        return []
    return [dict(zip(header, r, strict=True)) for r in reader if len(r) == len(header)]


def header_of(path: Path) -> list[str] | None:
    with path.open(encoding="utf-8", newline="") as f:
        return next(csv.reader(f), None)


def row_key(row: dict[str, str], plan: SweepPlan) -> tuple[str, ...]:
    return (*(row.get(k, "") for k in plan.keys), row.get("controller", ""), row.get("seed", ""))


def rewrite_in_order(path: Path, plan: SweepPlan, rows: Iterable[dict[str, str]]) -> None:
    """Rewrite results.csv with one row per point, in grid order (atomically); a later row of
    a point replaces an earlier one (a rerun failure); rows of points outside the grid (an
    earlier session's wider grid) are kept, after the grid's."""
    header = header_of(path) if path.is_file() else None
    if header is None:
        return
    by_key = {row_key(r, plan): r for r in rows}
    grid = [p.key for p in plan.points]
    in_grid = set(grid)
    rest = [k for k in by_key if k not in in_grid]
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for key in [*grid, *rest]:
            r = by_key.get(key)
            if r is not None:
                w.writerow([r.get(c, "") for c in header])
    os.replace(tmp, path)


def clean_tail(path: Path) -> None:
    """Drop a last line cut short by a kill, so appending starts on a fresh line."""
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])
