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

**One side of a split deployment** (``side`` = 0 master, 1 slave; teleop_live/nodes/node.py):
the channel delivers only the direction this side receives, and the other arm's samples are
not pushed by the loop but arrive over the network, through :meth:`Channel.receive`, each
stamped with the step index it was taken at (both nodes number steps on one clock grid).
Delivery is then also capped at the newest sample received, r_k:

    j_k = min(j_k as above, r_k)

so a sample that has not arrived is not delivered: the newest one is held and the age
reported is that of its data (``stamp``), which so includes the transport delay. A gap in
the received indices is filled with the newest sample before it (held, with its stamp), a
sample at or below r_k (a duplicate, or one overtaken) is dropped, so what is delivered
never goes back. The ring keeps ``lead`` more steps than the delays need, for samples of a
sender whose clock runs up to ``lead`` steps ahead; later ones are dropped too.

**Network models** (each per direction; the keys in docs/scenario.md). Each draws only when
it is on, so a channel without them draws what it always drew.

- *Bursty loss*, Gilbert-Elliott (Gilbert 1960, Elliott 1963): a two-state Markov chain, good
  and bad, stepped once per step before the loss draw, s_k = bad with probability p from good
  and 1 - r from bad (so bursts in the bad state last 1/r steps on average, and the chain is
  in the bad state a fraction pi_bad = p / (p + r) of the time); the sample is then lost with
  the probability of its state, loss_good or loss_bad: a mean loss of
  pi_bad loss_bad + (1 - pi_bad) loss_good. The state starts good. Bernoulli loss (``loss``)
  is the one-state case.
