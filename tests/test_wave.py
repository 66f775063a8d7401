"""Wave variables (teleop_live/controllers/wave.py): the compiled law equals its numpy reference
through the whole loop (payload, sensor and all), and the channel it makes is passive: the
energy stored in the waves in flight never falls below zero, for constant delays 0.01-1 s."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.loop import ReferenceSimulation

from teleop_live.engine.kernel.slots import N_OFFSETS, SCRATCH
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.scenario import (
    EnvironmentSection,
    HumanSection,
    Scenario,
    SensorSection,
    load_scenario,
)


def _scenario(T: float, wall: bool = False, sensor: SensorSection | None = None) -> Scenario:
    sc = load_scenario("sandbox").with_controller("wave").with_duration(3.0)
    return dataclasses.replace(
        sc,
        channel=dataclasses.replace(
            sc.channel, T_m=DelaySpec("constant", T), T_s=DelaySpec("constant", T)
        ),
        human=HumanSection(kind="operator", offset=0.3, amplitude=0.5, omega=3.0, kp=8, kd=0.5),
        # a floor under the slave's swing (the arms move in the x-z plane; start z = 0.35 m)
        environment=EnvironmentSection(
            wall=wall,
            point=(0.0, 0.0, 0.15),
            normal=(0.0, 0.0, 1.0),
            stiffness=20000.0,
            damping=20.0,
        ),  # fmt: skip
        controller=dataclasses.replace(sc.controller, torque_limit=500.0),  # no clipping
        sensor=sensor or SensorSection(),
    )


def test_the_payload_is_the_law_s_and_costs_nothing_to_the_others():
    wave = Simulation(_scenario(0.1))
    assert wave.payload == wave.n  # a wave per joint
    other = Simulation(load_scenario("sandbox"))
    assert other.payload == 0 and not other.controller.ports


def test_a_whole_run_equals_the_reference():
    """Wall, hand, a noisy filtered sensor read at 200 Hz: rows and the law's state."""
    sc = _scenario(0.05, wall=True, sensor=SensorSection(noise=0.3, bias=0.1, cutoff=30, rate=200))
    a, b = ReferenceSimulation(sc), Simulation(sc)
    for _ in range(1500):
        np.testing.assert_allclose(a.step(), b.step(), rtol=0, atol=1e-9)
    for name, view in a._f.items():
        if name not in SCRATCH:
            np.testing.assert_allclose(view, b._f[name], rtol=0, atol=1e-9, err_msg=name)
    assert np.array_equal(a.I[N_OFFSETS:], b.I[N_OFFSETS:])
    np.testing.assert_allclose(a.ref.filtered, b.controller.z, rtol=0, atol=1e-9)
    assert np.abs(b.sensed).max() > 0.0 and np.abs(b.sent).max() > 0.0


def test_one_step_from_a_random_state_equals_the_reference():
    rng = np.random.default_rng(7)
    sc = _scenario(0.02, wall=True)
    a, b = ReferenceSimulation(sc), Simulation(sc)
    a.run(200)
    a.q = a.q + rng.uniform(-0.3, 0.3, a.q.shape)
    a.dq = a.dq + rng.uniform(-1, 1, a.dq.shape)
    b.F[:], b.I[:] = a.F, a.I
    b.controller.z[:] = a.ref.filtered
    b.channel.stream.rng.bit_generator.state = a.channel.stream.rng.bit_generator.state
    for _ in range(3):
        np.testing.assert_allclose(a.step(), b.step(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a._f["sent"], b._f["sent"], rtol=1e-12, atol=1e-12)


def _channel_energy(sim: Simulation, steps: int) -> tuple[np.ndarray, float, float]:
    """E_ch(k) from the waves each side sent and received, the largest mismatch of the
    master port's power q'_m F_m (F_m from the torque) against 1/2 (|u|^2 - |v_f|^2) (v_f the
    received wave low-passed, what the port solves with), and the largest wall force, N."""
    n, dt = sim.n, sim.dt
    other = sim._f["other"]
    energy = np.empty(steps)
    E, worst, push = 0.0, 0.0, 0.0
    for k in range(steps):
        dq_m = sim.dq[0].copy()
        G = sim.nominal[0].gravity(sim.q[0])
        row = sim.step()
        u_m, v_s = sim.sent[0], sim.sent[1]
        v_m, u_s = other[0, 3 * n : 4 * n], other[1, 3 * n : 4 * n]
        master = 0.5 * (u_m @ u_m - v_m @ v_m)  # power into the channel at the master
        slave = 0.5 * (u_s @ u_s - v_s @ v_s)  # and out of it at the slave
        E += dt * (master - slave)
        energy[k] = E
        F_m = G - row[sim.layout["taum"]]  # tau_m = -F_m + G_o(q_m)
        v_f = sim.controller.z[0]  # the wave the master's port solves with (low-passed)
        worst = max(worst, abs(dq_m @ F_m - 0.5 * (u_m @ u_m - v_f @ v_f)))
        push = max(push, float(np.linalg.norm(sim.fe_cart)))
    return energy, worst, push


@pytest.mark.parametrize("T", [0.01, 0.05, 0.2, 0.5, 1.0])
def test_the_channel_stores_energy_never_below_zero(T):
    sim = Simulation(_scenario(T, wall=True))
    energy, worst, push = _channel_energy(sim, 3000)
    scale = max(np.abs(energy).max(), 1e-12)
    assert energy.min() >= -1e-12 * scale - 1e-15, (energy.min(), scale)
    assert energy.max() > 1e-4  # waves did cross: the test could fail
    assert worst < 1e-9  # the port's power is the waves' (the torque is the law's F)
    assert push > 1.0  # the slave met the floor


def test_a_stiff_wall_across_half_a_second():
    """The wall preset (20 kN/m, 0.5 s each way, a hand that pushes 3 s and lets go): nothing
    diverges, and the slave comes to rest after the release. Waves hold no position: under the
    plant's 10 % heavier links the uncompensated gravity lets both arms sink (damped by b)
    until they hang at rest, about 16 s in (docs/controllers.md)."""
    sim = Simulation(load_scenario("wall").with_controller("wave").with_duration(20.0))
    late = 0.0
    for k in range(20000):
        sim.step()
        assert np.abs(sim.q).max() < 4.0  # bounded
        if k >= 19000:
            late = max(late, float(np.abs(sim.dq[1]).max()))
    assert late < 0.01, late
