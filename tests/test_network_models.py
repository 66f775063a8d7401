"""The channel's network models (teleop_live/spec/channel.py): Gilbert-Elliott loss, the
jitter's distributions and delay traces, against their statistics and equations; the Python
channel and the compiled step draw for draw; and the errors of a bad configuration.

The statistical bounds are 5 standard deviations of the estimate, derived below for each
model (not tuned): a correct channel fails one in ~1.7 million runs; the seeds are fixed.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

sys.path.insert(0, str(Path(__file__).parent))
from oracle.loop import ReferenceSimulation  # noqa: E402

from teleop_live.core.errors import ConfigError  # noqa: E402
from teleop_live.engine.kernel.slots import offsets  # noqa: E402
from teleop_live.engine.kernel.step import I_LAST, I_RAND, _deliver  # noqa: E402
from teleop_live.engine.packing import pack  # noqa: E402
from teleop_live.engine.simulation import Simulation  # noqa: E402
from teleop_live.spec.channel import NEVER, Channel, DelaySpec, LinkModel  # noqa: E402
from teleop_live.spec.scenario import load_scenario, scenario_from_dict  # noqa: E402

DT = 0.001
SIGMAS = 5.0


# --- the compiled delivery, driven in a loop -------------------------------------------------
@njit(cache=False)
def _drive(F, I, P, O, k0, k1, dt, u_low, z_low, fresh, out):
    """_deliver at steps k0..k1-1, the delivered index of each direction into out[k]; stops
    early (returning the next k) where the random blocks need a refill, which Python does.
    ``fresh``: forget the last delivered index before each step (no ordering constraint)."""
    for k in range(k0, k1):
        if I[O[I_RAND]] > u_low or I[O[I_RAND] + 1] > z_low:
            return k
        if fresh:
            I[O[I_LAST]] = NEVER
            I[O[I_LAST] + 1] = NEVER
        _deliver(F, I, P, O, k, k * dt)
        out[k, 0] = I[O[I_LAST]]
        out[k, 1] = I[O[I_LAST] + 1]
    return k1


def _kernel_indices(sim: Simulation, steps: int, fresh: bool = False) -> np.ndarray:
    """(steps, 2) delivered step index per direction, from the compiled delivery alone."""
    layout, P = pack(sim)
    O = offsets(sim._f_layout, sim._i_layout, layout)
    ch = sim.channel
    uniforms, normals = ch.draws_per_step()
    u_low, z_low = ch.stream.U.size - uniforms, ch.stream.Z.size - normals
    out = np.zeros((steps, 2), dtype=np.int64)
    k = 0
    while k < steps:
        ch.stream.refill_if_low(uniforms, normals)
        k = _drive(sim.F, sim.I, P, O, k, steps, DT, u_low, z_low, fresh, out)
    return out


def _sim(**channel) -> Simulation:
    """A planar two-link loop with this [channel] (only its channel is used here)."""
    sc = scenario_from_dict({"scenario": {"dt": DT, "seed": 7}, "channel": channel})
    return Simulation(sc)


def _runs(flags: np.ndarray) -> np.ndarray:
    """The lengths of the runs of True in ``flags``."""
    padded = np.concatenate([[False], flags, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return edges[1::2] - edges[::2]


# --- Gilbert-Elliott -------------------------------------------------------------------------
def _ge_variance(p: float, r: float, good: float, bad: float, steps: int) -> float:
    """Variance of the measured loss rate over ``steps`` steps (from the stationary chain).

    The loss indicator is X_k = l(s_k) + e_k, l the state's loss probability and e_k the
    Bernoulli noise given the state (independent, variance l (1 - l)). The chain's indicator
    B_k of the bad state has autocorrelation lambda^|i-j|, lambda = 1 - p - r, so the mean of
    l(s_k) = good + (bad - good) B_k has variance
    (bad - good)^2 pi (1 - pi) (1 + lambda) / ((1 - lambda) N) for large N."""
    pi = p / (p + r)
    lam = 1.0 - p - r
    chain = (bad - good) ** 2 * pi * (1.0 - pi) * (1.0 + lam) / (1.0 - lam)
    noise = pi * bad * (1.0 - bad) + (1.0 - pi) * good * (1.0 - good)
    return (chain + noise) / steps


@pytest.mark.parametrize(
    ("p", "r", "good", "bad"), [(0.05, 0.25, 0.0, 1.0), (0.02, 0.1, 0.01, 0.6)]
)
def test_gilbert_elliott_loss_rate_and_bursts_are_the_models(p, r, good, bad):
    """10^6 steps of the compiled delivery, constant delay: a step whose delivered index does
    not advance lost its sample. The loss rate is pi_bad bad + pi_good good (pi_bad =
    p / (p + r)); with good = 0, bad = 1 the losses are the bad state's sojourns, geometric
    of mean 1/r and variance (1 - r) / r^2, independent (a Markov chain renews)."""
    steps = 1_000_000
    sim = _sim(
        T_m=0.02, T_s=0.02, loss_model_m="gilbert_elliott", ge_p_m=p, ge_r_m=r,
        ge_loss_good_m=good, ge_loss_bad_m=bad,
    )  # fmt: skip
    j = _kernel_indices(sim, steps)[:, 0]
    lost = j[1:] == j[:-1]  # delivered index held: this step's sample was lost
    lost = lost[100:]  # past the start (the index first advances from the window's floor)
    link = sim.channel.links[0]
    rate, expected = lost.mean(), link.stationary_loss()
    bound = SIGMAS * math.sqrt(_ge_variance(p, r, good, bad, lost.size))
    print(
        f"GE p={p} r={r} lg={good} lb={bad}: loss {rate:.5f}, model {expected:.5f} +- {bound:.5f}"
    )
    assert abs(rate - expected) <= bound
    assert not np.any(np.diff(j) < 0), "reordered"
    if good == 0.0 and bad == 1.0:
        bursts = _runs(lost)[1:-1]  # whole bursts only
        mean, model = bursts.mean(), 1.0 / r
        bound = SIGMAS * math.sqrt((1.0 - r) / r**2 / bursts.size)
        print(f"   bursts: {bursts.size}, mean {mean:.4f}, model {model:.4f} +- {bound:.4f}")
        assert abs(mean - model) <= bound


def test_gilbert_elliott_python_channel_and_kernel_agree_draw_for_draw():
    """The Python channel (the numpy reference's) and the compiled delivery: the same
    indices, the same chain state and the same random-number indices, over refills."""
    kw = dict(
        T_m=0.01, T_s=0.03, loss_model_m="gilbert_elliott", ge_p_m=0.1, ge_r_m=0.3,
        ge_loss_good_m=0.05, ge_loss_bad_m=0.8, loss_model_s="gilbert_elliott", ge_p_s=0.2,
        ge_r_s=0.5, jitter_m=0.01, jitter_s=0.004, jitter_dist_s="normal",
    )  # fmt: skip
    steps = 3000
    compiled = _sim(**kw)
    indices = _kernel_indices(compiled, steps)
    python = _sim(**kw).channel
    got = np.zeros((steps, 2), dtype=np.int64)
    for k in range(steps):
        python.deliver(k, k * DT)
        got[k] = python.last
    np.testing.assert_array_equal(got, indices)
    np.testing.assert_array_equal(python.ge_bad, compiled.channel.ge_bad)
    np.testing.assert_array_equal(python.stream.index, compiled.channel.stream.index)


def test_the_chain_state_is_reset_and_draws_only_when_on():
    ch = Channel(1, DT, np.zeros(2), (DelaySpec(), DelaySpec()))
    ch.set_link(0, loss_model="gilbert_elliott", ge_p=1.0, ge_r=0.5)
    ch.deliver(0, 0.0)
    assert ch.ge_bad[0] == 1 and ch.stream.index[0] == 2  # the chain's draw, then the loss's
    ch.reset()
    assert ch.ge_bad[0] == 0 and ch.stream.index[0] == 0
    plain = Channel(1, DT, np.zeros(2), (DelaySpec(), DelaySpec()))
    plain.deliver(0, 0.0)
    assert plain.stream.index.tolist() == [0, 0]  # no model on: no draw
    assert plain.draws_per_step() == (4, 2)  # and the refill as before


# --- jitter distributions --------------------------------------------------------------------
J, T0 = 0.02, 0.05
JITTERS = {  # name: (mean, variance) of the extra delay, J scale
    "uniform": (J / 2.0, J**2 / 12.0),
    "normal": (J * math.sqrt(2.0 / math.pi), J**2 * (1.0 - 2.0 / math.pi)),
    "pareto": (J / 1.5, J**2 * 2.5 / (1.5**2 * 0.5)),  # Lomax, alpha = 2.5
}


@pytest.mark.parametrize("dist", list(JITTERS))
def test_jitter_delivers_its_distributions_mean_and_never_reorders(dist):
    """2 x 10^5 steps of the compiled delivery at a constant T = 50 steps. With no ordering
    constraint (``fresh``) each step delivers the sample of t - T - extra, so its extra age
    is extra rounded up to a step: D = dt ceil(extra / dt), E[extra] <= E[D] < E[extra] + dt.
    Bound: |mean D - dt/2 - E[extra]| <= dt/2 + 5 sd(D) / sqrt(N), the N draws independent
    and sd(D) <= sd(extra) + dt/2. (The window caps a Pareto
    extra at ~5 s: P ~ 1e-6, below the bound.) The channel as it runs (not fresh) never
    delivers an older sample than the last."""
    steps = 200_000
    sim = _sim(T_m=T0, T_s=T0, jitter_m=J, jitter_s=J, jitter_dist_m=dist, jitter_dist_s=dist,
               max_delay_rate=[0.0])  # fmt: skip
    j = _kernel_indices(sim, steps, fresh=True)
    k = np.arange(steps)[:, None]
    extra = ((k - j)[1000:] - round(T0 / DT)) * DT  # (N, 2) delivered extra delay, s
    mean, var = JITTERS[dist]
    measured = extra.mean()
    sd = math.sqrt(var) + DT / 2.0  # D's: the rounding adds less than dt (Minkowski)
    bound = DT / 2.0 + SIGMAS * sd / math.sqrt(extra.size)
    print(f"jitter {dist}: mean extra {measured:.6f} s, model {mean:.6f} + dt/2 +- {bound:.6f}")
    assert abs(measured - DT / 2.0 - mean) <= bound
    assert extra.min() >= 0.0
    run = _kernel_indices(_sim(T_m=T0, T_s=T0, jitter_m=J, jitter_s=J, jitter_dist_m=dist,
                               jitter_dist_s=dist), 20_000)  # fmt: skip
    assert np.all(np.diff(run, axis=0) >= 0), "reordered"


def test_pareto_and_normal_jitter_python_and_kernel_agree():
    kw = dict(T_m=0.02, T_s=0.02, jitter_m=0.05, jitter_dist_m="pareto", jitter_alpha_m=1.2,
              jitter_s=0.05, jitter_dist_s="normal")  # fmt: skip
    steps = 3000
    indices = _kernel_indices(_sim(**kw), steps)
    python = _sim(**kw).channel
    for k in range(steps):
        python.deliver(k, k * DT)
        assert python.last.tolist() == indices[k].tolist(), k


# --- delay traces ----------------------------------------------------------------------------
TRACE = """t,delay
0.0, 0.050
0.2, 0.050
0.2001, 0.150
0.5, 0.150
0.8, 0.020
1.0, 0.020
1.3, 0.300
"""


def test_a_trace_is_read_relative_to_the_scenario_and_delivered_as_it_says(tmp_path):
    """With no slew (max_delay_rate = 0) and no jitter, the delivered age at step k is the
    trace's delay at t_k rounded up to a step (at least one step), within one step; over a
    step up, a ramp down, a flat and a ramp up, held after the last row."""
    (tmp_path / "net").mkdir()
    (tmp_path / "net" / "trace.csv").write_text(TRACE)
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        "[scenario]\ndt = 0.001\n[channel]\nmax_delay_rate = 0.0\n"
        'T_m = { kind = "trace", file = "net/trace.csv" }\nT_s = 0.1\n'
    )
    sc = load_scenario(scenario)
    spec = sc.channel.T_m
    assert spec.times[:3] == (0.0, 0.2, 0.2001) and spec.delays[-1] == 0.3
    sim = Simulation(sc)
    ch = sim.channel
    steps = 1600
    ages = np.array([ch.deliver(k, k * DT)[1][1] for k in range(steps)])  # the slave's
    t = np.arange(steps) * DT
    want = np.maximum(np.ceil(np.interp(t, spec.times, spec.delays) / DT - 1e-9), 1) * DT
    worst = np.abs(ages - want).max()
    print(f"trace: worst |age - ceil(T(t))| = {worst / DT:.0f} steps")
    assert worst <= DT * (1 + 1e-9)
    assert np.abs(ages[1400:] - 0.3).max() < 1e-12  # held after the last row
    compiled = _kernel_indices(Simulation(sc), steps)[:, 0]
    np.testing.assert_array_equal(np.arange(steps) - compiled, np.round(ages / DT))


# --- the whole loop: the compiled step and the numpy reference ---------------------------------
def _same_loop(**channel) -> None:
    sc = load_scenario("sandbox").with_duration(0.6)
    sc = dataclasses.replace(sc, channel=dataclasses.replace(sc.channel, **channel))
    reference, compiled = ReferenceSimulation(sc), Simulation(sc)
    compiled.prepare()  # the compiled step, not the interpreted one of a cold cache
    assert not compiled.compiling
    a = np.array([reference.step().copy() for _ in range(600)])
    b = np.array([compiled.step().copy() for _ in range(600)])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(reference.channel.stream.index, compiled.channel.stream.index)


def test_a_loop_with_bursty_loss_equals_the_reference():
    _same_loop(
        loss_model_m="gilbert_elliott", ge_p_m=0.05, ge_r_m=0.2, loss_model_s="gilbert_elliott",
        ge_p_s=0.1, ge_r_s=0.4, ge_loss_good_s=0.02, ge_loss_bad_s=0.7,
    )  # fmt: skip


def test_a_loop_with_normal_and_pareto_jitter_equals_the_reference():
    _same_loop(jitter_m=0.03, jitter_dist_m="normal", jitter_s=0.03, jitter_dist_s="pareto")


def test_a_loop_with_a_delay_trace_equals_the_reference():
    trace = DelaySpec("trace", times=(0.0, 0.1, 0.2, 0.4), delays=(0.1, 0.1, 0.3, 0.05))
    _same_loop(T_s=trace, jitter_s=0.01)


def test_live_changes_of_the_models_equal_the_reference():
    sc = load_scenario("sandbox").with_duration(0.6)
    reference, compiled = ReferenceSimulation(sc), Simulation(sc)
    compiled.prepare()
    rows = [[], []]
    for k in range(600):
        for sim, out in zip((reference, compiled), rows, strict=True):
            if k == 100:
                sim.set_channel(loss_model_s="gilbert_elliott", ge_p_s=0.1, ge_r_s=0.3)
            if k == 250:
                sim.set_channel(jitter_m=0.02, jitter_dist_m="pareto", jitter_alpha_m=1.5)
            if k == 400:
                sim.set_channel(loss_model_s="bernoulli", loss_s=0.1, jitter_dist_m="normal")
            out.append(sim.step().copy())
    np.testing.assert_array_equal(np.array(rows[0]), np.array(rows[1]))


# --- bad input -------------------------------------------------------------------------------
def _channel(table, path=""):
    return scenario_from_dict({"channel": table}, path)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"loss_model_m": "bursty"}, "loss_model_m must be one of bernoulli, gilbert_elliott"),
        ({"ge_p_s": 1.5}, r"ge_p_s must be in \[0.0, 1.0\], got 1.5"),
        ({"ge_r_m": 0.0}, r"ge_r_m must be in \(0.0, 1.0\], got 0.0"),
        ({"ge_loss_bad_m": -0.1}, "ge_loss_bad_m must be in"),
        ({"jitter_dist_s": "gamma"}, "jitter_dist_s must be one of uniform, normal, pareto"),
        ({"jitter_alpha_m": 1.0}, r"jitter_alpha_m must be in \(1.0, 100.0\], got 1.0"),
        (
            {"loss_model_m": "gilbert_elliott", "loss_m": 0.1},
            "loss_m is the Bernoulli loss; with loss_model_m = 'gilbert_elliott'",
        ),
        ({"T_m": {"kind": "trace"}}, "channel.T_m.times a trace needs knots"),
        (
            {"T_m": {"kind": "trace", "times": [0.0, 0.0], "delays": [0.1, 0.2]}},
            r"channel.T_m.times\[1\] must be above times\[0\] = 0.0",
        ),
        (
            {"T_s": {"kind": "trace", "times": [0.0, 1.0], "delays": [0.1, 6.0]}},
            r"T_s the trace reaches 6.0 s \(at t = 1.0 s\), above max_delay = 5.0 s",
        ),
        ({"T_m": {"kind": "sine", "times": [0.0]}}, "channel.T_m.kind must be 'trace' for knots"),
    ],
)
def test_bad_models_are_refused_naming_the_key(table, message):
    with pytest.raises(ConfigError, match=message):
        _channel(table)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "channel.T_m.file: no such trace file: .*missing.csv"),
        (
            "t,delay\n0,0.1\n0.5,abc\n",
            "channel.T_m.file: d.csv line 3: want 't, delay', got '0.5,abc'",
        ),
        ("0,0.1\n0.5\n", "d.csv line 2: want 't, delay'"),
        (
            "0,0.1\n0.5,0.2\n0.5,0.3\n",
            r"d.csv line 3: t = 0.5 s does not increase \(the row before",
        ),
        ("0,0.1\n1,-0.2\n", r"d.csv line 2: delay -0.2 s is negative"),
        ("0,0.1\n2,7.5\n", r"T_m the trace d.csv reaches 7.5 s \(at t = 2.0 s\), above max_delay"),
        ("t,delay\n", "d.csv has no"),
    ],
)
def test_a_bad_trace_file_is_refused_naming_the_file_and_line(tmp_path, text, message):
    name = "missing.csv" if text is None else "d.csv"
    if text is not None:
        (tmp_path / name).write_text(text)
    with pytest.raises(ConfigError, match=message):
        _channel({"T_m": {"kind": "trace", "file": name}}, str(tmp_path / "s.toml"))


def test_a_live_change_is_refused_naming_the_key_and_changes_nothing():
    sim = _sim()
    with pytest.raises(ConfigError, match=r"ge_r_s must be in \(0.0, 1.0\], got 0.0"):
        sim.set_channel(loss_model_s="gilbert_elliott", ge_r_s=0.0)
    assert sim.channel.links[1] == LinkModel()
    with pytest.raises(ConfigError, match="jitter_dist_m must be one of"):
        sim.set_channel(jitter_dist_m="gamma")


def test_one_side_of_a_split_runs_the_models_of_the_direction_it_receives():
    """The slave's node receives T_m's direction (0), the master's T_s's (1): each runs (and
    draws for) only the models of its own direction, as loss and jitter."""
    specs = (DelaySpec(), DelaySpec())
    bursty = LinkModel(loss_model="gilbert_elliott", ge_p=1.0, jitter_dist="normal")
    for side, direction in ((1, 0), (0, 1)):
        links = [LinkModel(), LinkModel()]
        links[direction] = bursty
        jitter = [0.0, 0.0]
        jitter[direction] = 0.01
        here = Channel(1, DT, np.zeros(2), specs, tuple(jitter), side=side, links=tuple(links))
        here.deliver(0, 0.0)
        assert here.ge_bad[direction] == 1 and here.stream.index.tolist() == [2, 0]
        links.reverse()
        jitter.reverse()
        there = Channel(1, DT, np.zeros(2), specs, tuple(jitter), side=side, links=tuple(links))
        there.deliver(0, 0.0)
        assert there.ge_bad.tolist() == [0, 0] and there.stream.index.tolist() == [0, 0]
