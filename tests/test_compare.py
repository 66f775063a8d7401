"""``teleop-live compare`` (teleop_live/compare/): a small comparison end to end, and three of its
report's numbers recomputed from the recordings it leaves (a tracking RMS, a force tracking
ratio, a point of Z_t), by the functions docs/compare.md names."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from teleop_live.compare import compare
from teleop_live.compare.analysis import cartesian_impedance
from teleop_live.compare.tasks import SETTLE
from teleop_live.run.field import arms as field_arms
from teleop_live.run.field import force_tracking, position_tracking
from teleop_live.run.recordings.npz import read_recording
from teleop_live.spec.scenario import scenario_from_dict


@pytest.fixture(scope="module")
def done(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("compare")
    results = compare(out, delays=[0.2], quick=True, jobs=1, progress=False, only=["proposed"])
    return out, results


def test_the_report_has_its_table_figures_and_recordings(done):
    out, results = done
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "| proposed | 0.2 | yes / yes |" in text  # the law holds the wall at 0.2 s
    for name in ("bode_proposed.png", "energy_proposed.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    saved = json.loads((out / "results.json").read_text())
    assert saved["laws"] == ["proposed"] and saved["delays"] == [0.2]
    for run in saved["runs"].values():
        assert (out / run["recording"]).is_file() and f"`{run['recording']}`" in text
    z = saved["zwidth"]["proposed|0.2"]
    assert z["relation"] in ("=", "<", ">=") and z["runs"] >= 2


def test_three_numbers_recomputed_from_the_recordings(done):
    out, results = done
    contact = results["runs"]["proposed|0.2|contact"]
    arrays, meta = read_recording(out / contact["recording"])
    models = field_arms(meta)
    rms = position_tracking(arrays, meta, models)["rms_ee"]
    assert rms == contact["field"]["tracking"]["rms_ee"] and rms > 0.0
    ratio = force_tracking(arrays, meta)["ratio_pushing"]
    assert ratio == contact["field"]["force_tracking"]["ratio_pushing"] and 0.3 < ratio < 3.0
    wall = results["runs"]["proposed|0.2|wall"]
    arrays, meta = read_recording(out / wall["recording"])
    doc = json.loads(json.dumps(meta))  # the recording's own scenario: its hand is the task's
    human = scenario_from_dict({"human": _human(doc)}, "").human
    freqs, Z = cartesian_impedance(arrays, meta, human, SETTLE)
    assert np.allclose(freqs, wall["freqs"])
    assert complex(*wall["Z_t"][0]) == pytest.approx(Z[0], rel=1e-12)


def _human(meta: dict) -> dict:
    """The [human] table of a recording's meta (the resolved scenario), as TOML keys."""
    return {k: v for k, v in meta["human"].items() if v not in (None, [], "")}
