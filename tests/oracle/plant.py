"""The forces of teleop_live/spec/plant.py evaluated in numpy, for the reference loop.

The compiled step computes them (teleop_live/engine/kernel/step.py: ``_disturbance``, ``_human``,
``_environment``); these follow it operation for operation.
"""

from __future__ import annotations

import math

import numpy as np

from oracle.numerics import interp, rowdot, sin, tanh
from teleop_live.spec.plant import Disturbance, HumanForce, JointStops, multisine_tones
from teleop_live.spec.scenario import EnvironmentSection, HumanSection


def disturbance(d: Disturbance, t: float, dq: np.ndarray) -> np.ndarray:
    """B_i(q', t) for both arms, (2, n)."""
    if not d.active:
        return np.zeros_like(dq)
    return d.viscous * dq + d.coulomb * tanh(dq / 0.01) + d.amplitude * sin(d.omega * t + d.phase)


def human_reference(h: HumanForce, t: float) -> tuple[np.ndarray, np.ndarray]:
    """operator: q_d(t) and q_d'(t) on every joint."""
    s = h.spec
    qd = s.offset + s.amplitude * math.sin(s.omega * t)
    dqd = s.amplitude * s.omega * math.cos(s.omega * t)
    return np.full(h.n, qd), np.full(h.n, dqd)


def human_force(h: HumanForce, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The scenario's scripted F_h on the master, (n,)."""
    kind = h.kind
    if kind in ("none", "cartesian", "cartesian_sine", "cartesian_profile"):  # J^T f, loop.py
        return np.zeros(h.n)
    if kind == "multisine":  # per joint here; at the end effector, J^T f in loop.py
        if h.spec.space == "cartesian":
            return np.zeros(h.n)
        force = np.broadcast_to(np.asarray(h.spec.force, dtype=float), (h.n,))
        bias = np.broadcast_to(np.asarray(h.spec.bias or (0.0,), dtype=float), (h.n,))
        return bias + force * multisine_wave(h.spec, t)
    if kind == "constant":
        return h.force.copy()
    if kind == "sine":
        return h.force * math.sin(2.0 * math.pi * h.spec.frequency * t)
    if kind == "profile":
        return np.array([interp(t, h.times, h.forces[:, j]) for j in range(h.n)])
    qd, dqd = human_reference(h, t)
    return h.spec.kp * (qd - q) + h.spec.kd * (dqd - dq)


def hand_force(h: HumanForce, t: float) -> np.ndarray:
    """f(t) at the master's end effector of the Cartesian kinds, (3,) N: read from the
    scenario's [human] itself (not HumanForce's arrays); cartesian_sine without its sine."""
    s = h.spec
    if s.kind != "cartesian_profile":
        return np.asarray(s.force, dtype=float)
    times = np.array(s.times, dtype=float)
    table = np.array(s.forces, dtype=float)  # (K, 3)
    return np.array([interp(t, times, table[:, c]) for c in range(3)])


def multisine_wave(spec: HumanSection, t: float) -> float:
    """sum_i sin(2 pi f_i t + phi_i) of a multisine hand, its tones summed in order."""
    f, phi = multisine_tones(spec)
    wave = 0.0
    for fi, p in zip(f, phi, strict=True):
        wave += math.sin(float(2.0 * math.pi * fi) * t + float(p))
    return wave


def wall_force(env: EnvironmentSection, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cartesian force of the wall on the end effector at p with velocity v, (3,), N."""
    normal = np.asarray(env.normal, dtype=float)
    normal /= np.linalg.norm(normal)
    depth = -float(rowdot(p - np.asarray(env.point), normal))
    if depth <= 0.0:
        return np.zeros(3)
    push = env.stiffness * depth - env.damping * float(rowdot(v, normal))
    return max(push, 0.0) * normal


def stops(js: JointStops, q: np.ndarray, dq: np.ndarray) -> np.ndarray | float:
    """The stops' torques at (q, q'), (2, n) N m; 0.0 while every joint is inside its limits."""
    if (q > js.upper).any() or (q < js.lower).any():
        return stop_torque(q, dq, js.lower, js.upper, js.stiffness, js.damping)
    return 0.0


def stop_torque(
    q: np.ndarray,
    dq: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    stiffness: np.ndarray,
    damping: np.ndarray,
) -> np.ndarray:
    """One-sided spring-damper at each limit: pushes back, never pulls (all arrays alike)."""
    over = q - upper
    under = lower - q
    push_down = np.minimum(-stiffness * over - damping * dq, 0.0)
    push_up = np.maximum(stiffness * under - damping * dq, 0.0)
    return np.where(over > 0.0, push_down, 0.0) + np.where(under > 0.0, push_up, 0.0)
