"""The 3D scene: both arms from their URDF side by side, ghosts, force arrows, the wall.

World frame: each arm's base stands at ``info["base_offset"][side]`` (no rotation), so a point
``p_base`` in an arm's base frame is ``p_world = base_offset + p_base``. Vectors (forces) are
the same in both frames.

Each arm is drawn from its URDF's kept kinematic tree (:mod:`teleop_live.spec.urdf_tree`, the
same reading as the simulation's, with its ``info["ee_frame"]``: the joints off the chain are
fixed at their locked value, named in :attr:`ArmScene.locked_note`, which the status shows):
with its own visuals when every mesh file resolves (see
:mod:`teleop_live.dashboard.visuals`), else as a primitive model in the side's colour.
Sizes (labels, arrows, the camera) follow the arms' reach. Joint values arrive in the
simulation's order (``info["joint_names"]``) and are mapped onto the URDF's by name.

Force arrows (F_h at the master's end effector, F_e at the slave's, the state's ``fh_cart``
and ``fe_cart``) are drawn at ``newtons_per_metre`` N per metre of arrow: by default the
drag handle's spring stiffness K (200 N/m on the 2-DOF arm), so the F_h of a drag is exactly
as long as the drag and one scale holds on any arm. An arrow is capped at ``arrow_cap`` times
the reach (a larger force keeps its direction and is drawn at the cap) and labelled with its
magnitude in N ("F_h 12.3 N", "... (capped)").
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import trimesh
import viser
import viser.transforms as tf
import yourdfpy
from trimesh.visual import TextureVisuals
from trimesh.visual.material import PBRMaterial
from viser.extras import ViserUrdf

from teleop_live.core.errors import RobotModelError
from teleop_live.dashboard.visuals import primitive_urdf, resolved_meshes
from teleop_live.spec.urdf_tree import UrdfTree, parse_urdf

#: Base offsets used when the info message carries none, m.
DEFAULT_BASE_OFFSET = {"master": (0.0, -0.6, 0.0), "slave": (0.0, 0.6, 0.0)}
GHOST_RGBA = {"master": (0.3, 0.55, 1.0, 0.35), "slave": (1.0, 0.6, 0.2, 0.35)}
#: Colour of each side's primitive model.
ARM_RGBA = {"master": (0.15, 0.4, 0.95, 1.0), "slave": (0.95, 0.5, 0.1, 1.0)}
FH_COLOR = (40, 110, 230)
FE_COLOR = (220, 40, 40)
#: The arm the fixed sizes were tuned on (urdf/planar_2dof.urdf): reach 0.75 m, handle 200 N/m.
REFERENCE_REACH = 0.75
REFERENCE_STIFFNESS = 200.0
LABEL_HEIGHT = 0.6  # reaches above each base
#: The 3D view's width / height between the docked panels at 1280x800 (512 x 800 px, the
#: panels 320 and 440 px wide); at 1600x1000 it is 0.83, so the arms framed for the narrower
#: view fit both.
VIEW_ASPECT = 0.64
FOV_Y = 35.0  # degrees, the initial camera's vertical field of view (viser's default is 75:
# a narrow lens from further away keeps the nearer arm from looking much bigger)


def load_urdf(xml: str, filename_handler: Any = None) -> yourdfpy.URDF:
    """Parse a URDF from its XML text (meshes through ``filename_handler``, if given), its
    visuals made matte (:func:`matte`)."""
    kwargs = {} if filename_handler is None else {"filename_handler": filename_handler}
    urdf = yourdfpy.URDF.load(io.StringIO(xml), build_scene_graph=True, load_meshes=True, **kwargs)
    for geometry in urdf.scene.geometry.values():
        matte(geometry)
    return urdf


def matte(mesh: trimesh.Trimesh) -> None:
    """Make a mesh's material non-metallic, in place.

    A URDF colour (one per visual, as yourdfpy reads ``<material><color>``) reaches viser as a
    glTF whose material says no metalness, and glTF's default is 1: a fully metallic surface,
    lit only by the environment map's reflections (black under plain lights). The dashboard
    lights the scene with plain lights and no environment map (a fraction of the cost per
    pixel in a software-rendering browser), so every colour becomes a rough, non-metallic
    PBR material; a textured mesh keeps its texture and loses only a metalness it never set.
    """
    visual = mesh.visual
    if visual is None:
        return
    if visual.kind == "texture":
        material = getattr(visual, "material", None)
        if isinstance(material, PBRMaterial) and material.metallicFactor is None:
            material.metallicFactor = 0.0
        return
    colors = getattr(visual, "face_colors", None)
    if colors is None or not len(colors) or not np.all(colors == colors[0]):
        return  # several colours: left as they are
    mesh.visual = TextureVisuals(
        material=PBRMaterial(baseColorFactor=colors[0], metallicFactor=0.0, roughnessFactor=0.65)
    )


def arm_drawing(
    xml: str, side: str, ee_frame: str | None = None
) -> tuple[yourdfpy.URDF, str, UrdfTree | None]:
    """What to draw for one arm: (the URDF for viser, "meshes" or "primitives", the tree).

    "meshes": the URDF's own visuals (every mesh file resolves, or there are only geometric
    primitives); "primitives": a model drawn from the kinematics. Either way it is the kept
    tree read with the simulation's ``ee_frame``: the joints off the chain are fixed joints
    at their locked value, so viser's actuated joints are the chain's. A description the tree
    reader refuses (the simulation would have too) is drawn as yourdfpy reads it.
    """
    try:
        tree = parse_urdf(xml, f"{side} URDF", ee_frame)
    except RobotModelError:
        return load_urdf(xml), "meshes", None
    meshes = resolved_meshes(tree)
    if meshes is not None:

        def handler(fname: str) -> str:
            return str(meshes.get(fname, fname))

        return load_urdf(tree.to_xml(), handler), "meshes", tree
    return load_urdf(primitive_urdf(tree, ARM_RGBA[side])), "primitives", tree


def arms_locked_note(trees: dict[str, UrdfTree | None]) -> str | None:
    """The locked-joints note of both arms in one line: the note itself when the sides
    agree, else each side's prefixed ("master: ...; slave: ..."); None if nothing is locked."""
    notes = {side: tree.locked_note for side, tree in trees.items() if tree is not None}
    if not any(notes.values()):
        return None
    if len(set(notes.values())) == 1:
        return next(iter(notes.values()))
    return "; ".join(f"{side}: {note or 'nothing locked'}" for side, note in notes.items())


