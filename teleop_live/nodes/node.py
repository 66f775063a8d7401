"""NodeServer: one side of a split deployment (the master or the slave), over a Zenoh router.

A node is the one live loop (:class:`~teleop_live.live.server.SimServer`) with a node's role
(:class:`~teleop_live.live.transport.Role`: ``master`` or ``slave``, which routes the
commands) and the split link as its transport
(:class:`~teleop_live.nodes.link.SplitTransport`: the sample frames, the session clock, the
link's health, the recording's halves; :mod:`teleop_live.nodes.link` documents the keys, the
clock grid and the link). This class only builds it and names the link's figures.
"""

from __future__ import annotations

from typing import Any

import zenoh

from teleop_live.core.errors import ConfigError
from teleop_live.engine.arm import ArmSimulation
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.nodes.config import NodeConfig
from teleop_live.nodes.link import (
    ALIVE,
    CHANNEL_IN,
    CHANNEL_OUT,
    CLOCK,
    HELLO,
    NODE_STATE,
    PING,
    ROWS,
    SplitTransport,
    TransportHistogram,
)
from teleop_live.spec.scenario import Scenario

__all__ = [
    "ALIVE", "CHANNEL_IN", "CHANNEL_OUT", "CLOCK", "HELLO", "NODE_STATE", "PING", "ROWS",
    "NodeConfig", "NodeServer", "SplitTransport", "TransportHistogram",
]  # fmt: skip


def _of_link(name: str, doc: str) -> property:
    """The link's attribute ``name``, read on the node."""
    return property(lambda self: getattr(self.transport, name), doc=doc)


class NodeServer(SimServer):
    """One side of a split deployment on a Zenoh session (see the module docstring)."""

    sim: ArmSimulation
    transport: SplitTransport

    def __init__(
        self,
        session: zenoh.Session,
        scenario: Scenario | str,
        config: ServerConfig | None = None,
        node: NodeConfig | None = None,
        *,
        owns_session: bool = False,
    ) -> None:
        self.node = node if node is not None else NodeConfig()
        config = config if config is not None else ServerConfig()
        if config.speed != 1.0:
            raise ConfigError("a node runs at its wall clock: speed must be 1")
        link = SplitTransport(self.node)
        super().__init__(
            session, scenario, config, owns_session=owns_session, transport=link, role=link.role
        )

    side = _of_link("side", "``master`` or ``slave``.")
    session_id = _of_link("session_id", "The session this node steps in (None: waiting).")
    link = _of_link("link", "The link's health: ``up``, ``down`` or ``waiting``.")
    link_changes = _of_link("link_changes", "Link-downs and link-ups, counted.")
    down_causes = _of_link("down_causes", "Link-downs by what took the link down.")
    received = _of_link("received", "Samples received and stored.")
    dropped = _of_link("dropped", "Samples received and dropped, by why.")
    peer_alive = _of_link("peer_alive", "The other node's liveliness token (None: not heard).")
    clock_offset = _of_link("clock_offset", "The master's clock minus this node's, s.")

    def link_figures(self) -> dict[str, Any]:
        """The link as this node sees it (its node state and summary)."""
        return self.transport.link_figures()

    def record(self) -> None:
        """Keep every row this side steps (own half; the other half is zero), from now."""
        self.transport.record()

    def save_recording(self, path: str) -> None:
        """Write the rows kept since :meth:`record` (call once the loop has stopped)."""
        self.transport.save_recording(path)
