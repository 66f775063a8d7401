"""Live delay changes: the channel slews its delay, never reorders, and the law keeps (or
recovers) its constraint through the changes a user makes with the sliders."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from oracle.envelope import exp_envelope

from teleop_live.engine.simulation import Simulation
from teleop_live.run.recordings.npz import Recorder
from teleop_live.spec.channel import Channel, DelaySpec
from teleop_live.spec.scenario import Scenario, load_scenario

DT = 1e-3
#: The sequence a user plays with the sliders: (time, T_m = T_s), one change every 2.5 s.
CHANGES = [(5.0, 1.0), (7.5, 0.05), (10.0, 1.5), (12.5, 0.2)]
FH_ON, FH_OFF = 2.0, 15.0  # a gentle F_h = [2, 1] N m from the sliders, then off


def slewed(target: np.ndarray, rate: float, dt: float) -> np.ndarray:
    """The delivered delay a rate limit gives for a target profile (independent of Channel)."""
    out = np.empty_like(target)
    out[0] = target[0]
    for k in range(1, target.size):
        out[k] = out[k - 1] + np.clip(target[k] - out[k - 1], -rate * dt, rate * dt)
    return out


SPECS = [
    DelaySpec("constant", 0.3),
    DelaySpec("sine", 0.4, 0.3, 1.5),
    DelaySpec("random_walk", 0.3, step=0.5, lower=0.05, upper=0.8),
]


@pytest.mark.parametrize("rate", [0.1, 0.5])
@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.kind)
def test_rate_limit_holds_and_samples_never_reorder(spec, rate):
    ch = Channel(1, DT, np.zeros((2, 1)), (spec, spec), seed=4, max_rate=(rate, rate))
    changes = {1500: DelaySpec("constant", 1.2), 2500: DelaySpec("constant", 0.02), 3500: spec}
    index, ages, T = [], [], []
    for k in range(5000):
        if k in changes:
            ch.set_delay(0, changes[k])
        out, age = ch.deliver(k, k * DT)
        index.append(out[:, 0].copy())
        ages.append(age.copy())
        T.append(list(ch.slewed))
        ch.push(k, np.full((2, 1), float(k)), np.zeros((2, 1)), np.zeros((2, 1)))
    index, ages, T = np.array(index), np.array(ages), np.array(T, dtype=float)
    assert (np.diff(index[:, 1]) >= 0).all() and (np.diff(index[:, 0]) >= 0).all()
    assert np.abs(np.diff(T, axis=0)).max() <= rate * DT + 1e-15
    # the delivered age is the slewed delay rounded up to a step (no jitter, no loss)
    assert np.abs(ages[:, [1, 0]] - T).max() <= DT + 1e-12
    # over any window the delivered delay moves at most at the rate (plus one step)
    for lag in (10, 100, 1000):
        assert np.abs(ages[lag:] - ages[:-lag]).max() <= rate * lag * DT + DT + 1e-12


def test_zero_rate_jumps_at_once():
    ch = Channel(1, DT, np.zeros((2, 1)), (DelaySpec("constant", 0.1),) * 2, max_rate=(0, 0))
    for k in range(500):
        ch.deliver(k, k * DT)
        ch.push(k, np.full((2, 1), float(k)), np.zeros((2, 1)), np.zeros((2, 1)))
    ch.set_delay(0, DelaySpec("constant", 0.3))
    out, age = ch.deliver(500, 0.5)
    assert out[1, 0] == 200 and age[1] == pytest.approx(0.3)


def _with(sc: Scenario, rate: float, recovery: str, ref_lag: float | None = None) -> Scenario:
    """``sc`` with a delay slew rate and a recovery (and a reference lag, if given)."""
    gains = sc.gains
    if ref_lag is not None:
        gains = {
            **gains,
            "proposed": dataclasses.replace(sc.gains_for("proposed"), ref_lag=ref_lag),
        }
    return dataclasses.replace(
        sc,
        channel=dataclasses.replace(sc.channel, max_delay_rate=(rate,)),
        controller=dataclasses.replace(sc.controller, recovery=recovery),
        gains=gains,
    )


def play(sc: Scenario, duration: float = 30.0) -> dict:
    """Step the scenario through the slider sequence, as the live server applies commands."""
    sim = Simulation(sc.with_duration(duration))
    rec = Recorder(sim.n, sim.meta(), capacity=int(duration / sim.dt) + 1)
    causes: list[tuple[float, str, str]] = []
    pending = list(CHANGES)
    steps = int(round(duration / sim.dt))
    for k in range(steps):
        t = k * sim.dt
        if k == round(FH_ON / sim.dt):
            sim.set_human_force(np.array([2.0, 1.0]))
        if k == round(FH_OFF / sim.dt):
            sim.set_human_force(np.zeros(2))
        if pending and t >= pending[0][0] - 1e-9:
            value = pending.pop(0)[1]
            sim.set_channel(T_m=value, T_s=value)
        rec.append(sim.step())
        for side, why in enumerate(sim.recovery_started):
            if why is not None:
                causes.append((t, "ms"[side], why))
    a = rec.arrays()
    env = sc.envelope
    k_conf = exp_envelope(a["t"], env.k0[0], env.k_inf[0], env.l[0])[0][:, None]
    out = {"a": a, "sim": sim, "causes": causes}
    for s in ("m", "s"):
        out[f"outside_{s}"] = (np.abs(a[f"xi{s}"]) >= 1.0).any(axis=1)
        out[f"conf_{s}"] = np.linalg.norm(a[f"e{s}"] / k_conf, axis=1)
    return out


def violation_events(outside: np.ndarray, t: np.ndarray) -> list[float]:
    """The server's violation events: rising edges, at most one a second."""
    events: list[float] = []
    rising = np.flatnonzero(outside[1:] & ~outside[:-1]) + 1
    for k in rising:
        if not events or t[k] - events[-1] >= 1.0:
            events.append(float(t[k]))
    return events


