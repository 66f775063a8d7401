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

D can reach 0 in discrete time although the continuous law forbids it: the law never divides
by D <= D_MIN; it clamps, and counts each clamped step in ``barrier_clamps``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from teleop_live.config import in_range, positive
from teleop_live.controllers.base import ControlInput, Controller
from teleop_live.rbf import adapt, rbf_centres, rbf_features
from teleop_live.surface import dlam, lam, sig

D_MIN = 1e-3
"""The barrier margin D is never taken below this (a clamp, counted)."""


@dataclass(frozen=True)
class SlidingGains:
    """Gains of the NFTSM laws (16) and (38). Defaults are CHOSEN (the paper's Table I is lost)."""

    a1: float = 2.0
    """alpha_1 of the surface (12), 1/s."""
    a2: float = 2.0
    """alpha_2 of the surface (12), 1/s."""
    g1: float = 1.5
    """gamma_1 of (12), > 1."""
    g2: float = 0.6
    """gamma_2 of (12), in (0, 1)."""
    mu: float = 0.05
    """Switching threshold of beta (13), > 0 (dimensionless: xi units)."""
    K1: float = 100.0
    """Linear reaching gain K1 (diagonal K1 I), 1/s."""
    K2: float = 2.0
    """Terminal reaching gain K2 (diagonal K2 I), 1/s^(2-rho)."""
    rho: float = 0.6
    """Terminal reaching exponent, in (0, 1)."""
    neurons: int = 7
    """Number N of RBF neurons per side."""
    q_range: float = 1.5
    """RBF centres span +-q_range on each joint position, rad."""
    dq_range: float = 2.0
    """RBF centres span +-dq_range on each joint velocity, rad/s."""
    ddq_range: float = 5.0
    """RBF centres span +-ddq_range on each joint acceleration, rad/s^2."""
    width: float = 1.0
    """RBF width b as a fraction of each input's range (b_j = width * range_j)."""
    Gamma: float = 0.001
    """NN learning rate Gamma of (20)."""
    Pi: float = 0.001
    """Adaptation rate Pi of psi_hat in (20)."""
    delta1: float = 5000.0
    """delta_1 of (19)-(20): larger keeps the robust gain psi_hat/(2 delta1) in range at 1 kHz."""
    delta2: float = 0.1
    """sigma-modification delta_2 of the NN weights (20), 1/s."""
    delta3: float = 0.1
    """sigma-modification delta_3 of psi_hat (20), 1/s."""

    def __post_init__(self) -> None:
        positive("a1", self.a1)
        positive("a2", self.a2)
        in_range("g1", self.g1, 1.0, 10.0, open_lo=True)
        in_range("g2", self.g2, 0.0, 1.0, open_lo=True, open_hi=True)
        in_range("mu", self.mu, 0.0, 1.0, open_lo=True, open_hi=True)
        positive("K1", self.K1)
        positive("K2", self.K2)
        in_range("rho", self.rho, 0.0, 1.0, open_lo=True, open_hi=True)
        in_range("neurons", self.neurons, 1, 1000)
        positive("q_range", self.q_range)
        positive("dq_range", self.dq_range)
        positive("ddq_range", self.ddq_range)
        positive("width", self.width)
        positive("Gamma", self.Gamma)
        positive("Pi", self.Pi)
        positive("delta1", self.delta1)
        positive("delta2", self.delta2)
        positive("delta3", self.delta3)


class AdaptiveNN:
    """The RBF network state of both sides: W_hat (2, N, n) and psi_hat (2,)."""

    def __init__(self, gains: SlidingGains, n: int) -> None:
        self.g = gains
        self.centres = rbf_centres(n, gains.neurons, gains.q_range, gains.dq_range, gains.ddq_range)
        spread = gains.width * np.abs(self.centres[-1])  # (3n,) widths b_j
        self.inv_two_b2 = 1.0 / (2.0 * spread * spread)
        self.W = np.zeros((2, gains.neurons, n))
        self.psi = np.zeros(2)
        self.phi = np.zeros((2, gains.neurons))

    def reset(self) -> None:
        self.W[:] = 0.0
        self.psi[:] = 0.0

    def features(self, inp: ControlInput) -> np.ndarray:
        """phi(X), X = [q, q', q''] of the own side (q'' from the previous step), (2, N)."""
        X = np.concatenate((inp.q, inp.dq, inp.ddq), axis=1)
        self.phi = rbf_features(X, self.centres, self.inv_two_b2)
        return self.phi

    def torque(self, phi: np.ndarray, w: np.ndarray) -> np.ndarray:
        """tau2 of (19): -W_hat^T phi - psi_hat / (2 delta1) w, (2, n)."""
        return (
            -np.einsum("sin,si->sn", self.W, phi) - (self.psi / (2.0 * self.g.delta1))[:, None] * w
        )

    def adapt(self, phi: np.ndarray, w: np.ndarray, dt: float) -> None:
        g = self.g
        adapt(self.W, self.psi, phi, w, dt, g.Gamma, g.Pi, g.delta1, g.delta2, g.delta3)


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
    xi_dxi = np.einsum("sj,sj->s", xi, dxi)[:, None]
    r = (-2.0 * dk * de - ddk * e) / k + 2.0 * dk * dk * e / (k * k)
    return (
        -k * (s * xi_dxi / Dc + dl * dxi + K1 * s + K2 * sig(s, rho) / Dc ** ((rho - 1.0) / 2.0))
        - r
    )


class ProposedController(Controller):
    """BLF-NFTSM with an adaptive RBF network, (16)-(20)."""

    name: ClassVar[str] = "proposed"
    Gains: ClassVar[type] = SlidingGains
    needs: ClassVar[frozenset[str]] = frozenset({"M", "h"})
    equation: ClassVar[str] = "(16)-(20)"

    def __init__(self, gains: SlidingGains, n: int, dt: float) -> None:
        self.nn = AdaptiveNN(gains, n)
        super().__init__(gains, n, dt)
        self.last_s = np.zeros((2, n))
        self.last_D = np.ones(2)

    def reset(self) -> None:
        super().reset()
        self.nn.reset()

    def torque(self, inp: ControlInput) -> np.ndarray:
        g: SlidingGains = self.gains
        assert inp.M is not None and inp.h is not None
        D = 1.0 - np.einsum("sj,sj->s", inp.xi, inp.xi)
        low = D <= D_MIN
        if low.any():
            self.barrier_clamps += low
            D = np.maximum(D, D_MIN)
        s = inp.dxi + lam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)  # (12)
        dl = dlam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)
        v = proposed_tau1_direction(
            s, inp.xi, inp.dxi, dl, D, inp.k, inp.dk, inp.ddk, inp.e, inp.de, g.K1, g.K2, g.rho
        )
        w = np.linalg.solve(inp.M, (s / inp.k)[..., None])[..., 0] / D[:, None]
        phi = self.nn.features(inp)
        tau = np.einsum("sij,sj->si", inp.M, inp.ddq_d + v) + inp.h + self.nn.torque(phi, w)
        self.nn.adapt(phi, w, self.dt)  # (20)
        self.last_s, self.last_D = s, D
        return tau

    def state(self) -> dict[str, np.ndarray]:
        return {"W_hat": self.nn.W.copy(), "psi_hat": self.nn.psi.copy()}
