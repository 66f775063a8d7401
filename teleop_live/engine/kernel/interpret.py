"""The compiled step's own Python source, run by the interpreter while numba compiles it.

A numba dispatcher keeps the function it compiles as ``py_func``. :func:`interpreted` makes
a plain Python copy of a dispatcher whose globals name, in place of every dispatcher the
function calls, that one's interpreted copy (recursively): the same code, the same
operations in the same order, run by CPython instead of machine code. The first run after
an install uses it for the steps it takes while the compiled step is built in another
process (:mod:`teleop_live.engine.kernel.warm`), then switches; both work on the same state
arrays, and tests/test_cold_start.py holds a run that switches equal, bit for bit, to one
that never ran interpreted.
"""

from __future__ import annotations

import types
from typing import Any

from numba.core.registry import CPUDispatcher

_MEMO: dict[int, Any] = {}


def interpreted(fn: Any) -> Any:
    """A pure-Python copy of the numba dispatcher (or function) ``fn``, calling the
    interpreted copies of the dispatchers it names."""
    found = _MEMO.get(id(fn))
    if found is not None:
        return found
    py = fn.py_func if isinstance(fn, CPUDispatcher) else fn
    scope = dict(py.__globals__)
    copy = types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__, py.__closure__)
    _MEMO[id(fn)] = copy  # before the recursion: a function may call itself
    for name in py.__code__.co_names:
        value = scope.get(name)
        if isinstance(value, CPUDispatcher):
            scope[name] = interpreted(value)
    return copy
