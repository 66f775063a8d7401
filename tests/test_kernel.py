"""The compiled step against the numpy reference of tests/oracle/: per equation on random
inputs (hypothesis, to 1e-12), per step from random states, and over whole runs (to 1e-9;
they are in fact equal to the last bit, which the sliding-mode loop needs, see
teleop_live/maths/linalg.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from oracle import barrier as ref_barrier
from oracle import numerics
from oracle import surface as ref_surface
from oracle.loop import ReferenceArmSimulation, ReferenceSimulation

from teleop_live.engine.arm import ArmSimulation
from teleop_live.engine.kernel.slots import N_OFFSETS, SCRATCH
from teleop_live.engine.simulation import Simulation
from teleop_live.maths import barrier, linalg, surface
from teleop_live.run.metrics import run_metrics
from teleop_live.run.runner import simulate
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.row import BLOCKS
from teleop_live.spec.scenario import (
    EnvironmentSection,
    HumanSection,
    Scenario,
    load_scenario,
)

SEEDS = st.integers(0, 2**32 - 1)
FAST = settings(max_examples=60, deadline=None)


def close(a, b, tol=1e-12):
    np.testing.assert_allclose(a, b, rtol=tol, atol=tol)


@FAST
@given(SEEDS)
def test_surface_functions(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-3, 3, 16)
    x[:4] = rng.uniform(-0.05, 0.05, 4)  # inside the switch of (13)
    a1, a2, g1, g2, mu = rng.uniform(0.5, 3), rng.uniform(0.5, 3), 1.5, rng.uniform(0.3, 0.9), 0.05
    rho = rng.uniform(0.2, 0.9)
    ref = ref_surface
    for i, v in enumerate(x):
        assert surface.sig(v, rho) == pytest.approx(float(ref.sig(x, rho)[i]), abs=1e-12)
        close(surface.beta(v, g2, mu), ref.beta(x, g2, mu)[i])
        close(surface.dbeta(v, g2, mu), ref.dbeta(x, g2, mu)[i])
        close(surface.lam(v, a1, a2, g1, g2, mu), ref.lam(x, a1, a2, g1, g2, mu)[i])
        close(surface.dlam(v, a1, a2, g1, g2, mu), ref.dlam(x, a1, a2, g1, g2, mu)[i])
    s, dl = np.zeros(16), np.zeros(16)
    dx = rng.uniform(-2, 2, 16)
    surface.surface(x, dx, a1, a2, g1, g2, mu, s, dl)
    close(s, dx + ref.lam(x, a1, a2, g1, g2, mu))
    close(dl, ref.dlam(x, a1, a2, g1, g2, mu))


@FAST
@given(SEEDS, st.integers(1, 7))
def test_barrier_functions(seed, n):
    rng = np.random.default_rng(seed)
    xi, dxi = rng.uniform(-1.2, 1.2, (2, n)), rng.uniform(-5, 5, (2, n))
    s, dl = rng.uniform(-5, 5, (2, n)), rng.uniform(0.5, 12, (2, n))
    K1, dt = rng.uniform(5, 300), 1e-3
    floor = ref_barrier.barrier_floor(xi, dxi, s, dl, K1, dt)
    D = rng.uniform(0.01, 1.0, 2)
    gain = ref_barrier.velocity_gain(xi, dxi, s, dl, K1, D)
    raw, k_min, inv_m = rng.uniform(0, 1e-2, 2), rng.uniform(0.01, 1, 2), rng.uniform(1, 1e3, 2)
    coef = ref_barrier.robust_coefficient(raw, D, k_min, inv_m, dt, gain)
    for side in range(2):
        args = (xi[side], dxi[side], s[side], dl[side], K1)
        close(barrier.barrier_floor(*args, dt), floor[side])
        close(barrier.velocity_gain(*args, D[side]), gain[side])
        got = barrier.robust_coefficient(
            raw[side], D[side], k_min[side], inv_m[side], dt, gain[side]
        )
        close(got, coef[side])


@FAST
@given(SEEDS, st.integers(1, 7))
def test_linear_algebra(seed, n):
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1, 1, (n, n))
    M = A @ A.T + 0.1 * np.eye(n)  # SPD like an inertia matrix
    b = rng.uniform(-1, 1, n)
    out, work = np.zeros(n), np.zeros((n, n))
    linalg.solve(M, b, out, work)
    close(out, numerics.solve(M, b))
    np.testing.assert_allclose(out, np.linalg.solve(M, b), rtol=1e-9, atol=1e-9)
    got = linalg.inverse_norm(M, work, np.zeros(n), np.zeros(n))
    close(got, numerics.inverse_norm(M))
    assert got >= np.linalg.eigvalsh(np.linalg.inv(M)).max() * (1 - 1e-9)


@FAST
@given(SEEDS)
def test_interpolation(seed):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.1, 2.0, 6))
    values = rng.uniform(-10, 10, 6)
    for t in rng.uniform(times[0] - 1, times[-1] + 1, 20):
        close(linalg.interp(t, times, values), numerics.interp(t, times, values))
        close(numerics.interp(t, times, values), np.interp(t, times, values), 1e-9)


# --- one step from random states ------------------------------------------------------------
def _full_scenario(controller: str, recovery: str = "reseed") -> Scenario:
    """Every feature on: jitter, loss, random-walk and sine delays with a slew, a wall, a
    scripted force, the handle, friction and disturbance, the torque limit, the reference
    lag of (16) and (38)."""
    sc = load_scenario("paper_sim").with_controller(controller)
    lagged = dataclasses.replace(sc.gains["proposed"], ref_lag=0.15)
    return dataclasses.replace(
        sc,
        gains={**sc.gains, "proposed": lagged},
        channel=dataclasses.replace(
            sc.channel,
            T_m=DelaySpec("random_walk", 0.3, step=0.4, lower=0.05, upper=0.8),
            T_s=DelaySpec("sine", 0.3, 0.2, 0.9),
            jitter_m=0.02, jitter_s=0.01, loss_m=0.1, loss_s=0.05, max_delay_rate=(0.3, 0.5),
        ),
        controller=dataclasses.replace(sc.controller, recovery=recovery),
        environment=EnvironmentSection(wall=True, point=(0.55, 0.0, 0.0)),
        human=HumanSection(kind="operator", offset=0.3, amplitude=0.4, omega=2.0, kp=8, kd=0.5),
    )  # fmt: skip


@pytest.mark.parametrize("controller", ["proposed", "nftsm", "p_d", "pd_d"])
@settings(max_examples=8, deadline=None)
@given(seed=SEEDS)
def test_one_step_from_a_random_state(controller, seed):
    rng = np.random.default_rng(seed)
    sc = _full_scenario(controller)
    a, b = ReferenceSimulation(sc), Simulation(sc)
    a.run(rng.integers(1, 300))  # some history, adaptation, maybe a recovery
    a.q = a.q + rng.uniform(-0.5, 0.5, a.q.shape)
    a.dq = a.dq + rng.uniform(-1, 1, a.dq.shape)
    a.set_handle(rng.uniform(-0.5, 0.5, 3), float(rng.uniform(50, 400)))
    nn = getattr(a.ref, "nn", None)
    # the same state in the compiled simulation: the loop's two arrays, the law's state
    # (the reference keeps its own) and the generator that refills the channel's draws
    b.F[:], b.I[:] = a.F, a.I
    b.controller.counts[:] = np.stack([a.ref.barrier_clamps, a.ref.robust_capped], axis=1)
    if nn is not None:
        nn.W[:] = rng.uniform(-1, 1, nn.W.shape)
        nn.psi[:] = rng.uniform(0, 5, 2)
        b.controller.W[:], b.controller.psi[:] = nn.W, nn.psi
    b.channel.stream.rng.bit_generator.state = a.channel.stream.rng.bit_generator.state
    for _ in range(3):
        ra, rb = a.step().copy(), b.step().copy()
        close(ra, rb)
    # the compiled step refills the channel's random blocks at the end of the step that ran
    # them low, the reference at the start of the next: the same draws, one call apart
    a.channel.stream.refill_if_low(*a.channel.draws_per_step())
    for name, view in a._f.items():  # the state blocks; scratch is the kernel's own
        if name not in SCRATCH:
            close(view, b._f[name])
    assert np.array_equal(a.I[N_OFFSETS:], b.I[N_OFFSETS:])  # the state (I begins with O)
    if nn is not None:
        close(b.controller.W, nn.W)
        close(b.controller.psi, nn.psi)


def test_the_state_is_the_loop_arrays_and_the_law_state():
    """Half a run, its state (F, I, the law's z and the channel's generator) copied into a
    fresh simulation, and the other half there: the whole run bit for bit."""
    sc = _full_scenario("proposed").with_duration(1.0)
    whole = Simulation(sc)
    whole.run(1000)
    first = Simulation(sc)
    first.run(500)
    second = Simulation(sc)
    second.F[:], second.I[:] = first.F, first.I
    second.controller.z[:] = first.controller.z
    second.channel.stream.rng.bit_generator.state = first.channel.stream.rng.bit_generator.state
    second.run(500)
    assert np.array_equal(whole.I, second.I)
    assert np.array_equal(whole.controller.z, second.controller.z)
    for name, view in whole._f.items():
        if name not in SCRATCH:
            assert np.array_equal(view, second._f[name], equal_nan=True), name


# --- whole runs -----------------------------------------------------------------------------
def _run(sc: Scenario, reference: bool):
    sim, rec, err = simulate(sc, sim=ReferenceSimulation(sc) if reference else Simulation(sc))
    return rec.arrays(), rec.meta, err


def _same_run(sc: Scenario) -> None:
    a, meta_a, err_a = _run(sc, True)
    b, meta_b, err_b = _run(sc, False)
    assert err_a == err_b
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-9, err_msg=name)
    ma, mb = run_metrics(a, meta_a), run_metrics(b, meta_b)
    assert ma == mb
    for key in ("barrier_clamps", "robust_capped", "recoveries"):
        assert meta_a[key] == meta_b[key]


def test_paper_sim_proposed_whole_run_equals_the_reference():
    """The first 8 s of the paper's run: its transient, reaching and sliding phases; the
    whole 20 s run is compared bit for bit against main by the digests."""
    _same_run(load_scenario("paper_sim").with_duration(8.0))


@pytest.mark.parametrize("controller", ["nftsm", "p_d", "pd_d"])
def test_paper_sim_other_laws_equal_the_reference(controller):
    _same_run(load_scenario("paper_sim").with_controller(controller).with_duration(6.0))


@pytest.mark.parametrize("recovery", ["none", "reseed"])
def test_every_feature_equals_the_reference(recovery):
    _same_run(_full_scenario("proposed", recovery).with_duration(3.0))


def test_three_dof_experiment_equals_the_reference():
    _same_run(load_scenario("paper_exp_600ms").with_duration(2.0))


@pytest.mark.parametrize("preset", ["so101", "ur5_600ms"])
def test_real_arms_equal_the_reference(preset):
    """URDF effort limits as the saturation, position limits as stops, armature."""
    _same_run(load_scenario(preset).with_duration(1.0))


def test_a_cartesian_human_force_equals_the_reference():
    """F_h = J^T f sin(2 pi f t) at the master's end effector ([human] cartesian_sine; the
    constant kind is the same code with the sine's factor 1), on the UR5e."""
    import dataclasses

    from teleop_live.spec.scenario import HumanSection

    sc = load_scenario("ur5_600ms").with_duration(1.0)
    human = HumanSection(kind="cartesian_sine", force=(5.0, -3.0, 2.0), frequency=0.5)
    _same_run(dataclasses.replace(sc, human=human))


