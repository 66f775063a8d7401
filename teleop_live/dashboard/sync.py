"""Setting GUI values from the simulation's info without echoing them back as commands.

viser calls ``on_update`` synchronously in the thread that assigns ``.value``; a thread-local
flag marks those assignments so the callbacks send nothing. A user's edit (from a browser, on
viser's threads) is never marked.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_local = threading.local()


@contextmanager
def quiet() -> Iterator[None]:
    """Within this block, value assignments in this thread are not sent as commands."""
    previous = getattr(_local, "quiet", False)
    _local.quiet = True
    try:
        yield
    finally:
        _local.quiet = previous


def is_quiet() -> bool:
    """True inside :func:`quiet` in this thread."""
    return getattr(_local, "quiet", False)


def set_quietly(handle: Any, value: Any) -> None:
    """Assign ``handle.value`` without sending, widening a slider's range to hold the value."""
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return
    with quiet():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            low = getattr(handle, "min", None)
            high = getattr(handle, "max", None)
            if low is not None and value < low:
                handle.min = type(low)(value)
            if high is not None and value > high:
                handle.max = type(high)(value)
            value = type(handle.value)(value)
        handle.value = value


def set_flag_quietly(handle: Any, value: bool) -> None:
    """Assign a checkbox's ``value`` without sending (:func:`set_quietly` skips booleans)."""
    if handle.value != value:
        with quiet():
            handle.value = value
