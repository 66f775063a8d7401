"""The F_h sliders scale to the arm: its torque limits in force, else its gravity torque scale
(teleop_live/dashboard/scaling.py), with a step that scales too."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser
from test_dashboard_support import free_port

from teleop_live.dashboard.feedback import CommandFeedback
from teleop_live.dashboard.layout import Layout
from teleop_live.dashboard.panels import ControlPanel
from teleop_live.dashboard.scaling import (
    DEFAULT_FH_SPAN,
    FH_MIN_FRACTION,
    fh_spans,
    gravity_torque_scale,
    slider_step,
)
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.scenario import load_scenario
from teleop_live.spec.urdf_tree import parse_urdf
from teleop_live.wire.messages import build_info

ROOT = Path(__file__).resolve().parents[1] / "urdf"
HERE = Path(__file__).resolve().parent / "urdf"
PLANAR = (ROOT / "planar_2dof.urdf").read_text()
#: The planar arm as if its URDF gave no effort limits.
PLANAR_BARE = re.sub(r' effort="[^"]*"', "", PLANAR)


def bare_info(xml: str, n: int) -> dict[str, Any]:
    """An info message of an arm with no torque limit in force."""
    return {
        "n": n,
        "torque_limit": None,
        "effort_limits": {"master": [None] * n, "slave": [None] * n},
        "urdf_master": xml,
        "urdf_slave": xml,
    }


def test_the_so101_preset_spans_its_servos_limit() -> None:
    info = build_info(Simulation(load_scenario("so101")), 1.0)
    spans = fh_spans(info)
    assert [s.span for s in spans] == [2.94] * 6
    assert {s.source for s in spans} == {"limit"}
    assert [s.step for s in spans] == pytest.approx([0.05] * 6)
    assert spans[0].hint == "+-2.94 N m: this joint's torque limit in force"


def test_a_scenario_torque_limit_spans_every_joint() -> None:
    info = build_info(Simulation(load_scenario("paper_sim")), 1.0)  # torque_limit = 30
    assert [(s.span, s.step) for s in fh_spans(info)] == [(30.0, 0.5), (30.0, 0.5)]


def test_the_planar_arm_without_limits_spans_twice_its_gravity_torque() -> None:
    # joint1 carries link1 (1.0 kg at 0.2 m) and link2 (0.8 kg at 0.4 + 0.175 m): 6.47 N m;
    # joint2 carries link2 alone: 1.37 N m. Twice that, rounded up to 2 digits: 13 and 2.8.
    assert parse_urdf(PLANAR_BARE).joint("joint1").effort == np.inf
    spans = fh_spans(bare_info(PLANAR_BARE, 2))
    assert [(s.span, s.step, s.source) for s in spans] == [
        (13.0, 0.2, "gravity"),
        (2.8, 0.05, "gravity"),
    ]
    assert spans[1].hint.startswith("+-2.8 N m: this joint has no torque limit: 2x")


def test_a_lightly_loaded_wrist_keeps_a_tenth_of_the_largest_span() -> None:
    xml = re.sub(r' effort="[^"]*"', "", (ROOT / "so101.urdf").read_text())
    scale = gravity_torque_scale(parse_urdf(xml))
    spans = [s.span for s in fh_spans(bare_info(xml, 6))]
    assert scale[-1] < FH_MIN_FRACTION * max(scale)  # the jaw: its CoM near its axis
    assert spans[-1] >= 2 * FH_MIN_FRACTION * max(scale)
    assert spans[1] == pytest.approx(2 * scale[1], rel=0.06) and spans[1] >= 2 * scale[1]


def test_no_masses_and_no_urdf_fall_back_to_the_default() -> None:
    massless = re.sub(r"<inertial>.*?</inertial>", "", PLANAR_BARE, flags=re.S)
    assert [s.span for s in fh_spans(bare_info(massless, 2))] == [DEFAULT_FH_SPAN] * 2
    no_urdf = {"n": 2, "torque_limit": None, "effort_limits": {"master": [None, 5.0]}}
    assert [(s.span, s.source) for s in fh_spans(no_urdf)] == [
        (DEFAULT_FH_SPAN, "default"),
        (5.0, "limit"),
    ]


@pytest.mark.parametrize(
    "path",
    [
        ROOT / "planar_2dof.urdf",
        ROOT / "so101.urdf",
        ROOT / "ur5e.urdf",
        HERE / "locked_fingers.urdf",
    ],
)
def test_the_gravity_scale_bounds_gravity_at_any_pose(path: Path) -> None:
    rng = np.random.default_rng(11)
    scale = np.array(gravity_torque_scale(parse_urdf(path.read_text())))
    for _ in range(4):
        g = rng.normal(size=3)
        g *= 9.81 / np.linalg.norm(g)
        arm = RobotModel.from_urdf(path, gravity=tuple(g))
        lo, hi = (
            np.nan_to_num(arm.lower_limits, neginf=-3.0),
            np.nan_to_num(arm.upper_limits, posinf=3.0),
        )
        for q in rng.uniform(lo, hi, size=(5, arm.n)):
            assert np.all(np.abs(arm.gravity(q)) <= scale + 1e-12)


def test_the_gravity_scale_is_reached_by_the_level_planar_arm() -> None:
    arm = RobotModel.from_urdf(ROOT / "planar_2dof.urdf")
    scale = gravity_torque_scale(parse_urdf(PLANAR))
    np.testing.assert_allclose(np.abs(arm.gravity(np.zeros(2))), scale, rtol=1e-9)


def test_slider_steps_scale_with_the_span() -> None:
    assert [slider_step(s) for s in (2.94, 13.0, 30.0, 150.0)] == pytest.approx(
        [0.05, 0.2, 0.5, 2.0]
    )


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield srv
    finally:
        srv.stop()


def test_the_run_tab_builds_its_sliders_from_the_spans(server: viser.ViserServer) -> None:
    info = {**bare_info(PLANAR_BARE, 2), "joint_names": ["joint1", "joint2"]}
    panel = ControlPanel(
        server,
        CommandFeedback(lambda command: None),
        info,
        Layout(server, 320, 440).tabs,
        handle_stiffness=200.0,
        on_ghosts=lambda visible: None,
    )
    assert [(s.min, s.max, s.step) for s in panel.fh] == [
        (-13.0, 13.0, 0.2),
        (-2.8, 2.8, 0.05),
    ]
    assert "2x the largest gravity torque" in (panel.fh[0].hint or "")
