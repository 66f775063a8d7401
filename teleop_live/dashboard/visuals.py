"""How the dashboard draws an arm: its own meshes when they resolve, else a primitive model.

- :func:`mesh_filenames` / :func:`resolve_mesh`: a visual mesh resolves when its file exists:
  an absolute path or ``file://`` URL as is; ``package://pkg/rest`` under any directory of
  ``ROS_PACKAGE_PATH`` (``dir/pkg/rest``) or ``AMENT_PREFIX_PATH`` (``dir/share/pkg/rest``);
  a relative path under the given search directories (the working directory by default).
- :func:`primitive_urdf`: the same kinematic tree with every visual replaced by primitives
  drawn from the kinematics alone: each link a capsule (a cylinder with spheres at its ends)
  from its joint to each child joint (an offset along the link's own joint axis and the rest
  are drawn as two straight pieces), or towards twice its centre of mass if it has no child;
  each moving joint a disc on its axis; a flat base under the root; a sphere at the end
  effector. Sizes follow the arm's reach, links taper along the chain.

Pure: XML in, XML out (viser draws the result through yourdfpy like any URDF).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from teleop_live.spec.urdf_tree import UrdfTree, matrix_rpy, rpy_matrix

__all__ = [  # rpy_matrix and matrix_rpy are urdf_tree's, re-exported
    "link_segments", "matrix_rpy", "mesh_filenames", "package_dirs", "primitive_urdf",
    "resolve_mesh", "resolved_meshes", "rotation_to", "rpy_matrix",
]  # fmt: skip

#: Link radius at the base as a fraction of the reach; the tip link is TAPER times thinner.
RADIUS_PER_REACH = 0.035
TAPER = 0.45
JOINT_RGBA = (0.16, 0.16, 0.18, 1.0)
BASE_RGBA = (0.42, 0.42, 0.45, 1.0)
EE_RGBA = (0.95, 0.95, 0.95, 1.0)


def mesh_filenames(tree: UrdfTree) -> list[str]:
    """File names of every visual mesh of the kept tree."""
    out = []
    for link in tree.elements.values():
        for mesh in link.findall("visual/geometry/mesh"):
            out.append(mesh.get("filename", ""))
    return out


def package_dirs() -> list[Path]:
    """Where package:// URLs may resolve: ROS_PACKAGE_PATH entries, AMENT_PREFIX_PATH/share."""
    dirs = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    dirs += [
        Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p
    ]
    return dirs


def resolve_mesh(
    filename: str, search: Iterable[Path] = (), packages: Iterable[Path] = ()
) -> Path | None:
    """The existing file a mesh URL names, or None."""
    if not filename:
        return None
    if filename.startswith("package://"):
        rest = filename.removeprefix("package://")
        candidates = [Path(d) / rest for d in packages]
    elif filename.startswith("file://"):
        candidates = [Path(filename.removeprefix("file://"))]
    elif Path(filename).is_absolute():
        candidates = [Path(filename)]
    else:
        candidates = [Path(d) / filename for d in search]
    for c in candidates:
        if c.is_file():
            return c
    return None


def resolved_meshes(
    tree: UrdfTree, search: Iterable[Path] | None = None, packages: Iterable[Path] | None = None
) -> dict[str, Path] | None:
    """Every visual mesh's file, or None if the tree has no visual at all or one does not
    resolve (then the arm is drawn from primitives). Primitive visuals need no file."""
    if not any(link.find("visual") is not None for link in tree.elements.values()):
        return None
    search = [Path.cwd()] if search is None else list(search)
    packages = package_dirs() if packages is None else list(packages)
    out: dict[str, Path] = {}
    for name in mesh_filenames(tree):
        path = resolve_mesh(name, search, packages)
        if path is None:
            return None
        out[name] = path
    return out


