"""One compiled step per law: :func:`teleop_live.engine.kernel.step.control_step_template` with the
law's compiled torque (and floor) bound in.

numba resolves a function's globals when it compiles it, and inlines what they call; so a
copy of the template whose globals ``LAW_TORQUE`` and ``LAW_FLOOR`` name a law's functions
compiles to one machine-code step for that law, with no call back to Python and no
function-pointer indirection. (Passing the law's dispatcher as an argument instead would
work too, but numba cannot cache a function specialised on a dispatcher argument: every
process would compile the step again.)

The copy's qualified name carries a digest of the law's module name and of the source of
every module whose compiled code it may call (its own, those its module imports compiled
functions from, recursively, and the maths modules), so numba's on-disk cache keeps one entry
per law and version: numba itself checks only the cached function's own file, so without this
a law calling another module's kernel (nftsm calls proposed's network_step) would load a
stale step after that module changed (a
law loaded from a file has a module name made from its content,
:func:`teleop_live.controllers.load`); the template's own file is part of numba's cache key
already.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import types
from typing import Any

from numba import njit

from teleop_live.core.jit import JIT
from teleop_live.engine.kernel import step

_STEPS: dict[tuple[Any, Any, bool], Any] = {}

#: The package's modules the laws' compiled code may call: a change to any of them makes
#: every composed step compile again.
_MATHS = ("surface", "envelope", "barrier", "rbf", "recovery", "linalg")


def _source(module: Any) -> str:
    try:
        return inspect.getsource(module)
    except (OSError, TypeError):
        return ""


def _compiled_modules(fn: Any, seen: dict[str, Any]) -> None:
    """The modules of ``fn`` and of every compiled function its module can call, by name
    (numba's cache checks only the file of the function it caches, not its callees': a law
    whose torque calls another module's compiled code must change its key when that does)."""
    py = getattr(fn, "py_func", fn)
    module = inspect.getmodule(py)
    if module is None or module.__name__ in seen:
        return
    seen[module.__name__] = module
    for value in vars(module).values():
        if hasattr(value, "py_func"):  # a numba dispatcher
            _compiled_modules(value, seen)


def _digest(torque: Any, floor: Any) -> str:
    h = hashlib.sha1()
    seen: dict[str, Any] = {}
    for fn in (torque, floor):
        py = getattr(fn, "py_func", fn)
        # the module's name too: a cached step names the module its law came from
        h.update(f"{py.__module__}.{py.__qualname__}".encode())
        _compiled_modules(fn, seen)
    for name in _MATHS:
        module = sys.modules.get(f"teleop_live.{name}")
        if module is not None:
            seen.setdefault(module.__name__, module)
    for name in sorted(seen):
        h.update(name.encode())
        h.update(_source(seen[name]).encode())
    return h.hexdigest()[:12]


def control_step(torque: Any, floor: Any = None, ports: bool = False) -> Any:
    """The compiled control step for a law's torque (and floor) dispatchers; ``ports``: the
    torque takes the port arguments (teleop_live/controllers/base.py)."""
    floor = step.no_floor if floor is None else floor
    key = (torque, floor, bool(ports))
    found = _STEPS.get(key)
    if found is not None:
        return found
    template = step.control_step_template
    scope = dict(template.__globals__)
    scope["LAW_TORQUE"] = torque
    scope["LAW_FLOOR"] = floor
    scope["LAW_PORTS"] = bool(ports)
    fn = types.FunctionType(template.__code__, scope, template.__name__)
    name = getattr(torque, "__name__", "law")
    tag = "__ports" if ports else ""
    fn.__qualname__ = f"control_step__{name}{tag}__{_digest(torque, floor)}"
    fn.__doc__ = template.__doc__
    compiled = njit(**JIT)(fn)
    _STEPS[key] = compiled
    return compiled
