"""The barrier of (16) in discrete time: the derived stability limit, checked on the real step.

The step map of the sampled loop (controller at t_k, forward dynamics, semi-implicit Euler) is
linearised by central differences at a state on the barrier, with D held at D_c; its spectral
radius is compared with the derivation of teleop_live/maths/barrier.py (fast eigenvalue 1 - a,
a = dt lambda_max(K1 + lambda'(xi) + lambda(xi) xi^T / D_c)).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.barrier import A_MAX, C_VELOCITY, barrier_floor, robust_coefficient
from oracle.loop import ReferenceSimulation
from oracle.surface import dlam, lam

import teleop_live.controllers.proposed as proposed
from teleop_live.controllers import make_gains
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import HumanSection, PlantSection, load_scenario

T = 30.0  # late enough that the envelope is at k_inf (k' ~ 0)
XI = np.array([0.8, 0.62])  # ||xi|| > 1: on the far side of the barrier, so D_eff = D_c
PAPER_CLAMP = proposed.D_MIN  # the paper form's clamp, read before any test patches it


@pytest.fixture(scope="module")
def rig():
    """The paper's 2-DOF arm with an exact model, no friction, the network off."""
    sc = load_scenario("paper_sim")
    g = make_gains("proposed", {"Gamma": 1e-12, "Pi": 1e-12}, sc.gains_for("proposed"))
    sc = dataclasses.replace(
        sc,
        plant=PlantSection(),
        gains={"proposed": g},
        controller=dataclasses.replace(sc.controller, torque_limit=0.0, recovery="none"),
        human=HumanSection(),
    )
    sim = ReferenceSimulation(sc)  # for its numpy envelope and ControlInput helpers
    q_d = np.array([0.5, 0.3])
    k_now = sim._envelope_in_force(T)[0][1, 0]
    x0 = np.concatenate([q_d + XI * k_now, np.zeros(2)])
    return sim, g, q_d, x0


def _step(sim: Simulation, q_d: np.ndarray, x: np.ndarray):
    """One step of the master from state x = (q, q'), the slave's delayed sample fixed."""
    n, dt = sim.n, sim.dt
    q = np.stack([x[:n], sim.q0[1]])
    dq = np.stack([x[n:], np.zeros(n)])
    sim.q, sim.dq = q, dq
    other = np.stack([q_d, sim.q0[0]])
    kk, dk, ddk = sim._envelope_in_force(T)
    zero = np.zeros((2, n))
    inp = sim._control_input(T, q - other, dq, other, zero, zero, kk, dk, ddk)
    inp.M = np.stack([m.mass_matrix(qi) for m, qi in zip(sim.nominal, q, strict=True)])
    inp.h = np.stack(
        [m.nonlinear_effects(qi, dqi) for m, qi, dqi in zip(sim.nominal, q, dq, strict=True)]
    )
    saved = sim.controller.z.copy()
    tau = sim.controller.torque(inp)  # the product's compiled law, called from Python
    sim.controller.z[:] = saved
    ddq = sim.actual[0].forward_dynamics(q[0], dq[0], tau[0])
    dq1 = dq[0] + dt * ddq
    return np.concatenate([q[0] + dt * dq1, dq1]), inp


def _eigenvalues(rig, D_c: float, monkeypatch) -> np.ndarray:
    sim, _, q_d, x0 = rig
    monkeypatch.setattr(proposed, "D_MIN", D_c)
    h = 1e-7
    J = np.zeros((4, 4))
    for i in range(4):
        dx = np.zeros(4)
        dx[i] = h
        J[:, i] = (_step(sim, q_d, x0 + dx)[0] - _step(sim, q_d, x0 - dx)[0]) / (2 * h)
    return np.linalg.eigvals(J)