def camera_pose(
    offsets: dict[str, np.ndarray], reach: float, aspect: float = VIEW_ASPECT
) -> tuple[np.ndarray, np.ndarray]:
    """Initial camera (position, look_at), world frame: both arms in view by their reach.

    The arms stand side by side along the line between their bases and reach out along +x;
    the camera looks from 50 degrees off their front, on the master's side, from about 25
    degrees up (so each arm's reach shows across the view, not towards it), far
    enough for the span of both arms (the bases' gap as seen + 0.6 reach each way) to fill
    ~90 % of a viewport of the given aspect (width / height, the 3D view between the panels).
    """
    mid = 0.5 * (offsets["master"] + offsets["slave"])
    apart = offsets["slave"] - offsets["master"]
    gap = float(np.linalg.norm(apart))
    side = apart / gap if gap > 1e-9 else np.array([0.0, 1.0, 0.0])
    front = np.cross(side, np.array([0.0, 0.0, 1.0]))  # +x for bases along +y
    look_at = mid + 0.3 * reach * front + np.array([0.0, 0.0, 0.3 * reach])
    direction = 0.64 * front - 0.77 * side + np.array([0.0, 0.0, 0.47])
    direction /= np.linalg.norm(direction)
    half = np.tan(np.radians(FOV_Y) / 2.0)
    # The reach bounds the arm; what an arm occupies is about 0.6 of it each way.
    width, height = 0.65 * gap + 1.2 * reach, 1.0 * reach
    distance = max(width / (2.0 * half * aspect), height / (2.0 * half)) / 0.9
    return look_at + distance * direction, look_at


