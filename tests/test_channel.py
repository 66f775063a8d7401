"""The channel: delivered delays, history at rest, loss, jitter, live delay changes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from teleop_live.core.errors import ConfigError
from teleop_live.run.recordings.npz import read_recording
from teleop_live.run.runner import simulate
from teleop_live.spec.channel import Channel, DelaySpec
from teleop_live.spec.scenario import load_scenario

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
    with pytest.raises(ConfigError, match="kind must be constant, sine, random_walk or trace"):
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


# --- one side of a split: samples from the network -----------------------------------------
def _slave_side(T=0.02, lead=100):
    """The slave's channel: it receives the master's samples (direction 0), delay T."""
    return Channel(
        1, DT, np.array([[5.0], [7.0]]), (DelaySpec("constant", T), DelaySpec("constant", 0.0)),
        side=1, lead=lead,
    )  # fmt: skip


def _sample(j):
    return np.array([float(j), 0.0, 0.0])  # q = the step index


def test_delivery_is_capped_at_the_newest_sample_received():
    ch = _slave_side()
    for j in range(100):
        assert ch.receive(0, j, j + 1, _sample(j)) == "ok"
    out, ages = ch.deliver(130, 0.130)
    assert out[1, 0] == 99  # the sample T ago (110) has not arrived: the newest is held
    assert ages[1] == pytest.approx(0.031)  # and its age is its data's: 130 - 99 steps
    assert out[0, 0] == 7.0 and ages[0] == 0.0  # the master's row: nothing delivered here
    for j in range(100, 130):
        ch.receive(0, j, 131, _sample(j))
    out, ages = ch.deliver(131, 0.131)
    assert out[1, 0] == 111 and ages[1] == pytest.approx(0.020)  # the delay model again


def test_bad_samples_are_dropped_or_held_never_applied_out_of_order():
    ch = _slave_side(T=0.0)
    assert ch.receive(0, 0, 1, _sample(0)) == "ok"
    assert ch.receive(0, 5, 6, _sample(5)) == "ok"  # 1-4 lost: 5 arrives first
    assert ch.receive(0, 3, 6, _sample(3)) == "out_of_order"  # overtaken: dropped
    assert ch.receive(0, 5, 6, _sample(5)) == "duplicate"
    assert ch.receive(0, 400, 6, _sample(400)) == "early"  # beyond the lead: a bad clock
    # the gap holds the newest sample before it, with that sample's stamp
    expected = [(0, 2), (0, 3), (0, 4), (0, 5), (5, 1)]
    for k, (value, age) in zip(range(2, 7), expected, strict=True):
        out, ages = ch.deliver(k, k * DT)
        assert (out[1, 0], round(ages[1] / DT)) == (value, age)
    # a late sample (after its delivery time) is held until it arrives, then used
    delivered = []
    for k in range(7, 60):
        if k % 10 == 0:
            for j in range(6 + (k - 10), k):  # ten at once, as after a stall
                ch.receive(0, j, k, _sample(j)) if j > 5 else None
        out, _ = ch.deliver(k, k * DT)
        delivered.append(out[1, 0])
    assert delivered == sorted(delivered)  # never back in time
    assert delivered[-1] == 49
    far_past = 60 - ch.window - 5
    assert ch.receive(0, far_past, 60, _sample(far_past)) == "out_of_order"
    fresh = _slave_side()
    assert fresh.receive(0, 10, 20 + fresh.window, _sample(10)) == "stale"


def test_a_gap_before_the_first_sample_holds_the_rest():
    ch = _slave_side(T=0.0)
    assert ch.receive(0, 300, 300, _sample(300)) == "ok"  # joined late: nothing before 300
    out, ages = ch.deliver(300, 0.300)
    assert out[1, 0] == 5.0  # the master's rest
    out, _ = ch.deliver(301, 0.301)
    assert out[1, 0] == 300
