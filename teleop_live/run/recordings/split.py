"""A session recording of both arms in a split deployment: the master's rows joined by step
with the slave's, which the slave streams while a recording runs (docs/split.md,
"Recordings").

The master's ``record`` command starts a recording at the master from step ``k0`` (a little
ahead, :data:`RECORD_LEAD`, so that the slave hears of it in time) and announces it on
``node/clock`` (``"record": {"from": k0, "until": null}``); the slave then sends the slave's
columns of each row it steps (:data:`SLAVE_RECORDED`) from ``k0`` on
``node/slave/rows``, in frames of recording rows (:mod:`~teleop_live.wire.frames`, kind 2),
until the announced ``until`` step once the recording stops. A slave started again during the
recording learns of it from the clock (its query at start) and streams from its first step.

The master keeps its own rows for up to :data:`JOIN_WAIT` s, until the slave's half of the
same step has come (:class:`RowJoiner`), then records the joined row: so a recording holds
the same arrays, step by step, as one of the single process. A step whose slave half has not
come by then (the slave stopped, restarted, or its rows were lost) is recorded with the
slave's columns NaN, and the recording's meta lists the gaps (``gaps``: ``side``,
``from_step``, ``to_step``, ``t0``, ``t1``, ``steps``): nothing is interpolated. A slave half
that comes after its step was recorded (or for no step of the recording) is dropped and
counted (``late_rows``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from teleop_live.run.recordings.session import RecordingFile, SessionRecorder
from teleop_live.spec.row import PORT_RECORDED, RECORDED, layout_of, row_width

JOIN_WAIT = 3.0
"""s the master holds a row for the slave's half of it (beyond: a gap): longer than the
stalls measured on an overloaded machine (up to 1.25 s) and than the link's silence
deadline (2 s), past which the slave's half is not coming."""
RECORD_LEAD = 0.05
"""s between the record command at the master and the recording's first step."""


def slave_columns(n: int, width: int | None = None) -> np.ndarray:
    """Indices, in the flat sample row of ``width`` values (the current law's: with its port
    blocks; default: a law without ports), of the columns the slave's node fills."""
    layout = layout_of(n, row_width(n) if width is None else width)
    names = SLAVE_RECORDED + SLAVE_PORTS if "paym" in layout else SLAVE_RECORDED
    cols = [i for name in names for i in range(layout[name].start, layout[name].stop)]
    return np.array(cols, dtype=np.intp)


