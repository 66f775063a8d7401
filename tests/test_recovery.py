"""Recovery after an excursion: the safe law and the re-seeded envelope on pushes, arms, gains.

A push is F_h held for 0.5 s from t = 10 s (what a brisk drag of the handle gives). "Inside
the configured envelope" is judged with the envelope the scenario configures, rebuilt here
from the meta; "inside" alone with the envelope in force, which the recording holds.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from oracle.envelope import exp_envelope
from oracle.recovery import fits, reseed_bounds

from teleop_live.maths.recovery import cause
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import HumanSection, Scenario, load_scenario, scenario_from_dict

PUSH_T, PUSH_LEN = 10.0, 0.5


def pushed(sc: Scenario, force: list[float], duration: float, recovery: str) -> Scenario:
    zero = tuple(0.0 for _ in force)
    f = tuple(force)
    t0, t1 = PUSH_T, PUSH_T + PUSH_LEN
    human = HumanSection(
        kind="profile",
        times=(0.0, t0, t0 + 1e-4, t1, t1 + 1e-4),
        forces=(zero, zero, f, f, zero),
    )
    return dataclasses.replace(
        sc.with_duration(duration),
        human=human,
        controller=dataclasses.replace(sc.controller, name="proposed", recovery=recovery),
    )


def configured_xi(a: dict[str, np.ndarray], sc: Scenario, side: str) -> np.ndarray:
    """||e / k|| against the configured envelope (every bound alike in these scenarios)."""
    env = sc.envelope
    k = exp_envelope(a["t"], env.k0[0], env.k_inf[0], env.l[0])[0]
    return np.linalg.norm(a[f"e{side}"] / k[:, None], axis=1)


def check_recovers(sc: Scenario) -> dict[str, float]:
    sim, rec, err = simulate(sc)
    assert err is None
    a = rec.arrays()
    t = a["t"]
    after = t >= PUSH_T + PUSH_LEN + 2.0
    out: dict[str, float] = {}
    for side in ("m", "s"):
        xi = np.linalg.norm(a[f"xi{side}"], axis=1)
        assert xi.max() < 1.0, "the envelope in force is never left"
        assert xi[after].max() < 1.0
        conf = configured_xi(a, sc, side)
        assert conf[after].max() < 1.0, "back inside the configured envelope within 2 s"
        # xi = e / k holds with the recorded envelope in force
        k = np.where(a[f"e{side}"] > 0, a[f"kb{side}"], a[f"ka{side}"])
        np.testing.assert_allclose(a[f"xi{side}"], a[f"e{side}"] / k, rtol=1e-12)
        out[side] = float(conf.max())
    assert sim.recoveries[0] >= 1, "the push made the master recover"
    assert not sim.recovering.any(), "every recovery ended"
    assert a["recm"].max() == 1.0 and a["recm"][-1] == 0.0
    return out


def test_reseed_puts_the_error_at_the_margin_and_keeps_other_joints():
    e = np.array([0.9, 0.01, -0.3])
    k_a = np.full(3, 0.1)
    k_b = np.full(3, 0.2)
    a, b = reseed_bounds(e, k_a, k_b, 0.5)
    assert a[1] == k_a[1] and b[1] == k_b[1]  # joint 2 fitted already: unchanged
    xi = e / np.where(e > 0, b, a)
    assert np.linalg.norm(xi) <= 0.5 + 1e-12
    assert fits(e, a, b, 0.5)
    assert not fits(e, k_a, k_b, 0.5)
    # the hand-back is at ||xi|| = 0.75 for a margin of 0.5
    assert fits(np.array([0.074, 0.0]), np.full(2, 0.1), np.full(2, 0.1), 0.5)
    assert not fits(np.array([0.076, 0.0]), np.full(2, 0.1), np.full(2, 0.1), 0.5)


def test_cause_order():
    assert cause(True, True) == "delay_change"
    assert cause(False, True) == "saturation"
    assert cause(False, False) == "excursion"


def test_sandbox_push_recovers():
    sc = pushed(load_scenario("sandbox"), [20.0, 10.0], 30.0, "reseed")
    peak = check_recovers(sc)
    assert peak["m"] > 1.0, "the push does leave the configured envelope"


def test_sandbox_push_without_recovery_collapses():
    """The paper's (16) as written, the same push: documents the old behaviour (the error
    leaves the envelope, the torques sit at the limit and the loop does not settle)."""
    sc = pushed(load_scenario("sandbox"), [20.0, 10.0], 16.0, "none")
    sim, rec, err = simulate(sc)
    a = rec.arrays()
    late = a["t"] > PUSH_T + PUSH_LEN + 2.0
    assert (np.abs(a["xim"][late]) >= 1).any(axis=1).sum() > 500
    assert np.abs(a["taum"][late]).max() == pytest.approx(30.0)
    assert sim.barrier_clamps[0] > 1000 and sim.recoveries[0] == 0


def test_three_dof_push_recovers():
    base = load_scenario("paper_exp_600ms")
    check_recovers(pushed(base, [4.0, 2.0, 2.0], 20.0, "reseed"))


def test_far_from_the_barrier_the_law_is_unchanged():
    """No excursion: the safe law and the recovery change nothing, bit for bit."""
    sc = load_scenario("paper_sim").with_duration(5.0)
    runs = {}
    for mode in ("none", "reseed"):
        s = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, recovery=mode))
        sim, rec, err = simulate(s)
        assert err is None and sim.recoveries.sum() == 0 and sim.barrier_clamps.sum() == 0
        runs[mode] = rec.arrays()
    for name in ("taum", "taus", "qm", "qs", "xim", "xis"):
        assert np.array_equal(runs["none"][name], runs["reseed"][name]), name


def _planar(mass: float, length: float) -> str:
    """The paper's 2-DOF arm with masses times ``mass`` and lengths times ``length``."""
    links = []
    for i, (m, l) in enumerate(((1.0 * mass, 0.40 * length), (0.8 * mass, 0.35 * length))):
        inertia = m * l * l / 12.0
        links.append((i + 1, m, l, inertia))
    body = ['<robot name="scaled">', '<link name="base_link"/>']
    parent = "base_link"
    offset = 0.0
    for i, m, l, inertia in links:
        body += [
            f'<joint name="joint{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="{offset} 0 0"/><axis xyz="0 -1 0"/>'
            '<limit lower="-3.14" upper="3.14" effort="1000" velocity="10"/></joint>',
            f'<link name="link{i}"><inertial><origin xyz="{l / 2} 0 0"/><mass value="{m}"/>'
            f'<inertia ixx="{inertia * 0.015}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" '
            f'izz="{inertia}"/></inertial></link>',
        ]
        parent, offset = f"link{i}", l
    body += [
        f'<joint name="ee_joint" type="fixed"><parent link="{parent}"/><child link="ee"/>'
        f'<origin xyz="{offset} 0 0"/></joint>',
        '<link name="ee"/>',
        "</robot>",
    ]
    return "\n".join(body)