def _view_basis(offsets: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) of the dashboard's view of two arms (unit vectors, world frame):
    from 50 degrees off their front, on the master's side, about 25 degrees up."""
    apart = offsets["slave"] - offsets["master"]
    gap = float(np.linalg.norm(apart))
    side = apart / gap if gap > 1e-9 else np.array([0.0, 1.0, 0.0])
    front = np.cross(side, np.array([0.0, 0.0, 1.0]))  # +x for bases along +y
    direction = 0.64 * front - 0.77 * side + np.array([0.0, 0.0, 0.47])
    forward = -direction / np.linalg.norm(direction)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


#: The share of the view's width and of its height the framed points may take (the rest is
#: margin, half on each side).
FILL = 0.9


def frame_points(
    points: np.ndarray,
    offsets: dict[str, np.ndarray],
    aspect: float = VIEW_ASPECT,
    fov_y: float = FOV_Y,
    fill: float = FILL,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera (position, look_at), world frame, looking at ``points`` (shape (k, 3), m) from
    the dashboard's direction (:func:`camera_pose`'s), as close as keeps every point inside
    ``fill`` of a view of the given aspect (width / height) and vertical field of view
    (degrees), their projection centred in it."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    forward, right, up = _view_basis(offsets)
    tan_y = np.tan(np.radians(fov_y) / 2.0) * fill
    tan_x = tan_y * aspect
    look_at = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    distance = 1.0
    for _ in range(4):  # distance for the extents, then centre the projection; repeat
        rel = pts - look_at
        x, y, z = rel @ right, rel @ up, rel @ forward
        distance = float(max(np.max(np.abs(x) / tan_x - z), np.max(np.abs(y) / tan_y - z)))
        depth = distance + z
        sx, sy = x / depth, y / depth  # screen coordinates (tangents)
        cx, cy = 0.5 * (sx.min() + sx.max()), 0.5 * (sy.min() + sy.max())
        look_at = look_at + distance * (cx * right + cy * up)
    rel = pts - look_at
    x, y, z = rel @ right, rel @ up, rel @ forward
    distance = float(max(np.max(np.abs(x) / tan_x - z), np.max(np.abs(y) / tan_y - z)))
    return look_at - distance * forward, look_at


def light_scene(server: viser.ViserServer) -> None:
    """Plain lights: viser's default directional lights without shadows and a hemisphere
    light, no environment map. In Chromium without a GPU (software WebGL) the environment
    map's lighting and the shadow pass took ~40 % of every frame; with them off the scene
    renders about twice as often, and the arms (matte, :func:`matte`) look the same."""
    server.scene.configure_environment_map(None)
    server.scene.configure_default_lights(True, cast_shadow=False)
    server.scene.add_light_hemisphere(
        "/lights/sky", sky_color=(255, 255, 255), ground_color=(90, 90, 100), intensity=2.0
    )


def base_offsets(info: dict[str, Any]) -> dict[str, np.ndarray]:
    """``T_world_base`` translations of master and slave, each shape (3,)."""
    given = info.get("base_offset") or {}
    out = {}
    for side in ("master", "slave"):
        value = given.get(side, DEFAULT_BASE_OFFSET[side])
        out[side] = np.asarray(value, dtype=float).reshape(3)
    return out


