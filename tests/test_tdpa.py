"""The time-domain passivity approach (teleop_live/controllers/tdpa.py): the compiled law
against its numpy reference (tests/oracle/tdpa.py), the observed energy at each port (>= 0
with the passivity controller, negative without it), the position drift it leaves and a stiff
wall across a long delay.

The scenes are the sandbox's 2-DOF arms starting together, a 20 kN/m wall just beyond the
slave's end effector (x = 0.56 m; it starts at 0.511 m) and a hand pushing the master's end
effector towards it, then letting go. The drift and wall tests use an exact nominal model
(mass and inertia scale 1): with the sandbox's 10 % heavier arms the gravity compensation
leaves a torque that lets both arms sink together after the release, which is the model
error's doing, not the law's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.loop import ReferenceSimulation

from teleop_live.controllers.tdpa import STATE, TdpaController, TdpaGains, tdpa_gains
from teleop_live.engine.kernel.slots import N_OFFSETS, SCRATCH
from teleop_live.engine.simulation import Simulation, SimulationDiverged
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.scenario import EnvironmentSection, HumanSection, Scenario, load_scenario

PUSH = 3.0
"""s: how long the hand pushes before it lets go."""
WALL = EnvironmentSection(
    wall=True, point=(0.56, 0.0, 0.0), normal=(-1.0, 0.0, 0.0), stiffness=20000.0, damping=20.0
)
HAND = HumanSection(kind="cartesian", force=(3.0, 0.0, 0.0))
"""N: the push at the master's end effector, towards the wall."""
W_ROUNDING = -1e-9
"""J: how far below zero rounding may take the observed energy."""
W, ALPHA, E_IN, E_OUT, E_0 = (STATE.index(s) for s in ("W", "alpha", "E_in", "E_out", "E_0"))


def scene(
    T_m: float = 0.2,
    T_s: float | None = None,
    *,
    pc: float = 1.0,
    exact: bool = False,
    together: bool = True,
    human: HumanSection = HAND,
) -> Scenario:
    """The sandbox with tdpa, delays T_m and T_s (T_m if None), the wall and the hand."""
    sc = load_scenario("sandbox").with_controller("tdpa")
    channel = dataclasses.replace(
        sc.channel, T_m=DelaySpec(value=T_m), T_s=DelaySpec(value=T_m if T_s is None else T_s)
    )
    initial = dataclasses.replace(sc.initial, q_s=sc.initial.q_m) if together else sc.initial
    plant = sc.plant
    if exact:
        plant = dataclasses.replace(plant, mass_scale=(1.0,), inertia_scale=(1.0,))
    return dataclasses.replace(
        sc, channel=channel, initial=initial, plant=plant, environment=WALL, human=human,
        gains={**sc.gains, "tdpa": TdpaGains(pc=pc)},
    )  # fmt: skip


def run(sim: Simulation, seconds: float, push: float = PUSH) -> dict[str, np.ndarray]:
    """Step ``sim`` for ``seconds``, the hand letting go at ``push``; per step the row, the
    law's state and the observer recomputed from what the channel delivered, until the end or
    a divergence (``diverged`` then holds its time)."""
    rows, z, delivered = [], [], []
    n, diverged = sim.n, np.inf
    for k in range(round(seconds / sim.dt)):
        if k == round(push / sim.dt):
            sim.set_script(False)
        try:
            rows.append(sim.step().copy())
        except SimulationDiverged:
            diverged = k * sim.dt
            break
        z.append(sim.controller.z.copy())
        delivered.append(sim._f["other"][:, 3 * n + n].copy())  # the other side's E_in
    out = {name: np.array([r[sl] for r in rows]) for name, sl in sim.layout.items()}
    out["z"], out["delivered"] = np.array(z), np.array(delivered)
    out["diverged"] = np.array(diverged)
    return out


