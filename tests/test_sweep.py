"""`teleop-live sweep`: values, validation before any run, the same rows on every executor
(this process, a process pool, a Dask LocalCluster, real `dask scheduler` / `dask worker`
processes on loopback), Ctrl-C and --resume, the speed-up line and the figures.

Runs are 0.5 s of paper_sim (a 2x2 grid is 4 runs), so the module stays around a minute.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import psutil
import pytest

from teleop_live.cli import main
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import check
from teleop_live.spec.scenario import SECTIONS, ControllerSection
from teleop_live.sweep import (
    Axis,
    DaskExecutor,
    InlineExecutor,
    PoolExecutor,
    SweepOutcome,
    parse_set,
    plan_sweep,
    read_results,
    run_sweep,
    worker,
)
from teleop_live.sweep.figures import plot_sweep
from teleop_live.sweep.results import clean_tail
from teleop_live.sweep.run import summary_lines
from teleop_live.sweep.values import expand_range
from teleop_live.sweep.worker import flatten

ROOT = Path(__file__).resolve().parent.parent
DASK = Path(sys.executable).with_name("dask")
GRID = [Axis("gains.proposed.K1", (80.0, 100.0)), Axis("channel.T_s", (0.3, 0.6))]
"""The 2x2 grid; (100, 0.6) is paper_sim's own point."""
GRID_ARGS = ["--set", "gains.proposed.K1=80.0,100.0", "--set", "channel.T_s=0.3,0.6"]
DURATION = 0.5


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "teleop_live", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        **kw,
    )


