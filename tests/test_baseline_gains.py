"""The P+d and PD+d default gains, derived from the arm and the delays: the published delay
conditions and the caps they are built to keep, explicit gains kept as set, and whole runs on
every shipped arm inside the torque limit and synchronised.

See docs/findings.md, "The baselines' default gains".
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleop_live.controllers import REGISTRY, ArmContext, ControlInput
from teleop_live.controllers import p_damping as pdm
from teleop_live.controllers.p_damping import PDampingController, PDampingGains
from teleop_live.controllers.pd_damping import PDDampingController, PDDampingGains
from teleop_live.engine.simulation import Simulation
from teleop_live.live.access import preset_path
from teleop_live.run.runner import simulate
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.scenario import Scenario, load_scenario

DT = 1e-3
BASELINES = ("p_d", "pd_d")
ARMS = {"2dof": "paper_sim", "3dof": "paper_exp_200ms", "so101": "so101", "ur5e": "ur5_600ms"}


def _context(m, limit=None, T_m=0.6, T_s=0.6) -> ArmContext:
    m = np.asarray(m, dtype=float)
    n = m.size
    return ArmContext(
        mass=np.stack([np.diag(m), np.diag(0.9 * m)]),
        T_m=T_m, T_s=T_s,
        torque_limit=None if limit is None else np.full((2, n), limit), k_inf=np.full((2, n), 0.05),
    )  # fmt: skip


def _law(cls, gains, ctx, n):
    law = cls(gains, n, DT)
    law.context = ctx
    return law


CONTEXTS = st.builds(
    _context,
    st.lists(st.floats(1e-4, 5.0), min_size=1, max_size=7),
    st.one_of(st.none(), st.floats(0.1, 500.0)),
    st.floats(0.0, 2.0),
    st.floats(0.0, 2.0),
)


# --- the derivation keeps what it is built to keep ---------------------------------------------
def _kept(ctx: ArmContext, kp, damping, crit_damping) -> None:
    """The delay condition with its margin, critical damping, the torque and sampling caps."""
    m = ctx.inertia_diag.max(axis=0)
    tol = 1 + 1e-9
    assert (kp > 0).all()
    # Nuno et al.: 4 B_m B_s > (T_m^2 + T_s^2) Kp_m Kp_s, here with MARGIN^2 to spare
    assert (4 * damping**2 * tol >= pdm.MARGIN**2 * (ctx.T_m**2 + ctx.T_s**2) * kp**2).all()
    assert (crit_damping * tol >= 2 * pdm.ZETA * np.sqrt(m * kp)).all()
    if ctx.torque_limit is not None:
        assert (kp * pdm.ERROR <= pdm.TORQUE_SHARE * ctx.torque_limit.min(axis=0) * tol).all()
    assert (crit_damping * DT / m <= pdm.STEP * tol).all()
    assert (kp <= m * pdm.OMEGA**2 * tol).all()


@settings(max_examples=60, deadline=None)
@given(ctx=CONTEXTS)
def test_derived_p_d_gains_keep_the_delay_condition_and_the_caps(ctx):
    n = ctx.inertia_diag.shape[1]
    p = _law(PDampingController, PDampingGains(), ctx, n).params()
    assert p.shape == (2, 2 * n) and np.array_equal(p[0], p[1])  # the same on both sides
    kp, b = p[0, :n], p[0, n:]
    _kept(ctx, kp, b, b)


@settings(max_examples=60, deadline=None)
@given(ctx=CONTEXTS)
def test_derived_pd_d_gains_keep_the_delay_condition_and_the_caps(ctx):
    n = ctx.inertia_diag.shape[1]
    p = _law(PDDampingController, PDDampingGains(), ctx, n).params()
    assert p.shape == (2, 4 * n) and np.array_equal(p[0], p[1])
    kp, kd, kdis, peps = p[0].reshape(4, n)
    assert (kd > 0).all() and (kdis >= 0).all()
    # the delayed Kd coupling is passive: the condition is on the own damping Kdis + Peps
    _kept(ctx, kp, kdis + peps, kd + kdis + peps)


def test_derived_gains_follow_the_inertia_where_no_cap_binds():
    m = np.array([0.5, 0.05, 0.005])
    ctx = _context(m, T_m=0.2, T_s=0.2)
    kp, b = _law(PDampingController, PDampingGains(), ctx, 3).params()[0].reshape(2, 3)
    np.testing.assert_allclose(kp, m * pdm.OMEGA**2)
    np.testing.assert_allclose(b, pdm.MARGIN * 0.5 * np.hypot(0.2, 0.2) * kp)  # delay-bound
    ctx = _context(m, T_m=0.0, T_s=0.0)
    kp, b = _law(PDampingController, PDampingGains(), ctx, 3).params()[0].reshape(2, 3)
    np.testing.assert_allclose(b, 2 * pdm.ZETA * np.sqrt(m * kp))  # no delay: critical


def test_the_torque_limit_caps_kp():
    ctx = _context([2.5, 0.1], limit=28.0)
    kp = _law(PDampingController, PDampingGains(), ctx, 2).params()[0, :2]
    np.testing.assert_allclose(kp, [pdm.TORQUE_SHARE * 28.0 / pdm.ERROR, 0.1 * pdm.OMEGA**2])


# --- explicit gains stay, mixed ones keep the condition ----------------------------------------
@pytest.mark.parametrize("ctx", [None, _context([0.3, 0.03], limit=30.0)], ids=["none", "arm"])
def test_explicit_gains_are_kept_exactly(ctx):
    p = _law(PDampingController, PDampingGains(Kp=7.0, B=2.0), ctx, 2).params()
    assert p.tolist() == [[7.0, 7.0, 2.0, 2.0]] * 2
    g = PDDampingGains(Kp=5.0, Kd=1.5, Kdis=0.5, Peps=0.25)
    p = _law(PDDampingController, g, ctx, 2).params()
    assert p.tolist() == [[5.0, 5.0, 1.5, 1.5, 0.5, 0.5, 0.25, 0.25]] * 2


def test_without_a_context_a_zero_gain_takes_the_fixed_fallback():
    assert _law(PDampingController, PDampingGains(), None, 2).params()[0].tolist() == [
        10.0, 10.0, 8.0, 8.0,
    ]  # fmt: skip
    p = _law(PDDampingController, PDDampingGains(Kd=2.0), None, 1).params()[0].tolist()
    assert p == [10.0, 2.0, 4.0, 3.0]


def test_a_given_damping_caps_the_derived_kp_and_a_given_kp_sets_the_derived_damping():
    ctx = _context([0.5, 0.05], T_m=0.6, T_s=0.2)
    c = pdm.delay_ratio(0.6, 0.2)
    kp, _ = _law(PDampingController, PDampingGains(B=1.0), ctx, 2).params()[0].reshape(2, 2)
    assert (kp <= 1.0 / (pdm.MARGIN * c) * (1 + 1e-12)).all()
    _, b = _law(PDampingController, PDampingGains(Kp=40.0), ctx, 2).params()[0].reshape(2, 2)
    assert (b >= pdm.MARGIN * c * 40.0).all()
    kp, kd, kdis, peps = _law(
        PDDampingController, PDDampingGains(Peps=0.01), ctx, 2
    ).params()[0].reshape(4, 2)  # fmt: skip
    assert (peps == 0.01).all() and (kdis + peps >= pdm.MARGIN * c * kp * (1 - 1e-12)).all()


def test_the_compiled_torque_reads_per_joint_gains():
    rng = np.random.default_rng(4)
    n = 3
    q, dq, q_d, dq_d, G = (rng.uniform(-1, 1, (2, n)) for _ in range(5))
    z = np.zeros((2, n))
    inp = ControlInput(0.5, q, dq, z, q_d, dq_d, z, q - q_d, dq - dq_d, z + 1, z, z, z, z, G=G)
    ctx = _context([0.4, 0.04, 0.004], limit=5.0)
    law = _law(PDampingController, PDampingGains(), ctx, n)
    kp, b = law.gains_per_joint()
    np.testing.assert_array_equal(law.torque(inp), -kp * inp.e - b * inp.dq + G)
    law = _law(PDDampingController, PDDampingGains(), ctx, n)
    kp, kd, kdis, peps = law.gains_per_joint()
    want = -kd * inp.de - kp * inp.e - (kdis + peps) * inp.dq + G
    np.testing.assert_array_equal(law.torque(inp), want)


# --- in the loop --------------------------------------------------------------------------------
def test_the_derived_gains_follow_a_live_delay_change():
    sc = load_scenario(preset_path("sandbox")).with_controller("p_d")
    sim = Simulation(sc)
    n = sim.n
    before = sim.controller.params()[0].reshape(2, n)
    sim.set_channel(T_m=0.6, T_s=0.6)
    after = sim.controller.params()[0].reshape(2, n)
    np.testing.assert_array_equal(after[0], before[0])  # Kp: no cap from the delay here
    np.testing.assert_allclose(after[1], 3 * before[1])  # B: the delay-bound branch, x 3


def test_the_presets_keep_what_they_set():
    paper = load_scenario(preset_path("paper_sim"))
    assert paper.gains_for("p_d") == PDampingGains(Kp=10.0, B=8.0)  # the fixed values of before
    assert paper.gains_for("pd_d") == PDDampingGains(Kp=10.0, Kd=1.0, Kdis=4.0, Peps=3.0)
    for name in ("paper_exp_200ms", "paper_exp_600ms"):
        assert load_scenario(preset_path(name)).gains_for("p_d") == PDampingGains(Kp=1.0, B=0.5)
    for name in ("so101", "ur5_600ms", "sandbox"):
        sc = load_scenario(preset_path(name))
        assert sc.gains_for("p_d") == PDampingGains() and sc.gains_for("pd_d") == PDDampingGains()


def _with_defaults(preset: str, law: str, T: float, duration: float) -> Scenario:
    """The preset under ``law`` with the baselines' default gains and T each way."""
    sc = load_scenario(preset_path(preset)).with_controller(law).with_duration(duration)
    gains = {k: v for k, v in sc.gains.items() if k not in BASELINES}
    delay = DelaySpec(value=T)
    channel = dataclasses.replace(sc.channel, T_m=delay, T_s=delay)
    return dataclasses.replace(sc, gains=gains, channel=channel)


