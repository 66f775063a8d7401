"""A law with ports' payload and sensed forces in every recording format (npz, csv, MCAP,
rosbag2, the split deployment's merge and join), and nothing new for a law without ports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from teleop_live.engine.simulation import Simulation
from teleop_live.ros2 import types as rt
from teleop_live.ros2.bag import Ros2BagRecorder
from teleop_live.ros2.messages import LabMessages
from teleop_live.run.recordings.mcap import PORT, read_contents, topics
from teleop_live.run.recordings.npz import Recorder, read_recording
from teleop_live.run.recordings.split import (
    SLAVE_PORTS,
    SLAVE_RECORDED,
    RowJoiner,
    merge_recordings,
    slave_columns,
)
from teleop_live.run.runner import simulate
from teleop_live.spec.row import (
    BLOCKS,
    PORT_BLOCKS,
    PORT_RECORDED,
    RECORDED,
    layout_of,
    row_width,
    sample_layout,
)
from teleop_live.spec.scenario import load_scenario

DURATION = 0.5
SUFFIXES = (".npz", ".csv", ".mcap")


def _run(law: str, out: Path) -> tuple[Simulation, Recorder]:
    scenario = load_scenario("sandbox").with_controller(law).with_duration(DURATION)
    sim, rec, error = simulate(scenario, out=out)
    assert error is None
    return sim, rec


@pytest.fixture(scope="module")
def wave(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, np.ndarray]]:
    """A wave run written in each format and read back, and the rows the simulation held."""
    tmp = tmp_path_factory.mktemp("wave")
    out: dict[str, dict[str, np.ndarray]] = {}
    for suffix in SUFFIXES:
        _, rec = _run("wave", tmp / f"run{suffix}")
        out[f"rows{suffix}"] = rec.arrays()
        out[suffix], _ = read_recording(tmp / f"run{suffix}")
    out["rows"] = out["rows.npz"]
    return out


def test_a_law_with_ports_records_its_port_arrays_alike_in_every_format(wave) -> None:
    rows = wave["rows"]
    assert tuple(rows) == RECORDED + PORT_RECORDED
    n = rows["qm"].shape[1]
    for name in ("paym", "pays", "paym_delayed", "pays_delayed"):
        assert rows[name].shape == (rows["t"].size, n)  # wave: n floats a side
    for name in ("fh_sensed", "fe_sensed"):
        assert rows[name].shape == (rows["t"].size, n)
    for name in ("fh_ee_sensed", "fe_ee_sensed"):
        assert rows[name].shape == (rows["t"].size, 3)
    assert np.abs(rows["paym"]).max() > 0.1 and np.abs(rows["fh_sensed"]).max() > 0.1
    assert np.abs(rows["pays_delayed"]).max() > 0.01  # the slave's waves reached the master
    for suffix in SUFFIXES:
        arrays, held = wave[suffix], wave[f"rows{suffix}"]
        assert sorted(arrays) == sorted(rows), suffix
        for name in PORT_RECORDED:
            np.testing.assert_array_equal(held[name], rows[name], err_msg=name)  # the same run
            if suffix == ".csv":  # 10 significant digits
                np.testing.assert_allclose(arrays[name], held[name], rtol=1e-9, atol=1e-12)
            else:
                np.testing.assert_array_equal(arrays[name], held[name], err_msg=name)


def test_the_mcap_of_a_law_with_ports_has_a_port_channel_per_side(tmp_path) -> None:
    _run("wave", tmp_path / "w.mcap")
    contents = read_contents(tmp_path / "w.mcap")
    assert sorted(contents.messages) == sorted(topics(ports=True))
    assert {f"/master/{PORT}", f"/slave/{PORT}"} <= set(contents.messages)


def test_a_law_without_ports_records_the_arrays_it_did(tmp_path) -> None:
    arrays = {}
    for suffix in SUFFIXES:
        _, rec = _run("p_d", tmp_path / f"run{suffix}")
        arrays[suffix], _ = read_recording(tmp_path / f"run{suffix}")
        assert sorted(arrays[suffix]) == sorted(RECORDED), suffix
    assert tuple(rec.arrays()) == RECORDED
    with np.load(tmp_path / "run.npz") as z:
        assert z.files == ["meta", *RECORDED]
    header = (tmp_path / "run.csv").read_text(encoding="utf-8").splitlines()[1]
    assert not any(name.startswith(PORT_RECORDED) for name in header.split(","))
    assert sorted(read_contents(tmp_path / "run.mcap").messages) == sorted(topics())
    for name in RECORDED:
        np.testing.assert_array_equal(arrays[".mcap"][name], arrays[".npz"][name], err_msg=name)


def _decoded(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append(msg)
    return out


def test_the_rosbag2_of_a_law_with_ports_has_its_port_topics(tmp_path) -> None:
    scenario = load_scenario("sandbox").with_controller("wave").with_duration(0.2)
    sim, rec, error = simulate(scenario, tmp_path / "bag.mcap", writer=Ros2BagRecorder)
    assert error is None
    arrays, decoded = rec.arrays(), _decoded(tmp_path / "bag.mcap")
    count = arrays["t"].size
    for side, own in (("master", ("paym", "pays_delayed", "fh_sensed")),
                      ("slave", ("pays", "paym_delayed", "fe_sensed"))):  # fmt: skip
        for what, name in zip(("sent", "received", "f"), own, strict=True):
            msgs = decoded[f"/teleop/{side}/port/{what}"]
            assert len(msgs) == count, (side, what)
            assert msgs[0].layout.dim[0].label == f"{name}0,{name}1"
            np.testing.assert_array_equal(np.array([m.data for m in msgs]), arrays[name])
        wrenches = decoded[f"/teleop/{side}/port/f_ee"]
        assert len(wrenches) == len(decoded["/tf"])  # with /tf and F_h, F_e, in the same frame
        truth = decoded["/teleop/master/f_h" if side == "master" else "/teleop/slave/f_e"]
        assert wrenches[0].header.frame_id == truth[0].header.frame_id
    # the sensed end-effector force, rotated into the end effector's frame as F_h is
    f_ee = np.array([0.3, -1.2, 0.7])
    sim.row[sim.layout["fh_ee_sensed"]] = f_ee
    messages = LabMessages(sim)
    model, data, ee = messages.model("master")
    pin.framesForwardKinematics(model, data, sim.row[sim.layout["qm"]])
    (_, payload), *_ = (p for p in messages.ports() if p[0] == "teleop/master/port/f_ee")
    wrench = rt.deserialize(payload, rt.WRENCH_STAMPED).wrench
    got = np.array([wrench.force.x, wrench.force.y, wrench.force.z])
    np.testing.assert_allclose(data.oMf[ee].rotation @ got, f_ee, atol=1e-12)


def test_the_rosbag2_of_a_law_without_ports_has_no_port_topic(tmp_path) -> None:
    scenario = load_scenario("sandbox").with_controller("p_d").with_duration(0.05)
    simulate(scenario, tmp_path / "bag.mcap", writer=Ros2BagRecorder)
    assert not any("/port/" in topic for topic in _decoded(tmp_path / "bag.mcap"))


def _halves(rows: np.ndarray, n: int, own: int) -> np.ndarray:
    """The rows as one side's node holds them: the other side's columns zero."""
    out = rows.copy()
    layout = layout_of(n, rows.shape[1])
    for pair in (*BLOCKS, *PORT_BLOCKS):
        if len(pair) == 2:
            out[:, layout[pair[1 - own]]] = 0.0
    return out


def test_the_split_merge_and_join_keep_the_port_arrays(wave) -> None:
    rows = wave["rows"]
    n = rows["qm"].shape[1]
    # merge_recordings: each node's own recording, the other side's columns zero
    full = np.zeros((rows["t"].size, row_width(n, n, True)))  # wave: n floats a side
    layout = sample_layout(n, n, True)
    for name, values in rows.items():
        full[:, layout[name]] = values.reshape(rows["t"].size, -1)
    sides = []
    for own in (0, 1):
        rec = Recorder(n, {})
        for row in _halves(full, n, own):
            rec.append(row)
        sides.append(rec.arrays())
    assert not sides[1]["paym"].any() and not sides[0]["pays"].any()
    merged = merge_recordings(sides[0], sides[1], 1e-3)
    assert set(SLAVE_PORTS) <= set(merged) and set(PORT_RECORDED) <= set(merged)
    for name in RECORDED + PORT_RECORDED:
        np.testing.assert_array_equal(merged[name], rows[name], err_msg=name)
    # the joined session recording: the slave's columns of the current law's row
    cols = slave_columns(n, full.shape[1])
    assert cols.size == slave_columns(n).size + 2 * n + n + 3  # pays, paym_delayed, fe, fe_ee
    names = [
        name for name, sl in layout.items() if np.isin(np.arange(sl.start, sl.stop), cols).any()
    ]
    assert sorted(names) == sorted(SLAVE_RECORDED + SLAVE_PORTS)
    master, slave = _halves(full, n, 0), _halves(full, n, 1)
    joiner = RowJoiner(n, full.shape[1], k0=0, wait=5)
    joined: list[np.ndarray] = []
    for k in range(full.shape[0]):
        joiner.add_master(k, master[k])
        joiner.add_slave(k, slave[k : k + 1, cols])
        joiner.ready(k + 1, lambda r: joined.append(r.copy()))
    joiner.finish(lambda r: joined.append(r.copy()))
    np.testing.assert_array_equal(np.array(joined), full)


def test_a_live_law_switch_keeps_the_recording_s_first_layout(tmp_path):
    """wave, then p_d (no ports), then wave again, into one npz and one MCAP: the base arrays
    stay right throughout, the port arrays are zero while p_d runs."""
    from teleop_live.engine.simulation import Simulation
    from teleop_live.run.recordings.mcap import McapRecorder, read_mcap
    from teleop_live.run.recordings.npz import Recorder

    sim = Simulation(load_scenario("sandbox").with_controller("wave"))
    rec = Recorder(sim.n, sim.meta())
    path = tmp_path / "switch.mcap"
    rows = []
    with McapRecorder(path, sim.n, sim.meta()) as stream:
        for law in ("wave", "p_d", "wave"):
            sim.set_controller(law)
            for _ in range(100):
                row = sim.step()
                rec.append(row)
                stream.append(row)
                rows.append(row[: sim.layout["recs"].stop].copy())
    got = rec.arrays()
    base = np.array(rows)
    assert np.array_equal(got["qm"], base[:, sim.layout["qm"]])
    assert not got["paym"][100:200].any() and got["paym"][:100].any()
    arrays, _ = read_mcap(path)
    np.testing.assert_allclose(arrays["qs"], got["qs"])
    np.testing.assert_allclose(arrays["paym"], got["paym"])


def test_a_law_reading_its_end_effector_records_the_force_there(tmp_path) -> None:
    """mmt (it needs "X") pushed into the wall preset's 20 kN/m wall: the slave's sensed
    end-effector force is recorded, nonzero in contact, the same in npz and MCAP, and is the
    least-norm force of the recorded F_e (teleop_live.run.field, numpy's lstsq)."""
    from teleop_live.run.field import arms, in_contact, wall_forces

    scenario = load_scenario("wall").with_controller("mmt").with_duration(1.6)
    for suffix in (".npz", ".mcap"):
        _, _, error = simulate(scenario, out=tmp_path / f"m{suffix}")
        assert error is None
    arrays, meta = read_recording(tmp_path / "m.npz")
    streamed, _ = read_recording(tmp_path / "m.mcap")
    np.testing.assert_array_equal(streamed["fe_ee_sensed"], arrays["fe_ee_sensed"])
    touching = in_contact(arrays)
    assert touching.sum() > 50  # the slave met the wall
    assert not arrays["fe_ee_sensed"][~touching].any()
    f = wall_forces(arrays, arms(meta))
    np.testing.assert_allclose(arrays["fe_ee_sensed"][touching], f[touching], rtol=1e-9, atol=1e-9)
    assert np.abs(arrays["fh_ee_sensed"]).max() > 1.0  # the hand's 10 N push, at the master
