"""The first run after an install: the step compiled in another process, meanwhile interpreted.

numba compiles the step once per law and keeps it in its on-disk cache; that first compile
takes about 40 s of CPU, against about 2 s for a whole warm ``run paper_sim --duration 1``.
So the first run does not wait for it:

- :func:`load_cached` binds a compiled function from the disk cache if it is there, and
  never compiles;
- if it is not, :class:`Compiler` starts ``python -m teleop_live.engine.kernel SPEC``
  (:mod:`teleop_live.engine.kernel.__main__`): a process that builds a small simulation of the law
  and compiles its step into the cache (on the other core);
- meanwhile the simulation steps with the step's interpreted copy
  (:mod:`teleop_live.engine.kernel.interpret`): the same code on the same state, several times
  slower;
- once the process is done, the next step loads the compiled step from the cache and the
  run goes on compiled, with the same numbers as a run that was compiled from its first
  step;
- a run that ends first waits for the process at exit (Ctrl-C skips it), so the next run
  starts compiled.

Two commands started at once on a cold cache each compile (numba's cache takes both).

``TELEOP_LIVE_COMPILE=wait`` compiles in the process instead, before the first step (the
behaviour before this module).
"""

from __future__ import annotations

import atexit
import os
import subprocess
import sys
import time
from typing import Any

from numba import typeof

MODE_ENV = "TELEOP_LIVE_COMPILE"
"""``background`` (default): on a cold cache, compile in another process and run interpreted
meanwhile; ``wait``: compile here, before the first step; ``interpret``: never compile, run
the step interpreted (slow: to step through a law in a debugger, or a short check)."""
MODES = ("background", "wait", "interpret")


def mode() -> str:
    """The cold-start mode (see :data:`MODE_ENV`); ConfigError names a bad value."""
    from teleop_live.core.errors import ConfigError

    value = os.environ.get(MODE_ENV, "background").strip().lower() or "background"
    if value not in MODES:
        raise ConfigError(f"{MODE_ENV} must be one of {', '.join(MODES)}, got '{value}'")
    return value


def background() -> bool:
    """Whether a cold start compiles in another process (see :data:`MODE_ENV`)."""
    return mode() == "background"


def load_cached(dispatcher: Any, args: tuple[Any, ...]) -> bool:
    """Bind ``dispatcher``'s compiled code for ``args``' types from numba's disk cache, or
    say it is not there (False); never compiles. (What numba's ``Dispatcher.compile`` does
    before it compiles, without the compile.)"""
    from numba.core.compiler_lock import global_compiler_lock

    sig = tuple(typeof(a) for a in args)
    if sig in dispatcher.overloads:
        return True
    try:
        with global_compiler_lock:
            cres = dispatcher._cache.load_overload(sig, dispatcher.targetctx)
            if cres is None:
                return False
            if not cres.objectmode:
                dispatcher.targetctx.insert_user_function(
                    cres.entry_point, cres.fndesc, [cres.library]
                )
            dispatcher.add_overload(cres)
    except Exception:  # noqa: BLE001 - a cache numba cannot read: compile it
        return False
    return True


class Compiler:
    """The process that compiles the step of law ``spec`` into numba's disk cache."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.started = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleop_live.engine.kernel", spec],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip
        atexit.register(self._finish)

    def _finish(self) -> None:
        """At exit: let the compile finish, so the next run starts compiled (Ctrl-C skips)."""
        if self.proc.poll() is not None:
            return
        print(
            "finishing the step's compile so the next run starts compiled (Ctrl-C skips it)",
            file=sys.stderr, flush=True,
        )  # fmt: skip
        try:
            self.proc.wait()
        except KeyboardInterrupt:
            self.stop()

    def done(self) -> bool:
        return self.proc.poll() is not None

    def error(self) -> str | None:
        """Why the process failed (None while it runs or if it succeeded)."""
        if self.proc.poll() in (None, 0):
            return None
        err = self.proc.stderr.read().decode(errors="replace") if self.proc.stderr else ""
        return err.strip().splitlines()[-1] if err.strip() else f"exit {self.proc.returncode}"

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
