"""Reading real URDFs: each construct loads, or is refused with its documented one-line message.

The files are in tests/urdf/ (written for these tests; real_arm.urdf holds every construct a
shipped description has) and urdf/ (the presets' arms).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from teleop_live.core.errors import RobotModelError
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.urdf_tree import Mimic, parse_urdf

HERE = Path(__file__).resolve().parent / "urdf"
ROOT = Path(__file__).resolve().parents[1] / "urdf"
ONLY = "only revolute and continuous joints (and fixed ones) are supported on the chain from"


def tree(name: str, ee_frame: str | None = None):
    path = HERE / name
    return parse_urdf(path.read_text(), path.name, ee_frame)


def test_real_arm_reads_kinematic_joints_only() -> None:
    t = tree("real_arm.urdf")
    # Out-of-order joints come back root to tip; the <joint> references inside
    # <transmission>, <gazebo> (one even says prismatic) and <ros2_control> are not joints.
    assert t.chain == ("shoulder_pan", "shoulder_lift", "elbow", "wrist_roll", "finger_left_joint")
    assert "gazebo_only_joint" not in {j.name for j in t.joints}
    assert t.root == "base_link"
    assert t.ee == "finger_left_tip"  # the tip of the longest chain
    assert len(t.joints) == 10


def test_real_arm_axes_limits_and_mimic() -> None:
    t = tree("real_arm.urdf")
    pan, lift, elbow, wrist = (
        t.joint(n) for n in ("shoulder_pan", "shoulder_lift", "elbow", "wrist_roll")
    )
    # Axes are unit vectors, whatever the file wrote (urdfdom normalises the same way).
    assert pan.axis == pytest.approx(
        (0.1 / math.hypot(0.1, 0.995), 0.0, 0.995 / math.hypot(0.1, 0.995))
    )
    assert elbow.axis == pytest.approx((0.0, math.sqrt(0.5), math.sqrt(0.5)))
    assert lift.axis == (0.0, -1.0, 0.0)
    assert (pan.lower, pan.upper, pan.effort) == (-3.0, 3.0, 40.0)
    assert (lift.lower, lift.upper) == (-1.8, 1.8) and lift.effort == math.inf  # effort="0"
    assert wrist.type == "continuous" and (wrist.lower, wrist.upper) == (-math.inf, math.inf)
    assert wrist.effort == 8.0
    right = t.joint("finger_right_joint")
    assert right.mimic == Mimic("finger_left_joint", -1.0, 0.05)
    assert not right.independent


def test_real_arm_model_and_limits() -> None:
    arm = RobotModel.from_urdf(HERE / "real_arm.urdf")
    assert arm.n == 5
    assert arm.joint_names == [
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_roll",
        "finger_left_joint",
    ]
    assert arm.ee_frame == "finger_left_tip"
    assert arm.lower_limits.tolist() == [-3.0, -1.8, -2.5, -math.inf, -0.1]
    assert arm.upper_limits.tolist() == [3.0, 1.8, 2.5, math.inf, 0.8]
    assert arm.effort_limits.tolist() == [40.0, math.inf, 20.0, 8.0, 2.0]


def test_ee_frame_override_and_unknown_link() -> None:
    # tool0 hangs off the wrist: the left finger's joint is then off the chain, locked
    # (tests/test_locked_joints.py has the rules of locking).
    t = tree("real_arm.urdf", "tool0")
    assert t.chain == ("shoulder_pan", "shoulder_lift", "elbow", "wrist_roll")
    assert {j.name for j in t.locked} == {"finger_left_joint", "finger_right_joint"}
    with pytest.raises(RobotModelError) as err:
        tree("real_arm.urdf", "nope")
    assert str(err.value) == "URDF real_arm.urdf has no link 'nope' (robot.ee_frame)"
    assert RobotModel.from_urdf(HERE / "two_roots.urdf", ee_frame="link2").ee_frame == "link2"


@pytest.mark.parametrize(
    ("name", "message"),
    [
        (
            "floating.urdf",
            f"URDF floating.urdf: joint 'free' is floating; {ONLY} 'world' to the end effector "
            "'link2' (joints off it are locked)",
        ),
        ("no_type.urdf", "URDF no_type.urdf: joint 'tool_joint' has no type"),
        (
            "bad_mimic.urdf",
            "URDF bad_mimic.urdf: joint 'finger_joint' mimics 'tool_joint', which is not a "
            "revolute or continuous joint of the arm",
        ),
    ],
)
def test_refused_with_one_line_naming_the_joint(name: str, message: str) -> None:
    with pytest.raises(RobotModelError) as err:
        RobotModel.from_urdf(HERE / name)
    assert str(err.value) == message
    assert "\n" not in str(err.value)


def test_second_root_without_moving_joints_is_dropped() -> None:
    t = tree("two_roots.urdf")
    assert t.root == "base_link"
    assert "camera_stand" not in t.links and "camera" not in t.links
    assert "camera_stand" not in t.to_xml()
    assert RobotModel.from_urdf(HERE / "two_roots.urdf").n == 2


@pytest.mark.parametrize(
    ("xml", "message"),
    [
        (
            "<robot name='x'><link name='a'/>",
            "URDF x.urdf is not valid XML: no element found: line 1, column 32",
        ),
        ("<model/>", "URDF x.urdf: the root element is <model>, not <robot>"),
        (
            "<robot name='x'><link name='a'/></robot>",
            "URDF x.urdf has no revolute or continuous joint",
        ),
        (
            "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
            "<parent link='a'/><child link='c'/><limit lower='-1' upper='1' effort='1' "
            "velocity='1'/></joint></robot>",
            "URDF x.urdf: joint 'j' names child link 'c', which does not exist",
        ),
        (
            "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
            "<parent link='a'/><child link='b'/><axis xyz='0 0 0'/></joint></robot>",
            "URDF x.urdf: joint 'j' has a zero axis",
        ),
        (
            "<robot name='x'><link name='a'/><link name='b'/>"
            "<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint>"
            "<joint name='k' type='fixed'><parent link='b'/><child link='a'/></joint></robot>",
            "URDF x.urdf: the joints form a loop through link 'a'",
        ),
    ],
)
def test_malformed_descriptions(xml: str, message: str) -> None:
    with pytest.raises(RobotModelError) as err:
        parse_urdf(xml, "x.urdf")
    assert str(err.value) == message


def test_continuous_written_as_revolute_for_pinocchio() -> None:
    xml = tree("real_arm.urdf").to_xml(continuous_as_revolute=True)
    assert "continuous" not in xml and "transmission" not in xml and "ros2_control" not in xml


@pytest.mark.parametrize(
    ("urdf", "n", "ee", "chain0"),
    [
        ("so101.urdf", 6, "moving_jaw_so101_v1_link", "shoulder_pan"),
        ("ur5e.urdf", 6, "tool0", "shoulder_pan_joint"),
        ("planar_2dof.urdf", 2, "ee", "joint1"),
        ("phantom_3dof.urdf", 3, "ee", "yaw"),
    ],
)
def test_shipped_arms_pick_their_end_effector(urdf: str, n: int, ee: str, chain0: str) -> None:
    t = parse_urdf((ROOT / urdf).read_text(), urdf)
    assert (t.n, t.ee, t.chain[0]) == (n, ee, chain0)


def test_reach_is_the_sum_of_offsets() -> None:
    t = parse_urdf((ROOT / "planar_2dof.urdf").read_text(), "planar_2dof.urdf")
    assert t.reach() == pytest.approx(0.75)
    ur = parse_urdf((ROOT / "ur5e.urdf").read_text(), "ur5e.urdf")
    assert ur.reach() == pytest.approx(
        0.1625 + 0.425 + math.hypot(0.3922, 0.1333) + 0.0997 + 0.0996
    )


def test_cli_refuses_in_one_line_with_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from teleop_live.cli import main

    scenario = tmp_path / "slider.toml"
    scenario.write_text(f'[robot]\nurdf = "{HERE / "prismatic.urdf"}"\nee_frame = "carriage"\n')
    assert main(["run", str(scenario), "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"teleop-live: error: URDF prismatic.urdf: joint 'slide' is prismatic; {ONLY} "
        "'base_link' to the end effector 'carriage' (joints off it are locked)\n"
    )
