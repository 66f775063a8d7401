"""A URDF's kinematic tree from its XML, without pinocchio: what loads, what is refused, why.

Shared by the engine (:mod:`teleop_live.spec.robot` feeds pinocchio the cleaned XML) and the
dashboard (which draws the same tree), so both read a description the same way. Rules:

- Kinematic joints are the ``<joint>`` elements that are direct children of ``<robot>``; a
  ``<joint name=.../>`` inside ``<transmission>``, ``<gazebo>`` or ``<ros2_control>`` is a
  reference, not a joint, and those blocks are dropped. Mesh file names are not opened here.
- Joint types: ``revolute``, ``continuous``, ``prismatic``, ``floating``, ``planar`` and
  ``fixed``; any other type is refused naming the joint. Only revolute and continuous joints
  may be coordinates of the arm (next rules).
- Axes: any non-zero direction (unit length after normalisation, as urdfdom does).
- End effector: ``ee_frame`` if given (a link name), else the tip of the longest chain: the
  link with the most non-mimic revolute and continuous joints above it, then the fewest
  other non-mimic moving joints (so a gripper's prismatic fingers are not picked), then the
  deepest, then the first in the file.
- The chain is the path from the root to the end effector. Its non-mimic revolute and
  continuous joints are the arm's coordinates; a non-mimic prismatic, floating or planar
  joint on it is refused naming the joint.
- Locked joints: every other non-mimic moving joint of the kept tree (off the chain: a
  gripper's fingers, a second branch) is locked at its neutral value: 0, clipped into its
  ``[lower, upper]`` range when 0 lies outside it (a floating or planar joint: at its
  origin). A locked joint becomes a fixed joint whose origin includes its motion at that
  value (its origin, then the rotation about its axis, or the translation along it), so the
  tree pinocchio and yourdfpy are given has only the chain's joints. This is what
  pinocchio's ``buildReducedModel`` does to the full model, done once here on the XML so
  that the dashboard (which draws with yourdfpy, not pinocchio) and ``/tf`` get the same
  locked tree as the dynamics, from one rule. :attr:`UrdfTree.locked` names them.
- ``<mimic joint= multiplier= offset=>``: the joint is driven from its master joint,
  q = multiplier * q_master + offset; it adds no coordinate (pinocchio's mimic joints). Its
  master must be a moving joint of the kept tree that is not itself a mimic. A mimic of a
  locked joint is locked with it (at multiplier * value + offset, its own limits not
  applied); a mimic of a chain joint must be revolute or continuous and may sit on a branch.
- Several root links: the tree that holds the end effector is kept, the others are dropped
  with their joints, moving or not.
- Limits: ``<limit lower upper effort>`` of a revolute or prismatic joint gives its position
  range and effort limit; a continuous joint, a revolute joint without ``<limit>`` or with
  upper <= lower has no position range; effort <= 0 or missing is no effort limit.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from teleop_live.core.errors import RobotModelError

#: Joint types that may be coordinates of the arm (on the chain).
MOVING = ("revolute", "continuous")
#: Moving joint types that are only ever locked (refused on the chain).
LOCK_ONLY = ("prismatic", "floating", "planar")
KINEMATIC = (*MOVING, *LOCK_ONLY, "fixed")
#: Top-level blocks that carry no kinematics (their <joint> children are references).
NON_KINEMATIC = ("transmission", "gazebo", "ros2_control")
#: The unit of a locked joint's value, by its type.
UNITS = {"revolute": "rad", "continuous": "rad", "prismatic": "m"}


@dataclass(frozen=True)
class Mimic:
    """q = multiplier * q_joint + offset."""

    joint: str
    """Name of the master joint."""
    multiplier: float = 1.0
    """Gain on the master's coordinate."""
    offset: float = 0.0
    """Offset, rad (m for a prismatic joint)."""