@pytest.mark.parametrize("T", [0.2, 0.6])
@pytest.mark.parametrize("law", BASELINES)
@pytest.mark.parametrize("arm", list(ARMS))
def test_default_gains_stay_in_the_torque_limit_and_synchronise(arm, law, T):
    """20 s on each shipped arm: |tau| under the limit after the first second (so never
    clipped there), and the RMS of e_m, e_s over the last 20 % under 0.1 rad on every joint."""
    sim, rec, err = simulate(_with_defaults(ARMS[arm], law, T, 20.0))
    assert err is None
    assert REGISTRY[law] is type(sim.controller)
    a = rec.arrays()
    limit = sim.torque_limit if sim.torque_limit > 0 else np.asarray(sim.effort_limit)
    limit = np.broadcast_to(limit, (2, sim.n))
    late = a["t"] > 1.0
    for s, key in enumerate(("taum", "taus")):
        assert np.isfinite(a[key]).all()
        assert (np.abs(a[key][late]) < limit[s]).all(), f"{key} reaches the limit"
    tail = a["t"] >= 0.8 * a["t"][-1]
    for key in ("em", "es"):
        rms = np.sqrt(np.mean(a[key][tail] ** 2, axis=0))
        assert (rms < 0.1).all(), f"{key} RMS {rms}"
