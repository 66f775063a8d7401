"""A law that is not shipped, in one file outside the package (docs/examples/pi_damping.py,
the one docs/controllers.md walks through), runs everywhere a shipped one does: run, a
sweep of two gains, serve (chosen and tuned by commands), bench, and one side of a split.
The second example, docs/examples/scatter.py, is a law with a payload: it runs, its waves
cross the channel T later, and the channel they make stores energy never below zero."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from test_live_support import PlainClient, plain_peer

from teleop_live.controllers import REGISTRY, load
from teleop_live.controllers.base import check_law
from teleop_live.core.errors import ConfigError
from teleop_live.engine.arm import ArmSimulation
from teleop_live.engine.simulation import Simulation
from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer
from teleop_live.spec.channel import DelaySpec
from teleop_live.spec.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "docs" / "examples" / "pi_damping.py"
SCATTER = ROOT / "docs" / "examples" / "scatter.py"
CLI = [sys.executable, "-m", "teleop_live"]


@pytest.fixture(scope="module")
def law_file(tmp_path_factory) -> Path:
    """The example copied into a folder outside the package (nothing else changed)."""
    folder = tmp_path_factory.mktemp("my_laws")
    path = folder / "pi_damping.py"
    shutil.copy(EXAMPLE, path)
    # compile both styles' steps once here (the CLI runs below then load them from the cache)
    sc = load_scenario("paper_sim")
    for cls in ("PIDamping", "PIDampingNumpy"):
        Simulation(sc.with_controller(f"{path}:{cls}")).prepare()
    return path


def _cli(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    out = subprocess.run(
        [*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert out.returncode == 0, out.stdout + out.stderr
    return out


def test_run_from_the_file_and_both_styles_agree_bit_for_bit(law_file):
    """`run --controller path:Class` from another folder; the numpy-style copy of the law
    gives the compiled one's run bit for bit (same operations, same order)."""
    spec = f"{law_file}:PIDamping"
    out = _cli("run", "paper_sim", "--controller", spec, "--duration", "1", "--json",
               cwd=law_file.parent)  # fmt: skip
    metrics = json.loads(out.stdout)
    assert metrics["controller"] == "pi_d"
    sc = load_scenario("paper_sim").with_duration(0.5)
    rows = {}
    for cls in ("PIDamping", "PIDampingNumpy"):
        sim = Simulation(sc.with_controller(f"{law_file}:{cls}"))
        rows[cls] = np.array([sim.step().copy() for _ in range(500)])
        assert sim.compiled == (cls == "PIDamping")
        assert np.abs(sim.controller.state()["sigma"]).max() > 0.0  # the integral moved
    np.testing.assert_array_equal(rows["PIDamping"], rows["PIDampingNumpy"])


def test_a_scenario_names_the_law_by_a_path_relative_to_itself(law_file, tmp_path):
    scenario = law_file.parent / "pi.toml"
    base = (ROOT / "web_config" / "scenarios" / "paper_sim.toml").read_text()
    base = base.replace("../../urdf/", f"{ROOT}/urdf/")
    base = re.sub(r'(?m)^name = "proposed"$', 'name = "pi_damping.py:PIDamping"', base)
    if "pi_damping.py:PIDamping" not in base:
        base += '\n[controller]\nname = "pi_damping.py:PIDamping"\n'
    scenario.write_text(base + "\n[gains.pi_d]\nKi = 2.5\n")
    sc = load_scenario(scenario)
    sim = Simulation(sc)
    assert sim.controller.name == "pi_d" and sim.controller.gains.Ki == 2.5
    with pytest.raises(ConfigError, match="no such file"):
        load("nowhere/law.py:Nope")
    with pytest.raises(ConfigError, match="has no 'Nope'"):
        load(f"{law_file}:Nope")
    with pytest.raises(ConfigError, match=r"gains.pi_d.Kp must be > 0, got -1.0"):
        sim.set_gains({"Kp": -1.0})


