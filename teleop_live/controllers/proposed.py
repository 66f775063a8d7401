"""The proposed controller (16)-(20): BLF-based NFTSM with an adaptive RBF network.

    tau  = M_o q''_other(t - T) + C_o q' + G_o + tau1 + tau2                    (16)
    tau1 = M_o [ -k * ( s (xi^T xi') / D + lambda'(xi) xi' + K1 s
                        + K2 sig(s)^rho / D^((rho - 1)/2) ) - r ]              (17)-(18)
    r    = -2 k' e' / k - k'' e / k + 2 k'^2 e / k^2
    w    = M_o^-1 (s / k) / D
    tau2 = -W_hat^T phi(X) - (psi_hat / (2 delta1)) w                          (19)

with D = 1 - xi^T xi and the adaptation (20) in :mod:`teleop_live.maths.rbf`. With this torque the
derivative of V1 = 1/2 s^T s / D is -s^T K1 s / D - s^T K2 sig(s)^rho / D^((rho+1)/2) plus the
NN terms (checked in tests/test_controllers.py).

D can reach 0 in discrete time although the continuous law forbids it. Two forms:

- the paper's (``safe=False``, recovery "none"): the law never divides by D <= D_MIN; it
  clamps, and counts each clamped step in ``barrier_clamps``. This is (16) as written, kept
  bit for bit for the reproduction; one clamped step is enough to destabilise it;
- the discrete-time-safe form (``safe=True``): D_eff = max(D, barrier_floor(...)) and the
  robust coefficient is capped (:mod:`teleop_live.maths.barrier`), so no gain times dt ever leaves
  the sampled loop's stability region. It equals (16) bit for bit while D is above the
  floor; each step below it is counted in ``barrier_clamps``.

In both forms the adaptive constants can follow the arm's inertia (``inertia_ref``).

The practice options of :class:`SlidingGains` (``hold``, ``ff_gain``, ``net_accel``,
``ref_lag``; each off, at its ``paper`` value, in the paper presets) are the remedies of
docs/findings.md, "The law in practice". ``ref_lag`` changes what the errors compare, so the
loop applies it to the delivered sample before (7) (:meth:`NetworkLaw.reference_lag`,
teleop_live/engine/kernel/step.py ``_lag``): the law then sees the lagged reference as its
``q_d``, ``dq_d``, ``ddq_d``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from teleop_live.controllers.base import Controller, Kernel
from teleop_live.core.jit import JIT
from teleop_live.core.params import check_params, param
from teleop_live.maths.barrier import (
    A_MAX,
    C_POSITION,
    C_VELOCITY,
    D_TINY,
    barrier_floor,
    robust_coefficient,
    velocity_gain,
)  # fmt: skip
from teleop_live.maths.linalg import inverse_norm, solve
from teleop_live.maths.rbf import adapt, features, output, rbf_centres
from teleop_live.maths.reaching import Holding, hold_gains
from teleop_live.maths.surface import sig, surface

D_MIN = 1e-3
"""The barrier margin D is never taken below this (a clamp, counted)."""

REF_LAG_PRACTICE = 0.1
"""The practice reference lag (SlidingGains.ref_lag), s: a swing at the sandbox's round trip
(0.4 s) shrinks by 0.29 per round trip."""

HOLD_PRACTICE = 0.2
"""The practice form's hand (SlidingGains.hold), N m per joint: a firm twist of a master's
joint by hand."""

FF_PRACTICE = 0.5
"""The practice share c (SlidingGains.ff_gain) of the arm presets, whose arms have friction: a
burst shrinks by at least (0.5 g)^2 per round trip, 0.25 with an exact model and 0.44 on an
arm 25 % lighter than its model, where (16) as written keeps it for good. Not the default: on a
frictionless model (a URDF alone) the arms' common swing grows below c = 1, docs/findings.md."""


