"""Wall-clock pacing of a fixed-step loop: how many steps are due, bounded catch-up, sleeping.

Measured here (2 shared cores, Linux): ``time.sleep`` overshoots by about 80 us at the median
and by 2-4 ms at p99 whatever the requested length (0.5-2 ms), i.e. the tail is scheduling, not
timer resolution; a busy-wait before each deadline does not remove it and costs a core we share
with the dashboard. So the default is to sleep straight to the next step's deadline (``spin=0``)
and let the bounded catch-up absorb the tail.
"""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass
class Pacer:
    """Maps monotonic wall time to a step count: ``steps_due`` since the last :meth:`rebase`."""

    dt: float
    """Simulated step, s."""
    speed: float = 1.0
    """Simulated seconds per wall second."""
    spin: float = 0.0
    """Busy-wait this long before a deadline instead of sleeping, s."""

    def __post_init__(self) -> None:
        self.rebase()

    def rebase(self, now: float | None = None) -> None:
        """Start counting from ``now``: no step is due yet."""
        self.wall0 = time.monotonic() if now is None else now
        self.done = 0
        """Steps taken since the base."""

    def set_speed(self, speed: float) -> None:
        self.speed = speed
        self.rebase()

    def steps_due(self, now: float) -> int:
        """Steps that should have been taken by ``now`` and were not."""
        return int((now - self.wall0) * self.speed / self.dt + 1e-9) - self.done

    def lag(self, now: float) -> float:
        """Wall time minus simulated time since the base, in wall seconds."""
        return (now - self.wall0) - self.done * self.dt / self.speed

    def drop_backlog(self, now: float) -> None:
        """Forget the steps still due (the loop fell behind): simulated time slips."""
        self.wall0 = now - self.done * self.dt / self.speed

    def next_deadline(self) -> float:
        """Monotonic time at which the next step falls due."""
        return self.wall0 + (self.done + 1) * self.dt / self.speed

    def sleep_until(self, deadline: float) -> None:
        """Sleep (then optionally spin) until ``deadline``."""
        left = deadline - time.monotonic()
        if left > self.spin:
            time.sleep(left - self.spin)
        if self.spin > 0.0:
            while time.monotonic() < deadline:
                pass
