"""The live server's settings: one frozen, validated dataclass."""

from __future__ import annotations

import math
from dataclasses import dataclass

from teleop_live.core.errors import ConfigError
from teleop_live.core.params import SPEED
from teleop_live.live.guard import COMMAND_BURST, COMMAND_RATE, MAX_COMMAND_BYTES
from teleop_live.ros2.config import Ros2Config
from teleop_live.wire import schema


def _check(ok: bool, name: str, message: str) -> None:
    if not ok:
        raise ConfigError(f"server.{name} {message}")


@dataclass(frozen=True)
class ServerConfig:
    """How :class:`~teleop_live.live.server.SimServer` paces the loop and publishes."""

    prefix: str = schema.DEFAULT_PREFIX
    """Key-expression prefix of every message (``<prefix>/state`` ...)."""
    publish_hz: float = 60.0
    """Rate of state messages, Hz (the ``publish`` command can switch to every sample)."""
    speed: float = 1.0
    """Initial speed factor: simulated seconds per wall second, in (0, 10] (as the ``speed``
    command: :data:`teleop_live.core.params.SPEED`)."""
    max_catch_up: int = 50
    """Most steps taken in one wakeup at speed 1 (times the speed above it: the same wall
    time of backlog); a larger backlog is dropped and counted as a miss."""
    deadline_tolerance: float = 0.005
    """A wakeup at which simulated time lags wall time by more than this is a miss, s."""
    lag_warning: float = 0.1
    """A warning event is published when the lag exceeds this, s."""
    event_interval: float = 1.0
    """Least time between two violation (or lag) events of the same kind and side, s."""
    spin: float = 0.0
    """Busy-wait this long before each deadline instead of sleeping, s (0: sleep only)."""
    wake_period: float = 0.002
    """Least wall time between two wakeups of the loop, s; each wakeup takes every step due
    (two at 1 kHz). Measured here: a step right after a sleep (cold caches) costs ~4x one
    taken back to back, so waking every other step cuts the loop's CPU from ~10 % to ~8 % of
    a core, for ~1 ms more lag (0: wake for every step)."""
    latency_window: int = 10_000
    """Command receipt-to-applied latencies kept for the bench."""
    scenario_dirs: tuple[str, ...] = ()
    """Directories a ``scenario`` command may load a TOML path from (``--scenario-dir``);
    none by default: only presets load by name."""
    record_dir: str | None = None
    """Where ``record`` commands write their files (``--record-dir``); None: a temporary
    directory of the server, removed when it stops (download a recording to keep it)."""
    record_max_s: float = 300.0
    """Longest recording, simulated s: a recording that reaches it stops and is saved (an
    ``.npz`` is held in memory until then: 300 s of a 2-DOF arm at 1 kHz is 120 MB)."""
    ros2: Ros2Config | None = None
    """``--ros2``: also a ROS 2 node on the same session, in rmw_zenoh's format
    (:mod:`teleop_live.ros2.bridge`, docs/ros2.md); None: not on ROS 2."""

    command_max_bytes: int = MAX_COMMAND_BYTES
    """Largest command payload read, bytes; a larger one is refused unparsed."""
    command_rate: float = COMMAND_RATE
    """Command budget, commands per second: those over it are dropped unread and counted
    (a ``warning`` event a second says how many)."""
    command_burst: int = COMMAND_BURST
    """Commands the budget accepts at once after a quiet spell."""

    def __post_init__(self) -> None:
        _check(bool(self.prefix) and "*" not in self.prefix, "prefix", "must be a plain key")
        for name in (
            "publish_hz", "speed", "deadline_tolerance", "lag_warning", "event_interval",
            "record_max_s",
        ):  # fmt: skip
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            _check(ok, name, f"must be a finite number > 0, got {value!r}")
        _check(self.publish_hz <= 1000.0, "publish_hz", f"must be <= 1000, got {self.publish_hz}")
        why = SPEED.violation(self.speed)
        _check(why is None, "speed", why or "")
        _check(self.max_catch_up >= 1, "max_catch_up", f"must be >= 1, got {self.max_catch_up}")
        _check(0.0 <= self.spin <= 0.002, "spin", f"must be in [0, 0.002] s, got {self.spin}")
        _check(
            0.0 <= self.wake_period < self.deadline_tolerance,
            "wake_period",
            f"must be in [0, deadline_tolerance) s, got {self.wake_period}",
        )
        _check(self.latency_window >= 1, "latency_window", "must be >= 1")
        _check(
            isinstance(self.command_max_bytes, int) and 256 <= self.command_max_bytes <= 1 << 24,
            "command_max_bytes", f"must be an integer in [256, 16777216], got "
            f"{self.command_max_bytes!r}",
        )  # fmt: skip
        _check(
            isinstance(self.command_rate, (int, float)) and 1.0 <= self.command_rate <= 1e5,
            "command_rate", f"must be in [1, 100000] commands/s, got {self.command_rate!r}",
        )  # fmt: skip
        _check(
            isinstance(self.command_burst, int) and 1 <= self.command_burst <= 100_000,
            "command_burst", f"must be an integer in [1, 100000], got {self.command_burst!r}",
        )  # fmt: skip
