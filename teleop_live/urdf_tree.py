"""A URDF's kinematic tree from its XML, without pinocchio: what loads, what is refused, why.

Shared by the engine (:mod:`teleop_live.robot` feeds pinocchio the cleaned XML) and the
dashboard (which draws the same tree), so both read a description the same way. Rules:

- Kinematic joints are the ``<joint>`` elements that are direct children of ``<robot>``; a
  ``<joint name=.../>`` inside ``<transmission>``, ``<gazebo>`` or ``<ros2_control>`` is a
  reference, not a joint, and those blocks are dropped. Mesh file names are not opened here.
- Joint types: ``revolute`` and ``continuous`` move, ``fixed`` does not. ``prismatic``,
  ``floating`` and ``planar`` (and any other type) are refused naming the joint.
- Axes: any non-zero direction (unit length after normalisation, as urdfdom does).
- ``<mimic joint= multiplier= offset=>``: the joint is driven from its master joint,
  q = multiplier * q_master + offset; it adds no coordinate (pinocchio's mimic joints). Its
  master must be a revolute or continuous joint that is not itself a mimic.
- Several root links: the tree that holds the end effector is kept, the others are dropped. A
  dropped tree with a moving joint is refused like any joint off the chain (next rule).
- The moving, non-mimic joints must all lie on the path from the root to the end effector: a
  single serial chain (fixed branches such as sensor frames are fine; mimic joints may sit
  on a branch). Anything else is refused naming the first joint off the chain.
- End effector: ``ee_frame`` if given (a link name), else the tip of the longest chain: the
  link with the most non-mimic moving joints above it, then the deepest, then the first in
  the file.
- Limits: ``<limit lower upper effort>`` of a revolute joint gives its position range and
  effort limit; a continuous joint, a revolute joint without ``<limit>`` or with
  upper <= lower has no position range; effort <= 0 or missing is no effort limit.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

from teleop_live.errors import RobotModelError

MOVING = ("revolute", "continuous")
KINEMATIC = (*MOVING, "fixed")
#: Top-level blocks that carry no kinematics (their <joint> children are references).
NON_KINEMATIC = ("transmission", "gazebo", "ros2_control")


@dataclass(frozen=True)
class Mimic:
    """q = multiplier * q_joint + offset."""

    joint: str
    """Name of the master joint."""
    multiplier: float = 1.0
    """Gain on the master's coordinate."""
    offset: float = 0.0
    """Offset, rad."""


@dataclass(frozen=True)
class Joint:
    """One kinematic joint of the tree."""

    name: str
    """URDF joint name."""
    type: str
    """revolute, continuous or fixed."""
    parent: str
    """Parent link."""
    child: str
    """Child link."""
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Origin of the joint frame in the parent link frame, m."""
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Rotation of the joint frame (roll, pitch, yaw about fixed x, y, z), rad."""
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    """Unit rotation axis in the joint frame (URDF's default is x)."""
    lower: float = -math.inf
    """Lower position limit, rad (-inf: none)."""
    upper: float = math.inf
    """Upper position limit, rad (inf: none)."""
    effort: float = math.inf
    """Effort limit, N m (inf: none)."""
    mimic: Mimic | None = None
    """Set for a joint driven from another joint."""

    @property
    def moving(self) -> bool:
        return self.type in MOVING

    @property
    def independent(self) -> bool:
        """A coordinate of the arm: moving and not a mimic."""
        return self.moving and self.mimic is None


@dataclass(frozen=True)
class UrdfTree:
    """The kept tree of one URDF: joints by child link, the root, the end effector."""

    name: str
    """The robot's name."""
    source: str
    """How messages name the file (its file name)."""
    root: str
    """Root link (fixed to the world)."""
    ee: str
    """End-effector link."""
    links: tuple[str, ...]
    """Links of the kept tree, in file order."""
    joints: tuple[Joint, ...]
    """Joints of the kept tree, in file order."""
    chain: tuple[str, ...]
    """Independent joints from the root to the end effector, in order: the arm's coordinates."""
    elements: dict[str, ET.Element] = field(repr=False, compare=False, default_factory=dict)
    """The <link> elements of the kept tree, by name."""
    materials: tuple[ET.Element, ...] = field(repr=False, compare=False, default=())
    """Top-level <material> elements."""

    @property
    def n(self) -> int:
        return len(self.chain)

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def parent_joint(self, link: str) -> Joint | None:
        for j in self.joints:
            if j.child == link:
                return j
        return None

    def child_joints(self, link: str) -> list[Joint]:
        return [j for j in self.joints if j.parent == link]

    def path(self, link: str) -> list[Joint]:
        """Joints from the root down to ``link``."""
        out: list[Joint] = []
        j = self.parent_joint(link)
        while j is not None:
            out.append(j)
            j = self.parent_joint(j.parent)
        return out[::-1]

    def reach(self) -> float:
        """Sum of the joint offsets from the root to the end effector, m: an upper bound of
        the distance the end effector can be from the base (the arm's scale)."""
        return float(sum(math.hypot(*j.xyz) for j in self.path(self.ee)))

    def to_xml(
        self,
        *,
        continuous_as_revolute: bool = False,
        link_elements: dict[str, ET.Element] | None = None,
    ) -> str:
        """The kept tree as URDF text: materials, links and joints only.

        ``continuous_as_revolute`` writes continuous joints as revolute joints with limits at
        +-1e6 rad, so pinocchio gives them one coordinate (q) instead of (cos q, sin q).
        ``link_elements`` replaces the <link> elements (and then the materials are left out).
        """
        root = ET.Element("robot", {"name": self.name})
        links = self.elements if link_elements is None else link_elements
        if link_elements is None:
            root.extend(self.materials)
        for name in self.links:
            root.append(links[name])
        for j in self.joints:
            root.append(_joint_element(j, continuous_as_revolute))
        return ET.tostring(root, encoding="unicode")


