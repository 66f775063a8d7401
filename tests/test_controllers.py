"""The controllers: the Lyapunov derivation of (16), the baselines' formulas, validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.envelope import exp_envelope, transformed_error
from oracle.surface import dlam, lam, sig

from teleop_live.controllers import REGISTRY, ControlInput, make_gains
from teleop_live.controllers.proposed import ProposedController, SlidingGains
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import build


def _input(rng, n=2, t=0.5):
    q = rng.uniform(-1, 1, (2, n))
    dq = rng.uniform(-1, 1, (2, n))
    q_d = q - rng.uniform(-0.2, 0.2, (2, n))
    dq_d = rng.uniform(-1, 1, (2, n))
    e, de = q - q_d, dq - dq_d
    kk, dk, ddk = exp_envelope(
        t, np.full((2, 2, n), 1.5), np.full((2, 2, n), 0.05), np.full((2, 2, n), 1.6)
    )
    up = e > 0
    k, dkk, ddkk = (np.where(up, x[1], x[0]) for x in (kk, dk, ddk))
    xi, dxi = transformed_error(e, de, k, dkk)
    A = rng.uniform(-1, 1, (2, n, n))
    M = A @ A.transpose(0, 2, 1) + n * np.eye(n)
    return ControlInput(
        t,
        q,
        dq,
        np.zeros((2, n)),
        q_d,
        dq_d,
        rng.uniform(-1, 1, (2, n)),
        e,
        de,
        k,
        dkk,
        ddkk,
        xi,
        dxi,
        M=M,
        h=rng.uniform(-1, 1, (2, n)),
        G=rng.uniform(-1, 1, (2, n)),
    )


def test_proposed_gives_the_lyapunov_derivative():
    """With the NN and robust terms off and a perfect model, dV1/dt of V1 = s^T s / (2 D) is
    -s^T K1 s / D - s^T K2 sig(s)^rho / D^((rho+1)/2) (the paper's derivation), with the
    whole q''_other fed forward as (16) writes it (ff_gain = 1)."""
    rng = np.random.default_rng(0)
    g = SlidingGains(Gamma=1e-12, Pi=1e-12, ff_gain=1.0)
    ctl = ProposedController(g, 2, 1e-3)
    inp = _input(rng)
    tau = ctl.torque(inp)
    # The plant with the nominal model: q'' = M^-1 (tau - h); e'' = q'' - q''_d.
    dde = np.linalg.solve(inp.M, (tau - inp.h)[..., None])[..., 0] - inp.ddq_d
    e, de, k, dk, ddk = inp.e, inp.de, inp.k, inp.dk, inp.ddk
    xi, dxi = inp.xi, inp.dxi
    ddxi = dde / k - 2 * dk * de / k**2 - ddk * e / k**2 + 2 * dk**2 * e / k**3
    s = dxi + lam(xi, g.a1, g.a2, g.g1, g.g2, g.mu)
    ds = ddxi + dlam(xi, g.a1, g.a2, g.g1, g.g2, g.mu) * dxi
    D = 1 - np.sum(xi * xi, axis=1)
    dD = -2 * np.sum(xi * dxi, axis=1)
    dV = np.sum(s * ds, axis=1) / D - 0.5 * np.sum(s * s, axis=1) * dD / D**2
    want = -g.K1 * np.sum(s * s, axis=1) / D - g.K2 * np.sum(s * sig(s, g.rho), axis=1) / D ** (
        (g.rho + 1) / 2
    )
    np.testing.assert_allclose(dV, want, rtol=1e-6)


def test_baselines_formulas():
    rng = np.random.default_rng(3)
    inp = _input(rng)
    pd = REGISTRY["p_d"](REGISTRY["p_d"].Gains(Kp=7.0, B=2.0), 2, 1e-3)
    np.testing.assert_allclose(pd.torque(inp), -7.0 * inp.e - 2.0 * inp.dq + inp.G)
    g = REGISTRY["pd_d"].Gains(Kp=5.0, Kd=1.5, Kdis=0.5, Peps=0.25)
    pdd = REGISTRY["pd_d"](g, 2, 1e-3)
    np.testing.assert_allclose(pdd.torque(inp), -1.5 * inp.de - 5.0 * inp.e - 0.75 * inp.dq + inp.G)


def test_barrier_is_clamped_and_counted():
    rng = np.random.default_rng(5)
    inp = _input(rng)
    inp.xi = np.array([[1.2, 0.0], [0.1, 0.1]])
    ctl = ProposedController(SlidingGains(), 2, 1e-3)
    tau = ctl.torque(inp)
    assert np.isfinite(tau).all()
    assert ctl.barrier_clamps.tolist() == [1, 0]


def test_gains_validation_names_the_field():
    with pytest.raises(ConfigError, match=r"gains.proposed.g2 must be in \(0.0, 1.0\), got 1.5"):
        make_gains("proposed", {"g2": 1.5})
    with pytest.raises(ConfigError, match="gains.p_d.Kp must be a number"):
        make_gains("p_d", {"Kp": "ten"})
    with pytest.raises(ConfigError, match="unknown key gains.pd_d.Kx"):
        make_gains("pd_d", {"Kx": 1.0})
    with pytest.raises(ConfigError, match="must be finite"):
        build(SlidingGains, {"K1": float("nan")}, "gains.proposed")


def test_every_controller_has_documented_frozen_gains():
    from teleop_live.core.params import field_docs

    for cls in REGISTRY.values():
        gains = cls.Gains()
        with pytest.raises(dataclasses.FrozenInstanceError):
            gains.__setattr__(dataclasses.fields(gains)[0].name, 1.0)
        docs = field_docs(cls.Gains)
        assert set(docs) == {f.name for f in dataclasses.fields(gains)}
