"""The dashboard's Zenoh link: state, info and event in; commands out.

The link only decodes and hands messages to callbacks; it knows nothing of viser. Callbacks run
on Zenoh's threads and must be quick (the dashboard stores the message and returns).

Any peer may publish on these keys, so what arrives is bounded before it is decoded, as the
sim bounds its commands (:mod:`teleop_live.live.guard`): a size limit per key
(:data:`MAX_BYTES`), a budget of messages a second per key (:data:`RATES`; the excess is
dropped unread and counted in :attr:`ZenohLink.dropped`), and a message that is not what its
key carries, or that its handler cannot take, is counted in :attr:`ZenohLink.refused` with a
warning line at most every 10 s, never a traceback.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh

from teleop_live.core.ratelimit import Budget
from teleop_live.wire import schema
from teleop_live.wire.commands import Command

log = logging.getLogger(__name__)

Handler = Callable[[dict[str, Any]], None]

MAX_BYTES = {schema.STATE: 1 << 20, schema.INFO: 16 << 20, schema.EVENT: 64 << 10}
"""Largest message read per key, bytes: a state of a 50-joint arm is ~20 kB, an info carries
both URDFs inline."""
RATES = {schema.STATE: (1500.0, 300), schema.INFO: (20.0, 20), schema.EVENT: (500.0, 200)}
"""Messages a second and burst per key (the sim publishes state at up to 1 kHz in
``every_sample`` mode, info on changes, events as they come)."""
WARN_INTERVAL = 10.0  # s between two warning lines about bad messages


class ZenohLink:
    """Subscribes to ``<prefix>/state``, ``/info``, ``/event``; publishes on ``<prefix>/cmd``.

    Built on an open session (not owned unless ``owns_session``: then :meth:`close` closes it).
    """

    def __init__(
        self,
        session: zenoh.Session,
        prefix: str,
        *,
        on_state: Handler,
        on_info: Handler,
        on_event: Handler,
        owns_session: bool = False,
    ) -> None:
        self.session = session
        self.prefix = prefix
        self._owns_session = owns_session
        self._handlers = {schema.STATE: on_state, schema.INFO: on_info, schema.EVENT: on_event}
        self.sent = 0
        """Commands published so far."""
        self.received = 0
        """Messages decoded so far."""
        self.refused = 0
        """Messages refused: too large, not JSON, not of their key's type, or a handler that
        could not take them."""
        self._budgets = {name: Budget(*RATES[name]) for name in self._handlers}
        self._warned_at = 0.0
        self._closed = False
        # Set up everything the callbacks touch first: they may run before this returns.
        self._publisher = session.declare_publisher(schema.key(prefix, schema.CMD))
        self._subscribers = [
            session.declare_subscriber(schema.key(prefix, name), self._make_callback(name))
            for name in (schema.STATE, schema.INFO, schema.EVENT)
        ]

    @property
    def dropped(self) -> int:
        """Messages dropped unread over their key's budget."""
        return sum(b.dropped for b in self._budgets.values())

    def _make_callback(self, expected: str) -> Callable[[zenoh.Sample], None]:
        handler = self._handlers[expected]
        budget, limit = self._budgets[expected], MAX_BYTES[expected]

        def callback(sample: zenoh.Sample) -> None:
            if not budget.admit_now():
                return
            payload = sample.payload
            size = len(payload)
            if size > limit:
                self._refuse(expected, f"{size} bytes, over the limit of {limit}")
                return
            self._dispatch(expected, payload.to_bytes(), handler)

        return callback

    def _refuse(self, expected: str, why: str) -> None:
        self.refused += 1
        now = time.monotonic()
        if now - self._warned_at >= WARN_INTERVAL:
            self._warned_at = now
            log.warning("ignored a bad %s message (%d so far): %s", expected, self.refused, why)

    def _dispatch(self, expected: str, payload: bytes, handler: Handler) -> None:
        try:
            msg = schema.decode(payload)
        except schema.CommandError as exc:
            self._refuse(expected, str(exc))
            return
        if msg.get("v") != schema.SCHEMA_VERSION or msg.get("type") != expected:
            self._refuse(expected, f"v={msg.get('v')!r} type={msg.get('type')!r}"[:80])
            return
        self.received += 1
        try:
            handler(msg)
        except Exception as exc:  # a bad message must not kill Zenoh's callback thread
            self._refuse(expected, f"its handler failed: {type(exc).__name__}: {exc}"[:200])

    def send(self, command: Command | dict[str, Any]) -> None:
        """Publish one command: a :class:`~teleop_live.wire.commands.Command`, or a dict with a
        ``"type"`` from :data:`schema.COMMAND_TYPES`."""
        msg = command.to_json() if isinstance(command, Command) else command
        if msg.get("type") not in schema.COMMAND_TYPES:
            raise ValueError(f"unknown command type {msg.get('type')!r}")
        if self._closed:
            return
        self._publisher.put(schema.encode(msg))
        self.sent += 1

    def query_info(self, timeout: float = 1.0) -> dict[str, Any] | None:
        """Ask the sim's ``<prefix>/info`` queryable; the info message, or None if none answers."""
        if self._closed:
            return None
        replies = self.session.get(schema.key(self.prefix, schema.INFO), timeout=timeout)
        for reply in replies:
            sample = reply.ok
            if sample is None:
                continue
            try:
                msg = schema.decode(sample.payload.to_bytes())
            except schema.CommandError:
                continue
            if msg.get("type") == schema.INFO and msg.get("v") == schema.SCHEMA_VERSION:
                return msg
        return None

    def query_recording(self, name: str, timeout: float = 30.0) -> bytes:
        """The bytes of the simulation's recording ``name`` (a query on
        ``<prefix>/recording``); RuntimeError with the simulation's reason if it has none."""
        if self._closed:
            raise RuntimeError("the link is closed")
        selector = f"{schema.key(self.prefix, schema.RECORDING)}?name={name}"
        for reply in self.session.get(selector, timeout=timeout):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
            if reply.err is not None:
                raise RuntimeError(reply.err.payload.to_bytes().decode("utf-8", "replace"))
        raise RuntimeError(f"the simulation did not answer within {timeout:g} s")

    def close(self) -> None:
        """Undeclare everything (and close the session if the link owns it)."""
        if self._closed:
            return
        self._closed = True
        for sub in self._subscribers:
            sub.undeclare()
        self._publisher.undeclare()
        if self._owns_session:
            self.session.close()
