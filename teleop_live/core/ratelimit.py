"""A token bucket: how many messages a second a receiver reads (the command guard of the live
server and the split nodes, the ROS 2 bridge's inputs, the dashboard's outgoing commands).

Below the apps that use it: it imports nothing of the package.
"""

from __future__ import annotations

import time


class Budget:
    """A token bucket split for speed: :meth:`admit` on the receiving thread is a few bytecodes
    (no clock, no lock); :meth:`tick` refills it (``rate`` tokens a second, ``burst`` at most
    held) from a thread that keeps time, or :meth:`admit_now` ticks first (where a clock
    call per message is cheap enough). Two threads racing in :meth:`admit` can let one
    message too many through, never a flood."""

    def __init__(self, rate: float, burst: int) -> None:
        self.rate = float(rate)
        """Tokens a second."""
        self.burst = int(burst)
        """Tokens held at most (what a quiet spell saves up)."""
        self.received = 0
        """Messages offered, dropped ones included."""
        self.admitted = 0
        """Messages within the budget."""
        self.dropped = 0
        """Messages over the budget."""
        self._allowed = self.burst  # admitted may grow to this before the next tick
        self._tokens = 0.0  # the fraction of a token carried from tick to tick
        self._ticked: float | None = None

    def admit(self) -> bool:
        """Count a message; False: over the budget (counted as dropped)."""
        self.received += 1
        if self.admitted < self._allowed:
            self.admitted += 1
            return True
        self.dropped += 1
        return False

    def has_token(self) -> bool:
        """Whether :meth:`admit` would let a message through now."""
        return self.admitted < self._allowed

    def admit_now(self) -> bool:
        """:meth:`tick` with the monotonic clock, then :meth:`admit`."""
        self.tick(time.monotonic())
        return self.admit()

    def tick(self, now: float) -> None:
        """Refill: ``rate`` tokens a second since the last tick, ``burst`` at most held."""
        if self._ticked is None:
            self._ticked = now
            return
        held = max(0, self._allowed - self.admitted) + self._tokens
        held = min(float(self.burst), held + (now - self._ticked) * self.rate)
        self._ticked = now
        whole = int(held + 1e-9)  # 10 ticks of 0.1 token make one, not 0.999...
        self._tokens = held - whole
        self._allowed = self.admitted + whole