- *Jitter distributions* (netem's): the extra delay J u_k above is, with u_k ~ U[0, 1),
  z_k ~ N(0, 1), J u_k (uniform), J |z_k| (normal: half-normal, mean J sqrt(2/pi)) or
  J ((1 - u_k)^(-1/alpha) - 1) (Pareto: Lomax of scale J, mean J / (alpha - 1)). However
  large, it is capped by the window: the oldest sample kept is delivered.
- *Delay traces*: T(t) (kind ``trace``) interpolates linearly between knots (t_i, T_i) and
  holds the first before t_0 and the last after t_K; measured traces are read from a CSV of
  (t, delay) rows (:func:`read_trace`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleop_live.core.blocks import Layout
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import (
    GE_LOSS_BAD,
    GE_P,
    GE_R,
    JITTER_ALPHA,
    JITTER_DIST,
    LOSS,
    LOSS_MODEL,
    check,
    check_params,
    in_range,
    non_negative,
    param,
)
from teleop_live.core.random_stream import (
    BLOCK,
    DRAWS_PER_STEP,
    NORMALS_PER_STEP,
    RandomStream,
)
from teleop_live.maths.linalg import interp

DELAY_KINDS = ("constant", "sine", "random_walk", "trace")
"""The delay kinds of ``[channel]``, in the order the step's ``kind_m`` / ``kind_s`` slots
number them."""


@dataclass(frozen=True)
class DelaySpec:
    """A one-way delay T(t): constant, a bounded sinusoid, a bounded random walk or a trace."""

    kind: str = "constant"
    """'constant', 'sine', 'random_walk' or 'trace'."""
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
    file: str = ""
    """Trace: a CSV of (t, delay) rows, s (relative to the scenario file); or give the knots."""
    times: tuple[float, ...] = ()
    """Trace: the knots' times, s, increasing (read from ``file`` if it is given)."""
    delays: tuple[float, ...] = ()
    """Trace: the delay at each knot, s, >= 0."""

    def __post_init__(self) -> None:
        check(
            self.kind in DELAY_KINDS,
            "kind",
            f"must be {', '.join(DELAY_KINDS[:-1])} or {DELAY_KINDS[-1]}, got '{self.kind}'",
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
        if self.kind == "trace":
            check(len(self.times) > 0, "times", "a trace needs knots: give file or times")
            check(len(self.delays) == len(self.times), "delays", "must be one per time")
            for i, (t, T) in enumerate(zip(self.times, self.delays, strict=True)):
                check(math.isfinite(t), f"times[{i}]", f"must be finite, got {t}")
                check(math.isfinite(T) and T >= 0.0, f"delays[{i}]", f"must be >= 0, got {T}")
                if i > 0:
                    prev = self.times[i - 1]
                    check(t > prev, f"times[{i}]", f"must be above times[{i - 1}] = {prev}")
        else:
            check(not (self.times or self.delays or self.file), "kind", "must be 'trace' for knots")

    @property
    def max(self) -> float:
        """The largest delay this profile can give, s."""
        if self.kind == "trace":
            return max(self.delays)
        if self.kind == "sine":
            return self.value + self.amplitude
        if self.kind == "random_walk":
            return self.upper
        return self.value


def read_trace(path: Path, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The knots (times, delays) of a delay trace: a CSV of ``t, delay`` rows in seconds, t
    increasing, delays >= 0; a first row that is not two numbers is a header, blank lines and
    ``#`` comments are skipped. Raises ConfigError naming ``where``, the file and the line."""
    if not path.is_file():
        raise ConfigError(f"{where}: no such trace file: {path}")
    times: list[float] = []
    delays: list[float] = []
    header_allowed = True
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        cells = [c.strip() for c in text.split(",")]
        try:
            t, T = (float(c) for c in cells) if len(cells) == 2 else (math.nan, math.nan)
        except ValueError:
            t, T = math.nan, math.nan
        if not (math.isfinite(t) and math.isfinite(T)):
            if header_allowed and not times:
                header_allowed = False
                continue
            raise ConfigError(f"{where}: {path.name} line {number}: want 't, delay', got {line!r}")
        header_allowed = False
        if times and t <= times[-1]:
            raise ConfigError(
                f"{where}: {path.name} line {number}: t = {t} s does not increase (the row "
                f"before has {times[-1]} s)"
            )
        if T < 0.0:
            raise ConfigError(f"{where}: {path.name} line {number}: delay {T} s is negative")
        times.append(t)
        delays.append(T)
    if not times:
        raise ConfigError(f"{where}: {path.name} has no (t, delay) rows")
    return tuple(times), tuple(delays)


@dataclass(frozen=True)
class LinkModel:
    """The loss and jitter models of one direction (the ``[channel]`` keys of one suffix,
    ``_m`` or ``_s``, without it; see the module's docstring)."""

    loss_model: str = param("bernoulli", like=LOSS_MODEL)
    """'bernoulli' (independent losses of probability ``loss``) or 'gilbert_elliott'."""
    ge_p: float = param(0.01, like=GE_P)
    """Gilbert-Elliott: probability per step of going from the good state to the bad one."""
    ge_r: float = param(0.25, like=GE_R)
    """Gilbert-Elliott: probability per step of going back; bursts last 1/r steps on average."""
    ge_loss_good: float = param(0.0, like=LOSS)
    """Gilbert-Elliott: loss probability in the good state."""
    ge_loss_bad: float = param(1.0, like=GE_LOSS_BAD)
    """Gilbert-Elliott: loss probability in the bad state."""
    jitter_dist: str = param("uniform", like=JITTER_DIST)
    """The jitter's distribution: 'uniform', 'normal' (half-normal) or 'pareto' (Lomax)."""
    jitter_alpha: float = param(2.5, like=JITTER_ALPHA)
    """The Pareto jitter's shape alpha."""

    def __post_init__(self) -> None:
        check_params(self)

    @property
    def bursty(self) -> bool:
        """Whether the Gilbert-Elliott chain runs (and draws)."""
        return self.loss_model == "gilbert_elliott"

    def stationary_loss(self) -> float:
        """The mean loss rate of Gilbert-Elliott: pi_bad loss_bad + pi_good loss_good."""
        bad = self.ge_p / (self.ge_p + self.ge_r)
        return bad * self.ge_loss_bad + (1.0 - bad) * self.ge_loss_good


def draws_per_step(links: list[LinkModel] | tuple[LinkModel, ...],
                   jitter: list[float] | tuple[float, ...]) -> tuple[int, int]:  # fmt: skip
    """(uniforms, normals) a step of a channel with these models may take: besides the loss
    and jitter uniforms and the walk's normal of each direction, a Gilbert-Elliott step (one
    uniform) and a normal jitter (one normal instead of a uniform). Without them, the counts
    a channel always refilled at (so its draws stay the same)."""
    ge = sum(1 for link in links if link.bursty)
    normal = sum(1 for link, J in zip(links, jitter, strict=True)
                 if J > 0.0 and link.jitter_dist == "normal")  # fmt: skip
    return DRAWS_PER_STEP + ge, NORMALS_PER_STEP + normal


def jitter_extra(J: float, dist: str, alpha: float, stream: RandomStream) -> float:
    """The extra delay of a jitter J > 0 of distribution ``dist``: one draw (module docstring)."""
    if dist == "normal":
        return J * abs(stream.normal())
    u = stream.uniform()
    if dist == "pareto":
        return J * ((1.0 - u) ** (-1.0 / alpha) - 1.0)
    return J * u


def delay_at(spec: DelaySpec, t: float, walk: np.ndarray, walk_t: np.ndarray, d: int,
             normal, knots: tuple[np.ndarray, np.ndarray] | None = None) -> float:  # fmt: skip
    """T(t) of ``spec`` for direction ``d``; a random walk advances ``walk[d]`` (in place)
    from ``walk_t[d]`` to t with one draw of ``normal()``; a trace interpolates its ``knots``
    (arrays of its times and delays; made from ``spec`` if not given). Call with
    non-decreasing t."""
    if spec.kind == "constant":
        return spec.value
    if spec.kind == "sine":
        return spec.value + spec.amplitude * math.sin(2.0 * math.pi * spec.frequency * t)
    if spec.kind == "trace":
        times, values = knots if knots is not None else trace_knots(spec)
        return float(interp(t, times, values))
    step = t - walk_t[d]
    if step > 0.0:
        x = walk[d] + spec.step * math.sqrt(step) * normal()
        # Reflect at the bounds: the walk stays in [lower, upper].
        span = spec.upper - spec.lower
        x = (x - spec.lower) % (2.0 * span)
        walk[d] = spec.lower + (x if x <= span else 2.0 * span - x)
        walk_t[d] = t
    return float(walk[d])


def trace_knots(spec: DelaySpec) -> tuple[np.ndarray, np.ndarray]:
    """A trace's knots as arrays (times, delays), as the step reads them."""
    return np.asarray(spec.times, dtype=float), np.asarray(spec.delays, dtype=float)


#: The channel's state blocks: name -> shape, for n joints and a history of ``capacity``.
def state_blocks(n: int, capacity: int, payload: int = 0) -> list[tuple[str, tuple[int, ...]]]:
    """``payload``: floats a sample carries besides [q, q', q''] (the most a law may send)."""
    return [
        ("ring", (capacity, 2, 3 * n + payload)),  # samples [q, q', q'', payload] by step
        ("stamp", (capacity, 2)),  # one side of a split: the step the slot's data was taken at
        ("slewed", (2,)),  # T_k per direction (NaN before the first step)
        ("target", (2,)),  # T(t_k) per direction
        ("walk", (2,)),  # random-walk value per direction
        ("walk_t", (2,)),  # time of the walk's last step
        ("rand_u", (BLOCK,)),  # RandomStream blocks: uniforms
        ("rand_z", (BLOCK,)),  # and normals
    ]


INT_BLOCKS: list[tuple[str, tuple[int, ...]]] = [
    ("last", (2,)),  # last delivered step index per direction
    ("rand", (2,)),  # RandomStream indices
    ("newest", (2,)),  # one side of a split: the newest step received per direction
    ("ge_bad", (2,)),  # Gilbert-Elliott: 1 while a direction is in the bad state
]
NEVER = -(10**9)
"""``last`` before anything was delivered."""
RECEIVED = ("ok", "duplicate", "out_of_order", "stale", "early")
"""What :meth:`Channel.receive` does with a sample: stored, or why it was dropped."""


class Channel:
    """Two one-way links over one history of both arms' samples.

    Direction 0 carries the master to the slave (delay T_m), direction 1 the slave to the
    master (delay T_s). ``push`` stores step k's sample of both arms; ``deliver`` returns, for
    step k, the (q, q', q'') each side receives and the age of that sample.

    The running state lives in ``floats`` and ``ints`` (views of the simulation's state
    arrays, see :mod:`teleop_live.core.blocks`; a standalone channel allocates its own).

    ``side`` (0 or 1) makes it one side's channel in a split deployment (see the module's
    docstring): only the direction into ``side`` is delivered, the other arm's samples come
    in through :meth:`receive`; ``lead`` is the extra history kept for a sender ahead, steps.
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
        floats: dict[str, np.ndarray] | None = None,
        ints: dict[str, np.ndarray] | None = None,
        side: int | None = None,
        lead: int = 0,
        links: tuple[LinkModel, LinkModel] = (LinkModel(), LinkModel()),
        payload: int = 0,
    ) -> None:
        self.n, self.dt = n, dt
        self.width = 3 * n + payload
        """Floats of one sample in the ring: [q, q', q''] and room for ``payload`` more (a
        law's payload: :meth:`teleop_live.controllers.base.Controller.payload`)."""
        self.max_delay = max_delay
        self.side = side
        self.lead = lead if side is not None else 0
        self.window = capacity(max_delay, dt)
        """Steps of history the delays may reach back (the capacity without the lead)."""
        self.capacity = self.window + self.lead
        if floats is None or ints is None:
            f, i = Layout(state_blocks(n, self.capacity, payload)), Layout(INT_BLOCKS)
            floats, ints = f.views(np.zeros(f.size)), i.views(np.zeros(i.size, np.int64))
        self.ring = floats["ring"]
        self.stamp = floats["stamp"]
        """Step index of the data in each ring slot, per sender (side mode only)."""
        self.newest = ints["newest"]
        """The newest step received per direction (side mode; -1: only the rest so far)."""
        self.slewed = floats["slewed"]
        """T_k per direction: the delay being delivered, s (NaN before the first step)."""
        self.target = floats["target"]
        """T(t_k) per direction: the configured delay it slews towards, s."""
        self.walk, self.walk_t = floats["walk"], floats["walk_t"]
        self.last = ints["last"]
        self.stream = RandomStream(seed, floats["rand_u"], floats["rand_z"], ints["rand"])
        self.q0 = np.asarray(q0, dtype=float).reshape(2, n)  # (2, n) initial positions
        self.rest = np.zeros((2, self.width))
        self.rest[:, :n] = self.q0
        self.specs = [delays[0], delays[1]]
        """The delay profile of each direction (T_m, T_s)."""
        self.jitter = list(jitter)
        self.loss = list(loss)
        self.max_rate = list(max_rate)
        """Largest |dT/dt| of the delay each direction delivers (0: follow at once)."""
        self.links = list(links)
        """The loss and jitter models of each direction (:class:`LinkModel`)."""
        self.ge_bad = ints["ge_bad"]
        """Gilbert-Elliott: 1 while a direction is in the bad state."""
        self._knots = [trace_knots(s) if s.kind == "trace" else None for s in self.specs]
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.last[:] = NEVER
        self.newest[:] = -1  # history before t = 0 is the rest, as if received
        self.stamp[:] = -1.0
        self.slewed[:] = np.nan
        self.target[:] = 0.0
        self.ge_bad[:] = 0  # the good state
        for d, spec in enumerate(self.specs):
            self.walk[d] = spec.value
            self.walk_t[d] = 0.0

    def set_delay(self, direction: int, spec: DelaySpec, t: float = 0.0) -> None:
        """A new delay profile from time t; the delivered delay slews to it from where it is."""
        self.specs[direction] = spec
        self._knots[direction] = trace_knots(spec) if spec.kind == "trace" else None
        self.walk[direction] = spec.value
        self.walk_t[direction] = t

    def set_link(self, direction: int, **changes: object) -> None:
        """Change fields of a direction's :class:`LinkModel` (validated); its Gilbert-Elliott
        state carries on."""
        self.links[direction] = dataclasses.replace(self.links[direction], **changes)

    def draws_per_step(self) -> tuple[int, int]:
        """(uniforms, normals) one step may take (:func:`draws_per_step`): what the random
        blocks are refilled to hold, by both paths."""
        return draws_per_step(self.links, self.jitter)

    def _slew(self, direction: int, T: float) -> float:
        self.target[direction] = T
        prev = float(self.slewed[direction])
        rate = self.max_rate[direction]
        if math.isnan(prev) or rate <= 0.0:
            self.slewed[direction] = T
            return T
        limit = rate * self.dt
        T = prev + min(max(T - prev, -limit), limit)
        self.slewed[direction] = T
        return T

    def push(
        self, k: int, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
        payload: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Store step k's sample of both arms ((2, n) each, and a law's (2, m) payload);
        in side mode only the own arm's."""
        row = self.ring[k % self.capacity]
        n = self.n
        if self.side is not None:
            row = row[self.side : self.side + 1]
            q, dq, ddq = (x[self.side : self.side + 1] for x in (q, dq, ddq))
            if payload is not None:
                payload = payload[self.side : self.side + 1]
        row[:, :n] = q
        row[:, n : 2 * n] = dq
        row[:, 2 * n : 3 * n] = ddq
        if payload is not None:
            row[:, 3 * n : 3 * n + payload.shape[1]] = payload

    def receive(self, direction: int, j: int, k: int, sample: np.ndarray) -> str:
        """Side mode: store the other arm's sample [q, q', q'', payload] of step ``j``, arrived
        while the receiver's next step is ``k``. Returns "ok", or why it was dropped:
        "duplicate" (j was received already), "out_of_order" (a newer one was), "stale"
        (older than the history kept) or "early" (more than ``lead`` steps ahead of k)."""
        newest = int(self.newest[direction])
        if j <= newest:
            return "duplicate" if j == newest else "out_of_order"
        if j < k - self.window + 1:
            return "stale"
        if j > k + self.lead:
            return "early"
        cap, sender = self.capacity, direction
        first = max(newest + 1, j - cap + 1)
        if first < j:  # a gap: hold the newest sample (with its stamp) over it
            if newest >= 0:
                held, when = self.ring[newest % cap, sender].copy(), float(newest)
            else:
                held, when = self.rest[sender], -1.0
            slots = np.arange(first, j) % cap
            self.ring[slots, sender] = held
            self.stamp[slots, sender] = when
        self.ring[j % cap, sender, : sample.shape[-1]] = sample
        self.stamp[j % cap, sender] = float(j)
        self.newest[direction] = j
        return "ok"

    def receive_rows(self, direction: int, j0: int, k: int, rows: np.ndarray) -> int:
        """Side mode: :meth:`receive` of ``rows[i]`` as step ``j0 + i``, in order, with the
        same result; the usual case (the steps right after the newest, all kept, no wrap of
        the ring) is stored in one slice. Returns how many were stored; any other outcome
        is left to the row-by-row path, whose reasons the caller then needs: so this
        returns -1 without storing anything unless the fast case applies."""
        count = rows.shape[0]
        newest, cap = int(self.newest[direction]), self.capacity
        last = j0 + count - 1
        start = j0 % cap
        if (
            j0 != newest + 1
            or j0 < k - self.window + 1
            or last > k + self.lead
            or start + count > cap
        ):
            return -1
        self.ring[start : start + count, direction, : rows.shape[1]] = rows
        stamp = self.stamp
        for i in range(count):  # a few steps: cheaper than numpy's arange and assignment
            stamp[start + i, direction] = j0 + i
        self.newest[direction] = last
        return count

    def deliver(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """What each side receives at step k: ((2, width) other-side samples [q, q', q'',
        payload], (2,) ages in s).

        Row 0 is what the master receives (the slave's sample, direction 1), row 1 what the
        slave receives (the master's sample, direction 0). In side mode the other side's row
        is the own arm's rest and its age 0 (nothing is delivered there).
        """
        self.stream.refill_if_low(*self.draws_per_step())
        out = np.empty((2, self.width))
        ages = np.empty(2)
        for direction, receiver in ((0, 1), (1, 0)):
            sender = 1 - receiver
            if self.side is not None and receiver != self.side:
                out[receiver] = self.rest[sender]
                ages[receiver] = 0.0
                continue
            j = self._index(direction, k, t)
            out[receiver] = self.ring[j % self.capacity, sender] if j >= 0 else self.rest[sender]
            if self.side is not None and j >= 0:
                ages[receiver] = (k - self.stamp[j % self.capacity, sender]) * self.dt
            else:
                ages[receiver] = (k - j) * self.dt
        return out, ages

    def _index(self, direction: int, k: int, t: float) -> int:
        stream = self.stream
        spec = self.specs[direction]
        T_cfg = delay_at(
            spec, t, self.walk, self.walk_t, direction, stream.normal, self._knots[direction]
        )
        T = self._slew(direction, min(max(T_cfg, 0.0), self.max_delay))
        # The sample the delay names; a tolerance keeps exact multiples exact.
        nominal = min(k - 1, math.floor((t - T) / self.dt + 1e-9))
        nominal = max(nominal, k - self.window + 1)
        last = int(self.last[direction])
        link = self.links[direction]
        loss = self.loss[direction]
        if link.bursty:  # Gilbert-Elliott: step the chain, then lose with its state's loss
            u = stream.uniform()
            bad = int(self.ge_bad[direction])
            bad = int(u >= link.ge_r) if bad else int(u < link.ge_p)
            self.ge_bad[direction] = bad
            loss = link.ge_loss_bad if bad else link.ge_loss_good
        if loss > 0.0 and stream.uniform() < loss:
            j = min(last, nominal) if last > NEVER else nominal
        else:
            cand = nominal
            J = self.jitter[direction]
            if J > 0.0:
                extra = jitter_extra(J, link.jitter_dist, link.jitter_alpha, stream)
                cand = min(nominal, math.floor((t - T - extra) / self.dt + 1e-9))
            j = min(max(cand, last), nominal)
        j = max(j, k - self.window + 1)
        if self.side is not None:
            j = min(j, int(self.newest[direction]))  # what has not arrived is not delivered
        self.last[direction] = j
        return j


def payload_room(n: int) -> int:
    """Floats of a law's payload a sample has room for by default, for n joints: 4 n + 8, as
    much as the shipped laws send (a scenario's own law may ask for more)."""
    return 4 * n + 8


def capacity(max_delay: float, dt: float) -> int:
    """Steps of history a channel keeps for delays up to ``max_delay``."""
    return int(math.ceil(max_delay / dt)) + 4
