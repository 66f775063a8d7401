"""The contact tasks: the hand kind cartesian_profile (a push in newtons at the master's end
effector, piecewise linear in time) and the presets wall (2-DOF) and ur5e_wall (UR5e), in
which that hand pushes the slave into a stiff wall and lets go."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teleop_live.core.errors import ConfigError
from teleop_live.engine.kernel.warm import MODE_ENV
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import HumanSection, Scenario, load_scenario, scenario_from_dict

TIMES = (0.05, 0.15, 0.25)
"""Knots of the profile under test, s."""
FORCES = ((2.0, 1.0, -1.0), (6.0, -4.0, 2.0), (-3.0, 5.0, 1.0))
"""f at each knot, N."""
CHECK_STEPS = (20, 100, 180, 290)
"""Steps at which F_h is checked: before the first knot (held), between knots, after the last."""


def _profiled(preset: str) -> Scenario:
    sc = load_scenario(preset).with_duration(1.0)
    human = HumanSection(kind="cartesian_profile", times=TIMES, forces=FORCES)
    return dataclasses.replace(sc, human=human)


def _expected_fh(sim: Simulation, row: np.ndarray) -> np.ndarray:
    """J(q_m)^T f(t), f by numpy's interpolation of the knots (held outside them), (n,)."""
    t, q = row[0], row[sim.layout["qm"]]
    table = np.array(FORCES)
    f = np.array([np.interp(t, TIMES, table[:, c]) for c in range(3)])  # (3,)
    return sim.nominal[0].ee_jacobian(q).T @ f


def _fh_rows(sim: Simulation) -> dict[int, np.ndarray]:
    rows = {}
    for k in range(max(CHECK_STEPS) + 1):
        row = sim.step()
        if k in CHECK_STEPS:
            rows[k] = row.copy()
    return rows


@pytest.mark.parametrize("preset", ["sandbox", "ur5_600ms"])
def test_a_cartesian_profile_is_the_jacobian_transpose_of_its_force(preset, monkeypatch):
    """Compiled, F_h = J^T f(t) at each checked step; interpreted, the same numbers."""
    sc = _profiled(preset)
    sim = Simulation(sc)
    sim.prepare()  # compiled (from numba's cache, or here)
    assert not sim.compiling
    compiled = _fh_rows(sim)
    for row in compiled.values():
        got = row[sim.layout["fh"]]
        np.testing.assert_allclose(got, _expected_fh(sim, row), rtol=1e-9, atol=1e-9)
        assert np.abs(got).max() > 0.1
    monkeypatch.setenv(MODE_ENV, "interpret")
    interpreted = _fh_rows(Simulation(sc))
    for k, row in compiled.items():
        np.testing.assert_array_equal(interpreted[k], row)


def test_a_cartesian_profile_needs_three_components_per_knot():
    with pytest.raises(ConfigError, match="3 components"):
        scenario_from_dict(
            {"human": {"kind": "cartesian_profile", "times": [0.0], "forces": [[1.0, 2.0]]}}
        )
    with pytest.raises(ConfigError, match="one row per time"):
        scenario_from_dict(
            {"human": {"kind": "cartesian_profile", "times": [0.0, 1.0], "forces": [[0, 0, 1]]}}
        )


def _contact_run(preset: str, duration: float) -> dict[str, np.ndarray]:
    """Run ``preset`` under p_d (the law known to move under a Cartesian hand) for
    ``duration`` s: t, the slave's wall force fe (joint torques), the signed distance of its
    end effector from the wall (negative: inside) and the master's F_h."""
    sc = load_scenario(preset).with_controller("p_d").with_duration(duration)
    sim = Simulation(sc)
    env = sc.environment
    normal = np.asarray(env.normal) / np.linalg.norm(env.normal)
    steps = round(duration / sc.sim.dt)
    t, fe, fh, gap = np.zeros(steps), np.zeros((steps, sim.n)), np.zeros((steps, sim.n)), []
    for k in range(steps):
        row = sim.step()
        t[k], fe[k], fh[k] = row[0], row[sim.layout["fe"]], row[sim.layout["fh"]]
        gap.append((sim.ee_positions()[1] - np.asarray(env.point)) @ normal)
    return {"t": t, "fe": fe, "fh": fh, "gap": np.array(gap)}


