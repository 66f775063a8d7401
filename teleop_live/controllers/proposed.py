"""The proposed controller (16)-(20): BLF-based NFTSM with an adaptive RBF network.

    tau  = M_o q''_other(t - T) + C_o q' + G_o + tau1 + tau2                    (16)
    tau1 = M_o [ -k * ( s (xi^T xi') / D + lambda'(xi) xi' + K1 s
                        + K2 sig(s)^rho / D^((rho - 1)/2) ) - r ]              (17)-(18)
    r    = -2 k' e' / k - k'' e / k + 2 k'^2 e / k^2
    w    = M_o^-1 (s / k) / D
    tau2 = -W_hat^T phi(X) - (psi_hat / (2 delta1)) w                          (19)

with D = 1 - xi^T xi and the adaptation (20) in :mod:`teleop_live.rbf`. With this torque the
derivative of V1 = 1/2 s^T s / D is -s^T K1 s / D - s^T K2 sig(s)^rho / D^((rho+1)/2) plus the
NN terms (checked in tests/test_controllers.py).

D can reach 0 in discrete time although the continuous law forbids it. Two forms:

- the paper's (``safe=False``, recovery "none"): the law never divides by D <= D_MIN; it
  clamps, and counts each clamped step in ``barrier_clamps``. This is (16) as written, kept
  bit for bit for the reproduction; one clamped step is enough to destabilise it;
- the discrete-time-safe form (``safe=True``): D_eff = max(D, barrier_floor(...)) and the
  robust coefficient is capped (:mod:`teleop_live.barrier`), so no gain times dt ever leaves
  the sampled loop's stability region. It equals (16) bit for bit while D is above the
  floor; each step below it is counted in ``barrier_clamps``.

In both forms the adaptive constants can follow the arm's inertia (``inertia_ref``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleop_live.barrier import barrier_floor, robust_coefficient, velocity_gain
from teleop_live.controllers.base import ControlInput, Controller
from teleop_live.numerics import inverse_norm, matvec, power, rowdot, solve_sides
from teleop_live.params import check_params, param
from teleop_live.rbf import adapt, rbf_centres, rbf_features
from teleop_live.surface import dlam, lam, sig

D_MIN = 1e-3
"""The barrier margin D is never taken below this (a clamp, counted)."""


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


class AdaptiveNN:
    """The RBF network state of both sides: W_hat (2, N, n) and psi_hat (2,).

    ``gamma`` and ``delta1`` are per side ((2,), from :meth:`SlidingGains.adaptive_constants`).
    """

    def __init__(self, gains: SlidingGains, n: int, inertia: np.ndarray | None = None) -> None:
        self.centres = rbf_centres(n, gains.neurons, gains.q_range, gains.dq_range, gains.ddq_range)
        spread = gains.width * np.abs(self.centres[-1])  # (3n,) widths b_j
        self.inv_two_b2 = 1.0 / (2.0 * spread * spread)
        self.W = np.zeros((2, gains.neurons, n))
        self.psi = np.zeros(2)
        self.phi = np.zeros((2, gains.neurons))
        self.inertia = inertia
        self.set_gains(gains)

    def bind(self, W_block: np.ndarray, psi: np.ndarray) -> None:
        """Keep W_hat in the first 2 N n values of ``W_block`` and psi_hat in ``psi``."""
        N, n = self.W.shape[1], self.W.shape[2]
        self.W = W_block[: 2 * N * n].reshape(2, N, n)
        self.psi = psi
        self.reset()

    def set_gains(self, gains: SlidingGains) -> None:
        """New rates and constants (same network size); the learned state is kept."""
        self.g = gains
        self.gamma, self.delta1 = gains.adaptive_constants(self.inertia)

    def reset(self) -> None:
        self.W[:] = 0.0
        self.psi[:] = 0.0

    def features(self, inp: ControlInput) -> np.ndarray:
        """phi(X), X = [q, q', q''] of the own side (q'' from the previous step), (2, N)."""
        X = np.concatenate((inp.q, inp.dq, inp.ddq), axis=1)
        self.phi = rbf_features(X, self.centres, self.inv_two_b2)
        return self.phi

    def robust_coefficient(self) -> np.ndarray:
        """psi_hat / (2 delta1) of (19), (2,)."""
        return self.psi / (2.0 * self.delta1)

    def torque(self, phi: np.ndarray, w: np.ndarray, coef: np.ndarray | None = None) -> np.ndarray:
        """tau2 of (19): -W_hat^T phi - psi_hat / (2 delta1) w, (2, n).

        ``coef`` replaces psi_hat / (2 delta1) (the safe law's capped value).
        """
        c = self.robust_coefficient() if coef is None else coef
        nn = np.zeros(w.shape)
        for i in range(phi.shape[1]):  # W_hat^T phi, neuron by neuron
            nn = nn + self.W[:, i, :] * phi[:, i, None]
        return -nn - c[:, None] * w

    def adapt(
        self, phi: np.ndarray, w: np.ndarray, dt: float, hold: np.ndarray | None = None
    ) -> None:
        """One step of (20). ``hold`` (2,): sides whose robust gain is capped; their psi_hat
        may decrease but not grow (anti-windup: the cap would hide the growth, and psi_hat
        decays only at the rate Pi delta3, hours at the defaults)."""
        g = self.g
        before = self.psi.copy() if hold is not None and hold.any() else None
        adapt(
            self.W, self.psi, phi, w, dt, self.gamma[:, None, None], g.Pi, self.delta1,
            g.delta2, g.delta3,
        )  # fmt: skip
        if before is not None:
            assert hold is not None
            grew = hold & (self.psi > before)
            self.psi[grew] = before[grew]


def proposed_tau1_direction(
    s: np.ndarray,
    xi: np.ndarray,
    dxi: np.ndarray,
    dl: np.ndarray,
    D: np.ndarray,
    k: np.ndarray,
    dk: np.ndarray,
    ddk: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
    K1: float,
    K2: float,
    rho: float,
) -> np.ndarray:
    """v of tau1 = M_o v (17)-(18): the commanded e'' correction, (2, n). D is (2,)."""
    Dc = D[:, None]
    xi_dxi = rowdot(xi, dxi)[:, None]
    r = (-2.0 * dk * de - ddk * e) / k + 2.0 * dk * dk * e / (k * k)
    return (
        -k * (s * xi_dxi / Dc + dl * dxi + K1 * s + K2 * sig(s, rho) / power(Dc, (rho - 1.0) / 2.0))
        - r
    )


class NetworkLaw(Controller):
    """What (16) and (38) share: the adaptive RBF network of (3)-(4), (19)-(20), both sides."""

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
        self.nn = AdaptiveNN(gains, n, inertia)
        super().__init__(gains, n, dt, safe=safe, inertia=inertia)

    def reset(self) -> None:
        super().reset()
        self.nn.reset()

    def bind_state(self, floats: dict[str, np.ndarray], ints: dict[str, np.ndarray]) -> None:
        self.nn.bind(floats["W_hat"], floats["psi"])
        super().bind_state(floats, ints)

    def set_gains(self, gains: SlidingGains) -> bool:
        if gains.neurons != self.gains.neurons:
            return False  # a network of another size: the law is rebuilt
        self.gains = gains
        self.nn.set_gains(gains)
        return True

    def state(self) -> dict[str, np.ndarray]:
        return {"W_hat": self.nn.W.copy(), "psi_hat": self.nn.psi.copy()}


class ProposedController(NetworkLaw):
    """BLF-NFTSM with an adaptive RBF network, (16)-(20)."""

    name: ClassVar[str] = "proposed"
    equation: ClassVar[str] = "(16)-(20)"
    uses_barrier: ClassVar[bool] = True

    def surface(self, inp: ControlInput) -> tuple[np.ndarray, np.ndarray]:
        """s of (12) and lambda'(xi), (2, n) each."""
        g: SlidingGains = self.gains
        s = inp.dxi + lam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)  # (12)
        return s, dlam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)

    def barrier_floor(self, inp: ControlInput) -> np.ndarray:
        """The smallest D the sampled loop can integrate (16) at, per side (2,); see
        :mod:`teleop_live.barrier`."""
        s, dl = self.surface(inp)
        return barrier_floor(inp.xi, inp.dxi, s, dl, self.gains.K1, self.dt)

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: SlidingGains = self.gains
        assert inp.M is not None and inp.h is not None
        D = 1.0 - rowdot(inp.xi, inp.xi)
        s, dl = self.surface(inp)
        coef = hold = None
        if self.safe:
            floor = barrier_floor(inp.xi, inp.dxi, s, dl, g.K1, self.dt)
            low = D < floor
            if low.any():
                self.barrier_clamps += low
                D = np.maximum(D, floor)
            inv_m_max = np.array([inverse_norm(M) for M in inp.M])  # >= lambda_max(M_o^-1)
            raw = self.nn.robust_coefficient()
            used = velocity_gain(inp.xi, inp.dxi, s, dl, g.K1, D)
            coef = robust_coefficient(raw, D, inp.k.min(axis=1), inv_m_max, self.dt, used)
            hold = coef < raw
            self.robust_capped += hold
        else:
            low = D <= D_MIN
            if low.any():
                self.barrier_clamps += low
                D = np.maximum(D, D_MIN)
        w = solve_sides(inp.M, s / inp.k) / D[:, None]
        v = proposed_tau1_direction(
            s, inp.xi, inp.dxi, dl, D, inp.k, inp.dk, inp.ddk, inp.e, inp.de, g.K1, g.K2, g.rho
        )
        phi = self.nn.features(inp)
        tau = matvec(inp.M, inp.ddq_d + v) + inp.h + self.nn.torque(phi, w, coef)
        self.nn.adapt(phi, w, self.dt, hold)  # (20)
        return tau
