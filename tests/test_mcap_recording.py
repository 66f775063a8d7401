"""MCAP recordings: every array equals the npz of the same run, read with the mcap reader;
Foxglove's schema for joint states; URDFs and scenario attached; a killed run's file reads."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from teleop_live.cli import main
from teleop_live.core.errors import TeleopError
from teleop_live.core.resources import urdf_dir
from teleop_live.run.recordings.mcap import (
    JOINT_STATES_SCHEMA,
    McapRecorder,
    read_contents,
    read_mcap,
    topics,
    write_mcap,
)
from teleop_live.run.recordings.npz import read_recording
from teleop_live.run.runner import simulate
from teleop_live.spec.row import RECORDED, SCALARS, sample_layout
from teleop_live.spec.scenario import load_scenario

#: recorded array -> (topic, how to take it from one message); checks read_mcap independently.
SIDE = {"m": "master", "s": "slave"}


def _from_message(name: str, msg: dict) -> list[float] | float:
    if name in ("t", "Tm", "Ts"):
        return msg[{"t": "t", "Tm": "T_m", "Ts": "T_s"}[name]]
    if name in ("recm", "recs"):
        return msg["recovering"]
    if name[:-1] in ("q", "dq", "ddq", "tau") and "joints" in msg:
        field = {"q": "position", "dq": "velocity", "ddq": "acceleration", "tau": "effort"}
        return [j[field[name[:-1]]] for j in msg["joints"]]
    field = {"e": "e", "de": "de", "ka": "k_a", "kb": "k_b", "xi": "xi", "tau": "tau"}
    if name in ("fh", "fe"):
        return msg["f"]
    return msg[field[name[:-1]]]


def _topic(name: str) -> str:
    if name in ("t", "Tm", "Ts"):
        return "/delays"
    if name in ("recm", "recs"):
        return f"/{SIDE[name[-1]]}/envelope"
    if name in ("fh", "fe"):
        return f"/{'master' if name == 'fh' else 'slave'}/forces"
    stem, side = name[:-1], SIDE[name[-1]]
    return {
        "q": f"/{side}/joint_states", "dq": f"/{side}/joint_states",
        "ddq": f"/{side}/joint_states", "e": f"/{side}/errors", "de": f"/{side}/errors",
        "ka": f"/{side}/envelope", "kb": f"/{side}/envelope", "xi": f"/{side}/xi",
        "tau": f"/{side}/torques",
    }[stem]  # fmt: skip


@pytest.fixture(scope="module")
def same_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    out = tmp_path_factory.mktemp("mcap")
    for suffix in (".mcap", ".npz"):
        assert (
            main(["run", "paper_sim", "--duration", "1", "--out", str(out / f"run{suffix}")]) == 0
        )
    return out / "run.mcap", out / "run.npz"


def test_every_array_equals_the_npz_of_the_same_run_read_with_the_mcap_reader(same_run):
    mcap_path, npz_path = same_run
    arrays, meta = read_recording(npz_path)
    by_topic: dict[str, list[dict]] = {}
    schemas: dict[str, tuple[str, str, dict]] = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes  # closed: indexed
        for schema, channel, message in reader.iter_messages():
            msg = json.loads(message.data)
            by_topic.setdefault(channel.topic, []).append(msg)
            assert channel.message_encoding == "json"
            assert schema is not None and schema.encoding == "jsonschema"
            schemas[channel.topic] = (
                schema.name,
                channel.message_encoding,
                json.loads(schema.data),
            )
            t = msg["timestamp"]["sec"] + msg["timestamp"]["nsec"] * 1e-9
            assert message.log_time == msg["timestamp"]["sec"] * 10**9 + msg["timestamp"]["nsec"]
            assert abs(t - arrays["t"][message.sequence]) <= 1e-9
    assert sorted(by_topic) == sorted(topics())
    assert {len(v) for v in by_topic.values()} == {1000}
    for name in RECORDED:
        got = np.asarray([_from_message(name, m) for m in by_topic[_topic(name)]], dtype=float)
        np.testing.assert_array_equal(got, arrays[name], err_msg=name)
    # the package's reader agrees, and with the npz's meta
    back, back_meta = read_mcap(mcap_path)
    assert set(back) == set(RECORDED)
    for name in RECORDED:
        np.testing.assert_array_equal(back[name], arrays[name], err_msg=name)
    assert back_meta == meta


def test_joint_states_are_foxglove_joint_states_and_every_message_fits_its_schema(same_run):
    mcap_path, _ = same_run
    with open(mcap_path, "rb") as f:
        seen: dict[str, bool] = {}
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in seen:
                continue
            assert schema is not None
            jsonschema.validate(json.loads(message.data), json.loads(schema.data))
            seen[channel.topic] = True
            if channel.topic.endswith("/joint_states"):
                assert schema.name == "foxglove.JointStates"
                joints = json.loads(message.data)["joints"]
                assert [j["name"] for j in joints] == ["joint1", "joint2"]
                assert set(joints[0]) == {"name", "position", "velocity", "acceleration", "effort"}
    assert len(seen) == len(topics())
    props = JOINT_STATES_SCHEMA["properties"]
    assert set(props) == {"timestamp", "joints"}
    assert set(props["timestamp"]["properties"]) == {"sec", "nsec"}


def test_urdfs_and_the_resolved_scenario_are_attached(same_run):
    mcap_path, npz_path = same_run
    contents = read_contents(mcap_path)
    urdf = (urdf_dir() / "planar_2dof.urdf").read_bytes()
    assert contents.attachments["master.urdf"] == urdf == contents.attachments["slave.urdf"]
    start = json.loads(contents.attachments["scenario.json"])
    _, meta = read_recording(npz_path)
    assert start["controller"] == meta["controller"] and start["models"] == meta["models"]
    assert json.loads(contents.metadata["teleop_live.final"]["meta"]) == meta
    info = contents.metadata["teleop_live"]
    assert info["scenario"] == "paper_sim" and info["controller"] == "proposed"
    assert json.loads(info["joint_names"]) == ["joint1", "joint2"] and info["n"] == "2"


def test_a_killed_runs_file_still_reads(tmp_path):
    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "teleop_live", "run", "paper_sim", "--duration", "120",
         "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until two chunks (a second each) are on disk
            if out.exists() and read_contents(out).messages.get("/delays", [])[1500:]:
                break
            time.sleep(0.3)
        else:
            pytest.fail("the run wrote no chunk in 60 s")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    with open(out, "rb") as f:  # no summary, no footer: the indexed reader cannot open it
        with pytest.raises(Exception):  # noqa: B017 (whatever mcap raises on a cut file)
            summary = make_reader(f).get_summary()
            assert summary is not None
    arrays, meta = read_mcap(out)
    count = len(arrays["t"])
    assert count >= 1500 and meta["sim"]["name"] == "paper_sim"
    assert {a.shape[0] for a in arrays.values()} == {count}
    # the same samples as a run of that length (the run is deterministic)
    scenario = load_scenario("paper_sim").with_duration(count * 0.001)
    _, rec, _ = simulate(scenario)
    expected = rec.arrays()
    for name in RECORDED:
        np.testing.assert_array_equal(arrays[name], expected[name][:count], err_msg=name)


def test_the_streaming_writer_opens_appends_and_closes(tmp_path):
    n = 3
    layout = sample_layout(n)
    rows = np.random.default_rng(0).normal(size=(50, max(s.stop for s in layout.values())))
    rows[:, layout["t"]] = np.arange(50)[:, None] * 0.01
    meta = {"n": n, "joint_names": ["a", "b", "c"], "sim": {"name": "x", "dt": 0.01}}
    with McapRecorder(tmp_path / "s.mcap", n, meta, urdfs={"master": "<robot/>"}) as rec:
        for row in rows:
            rec.append(row)
        assert rec.count == 50
    with pytest.raises(TeleopError, match="is closed"):
        rec.append(rows[0])
    arrays, back = read_mcap(tmp_path / "s.mcap")
    assert back == meta  # no final meta given: the one attached at the start
    for name in RECORDED:
        want = rows[:, layout[name]]
        np.testing.assert_array_equal(
            arrays[name], want[:, 0] if want.shape[1] == 1 and name in SCALARS else want
        )
    write_mcap(tmp_path / "w.mcap", arrays, {**meta, "done": True})
    again, again_meta = read_mcap(tmp_path / "w.mcap")
    assert again_meta["done"] is True
    for name in RECORDED:
        np.testing.assert_array_equal(again[name], arrays[name])
    with pytest.raises(TeleopError, match=r"must end in \.mcap"):
        McapRecorder(tmp_path / "x.npz", n, meta)


def test_run_refuses_an_unknown_suffix(tmp_path, capsys):
    assert main(["run", "paper_sim", "--duration", "0.1", "--out", str(tmp_path / "x.bag")]) == 2
    assert "--out must end in .npz, .csv or .mcap" in capsys.readouterr().err
    assert not os.listdir(tmp_path)