def _numbers(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """Rows without the wall and CPU times (the only columns that may differ by executor)."""
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cpu_s")} for r in rows]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SweepOutcome]:
    """The 2x2 grid on a pool of 2 spawned processes (the reference rows)."""
    out = tmp_path_factory.mktemp("sweep_pool")
    plan = plan_sweep("paper_sim", GRID, duration=DURATION)
    with PoolExecutor(2) as ex:
        outcome = run_sweep(plan, out, ex, speedup_sample=1, progress=False, log=lambda s: None)
    return out, outcome


# --- values and validation (no runs) ------------------------------------------------------


def test_values_lists_ranges_toml_and_words():
    assert parse_set("gains.proposed.K1=60,70,80").values == (60, 70, 80)
    assert parse_set("gains.proposed.K1=10:200:10").values == tuple(range(10, 201, 10))
    assert parse_set("channel.T_s=0.1:0.5:0.1").values == (0.1, 0.2, 0.3, 0.4, 0.5)
    assert parse_set("channel.T_s=0.6,0.1:0.3:0.1").values == (0.6, 0.1, 0.2, 0.3)
    assert parse_set("plant.mass_scale=[1.0, 1.2],[1.2,1.4]").values == ([1.0, 1.2], [1.2, 1.4])
    assert parse_set('controller.recovery=none,"reseed"').values == ("none", "reseed")
    assert parse_set("environment.wall=true,false").values == (True, False)
    assert expand_range("100:60:-20", "x") == [100, 80, 60]
    assert expand_range("1:2:0.4", "x") == [1.0, 1.4, 1.8]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("gains.proposed.K1", "must be KEY=VALUES"),
        ("K1=1,2", "dotted scenario path"),
        ("gains.proposed.K1=10:1:5", "never reaches its stop"),
        ("gains.proposed.K1=1:2:0", "never reaches its stop"),
        ("gains.proposed.K1=60,,70", "empty value"),
        ("gains.proposed.K1=60,60", "the value 60 appears twice"),
        ("gains.proposed.K1=0:1e9:1", "at most 10000"),
        ("gains.proposed.K1=6 0", "cannot read the value '6 0'"),
    ],
)
def test_bad_values_name_the_problem(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_set(text)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "gains.proposed.K9=1"], "unknown key gains.proposed.K9"),
        (["--set", "gains.proposed.K1=60,-1"], "--set gains.proposed.K1=-1: gains.proposed.K1"),
        (["--set", "channel.T_s=0.6,9"], "--set channel.T_s=9: channel.T_s can reach 9"),
        (["--set", "nosuch.key=1"], "unknown section [nosuch]"),
        (["--set", "channel.T_s.value=0.3"], "channel.T_s is 0.6 in the scenario, not a table"),
        (["--set", "controller.torque_limit=ten"], "controller.torque_limit must be a number"),
        (["--set", "controller.name=p_d"], "use --controllers"),
        (["--set", "robot.urdf=missing.urdf"], "URDF file not found"),
        (["--controllers", "proposed,nosuch"], "unknown controller 'nosuch'"),
        (["--duration", "-1"], "--duration must be > 0"),
        (["--seeds", "0"], "--seeds must be >= 1"),
        (  # each value valid alone, not together: both are named
            ["--set", "channel.T_s=4", "--set", "channel.jitter_s=0,2"],
            "channel.T_s=4, channel.jitter_s=2: channel.T_s can reach 6.0",
        ),
    ],
)
def test_a_bad_key_or_value_exits_2_before_any_run(tmp_path, capsys, args, message):
    out = tmp_path / "never"
    argv = ["sweep", "paper_sim", *args, "--out", str(out)]
    if "--duration" not in args:
        argv += ["--duration", "0.5"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert err.count("\n") == 1  # one line, no traceback
    assert not out.exists()  # nothing started


def test_a_key_the_loader_learns_later_is_swept_with_no_change(monkeypatch):
    """A key added to a scenario section (as [controller] recovery will be) is swept and
    validated by the loader, with no change to the sweep."""

    @dataclass(frozen=True)
    class WithRecovery(ControllerSection):
        recovery: str = "none"
        """none or reseed."""

        def __post_init__(self) -> None:
            super().__post_init__()
            check(self.recovery in ("none", "reseed"), "recovery", "must be none or reseed")

    monkeypatch.setitem(SECTIONS, "controller", WithRecovery)
    plan = plan_sweep("paper_sim", [parse_set("controller.recovery=none,reseed")])
    assert [p.data["controller"]["recovery"] for p in plan.points] == ["none", "reseed"]
    with pytest.raises(ConfigError, match="--set controller.recovery=bogus: controller.recovery"):
        plan_sweep("paper_sim", [parse_set("controller.recovery=none,bogus")])


def test_grid_is_the_product_times_controllers_times_seeds():
    plan = plan_sweep("paper_sim", GRID, controllers=["proposed", "nftsm"], seeds=2)
    assert len(plan.points) == 2 * 2 * 2 * 2
    p = plan.points[0]
    assert p.data["gains"]["proposed"]["K1"] == 80.0 and p.data["channel"]["T_s"] == 0.3
    assert {(q.controller, q.seed) for q in plan.points} == {
        (c, s) for c in ("proposed", "nftsm") for s in (0, 1)
    }
    assert len({q.key for q in plan.points}) == len(plan.points)


# --- the same rows on every executor --------------------------------------------------------


def test_pool_rows_are_run_json_and_the_speedup_is_measured(pool_run, capsys):
    out, outcome = pool_run
    rows = read_results(out / "results.csv")
    assert [(r["gains.proposed.K1"], r["channel.T_s"]) for r in rows] == [
        ("80.0", "0.3"),
        ("80.0", "0.6"),
        ("100.0", "0.3"),
        ("100.0", "0.6"),
    ]
    assert all(r["status"] == "ok" and r["controller"] == "proposed" for r in rows)
    # paper_sim's own point is exactly what `run --json` prints, every metric
    assert main(["run", "paper_sim", "--duration", str(DURATION), "--json"]) == 0
    expected = flatten(json.loads(capsys.readouterr().out))
    row = rows[3]
    for k, v in expected.items():
        assert row[k] == ("" if v is None else repr(v) if isinstance(v, float) else str(v)), k
    s = outcome.speedup
    assert s is not None and s.sample == 1 and s.identical and s.factor > 0
    text = "\n".join(summary_lines(outcome))
    assert "runs/s" in text and "speed-up 1 -> 2 jobs" in text and "bit for bit" in text


def test_local_cluster_with_two_worker_processes_gives_identical_rows(pool_run, tmp_path):
    pytest.importorskip("distributed")
    plan = plan_sweep("paper_sim", GRID, duration=DURATION)
    with DaskExecutor("local", jobs=2) as ex:
        pids = set(ex.worker_pids().values())
        assert len(pids) == 2 and os.getpid() not in pids  # two real worker processes
        run_sweep(plan, tmp_path, ex, speedup_sample=0, progress=False, log=lambda s: None)
    reference = read_results(pool_run[0] / "results.csv")
    assert _numbers(read_results(tmp_path / "results.csv")) == _numbers(reference)


def test_one_job_in_process_gives_identical_rows(pool_run, tmp_path):
    plan = plan_sweep("paper_sim", GRID, duration=DURATION)
    with InlineExecutor() as ex:
        outcome = run_sweep(plan, tmp_path, ex, progress=False, log=lambda s: None)
    assert outcome.speedup is None  # one job: nothing to compare
    reference = read_results(pool_run[0] / "results.csv")
    assert _numbers(read_results(tmp_path / "results.csv")) == _numbers(reference)


def test_real_dask_scheduler_and_workers_on_loopback(pool_run, tmp_path):
    """`dask scheduler` and `dask worker` as separate processes on 127.0.0.1, no dashboards,
    and the CLI submitting to them: the same rows as the process pool."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port)]
                + ["--no-dashboard", "--no-jupyter"],
                cwd=tmp_path,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        procs.append(
            subprocess.Popen(
                [str(DASK), "worker", address, "--nworkers", "2", "--nthreads", "1"]
                + ["--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp_path)],
                cwd=tmp_path,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        from distributed import Client

        deadline = time.monotonic() + 90
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        out = tmp_path / "out"
        cmd = ["sweep", "paper_sim", *GRID_ARGS, "--duration", str(DURATION)]
        sweep = _cli(*cmd, "--dask", address, "--speedup-sample", "0", "--out", str(out))
        procs.append(sweep)
        stdout, stderr = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, stderr
        assert f"Dask scheduler {address}, 2 workers, 2 threads" in stdout
    finally:
        for proc in reversed(procs):  # the sweep (if still there), the workers, the scheduler
            proc.send_signal(signal.SIGINT)
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    reference = read_results(pool_run[0] / "results.csv")
    assert _numbers(read_results(out / "results.csv")) == _numbers(reference)


# --- Ctrl-C and --resume ----------------------------------------------------------------------


def test_ctrl_c_keeps_finished_rows_and_resume_does_not_redo_them(tmp_path):
    out = tmp_path / "out"
    args = ["sweep", "paper_sim", "--set", "gains.proposed.K1=60:130:10"]
    args += ["--duration", str(DURATION), "--out", str(out)]
    p = _cli(*args, "--jobs", "2")
    results = out / "results.csv"
    deadline = time.monotonic() + 180
    workers: list[psutil.Process] = []
    try:
        while len(read_results(results)) < 2:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no rows in time"
            workers = psutil.Process(p.pid).children(recursive=True) or workers
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, stderr
    assert time.monotonic() - t0 < 20  # the running runs are stopped, not waited for
    assert "interrupted" in stdout and "--resume" in stdout
    # the workers (and multiprocessing's resource tracker, which follows its parent) are gone
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert workers and not [w for w in alive if w.status() != psutil.STATUS_ZOMBIE]
    before = read_results(results)
    assert 2 <= len(before) < 8, "the sweep ended before the interrupt: make it longer"
    assert results.read_bytes().endswith(b"\n")

    again = subprocess.run(
        [sys.executable, "-m", "teleop_live", *args, "--resume", "--jobs", "1"],
        check=False,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert again.returncode == 0, again.stderr
    assert f"--resume keeps {len(before)} finished runs, {8 - len(before)} to run" in again.stderr
    assert f"sweep: {8 - len(before)} runs in" in again.stdout
    after = read_results(results)
    assert [r["gains.proposed.K1"] for r in after] == [str(k) for k in range(60, 131, 10)]
    kept = {r["gains.proposed.K1"]: r for r in after}
    for r in before:  # the same rows, wall time included: not run again
        assert kept[r["gains.proposed.K1"]] == r
    # a narrower grid on --resume runs nothing and loses no row
    narrow = [*args[:3], "gains.proposed.K1=90,80", *args[4:], "--resume"]
    assert main(narrow) == 0
    assert [r["gains.proposed.K1"] for r in read_results(results)][:2] == ["90", "80"]
    assert sorted(map(str, read_results(results))) == sorted(map(str, after))


def test_existing_results_need_resume_and_resume_needs_the_same_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("gains.proposed.K1,controller,seed,status,wall_s\n")
    base = ["sweep", "paper_sim", "--set", "gains.proposed.K1=80", "--out", str(out)]
    assert main([*base, "--duration", "0.5"]) == 2
    err = capsys.readouterr().err
    assert "--resume to finish that sweep" in err and err.count("\n") == 1
    (out / "sweep.json").write_text(json.dumps({"scenario_sha256": "x", "duration": 0.5}))
    assert main([*base, "--duration", "0.5", "--resume"]) == 2
    assert "another scenario file" in capsys.readouterr().err
    (out / "sweep.json").unlink()
    other = ["sweep", "paper_sim", "--set", "channel.T_s=0.6", "--out", str(out), "--resume"]
    assert main(other) == 2
    assert "sweeps gains.proposed.K1, not channel.T_s" in capsys.readouterr().err


def test_a_line_cut_by_a_kill_is_dropped(tmp_path):
    path = tmp_path / "results.csv"
    path.write_text("a,status\n1,ok\n2,o")  # the last line has its two fields, but no end
    assert read_results(path) == [{"a": "1", "status": "ok"}]
    clean_tail(path)
    assert path.read_text() == "a,status\n1,ok\n"
    assert read_results(path) == [{"a": "1", "status": "ok"}]


# --- figures ------------------------------------------------------------------------------


def _row(values: dict[str, str], ctrl: str, peak: float, outside: int, status: str = "ok"):
    row = {**values, "controller": ctrl, "seed": "0", "status": status}
    for side in ("master", "slave"):
        row[f"{side}.peak_xi"] = repr(peak)
        row[f"{side}.outside_samples"] = str(outside)
    return row


def test_figures_for_one_and_two_keys(tmp_path):
    one = plan_sweep("paper_sim", [Axis("gains.proposed.K1", (60.0, 80.0, 100.0))],
                     controllers=["proposed", "nftsm"])  # fmt: skip
    rows = [
        _row({"gains.proposed.K1": "60.0"}, "proposed", 42.0, 900, "diverged"),
        _row({"gains.proposed.K1": "80.0"}, "proposed", 0.4, 0),
        _row({"gains.proposed.K1": "100.0"}, "proposed", 0.36, 0),
        _row({"gains.proposed.K1": "60.0"}, "nftsm", 1.5, 1600),
        _row({"gains.proposed.K1": "80.0"}, "nftsm", 1.1, 490),
        _row({"gains.proposed.K1": "100.0"}, "nftsm", 0.86, 0),
    ]
    path = plot_sweep(one, rows, tmp_path / "one.png")
    assert path is not None and path.stat().st_size > 20_000
    two = plan_sweep("paper_sim", GRID, controllers=["proposed", "nftsm"])
    rows2 = [
        _row(
            {"gains.proposed.K1": k, "channel.T_s": t},
            c,
            1.2 if c == "nftsm" else 0.3,
            5 if c == "nftsm" and k == "80.0" else 0,
        )  # fmt: skip
        for k in ("80.0", "100.0")
        for t in ("0.3", "0.6")
        for c in ("proposed", "nftsm")
    ]
    path2 = plot_sweep(two, rows2, tmp_path / "two.png")
    assert path2 is not None and path2.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    three = plan_sweep("paper_sim", [*GRID, Axis("controller.torque_limit", (30.0,))])
    assert plot_sweep(three, [], tmp_path / "three.png") is None


def test_a_failed_run_is_a_row_and_resume_runs_it_again(tmp_path, monkeypatch, capsys):
    """A run that raises is a `failed` row (the sweep goes on, exit 1); --resume reruns it
    and only it. The first run failing, before any metric column is known, is covered."""
    real = worker.simulate

    def flaky(scenario, *a, **kw):
        if scenario.gains_for("proposed").K1 == 60.0:
            raise RuntimeError("worker lost its disk")
        return real(scenario, *a, **kw)

    monkeypatch.setattr(worker, "simulate", flaky)
    args = ["sweep", "paper_sim", "--set", "gains.proposed.K1=60,80", "--duration", "0.05"]
    args += ["--jobs", "1", "--out", str(tmp_path)]
    assert main(args) == 1
    captured = capsys.readouterr()
    assert "1 FAILED (rerun with --resume)" in captured.out
    assert "RuntimeError: worker lost its disk" in captured.err
    rows = read_results(tmp_path / "results.csv")
    assert [(r["gains.proposed.K1"], r["status"]) for r in rows] == [("60", "failed"), ("80", "ok")]
    assert rows[0]["master.peak_xi"] == "" and rows[0]["error"].startswith("RuntimeError")
    monkeypatch.setattr(worker, "simulate", real)
    assert main([*args, "--resume"]) == 0
    assert "--resume keeps 1 finished runs, 1 to run" in capsys.readouterr().err
    again = read_results(tmp_path / "results.csv")
    assert [(r["gains.proposed.K1"], r["status"]) for r in again] == [("60", "ok"), ("80", "ok")]
    assert again[1] == rows[1]