def _predicted_a(rig, D_c: float) -> float:
    sim, g, q_d, x0 = rig
    _, inp = _step(sim, q_d, x0)
    xi = inp.xi[0]
    A = np.diag(g.K1 + dlam(xi, g.a1, g.a2, g.g1, g.g2, g.mu))
    A = A + np.outer(lam(xi, g.a1, g.a2, g.g1, g.g2, g.mu), xi) / D_c
    return float(sim.dt * np.linalg.eigvals(A).real.max())


@pytest.mark.parametrize("D_c", [5e-4, 1e-3, 1.5e-3, 2e-3])
def test_fast_mode_is_one_minus_a(rig, D_c, monkeypatch):
    """Past the limit the step's spectral radius is a - 1, as derived (to 1 %)."""
    a = _predicted_a(rig, D_c)
    rho = np.abs(_eigenvalues(rig, D_c, monkeypatch)).max()
    assert a > 2.0 and rho > 1.0
    assert rho == pytest.approx(a - 1.0, rel=0.01)


def test_limit_sits_where_a_is_two(rig, monkeypatch):
    """Stable just above D* = dt xi^T lambda / (2 - dt (K1 + lambda')), unstable just below;
    the paper form's clamp at 1e-3 is below D* (so one clamped step diverges)."""
    lo, hi = 1e-4, 1e-1
    for _ in range(40):  # bisection on a = 2
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if _predicted_a(rig, mid) > 2.0 else (lo, mid)
    d_star = hi
    assert 1.5e-3 < d_star < 3e-3
    assert np.abs(_eigenvalues(rig, 1.1 * d_star, monkeypatch)).max() <= 1.0 + 1e-6
    assert np.abs(_eigenvalues(rig, 0.9 * d_star, monkeypatch)).max() > 1.05
    assert PAPER_CLAMP < d_star


def test_safe_floor_keeps_the_fast_mode_well_inside(rig, monkeypatch):
    sim, g, q_d, x0 = rig
    _, inp = _step(sim, q_d, x0)
    s = inp.dxi + lam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)
    dl = dlam(inp.xi, g.a1, g.a2, g.g1, g.g2, g.mu)
    floor = barrier_floor(inp.xi, inp.dxi, s, dl, g.K1, sim.dt)[0]
    eig = _eigenvalues(rig, floor, monkeypatch)
    assert np.abs(eig).max() <= 1.0 + 1e-6
    fast = eig[np.argmax(np.abs(eig - 1.0))].real
    assert fast == pytest.approx(1.0 - C_VELOCITY, abs=0.05)


def test_floor_is_tiny_far_from_the_barrier():
    """Away from the barrier the floor is far below D, so the safe law is (16) itself."""
    rng = np.random.default_rng(1)
    xi = rng.uniform(-0.4, 0.4, (2, 3))
    dxi = rng.uniform(-2, 2, (2, 3))
    g = make_gains("proposed", {})
    s = dxi + lam(xi, g.a1, g.a2, g.g1, g.g2, g.mu)
    dl = dlam(xi, g.a1, g.a2, g.g1, g.g2, g.mu)
    floor = barrier_floor(xi, dxi, s, dl, g.K1, 1e-3)
    D = 1 - np.sum(xi * xi, axis=1)
    assert (floor < 0.05 * D).all()


def test_robust_coefficient_is_capped_only_above_the_limit():
    raw = np.array([1e-6, 1.0])
    D, k, inv_m = np.array([1.0, 1.0]), np.array([0.05, 0.05]), np.array([100.0, 100.0])
    used = np.array([100.0, 100.0])  # 1/s: dt * used = 0.1
    coef = robust_coefficient(raw, D, k, inv_m, 1e-3, used)
    assert coef[0] == raw[0]
    assert coef[1] < raw[1]
    # dt times the whole capped gain (used + coef lambda_max(M^-1)^2 / (k^2 D)) is A_MAX.
    assert 1e-3 * (used[1] + coef[1] * 100.0**2 / (0.05**2)) == pytest.approx(A_MAX)
