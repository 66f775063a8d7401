"""What acts on the arms besides the controller: B(q') of (1), F_h, F_e.

- :class:`Disturbance`: B(q', t) = viscous q' + coulomb tanh(q'/0.01) + d sin(2 pi f t + phase),
  bounded as (1) assumes; it enters the plant, never the controller.
- :class:`HumanForce`: F_h on the master, in joint space: a scripted term from the scenario
  (constant, piecewise-linear profile, sine, or a virtual operator pulling q_m to q_d(t)).
- :func:`wall_force`: a spring-damper wall at the slave end effector.
"""

from __future__ import annotations

import math

import numpy as np

from teleop_live.numerics import interp, rowdot, sin, tanh
from teleop_live.scenario import EnvironmentSection, HumanSection, PlantSection


def per_joint(values: tuple[float, ...], n: int, name: str) -> np.ndarray:
    """Broadcast a one-value tuple to n joints; a tuple of n is taken as is."""
    from teleop_live.errors import ConfigError

    arr = np.asarray(values, dtype=float)
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise ConfigError(f"{name} has {arr.size} values, the arm has {n} joints")
    return arr


class Disturbance:
    """B_i(q', t) for both arms, (2, n)."""

    def __init__(self, plant: PlantSection, n: int, seed: int) -> None:
        self.viscous = per_joint(plant.viscous, n, "plant.viscous")
        self.coulomb = per_joint(plant.coulomb, n, "plant.coulomb")
        self.amplitude = per_joint(plant.disturbance, n, "plant.disturbance")
        self.omega = 2.0 * math.pi * plant.disturbance_frequency
        self.phase = np.random.default_rng(seed + 1).uniform(0, 2 * math.pi, (2, n))
        self.active = bool(self.viscous.any() or self.coulomb.any() or self.amplitude.any())

    def __call__(self, t: float, dq: np.ndarray) -> np.ndarray:
        if not self.active:
            return np.zeros_like(dq)
        return (
            self.viscous * dq
            + self.coulomb * tanh(dq / 0.01)
            + self.amplitude * sin(self.omega * t + self.phase)
        )


class HumanForce:
    """The scenario's scripted F_h (joint torques on the master), (n,)."""

    def __init__(self, spec: HumanSection, n: int) -> None:
        self.spec = spec
        self.n = n
        self.kind = spec.kind
        if spec.kind in ("constant", "sine"):
            self.force = per_joint(spec.force, n, "human.force")
        if spec.kind == "profile":
            self.times = np.asarray(spec.times, dtype=float)
            self.forces = np.stack([per_joint(f, n, "human.forces") for f in spec.forces])

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """operator: q_d(t) and q_d'(t) on every joint."""
        s = self.spec
        qd = s.offset + s.amplitude * math.sin(s.omega * t)
        dqd = s.amplitude * s.omega * math.cos(s.omega * t)
        return np.full(self.n, qd), np.full(self.n, dqd)

    def __call__(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        kind = self.kind
        if kind == "none":
            return np.zeros(self.n)
        if kind == "constant":
            return self.force.copy()
        if kind == "sine":
            return self.force * math.sin(2.0 * math.pi * self.spec.frequency * t)
        if kind == "profile":
            return np.array([interp(t, self.times, self.forces[:, j]) for j in range(self.n)])
        qd, dqd = self.reference(t)
        return self.spec.kp * (qd - q) + self.spec.kd * (dqd - dq)


def wall_force(env: EnvironmentSection, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cartesian force of the wall on the end effector at p with velocity v, (3,), N."""
    normal = np.asarray(env.normal, dtype=float)
    normal /= np.linalg.norm(normal)
    depth = -float(rowdot(p - np.asarray(env.point), normal))
    if depth <= 0.0:
        return np.zeros(3)
    push = env.stiffness * depth - env.damping * float(rowdot(v, normal))
    return max(push, 0.0) * normal