def test_sweep_of_two_gains_on_worker_processes(law_file, tmp_path):
    out_dir = tmp_path / "sweep"
    _cli("sweep", "paper_sim", "--controllers", f"{law_file}:PIDamping",
         "--set", "gains.pi_d.Ki=0,10", "--duration", "0.5", "--jobs", "2",
         "--speedup-sample", "0", "--out", str(out_dir), cwd=tmp_path)  # fmt: skip
    with open(out_dir / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    assert {r["controller"] for r in rows} == {"pi_d"}
    assert all(r["status"] == "ok" for r in rows), rows
    # the integral changes the run: the two points differ
    metric = next(k for k in rows[0] if k.startswith("master.") and "e" in k)
    assert rows[0][metric] != rows[1][metric], metric


def test_bench_reports_both_styles(law_file):
    specs = f"{law_file}:PIDamping,{law_file}:PIDampingNumpy"
    out = _cli("bench", "--arms", "planar_2dof", "--steps", "200", "--repeats", "1",
               "--controllers", specs, cwd=law_file.parent)  # fmt: skip
    compiled = re.search(r"pi_d\s+([\d.]+) us\s+ratio\s+([\d.]+) \(user law\)", out.stdout)
    numpy = re.search(
        r"pi_d_numpy\s+([\d.]+) us\s+ratio\s+([\d.]+) \(user law, numpy style\)", out.stdout
    )
    assert compiled and numpy, out.stdout
    assert float(numpy[1]) > float(compiled[1])  # Python between the halves costs


def test_serve_chooses_and_tunes_the_law_by_command(law_file):
    spec = f"{law_file}:PIDamping"
    load(spec)
    endpoint = bus.free_endpoint()
    with SimServer.open(plain_peer(listen=endpoint), "sandbox", ServerConfig()) as server:
        with zenoh.open(plain_peer(connect=endpoint)) as session:
            client = PlainClient(session)
            client.state(timeout=10.0)
            # a command never imports code: a file the operator did not load is refused
            other = law_file.parent / "other_law.py"
            other.write_text("raise SystemExit('imported')\n")
            client.send({"type": "controller", "name": f"{other}:Law", "id": "c0"})
            refusal = client.event(lambda e: e.get("id") == "c0")
            assert refusal["kind"] == "error" and "not loaded here" in refusal["message"]
            client.send({"type": "controller", "name": spec, "id": "c1"})
            client.event(lambda e: e.get("id") == "c1" and e["kind"] == "info")
            client.send({"type": "gains", "gains": {"Ki": 3.0}, "id": "c2"})
            client.event(lambda e: e.get("id") == "c2" and e["kind"] == "info")
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                if client.states and client.states[-1]["controller"] == "pi_d":
                    break
                time.sleep(0.05)
            assert client.states[-1]["controller"] == "pi_d"
            info = client.query_info()
            laws = info["controllers"]
            assert "pi_d" in laws and laws["pi_d"]["Ki"]["unit"] == "N m/(rad s)"
            client.close()
        assert server.running, server.error
        assert server.sim.controller.gains.Ki == 3.0
    assert REGISTRY["pi_d"].name == "pi_d"


def test_headless_serve_with_the_law_in_the_scenario(law_file):
    scenario = law_file.parent / "sandbox_pi.toml"
    text = (ROOT / "web_config" / "scenarios" / "sandbox.toml").read_text()
    text = text.replace("../../urdf/", f"{ROOT}/urdf/")
    text = re.sub(r'(?m)^name = "proposed"$', 'name = "pi_damping.py:PIDamping"', text)
    if "pi_damping.py:PIDamping" not in text:
        text = text.replace("[controller]", '[controller]\nname = "pi_damping.py:PIDamping"')
    scenario.write_text(text)
    out = _cli("serve", str(scenario), "--headless", "--duration", "2",
               "--zenoh-listen", bus.free_endpoint(), cwd=law_file.parent, timeout=180)  # fmt: skip
    assert re.search(r"sim: \d+ steps", out.stdout), out.stdout


def test_one_side_of_a_split_runs_the_law(law_file):
    sc = load_scenario("sandbox").with_controller(f"{law_file}:PIDamping").with_duration(1.0)
    full = Simulation(sc)
    ref = np.array([full.step().copy() for _ in range(500)])
    m, s = ArmSimulation(sc, side="master"), ArmSimulation(sc, side="slave")
    cap = m.channel.capacity
    rows = []
    for k in range(500):
        rows.append(m.step().copy())
        s.step()
        assert s.receive(k, m.channel.ring[k % cap, 0, : m.sample_width]) == "ok"
        assert m.receive(k, s.channel.ring[k % cap, 1, : s.sample_width]) == "ok"
    q = full.layout["qm"]
    np.testing.assert_array_equal(np.array(rows)[:, q], ref[:, q])


def test_an_installed_package_registers_a_law_by_entry_point(tmp_path, monkeypatch):
    """A distribution on sys.path with an entry point in the group teleop_live.controllers:
    `--controller NAME` finds it by its name alone."""
    src = EXAMPLE.read_text().replace(
        'name: ClassVar[str] = "pi_d"', 'name: ClassVar[str] = "pi_ep"'
    )
    (tmp_path / "my_pi_laws.py").write_text(src)
    info = tmp_path / "my_pi_laws-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: my-pi-laws\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[teleop_live.controllers]\npi_ep = my_pi_laws:PIDamping\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("TELEOP_LIVE_COMPILE", "interpret")  # 50 steps: no compile for them
    cls = load("pi_ep")
    assert cls.name == "pi_ep" and REGISTRY["pi_ep"] is cls
    sim = Simulation(load_scenario("paper_sim").with_controller("pi_ep").with_duration(0.1))
    rows = np.array([sim.step().copy() for _ in range(50)])
    assert np.isfinite(rows).all() and sim.controller.name == "pi_ep"


# --- a law with a payload: docs/examples/scatter.py ------------------------------------------
T = 0.2
"""s, the constant delay each way of the scattering runs (the sandbox's)."""


@pytest.fixture(scope="module")
def scatter_file(tmp_path_factory) -> Path:
    """The scattering example copied, unedited, into a folder outside the package."""
    folder = tmp_path_factory.mktemp("my_wave_laws")
    path = folder / "scatter.py"
    shutil.copy(SCATTER, path)
    for cls in ("ScatterLaw", "ScatterLawNumpy"):  # compile both steps once (the CLI reuses them)
        Simulation(load_scenario("sandbox").with_controller(f"{path}:{cls}")).prepare()
    return path


def _scatter_scenario(path: Path, cls: str = "ScatterLaw", duration: float = 2.0) -> Scenario:
    sc = load_scenario("sandbox").with_controller(f"{path}:{cls}").with_duration(duration)
    delay = DelaySpec("constant", T)
    return dataclasses.replace(sc, channel=dataclasses.replace(sc.channel, T_m=delay, T_s=delay))


def test_the_scatter_file_loads_unedited_as_a_law_with_a_payload(scatter_file):
    cls = load(f"{scatter_file}:ScatterLaw")
    check_law(cls, str(scatter_file))
    assert cls.name == "scatter" and cls.ports and cls.payload(2) == 2
    assert REGISTRY["scatter"] is cls
    sim = Simulation(_scatter_scenario(scatter_file))
    assert sim.payload == sim.n == 2 and sim.compiled


def test_run_the_scatter_law_on_the_sandbox(scatter_file):
    spec = f"{scatter_file}:ScatterLaw"
    out = _cli("run", "sandbox", "--controller", spec, "--duration", "2", "--json",
               cwd=scatter_file.parent)  # fmt: skip
    metrics = json.loads(out.stdout)
    assert metrics["controller"] == "scatter"


def test_the_scatter_law_s_two_styles_agree_bit_for_bit(scatter_file):
    rows, sent = {}, {}
    for cls in ("ScatterLaw", "ScatterLawNumpy"):
        sim = Simulation(_scatter_scenario(scatter_file, cls, 0.5))
        rows[cls] = np.array([sim.step().copy() for _ in range(500)])
        sent[cls] = sim.sent.copy()
        assert sim.compiled == (cls == "ScatterLaw")
    np.testing.assert_array_equal(rows["ScatterLaw"], rows["ScatterLawNumpy"])
    np.testing.assert_array_equal(sent["ScatterLaw"], sent["ScatterLawNumpy"])


@pytest.fixture(scope="module")
def scatter_run(scatter_file) -> dict[str, np.ndarray]:
    """2 s on the sandbox at 0.2 s each way: per step the waves sent, (N, 2, n), and
    delivered, (N, 2, n) (side 0 receives v_m, side 1 u_s), and the master port's power
    q'_m F_m with F_m from the torque (tau_m = -F_m + G_o(q_m)), (N,)."""
    sim = Simulation(_scatter_scenario(scatter_file))
    n, pay = sim.n, sim.payload
    other = sim._f["other"]
    sent, recv, power = [], [], []
    for _ in range(round(2.0 / sim.dt)):
        dq_m = sim.dq[0].copy()
        G = sim.nominal[0].gravity(sim.q[0])
        row = sim.step()
        sent.append(sim.sent.copy())
        recv.append(other[:, 3 * n : 3 * n + pay].copy())
        power.append(dq_m @ (G - row[sim.layout["taum"]]))
    return {
        "sent": np.array(sent),
        "recv": np.array(recv),
        "power": np.array(power),
        "dt": np.array(sim.dt),
    }


def test_the_scatter_waves_cross_the_channel_T_later(scatter_run):
    """What side 1 receives at step k is what side 0 sent at step k - D (D = T / dt), and
    the other way; zeros before the first delivery."""
    sent, recv = scatter_run["sent"], scatter_run["recv"]
    D = round(T / float(scatter_run["dt"]))
    assert np.abs(sent[:, 0]).max() > 0.1 and np.abs(sent[:, 1]).max() > 0.1
    np.testing.assert_array_equal(recv[D:, 1], sent[:-D, 0])  # u_s(k) = u_m(k - D)
    np.testing.assert_array_equal(recv[D:, 0], sent[:-D, 1])  # v_m(k) = v_s(k - D)
    np.testing.assert_array_equal(recv[:D], 0.0)


def test_the_scatter_channel_stores_energy_never_below_zero(scatter_run):
    """E(k) = dt sum [1/2 (|u_m|^2 - |v_m|^2) - 1/2 (|u_s|^2 - |v_s|^2)] from the waves sent
    and delivered; and the master port's power is 1/2 (|u_m|^2 - |v_m|^2)."""
    sent, recv, dt = scatter_run["sent"], scatter_run["recv"], float(scatter_run["dt"])
    u_m, v_s, v_m, u_s = sent[:, 0], sent[:, 1], recv[:, 0], recv[:, 1]
    master = 0.5 * ((u_m**2).sum(axis=1) - (v_m**2).sum(axis=1))  # into the channel
    slave = 0.5 * ((u_s**2).sum(axis=1) - (v_s**2).sum(axis=1))  # out of it
    energy = dt * np.cumsum(master - slave)
    scale = np.abs(energy).max()
    assert energy.max() > 1e-4  # waves did cross: the test could fail
    assert energy.min() >= -1e-12 * scale, (energy.min(), scale)
    np.testing.assert_allclose(scatter_run["power"], master, rtol=0, atol=1e-9)
