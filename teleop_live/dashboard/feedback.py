"""What became of each command the dashboard sent: applied, or refused with the server's reason.

Every command goes out with an ``id`` (``"dash-<n>"``). The simulation answers each one with an
``info`` event ``"applied <type>"`` carrying that id, or an ``error`` event whose message says
why it changed nothing (:mod:`teleop_live.live.server`). :class:`CommandFeedback` matches the
answers to what was sent and hands each outcome to the listener registered for the command's
type (the gains panel shows "applied K1 = 80", or the refusal in red, and puts the value in
force back into its input). Pure bookkeeping: thread-safe, no viser.
"""

from __future__ import annotations

import itertools
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from teleop_live.wire.commands import Command

ID_PREFIX = "dash-"
KEEP = 512
"""Commands remembered while their answer is awaited (the oldest are forgotten)."""


@dataclass(frozen=True)
class Outcome:
    """The answer to one command."""

    command: Command
    """The command as sent (with its id)."""
    what: str
    """What it set, in words ("K1 = 80")."""
    applied: bool
    """True if the server applied it."""
    message: str
    """The server's message ("applied gains", or why it was refused)."""

    def markdown(self) -> str:
        """One line for the GUI: a green tick or a red cross, then what happened."""
        if self.applied:
            return f"<span style='color:#2b8a3e'>&#10003; applied {self.what}</span>"
        return refusal_markdown(self.message)


def refusal_markdown(reason: str) -> str:
    """A refusal's line for the GUI: a red cross and why."""
    return f"<span style='color:#c92a2a'>&#10007; refused: {reason}</span>"


Listener = Callable[[Outcome], None]


class CommandFeedback:
    """Gives commands their ids and matches the server's answers to them."""

    def __init__(self, send: Callable[[Command], None]) -> None:
        self._send = send
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._pending: OrderedDict[str, tuple[Command, str]] = OrderedDict()
        self._listeners: dict[str, list[Listener]] = {}
        self.last: Outcome | None = None
        """The latest outcome of any command."""

    def listen(self, kind: str, listener: Listener) -> None:
        """Call ``listener`` with the outcome of every command of wire type ``kind``."""
        with self._lock:
            self._listeners.setdefault(kind, []).append(listener)

    def forget(self, kind: str) -> None:
        """Drop the listeners of ``kind`` (their GUI was removed)."""
        with self._lock:
            self._listeners.pop(kind, None)

    def send(self, command: Command, what: str = "") -> str:
        """Send ``command`` with a fresh id; ``what`` describes it for the GUI. Returns the id."""
        cid = f"{ID_PREFIX}{next(self._ids)}"
        command = replace(command, id=cid)
        with self._lock:
            self._pending[cid] = (command, what or command.type)
            while len(self._pending) > KEEP:
                self._pending.popitem(last=False)
        self._send(command)
        return cid

    def on_event(self, event: dict[str, Any]) -> Outcome | None:
        """Match an event to a command sent from here; the outcome, or None if it is not an
        answer to one."""
        cid = event.get("id")
        kind = event.get("kind")
        if not isinstance(cid, str) or kind not in ("info", "error"):
            return None
        message = str(event.get("message", ""))
        if kind == "info" and not message.startswith("applied"):
            return None
        with self._lock:
            entry = self._pending.pop(cid, None)
            if entry is None:
                return None
            command, what = entry
            listeners = list(self._listeners.get(command.type, ()))
        outcome = Outcome(command, what, kind == "info", message)
        self.last = outcome
        for listener in listeners:
            listener(outcome)
        return outcome

    @property
    def pending(self) -> int:
        """Commands sent whose answer has not come yet."""
        with self._lock:
            return len(self._pending)