@dataclass(frozen=True)
class SlidingGains:
    """Gains of the NFTSM laws (16) and (38). Defaults are CHOSEN (the paper's Table I is lost)."""

    a1: float = param(2.0, gt=0.0, unit="1/s")
    """alpha_1 of the surface (12), 1/s."""
    a2: float = param(2.0, gt=0.0, unit="1/s")
    """alpha_2 of the surface (12), 1/s."""
    g1: float = param(1.5, gt=1.0, le=10.0)
    """gamma_1 of (12), > 1."""
    g2: float = param(0.6, gt=0.0, lt=1.0)
    """gamma_2 of (12), in (0, 1)."""
    mu: float = param(0.05, gt=0.0, lt=1.0)
    """Switching threshold of beta (13), > 0 (dimensionless: xi units)."""
    K1: float = param(100.0, gt=0.0, unit="1/s")
    """Linear reaching gain K1 (diagonal K1 I), 1/s."""
    K2: float = param(2.0, gt=0.0, unit="1/s^(2-rho)")
    """Terminal reaching gain K2 (diagonal K2 I), 1/s^(2-rho)."""
    rho: float = param(0.6, gt=0.0, lt=1.0)
    """Terminal reaching exponent, in (0, 1)."""
    neurons: int = param(7, ge=1, le=1000)
    """Number N of RBF neurons per side."""
    q_range: float = param(1.5, gt=0.0, unit="rad")
    """RBF centres span +-q_range on each joint position, rad."""
    dq_range: float = param(2.0, gt=0.0, unit="rad/s")
    """RBF centres span +-dq_range on each joint velocity, rad/s."""
    ddq_range: float = param(5.0, gt=0.0, unit="rad/s^2")
    """RBF centres span +-ddq_range on each joint acceleration, rad/s^2."""
    width: float = param(1.0, gt=0.0)
    """RBF width b as a fraction of each input's range (b_j = width * range_j)."""
    Gamma: float = param(0.001, gt=0.0)
    """NN learning rate Gamma of (20)."""
    Pi: float = param(0.001, gt=0.0)
    """Adaptation rate Pi of psi_hat in (20)."""
    delta1: float = param(5000.0, gt=0.0)
    """delta_1 of (19)-(20): larger keeps the robust gain psi_hat/(2 delta1) in range at 1 kHz."""
    delta2: float = param(0.1, gt=0.0, unit="1/s")
    """sigma-modification delta_2 of the NN weights (20), 1/s."""
    delta3: float = param(0.1, gt=0.0, unit="1/s")
    """sigma-modification delta_3 of psi_hat (20), 1/s."""
    hold: float = param(HOLD_PRACTICE, ge=0.0, unit="N m", paper=0.0)
    """The hand torque per joint the barrier law's reaching gains are sized to hold inside the
    envelope (0: K1, a1 and a2 as given, the paper presets). Where the given gains cannot hold
    it on the arm, K1 is raised and a1, a2 scaled together to the smallest choice that does
    (:mod:`teleop_live.maths.reaching`, (H1)-(H2)); (38) takes the given gains. Per joint, N m."""
    ff_gain: float = param(1.0, ge=0.0, le=1.0, paper=1.0, practice=FF_PRACTICE)
    """c, the share of the other side's delayed acceleration that (16) and (38) feed forward,
    M_o c q''_other(t - T): 1 is the law as written (the paper presets). The feed-forward
    closes a loop through both delays whose round-trip gain is (c g)^2, g the actual arm's
    response to the nominal one's torque (about 1 when the model is right): at c = 1 every
    burst of acceleration (a start, a release) circulates between the arms for good (the
    SO-101's start saturated its servos every 200 ms), and it carries to the other arm any
    step-by-step alternation (see net_accel); below 1 a burst shrinks by (c g)^2 each round
    trip and the differential error takes the rest, (1 - c) q''_other, as a disturbance.
    Below 1 the delays come back into the error's dynamics, which then need the arm's own
    damping: on arms with friction (the so101 and ur5_600ms presets, which set 0.5) it holds;
    on a frictionless model it lets the arms' common swing grow, so the default stays 1
    (docs/findings.md, "The law in practice")."""
    net_accel: float = param(0.0, ge=0.0, le=1.0, paper=1.0)
    """The share of the arm's own sampled acceleration in the network's input,
    X = [q, q', a q''] of (4): 1 is (4) as written (the paper presets), 0 (the practice form,
    the default) leaves the acceleration out. In (4) the network reads q'', which the torque
    it outputs produces, so the law is implicit in continuous time; the sampled loop reads the
    q'' of the step before, so tau_k = f(tau_(k-1)) with the slope -a W_hat^T dphi/dq'' M^-1.
    As W_hat adapts that slope grows, and where it is negative the torque alternates step by
    step: on the sandbox the step-to-step change of tau flipped sign 336 and 437 times a second
    at a = 1 and 16 and 18 at a = 0 (60 s). At 0 the network approximates the uncertainty
    from (q, q'); the part of it in q'' (the inertia's error times q'') is left to the robust
    term, like the approximation error epsilon of (3) (see docs/findings.md,
    "The law in practice")."""
    ref_lag: float = param(REF_LAG_PRACTICE, ge=0.0, le=2.0, unit="s", paper=0.0)
    """beta, the reference lag: each side tracks r, with beta r' + r = q_other(t - T), instead
    of q_other(t - T) itself (0: (16) and (38) as written, the paper presets). The errors of
    (7) vanish on every motion of period T_m + T_s with the arms swinging in turn, so the law
    as written holds whatever such swing a start or a released push leaves, against the arms'
    damping; with the lag the arms' motion at zero error obeys (beta s + 1)^2 = exp(-s T),
    whose roots but s = 0 all lie in the left half plane, so the swing dies (by
    1/(1 + (beta w)^2) per round trip at frequency w) and the arms come to rest together. The
    error e = q - r still converges in finite time; q - q_other(t - T) = e - beta r' then
    lags by beta times the other arm's speed (teleop_live/engine/kernel/step.py, _lag;
    docs/findings.md, "The law in practice"), s."""
    inertia_ref: float = param(0.0094, ge=0.0, unit="kg m^2")
    """Inertia at which Gamma and delta1 are given (0: use them as they are): on an arm whose
    nominal M_o at the initial pose has smallest eigenvalue m the law uses Gamma
    (m/inertia_ref)^2 and delta1 (inertia_ref/m)^2, so the network and the robust term act
    alike on light and heavy arms; the default is m of the paper's 2-DOF arm, kg m^2."""

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above

    def adaptive_constants(self, inertia: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Gamma and delta1 per side, (2,) each, scaled to the arms' inertia (see inertia_ref).

        ``inertia`` is the smallest eigenvalue of each arm's nominal M_o at its initial pose.
        The scaling follows from the law's units: with M = m M_bar, w = M_o^-1 (s/k)/D scales
        as 1/m, and the closed loop is unchanged if Gamma ~ m^2 and delta1 ~ 1/m^2 (W_hat and
        the robust torque then scale as m, like every other torque of (16); psi_hat, Pi,
        delta2 and delta3 are unchanged).
        """
        gamma = np.full(2, self.Gamma)
        delta1 = np.full(2, self.delta1)
        if self.inertia_ref > 0.0 and inertia is not None:
            ratio = np.asarray(inertia, dtype=float) / self.inertia_ref
            gamma = gamma * ratio * ratio
            delta1 = delta1 / (ratio * ratio)
        return gamma, delta1


# --- the packed parameters p of one side (NetworkLaw.params) -------------------------------
A1, A2, G1, G2, MU, K1, K2, RHO, PI, DELTA2, DELTA3 = range(11)
SAFE, C_VEL, C_POS, DTINY, AMAX, DMIN, GAMMA, DELTA1, NEURONS, FF, NET_ACCEL = range(11, 22)
HEAD = 22
"""p = [the 22 scalars above, 1/(2 b^2) (3n), the centres (N, 3n) row by row]."""


@njit(**JIT)
def _scratch(work, n, N):
    """One side's scratch: s, lambda', v, w, tmp, col, unit (n each), X (3n), phi (N), and an
    (n, n) work matrix."""
    X = work[7 * n : 10 * n]
    phi = work[10 * n : 10 * n + N]
    mat = work[10 * n + N : 10 * n + N + n * n].reshape((n, n))
    return (
        work[0:n], work[n : 2 * n], work[2 * n : 3 * n], work[3 * n : 4 * n],
        work[4 * n : 5 * n], work[5 * n : 6 * n], work[6 * n : 7 * n], X, phi, mat,
    )  # fmt: skip


@njit(**JIT)
def network_step(dt, q, dq, ddq, ddq_d, M, h, p, z, work, v, w, coef, hold, tau):
    """tau = M_o (c q''_d + v) + h - W_hat^T phi(X) - coef w ((16) with (19), or (38)), then
    one explicit-Euler step of (20); psi_hat is held (not grown) while ``hold`` (the safe form
    capped the robust gain). c = p[FF] (SlidingGains.ff_gain); at c = 1 the arithmetic is
    (16)'s as written, bit for bit."""
    n = q.size
    N = int(p[NEURONS])
    inv = p[HEAD : HEAD + 3 * n]
    centres = p[HEAD + 3 * n : HEAD + 3 * n + N * 3 * n].reshape((N, 3 * n))
    X = work[7 * n : 10 * n]
    phi = work[10 * n : 10 * n + N]
    a = p[NET_ACCEL]  # SlidingGains.net_accel: at 1, (4) as written, bit for bit
    for j in range(n):  # X = [q, q', a q''_sent] (4)
        X[j] = q[j]
        X[n + j] = dq[j]
        X[2 * n + j] = ddq[j] if a == 1.0 else a * ddq[j]
    features(X, centres, inv, phi)  # (4)
    W = z[: N * n].reshape((N, n))
    c = p[FF]
    for i in range(n):
        acc = 0.0
        if c == 1.0:
            for j in range(n):
                acc += M[i, j] * (ddq_d[j] + v[j])
        else:
            for j in range(n):
                acc += M[i, j] * (c * ddq_d[j] + v[j])
        tau[i] = acc + h[i] + (-output(W, phi, i) - coef * w[i])
    before = z[N * n]
    after = adapt(W, before, phi, w, dt, p[GAMMA], p[PI], p[DELTA1], p[DELTA2], p[DELTA3])
    z[N * n] = before if hold and after > before else after


@njit(**JIT)
def proposed_floor(dt, xi, dxi, p, work):
    """The smallest D the sampled loop integrates (16) at, one side
    (:mod:`teleop_live.maths.barrier`)."""
    n = xi.size
    s, dl = work[0:n], work[n : 2 * n]
    surface(xi, dxi, p[A1], p[A2], p[G1], p[G2], p[MU], s, dl)  # (12)
    return barrier_floor(xi, dxi, s, dl, p[K1], dt, p[C_VEL], p[C_POS], p[DTINY])


@njit(**JIT)
def proposed_torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
                    M, h, p, z, c, work, tau):  # fmt: skip
    """(16)-(20) for one side, in the paper's form or the discrete-time-safe one."""
    n = q.size
    N = int(p[NEURONS])
    s, dl, v, w, tmp, col, unit, _, _, mat = _scratch(work, n, N)
    surface(xi, dxi, p[A1], p[A2], p[G1], p[G2], p[MU], s, dl)  # (12) on xi
    Kr1, Kr2, rho = p[K1], p[K2], p[RHO]
    coef = z[N * n] / (2.0 * p[DELTA1])  # psi_hat / (2 delta1) of (19)
    hold = False
    acc = 0.0
    for j in range(n):
        acc += xi[j] * xi[j]
    D = 1.0 - acc  # the barrier margin of the BLF
    if p[SAFE] != 0.0:
        floor = barrier_floor(xi, dxi, s, dl, Kr1, dt, p[C_VEL], p[C_POS], p[DTINY])
        if D < floor:
            c[0] += 1
        D = max(D, floor)
        inv_m = inverse_norm(M, mat, col, unit)  # >= lambda_max(M_o^-1)
        k_min = k[0]
        for j in range(n):
            k_min = min(k_min, k[j])
        used = velocity_gain(xi, dxi, s, dl, Kr1, D)
        capped = robust_coefficient(coef, D, k_min, inv_m, dt, used, p[AMAX])
        hold = capped < coef
        if hold:
            c[1] += 1
        coef = capped
    else:
        if D <= p[DMIN]:
            c[0] += 1
        D = max(D, p[DMIN])
    for j in range(n):
        tmp[j] = s[j] / k[j]
    solve(M, tmp, w, mat)
    for j in range(n):
        w[j] = w[j] / D  # w = M_o^-1 (s / k) / D
    xi_dxi = 0.0
    for j in range(n):
        xi_dxi += xi[j] * dxi[j]
    Dp = D ** ((rho - 1.0) / 2.0)
    for j in range(n):  # v of tau1 = M_o v (17)-(18)
        kj = k[j]
        r = (-2.0 * dk[j] * de[j] - ddk[j] * e[j]) / kj + 2.0 * dk[j] * dk[j] * e[j] / (kj * kj)
        inner = s[j] * xi_dxi / D + dl[j] * dxi[j] + Kr1 * s[j] + Kr2 * sig(s[j], rho) / Dp
        v[j] = -kj * inner - r
    network_step(dt, q, dq, ddq, ddq_d, M, h, p, z, work, v, w, coef, hold, tau)


