"""teleop_live/run/transparency.py against closed forms, on the 1-DOF arm of
tests/urdf/one_link.urdf (I = 0.05 kg m^2 about a vertical axis, the tip 0.5 m out) under the
multisine hand: the bare arm identifies as I s + b; four_channel at zero delay against a wall
at the tip, Z_t against Z_e; and its hybrid matrix against [[0, 1], [-1, 0]]. The numbers are
in docs/compare.md ("## Transparency")."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from teleop_live.core.errors import ConfigError
from teleop_live.run import transparency as tr
from teleop_live.run.runner import simulate
from teleop_live.spec.plant import multisine_tones
from teleop_live.spec.scenario import HumanSection, scenario_from_dict

HERE = Path(__file__).resolve().parent
URDF = HERE / "urdf" / "one_link.urdf"
OPEN_LOOP = f"{HERE / 'laws' / 'open_loop.py'}:OpenLoop"
INERTIA = 0.05
"""The link's inertia about its joint, kg m^2 (tests/urdf/one_link.urdf)."""
SETTLE = 2.0
"""Settling time before the identification window, s."""
WALL = {"wall": True, "point": [0.0, 0.0, 0.0], "normal": [0.0, -1.0, 0.0]}
"""A wall through the tip at q = 0 (tip at (0.5, 0, 0)), facing -y: q > 0 presses into it,
and the tip moves along the normal (no geometric stiffness to first order)."""
STIFF_GAINS = {"Kp": 1000.0}
"""four_channel's coupling stiffened from the derived 5 N m/rad (m_j OMEGA^2 on this light
arm), the accel a = 0.5 and damping as they default: the gains at which the 20 kN/m wall
stays in contact and Z_t tracks Z_e (docs/compare.md)."""


def _run(controller: str, human: dict[str, Any], duration: float, **extra: Any):
    data = {
        "scenario": {"name": "one_link", "duration": duration, "dt": 0.001},
        "robot": {"urdf": str(URDF)},
        "controller": {"name": controller},
        "human": {"kind": "multisine", "period": 10.0, **human},
        **extra,
    }
    sc = scenario_from_dict(data)
    sim, rec, err = simulate(sc)
    assert err is None, err
    freqs, period = tr.tones_of(sc.human)
    return sc, sim, rec.arrays(), freqs, period


def _contact_run(gains: dict[str, float], stiffness: float, f_max: float = 5.0, count: int = 16):
    """four_channel at zero delay, the slave against the wall, the hand pressing 2 N m
    (4 N at the tip) with 0.05 N m tones on top (a peak of 0.45 N m: contact throughout)."""
    human = {"force": [0.05], "bias": [2.0], "f_max": f_max, "count": count}
    env = {**WALL, "stiffness": stiffness, "damping": 20.0}
    return _run(
        "four_channel", human, 12.01, channel={"T_m": 0.0, "T_s": 0.0},
        gains={"four_channel": gains}, environment=env,
    )  # fmt: skip


def _scalar(p: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v[:, 0] for k, v in p.items()}


# --- the tones ------------------------------------------------------------------------------
def test_the_tones_are_distinct_multiples_of_one_over_the_period_log_spaced():
    human = HumanSection(kind="multisine", force=(1.0,), f_min=0.1, f_max=10.0, count=20)
    f, phi = multisine_tones(human)
    k = f * human.period
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert np.all(np.diff(k) >= 1) and f[0] == 0.1 and f[-1] == 10.0
    np.testing.assert_allclose(phi, -np.pi * np.arange(1, 21) * np.arange(20) / 20)
    ratio = f[-8:] / f[-9:-1]  # above the rounding's floor the spacing is logarithmic
    assert np.all(np.abs(ratio - 10 ** (2 / 19)) < 0.05)
    given = HumanSection(kind="multisine", force=(1.0,), frequencies=(0.5, 1.5), period=2.0)
    assert multisine_tones(given)[0].tolist() == [0.5, 1.5]


def test_a_tone_off_the_period_grid_is_refused():
    with pytest.raises(ConfigError, match="frequencies must be positive multiples of 1/period"):
        scenario_from_dict({"human": {"kind": "multisine", "force": [1.0], "frequencies": [0.15]}})
    with pytest.raises(ConfigError, match="f_max must be at least f_min"):
        scenario_from_dict({"human": {"kind": "multisine", "force": [1.0], "f_max": 0.05}})


