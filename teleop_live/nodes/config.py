"""NodeConfig: what makes a node one side of a split deployment (light: the CLI's ``node``
parser reads its defaults without importing the simulation, so the dashboard process, which
shares that parser, never imports it)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from teleop_live.core.errors import ConfigError
from teleop_live.spec.row import SIDES

CLOCKS: dict[str, Callable[[], float]] = {"monotonic": time.monotonic, "realtime": time.time}
"""The clocks a split deployment's grid may run on: one host, or synchronised hosts."""
NODE_WAKE_PERIOD = 0.016
"""s: a node's loop wakes at most this often (``--wake-period``): the steps due, then one
frame of them (docs/split.md, "Cost")."""
NODE_RATE_HZ = 30.0
"""A node's state messages a second (``--rate-hz``): the master's merged state is what the
dashboard draws (its scene aims at 30 Hz); half the single process's 60 Hz, for the node's
CPU (docs/split.md, "Cost")."""
START_DELAY = 0.3
"""s between the master choosing an epoch and the session's first step."""


@dataclass(frozen=True)
class NodeConfig:
    """What makes a node one side of a split deployment."""

    side: str = "master"
    """"master" or "slave": the arm this node runs."""
    link_timeout: float = 2.0
    """s without a sample from the other node after which the link is down (safe law): the
    deadline for a silent cut or a hung node; a node that dies, or whose session closes, is
    seen at once through its liveliness token (docs/split.md, "Link health", has the
    measurements behind both)."""
    wait_for_slave: float = 30.0
    """s the master waits for the slave's hello before it starts the session alone."""
    clock: str = "monotonic"
    """The clock of the grid: "monotonic" (one host) or "realtime" (synchronised hosts)."""
    start_delay: float = START_DELAY
    """s between choosing an epoch and the first step."""

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise ConfigError(f"node.side must be master or slave, got '{self.side}'")
        if self.clock not in CLOCKS:
            raise ConfigError(f"node.clock must be monotonic or realtime, got '{self.clock}'")
        for name in ("link_timeout", "wait_for_slave", "start_delay"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"node.{name} must be a finite number > 0, got {value!r}")
