"""Child processes of ``serve``, ``serve --split`` and ``bench live``: start, wait, stop.

Each child is ``python -m teleop_live.cli.live ...``: it loads only the live part of the package.
A child writes its *ready file* once it serves and its *summary file* (JSON) on the way out.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from teleop_live.core.errors import TeleopError

DEFAULT_SCENARIO = "sandbox"
READY_TIMEOUT = 60.0  # s for the sim process to import, load and listen
STOP_TIMEOUT = 5.0  # s a child gets to stop after SIGINT before it is killed
HELPER_NICE = 5  # the dashboard and the listener yield the CPU to the 1 kHz loop


def default_scenario() -> str:
    """``sandbox`` if that preset exists, else ``paper_sim``."""
    from teleop_live.spec.scenario import list_presets  # noqa: PLC0415 (pinocchio only when run)

    return DEFAULT_SCENARIO if DEFAULT_SCENARIO in list_presets() else "paper_sim"


def scenario_dirs(dirs: list[str]) -> tuple[str, ...]:
    """The ``--scenario-dir`` directories, absolute; TeleopError if one is not a directory."""
    out = []
    for d in dirs:
        p = Path(d).expanduser()
        if not p.is_dir():
            raise TeleopError(f"--scenario-dir {d} is not a directory")
        out.append(str(p.resolve()))
    return tuple(out)


def be_nice(increment: int) -> None:
    """Lower this process's priority (serve does it for the helpers of the 1 kHz loop)."""
    if increment > 0:
        os.nice(increment)


class Child:
    """A ``python -m teleop_live.cli.live ...`` child process."""

    def __init__(self, name: str, argv: list[str], *, quiet: bool = False) -> None:
        self.name = name
        out = subprocess.DEVNULL if quiet else None
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleop_live.cli.live", *argv], stdout=out, stderr=out
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """SIGINT, then SIGKILL after ``timeout``; returns the exit status."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


def wait_ready(
    child: Child, ready: Path, stopping: dict[str, bool], timeout: float = READY_TIMEOUT
) -> None:
    """Wait until ``child`` writes its ready file (TeleopError if it exits or times out)."""
    deadline = time.monotonic() + timeout
    while not ready.exists() and not stopping["flag"]:
        if not child.alive():
            raise TeleopError(
                f"the {child.name} process exited with status {child.proc.returncode}"
            )
        if time.monotonic() > deadline:
            child.stop()
            raise TeleopError(f"the {child.name} process was not ready after {timeout:.0f} s")
        time.sleep(0.05)


def read_json(path: Path) -> dict[str, Any] | None:
    """A child's summary file, or None if it wrote none."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


class Supervision:
    """The children of ``serve`` (or ``serve --split``) and the signals that stop them: while
    it is open, SIGINT and SIGTERM set ``stopping["flag"]``; on leaving it every child is
    stopped, the last started first, its exit status in ``codes``, and the handlers are put
    back."""

    def __init__(self) -> None:
        self.children: list[Child] = []
        self.stopping = {"flag": False}
        self.codes: dict[str, int] = {}
        self._old: dict[int, Any] = {}

    def __enter__(self) -> Supervision:
        def on_signal(signum: int, frame: object) -> None:
            self.stopping["flag"] = True

        self._old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, *exc: object) -> None:
        self.codes = {c.name: c.stop() for c in reversed(self.children)}
        for s, h in self._old.items():
            signal.signal(s, h)


def supervise(
    children: list[Child], other: Child, args: argparse.Namespace, stopping: dict[str, bool]
) -> None:
    """Wait until a signal, the end of ``--duration`` (with a dashboard), the end of the
    headless subscriber ``other``, or any child exiting (said on stderr)."""
    deadline = None if args.duration is None else time.monotonic() + args.duration
    while not stopping["flag"]:
        if args.headless and not other.alive():
            return
        if not args.headless and deadline is not None and time.monotonic() > deadline:
            return
        dead = [c for c in children if not c.alive()]
        if dead:
            print(
                f"teleop-live: the {dead[0].name} process exited "
                f"(status {dead[0].proc.returncode}); stopping",
                file=sys.stderr,
            )
            return
        time.sleep(0.05)
