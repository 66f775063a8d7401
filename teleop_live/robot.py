"""Manipulator dynamics from a URDF through pinocchio: M, C, G, forward dynamics, kinematics.

A :class:`RobotModel` wraps one pinocchio model. The simulation holds two per arm: the
*nominal* one the controller knows (M_o, C_o, G_o) and the *actual* one the plant is
integrated with, built from the same URDF with per-link mass, inertia and length scales
(:class:`ModelPerturbation`). Friction and the bounded disturbance B(q') of (1) are not part
of the rigid-body model: see :mod:`teleop_live.plant`.

Any fixed-base URDF whose movable joints are revolute or continuous loads (continuous joints
are simulated as unbounded revolute joints with one coordinate). Other joint types raise
:class:`~teleop_live.errors.RobotModelError` naming the joint.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from teleop_live.errors import RobotModelError

_SUPPORTED = {"revolute", "continuous", "fixed"}
_EE_NAMES = ("ee", "ee_link", "end_effector", "tool0", "tool", "tip")


@dataclass(frozen=True)
class ModelPerturbation:
    """How the actual plant differs from the nominal URDF (the uncertainty P_i of (2)).

    Scales are per movable link in joint order; a single value applies to every link.
    """

    mass_scale: tuple[float, ...] = (1.0,)
    """Link mass multiplier (1 = nominal)."""
    inertia_scale: tuple[float, ...] = (1.0,)
    """Rotational inertia about the link's centre of mass, multiplier."""
    length_scale: tuple[float, ...] = (1.0,)
    """Multiplier of each joint's offset from its parent joint and of the link's CoM offset."""

    def per_link(self, name: str, n: int) -> np.ndarray:
        values = np.asarray(getattr(self, name), dtype=float)
        if values.size == 1:
            return np.full(n, float(values[0]))
        if values.size != n:
            raise RobotModelError(f"{name} has {values.size} entries, the arm has {n} joints")
        return values


def _prepare_urdf(path: Path) -> str:
    """The URDF text with continuous joints turned into unbounded revolute joints.

    Raises RobotModelError for a missing file, unparsable XML or an unsupported joint type.
    """
    if not path.is_file():
        raise RobotModelError(f"URDF not found: {path}")
    text = path.read_text(encoding="utf-8")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"URDF {path} is not valid XML: {exc}") from None
    if root.tag != "robot":
        raise RobotModelError(f"URDF {path}: the root element is <{root.tag}>, not <robot>")
    for joint in root.iter("joint"):
        kind = joint.get("type", "")
        name = joint.get("name", "?")
        if kind not in _SUPPORTED:
            raise RobotModelError(
                f"URDF {path.name}: joint '{name}' is {kind}; only revolute and continuous "
                "joints (and fixed ones) are supported"
            )
        if kind == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit")
            limit.set("lower", str(-1e6))
            limit.set("upper", str(1e6))
            limit.set("effort", limit.get("effort", "1e6"))
            limit.set("velocity", limit.get("velocity", "1e6"))
    return ET.tostring(root, encoding="unicode")


