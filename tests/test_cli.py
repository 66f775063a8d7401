"""`teleop-live run`: recordings, metrics, bad input as one line and exit 2, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from teleop_live.cli import main
from teleop_live.engine.simulation import RECORDED
from teleop_live.run.recordings.npz import read_recording

ROOT = Path(__file__).resolve().parent.parent
PAPER = (ROOT / "web_config" / "scenarios" / "paper_sim.toml").read_text()


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "teleop_live", *args],
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_run_writes_the_recording(tmp_path, capsys, suffix):
    out = tmp_path / f"run{suffix}"
    assert main(["run", "paper_sim", "--duration", "0.3", "--out", str(out), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["samples"] == 300
    arrays, meta = read_recording(out)
    assert set(arrays) == set(RECORDED)
    assert arrays["qm"].shape == (300, 2) and arrays["t"].shape == (300,)
    assert meta["controller"]["name"] == "proposed"
    assert meta["robot"]["urdf_master_path"].endswith("planar_2dof.urdf")
    assert meta["models"]["actual"][0]["masses"][0] == pytest.approx(1.2)
    assert "package_version" in meta
    if suffix == ".npz":
        with np.load(out) as z:
            assert set(z.files) == set(RECORDED) | {"meta"}


def _bad(tmp_path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("duration = 20.0", "duratoin = 20.0"), "unknown key scenario.duratoin"),
        (("T_m = 0.6 ", "T_m = -0.6 "), "channel.T_m must be a delay >= 0 s, got -0.6"),
        (("K1 = 100.0", "K1 = nan"), "gains.proposed.K1 must be finite, got nan"),
        (('urdf = "../../urdf/planar_2dof.urdf"', 'urdf = "missing.urdf"'), "URDF not found"),
        (('name = "proposed"', 'name = "lqr"'), "unknown controller 'lqr'"),
    ],
)
def test_bad_scenarios_exit_2_with_one_line(tmp_path, edit, message):
    text = PAPER.replace(*edit)
    assert text != PAPER
    path = _bad(tmp_path, text.replace("../../urdf/", str(ROOT / "urdf") + "/"))
    r = _cli("run", str(path), "--duration", "0.01")
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr


def test_prismatic_urdf_exits_2(tmp_path):
    urdf = (
        (ROOT / "urdf" / "planar_2dof.urdf")
        .read_text()
        .replace('name="joint1" type="revolute"', 'name="joint1" type="prismatic"')
    )
    (tmp_path / "slide.urdf").write_text(urdf)
    path = _bad(tmp_path, PAPER.replace('"../../urdf/planar_2dof.urdf"', '"slide.urdf"'))
    r = _cli("run", str(path), "--duration", "0.01")
    assert r.returncode == 2
    assert "joint 'joint1' is prismatic" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_missing_scenario_and_bad_duration():
    r = _cli("run", "no_such_scenario.toml")
    assert r.returncode == 2 and "scenario file not found" in r.stderr
    r = _cli("run", "paper_sim", "--duration", "-1")
    assert r.returncode == 2 and "--duration must be > 0" in r.stderr


def test_ctrl_c_leaves_a_readable_recording(tmp_path):
    out = tmp_path / "interrupted.npz"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "teleop_live",
            "run",
            "paper_sim",
            "--duration",
            "600",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline:  # the first checkpoint
        time.sleep(0.2)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    arrays, meta = read_recording(out)
    n = arrays["t"].size
    assert n > 1000
    assert meta["completed_steps"] >= n
    for a in arrays.values():
        assert a.shape[0] == n and np.isfinite(a).all()
