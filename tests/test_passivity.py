"""The passivity observer (teleop_live/engine/passivity.py): what the live loop sums step by step
is the recording's sum, the wall (a passive environment) never gives back more than it took,
and a reset zeroes both ports."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_live.engine.kernel.warm import MODE_ENV
from teleop_live.engine.passivity import PassivityObserver, port_energy
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import load_scenario

STEPS = 4000  # 4 s of the wall preset: the push, the contact (from ~1.2 s), the release at 3.15 s


@pytest.fixture(scope="module")
def wall_run() -> tuple[Simulation, np.ndarray, np.ndarray]:
    """The wall preset under p_d, observed after each step as the live loop does: the
    simulation, its rows (STEPS, width) and (PO_m, PO_s) after each step (STEPS, 2)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(MODE_ENV, "interpret")  # the same numbers, no compile: a short run
        sim = Simulation(load_scenario("wall").with_controller("p_d"))
        rows, po = [], []
        for _ in range(STEPS):
            rows.append(sim.step().copy())
            sim.passivity.observe()
            po.append((sim.passivity.po_m, sim.passivity.po_s))
    return sim, np.array(rows), np.array(po)


def test_the_live_sums_are_the_recordings(wall_run):
    sim, rows, po = wall_run
    L = sim.layout
    po_m = port_energy(rows[:, L["fh"]], rows[:, L["dqm"]], sim.dt)
    po_s = -port_energy(rows[:, L["fe"]], rows[:, L["dqs"]], sim.dt)
    np.testing.assert_allclose(po[:, 0], po_m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(po[:, 1], po_s, rtol=1e-12, atol=1e-15)


def test_the_hand_puts_energy_in_and_the_wall_gives_none_back(wall_run):
    """The hand pushes the master 10 N along its motion: energy in at the master's port. The
    slave presses into the wall: the wall takes energy (PO_s < 0) and, a spring-damper from
    rest, never gives back more than it took (PO_s <= 0 at every step)."""
    sim, rows, po = wall_run
    touching = np.abs(rows[:, sim.layout["fe"]]).max(axis=1) > 0.0
    assert touching.any() and not touching[:1000].any()
    assert po[-1, 0] > 0.5  # J: some 10 N over a few cm
    assert (po[~touching.cumsum().astype(bool), 1] == 0.0).all()  # nothing before the contact
    assert po[-1, 1] < -1e-4 and po[:, 1].max() <= 0.0


def test_a_reset_zeroes_both_ports(wall_run):
    sim, _, po = wall_run
    assert sim.passivity.po_m == po[-1, 0] != 0.0
    sim.reset()
    assert (sim.passivity.po_m, sim.passivity.po_s) == (0.0, 0.0)


def test_the_observer_reads_the_rows_blocks():
    """One step by hand: PO_m += dt fh . dqm, PO_s -= dt fe . dqs, from views of the row."""
    layout = {"fh": slice(0, 2), "dqm": slice(2, 4), "fe": slice(4, 6), "dqs": slice(6, 8)}
    row = np.zeros(8)
    observer = PassivityObserver(row, layout, dt=0.01)
    row[:] = [1.0, 2.0, 3.0, 4.0, 0.5, 1.0, 2.0, 1.0]  # written after: the views see it
    observer.observe()
    assert observer.po_m == pytest.approx(0.01 * (1 * 3 + 2 * 4))
    assert observer.po_s == pytest.approx(-0.01 * (0.5 * 2 + 1.0 * 1))
    observer.observe()
    assert observer.po_m == pytest.approx(0.22)
