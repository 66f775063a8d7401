"""teleop_live/run/field.py: closed forms on synthetic arrays, and the wall preset run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from teleop_live.cli import main
from teleop_live.run.field import (
    CONTACT_FORCE,
    arms,
    delayed_master,
    energy_series,
    field_metrics,
    force_tracking,
)
from teleop_live.run.recordings.npz import read_recording

ROOT = Path(__file__).resolve().parent.parent
URDF = str(ROOT / "urdf" / "planar_2dof.urdf")
Q0 = np.array([0.3141592653589793, 0.37699111843077515])  # the wall preset's pose
H = 0.001


def _meta(wall: bool = False) -> dict:
    """The parts of a recording's meta that field.py reads (the sandbox's arms, no lag)."""
    return {
        "sim": {"dt": H},
        "robot": {"urdf_master_path": URDF, "urdf_slave_path": URDF, "ee_frame": "",
                  "gravity": [0.0, 0.0, -9.81], "armature": [0.0]},
        "plant": {"mass_scale": [1.1], "inertia_scale": [1.1], "length_scale": [1.0]},
        "initial": {"q_m": Q0.tolist(), "q_s": Q0.tolist()},
        "envelope": {"k_inf": [0.1], "master_a": None, "master_b": None},
        "gains": {"proposed": {"ref_lag": 0.0}},
        "environment": {"wall": wall, "point": [0.68, 0.0, 0.347], "normal": [-1.0, 0.0, 0.0],
                        "stiffness": 20000.0, "damping": 20.0},
    }  # fmt: skip


def _arrays(N: int, n: int = 2) -> dict[str, np.ndarray]:
    """Arms at rest at Q0, no force, no torque, no delay."""
    z = np.zeros((N, n))
    q = np.tile(Q0, (N, 1))
    return {
        "t": np.arange(N) * H, "qm": q.copy(), "qs": q.copy(), "dqm": z.copy(), "dqs": z.copy(),
        "taum": z.copy(), "taus": z.copy(), "fh": z.copy(), "fe": z.copy(),
        "Tm": np.zeros(N), "Ts": np.zeros(N),
    }  # fmt: skip


def test_a_sinusoidal_lag_gives_its_rms():
    """q_s lags q_m(t - T_m) = A sin(w t) by tau: the error is 2 A sin(w tau / 2) cos(...),
    RMS sqrt(2) A sin(w tau / 2) over whole periods, max 2 A sin(w tau / 2)."""
    N, A, w, tau = 4000, 0.2, 2 * math.pi, 0.05  # 4 whole periods
    a = _arrays(N)
    t = a["t"]
    a["qm_delayed"] = Q0 + A * np.sin(w * t)[:, None]
    a["qs"] = Q0 + A * np.sin(w * (t - tau))[:, None]
    m = field_metrics(a, _meta())
    amp = 2 * A * math.sin(w * tau / 2)
    assert m["tracking"]["rms"] == pytest.approx([amp / math.sqrt(2)] * 2, rel=1e-6)
    assert m["tracking"]["max"] == pytest.approx([amp] * 2, rel=1e-4)
    assert 0 < m["tracking"]["rms_ee"] < m["tracking"]["max_ee"]
    json.dumps(m, allow_nan=False)


def test_q_m_delayed_is_rebuilt_from_the_delays():
    a = _arrays(10)
    a["qm"] = Q0 + np.arange(10)[:, None] * 0.01
    a["Tm"] = np.full(10, 3 * H)
    qmd = delayed_master(a, _meta())
    assert np.array_equal(qmd[3:], a["qm"][:7]) and np.array_equal(qmd[:3], np.tile(Q0, (3, 1)))


def test_a_constant_offset_is_the_drift():
    a = _arrays(2000)
    offset = np.array([0.02, -0.03])
    a["qm"] = a["qm"] + offset
    drift = field_metrics(a, _meta())["drift"]
    nominal = arms(_meta())["nominal"]
    gap = np.linalg.norm(nominal[0].ee_position(Q0 + offset) - nominal[1].ee_position(Q0))
    assert drift["mean"] == pytest.approx(np.abs(offset).tolist(), abs=1e-15)
    assert drift["last"] == pytest.approx(np.abs(offset).tolist(), abs=1e-15)
    assert drift["mean_ee"] == pytest.approx(gap, rel=1e-12)
    assert drift["from"] == 0.0 and drift["time"] == pytest.approx(2.0)


def test_no_rest_no_drift():
    a = _arrays(2000)
    a["dqm"][:, 0] = 0.5
    assert field_metrics(a, _meta())["drift"] is None


def test_a_constant_power_gives_its_energy():
    """F_h . q'_m = 2 N m x 0.25 rad/s = 0.5 W for 2 s: 1 J in at the hand, the port the same."""
    a = _arrays(2000)
    a["fh"][:, 0], a["dqm"][:, 0] = 2.0, 0.25
    e = energy_series(a, _meta())
    assert e["hand"][-1] == pytest.approx(1.0, rel=1e-12)
    assert e["port"][-1] == pytest.approx(1.0, rel=1e-12)
    assert e["hand"][999] == pytest.approx(0.5, rel=1e-12)
    assert np.all(e["environment"] == 0.0)


