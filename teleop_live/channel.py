"""The communication channel (7): each side receives the other's (q, q', q'') sent T ago.

Both arms push their sample (q, q', q'') every step into one history ring. At step k the
receiver of direction d is handed the sample of step

    j_k = min(max(c_k, j_{k-1}), n_k)     (j_k = min(j_{k-1}, n_k) if the packet is lost)

where n_k = floor((t_k - T_k) / dt) is the sample the delay T_k names, and
c_k = floor((t_k - T_k - J u_k) / dt) the one a jitter J u_k (u_k ~ U[0, 1)) lets through.

T_k follows the configured delay T(t_k) (a constant, a sine, a random walk, or a live
change) the way a playout buffer does, at a bounded rate r = ``max_delay_rate``:

    T_k = T_{k-1} + clip(T(t_k) - T_{k-1}, -r dt, r dt)          (T_0 = T(0))

so a longer delay plays the history slower (1 - r) and a shorter one faster (1 + r), and
since r < 1 the delivered index never goes back. r = 0 means no slew: T_k = T(t_k), a change
takes effect at once (the old behaviour, kept for experiments).

So: with no jitter and no loss the delivered delay is T_k rounded up to a step (a zero delay
still delivers the previous step: the loop is sampled); jitter only ever adds delay and never
reorders; a lost packet holds the last sample. Samples before t = 0 are the initial state at
rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleop_live.config import check, in_range, non_negative


@dataclass(frozen=True)
class DelaySpec:
    """A one-way delay T(t): constant, a bounded sinusoid or a bounded random walk."""

    kind: str = "constant"
    """'constant', 'sine' or 'random_walk'."""
    value: float = 0.0
    """The constant delay, or the mean of the sine, or the walk's start, s."""
    amplitude: float = 0.0
    """Sine amplitude, s (value - amplitude must stay >= 0)."""
    frequency: float = 0.0
    """Sine frequency, Hz."""
    step: float = 0.0
    """Random walk: standard deviation of the change per second, s/sqrt(s)."""
    lower: float = 0.0
    """Random walk: lower bound, s."""
    upper: float = 1.0
    """Random walk: upper bound, s."""

    def __post_init__(self) -> None:
        check(
            self.kind in ("constant", "sine", "random_walk"),
            "kind",
            f"must be constant, sine or random_walk, got '{self.kind}'",
        )
        non_negative("value", self.value)
        non_negative("amplitude", self.amplitude)
        non_negative("frequency", self.frequency)
        non_negative("step", self.step)
        non_negative("lower", self.lower)
        if self.kind == "sine":
            check(self.value >= self.amplitude, "amplitude", "must not exceed value (delay >= 0)")
        if self.kind == "random_walk":
            check(self.upper > self.lower, "upper", "must be > lower")
            in_range("value", self.value, self.lower, self.upper)

    @property
    def max(self) -> float:
        """The largest delay this profile can give, s."""
        if self.kind == "sine":
            return self.value + self.amplitude
        if self.kind == "random_walk":
            return self.upper
        return self.value