def _fmt(values: tuple[float, ...]) -> str:
    return " ".join(repr(float(v)) for v in values)


def _joint_element(j: Joint, continuous_as_revolute: bool) -> ET.Element:
    kind = "revolute" if (continuous_as_revolute and j.type == "continuous") else j.type
    e = ET.Element("joint", {"name": j.name, "type": kind})
    ET.SubElement(e, "parent", {"link": j.parent})
    ET.SubElement(e, "child", {"link": j.child})
    ET.SubElement(e, "origin", {"xyz": _fmt(j.xyz), "rpy": _fmt(j.rpy)})
    if j.moving:
        ET.SubElement(e, "axis", {"xyz": _fmt(j.axis)})
        lo, hi = (j.lower, j.upper) if math.isfinite(j.lower) else (-1e6, 1e6)
        effort = j.effort if math.isfinite(j.effort) else 1e6
        ET.SubElement(
            e,
            "limit",
            {"lower": repr(lo), "upper": repr(hi), "effort": repr(effort), "velocity": "1e6"},
        )
        if j.mimic is not None:
            m = j.mimic
            ET.SubElement(
                e,
                "mimic",
                {"joint": m.joint, "multiplier": repr(m.multiplier), "offset": repr(m.offset)},
            )
    return e


Vec3 = tuple[float, float, float]


def _vec3(text: str | None, default: Vec3, what: str) -> Vec3:
    """Three finite numbers from an attribute (``default`` when it is absent)."""
    if text is None:
        return default
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise RobotModelError(f"{what} must be 3 numbers, got '{text}'") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise RobotModelError(f"{what} must be 3 finite numbers, got '{text}'")
    return (values[0], values[1], values[2])


def _number(e: ET.Element, key: str, default: float, what: str) -> float:
    text = e.get(key)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise RobotModelError(f"{what} {key} must be a number, got '{text}'") from None
    if math.isnan(value):
        raise RobotModelError(f"{what} {key} must be a number, got '{text}'")
    return value


def _parse_joint(e: ET.Element, src: str) -> Joint:
    name = e.get("name")
    if not name:
        raise RobotModelError(f"URDF {src}: a <joint> has no name")
    kind = e.get("type")
    if not kind:
        raise RobotModelError(f"URDF {src}: joint '{name}' has no type")
    if kind not in KINEMATIC:
        raise RobotModelError(
            f"URDF {src}: joint '{name}' is {kind}; only revolute and continuous joints "
            "(and fixed ones) are supported"
        )
    links = {}
    for tag in ("parent", "child"):
        sub = e.find(tag)
        link = sub.get("link") if sub is not None else None
        if not link:
            raise RobotModelError(f"URDF {src}: joint '{name}' has no <{tag} link=...>")
        links[tag] = link
    where = f"URDF {src}: joint '{name}'"
    origin = e.find("origin")
    zero: Vec3 = (0.0, 0.0, 0.0)
    xyz = rpy = zero
    if origin is not None:
        xyz = _vec3(origin.get("xyz"), zero, f"{where} origin xyz")
        rpy = _vec3(origin.get("rpy"), zero, f"{where} origin rpy")
    if kind == "fixed":
        return Joint(name, kind, links["parent"], links["child"], xyz, rpy)
    axis_e = e.find("axis")
    axis = _vec3(
        axis_e.get("xyz") if axis_e is not None else None, (1.0, 0.0, 0.0), f"{where} axis"
    )
    norm = math.sqrt(sum(a * a for a in axis))
    if norm < 1e-12:
        raise RobotModelError(f"{where} has a zero axis")
    axis = (axis[0] / norm, axis[1] / norm, axis[2] / norm)
    lower, upper, effort = -math.inf, math.inf, math.inf
    limit = e.find("limit")
    if limit is not None:
        value = _number(limit, "effort", math.inf, f"{where} limit")
        effort = value if value > 0 else math.inf
        if kind == "revolute":
            lo = _number(limit, "lower", 0.0, f"{where} limit")
            hi = _number(limit, "upper", 0.0, f"{where} limit")
            if hi > lo and math.isfinite(lo) and math.isfinite(hi):
                lower, upper = lo, hi
    mimic = None
    m = e.find("mimic")
    if m is not None:
        master = m.get("joint")
        if not master:
            raise RobotModelError(f"{where} has a <mimic> without joint=...")
        mimic = Mimic(
            master,
            _number(m, "multiplier", 1.0, f"{where} mimic"),
            _number(m, "offset", 0.0, f"{where} mimic"),
        )
    return Joint(
        name,
        kind,
        links["parent"],
        links["child"],
        xyz,
        rpy,
        axis,
        lower,
        upper,
        effort,
        mimic,
    )