# --- 1. the compiled law equals the reference ---------------------------------------------------
def _same(sc: Scenario, steps: int) -> None:
    """The rows, the law's state and the payload sent, step by step, to 1e-9."""
    a, b = ReferenceSimulation(sc), Simulation(sc)
    acted = np.zeros(2, dtype=bool)
    for _ in range(steps):
        np.testing.assert_allclose(a.step(), b.step(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.ref.z, b.controller.z, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.sent, b.sent, rtol=0, atol=1e-9)
        acted |= b.controller.z[:, ALPHA] > 0
    assert acted.all(), "the passivity controller never acted: the comparison misses it"


def _lossy_operator() -> Scenario:
    """The sandbox's demo operator, the arms apart (E_0 > 0), a sine T_s, jitter and loss."""
    sc = scene(0.2, together=False, human=load_scenario("sandbox").human)
    channel = dataclasses.replace(
        sc.channel, T_s=DelaySpec("sine", 0.2, 0.1, 0.7), jitter_m=0.01, loss_m=0.05, loss_s=0.05
    )
    return dataclasses.replace(sc, channel=channel)


@pytest.mark.parametrize(
    "sc", [scene(0.15, 0.25), _lossy_operator()], ids=["cartesian_wall", "operator_apart_lossy"]
)
def test_a_whole_run_equals_the_reference(sc):
    _same(sc, 2000)


def test_one_step_from_a_random_state_equals_the_reference():
    """From random states (positions, velocities, the law's energies, what the channel
    delivers), the PC acting at each port in some of them."""
    acted = np.zeros(2, dtype=int)
    for seed in range(12):
        rng = np.random.default_rng(seed)
        sc = scene(0.1, 0.3, together=False)
        a, b = ReferenceSimulation(sc), Simulation(sc)
        a.run(int(rng.integers(1, 400)))
        a.q = a.q + rng.uniform(-0.5, 0.5, a.q.shape)
        a.dq = a.dq + rng.uniform(-2, 2, a.dq.shape)
        n, ring = a.n, a._f["ring"]  # what the channel delivers next: a random F_s and E_in
        ring[:, :, 3 * n : 4 * n] = rng.uniform(-5, 5, ring[:, :, 3 * n : 4 * n].shape)
        ring[:, :, 4 * n] = rng.uniform(0, 1, ring[:, :, 4 * n].shape)
        a.ref.z[:, E_IN], a.ref.z[:, E_OUT] = rng.uniform(0, 2, (2, 2))  # the own energies
        a.ref.z[1, E_0] = rng.uniform(0, 0.2)
        b.F[:], b.I[:] = a.F, a.I
        b.controller.z[:] = a.ref.z
        b.channel.stream.rng.bit_generator.state = a.channel.stream.rng.bit_generator.state
        ra, rb = a.step().copy(), b.step().copy()
        np.testing.assert_allclose(ra, rb, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a.ref.z, b.controller.z, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a.sent, b.sent, rtol=1e-12, atol=1e-12)
        for name, view in a._f.items():
            if name not in SCRATCH:
                np.testing.assert_allclose(view, b._f[name], rtol=1e-12, atol=1e-12, err_msg=name)
        assert np.array_equal(a.I[N_OFFSETS:], b.I[N_OFFSETS:])
        acted += b.controller.z[:, ALPHA] > 0
    assert (acted > 0).all(), acted


# --- 2. the defining property -----------------------------------------------------------------
@pytest.mark.parametrize("T", [0.05, 0.2, 0.5, 1.0])
def test_the_observed_energy_stays_non_negative_and_goes_negative_without_the_pc(T):
    on = run(Simulation(scene(T)), 6.0)
    z = on["z"]
    assert np.isinf(on["diverged"])
    assert (on["fe"] != 0).any(), "the slave never touched the wall"
    acted = (z[:, :, ALPHA] > 0).any(axis=0)
    assert acted.all(), "the passivity controller never acted at a port"
    low = z[:, :, W].min(axis=0)
    print(f"T = {T} s: min W with the PC (master, slave) = {low[0]:.3g}, {low[1]:.3g} J")
    assert (low >= W_ROUNDING).all()
    # W is what the channel delivered minus what left the port (the observer, recomputed)
    np.testing.assert_allclose(
        z[:, :, W], on["delivered"] + z[:, :, E_0] - z[:, :, E_OUT], rtol=0, atol=1e-12
    )
    assert (np.diff(z[:, :, E_IN], axis=0) >= 0).all()
    assert (np.diff(z[:, :, E_OUT], axis=0) >= 0).all()

    off = run(Simulation(scene(T, pc=0.0)), 6.0)
    low_off = off["z"][:, :, W].min(axis=0)
    assert (off["z"][:, :, ALPHA] == 0).all()
    print(f"T = {T} s: min W without the PC (master, slave) = {low_off[0]:.3g}, {low_off[1]:.3g} J")
    assert low_off.min() < -1e-3


# --- 3. the drift ------------------------------------------------------------------------------
def test_the_position_drift_at_rest_after_contact_and_release_is_reported():
    out = run(Simulation(scene(0.2, exact=True)), 14.0)
    assert np.isinf(out["diverged"]) and (out["fe"] != 0).any()
    last = out["t"][:, 0] >= out["t"][-1, 0] - 1.0
    assert np.abs(out["dqm"][last]).max() < 1e-2 and np.abs(out["dqs"][last]).max() < 1e-2
    drift = np.abs(out["qm"][-1] - out["qs"][-1])
    print(f"drift at rest |q_m - q_s| = {drift} rad")
    assert np.isfinite(drift).all()


# --- 4. a stiff wall across a long delay -------------------------------------------------------
def test_a_stiff_wall_half_a_second_each_way_stays_bounded_and_comes_to_rest():
    out = run(Simulation(scene(0.5, exact=True)), 14.0)
    assert np.isinf(out["diverged"])
    q = np.concatenate((out["qm"], out["qs"]), axis=1)
    assert np.isfinite(q).all() and np.abs(q).max() < 2 * np.pi
    touching = out["fe"].any(axis=1)
    assert touching[: round(PUSH / 0.001)].any(), "no contact while pushing"
    last = out["t"][:, 0] >= out["t"][-1, 0] - 1.0
    rest = np.abs(out["dqs"][last]).max()
    print(
        f"wall 20 kN/m, 0.5 s each way: max |q| = {np.abs(q).max():.3g} rad, "
        f"in contact {touching.mean() * 14.0:.3g} s, max |q'_s| over the last second = "
        f"{rest:.3g} rad/s, min W = {out['z'][:, :, W].min():.3g} J"
    )
    assert rest < 1e-2


# --- the gains -------------------------------------------------------------------------------
def test_the_pc_switched_live_is_the_step_s():
    """The gains command's path (Simulation.set_gains, as the Gains tab sends it): off, the
    observer goes negative; on again, it never falls further (the controller takes out all
    the port's output, min(-W, -P dt), until the other port's input pays the debt back)."""
    sim = Simulation(scene(0.2))
    on = run(sim, 1.0)
    assert (on["z"][:, :, W] >= W_ROUNDING).all()
    sim.set_gains({"pc": 0.0})
    assert sim.controller.params()[0, -1] == 0.0
    off = run(sim, 2.0, push=1.0)
    assert off["z"][:, :, W].min() < -1e-3 and (off["z"][:, :, ALPHA] == 0).all()
    sim.set_gains({"pc": 1.0})
    again = run(sim, 2.0, push=0.0)
    W_again = np.concatenate((off["z"][-1:, :, W], again["z"][:, :, W]))
    assert (np.diff(W_again, axis=0) >= -1e-12).all()
    assert (again["z"][:, :, ALPHA] > 0).any()


def test_the_gains_are_derived_from_the_arm_and_kept_when_given():
    sim = Simulation(scene())
    law = sim.controller
    assert isinstance(law, TdpaController)
    n = sim.n
    g = law.gains_per_joint()
    assert g.shape == (2 * n + 1,) and (g[: 2 * n] > 0).all() and g[2 * n] == 1.0
    m = np.diagonal(law.context.mass, axis1=1, axis2=2).max(axis=0)
    np.testing.assert_allclose(g[n : 2 * n], 2.0 * np.sqrt(m * g[:n]))  # critical damping
    given = tdpa_gains(TdpaGains(Kp=7.0, Kd=0.5, pc=0.0), law.context, n, sim.dt)
    np.testing.assert_array_equal(given, [7.0] * n + [0.5] * n + [0.0])
    assert "tdpa: Kp = [" in (law.note() or "")
    with pytest.raises(Exception, match="pc"):
        TdpaGains(pc=1.5)