# --- primitive model ---------------------------------------------------------------------
def rotation_to(v: np.ndarray) -> np.ndarray:
    """A rotation matrix taking the z axis onto the direction of v (3,)."""
    z = v / np.linalg.norm(v)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _fmt(values: Iterable[float]) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _visual(
    parent: ET.Element,
    kind: str,
    size: dict[str, float],
    xyz: np.ndarray,
    R: np.ndarray,
    material: str,
) -> None:
    visual = ET.SubElement(parent, "visual")
    ET.SubElement(visual, "origin", {"xyz": _fmt(xyz), "rpy": _fmt(matrix_rpy(R))})
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, kind, {k: f"{v:.10g}" for k, v in size.items()})
    ET.SubElement(visual, "material", {"name": material})


def _capsule(link: ET.Element, a: np.ndarray, b: np.ndarray, radius: float, material: str) -> None:
    length = float(np.linalg.norm(b - a))
    _visual(
        link,
        "cylinder",
        {"radius": radius, "length": length},
        (a + b) / 2,
        rotation_to(b - a),
        material,
    )
    _visual(link, "sphere", {"radius": radius}, b, np.eye(3), material)


def _com(link: ET.Element) -> np.ndarray:
    origin = link.find("inertial/origin")
    if origin is None or origin.get("xyz") is None:
        return np.zeros(3)
    return np.array([float(v) for v in str(origin.get("xyz")).split()])


def link_segments(tree: UrdfTree, link: str, eps: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Straight pieces (start, end) in the link's frame that draw ``link``."""
    targets = [np.array(j.xyz) for j in tree.child_joints(link) if math.hypot(*j.xyz) > eps]
    if not targets:
        com = _com(tree.elements[link])
        if np.linalg.norm(com) > eps:
            targets = [2.0 * com]
    parent = tree.parent_joint(link)
    axis = np.array(parent.axis) if parent is not None and parent.moving else None
    out = []
    origin = np.zeros(3)
    for p in targets:
        if axis is not None:
            along = float(p @ axis) * axis
            across = p - along
            if min(np.linalg.norm(along), np.linalg.norm(across)) > 0.1 * np.linalg.norm(p):
                out += [(origin, along), (along, p)]
                continue
        out.append((origin, p))
    return out


def primitive_urdf(tree: UrdfTree, rgba: tuple[float, float, float, float]) -> str:
    """URDF text of ``tree`` with every visual replaced by a primitive model in colour ``rgba``."""
    reach = max(tree.reach(), 1e-3)
    r0 = RADIUS_PER_REACH * reach
    eps = 0.05 * r0
    depth = {link: sum(j.independent for j in tree.path(link)) for link in tree.links}
    n = max(tree.n, 1)
    materials = {"tl_link": rgba, "tl_joint": JOINT_RGBA, "tl_base": BASE_RGBA, "tl_ee": EE_RGBA}
    links: dict[str, ET.Element] = {}
    for name in tree.links:
        link = ET.Element("link", {"name": name})
        radius = r0 * (1.0 - (1.0 - TAPER) * min(depth[name], n) / n)
        for a, b in link_segments(tree, name, eps):
            if np.linalg.norm(b - a) > eps:
                _capsule(link, a, b, radius, "tl_link")
        for j in tree.child_joints(name):
            if j.moving:
                R = rpy_matrix(j.rpy) @ rotation_to(np.array(j.axis))
                disc = {"radius": 1.45 * radius, "length": 1.7 * radius}
                _visual(link, "cylinder", disc, np.array(j.xyz), R, "tl_joint")
        if name == tree.root:
            base = {"radius": 2.4 * r0, "length": 0.5 * r0}
            _visual(link, "cylinder", base, np.array([0.0, 0.0, -0.25 * r0]), np.eye(3), "tl_base")
        if name == tree.ee:
            _visual(link, "sphere", {"radius": 0.9 * r0}, np.zeros(3), np.eye(3), "tl_ee")
        links[name] = link
    robot = ET.fromstring(tree.to_xml(link_elements=links))
    for k, (name, color) in enumerate(materials.items()):
        material = ET.Element("material", {"name": name})
        ET.SubElement(material, "color", {"rgba": _fmt(color)})
        robot.insert(k, material)
    return ET.tostring(robot, encoding="unicode")
