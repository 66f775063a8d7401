"""The 4-channel architecture and model-mediated teleoperation (teleop_live/controllers/
four_channel.py, mmt.py): equal to their numpy references, and what each shows against a stiff
wall (docs/controllers.md, "The field's laws").

The contact runs use the sandbox's 2-DOF arms with the nominal model exact (mass and inertia
scale 1): a planar arm on a frictionless wall slides along it under any unbalanced gravity, and
the force comparisons need the arms at rest.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.loop import ReferenceSimulation

from teleop_live.engine.simulation import Simulation
from teleop_live.run.metrics import run_metrics
from teleop_live.run.runner import simulate
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.scenario import (
    EnvironmentSection,
    HumanSection,
    InitialSection,
    Scenario,
    load_scenario,
)

STIFF = 20000.0
"""N/m, the wall of every run here."""


def contact(
    law: str,
    T: float,
    *,
    force: tuple[float, float, float] = (15.0, 0.0, 0.0),
    wall_x: float = 0.56,
    duration: float = 8.0,
    exact: bool = True,
    **gains: float,
) -> Scenario:
    """The sandbox's arms from the same pose, a wall of STIFF at x = wall_x (normal -x), a
    constant Cartesian hand, T each way."""
    sc = load_scenario("sandbox").with_controller(law).with_duration(duration)
    if exact:
        sc = dataclasses.replace(
            sc, plant=dataclasses.replace(sc.plant, mass_scale=(1.0,), inertia_scale=(1.0,))
        )
    if gains:
        sc = dataclasses.replace(
            sc, gains={**sc.gains, law: dataclasses.replace(sc.gains_for(law), **gains)}
        )
    q = sc.initial.q_m
    return dataclasses.replace(
        sc,
        initial=InitialSection(q_m=q, q_s=q),
        channel=dataclasses.replace(
            sc.channel, T_m=DelaySpec("constant", T), T_s=DelaySpec("constant", T)
        ),
        environment=EnvironmentSection(
            wall=True, point=(wall_x, 0.0, 0.0), normal=(-1.0, 0.0, 0.0), stiffness=STIFF,
            damping=50.0,
        ),
        human=HumanSection(kind="cartesian", force=force),
    )  # fmt: skip


def rows(sc: Scenario, steps: int, release: int | None = None) -> tuple[Simulation, np.ndarray]:
    sim = Simulation(sc)
    out = []
    for k in range(steps):
        if k == release:
            sim.set_script(False)
        out.append(sim.step().copy())
    return sim, np.array(out)


# --- 1. the compiled laws against their references ----------------------------------------------
def _same_run(sc: Scenario, rtol: float = 0.0) -> None:
    (_, a, ea), (_, b, eb) = (
        simulate(sc, sim=ReferenceSimulation(sc)),
        simulate(sc, sim=Simulation(sc)),
    )
    assert (ea is None) == (eb is None)
    arr_a, arr_b = a.arrays(), b.arrays()
    for name in arr_a:
        np.testing.assert_allclose(arr_a[name], arr_b[name], rtol=rtol, atol=1e-9, err_msg=name)
    ma, mb = run_metrics(arr_a, a.meta), run_metrics(arr_b, b.meta)
    if rtol == 0.0:
        assert ma == mb
    else:
        for side in ma:
            want = mb[side]
            assert ma[side] == (pytest.approx(want, rel=rtol) if isinstance(want, dict) else want)


@pytest.mark.parametrize("law", ["four_channel", "mmt"])
def test_whole_run_equals_the_reference(law):
    """2 s through the wall with a Cartesian hand and 0.1 s each way (the model error of the
    sandbox kept). MMT to 1e-9 relative (measured: 1e-10 relative, 4e-8 absolute, on q'' of
    ~2000 rad/s^2 when the first model arrives): the estimate of k from millimetres of
    penetration amplifies the last bits of the sensed end-effector force (Gram-Schmidt in the
    step, Householder in tests/oracle/ports.py; dk / dx ~ k / depth ~ 1e7)."""
    force = (15.0, 0.0, -3.0) if law == "four_channel" else (3.0, 0.0, 0.0)
    sc = contact(law, 0.1, force=force, wall_x=0.53, duration=2.0, exact=False)
    _same_run(sc, rtol=1e-9 if law == "mmt" else 0.0)


def _mmt_state(ref) -> np.ndarray:
    """The reference MMT's state in the compiled law's z layout (the slave's row)."""
    return np.concatenate([
        ref.P.ravel(), ref.theta, ref.n_hat, [ref.c_hat, ref.k_hat, ref.s0, ref.steps]
    ])  # fmt: skip


@pytest.mark.parametrize("law", ["four_channel", "mmt"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_step_from_a_random_state(law, seed):
    rng = np.random.default_rng(seed)
    sc = contact(law, 0.05, force=(8.0, 0.0, -2.0), wall_x=0.53, duration=2.0, exact=False)
    a, b = ReferenceSimulation(sc), Simulation(sc)
    a.run(int(rng.integers(300, 600)))  # into contact: the estimate has started
    a.q = a.q + rng.uniform(-0.05, 0.05, a.q.shape)
    a.dq = a.dq + rng.uniform(-0.5, 0.5, a.dq.shape)
    b.F[:], b.I[:] = a.F, a.I
    if law == "mmt":
        b.controller.z[1] = _mmt_state(a.ref)
    for _ in range(3):
        np.testing.assert_allclose(a.step(), b.step(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.sent, b.sent, rtol=1e-12, atol=1e-12)
    if law == "mmt":
        np.testing.assert_allclose(_mmt_state(a.ref), b.controller.z[1], rtol=1e-12, atol=1e-9)


# --- 2. four_channel: force tracking, and where the delay breaks it -----------------------------
def test_four_channel_tracks_the_force_at_zero_delay():
    """At T_m = T_s = 0 (the previous step's sample) the hand's steady force is F_e."""
    sim, R = rows(contact("four_channel", 0.0), 6000)
    L = sim.layout
    fh, fe = R[-1000:, L["fh"]].mean(0), R[-1000:, L["fe"]].mean(0)
    assert np.linalg.norm(fe) > 1.0  # in contact
    assert np.linalg.norm(fh - fe) <= 0.05 * np.linalg.norm(fh)


def _unstable(law: str, T: float, **gains: float) -> bool:
    """Whether a contact run's wall torque swings on (its spread over 6-8 s at least 0.7 of
    that over 3-5 s, and above 1 N m), or it diverges."""
    try:
        sim, R = rows(contact(law, T, **gains), 8000)
    except Exception:  # diverged (the step raises)
        return True
    fe = R[:, sim.layout["fe"]]
    early, late = np.linalg.norm(fe[3000:5000].std(0)), np.linalg.norm(fe[6000:8000].std(0))
    return late > 1.0 and late >= 0.7 * early


def test_four_channel_loses_stability_with_delay():
    """With a = 0.6 of the arms' impedance fed forward, stable at zero delay, swinging for
    good at 0.1 s (measured: docs/controllers.md); with the default a = 0.5 stable at 0.5 s."""
    assert not _unstable("four_channel", 0.0, accel=0.6)
    assert _unstable("four_channel", 0.1, accel=0.6)
    assert not _unstable("four_channel", 0.5)


def test_four_channel_ideal_impedance_is_not_proper():
    """a = 1 (the whole Z s fed forward, C1 = Zs + Cs, C4 = -(Zm + Cm)) swings even at T = 0."""
    assert _unstable("four_channel", 0.0, accel=1.0)


# --- 3. mmt: the estimate and the rendered force -----------------------------------------------
def test_mmt_estimates_the_wall_and_renders_its_force():
    sim = Simulation(contact("mmt", 0.1, force=(3.0, 0.0, 0.0), wall_x=0.53, duration=4.0))
    first, converged, k_hat = None, None, []
    fe, fr = [], []
    for k in range(4000):
        sim.step()
        if first is None and np.linalg.norm(sim.fe_cart) > 0.0:
            first = k
        k_hat.append(sim.controller.z[1][10])
        fe.append(np.linalg.norm(sim.fe_cart))
        fr.append(np.linalg.norm(sim.sent[0][:3]))
    assert first is not None
    k_hat = np.array(k_hat)
    near = np.abs(k_hat - STIFF) <= 0.1 * STIFF
    stays = np.flatnonzero(~near)  # the last step at which it was off by more than 10 %
    converged = (stays[-1] + 1) if stays.size else 0
    assert (converged - first) * sim.dt <= 1.0
    fe_s, fr_s = np.mean(fe[-1000:]), np.mean(fr[-1000:])  # steady contact
    assert fe_s > 1.0
    assert abs(fr_s - fe_s) <= 0.1 * fe_s


# --- 4. a stiff wall across 0.5 s each way -----------------------------------------------------
@pytest.mark.parametrize("law", ["four_channel", "mmt"])
def test_a_stiff_wall_across_half_a_second(law):
    """A hand that pushes for 3 s and lets go; report whether the run diverges and whether the
    slave comes to rest (the numbers: docs/controllers.md). MMT stays bounded."""
    force = (3.0, 0.0, 0.0) if law == "mmt" else (15.0, 0.0, 0.0)
    sc = contact(law, 0.5, force=force, wall_x=0.53, duration=7.0)
    try:
        sim, R = rows(sc, 7000, release=3000)
    except Exception as exc:  # diverged (the step raises)
        assert law != "mmt", exc
        return
    dqs = np.abs(R[-500:, sim.layout["dqs"]]).max()
    print(f"{law}: bounded, slave |q's| over the last 0.5 s at most {dqs:.3g} rad/s")
    assert np.isfinite(R).all()
    if law == "mmt":
        assert np.abs(R[:, sim.layout["qs"]]).max() < 10.0
