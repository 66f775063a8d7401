"""The numpy reference of teleop_live/controllers/proposed.py.

The proposed controller (16)-(20): BLF-based NFTSM with an adaptive RBF network, in numpy over
both sides at once: the independent version the compiled code is held equal to. The derivation
is documented there.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from oracle.barrier import barrier_floor, robust_coefficient, velocity_gain
from oracle.law_base import ControlInput, Controller
from oracle.numerics import inverse_norm, matvec, power, rowdot, solve_sides
from oracle.rbf import adapt, rbf_centres, rbf_features
from oracle.surface import dlam, lam, sig
from teleop_live.controllers.proposed import D_MIN, SlidingGains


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
        """phi(X), X = [q, q', a q''] of the own side (q'' from the previous step, a the
        share net_accel: 1 as (4) writes it), (2, N)."""
        a = self.g.net_accel
        X = np.concatenate((inp.q, inp.dq, inp.ddq if a == 1.0 else a * inp.ddq), axis=1)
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


def feed_forward(g: SlidingGains, ddq_d: np.ndarray) -> np.ndarray:
    """The fed-forward acceleration c q''_other(t - T) of (16) and (38), c = ff_gain (1: as
    written, the array itself)."""
    return ddq_d if g.ff_gain == 1.0 else g.ff_gain * ddq_d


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
        :mod:`teleop_live.maths.barrier`."""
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
        tau = matvec(inp.M, feed_forward(g, inp.ddq_d) + v) + inp.h + self.nn.torque(phi, w, coef)
        self.nn.adapt(phi, w, self.dt, hold)  # (20)
        return tau