@dataclass(frozen=True)
class Joint:
    """One kinematic joint of the tree."""

    name: str
    """URDF joint name."""
    type: str
    """As parsed, one of :data:`KINEMATIC`; in a :class:`UrdfTree` only revolute, continuous
    or fixed (a locked joint is fixed there)."""
    parent: str
    """Parent link."""
    child: str
    """Child link."""
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Origin of the joint frame in the parent link frame, m."""
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Rotation of the joint frame (roll, pitch, yaw about fixed x, y, z), rad."""
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    """Unit axis (of rotation, or of translation for a prismatic joint) in the joint frame
    (URDF's default is x)."""
    lower: float = -math.inf
    """Lower position limit, rad or m (-inf: none)."""
    upper: float = math.inf
    """Upper position limit, rad or m (inf: none)."""
    effort: float = math.inf
    """Effort limit, N m or N (inf: none)."""
    mimic: Mimic | None = None
    """Set for a joint driven from another joint."""

    @property
    def moving(self) -> bool:
        """Revolute or continuous: a joint that turns (in a kept tree, the only moving ones)."""
        return self.type in MOVING

    @property
    def independent(self) -> bool:
        """A coordinate of the arm: moving and not a mimic."""
        return self.moving and self.mimic is None


@dataclass(frozen=True)
class LockedJoint:
    """A joint off the chain, locked at its neutral value (a fixed joint in the tree)."""

    name: str
    """URDF joint name."""
    type: str
    """Its type in the URDF (revolute, continuous, prismatic, floating or planar)."""
    value: float
    """The value it is locked at, rad or m (0 for a floating or planar joint: its origin)."""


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
    """Joints of the kept tree, in file order (locked joints as fixed ones)."""
    chain: tuple[str, ...]
    """Independent joints from the root to the end effector, in order: the arm's coordinates."""
    locked: tuple[LockedJoint, ...] = ()
    """The joints off the chain locked at their neutral value, in file order."""
    elements: dict[str, ET.Element] = field(repr=False, compare=False, default_factory=dict)
    """The <link> elements of the kept tree, by name."""
    materials: tuple[ET.Element, ...] = field(repr=False, compare=False, default=())
    """Top-level <material> elements."""

    @property
    def n(self) -> int:
        return len(self.chain)

    @property
    def locked_note(self) -> str | None:
        """One line naming the locked joints and their values (None: nothing is locked)."""
        return locked_note(self.locked)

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


def locked_note(locked: Iterable[LockedJoint]) -> str | None:
    """``"locked off the chain at their neutral value: finger1 = 0 m, ..."``, or None if
    ``locked`` is empty."""
    parts = [
        f"{j.name} = {j.value:g} {UNITS[j.type]}" if j.type in UNITS else f"{j.name} at its origin"
        for j in locked
    ]
    if not parts:
        return None
    return "locked off the chain at their neutral value: " + ", ".join(parts)