def test_sandbox_as_shipped_keeps_the_constraint_through_live_changes():
    sc = load_scenario("sandbox")
    run = play(sc)
    t = run["a"]["t"]
    last_change = CHANGES[-1][0]
    for s in ("m", "s"):
        events = violation_events(run[f"outside_{s}"], t)
        assert all(e <= last_change + 2.5 for e in events), events
        assert run[f"conf_{s}"][-1] < 1.0, "inside the configured envelope at the end"
        assert np.abs(run["a"][f"xi{s}"][-1]).max() < 1.0
    # the delivered delay slewed: never faster than the configured rate (plus one step)
    rate = sc.channel.max_delay_rate[0]
    for name in ("Tm", "Ts"):
        assert np.abs(np.diff(run["a"][name])).max() <= DT + 1e-12
        assert np.abs(run["a"][name][1000:] - run["a"][name][:-1000]).max() <= rate + DT


def test_instant_jumps_are_recovered_within_two_seconds():
    """max_delay_rate = 0: every change makes q_other(t - T) jump; with the errors of (7) as
    written (no reference lag) the jump is in e, and the recovery brings the error back inside
    the configured envelope within 2 s, and says the cause. With the sandbox's reference lag
    the same jumps reach the reference only through the lag: nothing recovers."""
    lagged = play(_with(load_scenario("sandbox"), 0.0, "reseed"))
    assert lagged["sim"].controller.reference_lag() > 0.0 and not lagged["causes"]
    run = play(_with(load_scenario("sandbox"), 0.0, "reseed", ref_lag=0.0))
    t = run["a"]["t"]
    assert run["causes"], "the jumps did reach the barrier"
    assert {c[2] for c in run["causes"]} == {"delay_change"}
    for s in ("m", "s"):
        flags = run["a"][f"rec{s}"] > 0.5
        starts = np.flatnonzero(flags[1:] & ~flags[:-1]) + 1
        ends = np.flatnonzero(~flags[1:] & flags[:-1]) + 1
        for k in starts:
            later = ends[ends > k]
            assert later.size and t[later[0]] - t[k] <= 2.0
        outside = run[f"conf_{s}"] >= 1.0
        rising = np.flatnonzero(outside[1:] & ~outside[:-1]) + 1
        falling = np.flatnonzero(~outside[1:] & outside[:-1]) + 1
        for k in rising:
            later = falling[falling > k]
            assert later.size and t[later[0]] - t[k] <= 2.0
        assert run[f"conf_{s}"][-1] < 1.0


def test_recording_follows_the_slew_and_rebuilds_e():
    """Ts[k] is the slewed delay within one step, and e_m = q_m - q_s(t - Ts) rebuilds (the
    errors of (7) as written: no reference lag, which would put its r in place of q_s)."""
    sc = load_scenario("sandbox").with_duration(6.0)
    rate = 0.25
    sim = Simulation(_with(sc, rate, "reseed", ref_lag=0.0))
    rec = Recorder(sim.n, sim.meta(), capacity=6001)
    for k in range(6000):
        if k == 1000:
            sim.set_channel(T_s=0.9)
        if k == 4500:
            sim.set_channel(T_s=0.1)
        rec.append(sim.step())
    a = rec.arrays()
    t = a["t"]
    target = np.where(t < 1.0, 0.2, np.where(t < 4.5, 0.9, 0.1))
    assert np.abs(a["Ts"] - slewed(target, rate, DT)).max() <= DT + 1e-9
    idx = np.rint((t - a["Ts"]) / DT).astype(int)
    qs_then = np.where((idx >= 0)[:, None], a["qs"][np.clip(idx, 0, None)], a["qs"][0])
    np.testing.assert_allclose(a["em"], a["qm"] - qs_then, atol=1e-12)
