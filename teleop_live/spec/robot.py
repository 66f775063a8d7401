"""Manipulator dynamics from a URDF through pinocchio: M, C, G, forward dynamics, kinematics.

A :class:`RobotModel` wraps one pinocchio model. The simulation holds two per arm: the
*nominal* one the controller knows (M_o, C_o, G_o) and the *actual* one the plant is
integrated with, built from the same URDF with per-link mass, inertia and length scales
(:class:`ModelPerturbation`). Friction, the bounded disturbance B(q') of (1) and the joint
stops are not part of the rigid-body model: see :mod:`teleop_live.spec.plant`.

The URDF is read by :func:`teleop_live.spec.urdf_tree.parse_urdf` (which joints count, what is
refused, which link is the end effector; see there) and pinocchio is given the cleaned tree.
Continuous joints are simulated as unbounded revolute joints with one coordinate; mimic joints
are pinocchio mimic joints (driven from their master, no coordinate of their own); joints off
the chain to the end effector (a gripper's fingers) arrive locked at their neutral value, as
fixed joints, so the model has only the chain's joints (:attr:`RobotModel.locked_joints`,
:attr:`RobotModel.locked_note`). An optional
``armature`` (reflected rotor inertia, kg m^2 per joint) is added to the diagonal of M.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from teleop_live.core.errors import RobotModelError
from teleop_live.spec.urdf_tree import UrdfTree, parse_urdf


@dataclass(frozen=True)
class ModelPerturbation:
    """How the actual plant differs from the nominal URDF (the uncertainty P_i of (2)).

    Scales are per movable link in joint order; a single value applies to every link. The
    link of a mimic joint takes the scale of its master joint.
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


def load_tree(path: Path, ee_frame: str | None = None) -> UrdfTree:
    """The kept kinematic tree of the URDF at ``path`` (RobotModelError if refused)."""
    if not path.is_file():
        raise RobotModelError(f"URDF not found: {path}")
    return parse_urdf(path.read_text(encoding="utf-8"), path.name, ee_frame)


