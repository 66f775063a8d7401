"""Hand-written derivatives against finite differences; continuity of the switch at mu.

The product's functions are compiled scalars (teleop_live/maths/surface.py, envelope.py); here they
are vectorised with np.vectorize, element by element, the way the laws call them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleop_live.maths import envelope, surface

sig, beta, dbeta = (np.vectorize(f) for f in (surface.sig, surface.beta, surface.dbeta))
lam, dlam = np.vectorize(surface.lam), np.vectorize(surface.dlam)
exp_envelope = np.vectorize(envelope.bound)
transformed_error = np.vectorize(envelope.transformed)


def active_bound(e, k_a, k_b):
    return np.where(np.vectorize(envelope.active)(e) == 1, k_b, k_a)


def barrier_margin(xi):
    return 1.0 - np.sum(xi * xi, axis=-1)


A1, A2, G1, G2, MU = 2.0, 1.5, 1.5, 0.6, 0.05


def test_envelope_derivatives_match_finite_differences():
    k0, kinf, l = np.array([1.5, 2.5]), np.array([0.05, 0.1]), np.array([1.6, 0.2])
    h = 1e-5
    for t in (0.0, 0.3, 2.0, 7.5):
        k, dk, ddk = exp_envelope(t, k0, kinf, l)
        kp, dkp, _ = exp_envelope(t + h, k0, kinf, l)
        km, dkm, _ = exp_envelope(t - h, k0, kinf, l)
        np.testing.assert_allclose(dk, (kp - km) / (2 * h), rtol=1e-6)
        np.testing.assert_allclose(ddk, (dkp - dkm) / (2 * h), rtol=1e-6)
    k, _, _ = exp_envelope(0.0, k0, kinf, l)
    np.testing.assert_allclose(k, k0)
    k, _, _ = exp_envelope(1e3, k0, kinf, l)
    np.testing.assert_allclose(k, kinf)


@settings(max_examples=200, deadline=None)
@given(st.floats(-3, 3).filter(lambda x: abs(abs(x) - MU) > 1e-4 and abs(x) > 1e-4))
def test_beta_and_lambda_derivatives(x):
    h = 1e-7
    X = np.array([x])
    fd = (beta(X + h, G2, MU) - beta(X - h, G2, MU)) / (2 * h)
    np.testing.assert_allclose(dbeta(X, G2, MU), fd, rtol=1e-4, atol=1e-6)
    fd = (lam(X + h, A1, A2, G1, G2, MU) - lam(X - h, A1, A2, G1, G2, MU)) / (2 * h)
    np.testing.assert_allclose(dlam(X, A1, A2, G1, G2, MU), fd, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("g2", [0.3, 0.6, 0.9])
@pytest.mark.parametrize("mu", [0.01, 0.05, 0.2])
def test_beta_continuous_at_mu(g2, mu):
    for x0 in (mu, -mu):
        inside, outside = np.array([x0 * (1 - 1e-12)]), np.array([x0 * (1 + 1e-12)])
        np.testing.assert_allclose(beta(inside, g2, mu), beta(outside, g2, mu), atol=1e-9)
        np.testing.assert_allclose(dbeta(inside, g2, mu), dbeta(outside, g2, mu), rtol=1e-6)
    assert beta(np.array([0.0]), g2, mu)[0] == 0.0
    assert np.isfinite(dbeta(np.array([0.0]), g2, mu)).all()


def test_beta_far_is_sig():
    x = np.array([-0.7, 0.3, 2.0])
    np.testing.assert_allclose(beta(x, G2, MU), sig(x, G2))


def test_transformed_error_and_its_derivative():
    """xi' of (11) is the time derivative of e(t)/k(t) along a trajectory."""
    k0, kinf, l = np.array([1.5]), np.array([0.05]), np.array([1.6])

    def e_of(t):
        return np.array([0.3 * np.cos(2 * t)])

    def de_of(t):
        return np.array([-0.6 * np.sin(2 * t)])

    h = 1e-6
    for t in (0.1, 0.8, 2.0):
        k, dk, _ = exp_envelope(t, k0, kinf, l)
        xi, dxi = transformed_error(e_of(t), de_of(t), k, dk)
        xp = e_of(t + h) / exp_envelope(t + h, k0, kinf, l)[0]
        xm = e_of(t - h) / exp_envelope(t - h, k0, kinf, l)[0]
        np.testing.assert_allclose(dxi, (xp - xm) / (2 * h), rtol=1e-5)


def test_active_bound_and_margin():
    e = np.array([[0.1, -0.2], [0.0, 0.3]])
    ka, kb = np.full((2, 2), 0.5), np.full((2, 2), 1.0)
    np.testing.assert_array_equal(active_bound(e, ka, kb), [[1.0, 0.5], [0.5, 1.0]])
    np.testing.assert_allclose(barrier_margin(np.array([[0.6, 0.8], [0.0, 0.0]])), [0.0, 1.0])