def _frame_pose(name: str, frames: dict[str, Any], poses: dict[str, tf.SE3]) -> tf.SE3:
    """The pose of viser frame ``name`` in its arm's root frame: the frames from the root down
    to it (named by path, ``/master/visual/link1/link2``), composed; memoised in ``poses``."""
    if name not in poses:
        parent = name.rsplit("/", 1)[0]
        above = _frame_pose(parent, frames, poses) if parent in frames else tf.SE3.identity()
        frame = frames[name]
        local = tf.SE3.from_rotation_and_translation(
            tf.SO3(np.asarray(frame.wxyz, dtype=float)), np.asarray(frame.position, dtype=float)
        )
        poses[name] = above @ local
    return poses[name]


def _wxyz_z_to(normal: np.ndarray) -> np.ndarray:
    """A quaternion turning the z axis onto ``normal`` (shape (3,))."""
    z = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return tf.SO3.from_matrix(np.stack([x, y, z], axis=1)).wxyz


class ArmPoser:
    """Poses a :class:`~viser.extras.ViserUrdf` as its ``update_cfg`` does, several times
    faster (0.1 ms an arm rather than ~2 ms): the moving joints' frames only, from their
    origins and axes, without yourdfpy's scene-graph update.

    ``T_parent_child(q) = origin @ R(axis, q)`` for a revolute or continuous joint (a mimic
    joint: ``q = multiplier q_mimicked + offset``), as yourdfpy's forward kinematics; fixed
    joints never move and keep the pose ``update_cfg`` gave them once. An arm with any other
    moving joint (the dashboard draws only what the simulation accepts, but a refused URDF is
    drawn as yourdfpy reads it) is posed by ``update_cfg`` itself.
    """

    def __init__(self, arm: ViserUrdf) -> None:
        self.arm = arm
        n = len(arm.get_actuated_joint_names())
        arm.update_cfg(np.zeros(n))  # every frame's pose once, fixed joints included
        urdf = arm._urdf  # viser 1.1: ViserUrdf keeps its joints and frames here
        index = {name: i for i, name in enumerate(urdf.actuated_joint_names)}
        self._joints: list[tuple[viser.SceneNodeHandle, tf.SO3, np.ndarray, int, float, float]]
        self._joints = []
        self.fast = True
        """False if the arm is posed by ``update_cfg``."""
        pairs = zip(arm._joint_map_values, arm._joint_frames, strict=True)
        for joint, frame in pairs:
            if joint.type == "fixed":
                continue
            mimic = joint.mimic
            source = mimic.joint if mimic is not None else joint.name
            if joint.type not in ("revolute", "continuous") or source not in index:
                self.fast = False
                break
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
            axis = np.asarray(joint.axis, dtype=float)
            axis = axis / np.linalg.norm(axis)
            multiplier = 1.0 if mimic is None else float(mimic.multiplier or 1.0)
            offset = 0.0 if mimic is None else float(mimic.offset or 0.0)
            R0 = tf.SO3.from_matrix(origin[:3, :3])
            self._joints.append((frame, R0, axis, index[source], multiplier, offset))

    def update(self, q: np.ndarray) -> None:
        """Pose the arm at ``q`` (the actuated joints, in the URDF's actuated order)."""
        if not self.fast:
            self.arm.update_cfg(q)
            return
        for frame, R0, axis, source, multiplier, offset in self._joints:
            angle = multiplier * float(q[source]) + offset
            frame.wxyz = (R0 @ tf.SO3.exp(axis * angle)).wxyz


