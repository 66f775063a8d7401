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

from teleop_live.controllers.base import ControlInput, Controller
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

    def __post_init__(self) -> None:
        check_params(self)  # the bounds declared above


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
