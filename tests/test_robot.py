"""Dynamics against closed forms, the Euler-Lagrange properties, and pinocchio's own model of
real URDFs (transmissions, mimic joints, continuous joints, odd axes, several roots)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from teleop_live.core.errors import RobotModelError
from teleop_live.spec.robot import ModelPerturbation, RobotModel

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
        'name="joint1" type="revolute"', 'name="joint1" type="prismatic"'
    )
    path = tmp_path / "slider.urdf"
    path.write_text(text)
    with pytest.raises(RobotModelError, match="joint 'joint1' is prismatic"):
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


# --- real URDFs against pinocchio's own model of the same file ----------------------------
HERE = Path(__file__).resolve().parent / "urdf"
ROOT = Path(__file__).resolve().parents[1] / "urdf"


def _own_q(own: pin.Model, q: np.ndarray) -> np.ndarray:
    """Our coordinates q (one per independent joint) as pinocchio's own configuration vector:
    a continuous joint there is (cos q, sin q); a mimic joint has no coordinate."""
    out = []
    k = 0
    for j in range(1, own.njoints):
        joint = own.joints[j]
        if joint.shortname() == "JointModelMimic":
            continue
        if joint.nq == 2:
            out += [np.cos(q[k]), np.sin(q[k])]
        else:
            out.append(q[k])
        k += 1
    return np.array(out)


@pytest.mark.parametrize(
    "path",
    [
        HERE / "real_arm.urdf",
        ROOT / "so101.urdf",
        ROOT / "ur5e.urdf",
        ROOT / "planar_2dof.urdf",
        ROOT / "phantom_3dof.urdf",
    ],
    ids=lambda p: p.name,
)
def test_dynamics_match_pinocchio_built_from_the_file(path: Path) -> None:
    arm = RobotModel.from_urdf(path)
    own = pin.buildModelFromUrdf(str(path), True)  # mimic joints as pinocchio reads them
    own_data = own.createData()
    assert own.nv == arm.n
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, arm.n)
        dq = rng.uniform(-2.0, 2.0, arm.n)
        qo = _own_q(own, q)
        np.testing.assert_allclose(arm.mass_matrix(q), pin.crba(own, own_data, qo), atol=1e-10)
        np.testing.assert_allclose(
            arm.coriolis(q, dq), pin.computeCoriolisMatrix(own, own_data, qo, dq), atol=1e-10
        )
        np.testing.assert_allclose(
            arm.gravity(q), pin.computeGeneralizedGravity(own, own_data, qo), atol=1e-10
        )
        tau = rng.uniform(-1, 1, arm.n)
        M = pin.crba(own, own_data, qo)
        h = pin.nonLinearEffects(own, own_data, qo, dq)
        np.testing.assert_allclose(
            arm.forward_dynamics(q, dq, tau), np.linalg.solve(M, tau - h), rtol=1e-8, atol=1e-8
        )


def test_second_root_does_not_change_the_dynamics() -> None:
    text = (HERE / "two_roots.urdf").read_text()
    single = re.sub(
        r"\s*<link name=\"camera[^>]*/>|\s*<link name=\"camera[^>]*>.*?</link>", "", text
    )
    single = re.sub(r"\s*<joint name=\"camera_joint\".*?</joint>", "", single)
    assert 'name="camera' not in single
    own = pin.buildModelFromXML(single)
    arm = RobotModel.from_urdf(HERE / "two_roots.urdf")
    q = np.array([0.4, -0.7])
    np.testing.assert_allclose(arm.mass_matrix(q), pin.crba(own, own.createData(), q), atol=1e-12)


def test_mimic_joint_follows_its_master() -> None:
    arm = RobotModel.from_urdf(HERE / "real_arm.urdf")
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5])
    pin.forwardKinematics(arm.model, arm.data, q)
    right = arm.model.getJointId("finger_right_joint")
    left = arm.model.getJointId("finger_left_joint")
    # q_right = -1 * 0.5 + 0.05 = -0.45 about -z: +0.45 about z, against the left's +0.5.
    rel = arm.data.oMi[left].rotation.T @ arm.data.oMi[right].rotation
    assert np.arctan2(rel[1, 0], rel[0, 0]) == pytest.approx(0.45 - 0.5, abs=1e-9)


def test_armature_adds_to_the_diagonal(planar_urdf) -> None:
    plain = RobotModel.from_urdf(planar_urdf)
    geared = RobotModel.from_urdf(planar_urdf, armature=(0.02, 0.01))
    q = np.array([0.3, -0.2])
    np.testing.assert_allclose(
        geared.mass_matrix(q) - plain.mass_matrix(q), np.diag([0.02, 0.01]), atol=1e-12
    )
    with pytest.raises(RobotModelError, match=r"robot.armature must be one value or 2 values >= 0"):
        RobotModel.from_urdf(planar_urdf, armature=(0.1, 0.1, 0.1))


def test_perturbation_with_a_mimic_joint() -> None:
    nominal = RobotModel.from_urdf(HERE / "real_arm.urdf")
    actual = RobotModel.from_urdf(HERE / "real_arm.urdf", ModelPerturbation((2.0,), (2.0,), (1.0,)))
    q = np.zeros(5)
    np.testing.assert_allclose(actual.gravity(q), 2.0 * nominal.gravity(q), atol=1e-12)