@dataclass
class RobotModel:
    """One arm's rigid-body dynamics. Not thread safe: it owns a pinocchio Data."""

    urdf: Path
    model: pin.Model
    ee_frame: str
    data: pin.Data = field(init=False, repr=False)
    ee_frame_id: int = field(init=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self.ee_frame_id = self.model.getFrameId(self.ee_frame)
        # pinocchio 3+ returns the whole symmetric M from crba; older ones the upper triangle.
        q = np.linspace(0.3, 0.9, self.model.nq)
        M = pin.crba(self.model, self.data, q)
        self._crba_full = bool(np.allclose(M, M.T))

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        perturbation: ModelPerturbation | None = None,
        ee_frame: str | None = None,
        gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    ) -> RobotModel:
        """Load ``urdf`` (fixed base), optionally perturbed into the 'actual' plant."""
        path = Path(urdf)
        xml = _prepare_urdf(path)
        try:
            model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as exc:
            msg = re.sub(r"\s+", " ", str(exc)).strip()
            raise RobotModelError(f"URDF {path.name} cannot be loaded: {msg}") from None
        if model.nv == 0:
            raise RobotModelError(f"URDF {path.name} has no revolute or continuous joint")
        if model.nq != model.nv:
            raise RobotModelError(f"URDF {path.name}: unsupported joint parameterisation")
        model.gravity.linear = np.asarray(gravity, dtype=float)
        if perturbation is not None:
            _perturb(model, perturbation)
        robot = cls(path, model, _pick_ee_frame(model, ee_frame, path))
        q = np.linspace(0.3, 0.9, model.nq)
        if np.linalg.eigvalsh(robot.mass_matrix(q)).min() <= 1e-12:
            raise RobotModelError(
                f"URDF {path.name}: the inertia matrix is singular (a moving link without "
                "<inertial> mass or inertia?)"
            )
        return robot

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        return [str(name) for name in self.model.names[1:]]

    @property
    def lower_limits(self) -> np.ndarray:
        return np.asarray(self.model.lowerPositionLimit, dtype=float).copy()

    @property
    def upper_limits(self) -> np.ndarray:
        return np.asarray(self.model.upperPositionLimit, dtype=float).copy()

    # --- dynamics (1): M(q) q'' + C(q, q') q' + G(q) = tau --------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), (n, n), symmetric positive definite."""
        M = pin.crba(self.model, self.data, q)
        if self._crba_full:
            return M.copy()
        upper = np.triu(M)
        return upper + np.triu(upper, 1).T

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q'), (n, n), the Christoffel-symbol form (so M' - 2C is skew-symmetric)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, dq).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q), (n,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def nonlinear_effects(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q') q' + G(q), (n,), in one recursive Newton-Euler pass."""
        return pin.nonLinearEffects(self.model, self.data, q, dq).copy()

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q'' = M^-1 (tau - C q' - G), (n,), by the articulated-body algorithm."""
        return pin.aba(self.model, self.data, q, dq, tau).copy()

    # --- kinematics ------------------------------------------------------------------------
    def frame_positions(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World position of every body frame, for drawing."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return {
            str(f.name): self.data.oMf[i].translation.copy()
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY
        }

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector position in the base (world) frame, (3,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_frame_id].translation.copy()

    def ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian of the end-effector position in world axes, (3, n)."""
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        return J[:3, :].copy()


def _pick_ee_frame(model: pin.Model, requested: str | None, path: Path) -> str:
    names = [str(f.name) for f in model.frames]
    if requested is not None:
        if requested not in names:
            raise RobotModelError(f"URDF {path.name} has no frame '{requested}'")
        return requested
    for candidate in _EE_NAMES:
        if candidate in names:
            return candidate
    bodies = [str(f.name) for f in model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1]


def _perturb(model: pin.Model, p: ModelPerturbation) -> None:
    """Scale masses, inertias and lengths in place (joint order = pinocchio joint index)."""
    n = model.njoints - 1
    mass = p.per_link("mass_scale", n)
    inertia = p.per_link("inertia_scale", n)
    length = p.per_link("length_scale", n)
    for j in range(1, model.njoints):
        old = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            old.mass * mass[j - 1], old.lever * length[j - 1], old.inertia * inertia[j - 1]
        )
    # A link's length is the offset of the next joint: scale the child's placement.
    for j in range(2, model.njoints):
        parent = model.parents[j]
        placement = model.jointPlacements[j]
        model.jointPlacements[j] = pin.SE3(
            placement.rotation, placement.translation * length[parent - 1]
        )
    for i in range(len(model.frames)):
        frame = model.frames[i]
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
            # Frames fixed to a link (the end effector) move with its length.
            frame.placement = pin.SE3(
                frame.placement.rotation,
                frame.placement.translation * length[frame.parentJoint - 1],
            )
            model.frames[i] = frame
