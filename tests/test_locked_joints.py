"""Joints off the chain to the end effector are locked at their neutral value.

tests/urdf/locked_fingers.urdf is a 3-joint arm with two prismatic fingers (one a mimic) and
a revolute mast off the chain, two of them with 0 outside their range. The locked arm must be
the model pinocchio's own ``buildReducedModel`` makes of the full description with the same
joints locked at the same values: kinematics, M and G to 1e-12.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import viser
from test_dashboard_support import free_port
from test_dashboard_visuals import drawn_position

from teleop_live.core.errors import RobotModelError
from teleop_live.dashboard.scene import ArmScene, arms_locked_note
from teleop_live.dashboard.status import format_status
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.urdf_tree import (
    LockedJoint,
    axis_rotation,
    lock_joint,
    matrix_rpy,
    parse_urdf,
    rpy_matrix,
)

HERE = Path(__file__).resolve().parent / "urdf"
FINGERS = HERE / "locked_fingers.urdf"
LOCKED = (
    ("finger_left", 0.005),  # [0.005, 0.04] m: 0 clipped to the lower bound
    ("finger_right", 0.005),  # mimics finger_left (multiplier 1, offset 0)
    ("sensor_pan", 0.0),
    ("sensor_tilt", 0.3),  # [0.3, 1.2] rad: 0 clipped
)
NOTE = (
    "locked off the chain at their neutral value: finger_left = 0.005 m, "
    "finger_right = 0.005 m, sensor_pan = 0 rad, sensor_tilt = 0.3 rad"
)


def tree(name: str, ee_frame: str | None = None):
    path = HERE / name
    return parse_urdf(path.read_text(), path.name, ee_frame)


def reduced_reference(
    path: Path, locked: tuple[tuple[str, float], ...], ee: str
) -> tuple[pin.Model, int]:
    """Pinocchio's model of the full URDF (every joint independent, the mimic too), with the
    ``locked`` joints locked at their values by ``buildReducedModel``; and the ee frame id."""
    full = pin.buildModelFromXML(path.read_text())
    q_ref = pin.neutral(full)
    ids = []
    for name, value in locked:
        jid = full.getJointId(name)
        ids.append(jid)
        q_ref[full.joints[jid].idx_q] = value
    reduced = pin.buildReducedModel(full, ids, q_ref)
    return reduced, reduced.getFrameId(ee, pin.FrameType.BODY)


def test_the_arm_loads_with_only_the_chain() -> None:
    arm = RobotModel.from_urdf(FINGERS)
    assert arm.n == 3 and arm.model.nq == 3
    assert arm.joint_names == ["joint1", "joint2", "joint3"]
    assert arm.ee_frame == "tool"
    assert arm.locked_joints == LOCKED
    assert arm.locked_note == NOTE
    t = arm.tree
    assert t is not None
    assert t.locked == (
        LockedJoint("finger_left", "prismatic", 0.005),
        LockedJoint("finger_right", "prismatic", 0.005),
        LockedJoint("sensor_pan", "revolute", 0.0),
        LockedJoint("sensor_tilt", "revolute", 0.3),
    )
    # In the tree, a locked joint is a fixed joint (no mimic left); its limits are gone.
    assert {t.joint(name).type for name, _ in LOCKED} == {"fixed"}
    assert t.joint("finger_right").mimic is None
    assert arm.effort_limits.tolist() == [20.0, 15.0, 8.0]


def test_an_arm_with_nothing_locked_says_so() -> None:
    arm = RobotModel.from_urdf(Path(__file__).resolve().parents[1] / "urdf" / "so101.urdf")
    assert arm.locked_joints == () and arm.locked_note is None


def test_kinematics_and_dynamics_equal_pinocchios_reduced_model() -> None:
    arm = RobotModel.from_urdf(FINGERS)
    ref, ee = reduced_reference(FINGERS, LOCKED, "tool")
    data = ref.createData()
    assert ref.nq == 3 and [str(n) for n in ref.names[1:]] == arm.joint_names
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2.0, 2.0, size=(5, 3)):
        pin.framesForwardKinematics(ref, data, q)
        np.testing.assert_allclose(arm.ee_position(q), data.oMf[ee].translation, atol=1e-12)
        # Every body frame, the locked ones too (they are drawn and sent on /tf).
        for name, position in arm.frame_positions(q).items():
            fid = ref.getFrameId(name, pin.FrameType.BODY)
            np.testing.assert_allclose(position, data.oMf[fid].translation, atol=1e-12)
        M = pin.crba(ref, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(arm.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(
            arm.gravity(q), pin.computeGeneralizedGravity(ref, data, q), atol=1e-12
        )


def test_lock_folds_the_motion_into_the_origin() -> None:
    full = tree("locked_fingers.urdf", "sensor_head")  # sensor_tilt on the chain: not locked
    tilt = full.joint("sensor_tilt")
    fixed = lock_joint(tilt, 0.3)
    assert fixed.type == "fixed" and fixed.xyz == tilt.xyz
    expected = rpy_matrix(tilt.rpy) @ axis_rotation(tilt.axis, 0.3)
    np.testing.assert_allclose(rpy_matrix(fixed.rpy), expected, atol=1e-15)
    assert lock_joint(tilt, 0.0).rpy == tilt.rpy  # nothing to fold: the origin as written
    # Near pitch = pi/2 the angles keep their precision (atan2, not asin).
    R = rpy_matrix((0.3, np.pi / 2 - 1e-7, -0.2))
    np.testing.assert_allclose(rpy_matrix(matrix_rpy(R)), R, atol=1e-15)


def test_a_mimic_of_a_chain_joint_still_moves_and_one_of_a_locked_joint_is_locked() -> None:
    t = tree("real_arm.urdf", "tool0")  # the left finger is off the chain to tool0
    assert [(j.name, j.value) for j in t.locked] == [
        ("finger_right_joint", 0.05),  # -1 * 0 + 0.05: follows its locked master
        ("finger_left_joint", 0.0),
    ]
    assert "finger_left_joint" not in t.chain
    assert t.joint("finger_right_joint").mimic is None
    default = tree("real_arm.urdf")  # to the left fingertip: the right finger mimics a chain joint
    assert default.locked == () and default.joint("finger_right_joint").mimic is not None


@pytest.mark.parametrize(
    ("name", "ee", "joint", "kind", "root"),
    [
        ("locked_fingers.urdf", "finger_left_link", "finger_left", "prismatic", "base_link"),
        ("prismatic.urdf", "carriage", "slide", "prismatic", "base_link"),
        ("planar.urdf", "puck", "table", "planar", "base_link"),
        ("floating.urdf", None, "free", "floating", "world"),
    ],
)
def test_a_joint_that_cannot_turn_is_refused_on_the_chain(
    name: str, ee: str | None, joint: str, kind: str, root: str
) -> None:
    with pytest.raises(RobotModelError) as err:
        RobotModel.from_urdf(HERE / name, ee_frame=ee)
    end = ee or "link2"
    assert str(err.value) == (
        f"URDF {name}: joint '{joint}' is {kind}; only revolute and continuous joints (and "
        f"fixed ones) are supported on the chain from '{root}' to the end effector '{end}' "
        "(joints off it are locked)"
    )


@pytest.mark.parametrize(
    ("name", "n", "note"),
    [
        ("prismatic.urdf", 2, "locked off the chain at their neutral value: slide = 0 m"),
        ("planar.urdf", 2, "locked off the chain at their neutral value: table at its origin"),
        ("branch.urdf", 3, "locked off the chain at their neutral value: joint2 = 0 rad"),
        ("two_roots_moving.urdf", 2, None),  # the second tree is dropped with its joints
    ],
)
def test_joints_off_the_chain_anywhere_are_locked(name: str, n: int, note: str | None) -> None:
    arm = RobotModel.from_urdf(HERE / name)
    assert arm.n == n and arm.locked_note == note


def test_a_floating_joint_off_the_chain_is_locked_at_its_origin() -> None:
    xml = (HERE / "planar.urdf").read_text().replace('type="planar"', 'type="floating"')
    t = parse_urdf(xml, "x.urdf")
    assert t.locked == (LockedJoint("table", "floating", 0.0),)
    assert t.joint("table").xyz == (0.2, 0.0, 0.0) and t.joint("table").rpy == (0.0, 0.0, 0.0)


def test_an_unknown_joint_type_is_refused_naming_it() -> None:
    xml = (HERE / "planar.urdf").read_text().replace('type="planar"', 'type="spherical"')
    with pytest.raises(RobotModelError) as err:
        parse_urdf(xml, "x.urdf")
    assert str(err.value) == (
        "URDF x.urdf: joint 'table' is spherical, not a URDF joint type "
        "(revolute, continuous, prismatic, floating, planar, fixed)"
    )


def test_the_dashboard_draws_the_chain_moving_and_the_rest_locked() -> None:
    arm = RobotModel.from_urdf(FINGERS)
    xml = FINGERS.read_text()
    info = {
        "n": 3,
        "joint_names": arm.joint_names,
        "urdf_master": xml,
        "urdf_slave": xml,
        "ee_frame": {"master": "tool", "slave": "tool"},
        "base_offset": {"master": [0.0, -0.4, 0.0], "slave": [0.0, 0.4, 0.0]},
    }
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = ArmScene(server, info)
        assert scene.drawn["master"] == "primitives"  # no visuals at all
        assert list(scene.arms["master"].get_actuated_joint_names()) == arm.joint_names
        assert scene.posers["master"].fast
        assert scene.locked_note == NOTE
        for q in np.random.default_rng(3).uniform(-1.5, 1.5, size=(3, 3)):
            scene.update({"qm": q.tolist(), "qs": (-q).tolist()})
            frames = arm.frame_positions(q)
            for link in ("tool", "finger_left_link", "finger_right_link", "sensor_head"):
                drawn = drawn_position(scene.arms["master"], link)
                np.testing.assert_allclose(drawn, frames[link], atol=1e-9)
    finally:
        server.stop()


def test_the_sides_locked_notes_in_one_line() -> None:
    fingers, plain = tree("locked_fingers.urdf"), tree("two_roots.urdf")
    assert arms_locked_note({"master": fingers, "slave": fingers}) == NOTE
    assert arms_locked_note({"master": plain, "slave": None}) is None
    assert arms_locked_note({"master": fingers, "slave": plain}) == (
        f"master: {NOTE}; slave: nothing locked"
    )


def test_the_status_shows_the_note_in_one_line() -> None:
    text = format_status(None, True, True, arm_note=NOTE)
    assert NOTE in text.split("  \n")
    assert NOTE not in format_status(None, True, True)
