"""``teleop-live reproduce --quick``: files, numbers recomputable from the recordings, verdicts,
determinism, claim (b) judged from its K1 sweep's rows. Two quick runs (2 s each of 12 runs
and of the 4 runs of the K1 sweep) keep the module around a minute."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from teleop_live.cli import main
from teleop_live.reproduce.claims import claim_b
from teleop_live.reproduce.report import COLUMNS, TABLE_HEAD, window_section
from teleop_live.reproduce.runs import CONTROLLERS, PRACTICE_RUNS, SCENARIOS, run_matrix, run_one
from teleop_live.reproduce.window import CLAIM_B, judge_window
from teleop_live.run.metrics import run_metrics
from teleop_live.run.recordings.npz import read_recording
from teleop_live.sweep import read_results

FIGURES = (
    "fig02_human_force.png",
    "fig03_master_errors_nftsm.png",
    "fig04_slave_errors_nftsm.png",
    "fig05_slave_positions_nftsm.png",
    "fig06_master_errors_proposed.png",
    "fig07_slave_errors_proposed.png",
    "fig08_slave_positions_proposed.png",
    "fig10_exp_200ms_positions.png",
    "fig11_exp_200ms_xi_slave.png",
    "fig12_exp_200ms_torque_slave.png",
    "fig13_exp_600ms_positions.png",
    "fig14_exp_600ms_xi_slave.png",
    "fig15_exp_600ms_torque_slave.png",
    "compare_paper_sim.png",
)


@pytest.fixture(scope="module")
def out_dirs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    first = tmp_path_factory.mktemp("reproduce_a")
    second = tmp_path_factory.mktemp("reproduce_b")
    assert main(["reproduce", "--quick", "--out", str(first)]) == 0  # on 2 worker processes
    return first, second


def _table_rows(report: str) -> list[list[str]]:
    """The metrics table's body rows, as cells."""
    lines = report.splitlines()
    head = "| " + " | ".join(TABLE_HEAD) + " |"
    start = lines.index(head)
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def test_writes_every_file(out_dirs: tuple[Path, Path]) -> None:
    out = out_dirs[0]
    assert (out / "report.md").is_file()
    assert (out / "metrics.json").is_file()
    for spec in run_matrix(quick=True):
        assert (out / "runs" / f"{spec.key}.npz").is_file(), spec.key
    for name in FIGURES:
        path = out / "figures" / name
        assert path.is_file() and path.stat().st_size > 10_000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"(figures/{name})" in (out / "report.md").read_text(encoding="utf-8")


def test_numbers_equal_run_metrics_of_the_recordings(out_dirs: tuple[Path, Path]) -> None:
    out = out_dirs[0]
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    rows = _table_rows((out / "report.md").read_text(encoding="utf-8"))
    # every (scenario, controller) pair, (16) with recovery on once per scenario, and the
    # practice forms of (38) and (16) on paper_sim
    assert len(rows) == 2 * (len(SCENARIOS) * (len(CONTROLLERS) + 1) + len(PRACTICE_RUNS))
    by_cell = {(r[0], r[1], r[2]): r for r in rows}
    for spec in run_matrix(quick=True):
        arrays, meta = read_recording(out / "runs" / f"{spec.key}.npz")
        expected = run_metrics(arrays, meta)
        assert metrics["runs"][spec.key]["metrics"] == expected
        law = spec.controller + (" + reseed" if spec.recovery == "reseed" else "")
        law += " + practice" if spec.practice else ""
        for side in ("master", "slave"):
            row = by_cell[(spec.scenario, law, side)]
            for i, (header, key, decimals) in enumerate(COLUMNS):
                cell, value = row[3 + i], expected[side][key]
                if decimals is None:
                    assert int(cell) == value, (spec.key, side, header)
                else:
                    assert abs(float(cell) - value) <= 0.5 * 10.0**-decimals + 1e-12, (
                        spec.key,
                        side,
                        header,
                        cell,
                        value,
                    )