# --- rotations (URDF conventions) ----------------------------------------------------------
def rpy_matrix(rpy: Iterable[float]) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll), (3, 3)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix` (pitch in [-pi/2, pi/2]); the pitch from atan2, which
    keeps full precision near +-pi/2 (an asin would lose half the digits there)."""
    cos_pitch = math.hypot(float(R[0, 0]), float(R[1, 0]))
    pitch = math.atan2(-float(R[2, 0]), cos_pitch)
    if cos_pitch > 1e-9:
        roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
        yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    else:  # gimbal lock: put it all in yaw
        roll = 0.0
        yaw = math.atan2(-float(R[0, 1]), float(R[1, 1]))
    return roll, pitch, yaw


def axis_rotation(axis: Iterable[float], angle: float) -> np.ndarray:
    """The rotation by ``angle`` (rad) about the unit ``axis`` (Rodrigues), (3, 3)."""
    x, y, z = (float(a) for a in axis)
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def neutral_value(j: Joint) -> float:
    """Where a joint off the chain is locked: 0, clipped into its [lower, upper] range (a
    range that excludes 0 gives its nearer bound)."""
    return min(max(0.0, j.lower), j.upper)


def lock_joint(j: Joint, value: float) -> Joint:
    """``j`` as a fixed joint whose origin includes its motion at ``value``: T_parent_child =
    origin @ R(axis, value) (revolute, continuous) or origin @ Trans(axis value) (prismatic);
    a floating or planar joint (and any value 0) keeps its origin."""
    xyz, rpy = j.xyz, j.rpy
    if value != 0.0 and j.type in MOVING:
        rpy = matrix_rpy(rpy_matrix(j.rpy) @ axis_rotation(j.axis, value))
    elif value != 0.0 and j.type == "prismatic":
        shift = rpy_matrix(j.rpy) @ (value * np.asarray(j.axis))
        xyz = (j.xyz[0] + float(shift[0]), j.xyz[1] + float(shift[1]), j.xyz[2] + float(shift[2]))
    return Joint(j.name, "fixed", j.parent, j.child, xyz, rpy)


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


#: How a joint that may not be on the chain is refused there (with its name and type before).
ON_CHAIN_ONLY = "only revolute and continuous joints (and fixed ones) are supported"


def _parse_joint(e: ET.Element, src: str) -> Joint:
    name = e.get("name")
    if not name:
        raise RobotModelError(f"URDF {src}: a <joint> has no name")
    kind = e.get("type")
    if not kind:
        raise RobotModelError(f"URDF {src}: joint '{name}' has no type")
    if kind not in KINEMATIC:
        raise RobotModelError(
            f"URDF {src}: joint '{name}' is {kind}, not a URDF joint type ({', '.join(KINEMATIC)})"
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
    if kind in ("fixed", "floating"):  # a floating joint is only ever locked at its origin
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
        if kind in ("revolute", "prismatic"):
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


def _locked_values(
    joints: list[Joint], chain: set[str], by_name: dict[str, Joint], src: str
) -> dict[str, float]:
    """The value each locked joint of the kept tree (``joints``) is locked at, by name: a
    non-mimic moving joint off the ``chain`` at its neutral value, a mimic of a locked joint
    at multiplier * value + offset. Refuses a mimic whose master is not a moving joint of the
    kept tree, or a prismatic (floating, planar) mimic of a chain joint."""
    kept = {j.name for j in joints}
    values = {
        j.name: neutral_value(j)
        for j in joints
        if j.type != "fixed" and j.mimic is None and j.name not in chain
    }
    for j in joints:
        if j.type == "fixed" or j.mimic is None:
            continue
        master = by_name.get(j.mimic.joint)
        if (
            master is None
            or master.name not in kept
            or master.type == "fixed"
            or master.mimic is not None
        ):
            raise RobotModelError(
                f"URDF {src}: joint '{j.name}' mimics '{j.mimic.joint}', which is not a "
                "revolute or continuous joint of the arm"
            )
        if master.name in values:
            values[j.name] = j.mimic.multiplier * values[master.name] + j.mimic.offset
        elif j.type not in MOVING:
            raise RobotModelError(
                f"URDF {src}: joint '{j.name}' is {j.type} and mimics '{master.name}' of the "
                "chain; a joint driven from the arm must be revolute or continuous"
            )
    return values


def _parse_robot(text: str, src: str) -> ET.Element:
    """The ``<robot>`` element of URDF text (refused: not XML, another root element)."""
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"URDF {src} is not valid XML: {exc}") from None
    if robot.tag != "robot":
        raise RobotModelError(f"URDF {src}: the root element is <{robot.tag}>, not <robot>")
    return robot


def _parse_links(robot: ET.Element, src: str) -> dict[str, ET.Element]:
    """The ``<link>`` elements by name, in file order (refused: no name, a name twice)."""
    link_elements: dict[str, ET.Element] = {}
    for e in robot.findall("link"):
        name = e.get("name")
        if not name:
            raise RobotModelError(f"URDF {src}: a <link> has no name")
        if name in link_elements:
            raise RobotModelError(f"URDF {src}: link '{name}' is defined twice")
        link_elements[name] = e
    return link_elements


def _check_joints(joints: list[Joint], link_elements: dict[str, ET.Element], src: str) -> None:
    """Refuse a joint name defined twice, or a joint naming a link that does not exist."""
    names = [j.name for j in joints]
    for j in joints:
        if names.count(j.name) > 1:
            raise RobotModelError(f"URDF {src}: joint '{j.name}' is defined twice")
        for tag, link in (("parent", j.parent), ("child", j.child)):
            if link not in link_elements:
                raise RobotModelError(
                    f"URDF {src}: joint '{j.name}' names {tag} link '{link}', which does not exist"
                )


def _parent_joints(joints: list[Joint], src: str) -> dict[str, Joint]:
    """Each child link's joint (refused: a link that is the child of two joints)."""
    parent_of: dict[str, Joint] = {}
    for j in joints:
        if j.child in parent_of:
            raise RobotModelError(
                f"URDF {src}: link '{j.child}' is the child of two joints, "
                f"'{parent_of[j.child].name}' and '{j.name}'"
            )
        parent_of[j.child] = j
    return parent_of


def _roots(links: Iterable[str], parent_of: dict[str, Joint], src: str) -> dict[str, str]:
    """Each link's root link (refused: joints that form a loop)."""

    def root_of(link: str) -> str:
        seen = {link}
        while link in parent_of:
            link = parent_of[link].parent
            if link in seen:
                raise RobotModelError(f"URDF {src}: the joints form a loop through link '{link}'")
            seen.add(link)
        return link

    return {link: root_of(link) for link in links}


def _above(link: str, parent_of: dict[str, Joint]) -> list[Joint]:
    """The joints above ``link``, from its own joint up to the root."""
    out = []
    while link in parent_of:
        out.append(parent_of[link])
        link = parent_of[link].parent
    return out


def _end_effector(
    link_elements: dict[str, ET.Element],
    parent_of: dict[str, Joint],
    ee_frame: str | None,
    src: str,
) -> str:
    """``ee_frame`` (refused if no such link), else the tip of the longest chain (module rules)."""
    if ee_frame:
        if ee_frame not in link_elements:
            raise RobotModelError(f"URDF {src} has no link '{ee_frame}' (robot.ee_frame)")
        return ee_frame
    order = list(link_elements)

    def ee_key(link: str) -> tuple[int, int, int, int]:
        path = _above(link, parent_of)
        turning = sum(j.independent for j in path)
        other = sum(j.type in LOCK_ONLY and j.mimic is None for j in path)
        return (turning, -other, len(path), -order.index(link))

    return max(order, key=ee_key)


def _check_chain(on_chain: list[Joint], root: str, ee: str, src: str) -> None:
    """Refuse a non-mimic prismatic, floating or planar joint on the chain."""
    for j in on_chain:
        if j.type in LOCK_ONLY and j.mimic is None:
            raise RobotModelError(
                f"URDF {src}: joint '{j.name}' is {j.type}; {ON_CHAIN_ONLY} on the chain from "
                f"'{root}' to the end effector '{ee}' (joints off it are locked)"
            )


def parse_urdf(text: str, source: str = "robot.urdf", ee_frame: str | None = None) -> UrdfTree:
    """Parse URDF text into the kept tree; RobotModelError (one line) for what is refused."""
    src = source
    robot = _parse_robot(text, src)
    link_elements = _parse_links(robot, src)
    # direct children only: not <transmission>'s references
    joints = [_parse_joint(e, src) for e in robot.findall("joint")]
    _check_joints(joints, link_elements, src)
    parent_of = _parent_joints(joints, src)
    if not link_elements:
        raise RobotModelError(f"URDF {src} has no <link>")
    roots = _roots(link_elements, parent_of, src)
    ee = _end_effector(link_elements, parent_of, ee_frame, src)
    root = roots[ee]
    kept_links = tuple(k for k in link_elements if roots[k] == root)
    kept = set(kept_links)
    on_chain = _above(ee, parent_of)[::-1]
    _check_chain(on_chain, root, ee, src)
    kept_joints = [j for j in joints if j.child in kept]
    values = _locked_values(
        kept_joints, {j.name for j in on_chain}, {j.name: j for j in joints}, src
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
        joints=tuple(lock_joint(j, values[j.name]) if j.name in values else j for j in kept_joints),
        chain=chain,
        locked=tuple(
            LockedJoint(j.name, j.type, values[j.name]) for j in kept_joints if j.name in values
        ),
        elements={k: link_elements[k] for k in kept_links},
        materials=tuple(robot.findall("material")),
    )