@dataclass
class RobotModel:
    """One arm's rigid-body dynamics. Not thread safe: it owns a pinocchio Data."""

    urdf: Path
    model: pin.Model
    ee_frame: str
    tree: UrdfTree | None = None
    """The kinematic tree the model was built from (None for a model built by hand)."""
    data: pin.Data = field(init=False, repr=False)
    ee_frame_id: int = field(init=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self.ee_frame_id = self.model.getFrameId(self.ee_frame, pin.FrameType.BODY)
        if self.ee_frame_id >= len(self.model.frames):
            self.ee_frame_id = self.model.getFrameId(self.ee_frame)
        # Independent joints (pinocchio index) in coordinate order; mimic joints have none.
        self._coord_joints = [
            j for j in range(1, self.model.njoints) if not _is_mimic(self.model, j)
        ]
        self._has_mimic = len(self._coord_joints) != self.model.njoints - 1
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
        gravity: tuple[float, ...] = (0.0, 0.0, -9.81),
        armature: tuple[float, ...] | np.ndarray = (0.0,),
    ) -> RobotModel:
        """Load ``urdf`` (fixed base), optionally perturbed into the 'actual' plant.

        ``ee_frame`` names the end-effector link (default: the tip of the longest chain);
        ``armature`` is the reflected rotor inertia per joint (one value: every joint), kg m^2.
        """
        path = Path(urdf)
        tree = load_tree(path, ee_frame)
        xml = tree.to_xml(continuous_as_revolute=True)
        mimic = any(j.mimic is not None for j in tree.joints)
        try:
            model = pin.buildModelFromXML(xml, mimic)
        except (RuntimeError, ValueError) as exc:
            msg = re.sub(r"\s+", " ", str(exc)).strip()
            raise RobotModelError(f"URDF {path.name} cannot be loaded: {msg}") from None
        if model.nq != model.nv:
            raise RobotModelError(f"URDF {path.name}: unsupported joint parameterisation")
        model.gravity.linear = np.asarray(gravity, dtype=float)
        arm = np.asarray(armature, dtype=float).ravel()
        if arm.size not in (1, model.nv) or not np.all(np.isfinite(arm)) or np.any(arm < 0):
            raise RobotModelError(
                f"robot.armature must be one value or {model.nv} values >= 0, got {arm.tolist()}"
            )
        model.armature = np.broadcast_to(arm, (model.nv,)).copy()
        if perturbation is not None:
            _perturb(model, perturbation)
        robot = cls(path, model, tree.ee, tree)
        if robot.joint_names != list(tree.chain):
            raise RobotModelError(
                f"URDF {path.name}: pinocchio ordered the joints {robot.joint_names}, "
                f"the chain is {list(tree.chain)}"
            )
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
    def locked_joints(self) -> tuple[tuple[str, float], ...]:
        """The joints off the chain locked at their neutral value: (name, value rad or m)."""
        if self.tree is None:
            return ()
        return tuple((j.name, j.value) for j in self.tree.locked)

    @property
    def locked_note(self) -> str | None:
        """One line naming the locked joints and their values (None: nothing is locked)."""
        return self.tree.locked_note if self.tree is not None else None

    @property
    def joint_names(self) -> list[str]:
        """Names of the independent joints, in coordinate order."""
        return [str(self.model.names[j]) for j in self._coord_joints]

    def _limit(self, attr: str, default: float) -> np.ndarray:
        if self.tree is None:
            return np.full(self.n, default)
        return np.array([getattr(self.tree.joint(name), attr) for name in self.joint_names])

    @property
    def lower_limits(self) -> np.ndarray:
        """URDF lower position limits, (n,) rad (-inf: none)."""
        return self._limit("lower", -np.inf)

    @property
    def upper_limits(self) -> np.ndarray:
        """URDF upper position limits, (n,) rad (inf: none)."""
        return self._limit("upper", np.inf)

    def default_pose(self) -> np.ndarray:
        """The initial pose when the scenario gives none, (n,) rad: zero where a joint's URDF
        range allows it, else the middle of its range (its one bound if the range is open on
        the other side), so every arm starts inside its limits."""
        lower, upper = self.lower_limits, self.upper_limits
        with np.errstate(invalid="ignore"):
            mid = 0.5 * (lower + upper)
        mid = np.where(np.isfinite(mid), mid, np.where(np.isfinite(lower), lower, upper))
        return np.where((lower <= 0.0) & (upper >= 0.0), 0.0, mid)

    @property
    def effort_limits(self) -> np.ndarray:
        """URDF effort limits, (n,) N m (inf: none)."""
        return self._limit("effort", np.inf)

    def reach(self) -> float:
        """Sum of the joint offsets from the base to the end effector, m (the arm's scale)."""
        return self.tree.reach() if self.tree is not None else 1.0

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
        """q'' = M^-1 (tau - C q' - G), (n,), by the articulated-body algorithm (pinocchio's
        ABA has no mimic joints: with them, a solve with M)."""
        if self._has_mimic:
            return np.linalg.solve(self.mass_matrix(q), tau - self.nonlinear_effects(q, dq))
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
        # pinocchio hands a one-column Jacobian (a 1-DOF arm) back as a (6,) vector
        return np.reshape(J, (6, self.model.nv))[:3, :].copy()


def _is_mimic(model: pin.Model, j: int) -> bool:
    return model.joints[j].shortname() == "JointModelMimic"


def _perturb(model: pin.Model, p: ModelPerturbation) -> None:
    """Scale masses, inertias and lengths in place (per coordinate; a mimic joint's link takes
    its master's scale)."""
    coord = [0] + [int(model.idx_vs[j]) for j in range(1, model.njoints)]  # joint -> coordinate
    n = model.nv
    mass = p.per_link("mass_scale", n)
    inertia = p.per_link("inertia_scale", n)
    length = p.per_link("length_scale", n)
    for j in range(1, model.njoints):
        c = coord[j]
        old = model.inertias[j]
        model.inertias[j] = pin.Inertia(
            old.mass * mass[c], old.lever * length[c], old.inertia * inertia[c]
        )
    # A link's length is the offset of the next joint: scale the child's placement.
    for j in range(2, model.njoints):
        parent = model.parents[j]
        if parent == 0:
            continue
        placement = model.jointPlacements[j]
        model.jointPlacements[j] = pin.SE3(
            placement.rotation, placement.translation * length[coord[parent]]
        )
    for i in range(len(model.frames)):
        frame = model.frames[i]
        if frame.type == pin.FrameType.BODY and frame.parentJoint > 0:
            # Frames fixed to a link (the end effector) move with its length.
            frame.placement = pin.SE3(
                frame.placement.rotation,
                frame.placement.translation * length[coord[frame.parentJoint]],
            )
            model.frames[i] = frame