def test_the_dft_of_whole_periods_is_each_tones_phasor():
    t = np.arange(0.0, 12.0, 0.001)
    f = np.array([0.1, 0.7, 3.0])
    x = 2.0 * np.sin(2 * np.pi * 0.7 * t + 0.3) + 0.5 * np.cos(2 * np.pi * 3.0 * t) + 1.0
    X = tr.tone_dft(t, x, f, tr.window(t, 10.0, 1.0))
    start = 1.0  # the window's phase origin
    np.testing.assert_allclose(X[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(X[1], 2.0 * np.exp(1j * (0.3 + 2 * np.pi * 0.7 * start - np.pi / 2)))
    np.testing.assert_allclose(X[2], 0.5 * np.exp(1j * 2 * np.pi * 3.0 * start), atol=1e-12)


# --- the closed forms ------------------------------------------------------------------------
def test_a_rigid_link_without_a_channel_is_its_inertia_and_friction():
    """tau = 0 (tests/laws/open_loop.py), viscous b = 0.3 N m s/rad: Z_t = I j w + b within
    2 % from 0.1 to 10 Hz (measured: 0.29 % at most; without the half-step alignment 3.1 % at
    10 Hz, the phase lead w dt / 2 of the integrator)."""
    b = 0.3
    human = {"force": [0.05], "f_min": 0.1, "f_max": 10.0, "count": 20}
    sc, sim, rec, f, period = _run(OPEN_LOOP, human, 12.01, plant={"viscous": [b]})
    Z = tr.transmitted_impedance(rec, f, period, SETTLE)[:, 0]
    Z_closed = INERTIA * 2j * np.pi * f + b
    err = tr.relative_error(Z, Z_closed)
    assert err.max() < 0.02, err
    assert err.max() < 0.004  # what it measures
    sl = tr.window(rec["t"], period, SETTLE)
    raw = tr.tone_dft(rec["t"], rec["fh"][:, 0], f, sl) / tr.tone_dft(
        rec["t"], rec["dqm"][:, 0], f, sl
    )
    assert 0.025 < tr.relative_error(raw, Z_closed)[-1] < 0.035  # the integrator's half step


def test_four_channel_at_zero_delay_renders_the_stiff_wall():
    """20 kN/m and 20 N s/m at the tip, Z_e = L^2 (b + k / (j w)) in joint space. With the
    coupling Kp = 1000 N m/rad: within 10 % of Z_e from 0.1 to 3 Hz, the error growing with
    frequency (about 2.9 % per Hz: a phase lag of v_s behind v_m), 13 % at 5 Hz; with the
    coupling as stiff as the wall (Kp = 3000 against k L^2 = 5000 N m/rad) within 3.4 % over
    0.1-5 Hz. At the derived gains (Kp = 5 N m/rad) the slave bounces off this wall: no Z_t
    to speak of."""
    for gains, band in ((STIFF_GAINS, 3.0), ({"Kp": 3000.0}, 5.0)):
        sc, sim, rec, f, period = _contact_run(gains, 2.0e4)
        assert rec["fe"][int(SETTLE * 1000) :, 0].min() > 0.0  # in contact throughout
        J = sim.actual[1].ee_jacobian(rec["qs"][int(SETTLE * 1000) :].mean(axis=0))
        Z_e = tr.wall_impedance(sc.environment, J, f)[:, 0, 0]
        Z_t = tr.transmitted_impedance(rec, f, period, SETTLE)[:, 0]
        err = tr.relative_error(Z_t, Z_e)
        assert err[f <= band].max() < 0.10, (gains, err)  # the 0.1-5 Hz at Kp = 3000
        assert err.max() < 0.15, (gains, err)
    measured = tr.environment_impedance(rec, f, period, SETTLE)[:, 0]
    assert tr.relative_error(measured, Z_e).max() < 0.005  # the wall is what it says
    _, _, bounced, _, _ = _contact_run({}, 2.0e4)
    assert bounced["fe"][int(SETTLE * 1000) :, 0].min() == 0.0  # the defaults lose contact


def test_four_channel_at_the_default_wall_with_its_default_gains():
    """The lab's default wall (2 kN/m, 20 N s/m), four_channel's defaults: contact holds, and
    Z_t is 6 % off Z_e at 0.1 Hz, 22 % at 0.5 Hz, 27 % at 1 Hz, 29 % at 2-5 Hz."""
    sc, sim, rec, f, period = _contact_run({}, 2.0e3)
    assert rec["fe"][int(SETTLE * 1000) :, 0].min() > 0.0
    J = sim.actual[1].ee_jacobian(rec["qs"][int(SETTLE * 1000) :].mean(axis=0))
    Z_e = tr.wall_impedance(sc.environment, J, f)[:, 0, 0]
    err = tr.relative_error(tr.transmitted_impedance(rec, f, period, SETTLE)[:, 0], Z_e)
    assert 0.04 < err[0] < 0.08 and 0.25 < err.max() < 0.33, err


def test_four_channel_hybrid_matrix_at_zero_delay_is_near_the_ideal():
    """A free run (no wall, no bias) and a clamped one (the 20 kN/m wall, pressed with 2 N m;
    the residual v_s kept by the solve H = Y U^-1), Kp = 1000 N m/rad. Measured from 0.1 to
    1 Hz: h12 = 1.000, h21 = -1.0000, |h22| < 4e-5 rad/(N m s); h11 = 1.50 + j w 0.039
    N m s/rad, the damping and inertia the operator still feels (ideal 0)."""
    human = {"force": [0.05], "f_max": 10.0, "count": 20}
    _, _, free, f, period = _run(
        "four_channel", human, 12.01, channel={"T_m": 0.0, "T_s": 0.0},
        gains={"four_channel": STIFF_GAINS},
    )  # fmt: skip
    _, _, clamped, _, _ = _contact_run(STIFF_GAINS, 2.0e4, f_max=10.0, count=20)
    p_free = _scalar(tr.phasors(free, f, period, SETTLE))
    H = tr.hybrid_matrix(p_free, _scalar(tr.phasors(clamped, f, period, SETTLE)))
    low = f <= 1.0
    assert np.abs(H[low, 1, 0] + 1.0).max() < 1e-3  # h21: v_s = v_m
    assert np.abs(H[low, 0, 1] - 1.0).max() < 1e-3  # h12: F_h = F_e
    assert np.abs(H[low, 1, 1]).max() < 1e-4  # h22
    h11 = H[low, 0, 0]  # the operator's residual load: a damper and an inertia
    np.testing.assert_allclose(h11.real, 1.5, rtol=0.01)
    np.testing.assert_allclose(h11.imag / (2 * np.pi * f[low]), 0.039, rtol=0.03)
