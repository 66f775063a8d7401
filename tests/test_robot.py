"""Dynamics against closed forms and the Euler-Lagrange properties."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_live.errors import RobotModelError
from teleop_live.robot import ModelPerturbation, RobotModel

# planar_2dof.urdf (nominal): uniform rods
M1, M2, L1, L2, G = 1.0, 0.8, 0.40, 0.35, 9.81
LC1, LC2 = L1 / 2, L2 / 2
I1, I2 = 0.013333, 0.0081667  # about the CoM, perpendicular to the plane


def closed_form(q, dq):
    """The textbook 2-link planar arm (angles from the horizontal, gravity -z)."""
    c2 = np.cos(q[1])
    s2 = np.sin(q[1])
    m11 = M1 * LC1**2 + I1 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I2
    m12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = M2 * LC2**2 + I2
    h = -M2 * L1 * LC2 * s2
    C = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    g1 = (M1 * LC1 + M2 * L1) * G * np.cos(q[0]) + M2 * LC2 * G * np.cos(q[0] + q[1])
    g2 = M2 * LC2 * G * np.cos(q[0] + q[1])
    return np.array([[m11, m12], [m12, m22]]), C, np.array([g1, g2])


@pytest.mark.parametrize("seed", range(5))
def test_planar_matches_closed_form(planar_urdf, seed):
    rng = np.random.default_rng(seed)
    q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
    arm = RobotModel.from_urdf(planar_urdf)
    M, C, Gv = closed_form(q, dq)
    np.testing.assert_allclose(arm.mass_matrix(q), M, atol=1e-5)
    np.testing.assert_allclose(arm.gravity(q), Gv, atol=1e-5)
    # C itself is not unique; C q' is, and pinocchio's C is the Christoffel one.
    np.testing.assert_allclose(arm.coriolis(q, dq) @ dq, C @ dq, atol=1e-5)
    np.testing.assert_allclose(arm.coriolis(q, dq), C, atol=1e-5)
    np.testing.assert_allclose(arm.nonlinear_effects(q, dq), C @ dq + Gv, atol=1e-5)
    tau = rng.uniform(-5, 5, 2)
    np.testing.assert_allclose(
        arm.forward_dynamics(q, dq, tau), np.linalg.solve(M, tau - C @ dq - Gv), atol=1e-6
    )


@pytest.mark.parametrize("urdf", ["planar_urdf", "phantom_urdf"])
def test_mass_matrix_spd_and_skew(urdf, request):
    arm = RobotModel.from_urdf(request.getfixturevalue(urdf))
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, dq = rng.uniform(-1.5, 1.5, arm.n), rng.uniform(-2, 2, arm.n)
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0
        h = 1e-6
        dM = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2 * h)
        N = dM - 2 * arm.coriolis(q, dq)
        np.testing.assert_allclose(N, -N.T, atol=1e-6)


def test_end_effector_and_jacobian(planar_urdf):
    arm = RobotModel.from_urdf(planar_urdf)
    q = np.array([0.3, -0.5])
    x = L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1])
    z = L1 * np.sin(q[0]) + L2 * np.sin(q[0] + q[1])
    np.testing.assert_allclose(arm.ee_position(q), [x, 0, z], atol=1e-9)
    h = 1e-6
    J_fd = np.stack(
        [(arm.ee_position(q + h * e) - arm.ee_position(q - h * e)) / (2 * h) for e in np.eye(2)],
        axis=1,
    )
    np.testing.assert_allclose(arm.ee_jacobian(q), J_fd, atol=1e-6)


def test_perturbation_scales_mass_and_length(planar_urdf):
    nominal = RobotModel.from_urdf(planar_urdf)
    actual = RobotModel.from_urdf(planar_urdf, ModelPerturbation((1.5,), (1.0,), (2.0,)))
    q = np.zeros(2)
    assert actual.ee_position(q)[0] == pytest.approx(2 * (L1 + L2))
    # Gravity torque at joint 2 scales with mass * CoM distance: 1.5 * 2.
    assert actual.gravity(q)[1] == pytest.approx(3.0 * nominal.gravity(q)[1], rel=1e-9)


def test_continuous_joint_loads(tmp_path, planar_urdf):
    text = planar_urdf.read_text().replace('type="revolute"', 'type="continuous"', 1)
    path = tmp_path / "cont.urdf"
    path.write_text(text)
    arm = RobotModel.from_urdf(path)
    assert arm.n == 2
    assert arm.model.nq == 2


def test_prismatic_joint_is_refused(tmp_path, planar_urdf):
    text = planar_urdf.read_text().replace(
        'name="joint2" type="revolute"', 'name="joint2" type="prismatic"'
    )
    path = tmp_path / "slider.urdf"
    path.write_text(text)
    with pytest.raises(RobotModelError, match="joint 'joint2' is prismatic"):
        RobotModel.from_urdf(path)


def test_missing_urdf(tmp_path):
    with pytest.raises(RobotModelError, match="URDF not found"):
        RobotModel.from_urdf(tmp_path / "nope.urdf")


def test_massless_links_are_refused(tmp_path, planar_urdf):
    import re

    text = re.sub(r"<inertial>.*?</inertial>", "", planar_urdf.read_text(), flags=re.S)
    path = tmp_path / "massless.urdf"
    path.write_text(text)
    with pytest.raises(RobotModelError, match="inertia matrix is singular"):
        RobotModel.from_urdf(path)
