"""`teleop-live run PRESET --figures DIR` on the arm presets: the constraint holds under the
proposed law, the effort limits saturate, the figures are written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from teleop_live.cli import main
from teleop_live.run.figures import write_run_figures
from teleop_live.run.recordings.npz import read_recording

FILES = {
    "errors_master.png",
    "errors_slave.png",
    "slave_positions.png",
    "xi_norm.png",
    "torques.png",
}


@pytest.mark.parametrize(("preset", "effort"), [("so101", 2.94), ("ur5_600ms", 150.0)])
def test_preset_holds_the_envelope_and_draws_its_figures(
    preset: str, effort: float, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    figs = tmp_path / "figs"
    out = tmp_path / "run.npz"
    args = ["run", preset, "--json", "--figures", str(figs), "--out", str(out)]  # its 20 s
    assert main(args) == 0
    m = json.loads(capsys.readouterr().out)
    for side in ("master", "slave"):
        assert m[side]["outside_samples"] == 0
        assert m[side]["peak_xi"] < 1.0
        assert m[side]["peak_torque"] <= effort + 1e-9  # the URDF's effort limit saturates
    assert m["barrier_clamps"] == {"master": 0, "slave": 0}
    assert FILES <= {p.name for p in figs.iterdir()}
    assert all((figs / f).stat().st_size > 10_000 for f in FILES)
    arrays, meta = read_recording(out)
    assert meta["models"]["nominal"][0]["effort_limits"][0] == pytest.approx(effort)
    if preset == "so101":  # the figures can be redrawn from the recording alone (once is enough)
        again = write_run_figures(arrays, meta, tmp_path / "again")
        assert FILES <= {p.name for p in again}


@pytest.mark.parametrize("preset", ["so101", "ur5_600ms"])
def test_default_gains_hold_on_the_real_arms(preset: str) -> None:
    """Scale-aware defaults: the presets without their own [gains.proposed] (K1 = 100, the
    network's constants scaled by each arm's inertia) keep the constraint too."""
    import dataclasses

    from teleop_live.run.runner import simulate
    from teleop_live.spec.scenario import load_scenario

    sc = load_scenario(preset)
    sc = dataclasses.replace(sc, gains={k: v for k, v in sc.gains.items() if k != "proposed"})
    sim, rec, err = simulate(sc.with_duration(10.0))
    assert err is None
    a = rec.arrays()
    for side in ("m", "s"):
        assert (abs(a[f"xi{side}"]) < 1.0).all()
    assert sim.recoveries.tolist() == [0, 0]
