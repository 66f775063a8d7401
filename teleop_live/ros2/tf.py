"""The link transforms of an arm for ``/tf``, from its URDF tree (no robot_state_publisher).

Each URDF joint gives one transform, parent link -> child link: the joint's origin
(``xyz``, ``rpy``) then, for a moving joint, the rotation by its angle about its axis (a mimic
joint's angle is ``multiplier * q_master + offset``). Fixed joints never change: they go once
on ``/tf_static``, with the arm's base placed in ``world`` at its base offset (the master and
the slave side by side, as the dashboard draws them). Pure numpy, quaternions (x, y, z, w).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleop_live.spec.urdf_tree import Joint, UrdfTree

WORLD = "world"


def quat_rpy(rpy: Sequence[float]) -> np.ndarray:
    """URDF's roll-pitch-yaw (fixed axes x, y, z: R = Rz(y) Ry(p) Rx(r)) as (x, y, z, w)."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])  # fmt: skip


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions (x, y, z, w)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)  # fmt: skip


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


@dataclass(frozen=True)
class ArmFrames:
    """One arm's transforms: the moving joints' (``/tf``) and the fixed ones (``/tf_static``)."""

    prefix: str
    """Frame prefix (``master``): a link ``base`` is the frame ``master/base``."""
    tree: UrdfTree
    joint_names: tuple[str, ...]
    """The simulation's joint order (the values :meth:`moving` takes)."""
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Where the arm's root link sits in ``world``, m."""

    def frame(self, link: str) -> str:
        return f"{self.prefix}/{link}"

    @property
    def root_frame(self) -> str:
        return self.frame(self.tree.root)

    @property
    def ee_frame(self) -> str:
        return self.frame(self.tree.ee)

    @property
    def moving_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.tree.joints if j.moving)

    @property
    def moving_pairs(self) -> list[tuple[str, str]]:
        """(parent frame, child frame) of each transform :meth:`moving` returns."""
        return [(self.frame(j.parent), self.frame(j.child)) for j in self.moving_joints]

    def static(self) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, [x y z qx qy qz qw]) for ``/tf_static``: world -> root, then each
        fixed joint."""
        out = [(WORLD, self.root_frame, np.array([*self.base_offset, 0.0, 0.0, 0.0, 1.0]))]
        for j in self.tree.joints:
            if not j.moving:
                out.append((self.frame(j.parent), self.frame(j.child),
                            np.array([*j.xyz, *quat_rpy(j.rpy)])))  # fmt: skip
        return out

    def angles(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Angle of each moving joint (in :attr:`moving_joints` order) for joint values q."""
        qq = self._qbuf  # type: ignore[attr-defined]
        qq[:-1] = q  # the last entry stays 0: a joint the arm lacks
        return qq[self._index] * self._mult + self._off  # type: ignore[attr-defined]

    def __post_init__(self) -> None:
        joints = self.moving_joints
        where = {name: i for i, name in enumerate(self.joint_names)}
        index, mult, off = [], [], []
        for j in joints:
            if j.mimic is not None:
                index.append(where.get(j.mimic.joint, -1))
                mult.append(j.mimic.multiplier)
                off.append(j.mimic.offset)
            else:
                index.append(where.get(j.name, -1))
                mult.append(1.0)
                off.append(0.0)
        values = {
            "_index": np.array(index, dtype=int),
            "_mult": np.array(mult, dtype=float),
            "_off": np.array(off, dtype=float),
            "_xyz": np.array([j.xyz for j in joints], dtype=float).reshape(-1, 3),
            "_q0": np.array([quat_rpy(j.rpy) for j in joints]).reshape(-1, 4),
            "_axis": np.array([j.axis for j in joints], dtype=float).reshape(-1, 3),
        }
        values["_qbuf"] = np.zeros(len(self.joint_names) + 1)
        for name, value in values.items():
            object.__setattr__(self, name, value)
        # the transform's quaternion is q0 * (axis sin(a/2), cos(a/2)): bilinear in
        # (sin, cos), so precompute q0 * (axis, 0) and q0 * (0, 0, 0, 1) = q0
        q0 = values["_q0"]
        axis4 = np.concatenate([values["_axis"], np.zeros((len(joints), 1))], axis=1)
        object.__setattr__(self, "_qs", quat_mul(q0, axis4))

    def moving(self, q: Sequence[float] | np.ndarray) -> list[list[float]]:
        """[x y z qx qy qz qw] of each moving joint's transform at joint values q."""
        half = 0.5 * self.angles(q)
        quat = self._qs * np.sin(half)[:, None] + self._q0 * np.cos(half)[:, None]  # type: ignore[attr-defined]
        return np.concatenate([self._xyz, quat], axis=1).tolist()  # type: ignore[attr-defined]

    def ee_rotation(self, q: Sequence[float]) -> np.ndarray:
        """The end effector's rotation in the base (root link) frame, 3x3."""
        angles = dict(zip((j.name for j in self.moving_joints), self.angles(q), strict=True))
        total = np.array([0.0, 0.0, 0.0, 1.0])
        for j in self.tree.path(self.tree.ee):
            total = quat_mul(total, quat_rpy(j.rpy))
            if j.moving:
                half = 0.5 * angles[j.name]
                total = quat_mul(total, np.array([*(np.asarray(j.axis) * np.sin(half)),
                                                  np.cos(half)]))  # fmt: skip
        return quat_matrix(total)
