"""Drawing any arm: meshes when they resolve, else primitives from the kinematics; the joint
order of the state mapped onto the URDF's; the camera framed by the reach."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
import viser
import viser.transforms as tf
from hypothesis import given
from hypothesis import strategies as st
from test_dashboard_support import free_port
from viser.extras import ViserUrdf

from teleop_live.dashboard.scene import ArmScene, arm_drawing, camera_pose, load_urdf
from teleop_live.dashboard.visuals import (
    matrix_rpy,
    primitive_urdf,
    resolve_mesh,
    resolved_meshes,
    rotation_to,
    rpy_matrix,
)
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.urdf_tree import parse_urdf

HERE = Path(__file__).resolve().parent / "urdf"
ROOT = Path(__file__).resolve().parents[1] / "urdf"


def test_mesh_urls_resolve_only_to_existing_files(tmp_path: Path) -> None:
    mesh = tmp_path / "pkgs" / "fake_description" / "meshes" / "base.stl"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("solid x\nendsolid x\n")
    pkgs = [tmp_path / "pkgs"]
    url = "package://fake_description/meshes/base.stl"
    assert resolve_mesh(url, packages=pkgs) == mesh
    assert resolve_mesh(url, packages=[tmp_path]) is None
    assert resolve_mesh(f"file://{mesh}") == mesh
    assert resolve_mesh(str(mesh)) == mesh
    assert resolve_mesh("meshes/base.stl", search=[tmp_path / "pkgs" / "fake_description"]) == mesh
    assert resolve_mesh("meshes/base.stl", search=[tmp_path]) is None
    assert resolve_mesh("file:///nonexistent/forearm.stl") is None


def test_real_arm_meshes_do_not_resolve_so_it_is_drawn_from_primitives() -> None:
    xml = (HERE / "real_arm.urdf").read_text()
    assert resolved_meshes(parse_urdf(xml)) is None
    urdf, how, tree = arm_drawing(xml, "master")
    assert how == "primitives" and tree is not None
    # mimic joints are not actuated; the continuous joint is
    assert set(urdf.actuated_joint_names) == set(tree.chain)


def test_primitive_only_visuals_and_resolving_meshes_are_drawn_as_given(tmp_path: Path) -> None:
    planar = (ROOT / "planar_2dof.urdf").read_text()
    assert resolved_meshes(parse_urdf(planar)) == {}
    assert arm_drawing(planar, "master")[1] == "meshes"
    stl = tmp_path / "link.stl"
    trimesh.creation.box((0.1, 0.1, 0.3)).export(stl)
    xml = (
        (HERE / "two_roots.urdf")
        .read_text()
        .replace(
            '<link name="link1">',
            f'<link name="link1"><visual><geometry><mesh filename="file://{stl}"/></geometry></visual>',
        )
    )
    assert resolved_meshes(parse_urdf(xml)) == {f"file://{stl}": stl}
    urdf, how, _ = arm_drawing(xml, "slave")
    assert how == "meshes"
    assert any(len(g.vertices) == 8 for g in urdf.scene.geometry.values())  # the box


def test_no_visuals_at_all_means_primitives() -> None:
    assert arm_drawing((ROOT / "ur5e.urdf").read_text(), "slave")[1] == "primitives"


def _visuals(xml_link) -> list[tuple[str, dict[str, float], np.ndarray, np.ndarray, str]]:
    out = []
    for v in xml_link.findall("visual"):
        o = v.find("origin")
        xyz = np.array([float(x) for x in o.get("xyz").split()])
        R = rpy_matrix([float(x) for x in o.get("rpy").split()])
        g = next(iter(v.find("geometry")))
        size = {k: float(x) for k, x in g.attrib.items()}
        out.append((g.tag, size, xyz, R, v.find("material").get("name")))
    return out


def test_primitives_join_the_joints_and_sit_on_the_axes() -> None:
    import xml.etree.ElementTree as ET

    tree = parse_urdf((HERE / "real_arm.urdf").read_text(), "real_arm.urdf")
    robot = ET.fromstring(primitive_urdf(tree, (0.2, 0.4, 0.9, 1.0)))
    links = {e.get("name"): e for e in robot.findall("link")}
    assert set(links) == set(tree.links)
    # forearm -> wrist_roll at (0.25, 0, 0): one capsule along x, 0.25 long, ending there.
    cyl = [v for v in _visuals(links["forearm"]) if v[0] == "cylinder" and v[4] == "tl_link"]
    assert len(cyl) == 1
    _, size, xyz, R, _ = cyl[0]
    assert size["length"] == pytest.approx(0.25, rel=1e-5)
    np.testing.assert_allclose(xyz, [0.125, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(R[:, 2], [1.0, 0.0, 0.0], atol=1e-6)
    # The elbow's disc on upper_arm: at the joint origin, its axis the joint's axis rotated by
    # the joint's rpy into the parent frame.
    elbow = tree.joint("elbow")
    discs = [v for v in _visuals(links["upper_arm"]) if v[4] == "tl_joint"]
    assert len(discs) == 1
    np.testing.assert_allclose(discs[0][2], elbow.xyz, atol=1e-6)
    axis = rpy_matrix(elbow.rpy) @ np.array(elbow.axis)
    np.testing.assert_allclose(discs[0][3][:, 2], axis, atol=1e-5)
    # upper_arm's child offset (0.30, 0, 0.02) against its axis (0, -1, 0): one straight piece;
    # the shoulder's offset (0, 0.05, 0.10) against shoulder_pan's near-z axis: two pieces.
    assert (
        len(
            [
                v
                for v in _visuals(links["shoulder_link"])
                if v[0] == "cylinder" and v[4] == "tl_link"
            ]
        )
        == 2
    )
    # The base and the end effector are marked.
    assert [v[4] for v in _visuals(links[tree.root])].count("tl_base") == 1
    assert [v[4] for v in _visuals(links[tree.ee])].count("tl_ee") == 1
    load_urdf(ET.tostring(robot, encoding="unicode"))  # yourdfpy reads it


def test_sizes_follow_the_reach() -> None:
    import xml.etree.ElementTree as ET

    big = parse_urdf((ROOT / "ur5e.urdf").read_text())
    small = parse_urdf((ROOT / "so101.urdf").read_text())

    def base_radius(tree) -> float:
        robot = ET.fromstring(primitive_urdf(tree, (1, 0, 0, 1)))
        link = next(e for e in robot.findall("link") if e.get("name") == tree.root)
        return next(v[1]["radius"] for v in _visuals(link) if v[4] == "tl_base")

    assert base_radius(big) / base_radius(small) == pytest.approx(big.reach() / small.reach(), 1e-4)


@given(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.floats(-math.pi, math.pi))
def test_rpy_round_trip(r: float, p: float, y: float) -> None:
    R = rpy_matrix((r, p, y))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rpy_matrix(matrix_rpy(R)), R, atol=1e-9)


@given(st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_rotation_to_takes_z_onto_v(v: tuple[float, float, float]) -> None:
    R = rotation_to(np.array(v))
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[:, 2], np.array(v) / np.linalg.norm(v), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_camera_framing_scales_with_the_arms() -> None:
    offsets = {"master": np.array([0.0, -0.35, 0.0]), "slave": np.array([0.0, 0.35, 0.0])}
    pos, look = camera_pose(offsets, 0.49)
    scaled = {k: 3.0 * v for k, v in offsets.items()}
    pos3, look3 = camera_pose(scaled, 3.0 * 0.49)
    np.testing.assert_allclose(pos3, 3.0 * pos, atol=1e-12)
    np.testing.assert_allclose(look3, 3.0 * look, atol=1e-12)
    # In front of the arms (+x), on the master's side, above them, looking down at them.
    assert pos[0] > 0 and pos[1] < 0 and pos[2] > look[2] > 0


def drawn_position(arm: ViserUrdf, link: str) -> np.ndarray:
    """Where viser draws ``link``, in the arm's root frame: the poses of the joint frames
    from the root down to it, composed (what the browser is sent, not yourdfpy's FK)."""
    frames = {f.name: f for f in arm._joint_frames}
    target = next(name for name in frames if name.rsplit("/", 1)[-1] == link)
    root = f"{arm._root_node_name}/visual"
    T = tf.SE3.identity()
    path = root
    for part in target[len(root) + 1 :].split("/"):
        path = f"{path}/{part}"
        frame = frames[path]
        T = T @ tf.SE3.from_rotation_and_translation(tf.SO3(frame.wxyz), frame.position)
    return T.translation()


def test_state_joint_order_is_mapped_onto_the_urdf() -> None:
    """so101.urdf's source lists its joints tip to root; yourdfpy keeps file order. Written
    here in reverse, the drawn end effector must still be where pinocchio puts it."""
    import xml.etree.ElementTree as ET

    text = (ROOT / "so101.urdf").read_text()
    robot = ET.fromstring(text)
    joints = robot.findall("joint")
    for j in joints:
        robot.remove(j)
    robot.extend(reversed(joints))
    xml = ET.tostring(robot, encoding="unicode")
    arm = RobotModel.from_urdf(ROOT / "so101.urdf")
    info = {
        "n": 6,
        "joint_names": arm.joint_names,
        "urdf_master": xml,
        "urdf_slave": xml,
        "base_offset": {"master": [0.0, -0.35, 0.0], "slave": [0.0, 0.35, 0.0]},
    }
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scene = ArmScene(server, info)
        assert list(scene.arms["master"].get_actuated_joint_names())[0] == "gripper"
        q = np.array([0.3, -0.4, 0.5, 0.2, 0.1, 0.3])
        scene.update({"qm": q.tolist(), "qs": (-q).tolist()})
        drawn = drawn_position(scene.arms["master"], arm.ee_frame)
        np.testing.assert_allclose(drawn, arm.ee_position(q), atol=1e-9)
        assert scene.reach == pytest.approx(arm.reach())
    finally:
        server.stop()
