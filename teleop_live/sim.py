"""The closed loop: two arms, the delayed channel, a controller, at a fixed step.

One :meth:`Simulation.step` at t_k = k dt:

1. the channel delivers each side the other's sample sent T ago (7);
2. errors e, e', the envelopes (8) and the transformed errors (10)-(11);
3. the nominal-model terms the controller needs (M_o, C_o q' + G_o, G_o), one arm at a time;
4. the controller's torques, optionally saturated at the torque limit;
5. F_h on the master (scenario script + GUI sliders + drag-handle spring J^T K (p* - p)),
   F_e at the slave (wall), and the disturbance B(q', t);
6. forward dynamics of the *actual* arms (articulated-body algorithm);
7. the sample is recorded, both arms' samples are pushed into the channel;
8. semi-implicit (symplectic) Euler: q' += dt q'', then q += dt q'.

Arrays carry a side axis first (0 master, 1 slave). A run is deterministic for a given
scenario and seed. The loop never divides by D <= 0 (see the controllers), counts samples
outside the envelope, and stops with :class:`SimulationDiverged` before a non-finite value
could be recorded.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from teleop_live import __version__
from teleop_live.channel import Channel, DelaySpec
from teleop_live.config import to_dict
from teleop_live.controllers import REGISTRY, ControlInput, Controller, make_gains, resolve_name
from teleop_live.envelope import exp_envelope, transformed_error
from teleop_live.errors import ConfigError, TeleopError
from teleop_live.plant import (
    Disturbance,
    HumanForce,
    JointStops,
    effort_limits,
    handle_stiffness,
    per_joint,
    wall_force,
)
from teleop_live.robot import ModelPerturbation, RobotModel
from teleop_live.scenario import Scenario

SIDES = ("master", "slave")

#: Blocks of the flat sample row: (master name, slave name) pairs of n values, or scalars.
BLOCKS: tuple[tuple[str, ...], ...] = (
    ("t",), ("Ts",), ("Tm",),
    ("qm", "qs"), ("dqm", "dqs"), ("ddqm", "ddqs"),
    ("em", "es"), ("dem", "des"),
    ("kam", "kas"), ("kbm", "kbs"),
    ("xim", "xis"), ("taum", "taus"), ("fh", "fe"),
    ("qs_delayed", "qm_delayed"),
)  # fmt: skip
#: The recording's arrays, in product.md's order.
RECORDED = (
    "t", "qm", "dqm", "ddqm", "qs", "dqs", "ddqs", "em", "es", "dem", "des",
    "kam", "kbm", "kas", "kbs", "xim", "xis", "taum", "taus", "fh", "fe", "Tm", "Ts",
)  # fmt: skip


def sample_layout(n: int) -> dict[str, slice]:
    """Name -> slice of the flat sample row for an arm with n joints."""
    layout: dict[str, slice] = {}
    i = 0
    for block in BLOCKS:
        width = 1 if len(block) == 1 else n
        for name in block:
            layout[name] = slice(i, i + width)
            i += width
    return layout


class SimulationDiverged(TeleopError):
    """The plant state became non-finite or absurdly large; the run stops before recording it."""


class Simulation:
    """The delayed master-slave loop. Not thread safe: drive it from one thread."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        sc = scenario
        self.dt = sc.sim.dt
        urdfs = (sc.urdf_path("master"), sc.urdf_path("slave"))
        ee = sc.robot.ee_frame or None
        pert = ModelPerturbation(sc.plant.mass_scale, sc.plant.inertia_scale, sc.plant.length_scale)
        arm = sc.robot.armature
        self.nominal = [RobotModel.from_urdf(u, None, ee, sc.robot.gravity, arm) for u in urdfs]
        self.actual = [RobotModel.from_urdf(u, pert, ee, sc.robot.gravity, arm) for u in urdfs]
        n = self.nominal[0].n
        if self.nominal[1].n != n:
            raise ConfigError(
                f"robot.urdf_slave has {self.nominal[1].n} joints, the master has {n}: "
                "joint-space teleoperation needs the same number"
            )
        self.n = n
        self.q0 = np.stack(
            [self._initial(sc.initial.q_m, "q_m"), self._initial(sc.initial.q_s, "q_s")]
        )
        self.dq0 = np.stack(
            [self._initial(sc.initial.dq_m, "dq_m"), self._initial(sc.initial.dq_s, "dq_s")]
        )
        ch = sc.channel
        self.channel = Channel(
            n, self.dt, self.q0, (ch.T_m, ch.T_s), (ch.jitter_m, ch.jitter_s),
            (ch.loss_m, ch.loss_s), ch.max_delay, sc.sim.seed,
        )  # fmt: skip
        fc = ch.accel_cutoff
        self.accel_alpha = 1.0 if fc <= 0 else self.dt / (self.dt + 1.0 / (2.0 * np.pi * fc))
        self.envelope = sc.envelope
        self._set_envelope_arrays()
        self.human = HumanForce(sc.human, n)
        self.disturbance = Disturbance(sc.plant, n, sc.sim.seed)
        self.gains = {name: sc.gains_for(name) for name in REGISTRY}
        self.controller: Controller = self._make_controller(sc.controller.name)
        self.torque_limit = sc.controller.torque_limit
        self.effort_limit = effort_limits(self.nominal)  # (2, n) or None: when torque_limit = 0
        self.stops = JointStops.for_arms(self.actual, self.q0, self.dt)  # URDF position limits
        self.layout = sample_layout(n)
        self.row = np.zeros(self.layout["qm_delayed"].stop)
        self.extra_fh = np.zeros(n)
        self.handle_target: np.ndarray | None = None
        self.handle_stiffness = handle_stiffness(self.nominal[0], self.q0[0])
        self.fh_cart = np.zeros(3)
        self.fe_cart = np.zeros(3)
        self.reset()

    # --- construction helpers -------------------------------------------------------------
    def _initial(self, values: tuple[float, ...], name: str) -> np.ndarray:
        if not values:
            return np.zeros(self.nominal[0].n)
        arr = np.asarray(values, dtype=float)
        if arr.size != self.nominal[0].n:
            raise ConfigError(
                f"initial.{name} has {arr.size} values, the arm has {self.nominal[0].n} joints"
            )
        return arr

    def _set_envelope_arrays(self) -> None:
        """Parameters of the four bounds as (2 bounds [a, b], 2 sides, n) arrays."""
        n, env = self.n, self.envelope
        params = {"k0": [], "k_inf": [], "l": []}
        for bound in ("a", "b"):
            rows = {key: [] for key in params}
            for side in SIDES:
                spec = env.bound(f"{side}_{bound}")
                for key in params:
                    rows[key].append(
                        per_joint(getattr(spec, key), n, f"envelope.{side}_{bound}.{key}")
                    )
            for key in params:
                params[key].append(rows[key])
        self.k0, self.k_inf, self.l = (np.asarray(params[key]) for key in ("k0", "k_inf", "l"))

    def _make_controller(self, name: str) -> Controller:
        key = resolve_name(name)
        return REGISTRY[key](self.gains[key], self.n, self.dt)

    # --- state ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to t = 0: initial state, empty channel history, fresh adaptation."""
        self.k = 0
        self.q = self.q0.copy()
        self.dq = self.dq0.copy()
        self.ddq = np.zeros((2, self.n))
        self.ddq_sent = np.zeros((2, self.n))  # low-passed q'' (channel and NN input)
        self.env_t0 = 0.0
        self.controller.reset()
        self.channel.reset()
        self.violation_samples = np.zeros(2, dtype=np.int64)
        self.in_violation = np.zeros(2, dtype=bool)
        self.row[:] = 0.0

    @property
    def t(self) -> float:
        """Time of the next step, s."""
        return self.k * self.dt

    @property
    def barrier_clamps(self) -> np.ndarray:
        """Steps at which the controller clamped D = 1 - xi^T xi <= 0, per side."""
        return self.controller.barrier_clamps

    def sample(self) -> dict[str, np.ndarray]:
        """The last step's sample by name (views into the row: copy to keep)."""
        return {name: self.row[sl] for name, sl in self.layout.items()}

    # --- the loop -------------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """Advance one step; returns the flat sample row of the step just taken."""
        n, dt, k = self.n, self.dt, self.k
        t = k * dt
        q, dq = self.q, self.dq
        other, ages = self.channel.deliver(k, t)  # (7)
        q_d, dq_d, ddq_d = other[:, :n], other[:, n : 2 * n], other[:, 2 * n :]
        e = q - q_d
        de = dq - dq_d
        kk, dk, ddk = exp_envelope(t - self.env_t0, self.k0, self.k_inf, self.l)  # (8)
        upper = e > 0.0  # p_j of (9)
        k_act = np.where(upper, kk[1], kk[0])
        dk_act = np.where(upper, dk[1], dk[0])
        ddk_act = np.where(upper, ddk[1], ddk[0])
        xi, dxi = transformed_error(e, de, k_act, dk_act)  # (10)-(11)
        needs = self.controller.needs
        nom = self.nominal
        inp = ControlInput(
            t, q, dq, self.ddq_sent, q_d, dq_d, ddq_d, e, de, k_act, dk_act, ddk_act, xi, dxi
        )
        if "M" in needs:
            inp.M = np.stack((nom[0].mass_matrix(q[0]), nom[1].mass_matrix(q[1])))
        if "h" in needs:
            inp.h = np.stack(
                (nom[0].nonlinear_effects(q[0], dq[0]), nom[1].nonlinear_effects(q[1], dq[1]))
            )
        if "G" in needs:
            inp.G = np.stack((nom[0].gravity(q[0]), nom[1].gravity(q[1])))
        tau = self.controller.torque(inp)
        if self.torque_limit > 0.0:
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        elif self.effort_limit is not None:
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
        F = np.empty((2, n))
        F[0] = self._human_force(t)
        F[1] = self._environment_force()
        B = self.disturbance(t, dq) - self.stops(q, dq)  # the stops enter the plant as -B
        act = self.actual
        ddq = np.stack((
            act[0].forward_dynamics(q[0], dq[0], tau[0] + F[0] - B[0]),
            act[1].forward_dynamics(q[1], dq[1], tau[1] - F[1] - B[1]),
        ))  # fmt: skip
        if not np.isfinite(ddq).all() or np.abs(ddq).max() > 1e8:
            raise SimulationDiverged(
                f"simulation diverged at t = {t:.3f} s (joint acceleration not finite or > 1e8 "
                f"rad/s^2) under {self.controller.name}; lower the gains or set a torque limit"
            )
        outside = (np.abs(xi) >= 1.0).any(axis=1)
        self.violation_samples += outside
        self.in_violation = outside
        np.concatenate(
            ((t,), ages, q.ravel(), dq.ravel(), ddq.ravel(), e.ravel(), de.ravel(),
             kk[0].ravel(), kk[1].ravel(), xi.ravel(), tau.ravel(), F.ravel(), q_d.ravel()),
            out=self.row,
        )  # fmt: skip
        self.ddq_sent += self.accel_alpha * (ddq - self.ddq_sent)
        self.channel.push(k, q, dq, self.ddq_sent)
        self.ddq = ddq
        self.dq = dq + dt * ddq  # semi-implicit Euler
        self.q = q + dt * self.dq
        self.k = k + 1
        return self.row

    def _human_force(self, t: float) -> np.ndarray:
        q, dq = self.q[0], self.dq[0]
        fh = self.human(t, q, dq) + self.extra_fh
        if self.handle_target is not None:
            arm = self.nominal[0]
            p = arm.ee_position(q)
            J = arm.ee_jacobian(q)
            self.fh_cart = self.handle_stiffness * (self.handle_target - p)
            fh = fh + J.T @ self.fh_cart
        return fh

    def _environment_force(self) -> np.ndarray:
        env = self.scenario.environment
        if not env.wall:
            return np.zeros(self.n)
        arm = self.actual[1]
        q, dq = self.q[1], self.dq[1]
        J = arm.ee_jacobian(q)
        f = wall_force(env, arm.ee_position(q), J @ dq)
        self.fe_cart = f
        return -(J.T @ f)  # the slave's equation has -F_e; the wall pushes with +J^T f

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # --- live changes (called from the loop's thread) --------------------------------------
    def set_human_force(self, fh: np.ndarray) -> None:
        """F_h added to the scenario's (GUI sliders), (n,) N m."""
        fh = np.asarray(fh, dtype=float)
        if fh.shape != (self.n,):
            raise ConfigError(f"fh must have {self.n} values")
        self.extra_fh = fh

    def set_handle(self, target: np.ndarray | None, stiffness: float | None = None) -> None:
        """Drag-handle spring to ``target`` (master base frame, m); None releases it."""
        if stiffness is not None:
            self.handle_stiffness = float(stiffness)
        self.handle_target = None if target is None else np.asarray(target, dtype=float)
        if target is None:
            self.fh_cart = np.zeros(3)

    def set_channel(self, **values: float) -> None:
        """Constant delays T_m/T_s, jitter_m/jitter_s, loss_m/loss_s (any subset)."""
        ch = self.channel
        for key, value in values.items():
            if key in ("T_m", "T_s"):
                if not 0.0 <= value <= ch.max_delay:
                    raise ConfigError(f"{key} must be in [0, {ch.max_delay}] s, got {value}")
                ch.set_delay(0 if key == "T_m" else 1, DelaySpec("constant", float(value)))
            elif key in ("jitter_m", "jitter_s"):
                ch.jitter[0 if key == "jitter_m" else 1] = float(value)
            elif key in ("loss_m", "loss_s"):
                ch.loss[0 if key == "loss_m" else 1] = float(value)
            else:
                raise ConfigError(f"unknown channel setting {key}")

    def set_controller(self, name: str, gains: dict[str, Any] | None = None) -> None:
        """Switch the law (its adaptive state starts fresh); optional gain changes."""
        key = resolve_name(name)
        if gains:
            self.gains[key] = make_gains(key, gains, self.gains[key])
        self.controller = self._make_controller(key)

    def set_gains(self, gains: dict[str, Any]) -> None:
        """Change the active controller's gains, keeping its adaptive state."""
        key = self.controller.name
        new = make_gains(key, gains, self.gains[key])
        self.gains[key] = new
        if (
            getattr(self.controller, "nn", None) is not None
            and new.neurons != self.controller.gains.neurons
        ):
            self.controller = self._make_controller(key)
        else:
            self.controller.gains = new
            nn = getattr(self.controller, "nn", None)
            if nn is not None:
                nn.g = new

    def set_envelope(self, **values: float) -> None:
        """New k0/k_inf/l for every bound; the envelope's clock restarts now."""
        env = dataclasses.replace(
            self.envelope,
            **{k: (float(v),) for k, v in values.items()},
            master_a=None, master_b=None, slave_a=None, slave_b=None,
        )  # fmt: skip
        self.envelope = env
        self._set_envelope_arrays()
        self.env_t0 = self.t

    def set_torque_limit(self, value: float) -> None:
        self.torque_limit = float(value)

    def ee_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector positions of master and slave (each in its own base frame)."""
        return self.actual[0].ee_position(self.q[0]), self.actual[1].ee_position(self.q[1])

    # --- description ----------------------------------------------------------------------
    def meta(self) -> dict[str, Any]:
        """The fully resolved scenario, for a recording's ``meta``."""
        sc = self.scenario
        d = to_dict(dataclasses.replace(sc, gains={}))
        d["gains"] = {name: to_dict(g) for name, g in self.gains.items()}
        d["controller"]["name"] = self.controller.name
        d["controller"]["torque_limit"] = self.torque_limit
        d["robot"]["urdf_master_path"] = str(sc.urdf_path("master"))
        d["robot"]["urdf_slave_path"] = str(sc.urdf_path("slave"))
        d["models"] = {
            kind: [_model_params(m) for m in models]
            for kind, models in (("nominal", self.nominal), ("actual", self.actual))
        }
        d["n"] = self.n
        d["joint_names"] = self.nominal[0].joint_names
        d["integrator"] = "semi-implicit Euler"
        d["package_version"] = __version__
        return d


def _model_params(robot: RobotModel) -> dict[str, Any]:
    m = robot.model
    return {
        "masses": [float(m.inertias[j].mass) for j in range(1, m.njoints)],
        "com": [m.inertias[j].lever.tolist() for j in range(1, m.njoints)],
        "joint_offsets": [m.jointPlacements[j].translation.tolist() for j in range(1, m.njoints)],
        "lower_limits": _finite_or_none(robot.lower_limits),
        "upper_limits": _finite_or_none(robot.upper_limits),
        "effort_limits": _finite_or_none(robot.effort_limits),
        "armature": np.asarray(m.armature).tolist(),
    }


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    """For JSON: None where a limit is absent (infinite)."""
    return [float(v) if np.isfinite(v) else None for v in values]