@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_a_multisine_human_force_equals_the_reference(space):
    """F_h = bias + force sum_i sin(2 pi f_i t + phi_i) ([human] multisine): per joint on the
    sandbox's 2-DOF arms (Schroeder's phases), and J^T f at the UR5e's end effector (random
    phases)."""
    if space == "joint":
        sc = load_scenario("sandbox").with_duration(1.0)
        human = HumanSection(kind="multisine", force=(0.5,), bias=(0.2, -0.1), count=12)
    else:
        sc = load_scenario("ur5_600ms").with_duration(1.0)
        human = HumanSection(
            kind="multisine", space="cartesian", force=(3.0, -2.0, 1.0), bias=(1.0, 0.0, 2.0),
            f_min=0.2, f_max=8.0, count=12, period=5.0, phases="random", seed=3,
        )  # fmt: skip
    _same_run(dataclasses.replace(sc, human=human))


def test_a_push_into_the_wall_equals_the_reference():
    """The wall preset's first 2.5 s: a hand's cartesian_profile push (F_h = J^T f(t), f
    piecewise linear), the slave reaching the stiff wall at 1.86 s. Under the paper's law:
    the reference's P+d takes its gains as given, not the derived defaults the preset's
    p_d runs with (teleop_live/controllers/p_damping.py)."""
    _same_run(load_scenario("wall").with_controller("proposed").with_duration(2.5))


