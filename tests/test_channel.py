"""The channel: delivered delays, history at rest, loss, jitter, live delay changes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teleop_live.channel import Channel, DelaySpec
from teleop_live.errors import ConfigError
from teleop_live.recording import read_recording
from teleop_live.runner import simulate
from teleop_live.scenario import load_scenario

DT = 1e-3


def _drive(ch, steps, t0=0):
    """Push a ramp q = step index; return the delivered sample index per step and side."""
    got = []
    for k in range(t0, t0 + steps):
        out, ages = ch.deliver(k, k * DT)
        got.append((out[:, 0].copy(), ages.copy()))
        ch.push(k, np.full((2, 1), float(k)), np.zeros((2, 1)), np.zeros((2, 1)))
    return got


def test_constant_delay_and_initial_rest():
    ch = Channel(
        1, DT, np.array([[5.0], [7.0]]), (DelaySpec("constant", 0.05), DelaySpec("constant", 0.02))
    )
    got = _drive(ch, 200)
    # Before the delay has elapsed each side sees the other's initial state.
    assert got[10][0].tolist() == [7.0, 5.0]
    for k in (100, 150, 199):
        received, ages = got[k]
        assert received[1] == k - 50  # slave receives the master's sample of t - T_m
        assert received[0] == k - 20  # master receives the slave's sample of t - T_s
        np.testing.assert_allclose(ages, [0.02, 0.05])


def test_time_varying_delay_within_one_step():
    spec = DelaySpec("sine", 0.1, 0.05, 2.0)
    ch = Channel(1, DT, np.zeros((2, 1)), (spec, spec))
    got = _drive(ch, 2000)
    for k in range(300, 2000, 37):
        T = 0.1 + 0.05 * np.sin(2 * np.pi * 2.0 * k * DT)
        assert abs(got[k][1][1] - T) <= DT + 1e-12
        assert got[k][0][1] == pytest.approx(k - round(got[k][1][1] / DT))


def test_random_walk_stays_in_bounds():
    spec = DelaySpec("random_walk", 0.2, step=0.5, lower=0.1, upper=0.3)
    ch = Channel(1, DT, np.zeros((2, 1)), (spec, spec), seed=3)
    ages = np.array([a for _, a in _drive(ch, 3000)])
    assert ages.min() >= 0.1 - DT and ages.max() <= 0.3 + DT
    assert ages[:, 1].std() > 0.01  # it does wander


def test_loss_holds_last_sample_and_jitter_never_reorders():
    spec = DelaySpec("constant", 0.01)
    ch = Channel(1, DT, np.zeros((2, 1)), (spec, spec), jitter=(0.02, 0.0), loss=(0.3, 0.0), seed=1)
    got = _drive(ch, 3000)
    seen = np.array([g[0][1] for g in got[100:]])
    assert (np.diff(seen) >= 0).all()  # newest-wins: never older than what was delivered
    assert (np.diff(seen) == 0).mean() > 0.2  # losses and jitter hold samples
    ages = np.array([g[1][1] for g in got[100:]])
    assert ages.min() >= 0.01 - 1e-12


def test_live_delay_change_is_exactly_the_new_delay():
    ch = Channel(1, DT, np.zeros((2, 1)), (DelaySpec("constant", 0.1),) * 2)
    _drive(ch, 500)
    ch.set_delay(0, DelaySpec("constant", 0.3))
    got = _drive(ch, 10, t0=500)
    assert got[0][0][1] == 500 - 300
    ch.set_delay(0, DelaySpec("constant", 0.05))
    got = _drive(ch, 10, t0=510)
    assert got[0][0][1] == 510 - 50


def test_bad_delay_specs():
    with pytest.raises(ConfigError, match="value must be >= 0"):
        DelaySpec("constant", -0.1)
    with pytest.raises(ConfigError, match="kind must be constant, sine or random_walk"):
        DelaySpec("gaussian", 0.1)


@pytest.mark.parametrize(
    "T_s",
    [
        DelaySpec("constant", 0.25),
        DelaySpec("sine", 0.3, 0.1, 0.7),
        DelaySpec("random_walk", 0.2, step=0.3, lower=0.1, upper=0.4),
    ],
)
def test_recording_error_is_rebuilt_from_own_history(tmp_path, T_s):
    """e_m(t) = q_m(t) - q_s(t - T_s(t)) with q_s from the same recording."""
    sc = load_scenario("paper_sim").with_controller("p_d").with_duration(2.0)
    sc = dataclasses.replace(
        sc, channel=dataclasses.replace(sc.channel, T_s=T_s, T_m=DelaySpec("constant", 0.1))
    )
    out = tmp_path / "run.npz"
    simulate(sc, out)
    a, meta = read_recording(out)
    t = a["t"]
    dt = meta["sim"]["dt"]
    idx = np.rint((t - a["Ts"]) / dt).astype(int)
    qs_then = np.where((idx >= 0)[:, None], a["qs"][np.clip(idx, 0, None)], a["qs"][0])
    np.testing.assert_allclose(a["em"], a["qm"] - qs_then, atol=1e-12)
    idx = np.rint((t - a["Tm"]) / dt).astype(int)
    qm_then = np.where((idx >= 0)[:, None], a["qm"][np.clip(idx, 0, None)], a["qm"][0])
    np.testing.assert_allclose(a["es"], a["qs"] - qm_then, atol=1e-12)
    if T_s.kind == "sine":
        # The delivered delay is the configured one slewed at max_delay_rate, to one step.
        T_cfg = 0.3 + 0.1 * np.sin(2 * np.pi * 0.7 * t)
        rate = meta["channel"]["max_delay_rate"][-1]
        T_del = T_cfg.copy()
        for k in range(1, t.size):
            T_del[k] = T_del[k - 1] + np.clip(T_cfg[k] - T_del[k - 1], -rate * dt, rate * dt)
        assert np.abs(a["Ts"] - T_del).max() <= dt + 1e-9
        if np.abs(T_del - T_cfg).max() > 3 * dt:  # the sine outran the slew somewhere
            assert np.abs(a["Ts"] - T_cfg).max() > 2 * dt
