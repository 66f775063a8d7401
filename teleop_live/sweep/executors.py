"""Where a sweep's runs go: this process, a local process pool, or a Dask cluster.

Every executor has the same small interface: :meth:`Executor.run` yields ``(index, result)``
as runs finish (any order), :meth:`Executor.abort` stops what is running (Ctrl-C), and the
executor is a context manager. ``slots`` is how many runs go at once. A run is
:func:`~teleop_live.sweep.worker.run_point` unless ``run(tasks, fn)`` names another top-level
(picklable) function of the same arguments, such as the Z-width's stability verdict.

- :class:`InlineExecutor`: one run at a time in this process (``--jobs 1``).
- :class:`PoolExecutor`: spawned worker processes (``--jobs N``); the workers ignore SIGINT,
  the parent handles Ctrl-C and terminates them, so an interrupt returns at once.
- :class:`DaskExecutor`: a running ``dask scheduler`` (``--dask tcp://host:port``) or a
  LocalCluster of single-threaded worker processes on 127.0.0.1 (``--dask local``, no
  dashboard). Tasks are submitted with ``pure=False`` so a run timed twice is run twice.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from types import TracebackType
from typing import Any, Protocol

from teleop_live.core.errors import ConfigError, TeleopError
from teleop_live.sweep.worker import ignore_sigint, run_point

Task = tuple[dict[str, Any], str]
"""The arguments of :func:`~teleop_live.sweep.worker.run_point`: TOML document and path."""

Work = Callable[[dict[str, Any], str], dict[str, Any]]
"""What a worker runs on a task: :func:`~teleop_live.sweep.worker.run_point` or a sibling."""

POLL_S = 0.25
"""How often a waiting executor wakes (Ctrl-C and the progress bar stay responsive)."""


class Executor(Protocol):
    slots: int
    """Runs that go at once."""
    name: str
    """For the summary line (e.g. 'process pool, 4 jobs')."""

    def run(
        self, tasks: Sequence[tuple[int, Task]], fn: Work = run_point
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        """Run ``fn(*task)`` for every task; yield (index, result) as each finishes."""
        ...

    def abort(self) -> None:
        """Stop: cancel what has not started, end what runs (best effort on a remote cluster)."""
        ...

    def close(self) -> None: ...


class _Closing:
    def __enter__(self):
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None and not issubclass(exc_type, Exception):
            self.abort()  # KeyboardInterrupt, SystemExit: stop the workers now
        self.close()

    def abort(self) -> None: ...

    def close(self) -> None: ...


class InlineExecutor(_Closing):
    """Each run in this process, one after the other."""

    def __init__(self) -> None:
        self.slots = 1
        self.name = "this process, 1 job"

    def run(
        self, tasks: Sequence[tuple[int, Task]], fn: Work = run_point
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        for index, task in tasks:
            yield index, fn(*task)


def _drain(futures: dict[Future, int]) -> Iterator[tuple[int, dict[str, Any]]]:
    """Yield (index, result) of concurrent.futures futures as they complete."""
    pending = set(futures)
    while pending:
        done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
        for fut in sorted(done, key=lambda f: futures[f]):
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker; the row says so
                result = {"status": "failed", "wall_s": 0.0, "cpu_s": 0.0, "metrics": None}
                result["error"] = repr(exc)
            yield futures[fut], result


class PoolExecutor(_Closing):
    """A pool of ``jobs`` spawned processes (spawn: no state inherited from this process)."""

    def __init__(self, jobs: int) -> None:
        if jobs < 1:
            raise ConfigError(f"--jobs must be >= 1, got {jobs}")
        self.slots = jobs
        self.name = f"process pool, {jobs} jobs"
        self._pool = ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=ignore_sigint,
        )
        self._futures: dict[Future, int] = {}

    def run(
        self, tasks: Sequence[tuple[int, Task]], fn: Work = run_point
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        self._futures = {self._pool.submit(fn, *task): i for i, task in tasks}
        yield from _drain(self._futures)

    def abort(self) -> None:
        # ProcessPoolExecutor (before Python 3.14's terminate_workers) has no public way to
        # stop a running task, and shutdown() would wait for it: end the processes (taken
        # before shutdown, which forgets them).
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        # The pool's own thread cancels what has not started (cancelling the futures here
        # races with it: it may then set an exception on a cancelled future and print so).
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskExecutor(_Closing):
    """A Dask distributed client: of a running scheduler, or of a LocalCluster it starts."""

    def __init__(self, address: str, jobs: int | None = None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError(
                "--dask needs Dask distributed: pip install 'teleop-live[dask]'"
            ) from None
        self._cluster: Any = None
        try:
            if address == "local":
                workers = jobs or cores()
                options: dict[str, Any] = {
                    "n_workers": workers,
                    "threads_per_worker": 1,  # one run per process, as the pool does
                    "processes": True,
                    "host": "127.0.0.1",  # loopback only
                    "dashboard_address": None,  # no dashboard
                    "silence_logs": logging.ERROR,
                }
                # Started with SIGINT ignored, which the worker processes inherit: a Ctrl-C
                # at the terminal reaches the whole process group, and it is this process's
                # to handle (it closes the cluster); otherwise each worker prints a traceback.
                previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    self._cluster = LocalCluster(**options)
                finally:
                    signal.signal(signal.SIGINT, previous)
                self._client: Any = Client(self._cluster)
                self.name = f"Dask LocalCluster, {workers} worker processes"
            else:
                self._client: Any = Client(address, timeout=10)
        except OSError as exc:
            self._close_quietly()
            raise TeleopError(f"--dask {address}: cannot reach the scheduler ({exc})") from None
        threads = sum(self._client.nthreads().values())
        if threads < 1:
            self._close_quietly()
            raise TeleopError(f"--dask {address}: the scheduler has no workers")
        self.slots = threads
        if address != "local":
            n = len(self._client.nthreads())
            self.name = f"Dask scheduler {address}, {n} workers, {threads} threads"
        self._executor = self._client.get_executor(pure=False)
        self._futures: dict[Future, int] = {}

    def run(
        self, tasks: Sequence[tuple[int, Task]], fn: Work = run_point
    ) -> Iterator[tuple[int, dict[str, Any]]]:
        self._futures = {self._executor.submit(fn, *task): i for i, task in tasks}
        yield from _drain(self._futures)

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> process id (where the runs go)."""
        return dict(self._client.run(os.getpid))

    def abort(self) -> None:
        for fut in self._futures:
            fut.cancel()
        try:
            self._executor.shutdown(wait=False)
        except Exception:  # noqa: BLE001 - best effort while stopping
            pass

    def _close_quietly(self) -> None:
        for thing in (getattr(self, "_client", None), self._cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:  # noqa: BLE001 - best effort while stopping
                    pass

    def close(self) -> None:
        self._close_quietly()


def cores() -> int:
    """The cores this process may run on (an affinity mask or a container may give fewer)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def make_executor(jobs: int | None, dask: str | None) -> Any:
    """The executor the CLI options ask for (``jobs`` None: the number of cores)."""
    if dask is not None:
        if dask != "local" and jobs is not None:
            raise ConfigError("--jobs is for the local pool or --dask local; a cluster has its own")
        return DaskExecutor(dask, jobs)
    n = jobs if jobs is not None else cores()
    if n < 1:
        raise ConfigError(f"--jobs must be >= 1, got {n}")
    return InlineExecutor() if n == 1 else PoolExecutor(n)