class Delay:
    """A running delay profile. ``at(t)`` must be called with non-decreasing t."""

    def __init__(self, spec: DelaySpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        self._walk = self.spec.value
        self._t = 0.0

    def at(self, t: float) -> float:
        s = self.spec
        if s.kind == "constant":
            return s.value
        if s.kind == "sine":
            return s.value + s.amplitude * math.sin(2.0 * math.pi * s.frequency * t)
        dt = t - self._t
        if dt > 0.0:
            self._walk += s.step * math.sqrt(dt) * float(self.rng.standard_normal())
            # Reflect at the bounds: the walk stays in [lower, upper].
            span = s.upper - s.lower
            x = (self._walk - s.lower) % (2.0 * span)
            self._walk = s.lower + (x if x <= span else 2.0 * span - x)
            self._t = t
        return self._walk


class Channel:
    """Two one-way links over one history of both arms' samples.

    Direction 0 carries the master to the slave (delay T_m), direction 1 the slave to the
    master (delay T_s). ``push`` stores step k's sample of both arms; ``deliver`` returns, for
    step k, the (q, q', q'') each side receives and the age of that sample.
    """

    def __init__(
        self,
        n: int,
        dt: float,
        q0: np.ndarray,
        delays: tuple[DelaySpec, DelaySpec],
        jitter: tuple[float, float] = (0.0, 0.0),
        loss: tuple[float, float] = (0.0, 0.0),
        max_delay: float = 5.0,
        seed: int = 0,
        max_rate: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.n, self.dt = n, dt
        self.max_delay = max_delay
        self.capacity = int(math.ceil(max_delay / dt)) + 4
        self._rng = np.random.default_rng(seed)
        self._seed = seed
        self.q0 = np.asarray(q0, dtype=float).reshape(2, n)  # (2, n) initial positions
        self.ring = np.zeros((self.capacity, 2, 3 * n))  # samples of [q, q', q'']
        self.rest = np.zeros((2, 3 * n))
        self.rest[:, :n] = self.q0
        self.delays = [Delay(delays[0], self._rng), Delay(delays[1], self._rng)]
        self.jitter = list(jitter)
        self.loss = list(loss)
        self.max_rate = list(max_rate)
        """Largest |dT/dt| of the delay each direction delivers (0: follow at once)."""
        self._last = [-1, -1]  # last delivered step index per direction
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self._seed)
        for d in self.delays:
            d.rng = self._rng
            d.reset()
        self._last = [-(10**9), -(10**9)]
        self.slewed: list[float | None] = [None, None]
        """T_k per direction: the delay being delivered, s (None before the first step)."""
        self.target = [0.0, 0.0]
        """T(t_k) per direction: the configured delay it slews towards, s."""

    def set_delay(self, direction: int, spec: DelaySpec) -> None:
        """A new delay profile; the delivered delay slews to it from where it is."""
        self.delays[direction] = Delay(spec, self._rng)

    def _slew(self, direction: int, T: float) -> float:
        self.target[direction] = T
        prev = self.slewed[direction]
        rate = self.max_rate[direction]
        if prev is None or rate <= 0.0:
            self.slewed[direction] = T
            return T
        limit = rate * self.dt
        T = prev + min(max(T - prev, -limit), limit)
        self.slewed[direction] = T
        return T

    def push(self, k: int, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> None:
        """Store step k's sample of both arms ((2, n) each)."""
        row = self.ring[k % self.capacity]
        n = self.n
        row[:, :n] = q
        row[:, n : 2 * n] = dq
        row[:, 2 * n :] = ddq

    def deliver(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """What each side receives at step k: ((2, 3n) other-side samples, (2,) ages in s).

        Row 0 is what the master receives (the slave's sample, direction 1), row 1 what the
        slave receives (the master's sample, direction 0).
        """
        out = np.empty((2, 3 * self.n))
        ages = np.empty(2)
        for direction, receiver in ((0, 1), (1, 0)):
            j = self._index(direction, k, t)
            sender = 1 - receiver
            out[receiver] = self.ring[j % self.capacity, sender] if j >= 0 else self.rest[sender]
            ages[receiver] = (k - j) * self.dt
        return out, ages

    def _index(self, direction: int, k: int, t: float) -> int:
        T = self._slew(direction, min(max(self.delays[direction].at(t), 0.0), self.max_delay))
        # The sample the configured delay names; a tolerance keeps exact multiples exact.
        nominal = min(k - 1, math.floor((t - T) / self.dt + 1e-9))
        nominal = max(nominal, k - self.capacity + 1)
        last = self._last[direction]
        if self.loss[direction] > 0.0 and self._rng.random() < self.loss[direction]:
            j = min(last, nominal) if last > -(10**9) else nominal
        else:
            cand = nominal
            if self.jitter[direction] > 0.0:
                extra = self.jitter[direction] * self._rng.random()
                cand = min(nominal, math.floor((t - T - extra) / self.dt + 1e-9))
            j = min(max(cand, last), nominal)
        j = max(j, k - self.capacity + 1)
        self._last[direction] = j
        return j