def test_an_arm_with_a_mimic_joint_equals_the_reference():
    """pinocchio's ABA has no mimic joints: that arm's forward dynamics solves with M."""
    from pathlib import Path

    from teleop_live.spec.scenario import scenario_from_dict

    urdf = Path(__file__).parent / "urdf" / "real_arm.urdf"
    sc = scenario_from_dict(
        {
            "scenario": {"name": "mimic", "duration": 1.0},
            "robot": {"urdf": str(urdf)},
            "initial": {"q_m": [0.2, 0.3, 0.4, 0.0, 0.1], "q_s": [0.1, 0.2, 0.3, 0.0, 0.2]},
            "channel": {"T_m": 0.1, "T_s": 0.1},
        }
    )
    _same_run(sc)


def test_live_changes_mid_run_equal_the_reference():
    """The commands a user sends (delays, the demo motion off and on, the handle, gains, the
    reference lag off and on, envelope, torque limit) applied at the same steps in both backends."""
    sc = load_scenario("sandbox").with_duration(4.0)
    sims = [ReferenceSimulation(sc), Simulation(sc)]
    rows = [[], []]
    for k in range(4000):
        for sim, out in zip(sims, rows, strict=True):
            if k == 500:
                sim.set_channel(T_m=0.6, max_delay_rate=0.4)
            if k == 900:
                sim.set_script(False)
            if k == 1300:
                sim.set_handle(np.array([0.4, 0.0, 0.35]), 150.0)
            if k == 1800:
                sim.set_script(True)  # still overridden by the handle until it is released
            if k == 2200:
                sim.set_handle(None)
            if k == 2600:
                sim.set_gains({"K1": 60.0})
            if k == 2800:
                sim.set_gains({"ref_lag": 0.0})  # the reference lag off, then on again
            if k == 2900:
                sim.set_gains({"ref_lag": 0.25})
            if k == 3000:
                sim.set_envelope(k0=0.8, k_inf=0.05, l=2.0)
            if k == 3400:
                sim.set_torque_limit(8.0)
            out.append(sim.step().copy())
    np.testing.assert_array_equal(np.array(rows[0]), np.array(rows[1]))