def test_claims_have_a_verdict_line_each(out_dirs: tuple[Path, Path]) -> None:
    out = out_dirs[0]
    report = (out / "report.md").read_text(encoding="utf-8")
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    for key in "abcd":
        verdict = metrics["claims"][key]["verdict"]
        assert verdict in ("Reproduced", "Not reproduced")
        lines = [ln for ln in report.splitlines() if f"Verdict ({key}): **{verdict}**" in ln]
        assert len(lines) == 1, key
    assert "Quick mode" in report


def test_a_run_again_in_this_process_gives_the_identical_recording(
    out_dirs: tuple[Path, Path],
) -> None:
    """The workers' recordings do not depend on the pool: (16) as written, (38) and the
    practice form, each run again here, equal the reproduce's to the last bit."""
    first, second = out_dirs
    matrix = run_matrix(quick=True)
    picks = [s for s in matrix if s.key in ("paper_sim__proposed", "paper_exp_600ms__nftsm")]
    picks += [s for s in matrix if s.practice][:1]
    assert len(picks) == 3
    for spec in picks:
        path = second / f"{spec.key}.npz"
        assert run_one(spec, str(path)).error is None
        again, _ = read_recording(path)
        ref, _ = read_recording(first / "runs" / f"{spec.key}.npz")
        assert again.keys() == ref.keys()
        for name in ref:
            assert np.array_equal(again[name], ref[name]), (spec.key, name)


def test_bad_jobs_is_a_user_error(tmp_path: Path) -> None:
    assert main(["reproduce", "--quick", "--jobs", "0", "--out", str(tmp_path)]) == 2


# --- claim (b) over its K1 window -----------------------------------------------------------


def _sweep_rows(out: Path) -> list[dict[str, str]]:
    return read_results(out / "sweep_claim_b" / "results.csv")


def _outside(r: dict[str, str]) -> int:
    return int(r["master.outside_samples"]) + int(r["slave.outside_samples"])


def _expected(
    rows: list[dict[str, str]], values: tuple[float, ...], recovery: str = "none"
) -> dict[float, bool]:
    """Claim (b) per K1, recomputed here from the rows alone (one recovery setting)."""

    def row(k1: float, ctrl: str) -> dict[str, str]:
        (r,) = [
            x
            for x in rows
            if float(x["gains.proposed.K1"]) == k1
            and x["controller"] == ctrl
            and x.get("controller.recovery", "none") == recovery
        ]
        return r

    out = {}
    for k1 in values:
        p, n = row(k1, "proposed"), row(k1, "nftsm")
        clamps = int(p["barrier_clamps.master"]) + int(p["barrier_clamps.slave"])
        recoveries = int(p["master.recoveries"]) + int(p["slave.recoveries"])
        held = p["status"] == "ok" and _outside(p) == 0 and clamps == 0 and recoveries == 0
        out[k1] = held and _outside(n) > 0
    return out


def test_claim_b_verdict_is_computed_from_the_sweep_rows(out_dirs: tuple[Path, Path]) -> None:
    out = out_dirs[0]
    rows = _sweep_rows(out)
    values = CLAIM_B.quick
    assert len(rows) == 2 * len(values) * 2  # (16), (38) x K1 x recovery none, reseed
    assert {r["status"] for r in rows} <= {"ok", "diverged"}
    holds = _expected(rows, values)
    window = [k for k in values if holds[k]]
    verdict = "Reproduced" if window else "Not reproduced"
    at_preset = "Reproduced" if holds[100.0] else "Not reproduced"
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    b = metrics["claims"]["b"]
    assert b["verdict"] == verdict and b["verdict_at_preset"] == at_preset
    assert b["numbers"]["window"]["groups"][0]["window"] == window
    report = (out / "report.md").read_text(encoding="utf-8")
    assert f"Verdict (b): **{verdict}**" in report
    where = " (controller.recovery = none)"  # the paper's law: the reference verdict
    assert f"Verdict (b) over the window{where}: **{verdict}**." in report
    assert f"Verdict (b) at the preset K1 = 100{where}: **{at_preset}**." in report
    assert "(figures/claim_b_window.png)" in report
    assert (out / "figures" / "claim_b_window.png").stat().st_size > 10_000
    # every table row shows the rows' numbers (one table per recovery setting, in order)
    for k1 in values:
        lines = [ln for ln in report.splitlines() if ln.startswith(f"| {k1:g} ")]
        assert len(lines) == 2
        for line, recovery in zip(lines, ("none", "reseed"), strict=True):
            for r in rows:
                if float(r["gains.proposed.K1"]) == k1 and r["controller.recovery"] == recovery:
                    peaks = f"{float(r['master.peak_xi']):.3f} / {float(r['slave.peak_xi']):.3f}"
                    assert peaks in line
    # and the second setting's verdict is computed from its own rows
    holds_on = _expected(rows, values, "reseed")
    second = b["numbers"]["window"]["groups"][1]
    assert second["window"] == [k for k in values if holds_on[k]]


