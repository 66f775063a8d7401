"""The 3D scene: both arms from their URDF side by side, ghosts, force arrows, the wall.

World frame: each arm's base stands at ``info["base_offset"][side]`` (no rotation), so a point
``p_base`` in an arm's base frame is ``p_world = base_offset + p_base``. Vectors (forces) are
the same in both frames.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import viser
import viser.transforms as tf
import yourdfpy
from viser.extras import ViserUrdf

#: Base offsets used when the info message carries none, m.
DEFAULT_BASE_OFFSET = {"master": (0.0, -0.6, 0.0), "slave": (0.0, 0.6, 0.0)}
GHOST_RGBA = {"master": (0.3, 0.55, 1.0, 0.35), "slave": (1.0, 0.6, 0.2, 0.35)}
FH_COLOR = (40, 110, 230)
FE_COLOR = (220, 40, 40)
LABEL_HEIGHT = 0.45  # m above each base


def load_urdf(xml: str) -> yourdfpy.URDF:
    """Parse a URDF from its XML text (geometry primitives only: mesh files are not resolved)."""
    return yourdfpy.URDF.load(io.StringIO(xml), build_scene_graph=True, load_meshes=True)


def base_offsets(info: dict[str, Any]) -> dict[str, np.ndarray]:
    """``T_world_base`` translations of master and slave, each shape (3,)."""
    given = info.get("base_offset") or {}
    out = {}
    for side in ("master", "slave"):
        value = given.get(side, DEFAULT_BASE_OFFSET[side])
        out[side] = np.asarray(value, dtype=float).reshape(3)
    return out


def _wxyz_z_to(normal: np.ndarray) -> np.ndarray:
    """A quaternion turning the z axis onto ``normal`` (shape (3,))."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return tf.SO3.from_matrix(np.stack([x, y, z], axis=1)).wxyz


class ArmScene:
    """Everything the dashboard draws in 3D for one info message."""

    def __init__(self, server: viser.ViserServer, info: dict[str, Any], force_scale: float) -> None:
        self.server = server
        self.n = int(info["n"])
        self.force_scale = force_scale
        self.offsets = base_offsets(info)
        scene = server.scene
        urdfs = {"master": info["urdf_master"], "slave": info["urdf_slave"]}
        self._roots: list[viser.SceneNodeHandle] = []
        self.arms: dict[str, ViserUrdf] = {}
        self.ghosts: dict[str, ViserUrdf] = {}
        for side, other in (("master", "slave"), ("slave", "master")):
            root = f"/{side}"
            self._roots.append(scene.add_frame(root, position=self.offsets[side], show_axes=False))
            self.arms[side] = ViserUrdf(server, load_urdf(urdfs[side]), root_node_name=root)
            # The ghost of `side` is drawn where the other side sees it: at the other base.
            ghost_root = f"/ghost_{side}"
            self._roots.append(
                scene.add_frame(ghost_root, position=self.offsets[other], show_axes=False)
            )
            self.ghosts[side] = ViserUrdf(
                server,
                load_urdf(urdfs[side]),
                root_node_name=ghost_root,
                mesh_color_override=GHOST_RGBA[side],
            )
            self._roots.append(
                scene.add_label(
                    f"/labels/{side}",
                    side,
                    position=self.offsets[side] + np.array([0.0, 0.0, LABEL_HEIGHT]),
                    font_screen_scale=1.4,
                )
            )
        for arm in self.arms.values():
            self._check_joints(arm)
        zero = np.zeros((1, 2, 3))
        self.fh_arrow = scene.add_arrows(
            "/forces/F_h", zero, FH_COLOR, shaft_radius=0.008, head_radius=0.02, head_length=0.04
        )
        self.fe_arrow = scene.add_arrows(
            "/forces/F_e", zero, FE_COLOR, shaft_radius=0.008, head_radius=0.02, head_length=0.04
        )
        self.fh_arrow.visible = False
        self.fe_arrow.visible = False
        self._roots += [self.fh_arrow, self.fe_arrow]
        self.wall: viser.SceneNodeHandle | None = None
        self.set_wall(info.get("wall"))
        self.ee_world = {side: self.offsets[side].copy() for side in ("master", "slave")}
        self.set_ghosts_visible(False)

    def _check_joints(self, arm: ViserUrdf) -> None:
        names = arm.get_actuated_joint_names()
        if len(names) != self.n:
            raise ValueError(f"URDF has {len(names)} actuated joints, info says n={self.n}")

    def set_wall(self, wall: dict[str, Any] | None) -> None:
        """Draw (or remove) the wall through ``point`` along ``normal`` (slave base frame)."""
        if self.wall is not None:
            self.wall.remove()
            self.wall = None
        if not wall:
            return
        point = self.offsets["slave"] + np.asarray(wall["point"], dtype=float)
        normal = np.asarray(wall["normal"], dtype=float)
        self.wall = self.server.scene.add_box(
            "/wall",
            color=(150, 150, 160),
            dimensions=(0.8, 0.8, 0.004),
            opacity=0.45,
            position=point,
            wxyz=_wxyz_z_to(normal),
        )

    def set_ghosts_visible(self, visible: bool) -> None:
        """Show or hide the delayed images of both arms."""
        for ghost in self.ghosts.values():
            ghost.show_visual = visible

    def update(self, state: dict[str, Any]) -> None:
        """Pose the arms, ghosts and force arrows from one state message."""
        qm = np.asarray(state["qm"], dtype=float)  # (n,)
        qs = np.asarray(state["qs"], dtype=float)  # (n,)
        assert qm.shape == (self.n,) and qs.shape == (self.n,), "state q has the wrong length"
        with self.server.atomic():
            self.arms["master"].update_cfg(qm)
            self.arms["slave"].update_cfg(qs)
            if self.ghosts["master"].show_visual:
                self.ghosts["master"].update_cfg(np.asarray(state.get("qm_delayed", qm), float))
                self.ghosts["slave"].update_cfg(np.asarray(state.get("qs_delayed", qs), float))
            for side, key in (("master", "ee_m"), ("slave", "ee_s")):
                if key in state:
                    self.ee_world[side] = self.offsets[side] + np.asarray(state[key], float)
            self._arrow(self.fh_arrow, self.ee_world["master"], state.get("fh_cart"))
            self._arrow(self.fe_arrow, self.ee_world["slave"], state.get("fe_cart"))

    def _arrow(self, handle: viser.ArrowsHandle, start: np.ndarray, force: Any) -> None:
        if force is None:
            handle.visible = False
            return
        vec = np.asarray(force, dtype=float) * self.force_scale  # (3,) m
        if not np.all(np.isfinite(vec)) or np.linalg.norm(vec) < 1e-3:
            handle.visible = False
            return
        handle.points = np.stack([start, start + vec])[None].astype(np.float32)  # (1, 2, 3)
        handle.visible = True

    def remove(self) -> None:
        """Remove every node this scene added."""
        for node in self._roots:
            node.remove()
        if self.wall is not None:
            self.wall.remove()
            self.wall = None
