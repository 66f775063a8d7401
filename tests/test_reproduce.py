"""``teleop-live reproduce --quick``: files, numbers recomputable from the recordings, verdicts,
determinism. Two quick runs (2 s each of 12 runs) keep the module well under a minute."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from teleop_live.cli import main
from teleop_live.metrics import run_metrics
from teleop_live.recording import read_recording
from teleop_live.reproduce.report import COLUMNS, TABLE_HEAD
from teleop_live.reproduce.runs import CONTROLLERS, SCENARIOS, run_matrix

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
    assert main(["reproduce", "--quick", "--out", str(first)]) == 0
    assert main(["reproduce", "--quick", "--out", str(second), "--jobs", "2"]) == 0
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
    assert len(rows) == 2 * len(SCENARIOS) * len(CONTROLLERS)
    by_cell = {(r[0], r[1], r[2]): r for r in rows}
    for spec in run_matrix(quick=True):
        arrays, meta = read_recording(out / "runs" / f"{spec.key}.npz")
        expected = run_metrics(arrays, meta)
        assert metrics["runs"][spec.key]["metrics"] == expected
        for side in ("master", "slave"):
            row = by_cell[(spec.scenario, spec.controller, side)]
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


def test_two_runs_give_identical_metrics(out_dirs: tuple[Path, Path]) -> None:
    first, second = out_dirs
    assert (first / "metrics.json").read_bytes() == (second / "metrics.json").read_bytes()


def test_bad_jobs_is_a_user_error(tmp_path: Path) -> None:
    assert main(["reproduce", "--quick", "--jobs", "0", "--out", str(tmp_path)]) == 2
