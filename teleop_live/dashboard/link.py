"""The dashboard's Zenoh link: state, info and event in; commands out.

The link only decodes and hands messages to callbacks; it knows nothing of viser. Callbacks run
on Zenoh's threads and must be quick (the dashboard stores the message and returns).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import zenoh

from teleop_live import schema
from teleop_live.commands import Command

log = logging.getLogger(__name__)

Handler = Callable[[dict[str, Any]], None]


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
        self._closed = False
        # Set up everything the callbacks touch first: they may run before this returns.
        self._publisher = session.declare_publisher(schema.key(prefix, schema.CMD))
        self._subscribers = [
            session.declare_subscriber(schema.key(prefix, name), self._make_callback(name))
            for name in (schema.STATE, schema.INFO, schema.EVENT)
        ]

    def _make_callback(self, expected: str) -> Callable[[zenoh.Sample], None]:
        handler = self._handlers[expected]

        def callback(sample: zenoh.Sample) -> None:
            self._dispatch(expected, sample.payload.to_bytes(), handler)

        return callback

    def _dispatch(self, expected: str, payload: bytes, handler: Handler) -> None:
        try:
            msg = schema.decode(payload)
        except schema.CommandError as exc:
            log.warning("ignored a bad %s message: %s", expected, exc)
            return
        if msg.get("v") != schema.SCHEMA_VERSION or msg.get("type") != expected:
            log.warning(
                "ignored a %s message of v=%r type=%r", expected, msg.get("v"), msg.get("type")
            )
            return
        self.received += 1
        try:
            handler(msg)
        except Exception:  # a bad message must not kill Zenoh's callback thread
            log.exception("dashboard failed to handle a %s message", expected)

    def send(self, command: Command | dict[str, Any]) -> None:
        """Publish one command: a :class:`~teleop_live.commands.Command`, or a dict with a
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