def test_a_slave_that_works_on_its_environment_has_a_negative_observer():
    """F_e . q'_s = 3 N m x 0.1 rad/s = 0.3 W given to the environment for 2 s: PO_s ends at
    -0.6 J, its minimum; the controllers' energy counts tau - G_o (here tau = G_o: none)."""
    a = _arrays(2000)
    a["fe"][:, 0], a["dqs"][:, 0] = 3.0, 0.1
    nominal = arms(_meta())["nominal"]
    a["taus"] = np.tile(nominal[1].gravity(Q0), (2000, 1))
    a["taum"] = np.tile(nominal[0].gravity(Q0), (2000, 1))
    energy = field_metrics(a, _meta())["energy"]
    assert energy["po_slave_min"] == pytest.approx(-0.6, rel=1e-12)
    assert energy["po_slave_final"] == energy["po_slave_min"]
    assert energy["port_final"] == pytest.approx(-0.6, rel=1e-12)
    assert energy["controllers_final"] == pytest.approx(0.0, abs=1e-12)


def test_steady_contact_compares_the_forces():
    a = _arrays(1000)
    a["fe"][300:], a["fh"][300:] = [2.0, 1.0], [1.0, 0.5]
    ft = force_tracking(a, _meta())
    assert ft["time"] == pytest.approx(0.7)
    assert ft["ratio"] == pytest.approx(0.5) and ft["relative_error"] == pytest.approx(0.5)
    a["fe"][:] = 0.0
    assert force_tracking(a, _meta()) is None


@pytest.fixture(scope="module")
def wall_runs(tmp_path_factory):
    """The wall preset (20 kN/m, 500 ms each way, a 10 N push for 3 s) under p_d and wave,
    with --field --out: {law: (stdout, arrays, meta)}."""
    out = {}
    folder = tmp_path_factory.mktemp("wall")
    for law in ("p_d", "wave"):
        path = folder / f"{law}.npz"
        assert main(["run", "wall", "--controller", law, "--field", "--json",
                     "--out", str(path)]) == 0  # fmt: skip
        out[law] = read_recording(path)
    return out


@pytest.mark.parametrize("law", ["p_d", "wave"])
def test_the_wall_run_records_its_field_metrics(wall_runs, law):
    arrays, meta = wall_runs[law]
    assert meta["field"] == field_metrics(arrays, meta)  # recomputable from the recording


@pytest.mark.parametrize("law", ["p_d", "wave"])
def test_the_wall_s_force_follows_its_stiffness(wall_runs, law):
    """Peak force ~ k x penetration, within the damping's share c v (v the speed into the wall,
    plus the sample the force and the position are apart)."""
    arrays, meta = wall_runs[law]
    f = meta["field"]
    c = f["contact"]
    env = meta["environment"]
    assert c["contact"] and c["time"] > 0.1 and c["first"] > 0.2
    spring = env["stiffness"] * c["penetration"]
    share = env["damping"] * c["impact_speed"] + env["stiffness"] * c["impact_speed"] * H
    assert 5.0 < c["peak_force"] < 30.0
    assert abs(c["peak_force"] - spring) <= share + 0.05 * spring
    assert all(math.isfinite(v) for v in f["energy"].values())
    assert np.abs(arrays["fe"]).max() > CONTACT_FORCE


def test_the_wall_under_p_d_tracks_the_force(wall_runs):
    f = wall_runs["p_d"][1]["field"]
    ft = f["force_tracking"]
    assert ft is not None and ft["time"] > 1.0
    assert 0.0 < ft["ratio_pushing"] < 2.0 and ft["relative_error"] >= 0.0
    assert f["free_motion"]["bound_per_joint"] == pytest.approx([0.1 / (1.0 + 2 * 0.1)] * 2)