# --- one side of a split deployment -----------------------------------------------------------
def _feed(sims, source, k, rng, pending, side):
    """Hand the other arm's sample of step k (from a two-sided run) to the one-sided sims, as
    a network would: late (0-40 steps), some lost, duplicated or overtaken; the same calls
    in every sim."""
    other = 1 - side
    sample = source.channel.ring[k % source.channel.capacity, other, : source.sample_width].copy()
    if rng.uniform() > 0.05:  # 5 % lost
        pending.append((k + int(rng.integers(0, 40)), k, sample))
        if rng.uniform() < 0.05:  # duplicated
            pending.append((k + int(rng.integers(0, 60)), k, sample))
    pending.sort(key=lambda p: p[0])
    results = []
    while pending and pending[0][0] <= k:
        _, j, x = pending.pop(0)
        results.append([sim.receive(j, x) for sim in sims])
    return results


@pytest.mark.parametrize("controller", ["proposed", "nftsm", "p_d", "pd_d"])
@pytest.mark.parametrize("side", ["master", "slave"])
def test_one_side_equals_the_reference(controller, side):
    """Both backends on one side of a split: the delivery capped at the newest sample
    received, late, lost, duplicated and reordered samples, the safe law on and off."""
    sc = _full_scenario(controller).with_duration(1.5)
    source = Simulation(sc)
    a, b = ReferenceArmSimulation(sc, side=side), ArmSimulation(sc, side=side)
    rng = np.random.default_rng(7)
    pending: list = []
    outcomes = set()
    rows = [[], []]
    for k in range(1500):
        if k in (400, 900):
            a.set_link_safe(True), b.set_link_safe(True)
        if k in (600, 1100):
            a.set_link_safe(False), b.set_link_safe(False)
            a.restart_envelope(), b.restart_envelope()
        rows[0].append(a.step().copy())
        rows[1].append(b.step().copy())
        source.step()
        for got in _feed((a, b), source, k, rng, pending, a.side):
            assert got[0] == got[1]
            outcomes.add(got[0])
    assert {"ok", "duplicate", "out_of_order"} <= outcomes
    np.testing.assert_array_equal(np.array(rows[0]), np.array(rows[1]))
    assert np.array_equal(a.I[N_OFFSETS:], b.I[N_OFFSETS:])  # the state (I begins with O)
    for name, view in a._f.items():
        if name not in SCRATCH:
            assert np.array_equal(view, b._f[name], equal_nan=True), name


def test_two_sides_equal_the_single_process_run():
    """A master and a slave simulation exchanging their samples after each step (a link
    faster than the delays) give the single-process run bit for bit, in both backends."""
    sc = load_scenario("sandbox").with_duration(2.0)
    full = Simulation(sc)
    ref = np.array([full.step().copy() for _ in range(2000)])
    layout = full.layout
    for make in (ReferenceArmSimulation, ArmSimulation):
        m, s = make(sc, side="master"), make(sc, side="slave")
        cap = m.channel.capacity
        rows = []
        for k in range(2000):
            rows.append((m.step().copy(), s.step().copy()))
            width = m.sample_width
            assert s.receive(k, m.channel.ring[k % cap, 0, :width]) == "ok"
            assert m.receive(k, s.channel.ring[k % cap, 1, :width]) == "ok"
        for pair, own in ((0, "m"), (1, "s")):
            got = np.array([r[pair] for r in rows])
            names = [b[pair] for b in BLOCKS if len(b) == 2] + ["Ts" if own == "m" else "Tm"]
            for name in names:
                np.testing.assert_array_equal(got[:, layout[name]], ref[:, layout[name]], name)
            other = [b[1 - pair] for b in BLOCKS if len(b) == 2]
            for name in other:  # the other side's half of a one-sided row is zero
                assert not got[:, layout[name]].any(), name
