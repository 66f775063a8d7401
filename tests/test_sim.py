"""The closed loop on the paper's scenarios, determinism, barrier crossings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teleop_live.engine.simulation import Simulation
from teleop_live.run.metrics import run_metrics
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import EnvelopeSection, InitialSection, load_scenario


@pytest.fixture(scope="module")
def paper_runs():
    sc = load_scenario("paper_sim")
    runs = {}
    for name in ("proposed", "nftsm", "p_d", "pd_d"):
        sim, rec, err = simulate(sc.with_controller(name))
        assert err is None
        runs[name] = (rec.arrays(), rec.meta)
    return runs


def test_proposed_keeps_errors_inside_the_envelope(paper_runs):
    a, meta = paper_runs["proposed"]
    for s in ("m", "s"):
        assert np.linalg.norm(a[f"xi{s}"], axis=1).max() < 1.0
        final_k = np.where(a[f"e{s}"][-1] > 0, a[f"kb{s}"][-1], a[f"ka{s}"][-1])
        assert (np.abs(a[f"e{s}"][-1]) < final_k).all()
    m = run_metrics(a, meta)
    assert m["master"]["outside_samples"] == 0 and m["slave"]["outside_samples"] == 0


@pytest.mark.parametrize("name", ["p_d", "pd_d"])
def test_baselines_are_stable_and_converge(paper_runs, name):
    a, _ = paper_runs[name]
    for s in ("m", "s"):
        e = a[f"e{s}"]
        assert np.isfinite(e).all()
        assert np.abs(e[-2000:]).max() < 0.5 * np.abs(e[:2000]).max()
        assert np.abs(a[f"dq{s}"][-500:]).max() < 0.1


def test_comparison_runs_and_is_reported(paper_runs):
    """(38) with the proposed gains: whether e leaves the envelope is a measured fact; the
    run must at least stay finite and end near synchronization."""
    a, meta = paper_runs["nftsm"]
    assert np.isfinite(a["em"]).all()
    m = run_metrics(a, meta)
    assert m["master"]["rms_steady"] < 0.1


def test_deterministic():
    sc = load_scenario("paper_sim").with_duration(0.5)
    a1 = simulate(sc)[1].arrays()
    a2 = simulate(sc)[1].arrays()
    for k in a1:
        np.testing.assert_array_equal(a1[k], a2[k])


def test_barrier_crossing_is_counted_and_never_nan():
    """An initial error outside a tight envelope: D <= 0 from the start."""
    sc = load_scenario("paper_sim").with_duration(1.0)
    sc = dataclasses.replace(
        sc,
        envelope=EnvelopeSection(k0=(0.1,), k_inf=(0.05,), l=(1.0,)),
        initial=InitialSection(q_m=(0.6, 0.4), q_s=(0.1, 0.4)),
    )
    sim, rec, err = simulate(sc)
    assert err is None
    assert sim.barrier_clamps.sum() > 0
    for arr in rec.arrays().values():
        assert np.isfinite(arr).all()
    assert run_metrics(rec.arrays(), rec.meta)["master"]["outside_samples"] > 0


def test_reset_and_step_are_repeatable():
    sim = Simulation(load_scenario("paper_sim"))
    rows = [sim.step().copy() for _ in range(50)]
    sim.reset()
    again = [sim.step().copy() for _ in range(50)]
    np.testing.assert_array_equal(np.array(rows), np.array(again))


def test_handle_spring_points_along_the_drag():
    sim = Simulation(load_scenario("sandbox"))
    sim.set_script(False)  # F_h from the handle only (the demo motion off)
    p = sim.nominal[0].ee_position(sim.q[0])
    sim.set_handle(p + np.array([0.0, 0.0, 0.1]), stiffness=100.0)
    sim.step()
    np.testing.assert_allclose(sim.fh_cart, [0.0, 0.0, 10.0], atol=1e-9)
    J = sim.nominal[0].ee_jacobian(sim.q0[0])
    np.testing.assert_allclose(sim.sample()["fh"], J.T @ sim.fh_cart, atol=1e-9)
    sim.set_handle(None)
    sim.step()
    np.testing.assert_allclose(sim.sample()["fh"], 0.0)


def test_wall_pushes_back():
    sc = load_scenario("sandbox")
    sim = Simulation(
        dataclasses.replace(
            sc, environment=dataclasses.replace(sc.environment, wall=True, point=(0.3, 0.0, 0.0))
        )
    )
    sim.step()
    assert sim.fe_cart[0] < 0  # the slave's tip is beyond x = 0.3: pushed back along -x