@pytest.mark.parametrize(("label", "mass", "length"), [("light", 0.05, 0.5), ("heavy", 20.0, 2.5)])
def test_default_gains_on_other_arms_do_not_diverge(tmp_path: Path, label, mass, length):
    """Default gains, default envelope, an initial error and a push sized to the arm's
    weight: the safe law never diverges and ends inside the envelope."""
    urdf = tmp_path / f"{label}.urdf"
    urdf.write_text(_planar(mass, length))
    weight = 9.81 * (1.8 * mass) * (0.4 * length)  # ~ the shoulder's gravity torque, N m
    data = {
        "scenario": {"name": label, "duration": 16.0},
        "robot": {"urdf": str(urdf)},
        "plant": {"mass_scale": [1.2], "inertia_scale": [1.2], "viscous": [0.01 * mass]},
        "initial": {"q_m": [0.63, 0.38], "q_s": [0.31, 0.38]},
        "channel": {"T_m": 0.3, "T_s": 0.3},
        "human": {
            "kind": "profile",
            "times": [0.0, 8.0, 8.0001, 8.5, 8.5001],
            "forces": [[0, 0], [0, 0], [weight, weight / 2], [weight, weight / 2], [0, 0]],
        },
    }
    sc = scenario_from_dict(data, str(tmp_path / "x.toml"))
    sim, rec, err = simulate(sc)
    assert err is None
    a = rec.arrays()
    for side in ("m", "s"):
        assert np.isfinite(a[f"tau{side}"]).all()
        assert (np.abs(a[f"xi{side}"][-1]) < 1.0).all()


@pytest.mark.parametrize("torque_limit", [30.0, 0.0])
@pytest.mark.parametrize("K1", [10.0, 20.0, 50.0, 200.0])
def test_paper_sim_over_K1_never_diverges_and_ends_inside(K1, torque_limit):
    """paper_sim with recovery on, K1 from 10 to 200, with and without the torque limit (the
    paper's law as written collapses or diverges at K1 <= 60)."""
    from teleop_live.controllers import make_gains

    sc = load_scenario("paper_sim")
    gains = make_gains("proposed", {"K1": K1}, sc.gains_for("proposed"))
    sc = dataclasses.replace(
        sc,
        gains={**sc.gains, "proposed": gains},
        controller=dataclasses.replace(sc.controller, torque_limit=torque_limit, recovery="reseed"),
    )
    sim, rec, err = simulate(sc)
    assert err is None
    a = rec.arrays()
    assert a["t"][-1] == pytest.approx(sc.sim.duration - sc.sim.dt)
    for side in ("m", "s"):
        assert (np.abs(a[f"xi{side}"]) < 1.0).all()
        assert (np.abs(a[f"xi{side}"][-1]) < 1.0).all()
        assert configured_xi(a, sc, side)[-1] < 1.0


def test_paper_sim_left_running_collapses_as_written_and_holds_with_recovery():
    """No excursion needed: on paper_sim as preset the adaptive robust gain of (16) keeps
    growing (psi_hat decays at Pi delta3 only) until the 1 ms step cannot hold it; as written the
    law leaves its envelope soon after the preset's 20 s, the safe form caps that gain."""
    base = load_scenario("paper_sim").with_duration(30.0)
    runs = {}
    for mode in ("none", "reseed"):
        ctl = dataclasses.replace(base.controller, recovery=mode)
        sc = dataclasses.replace(base, controller=ctl)
        sim, rec, err = simulate(sc)
        a = rec.arrays()
        out = (np.abs(a["xim"]) >= 1).any(axis=1) | (np.abs(a["xis"]) >= 1).any(axis=1)
        runs[mode] = (sim, a, out)
    _, a, out = runs["none"]
    assert out.sum() > 1000 and a["t"][np.flatnonzero(out)[0]] > 20.0
    sim, a, out = runs["reseed"]
    assert out.sum() == 0 and sim.recoveries.sum() == 0
    assert sim.controller.robust_capped.sum() > 0  # what kept it in range