class RowJoiner:
    """Joins the master's rows with the slave's halves by step (one recording).

    ``add_master(k, row)`` keeps a master row; ``add_slave(k0, halves)`` keeps the slave's
    halves of steps ``k0``...; ``ready(k_now, emit)`` calls ``emit(row)`` for each row, in
    step order, whose slave half has come or which has waited ``wait`` steps (``k_now`` is
    the master's next step); ``finish(emit)`` emits what is left. A row without its half is
    emitted with the slave's columns NaN (a slave gap); a step the master skipped (it fell
    too far behind its clock grid) has no row at all (a master gap). Preallocated rings: no
    allocation per step.
    """

    def __init__(self, n: int, width: int, k0: int, wait: int, margin: int = 1024) -> None:
        self.cols = slave_columns(n, width)
        self.k0 = k0
        self.next = k0  # the next step to emit
        self.end = k0  # one past the newest master row kept
        self.wait = wait
        self.capacity = wait + margin
        self.rows = np.zeros((self.capacity, width))
        self.halves = np.zeros((self.capacity, self.cols.size))
        self.have_row = np.zeros(self.capacity, dtype=bool)
        self.have_half = np.zeros(self.capacity, dtype=bool)
        self._out = np.zeros(width)
        self.gaps: dict[str, list[list[int]]] = {"slave": [], "master": []}
        """[first, last] steps recorded without the slave's half, or not at all (master)."""
        self.late_rows = 0
        """Slave halves that came too late (or for no step of the recording)."""

    def add_master(self, k: int, row: np.ndarray) -> None:
        if k < self.end:
            return
        if k - self.next >= self.capacity:
            raise RuntimeError("the recording's join ring overflowed (emit with ready())")
        i = k % self.capacity
        self.rows[i] = row
        self.have_row[i] = True
        self.end = k + 1

    def add_slave(self, k0: int, halves: np.ndarray) -> None:
        for j in range(halves.shape[0]):
            k = k0 + j
            if k < self.next or k >= self.next + self.capacity:
                self.late_rows += 1
                continue
            i = k % self.capacity
            self.halves[i] = halves[j]
            self.have_half[i] = True

    def ready(self, k_now: int, emit: Callable[[np.ndarray], Any]) -> None:
        """Emit the rows joined, or waited for long enough."""
        while self.next < self.end:
            i = self.next % self.capacity
            if self.have_row[i] and not self.have_half[i] and self.next >= k_now - self.wait:
                return
            self._emit(i, emit)

    def finish(self, emit: Callable[[np.ndarray], Any]) -> None:
        """Emit every row kept (a gap where the slave's half is missing)."""
        while self.next < self.end:
            self._emit(self.next % self.capacity, emit)

    def _emit(self, i: int, emit: Callable[[np.ndarray], Any]) -> None:
        k = self.next
        self.next += 1
        row_ok, half_ok = bool(self.have_row[i]), bool(self.have_half[i])
        self.have_row[i] = self.have_half[i] = False
        if not row_ok:
            self._gap("master", k)
            return
        out = self._out
        out[:] = self.rows[i]
        if half_ok:
            out[self.cols] = self.halves[i]
        else:
            out[self.cols] = np.nan
            self._gap("slave", k)
        emit(out)

    def _gap(self, side: str, k: int) -> None:
        runs = self.gaps[side]
        if runs and runs[-1][1] == k - 1:
            runs[-1][1] = k
        else:
            runs.append([k, k])

    def gap_meta(self, dt: float) -> list[dict[str, Any]]:
        """The gaps, for the recording's meta, in step order."""
        out = [
            {
                "side": side,
                "from_step": a,
                "to_step": b,
                "t0": a * dt,
                "t1": b * dt,
                "steps": b - a + 1,
            }  # fmt: skip
            for side, runs in self.gaps.items()
            for a, b in runs
        ]
        return sorted(out, key=lambda g: g["from_step"])


