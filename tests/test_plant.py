"""The plant's extra terms: joint stops from the URDF limits, effort limits, the handle spring."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from oracle.plant import stop_torque
from oracle.plant import stops as oracle_stops

from teleop_live.core.errors import ConfigError
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.plant import (
    HANDLE_OMEGA,
    STOP_OMEGA_DT,
    JointStops,
    effort_limits,
    handle_stiffness,
)
from teleop_live.spec.robot import ModelPerturbation, RobotModel
from teleop_live.spec.scenario import ControllerSection, InitialSection, load_scenario

ROOT = Path(__file__).resolve().parents[1] / "urdf"


def test_stop_pushes_back_and_never_pulls() -> None:
    lo, hi = np.array([-1.0]), np.array([1.0])
    k, c = np.array([100.0]), np.array([2.0])

    def tau(q: float, dq: float) -> float:
        return float(stop_torque(np.array([q]), np.array([dq]), lo, hi, k, c)[0])

    assert tau(0.5, 3.0) == 0.0  # inside: nothing
    assert tau(1.1, 0.0) == pytest.approx(-10.0)  # beyond the upper limit: back down
    assert tau(1.1, 1.0) == pytest.approx(-12.0)  # moving in: spring and damper
    assert tau(1.01, -5.0) == 0.0  # leaving fast: the damper would pull, the stop does not
    assert tau(-1.2, 0.0) == pytest.approx(20.0)
    assert tau(-1.2, -1.0) == pytest.approx(22.0)


def test_stops_follow_each_joints_inertia() -> None:
    arm = RobotModel.from_urdf(ROOT / "so101.urdf", armature=(0.028,))
    q0 = np.zeros((2, 6))
    stops = JointStops.for_arms([arm, arm], q0, 0.001)
    m = 1.0 / np.diag(np.linalg.inv(arm.mass_matrix(q0[0])))
    omega = STOP_OMEGA_DT / 0.001
    np.testing.assert_allclose(stops.stiffness[0], m * omega**2)
    np.testing.assert_allclose(stops.damping[0], 2.0 * m * omega)
    assert oracle_stops(stops, q0, q0) == 0.0  # inside every limit: no stop torque


def test_continuous_joints_have_no_stop() -> None:
    arm = RobotModel.from_urdf(Path(__file__).resolve().parent / "urdf" / "real_arm.urdf")
    stops = JointStops.for_arms([arm, arm], np.zeros((2, 5)), 0.001)
    assert stops.stiffness[:, 3].tolist() == [0.0, 0.0]  # wrist_roll is continuous
    assert (stops.stiffness[:, [0, 1, 2, 4]] > 0).all()


def test_initial_pose_outside_the_limits_is_refused() -> None:
    sc = load_scenario("so101")
    bad = dataclasses.replace(sc, initial=InitialSection(q_m=(0, 0, 0, 0, 0, 2.0), q_s=(0,) * 6))
    with pytest.raises(ConfigError) as err:
        Simulation(bad)
    assert str(err.value) == (
        "initial.q_m[5] = 2 rad is outside the limits [-0.174533, 1.74533] of joint 'gripper'"
    )


def test_a_joint_pushed_into_its_stop_stays_there() -> None:
    """Constant torque at the URDF effort limit into shoulder_lift's upper stop: the joint
    settles within tau / K beyond the limit (gravity helps: less), and stays finite."""
    sc = load_scenario("so101")
    sc = dataclasses.replace(
        sc.with_controller("p_d").with_duration(1.0),
        controller=ControllerSection(name="p_d", torque_limit=0.0),
    )
    sim = Simulation(sc)
    upper = sim.actual[0].upper_limits[1]
    sim.q[0, 1] = upper - 0.01
    sim.extra_fh = np.array([0.0, 2.94, 0.0, 0.0, 0.0, 0.0])
    worst = 0.0
    for _ in range(1500):
        sim.step()
        worst = max(worst, sim.q[0, 1] - upper)
    assert 0.0 < worst < 2.94 / sim.stops.stiffness[0, 1]  # a fraction of a milliradian
    assert np.isfinite(sim.q).all()


def test_effort_limits_saturate_when_the_scenario_sets_none() -> None:
    sc = load_scenario("ur5_600ms")
    assert sc.controller.torque_limit == 0.0
    sim = Simulation(sc)
    assert sim.effort_limit is not None
    np.testing.assert_allclose(sim.effort_limit[0], [150, 150, 150, 28, 28, 28])
    planar = RobotModel.from_urdf(ROOT / "planar_2dof.urdf")
    limits = effort_limits([planar, planar])
    assert limits is not None and limits[0].tolist() == [60.0, 40.0]


def test_handle_stiffness_keeps_200_on_the_planar_arm_and_scales_with_mass() -> None:
    q0 = np.array([0.2 * np.pi, 0.12 * np.pi])  # paper_sim's master
    arm = RobotModel.from_urdf(ROOT / "planar_2dof.urdf")
    assert handle_stiffness(arm, q0) == pytest.approx(200.0, rel=0.01)
    heavy = RobotModel.from_urdf(ROOT / "planar_2dof.urdf", ModelPerturbation((10.0,), (10.0,)))
    assert handle_stiffness(heavy, q0) == pytest.approx(10 * handle_stiffness(arm, q0), rel=0.01)
    # The spring's frequency against the end effector's (harmonic-mean) mass is HANDLE_OMEGA.
    ur = RobotModel.from_urdf(ROOT / "ur5e.urdf")
    q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    J = ur.ee_jacobian(q)
    m_ee = 3.0 / np.trace(J @ np.linalg.solve(ur.mass_matrix(q), J.T))
    assert handle_stiffness(ur, q) == pytest.approx(m_ee * HANDLE_OMEGA**2, rel=1e-2)


def test_the_handle_spring_is_capped_by_the_torque_limit() -> None:
    """A drag of a quarter of the reach, the worst way, brings the first joint to its limit."""
    from teleop_live.spec.plant import HANDLE_REACH_SHARE

    sim = Simulation(load_scenario("so101"))
    arm, q = sim.nominal[0], sim.q0[0]
    free = handle_stiffness(arm, q)
    capped = sim.handle_stiffness
    lever = np.linalg.norm(arm.ee_jacobian(q), axis=0)
    f_sat = np.min(sim.effort_limit[0][lever > 1e-9] / lever[lever > 1e-9])
    assert capped == pytest.approx(f_sat / (HANDLE_REACH_SHARE * arm.reach()), rel=1e-2)
    assert capped < free
    tau = lever * capped * HANDLE_REACH_SHARE * arm.reach()  # the worst-aligned torque per joint
    assert tau.max() <= sim.effort_limit[0].max() * 1.01


def test_simulation_uses_the_derived_handle_stiffness() -> None:
    sim = Simulation(load_scenario("paper_sim"))
    assert sim.handle_stiffness == pytest.approx(200.0, rel=0.01)
    sim.set_handle(np.array([0.5, 0.0, 0.4]))
    assert sim.handle_stiffness == pytest.approx(200.0, rel=0.01)