class NetworkLaw(Controller):
    """What (16) and (38) share: the sliding gains and the adaptive RBF network of (3)-(4),
    (19)-(20). The state of a side is W_hat (N, n) then psi_hat."""

    Gains: ClassVar[type] = SlidingGains
    needs: ClassVar[frozenset[str]] = frozenset({"M", "h"})

    def __init__(
        self,
        gains: SlidingGains,
        n: int,
        dt: float,
        *,
        safe: bool = False,
        inertia: np.ndarray | None = None,
    ) -> None:
        self._centres(gains, n)
        super().__init__(gains, n, dt, safe=safe, inertia=inertia)

    def _centres(self, gains: SlidingGains, n: int) -> None:
        self.centres = rbf_centres(n, gains.neurons, gains.q_range, gains.dq_range, gains.ddq_range)
        spread = gains.width * np.abs(self.centres[-1])  # (3n,) widths b_j
        self.inv_two_b2 = 1.0 / (2.0 * spread * spread)

    def holding(self) -> Holding | None:
        """What the reaching gains hold on the arm (:mod:`teleop_live.maths.reaching`), for a
        barrier law with ``hold`` > 0 inside a simulation; None otherwise."""
        g: SlidingGains = self.gains
        ctx = self.context
        if not self.uses_barrier or g.hold <= 0.0 or ctx is None:
            return None
        key = (g, self.dt)  # with the context itself: a new one (a live change) recomputes
        if getattr(self, "_holding_ctx", None) is not ctx or self._holding_key != key:
            self._holding = hold_gains(g, g.hold, ctx.mass, float(ctx.k_inf.min()), self.dt,
                                       ctx.torque_limit)  # fmt: skip
            self._holding_ctx, self._holding_key = ctx, key
        return self._holding

    def reference_lag(self) -> float:
        return float(self.gains.ref_lag)

    def note(self) -> str | None:
        held = self.holding()
        return None if held is None else held.note(self.gains.hold)

    def params(self) -> np.ndarray:
        g: SlidingGains = self.gains
        self._centres(g, self.n)
        gamma, delta1 = g.adaptive_constants(self.inertia)
        a1, a2, K1 = g.a1, g.a2, g.K1
        held = self.holding()
        if held is not None:
            a1, a2, K1 = held.a1, held.a2, held.K1
        head = [a1, a2, g.g1, g.g2, g.mu, K1, g.K2, g.rho, g.Pi, g.delta2, g.delta3,
                float(self.safe), C_VELOCITY, C_POSITION, D_TINY, A_MAX, D_MIN]  # fmt: skip
        rows = [
            np.concatenate(([*head, gamma[s], delta1[s], g.neurons, g.ff_gain, g.net_accel],
                            self.inv_two_b2,
                            self.centres.ravel()))
            for s in range(2)
        ]  # fmt: skip
        return np.stack(rows)

    def state_size(self) -> int:
        return self.gains.neurons * self.n + 1

    def work_size(self) -> int:
        n = self.n
        return 10 * n + self.gains.neurons + n * n

    @property
    def W(self) -> np.ndarray:
        """W_hat of both sides, (2, N, n) (a view of the state)."""
        N, n = self.gains.neurons, self.n
        return self.z[:, : N * n].reshape(2, N, n)

    @property
    def psi(self) -> np.ndarray:
        """psi_hat of both sides, (2,) (a view of the state)."""
        return self.z[:, self.gains.neurons * self.n]

    def state(self) -> dict[str, np.ndarray]:
        return {"W_hat": self.W.copy(), "psi_hat": self.psi.copy()}


class ProposedController(NetworkLaw):
    """BLF-NFTSM with an adaptive RBF network, (16)-(20)."""

    name: ClassVar[str] = "proposed"
    equation: ClassVar[str] = "(16)-(20)"
    uses_barrier: ClassVar[bool] = True
    kernel: ClassVar[Kernel] = Kernel(proposed_torque, proposed_floor)