class JoinedRecorder(SessionRecorder):
    """The master's session recorder in a split deployment: the rows the loop appends are
    the master's; each is recorded once joined with the slave's half (:class:`RowJoiner`),
    and a stop waits (up to :data:`JOIN_WAIT`) for the halves of the steps recorded.

    The node calls :meth:`begin` after :meth:`start`, :meth:`add_slave` for each frame of
    halves, and :meth:`pump` every wakeup (which completes a stop).
    """

    def __init__(
        self,
        directory: Any,
        max_seconds: float,
        on_saved: Callable[[RecordingFile | BaseException, str], None],
    ) -> None:
        super().__init__(directory, max_seconds, on_saved)
        self.joiner: RowJoiner | None = None
        self.dt = 1e-3
        self._k = 0  # the master's next row's step
        self._stop_at: int | None = None  # the last step of a recording that is stopping
        self._stop_why = ""
        self._stop_deadline = math.inf
        self.master_rows = 0

    def begin(self, n: int, width: int, k0: int, dt: float) -> None:
        """The recording started (:meth:`start`) records from step ``k0``."""
        self.dt = dt
        self.joiner = RowJoiner(n, width, k0, int(math.ceil(JOIN_WAIT / dt)))
        self._stop_at = None
        self.master_rows = 0

    @property
    def stopping(self) -> bool:
        return self._stop_at is not None

    @property
    def until(self) -> int | None:
        """The last step of a recording that is stopping (None: running or none)."""
        return self._stop_at

    def append(self, row: np.ndarray) -> bool:
        joiner = self.joiner
        if self.active is None or joiner is None:
            return True
        k = int(round(float(row[0]) / self.dt))
        if k < joiner.k0 or (self._stop_at is not None and k > self._stop_at):
            return True
        joiner.add_master(k, row)
        self.master_rows += 1
        self._k = k + 1
        return self.master_rows < max(1, int(round(self.max_seconds / self.dt)))

    def add_slave(self, k0: int, halves: np.ndarray) -> None:
        if self.joiner is not None:
            self.joiner.add_slave(k0, halves)

    def stop(self, why: str = "") -> str:
        """Stop at the master's last row; the file is finished by :meth:`pump` once the
        slave's halves of it came (or JOIN_WAIT passed)."""
        active = self.active
        if active is None:
            return super().stop(why)  # raises "not recording"
        if self._stop_at is None:
            self._stop_at = self._k - 1
            self._stop_why = why
            self._stop_deadline = math.inf
        return active.path.name

    def pump(self, k_now: int, now: float) -> None:
        """Record the rows joined (loop thread, every wakeup); complete a stop."""
        joiner = self.joiner
        if joiner is None or self.active is None:
            return
        emit = super().append
        if self._stop_at is None:
            joiner.ready(k_now, emit)
            return
        if math.isinf(self._stop_deadline):
            self._stop_deadline = now + JOIN_WAIT
        joiner.ready(k_now, emit)
        if joiner.next <= self._stop_at and now < self._stop_deadline:
            return
        self.complete()

    def complete(self) -> None:
        """Finish a stopping recording now: what is kept is recorded (gaps where a half is
        missing), the gaps go into its meta, and the file is written (another thread)."""
        joiner = self.joiner
        if joiner is None or self.active is None or self._stop_at is None:
            return
        joiner.finish(super().append)
        gaps = joiner.gap_meta(self.dt)
        meta = self.active.meta
        meta["split"] = {
            "recorded_by": "master",
            "slave_halves": "node/slave/rows",
            "gap_steps": {
                side: sum(g["steps"] for g in gaps if g["side"] == side)
                for side in ("slave", "master")
            },
            "late_rows": joiner.late_rows,
        }
        if gaps:
            meta["gaps"] = gaps
        self.joiner = None
        self._stop_at = None
        super().stop(self._stop_why)

    def close(self, timeout: float = 10.0) -> None:
        if self.active is not None:
            self.stop("the server stopped")
            self.complete()
        super().close(timeout)


#: The recorded arrays (teleop_live.spec.row.RECORDED) a slave node's recording holds.
SLAVE_RECORDED = (
    "qs", "dqs", "ddqs", "es", "des", "kas", "kbs", "xis", "taus", "fe", "Tm", "recs",
)  # fmt: skip
#: A law with ports: the port arrays (teleop_live.spec.row.PORT_RECORDED) the slave fills, its
#: own payload, the master's as delivered to it, and its sensed forces.
SLAVE_PORTS = ("pays", "paym_delayed", "fe_sensed", "fe_ee_sensed")


def merge_recordings(
    master: dict[str, np.ndarray], slave: dict[str, np.ndarray], dt: float
) -> dict[str, np.ndarray]:
    """One recording of both arms from the two nodes' (arrays by name, as
    :func:`teleop_live.run.recordings.npz.read_recording` gives them): the slave's arrays from the
    slave's recording, the others from the master's, on the steps both recorded (and a law
    with ports' arrays likewise: :data:`SLAVE_PORTS` from the slave's)."""
    km, ks = (np.rint(rec["t"] / dt).astype(np.int64) for rec in (master, slave))
    _, im, is_ = np.intersect1d(km, ks, assume_unique=True, return_indices=True)
    return {
        name: (slave[name][is_] if name in SLAVE_RECORDED + SLAVE_PORTS else master[name][im])
        for name in RECORDED + PORT_RECORDED
        if name in master
    }