def parse_urdf(text: str, source: str = "robot.urdf", ee_frame: str | None = None) -> UrdfTree:
    """Parse URDF text into the kept tree; RobotModelError (one line) for what is refused."""
    src = source
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"URDF {src} is not valid XML: {exc}") from None
    if robot.tag != "robot":
        raise RobotModelError(f"URDF {src}: the root element is <{robot.tag}>, not <robot>")
    link_elements: dict[str, ET.Element] = {}
    for e in robot.findall("link"):
        name = e.get("name")
        if not name:
            raise RobotModelError(f"URDF {src}: a <link> has no name")
        if name in link_elements:
            raise RobotModelError(f"URDF {src}: link '{name}' is defined twice")
        link_elements[name] = e
    joints: list[Joint] = []
    for e in robot.findall("joint"):  # direct children only: not <transmission>'s references
        joints.append(_parse_joint(e, src))
    names = [j.name for j in joints]
    for j in joints:
        if names.count(j.name) > 1:
            raise RobotModelError(f"URDF {src}: joint '{j.name}' is defined twice")
        for tag, link in (("parent", j.parent), ("child", j.child)):
            if link not in link_elements:
                raise RobotModelError(
                    f"URDF {src}: joint '{j.name}' names {tag} link '{link}', which does not exist"
                )
    parent_of: dict[str, Joint] = {}
    for j in joints:
        if j.child in parent_of:
            raise RobotModelError(
                f"URDF {src}: link '{j.child}' is the child of two joints, "
                f"'{parent_of[j.child].name}' and '{j.name}'"
            )
        parent_of[j.child] = j
    if not link_elements:
        raise RobotModelError(f"URDF {src} has no <link>")

    def root_of(link: str) -> str:
        seen = {link}
        while link in parent_of:
            link = parent_of[link].parent
            if link in seen:
                raise RobotModelError(f"URDF {src}: the joints form a loop through link '{link}'")
            seen.add(link)
        return link

    roots = {link: root_of(link) for link in link_elements}

    def independent_above(link: str) -> int:
        count = 0
        while link in parent_of:
            j = parent_of[link]
            count += j.independent
            link = j.parent
        return count

    def depth(link: str) -> int:
        d = 0
        while link in parent_of:
            link = parent_of[link].parent
            d += 1
        return d

    if ee_frame:
        if ee_frame not in link_elements:
            raise RobotModelError(f"URDF {src} has no link '{ee_frame}' (robot.ee_frame)")
        ee = ee_frame
    else:
        order = list(link_elements)
        ee = max(order, key=lambda k: (independent_above(k), depth(k), -order.index(k)))
    root = roots[ee]
    kept_links = tuple(k for k in link_elements if roots[k] == root)
    kept = set(kept_links)
    on_chain: list[Joint] = []
    link = ee
    while link in parent_of:
        on_chain.append(parent_of[link])
        link = parent_of[link].parent
    on_chain.reverse()
    chain_names = {j.name for j in on_chain}
    by_name = {j.name: j for j in joints}
    for j in joints:
        if j.independent and j.name not in chain_names:
            where = (
                "is not"
                if roots[j.child] == root
                else f"is in a second tree (root '{roots[j.child]}'), not"
            )
            raise RobotModelError(
                f"URDF {src}: joint '{j.name}' {where} on the chain from '{root}' to the "
                f"end effector '{ee}'; a teleoperated arm must be a single serial chain (set "
                "robot.ee_frame, or make the joint fixed)"
            )
        if j.mimic is not None and j.child in kept:
            master = by_name.get(j.mimic.joint)
            if master is None or not master.independent:
                raise RobotModelError(
                    f"URDF {src}: joint '{j.name}' mimics '{j.mimic.joint}', which is not a "
                    "revolute or continuous joint of the arm"
                )
    chain = tuple(j.name for j in on_chain if j.independent)
    if not chain:
        raise RobotModelError(f"URDF {src} has no revolute or continuous joint")
    return UrdfTree(
        name=robot.get("name", "robot"),
        source=src,
        root=root,
        ee=ee,
        links=kept_links,
        joints=tuple(j for j in joints if j.child in kept),
        chain=chain,
        elements={k: link_elements[k] for k in kept_links},
        materials=tuple(robot.findall("material")),
    )
