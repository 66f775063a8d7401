"""The ROS 2 side's settings (``--ros2`` and its options): one frozen, validated dataclass."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from teleop_live.core.errors import ConfigError
from teleop_live.ros2.format import FormatError, check_namespace, check_node_name
from teleop_live.spec.row import SIDES

MAX_DOMAIN_ID = 232  # ROS 2's largest domain ID


def default_domain_id() -> int:
    """``ROS_DOMAIN_ID`` if set (ROS 2's convention), else 0."""
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    try:
        return int(raw)
    except ValueError:
        raise ConfigError(f"ROS_DOMAIN_ID must be an integer, got {raw!r}") from None


@dataclass(frozen=True)
class Ros2Config:
    """What the simulation shows a ROS 2 graph (docs/ros2.md)."""

    domain_id: int = 0
    """ROS_DOMAIN_ID: the first chunk of every key expression and token."""
    namespace: str = "/"
    """The node's namespace; relative topic names (``teleop/...``) go under it."""
    node_name: str = "teleop_live"
    """The node ``ros2 node list`` shows."""
    rate: float = 100.0
    """Joint states and /clock: messages per wall second (at most one per simulated step:
    the loop's 1 kHz at speed 1)."""
    signal_rate: float = 50.0
    """/tf, the F_h / F_e wrenches, the constraint signals and the delays: messages per wall
    second."""
    input_timeout: float = 0.5
    """A human wrench (or effort) that stops arriving falls back to zero force after this, s."""
    max_age: float = 1.0
    """A received sample whose attachment's source timestamp is further than this from this
    host's clock (older, or ahead) is stale and refused, s."""
    sides: tuple[str, ...] = SIDES
    """The arms this process publishes (a split node: its own)."""
    clock: bool = True
    """Publish /clock (one process of a deployment does)."""
    inputs: bool = True
    """Subscribe to the human wrench and effort (the process that runs the master)."""
    pause: bool = True
    """Subscribe to pause/resume (not in a split deployment)."""

    def __post_init__(self) -> None:
        if isinstance(self.domain_id, bool) or not isinstance(self.domain_id, int):
            raise ConfigError(f"ros2.domain_id must be an integer, got {self.domain_id!r}")
        if not 0 <= self.domain_id <= MAX_DOMAIN_ID:
            raise ConfigError(
                f"ros2.domain_id must be in [0, {MAX_DOMAIN_ID}], got {self.domain_id}"
            )
        try:
            object.__setattr__(self, "namespace", check_namespace(self.namespace))
            check_node_name(self.node_name)
        except FormatError as exc:
            raise ConfigError(f"ros2: {exc}") from None
        for name in ("rate", "signal_rate", "input_timeout", "max_age"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"ros2.{name} must be a finite number > 0, got {value!r}")
        if self.rate > 1000.0 or self.signal_rate > 1000.0:
            raise ConfigError("ros2.rate and ros2.signal_rate must be <= 1000 Hz")
        if not self.sides or any(s not in SIDES for s in self.sides):
            raise ConfigError(f"ros2.sides must be some of {SIDES}, got {self.sides!r}")