@pytest.mark.parametrize(("preset", "duration"), [("wall", 2.5), ("ur5e_wall", 3.0)])
def test_the_hand_pushes_the_slave_into_the_wall(preset, duration):
    sc = load_scenario(preset)
    assert sc.environment.wall and sc.human.kind == "cartesian_profile"
    assert 0.01 < _contact_run(preset, 0.001)["gap"][0] < 0.05, "the wall is a few cm away"
    run = _contact_run(preset, duration)
    assert np.isfinite(run["fe"]).all() and np.isfinite(run["gap"]).all()
    touching = np.abs(run["fe"]).max(axis=1) > 0.0
    assert touching.any(), "the slave never reached the wall"
    assert not touching[: round(0.5 / sc.sim.dt)].any(), "in contact before the hand moved it"
    assert -run["gap"].min() < 0.005, "more than 5 mm into a 20 kN/m wall"


@pytest.mark.parametrize("preset", ["wall", "ur5e_wall"])
def test_after_the_release_p_d_rests_against_the_wall(preset):
    """What P+d does once the hand lets go (at 3.15 s): the wall's force, fed back, pushes
    the master back and the contact force falls, but nothing pulls the arms away: they rest
    against the wall, held by the coupling that balances the gravity the nominal model
    misses (the plant's masses are 1.1 times the model's). A law that lets the slave leave
    would bring fe to zero; under p_d it stays in contact, lightly."""
    run = _contact_run(preset, 8.0)
    t, fe = run["t"], np.abs(run["fe"]).max(axis=1)
    assert np.isfinite(fe).all()
    assert (run["fh"][t > 3.15] == 0.0).all(), "the hand has let go"
    pushed = fe[(t > 2.5) & (t < 3.15)].mean()
    assert fe[-1] < 0.6 * pushed, "the contact force should fall after the release"
    assert fe[-1] > 0.0, "p_d now lets the slave leave the wall: update this test and the docs"
    assert -run["gap"].min() < 0.005


def _depth(sim: Simulation) -> float:
    """How far the slave's end effector is inside the wall in force now, m (< 0: outside)."""
    env = sim.environment
    normal = np.asarray(env.normal) / np.linalg.norm(env.normal)
    return float(-(sim.ee_positions()[1] - np.asarray(env.point)) @ normal)


def test_a_wall_changed_live_pushes_as_its_new_stiffness_says(monkeypatch):
    """set_wall: the step after a change reads the new wall. Damping off, the wall's force
    is k times the depth the step starts from, for the old k, then the new k, then with the
    wall moved 5 mm out (the depth grows by 5 mm); fe (joint space) is -J^T of it."""
    monkeypatch.setenv(MODE_ENV, "interpret")  # the same numbers, no compile: a short run
    sim = Simulation(load_scenario("wall").with_controller("p_d"))
    for _ in range(1500):  # the hand pushed the slave into the wall (contact from ~1.2 s)
        sim.step()
    sim.set_wall(damping=0.0)

    def push() -> tuple[float, np.ndarray, np.ndarray]:
        """The depth the next step starts from, then its wall force and fe."""
        depth = _depth(sim)
        row = sim.step()
        return depth, sim.fe_cart.copy(), row[sim.layout["fe"]].copy()

    normal = np.array([-1.0, 0.0, 0.0])
    depth, f, _ = push()
    assert depth > 1e-4, "not in contact"
    np.testing.assert_allclose(f, 20000.0 * depth * normal, rtol=1e-9)
    sim.set_wall(stiffness=5000.0)
    depth, f, fe = push()
    np.testing.assert_allclose(f, 5000.0 * depth * normal, rtol=1e-9)
    J = sim.actual[1].ee_jacobian(sim.row[sim.layout["qs"]])
    np.testing.assert_allclose(fe, -J.T @ f, rtol=1e-9, atol=1e-12)
    before = depth
    sim.set_wall(offset=0.005)
    assert sim.environment.point == pytest.approx((0.675, 0.0, 0.347))
    depth, f, _ = push()
    assert depth == pytest.approx(before + 0.005, abs=2e-4)
    np.testing.assert_allclose(f, 5000.0 * depth * normal, rtol=1e-9)
    assert sim.environment.stiffness == 5000.0 and sim.wall_offset == 0.005
    assert sim.meta()["environment"]["stiffness"] == 5000.0  # a recording says so


def test_a_wall_change_is_refused_without_a_wall_or_out_of_bounds():
    sim = Simulation(load_scenario("sandbox"))
    with pytest.raises(ConfigError, match="scenario sandbox has no wall"):
        sim.set_wall(stiffness=1000.0)
    sim = Simulation(load_scenario("wall"))
    with pytest.raises(ConfigError, match="stiffness must be >= 0, got -1.0"):
        sim.set_wall(stiffness=-1.0, damping=5.0)
    assert sim.environment == sim.scenario.environment  # nothing changed
