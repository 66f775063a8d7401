"""What acts on the arms besides the controller: B(q') of (1), F_h, F_e.

- :class:`Disturbance`: B(q', t) = viscous q' + coulomb tanh(q'/0.01) + d sin(2 pi f t + phase),
  bounded as (1) assumes; it enters the plant, never the controller.
- :class:`HumanForce`: F_h on the master, in joint space: a scripted term from the scenario
  (constant, piecewise-linear profile, sine, or a virtual operator pulling q_m to q_d(t)).
- :func:`multisine_tones`: the tones of the multisine hand (the excitation of
  :mod:`teleop_live.run.transparency`).
- the wall: a spring-damper at the slave end effector ([environment]).
- :class:`JointStops`: the URDF position limits as hard stops, a stiff one-sided
  spring-damper per joint whose stiffness follows the joint's inertia (see there).
- :func:`effort_limits`: the URDF effort limits, the default torque saturation.

The parameters are set up here; the forces themselves are computed in the compiled step
(:mod:`teleop_live.engine.kernel.step`), and tests/oracle/plant.py evaluates them in numpy.
- :func:`handle_stiffness`: the drag handle's spring, from the arm's Cartesian inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from teleop_live.spec.scenario import HumanSection, PlantSection

if TYPE_CHECKING:
    from teleop_live.spec.robot import RobotModel

#: omega_s dt of the joint stops: their natural frequency against the joint's own inertia,
#: per step. Semi-implicit Euler holds a critically damped spring up to omega dt ~ 1.2; 0.3
#: leaves room for the effective inertia to fall ~15x below its value at the initial pose.
STOP_OMEGA_DT = 0.3
#: Damping ratio of the joint stops (critical: an inelastic stop).
STOP_ZETA = 1.0
#: Natural frequency of the drag handle's spring against the end effector's effective mass,
#: rad/s (3.3 Hz): 200 N/m on the 2-DOF arm at paper_sim's initial pose.
HANDLE_OMEGA = 20.8


def per_joint(values: tuple[float, ...], n: int, name: str) -> np.ndarray:
    """Broadcast a one-value tuple to n joints; a tuple of n is taken as is."""
    from teleop_live.core.errors import ConfigError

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


def multisine_tones(spec: HumanSection) -> tuple[np.ndarray, np.ndarray]:
    """The multisine's tones: frequencies f_i, Hz, and phases phi_i, rad, (count,) each.

    Every f_i is an integer multiple of 1/period, so that a window of whole periods holds a
    whole number of each tone's cycles (no leakage in its DFT). Given ``frequencies``, those;
    otherwise ``count`` tones log-spaced from f_min to f_max, each rounded to its nearest
    multiple of 1/period (at least the first), and where the log spacing is finer than
    1/period (the low end of a wide band), moved up to the next free multiple: the tones are
    distinct, and the top one may then lie above f_max. The phases are Schroeder's,
    phi_i = -pi i (i - 1) / N for i = 1..N (M. R. Schroeder, "Synthesis of low-peak-factor
    signals and binary sequences with low autocorrelation", IEEE Trans. Inf. Theory 16(1),
    1970), or uniform in [0, 2 pi) from ``seed``.
    """
    if spec.frequencies:
        k = np.round(np.asarray(spec.frequencies, dtype=float) * spec.period)
    else:
        k = np.round(np.geomspace(spec.f_min, spec.f_max, spec.count) * spec.period)
        k[0] = max(k[0], 1.0)
        for i in range(1, k.size):
            k[i] = max(k[i], k[i - 1] + 1.0)
    f = k / spec.period  # (N,)
    N = f.size
    if spec.phases == "schroeder":
        i = np.arange(1, N + 1, dtype=float)
        phi = -math.pi * i * (i - 1.0) / N
    else:
        phi = np.random.default_rng(spec.seed).uniform(0.0, 2.0 * math.pi, N)
    return f, phi


class HumanForce:
    """The scenario's scripted F_h (joint torques on the master), (n,)."""

    def __init__(self, spec: HumanSection, n: int) -> None:
        self.spec = spec
        self.n = n
        self.kind = spec.kind
        self.cartesian = np.zeros(3)
        """f of cartesian and cartesian_sine at the master's end effector, N (zero otherwise)."""
        if spec.kind in ("constant", "sine"):
            self.force = per_joint(spec.force, n, "human.force")
        if spec.kind in ("cartesian", "cartesian_sine"):
            self.cartesian = np.asarray(spec.force, dtype=float)
        if spec.kind == "profile":
            self.times = np.asarray(spec.times, dtype=float)
            self.forces = np.stack([per_joint(f, n, "human.forces") for f in spec.forces])
        if spec.kind == "cartesian_profile":
            self.times = np.asarray(spec.times, dtype=float)  # (K,)
            self.cartesian_forces = np.asarray(spec.forces, dtype=float).reshape(-1, 3)
            """f at each knot of cartesian_profile, (K, 3) N."""
        if spec.kind == "multisine":
            f, phi = multisine_tones(spec)
            self.omegas = 2.0 * math.pi * f  # (N,) rad/s
            """The multisine's tones, rad/s."""
            self.phis = phi  # (N,) rad
            """The multisine's phases, rad."""
            width = 3 if spec.space == "cartesian" else n
            if spec.space == "cartesian":
                self.cartesian = np.asarray(spec.force, dtype=float)
            else:
                self.force = per_joint(spec.force, n, "human.force")
            self.bias = (
                np.zeros(width) if not spec.bias else per_joint(spec.bias, width, "human.bias")
            )
            """The multisine's constant term, (n,) N m or (3,) N."""


