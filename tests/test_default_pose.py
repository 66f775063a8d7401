"""The initial pose when a scenario gives none: inside every joint's URDF range.

Zero where the range allows it, else the range's middle (or its one bound when the other side
is open); a run says which joints it moved, and an arm whose range excludes zero loads with
no scenario key beyond its URDF.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teleop_live.cli import main
from teleop_live.core.errors import ConfigError
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.scenario import load_scenario

PLANAR = Path(__file__).resolve().parents[1] / "urdf" / "planar_2dof.urdf"
FULL = '<limit lower="-3.1416" upper="3.1416"'


def _urdf(tmp_path: Path, first: str, second: str | None = None) -> Path:
    """The planar arm with joint 1's limit element (and joint 2's) replaced."""
    text = PLANAR.read_text()
    assert text.count(FULL) == 2
    text = text.replace(FULL, first, 1)
    if second is not None:
        text = text.replace(FULL, second, 1)
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def _scenario(tmp_path: Path, urdf: Path, extra: str = "") -> Path:
    path = tmp_path / "arm.toml"
    path.write_text(f'[robot]\nurdf = "{urdf}"\n{extra}')
    return path


def test_zero_where_the_range_allows_it_else_its_middle(tmp_path: Path) -> None:
    urdf = _urdf(tmp_path, '<limit lower="0.5" upper="2.0"')
    arm = RobotModel.from_urdf(urdf)
    np.testing.assert_array_equal(arm.default_pose(), [1.25, 0.0])
    # both joints off zero, on either side
    both = _urdf(tmp_path, '<limit lower="-2.0" upper="-1.0"', '<limit lower="0.2" upper="0.4"')
    np.testing.assert_allclose(RobotModel.from_urdf(both).default_pose(), [-1.5, 0.3])
    # the shipped arms keep zero
    np.testing.assert_array_equal(RobotModel.from_urdf(PLANAR).default_pose(), [0.0, 0.0])


def test_an_arm_whose_range_excludes_zero_runs_with_no_pose_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = _urdf(tmp_path, '<limit lower="0.5" upper="2.0"')
    path = _scenario(tmp_path, urdf)
    sim = Simulation(load_scenario(path))
    np.testing.assert_array_equal(sim.q0, [[1.25, 0.0], [1.25, 0.0]])
    assert sim.pose_note is not None and "joint1 1.25" in sim.pose_note
    assert main(["run", str(path), "--duration", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "initial pose inside the joint limits" in err and "initial.q_m: joint1 1.25" in err
    # inside the range for the whole run: the stops never had to act from outside it
    sim.run(50)
    assert np.all(sim.q[:, 0] > 0.5 - 1e-3)


def test_a_given_pose_is_kept_and_still_checked(tmp_path: Path) -> None:
    urdf = _urdf(tmp_path, '<limit lower="0.5" upper="2.0"')
    given = _scenario(tmp_path, urdf, "[initial]\nq_m = [1.0, 0.1]\nq_s = [1.0, 0.1]\n")
    sim = Simulation(load_scenario(given))
    np.testing.assert_array_equal(sim.q0, [[1.0, 0.1], [1.0, 0.1]])
    assert sim.pose_note is None
    outside = _scenario(tmp_path, urdf, "[initial]\nq_m = [0.0, 0.0]\n")
    with pytest.raises(ConfigError, match=r"initial\.q_m\[0\] = 0 rad is outside the limits"):
        Simulation(load_scenario(outside))