class ArmScene:
    """Everything the dashboard draws in 3D for one info message."""

    def __init__(
        self,
        server: viser.ViserServer,
        info: dict[str, Any],
        newtons_per_metre: float = 0.0,
        arrow_cap: float = 0.5,
    ) -> None:
        self.server = server
        self.n = int(info["n"])
        self.offsets = base_offsets(info)
        scene = server.scene
        urdfs = {"master": info["urdf_master"], "slave": info["urdf_slave"]}
        self._roots: list[viser.SceneNodeHandle] = []
        self.arms: dict[str, ViserUrdf] = {}
        self.ghosts: dict[str, ViserUrdf] = {}
        self.drawn: dict[str, str] = {}
        """How each arm is drawn: "meshes" (its own visuals) or "primitives"."""
        self._order: dict[str, np.ndarray] = {}
        self.posers: dict[str, ArmPoser] = {}
        reaches = []
        ee_frames = info.get("ee_frame") or {}
        self.trees: dict[str, UrdfTree | None] = {}
        """Each side's kept tree (None: a description the tree reader refused)."""
        for side in ("master", "slave"):
            ee = ee_frames.get(side)
            drawing, self.drawn[side], tree = arm_drawing(urdfs[side], side, ee)
            self.trees[side] = tree
            reaches.append(tree.reach() if tree is not None else REFERENCE_REACH)
            drawings = (drawing, arm_drawing(urdfs[side], side, ee)[0])  # the ghost's own
            self._add_arm(side, drawings, info)
        self.reach = max(reaches)
        """The longer arm's reach, m: the scale of the scene."""
        self.locked_note = arms_locked_note(self.trees)
        """One line naming the joints locked off the chain (None: none are)."""
        self.labels: dict[str, viser.LabelHandle] = {}
        """The "master" and "slave" labels above the bases."""
        for side in ("master", "slave"):
            self.labels[side] = scene.add_label(
                f"/labels/{side}",
                side,
                position=self.offsets[side] + np.array([0.0, 0.0, LABEL_HEIGHT * self.reach]),
                font_screen_scale=1.4,
            )
            self._roots.append(self.labels[side])
        size = self.reach / REFERENCE_REACH
        zero = np.zeros((1, 2, 3))
        arrow = {
            "shaft_radius": 0.008 * size,
            "head_radius": 0.02 * size,
            "head_length": 0.04 * size,
        }
        self.fh_arrow = scene.add_arrows("/forces/F_h", zero, FH_COLOR, **arrow)
        self.fe_arrow = scene.add_arrows("/forces/F_e", zero, FE_COLOR, **arrow)
        stiffness = float(info.get("handle_stiffness") or REFERENCE_STIFFNESS)
        self.newtons_per_metre = newtons_per_metre if newtons_per_metre > 0 else stiffness
        """The arrows' scale, N per metre of arrow (default: the handle's stiffness)."""
        self.arrow_cap = arrow_cap * self.reach
        """The longest arrow drawn, m."""
        self.arrow_labels = {
            name: scene.add_label(
                f"/forces/{name}_label", name, font_screen_scale=0.9, anchor="bottom-left"
            )
            for name in ("F_h", "F_e")
        }
        """The magnitude labels at the arrows' tips."""
        for node in (self.fh_arrow, self.fe_arrow, *self.arrow_labels.values()):
            node.visible = False
        self._roots += [self.fh_arrow, self.fe_arrow, *self.arrow_labels.values()]
        self.wall: viser.SceneNodeHandle | None = None
        self.set_wall(info.get("wall"))
        self.ee_world = {side: self.offsets[side].copy() for side in ("master", "slave")}
        self.set_ghosts_visible(False)

    def _add_arm(
        self, side: str, drawings: tuple[yourdfpy.URDF, yourdfpy.URDF], info: dict[str, Any]
    ) -> None:
        """The arm of ``side`` at its base, and its ghost at the other base."""
        scene = self.server.scene
        other = "slave" if side == "master" else "master"
        root = f"/{side}"
        self._roots.append(scene.add_frame(root, position=self.offsets[side], show_axes=False))
        self.arms[side] = ViserUrdf(self.server, drawings[0], root_node_name=root)
        # The ghost of `side` is drawn where the other side sees it: at the other base.
        ghost_root = f"/ghost_{side}"
        self._roots.append(
            scene.add_frame(ghost_root, position=self.offsets[other], show_axes=False)
        )
        self.ghosts[side] = ViserUrdf(
            self.server,
            drawings[1],
            root_node_name=ghost_root,
            mesh_color_override=GHOST_RGBA[side],
        )
        self._order[side] = self._joint_order(self.arms[side], info)
        self.posers[side] = ArmPoser(self.arms[side])
        self.posers[f"ghost_{side}"] = ArmPoser(self.ghosts[side])

    def _joint_order(self, arm: ViserUrdf, info: dict[str, Any]) -> np.ndarray:
        """Indices into the state's q (simulation order) for viser's actuated joints."""
        names = list(arm.get_actuated_joint_names())
        if len(names) != self.n:
            raise ValueError(f"URDF has {len(names)} actuated joints, info says n={self.n}")
        given = list(info.get("joint_names") or [])
        if sorted(given) == sorted(names):
            return np.array([given.index(name) for name in names])
        return np.arange(self.n)

    def drawn_points(self, margin: float = 0.12) -> np.ndarray:
        """What the camera must keep in view, world frame, shape (k, 3), m: both bases, every
        joint frame as drawn now, and a box of ``margin`` reaches around each end effector
        (where a moving arm's hand goes next)."""
        points: list[np.ndarray] = []
        for side, arm in self.arms.items():
            frames = {f.name: f for f in arm._joint_frames}
            poses: dict[str, tf.SE3] = {}
            base = self.offsets[side]
            points.append(base)
            points += [base + _frame_pose(name, frames, poses).translation() for name in frames]
            corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T  # (8, 3)
            points += list(self.ee_world[side] + margin * self.reach * corners)
        return np.array(points)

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
            dimensions=(1.1 * self.reach, 1.1 * self.reach, 0.004),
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
        om, os_ = self._order["master"], self._order["slave"]
        with self.server.atomic():
            self.posers["master"].update(qm[om])
            self.posers["slave"].update(qs[os_])
            if self.ghosts["master"].show_visual:
                qm_seen = np.asarray(state.get("qm_delayed", qm), float)
                qs_seen = np.asarray(state.get("qs_delayed", qs), float)
                self.posers["ghost_master"].update(qm_seen[om])
                self.posers["ghost_slave"].update(qs_seen[os_])
            for side, key in (("master", "ee_m"), ("slave", "ee_s")):
                if key in state:
                    self.ee_world[side] = self.offsets[side] + np.asarray(state[key], float)
            self._arrow("F_h", self.fh_arrow, self.ee_world["master"], state.get("fh_cart"))
            self._arrow("F_e", self.fe_arrow, self.ee_world["slave"], state.get("fe_cart"))

    def arrow_vector(self, force: Any) -> tuple[np.ndarray, float, bool] | None:
        """(arrow from the end effector (3,) m, |force| N, capped) for a Cartesian force in N,
        or None if it is too small to draw (under 0.5 % of the reach) or not finite."""
        if force is None:
            return None
        f = np.asarray(force, dtype=float).reshape(3)  # (3,) N
        magnitude = float(np.linalg.norm(f))
        if not np.isfinite(magnitude):
            return None
        length = magnitude / self.newtons_per_metre  # m
        if length < 0.005 * self.reach:
            return None
        capped = length > self.arrow_cap
        return f / magnitude * min(length, self.arrow_cap), magnitude, capped

    def _arrow(self, name: str, handle: viser.ArrowsHandle, start: np.ndarray, force: Any) -> None:
        label = self.arrow_labels[name]
        drawn = self.arrow_vector(force)
        if drawn is None:
            if handle.visible:
                handle.visible = label.visible = False
            return
        vec, magnitude, capped = drawn
        handle.points = np.stack([start, start + vec])[None].astype(np.float32)  # (1, 2, 3)
        text = f"{name} {magnitude:.1f} N" + (" (capped)" if capped else "")
        if label.text != text:
            label.text = text
        label.position = start + vec
        if not handle.visible:
            handle.visible = label.visible = True

    def remove(self) -> None:
        """Remove every node this scene added."""
        for node in self._roots:
            node.remove()
        if self.wall is not None:
            self.wall.remove()
            self.wall = None