@dataclass(frozen=True)
class JointStops:
    """URDF position limits as hard stops: a one-sided spring-damper per joint, (2, n) arrays.

    Beyond a limit the stop pushes back with tau = -K (q - q_lim) - C q', never pulling
    (a joint leaving the stop is not held). K = m omega_s^2 and C = 2 zeta m omega_s, with m
    the joint's effective inertia 1 / (M^-1)_jj (the others free) of the actual arm at its
    initial pose, omega_s = STOP_OMEGA_DT / dt and zeta = STOP_ZETA: as stiff as the fixed
    step integrates stably, so a torque tau_max presses a joint tau_max / K beyond its limit
    (m omega_s^2 is 9e4 m N m/rad at 1 kHz). Joints without limits have K = C = 0.
    """

    lower: np.ndarray
    """Lower limits, rad (-inf: none)."""
    upper: np.ndarray
    """Upper limits, rad (inf: none)."""
    stiffness: np.ndarray
    """K, N m/rad."""
    damping: np.ndarray
    """C, N m s/rad."""

    @classmethod
    def for_arms(cls, arms: list[RobotModel], q0: np.ndarray, dt: float) -> JointStops:
        """Stops of both arms (actual models) at initial positions q0 (2, n)."""
        from teleop_live.core.errors import ConfigError

        omega = STOP_OMEGA_DT / dt
        lower = np.stack([a.lower_limits for a in arms])
        upper = np.stack([a.upper_limits for a in arms])
        m = np.stack(
            [1.0 / np.diag(np.linalg.inv(a.mass_matrix(q))) for a, q in zip(arms, q0, strict=True)]
        )
        limited = np.isfinite(lower) | np.isfinite(upper)
        for side, (a, q) in enumerate(zip(arms, q0, strict=True)):
            bad = np.flatnonzero((q < lower[side]) | (q > upper[side]))
            if bad.size:
                j = int(bad[0])
                name = ("q_m", "q_s")[side]
                raise ConfigError(
                    f"initial.{name}[{j}] = {q[j]:g} rad is outside the limits "
                    f"[{lower[side, j]:g}, {upper[side, j]:g}] of joint '{a.joint_names[j]}'"
                )
        k = np.where(limited, m * omega * omega, 0.0)
        c = np.where(limited, 2.0 * STOP_ZETA * m * omega, 0.0)
        return cls(lower, upper, k, c)


def effort_limits(arms: list[RobotModel]) -> np.ndarray | None:
    """The URDF effort limits of both arms, (2, n) N m (inf where a joint has none), or None
    when no joint has one: the torque saturation when the scenario sets no torque_limit."""
    limits = np.stack([a.effort_limits for a in arms])
    return limits if np.isfinite(limits).any() else None


HANDLE_REACH_SHARE = 0.25
"""A drag of this share of the arm's reach brings the handle's force to the first joint's
torque limit (:func:`handle_stiffness`)."""


def handle_stiffness(arm: RobotModel, q: np.ndarray, limit: np.ndarray | None = None) -> float:
    """The drag handle's default spring, N/m: m_ee HANDLE_OMEGA^2, 3 significant digits,
    capped by the torque limit.

    m_ee = r / trace(J M^-1 J^T) is the harmonic mean of the end effector's effective
    Cartesian masses over the r directions it can move in (J: the linear Jacobian, r its
    rank), at q: the lightest direction counts most, so the spring's frequency stays near
    HANDLE_OMEGA whichever way the handle is dragged first, on an arm of any size and mass.

    With a torque limit per joint (``limit``, N m), the spring is also at most
    f_sat / (HANDLE_REACH_SHARE reach): a drag of that share of the arm's reach, in the worst
    direction, brings the first joint to its limit (f_sat = min_j limit_j / |J_j|, |J_j| the
    lever of joint j to the end effector), so a person's drag does not saturate the servos at
    once on a light arm (the SO-101: 93 N/m instead of 304).
    """
    J = arm.ee_jacobian(q)  # (3, n)
    A = J @ np.linalg.solve(arm.mass_matrix(q), J.T)  # (3, 3), J M^-1 J^T
    sv = np.linalg.svd(J, compute_uv=False)
    rank = int((sv > 1e-6 * max(float(sv.max()), 1e-12)).sum())
    trace = float(np.trace(A))
    if rank == 0 or not trace > 0.0:
        return 200.0
    k = rank / trace * HANDLE_OMEGA**2
    if limit is not None:
        lever = np.linalg.norm(J, axis=0)  # (n,): the force-to-torque gain of each joint
        lim = np.asarray(limit, dtype=float)
        moving = (lever > 1e-9) & np.isfinite(lim) & (lim > 0.0)
        if moving.any():
            f_sat = float(np.min(lim[moving] / lever[moving]))
            k = min(k, f_sat / (HANDLE_REACH_SHARE * max(arm.reach(), 1e-6)))
    return float(f"{k:.3g}")