def test_the_sweep_row_at_the_preset_is_the_matrix_run(out_dirs: tuple[Path, Path]) -> None:
    out = out_dirs[0]
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    for ctrl in ("proposed", "nftsm"):
        (row,) = [
            r
            for r in _sweep_rows(out)
            if float(r["gains.proposed.K1"]) == 100.0
            and r["controller"] == ctrl
            and r["controller.recovery"] == "none"  # the preset's setting
        ]
        run = metrics["runs"][f"paper_sim__{ctrl}"]["metrics"]
        for side in ("master", "slave"):
            for key, value in run[side].items():
                assert row[f"{side}.{key}"] == (
                    repr(value) if isinstance(value, float) else str(value)
                )


def test_the_verdict_follows_the_rows_and_variants_are_data(out_dirs: tuple[Path, Path]) -> None:
    """Edit the real rows: the verdicts follow them. A second swept key (as
    controller.recovery is) is one more entry in `variants`, judged per value."""
    rows = [dict(r) for r in _sweep_rows(out_dirs[0]) if r["controller.recovery"] == "none"]
    for r in rows:
        del r["controller.recovery"]
    for r in rows:  # (38) leaves the envelope at K1 = 80 only
        nftsm = r["controller"] == "nftsm"
        r["master.outside_samples"] = "7" if nftsm and float(r["gains.proposed.K1"]) == 80 else "0"
        if not nftsm:
            r["master.outside_samples"] = r["slave.outside_samples"] = "0"
            r["barrier_clamps.master"] = r["barrier_clamps.slave"] = "0"
            r["status"] = "ok"
    one = dataclasses.replace(CLAIM_B, variants={})
    w = judge_window(rows, one, quick=True, preset=100.0)
    (g,) = w["groups"]
    assert g["window"] == [80.0] and g["verdict"] == "Reproduced"
    assert g["verdict_at_preset"] == "Not reproduced"
    claim = claim_b({}, w)
    assert claim["verdict"] == "Reproduced" and "K1 = 80" in claim["detail"]
    assert "Verdict (b) at the preset K1 = 100: **Not reproduced**." in window_section(claim, None)

    sweep = CLAIM_B  # variants: controller.recovery in (none, reseed)
    two = []
    for recovery in ("none", "reseed"):
        for r in rows:
            r2 = {**r, "controller.recovery": recovery}
            if recovery == "reseed" and r2["controller"] == "nftsm":
                r2["master.outside_samples"] = "3"  # now (38) leaves it everywhere
            two.append(r2)
    none, reseed = judge_window(two, sweep, quick=True, preset=100.0)["groups"]
    assert none["variant"] == "controller.recovery = none" and none["window"] == [80.0]
    assert reseed["window"] == [80.0, 100.0] and reseed["verdict_at_preset"] == "Reproduced"
    missing = judge_window(rows[:1], one, quick=True, preset=100.0)["groups"][0]
    assert missing["verdict"] == "Not reproduced"
    assert all(pt["nftsm_violated"] is None for pt in missing["points"])
