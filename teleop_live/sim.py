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

With ``[controller] recovery = "reseed"`` and a barrier law, step 2 uses the envelope in
force, which :mod:`teleop_live.recovery` re-seeds when a side reaches its barrier and hands
back to the configured envelope once the error fits it again; the recording holds the
envelope in force, so xi = e / k holds for every sample.

Arrays carry a side axis first (0 master, 1 slave). A run is deterministic for a given
scenario and seed. The loop never divides by D <= 0 (see the controllers), counts samples
outside the envelope, and stops with :class:`SimulationDiverged` before a non-finite value
could be recorded.

Two backends run the same loop on the same state (:mod:`teleop_live.state`): ``"numpy"``,
the readable reference that calls the equations of :mod:`teleop_live.surface`,
:mod:`teleop_live.envelope`, :mod:`teleop_live.controllers` etc. one by one, and
``"compiled"`` (the default), where one numba kernel does steps 1-5 and 7-8 around the
pinocchio calls (:mod:`teleop_live.kernel`). Tests hold the two equal.

**One side** (``side="master"`` or ``"slave"``): the half of the loop one node of a split
deployment runs (teleop_live/live/node.py). The other arm is neither integrated nor
controlled here: the channel delivers only the direction into this side, from samples that
arrive over the network (:meth:`Simulation.receive`, capped at the newest one received, see
:mod:`teleop_live.channel`); the own arm's sample is pushed for the node to send. The other
side's half of the state stays as it was (its law state too) and its half of the recorded
row is zero. While :meth:`set_link_safe` is on, the own arm runs the *safe law* instead of
the controller: tau = G_o(q) - B q' (gravity compensation and the P+d damping B of the
scenario's ``[gains.p_d]``): no coupling, no delayed feed-forward, no adaptation, no
envelope recovery. A two-sided Simulation (``side=None``, the default) is unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from teleop_live import __version__
from teleop_live.channel import Channel, DelaySpec, capacity
from teleop_live.config import to_dict
from teleop_live.controllers import REGISTRY, ControlInput, Controller, make_gains, resolve_name
from teleop_live.envelope import exp_envelope, transformed_error
from teleop_live.errors import ConfigError, TeleopError
from teleop_live.kernel.layout import INT_BLOCKS, NN_MAX, float_blocks, offsets, pack
from teleop_live.numerics import matvec, rowdot, tmatvec
from teleop_live.plant import (
    Disturbance,
    HumanForce,
    JointStops,
    effort_limits,
    handle_stiffness,
    per_joint,
    wall_force,
)
from teleop_live.recovery import CAUSES, DELAY_WINDOW, cause, fits, reseed_bounds
from teleop_live.robot import ModelPerturbation, RobotModel
from teleop_live.samples import BLOCKS, RECORDED, SIDES, row_width, sample_layout

__all__ = [
    "BACKENDS", "BLOCKS", "RECORDED", "SIDES", "Simulation", "SimulationDiverged",
    "row_width", "sample_layout",
]  # fmt: skip
from teleop_live.scenario import Scenario
from teleop_live.state import DRAWS_PER_STEP, Layout

BACKENDS = ("compiled", "numpy")
DEFAULT_BACKEND = "compiled"
"""The backend of a Simulation made without one."""
LEAD = 1.0
"""s: how far ahead of a side's clock the other side's samples may be and still be kept."""


class SimulationDiverged(TeleopError):
    """The plant state became non-finite or absurdly large; the run stops before recording it."""


class Simulation:
    """The delayed master-slave loop. Not thread safe: drive it from one thread.

    ``backend`` is "compiled" (default) or "numpy" (the reference); both step the same
    state arrays, so a run may even switch between them. ``side`` ("master" or "slave")
    restricts the loop to one arm (a node of a split deployment; see the module docstring).
    """

    def __init__(
        self, scenario: Scenario, backend: str | None = None, side: str | None = None
    ) -> None:
        backend = DEFAULT_BACKEND if backend is None else backend
        if backend not in BACKENDS:
            raise ConfigError(f"backend must be one of {', '.join(BACKENDS)}, got '{backend}'")
        if side is not None and side not in SIDES:
            raise ConfigError(f"side must be master or slave, got '{side}'")
        self.scenario = scenario
        self.backend = backend
        self.side: int | None = None if side is None else SIDES.index(side)
        """The arm this loop runs alone (0 master, 1 slave), or None for both."""
        self._sides = (0, 1) if self.side is None else (self.side,)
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
        lead = 0 if self.side is None else int(math.ceil(LEAD / self.dt))
        # The persistent state: views into F and I (teleop_live/state.py).
        self._f_layout = Layout(float_blocks(n, capacity(ch.max_delay, self.dt) + lead))
        self._i_layout = Layout(INT_BLOCKS)
        self.F = np.zeros(self._f_layout.size)
        self.I = np.zeros(self._i_layout.size, dtype=np.int64)
        self._f = f = self._f_layout.views(self.F)
        self._i = i = self._i_layout.views(self.I)
        self.channel = Channel(
            n, self.dt, self.q0, (ch.T_m, ch.T_s), (ch.jitter_m, ch.jitter_s),
            (ch.loss_m, ch.loss_s), ch.max_delay, sc.sim.seed,
            tuple(per_joint(ch.max_delay_rate, 2, "channel.max_delay_rate")), f, i,
            self.side, lead,
        )  # fmt: skip
        self._link_safe = i["link_safe"]
        self._remote_cols = np.zeros(0, dtype=np.int64)
        """Columns of the other side's half of the row (side mode: kept at zero)."""
        if self.side is not None:
            cols = sample_layout(n)
            remote = [pair[1 - self.side] for pair in BLOCKS if len(pair) == 2]
            self._remote_cols = np.concatenate(
                [np.arange(cols[name].start, cols[name].stop) for name in remote]
            )
        fc = ch.accel_cutoff
        self.accel_alpha = 1.0 if fc <= 0 else self.dt / (self.dt + 1.0 / (2.0 * np.pi * fc))
        self.envelope = sc.envelope
        self.env_t0 = 0.0
        self._set_envelope_arrays()
        self.human = HumanForce(sc.human, n)
        self.disturbance = Disturbance(sc.plant, n, sc.sim.seed)
        # The smallest eigenvalue of each arm's M_o at its initial pose (scales NN constants).
        pairs = zip(self.nominal, self.q0, strict=True)
        self.inertia = np.array([np.linalg.eigvalsh(m.mass_matrix(q))[0] for m, q in pairs])
        self.gains = {name: sc.gains_for(name) for name in REGISTRY}
        self.recovery = sc.controller.recovery
        self.recovery_margin = sc.controller.recovery_margin
        self.torque_limit = sc.controller.torque_limit
        self.effort_limit = effort_limits(self.nominal)  # (2, n) or None: when torque_limit = 0
        self.stops = JointStops.for_arms(self.actual, self.q0, self.dt)  # URDF position limits
        self.layout = sample_layout(n)
        self.row = f["row"]
        self.ddq, self.ddq_sent = f["ddq"], f["ddq_sent"]  # q'' and the q'' sent (low-passed)
        self.handle_stiffness_box = f["handle_stiffness"]
        self.handle_stiffness_box[0] = handle_stiffness(self.nominal[0], self.q0[0])
        self.fh_cart, self.fe_cart = f["fh_cart"], f["fe_cart"]
        self.k0_force, self.t0_force = f["k0_force"], f["t0_force"]  # the envelope in force
        self._ages, self._age_jump_t = f["ages"], f["age_jump_t"]
        self.violation_samples = i["violation_samples"]
        self.in_violation = i["in_violation"]
        self.recoveries = i["recoveries"]
        """Recoveries started so far, per side."""
        self.recovering = i["recovering"]
        """1 while a side's envelope is a re-seeded one (a recovery in force)."""
        self._clipped = i["clipped"]  # torque limit hit at the last step, per side
        self._started = i["started"]  # cause index of a recovery started at the last step
        self._k = i["k"]
        self._handle_active = i["handle_active"]
        self._script_on = i["script_on"]
        self._script_on[0] = 1
        self._params: np.ndarray | None = None
        self._offsets: np.ndarray | None = None
        self._stepper: Callable[[], np.ndarray] = self._step_numpy
        self.controller: Controller = self._make_controller(sc.controller.name)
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
            for key, values in rows.items():
                params[key].append(values)
        self.k0, self.k_inf, self.l = (np.asarray(params[key]) for key in ("k0", "k_inf", "l"))
        self._changed()

    def _make_controller(self, name: str) -> Controller:
        key = resolve_name(name)
        safe = self.recovery != "none"
        gains = self.gains[key]
        neurons = getattr(gains, "neurons", 0)
        if neurons > NN_MAX:
            raise ConfigError(f"gains.{key}.neurons must be <= {NN_MAX}, got {neurons}")
        ctl = REGISTRY[key](gains, self.n, self.dt, safe=safe, inertia=self.inertia)
        ctl.bind_state(self._f, self._i)
        self._changed()
        return ctl

    def _changed(self) -> None:
        """The configuration changed: the compiled step repacks it before the next step."""
        self._params = None

    @property
    def recovering_enabled(self) -> bool:
        """Whether the envelope recovery runs: a barrier law with recovery on."""
        return self.recovery != "none" and self.controller.uses_barrier

    # --- state ----------------------------------------------------------------------------
    @property
    def k(self) -> int:
        """Index of the next step."""
        return int(self._k[0])

    @property
    def q(self) -> np.ndarray:
        """Joint positions of both arms, (2, n), rad (a view of the state)."""
        return self._f["q"]

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._f["q"][:] = value

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities, (2, n), rad/s."""
        return self._f["dq"]

    @dq.setter
    def dq(self, value: np.ndarray) -> None:
        self._f["dq"][:] = value

    @property
    def extra_fh(self) -> np.ndarray:
        """F_h added to the scenario's (GUI sliders), (n,) N m (a view of the state)."""
        return self._f["extra_fh"]

    @extra_fh.setter
    def extra_fh(self, value: np.ndarray) -> None:
        self._f["extra_fh"][:] = value

    @property
    def handle_target(self) -> np.ndarray | None:
        """The drag handle's target (master base frame, m), or None when released."""
        return self._f["handle_target"].copy() if self._handle_active[0] else None

    @property
    def handle_stiffness(self) -> float:
        return float(self.handle_stiffness_box[0])

    @property
    def started(self) -> np.ndarray:
        """Cause index (recovery.CAUSES) of a recovery started at the last step, per side, -1
        if none: the cheap per-step check (a view of the state)."""
        return self._started

    @property
    def recovery_started(self) -> list[str | None]:
        """The cause of a recovery that started at the last step, per side (else None)."""
        return [CAUSES[c] if c >= 0 else None for c in self._started]

    def reset(self) -> None:
        """Back to t = 0: initial state, empty channel history, fresh adaptation."""
        self._k[0] = 0
        self.q = self.q0
        self.dq = self.dq0
        self.ddq[:] = 0.0
        self.ddq_sent[:] = 0.0
        self.env_t0 = 0.0
        self.controller.reset()
        self.channel.reset()
        self.violation_samples[:] = 0
        self.in_violation[:] = 0
        self.row[:] = 0.0
        self.recoveries[:] = 0
        self._link_safe[0] = 0
        self._reset_recovery()

    def _reset_recovery(self) -> None:
        """The configured envelope in force on both sides; no recovery running."""
        self.k0_force[:] = self.k0
        self.t0_force[:] = self.env_t0
        self.recovering[:] = 0
        self._started[:] = -1
        self._ages[:] = np.nan  # last delivered sample ages, per receiving side
        self._age_jump_t[:] = -np.inf  # when the delivered delay last moved
        self._clipped[:] = 0
        self._changed()

    @property
    def t(self) -> float:
        """Time of the next step, s."""
        return self.k * self.dt

    @property
    def barrier_clamps(self) -> np.ndarray:
        """Steps at which the law departed from its equation at the barrier, per side."""
        return self.controller.barrier_clamps

    def sample(self) -> dict[str, np.ndarray]:
        """The last step's sample by name (views into the row: copy to keep)."""
        return {name: self.row[sl] for name, sl in self.layout.items()}

    # --- the loop -------------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """Advance one step; returns the flat sample row of the step just taken."""
        if self.backend == "compiled":
            return self._step_compiled()
        return self._step_numpy()

    def _step_numpy(self) -> np.ndarray:
        """The reference: each equation from its own module, in numpy."""
        n, dt, k = self.n, self.dt, self.k
        t = k * dt
        own = self.side  # one side of a split deployment, or None (both arms)
        safe = own is not None and bool(self._link_safe[0])
        q, dq = self.q, self.dq
        other, ages = self.channel.deliver(k, t)  # (7)
        q_d, dq_d, ddq_d = other[:, :n], other[:, n : 2 * n], other[:, 2 * n :]
        e = q - q_d
        de = dq - dq_d
        kk, dk, ddk = self._envelope_in_force(t)  # (8)
        inp = self._control_input(t, e, de, q_d, dq_d, ddq_d, kk, dk, ddk)
        needs = self.controller.needs
        nom = self.nominal
        if "M" in needs:
            inp.M = np.stack((nom[0].mass_matrix(q[0]), nom[1].mass_matrix(q[1])))
        if "h" in needs:
            inp.h = np.stack(
                (nom[0].nonlinear_effects(q[0], dq[0]), nom[1].nonlinear_effects(q[1], dq[1]))
            )
        if "G" in needs or safe:
            inp.G = np.stack((nom[0].gravity(q[0]), nom[1].gravity(q[1])))
        self._started[:] = -1
        if self.recovering_enabled and not safe:
            self._track_delivery(t, ages)
            if self._recover(inp, t, e, kk):
                kk, dk, ddk = self._envelope_in_force(t)
                inp = self._control_input(t, e, de, q_d, dq_d, ddq_d, kk, dk, ddk, inp)
        xi = inp.xi
        if safe:
            assert inp.G is not None
            tau = inp.G - self.safe_damping * dq  # the safe law: the link is down
        elif own is not None:
            tau = self._own_law(inp)
        else:
            tau = self.controller.torque(inp)
        if own is not None:
            tau[1 - own] = 0.0  # the other arm is not controlled here
        if self.torque_limit > 0.0:
            self._clipped[:] = (np.abs(tau) > self.torque_limit).any(axis=1)
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        elif self.effort_limit is not None:
            self._clipped[:] = (np.abs(tau) > self.effort_limit).any(axis=1)
            tau = np.clip(tau, -self.effort_limit, self.effort_limit)
        F = np.zeros((2, n))
        if own != 1:
            F[0] = self._human_force(t)
        if own != 0:
            F[1] = self._environment_force()
        B = self.disturbance(t, dq) - self.stops(q, dq)  # the stops enter the plant as -B
        act = self.actual
        if own is None:
            ddq = np.stack((
                act[0].forward_dynamics(q[0], dq[0], tau[0] + F[0] - B[0]),
                act[1].forward_dynamics(q[1], dq[1], tau[1] - F[1] - B[1]),
            ))  # fmt: skip
        else:
            ddq = np.zeros((2, n))
            u = tau[own] + F[own] - B[own] if own == 0 else tau[own] - F[own] - B[own]
            ddq[own] = act[own].forward_dynamics(q[own], dq[own], u)
        if not np.isfinite(ddq).all() or np.abs(ddq).max() > 1e8:
            raise self._diverged(t)
        outside = (np.abs(xi) >= 1.0).any(axis=1)
        if own is not None:
            outside = outside & (np.arange(2) == own)  # the other side is not counted here
        self.violation_samples += outside
        self.in_violation[:] = outside
        np.concatenate(
            ((t,), ages, q.ravel(), dq.ravel(), ddq.ravel(), e.ravel(), de.ravel(),
             kk[0].ravel(), kk[1].ravel(), xi.ravel(), tau.ravel(), F.ravel(), q_d.ravel(),
             self.recovering),
            out=self.row,
        )  # fmt: skip
        if own is None:
            self.ddq_sent += self.accel_alpha * (ddq - self.ddq_sent)
            self.channel.push(k, q, dq, self.ddq_sent)
            self.ddq[:] = ddq
            dq += dt * ddq  # semi-implicit Euler (in place: q and dq are the state)
            q += dt * dq
        else:
            self.row[self._remote_cols] = 0.0
            self.ddq_sent[own] += self.accel_alpha * (ddq[own] - self.ddq_sent[own])
            self.channel.push(k, q, dq, self.ddq_sent)  # the own arm's half only
            self.ddq[own] = ddq[own]
            dq[own] += dt * ddq[own]
            q[own] += dt * dq[own]
        self._k[0] = k + 1
        return self.row

    def _own_law(self, inp: ControlInput) -> np.ndarray:
        """The law on the own side only: it is vectorised over both, so it runs on both and
        the other side's law state (network, counters) is put back as it was."""
        other = 1 - (self.side or 0)
        ctl = self.controller
        arrays = [ctl.barrier_clamps, ctl.robust_capped]
        nn = getattr(ctl, "nn", None)
        if nn is not None:
            arrays += [nn.W, nn.psi]
        held = [a[other].copy() for a in arrays]
        tau = ctl.torque(inp)
        for a, value in zip(arrays, held, strict=True):
            a[other] = value
        return tau

    def _diverged(self, t: float) -> SimulationDiverged:
        return SimulationDiverged(
            f"simulation diverged at t = {t:.3f} s (joint acceleration not finite or > 1e8 "
            f"rad/s^2) under {self.controller.name}; lower the gains or set a torque limit"
        )

    def prepare(self) -> None:
        """Compile the kernel (or load it from numba's on-disk cache) and bind the compiled
        step now, so a live loop's first steps never stall; the state is not touched."""
        if self.backend != "compiled":
            return
        from teleop_live.kernel import step as kernel

        self._stepper = self._make_stepper()
        assert self._params is not None and self._offsets is not None
        arm = self.nominal[0]
        M = arm.mass_matrix(self.q0[0])  # the types pinocchio hands the step
        h = arm.nonlinear_effects(self.q0[0], self.dq0[0])
        F, I = self.F.copy(), self.I.copy()  # a scratch copy: the real state stays as it is
        kernel.control_step(F, I, self._params, self._offsets, M, M, h, h)
        kernel.finish_step(F, I, self._params, self._offsets, h * 0.0, h * 0.0)

    def _step_compiled(self) -> np.ndarray:
        """Steps 1-5 and 7-8 in the kernel, the dynamics in pinocchio between them."""
        if self._params is None:
            self._stepper = self._make_stepper()
        return self._stepper()

    def _make_stepper(self) -> Callable[[], np.ndarray]:
        """Pack the configuration and bind everything one compiled step touches, so the
        step itself is six pinocchio calls, two kernel calls and no lookups."""
        import pinocchio as pin

        from teleop_live.kernel import step as kernel

        p_layout, self._params = pack(self)
        self._offsets = offsets(self._f_layout, self._i_layout, p_layout)
        if self.side is not None:
            return self._make_side_stepper()
        F, I, P, O = self.F, self.I, self._params, self._offsets
        q, dq, u, row = self._f["q"], self._f["dq"], self._f["u"], self.row
        q0, q1, dq0, dq1, u0, u1 = q[0], q[1], dq[0], dq[1], u[0], u[1]
        (m0, d0), (m1, d1) = ((m.model, m.data) for m in self.nominal)
        (a0, e0), (a1, e1) = ((m.model, m.data) for m in self.actual)
        fd0, fd1 = (  # pinocchio's ABA has no mimic joints: such an arm solves with M
            (lambda q, dq, u, m=m: m.forward_dynamics(q, dq, u)) if m._has_mimic else None
            for m in self.actual
        )
        crba, nle, aba = pin.crba, pin.nonLinearEffects, pin.aba
        if not all(m._crba_full for m in self.nominal):  # old pinocchio: upper triangle only
            crba = lambda m, d, q: self.nominal[0 if m is m0 else 1].mass_matrix(q)  # noqa: E731
        grav = pin.computeGeneralizedGravity
        control, finish = kernel.control_step, kernel.finish_step
        uses_m = "M" in self.controller.needs
        dummy = self._f["Minv"][0]
        ee_p, ee_J = self._f["ee_p"], self._f["ee_J"]
        handle, wall = self._handle_active, self.scenario.environment.wall
        nom_m, act_s = self.nominal[0], self.actual[1]
        stream = self.channel.stream
        rand = stream.index  # the channel's random blocks: refilled where the numpy path does
        low_u, low_z = stream.U.size - DRAWS_PER_STEP, stream.Z.size - 2

        def step() -> np.ndarray:
            if rand[0] > low_u or rand[1] > low_z:
                stream.refill_if_low()
            if handle[0]:
                ee_p[0], ee_J[0] = nom_m.ee_position(q0), nom_m.ee_jacobian(q0)
            if wall:
                ee_p[1], ee_J[1] = act_s.ee_position(q1), act_s.ee_jacobian(q1)
            if uses_m:
                control(
                    F, I, P, O, crba(m0, d0, q0), crba(m1, d1, q1),
                    nle(m0, d0, q0, dq0), nle(m1, d1, q1, dq1),
                )  # fmt: skip
            else:
                control(F, I, P, O, dummy, dummy, grav(m0, d0, q0), grav(m1, d1, q1))
            ddq0 = aba(a0, e0, q0, dq0, u0) if fd0 is None else fd0(q0, dq0, u0)
            ddq1 = aba(a1, e1, q1, dq1, u1) if fd1 is None else fd1(q1, dq1, u1)
            if finish(F, I, P, O, ddq0, ddq1):
                raise self._diverged(self.t)
            return row

        return step

    def _make_side_stepper(self) -> Callable[[], np.ndarray]:
        """The compiled step of one side: pinocchio for the own arm only (the kernel reads
        nothing of the other arm's slots), G_o instead of C_o q' + G_o under the safe law."""
        import pinocchio as pin

        from teleop_live.kernel import step as kernel

        assert self.side is not None and self._params is not None and self._offsets is not None
        own = self.side
        F, I, P, O = self.F, self.I, self._params, self._offsets
        q, dq, u, row = self._f["q"][own], self._f["dq"][own], self._f["u"][own], self.row
        nominal, actual = self.nominal[own], self.actual[own]
        m, d = nominal.model, nominal.data
        a, ad = actual.model, actual.data
        if actual._has_mimic:  # pinocchio's ABA has no mimic joints: such an arm solves with M
            dynamics = actual.forward_dynamics
        else:
            dynamics = lambda q, dq, u: pin.aba(a, ad, q, dq, u)  # noqa: E731
        crba = pin.crba
        if not nominal._crba_full:  # old pinocchio: upper triangle only
            crba = lambda m, d, q: nominal.mass_matrix(q)  # noqa: E731
        nle, grav = pin.nonLinearEffects, pin.computeGeneralizedGravity
        control, finish = kernel.control_step, kernel.finish_step
        uses_m = "M" in self.controller.needs
        dummy = self._f["Minv"][0]
        zeros = np.zeros(self.n)
        ee_p, ee_J = self._f["ee_p"], self._f["ee_J"]
        handle, wall = self._handle_active, self.scenario.environment.wall
        safe = self._link_safe
        stream = self.channel.stream
        rand = stream.index
        low_u, low_z = stream.U.size - DRAWS_PER_STEP, stream.Z.size - 2

        def step() -> np.ndarray:
            if rand[0] > low_u or rand[1] > low_z:
                stream.refill_if_low()
            if own == 0 and handle[0]:
                ee_p[0], ee_J[0] = nominal.ee_position(q), nominal.ee_jacobian(q)
            if own == 1 and wall:
                ee_p[1], ee_J[1] = actual.ee_position(q), actual.ee_jacobian(q)
            if uses_m and not safe[0]:
                M, h = crba(m, d, q), nle(m, d, q, dq)
                control(F, I, P, O, M, M, h, h)
            else:
                g = grav(m, d, q)
                control(F, I, P, O, dummy, dummy, g, g)
            ddq = dynamics(q, dq, u)
            if finish(F, I, P, O, ddq if own == 0 else zeros, zeros if own == 0 else ddq):
                raise self._diverged(self.t)
            return row

        return step

    def _envelope_in_force(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """k, k', k'' of (8) of the envelope in force, (2 bounds, 2 sides, n) each."""
        if self.recovering.any():
            return exp_envelope(t - self.t0_force, self.k0_force, self.k_inf, self.l)
        return exp_envelope(t - self.env_t0, self.k0, self.k_inf, self.l)

    def _control_input(
        self,
        t: float,
        e: np.ndarray,
        de: np.ndarray,
        q_d: np.ndarray,
        dq_d: np.ndarray,
        ddq_d: np.ndarray,
        kk: np.ndarray,
        dk: np.ndarray,
        ddk: np.ndarray,
        previous: ControlInput | None = None,
    ) -> ControlInput:
        """The active bounds (9) and transformed errors (10)-(11) for the controller."""
        upper = e > 0.0  # p_j of (9)
        k_act = np.where(upper, kk[1], kk[0])
        dk_act = np.where(upper, dk[1], dk[0])
        ddk_act = np.where(upper, ddk[1], ddk[0])
        xi, dxi = transformed_error(e, de, k_act, dk_act)  # (10)-(11)
        inp = ControlInput(
            t, self.q, self.dq, self.ddq_sent, q_d, dq_d, ddq_d, e, de, k_act, dk_act, ddk_act,
            xi, dxi,
        )  # fmt: skip
        if previous is not None:
            inp.M, inp.h, inp.G = previous.M, previous.h, previous.G
        return inp

    def _track_delivery(self, t: float, ages: np.ndarray) -> None:
        """Notice changes of the delivered delay (by more than two steps since the last one
        noticed, at once or while slewing), per receiver."""
        moved = ~(np.abs(ages - self._ages) <= 2.0 * self.dt)  # the first call (NaN) too
        if self.side is not None:
            moved[1 - self.side] = False  # nothing is delivered to the other side here
        self._age_jump_t[moved & np.isfinite(self._ages)] = t
        self._ages[moved] = ages[moved]

    def _recover(self, inp: ControlInput, t: float, e: np.ndarray, kk: np.ndarray) -> bool:
        """Re-seed the envelope of a side at its barrier, hand it back once the error fits
        the configured one (teleop_live/recovery.py). True if the envelope in force changed."""
        margin = self.recovery_margin
        D = 1.0 - rowdot(inp.xi, inp.xi)
        at_barrier = D <= self.controller.barrier_floor(inp)
        changed = False
        conf = None
        for side in self._sides:
            if at_barrier[side]:
                k_a, k_b = reseed_bounds(e[side], kk[0, side], kk[1, side], margin)  # (R1)
                self.k0_force[0, side], self.k0_force[1, side] = k_a, k_b
                self.t0_force[:, side] = t
                if not self.recovering[side]:
                    self.recovering[side] = 1
                    self.recoveries[side] += 1
                    jumped = t - self._age_jump_t[side] <= DELAY_WINDOW
                    why = cause(bool(jumped), bool(self._clipped[side]))
                    self._started[side] = CAUSES.index(why)
                changed = True
            elif self.recovering[side]:
                if conf is None:
                    conf = np.asarray(exp_envelope(t - self.env_t0, self.k0, self.k_inf, self.l)[0])
                if fits(e[side], conf[0, side], conf[1, side], margin):  # (R2)
                    self.k0_force[:, side] = self.k0[:, side]
                    self.t0_force[:, side] = self.env_t0
                    self.recovering[side] = 0
                    changed = True
        return changed

    def _human_force(self, t: float) -> np.ndarray:
        q, dq = self.q[0], self.dq[0]
        scripted = self._script_on[0] and not self._handle_active[0]  # the handle overrides it
        fh = (self.human(t, q, dq) if scripted else np.zeros(self.n)) + self.extra_fh
        if self._handle_active[0]:
            arm = self.nominal[0]
            p = arm.ee_position(q)
            J = arm.ee_jacobian(q)
            self.fh_cart[:] = self.handle_stiffness * (self._f["handle_target"] - p)
            fh = fh + tmatvec(J, self.fh_cart)
        return fh

    def _environment_force(self) -> np.ndarray:
        env = self.scenario.environment
        if not env.wall:
            return np.zeros(self.n)
        arm = self.actual[1]
        q, dq = self.q[1], self.dq[1]
        J = arm.ee_jacobian(q)
        f = wall_force(env, arm.ee_position(q), matvec(J, dq))
        self.fe_cart[:] = f
        return -tmatvec(J, f)  # the slave's equation has -F_e; the wall pushes with +J^T f

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # --- one side of a split deployment (called from the loop's thread) ---------------------
    @property
    def incoming(self) -> int:
        """The channel direction this side receives (0: master to slave); side mode only."""
        if self.side is None:
            raise ConfigError("only a one-sided simulation receives samples")
        return 1 - self.side

    def receive(self, step: int, sample: np.ndarray) -> str:
        """The other arm's sample [q, q', q''] (3n,) of step ``step``, from the network.
        Returns "ok" or why it was dropped (:meth:`teleop_live.channel.Channel.receive`)."""
        sample = np.asarray(sample, dtype=float)
        if sample.shape != (3 * self.n,) or not np.isfinite(sample).all():
            return "malformed"
        return self.channel.receive(self.incoming, int(step), self.k, sample)

    @property
    def delivered(self) -> int:
        """The step index of the other arm's sample delivered at the last step (side mode;
        negative: the rest before the run)."""
        return int(self.channel.last[self.incoming])

    @property
    def newest_received(self) -> int:
        """The newest step index received from the other arm (-1: none yet)."""
        return int(self.channel.newest[self.incoming])

    @property
    def link_safe(self) -> bool:
        """Whether the safe law acts (the node's link is down)."""
        return bool(self._link_safe[0])

    def set_link_safe(self, on: bool) -> None:
        """Run the safe law (on) or the controller (off); side mode only. The law's state is
        kept, frozen, while the safe law acts."""
        if self.side is None:
            raise ConfigError("the safe law is for one side of a split deployment")
        self._link_safe[0] = int(bool(on))

    @property
    def safe_damping(self) -> float:
        """B of the safe law, N m s/rad: the scenario's P+d damping."""
        return float(self.gains["p_d"].B)

    def restart_envelope(self) -> None:
        """The configured envelope restarts now (as an ``envelope`` command without
        changes): what a node does when its link comes back."""
        self.env_t0 = self.t
        self._reset_recovery()

    def skip_to(self, k: int) -> None:
        """Move the clock to step ``k`` without stepping (the arm holds its state): a node
        joining a running session, or one that fell too far behind the clock grid."""
        if k < self.k:
            raise ConfigError(f"cannot skip back from step {self.k} to {k}")
        self._k[0] = int(k)

    # --- live changes (called from the loop's thread) --------------------------------------
    def set_human_force(self, fh: np.ndarray) -> None:
        """F_h added to the scenario's (GUI sliders), (n,) N m."""
        fh = np.asarray(fh, dtype=float)
        if fh.shape != (self.n,):
            raise ConfigError(f"fh must have {self.n} values")
        self.extra_fh[:] = fh

    @property
    def script_on(self) -> bool:
        """Whether the scenario's scripted F_h ([human]: a profile, a sine, the virtual
        operator of the demo motion) acts; a dragged handle overrides it meanwhile."""
        return bool(self._script_on[0])

    def set_script(self, active: bool) -> None:
        """Turn the scenario's scripted F_h on or off (the dashboard's "demo motion")."""
        self._script_on[0] = int(bool(active))

    def set_handle(self, target: np.ndarray | None, stiffness: float | None = None) -> None:
        """Drag-handle spring to ``target`` (master base frame, m); None releases it."""
        if stiffness is not None:
            self.handle_stiffness_box[0] = float(stiffness)
        if target is None:
            self._handle_active[0] = 0
            self.fh_cart[:] = 0.0
        else:
            self._f["handle_target"][:] = np.asarray(target, dtype=float)
            self._handle_active[0] = 1

    def set_channel(self, **values: float) -> None:
        """Constant delays T_m/T_s, jitter_m/jitter_s, loss_m/loss_s, max_delay_rate (both
        directions; s/s in [0, 0.99]) (any subset). A new delay is reached at that rate."""
        ch = self.channel
        known = ("T_m", "T_s", "jitter_m", "jitter_s", "loss_m", "loss_s", "max_delay_rate")
        for key, value in values.items():  # check them all first: a refused change changes nothing
            if key not in known:
                raise ConfigError(f"unknown channel setting {key}")
            if key in ("T_m", "T_s") and not 0.0 <= value <= ch.max_delay:
                raise ConfigError(f"{key} must be in [0, {ch.max_delay}] s, got {value}")
            if key == "max_delay_rate" and not 0.0 <= value <= 0.99:
                raise ConfigError(f"max_delay_rate must be in [0, 0.99] s/s, got {value}")
        for key, value in values.items():
            if key == "max_delay_rate":
                ch.max_rate = [float(value), float(value)]
            elif key in ("T_m", "T_s"):
                spec = DelaySpec("constant", float(value))
                ch.set_delay(0 if key == "T_m" else 1, spec, self.t)
            elif key in ("jitter_m", "jitter_s"):
                ch.jitter[0 if key == "jitter_m" else 1] = float(value)
            else:
                ch.loss[0 if key == "loss_m" else 1] = float(value)
        self._changed()

    def set_controller(self, name: str, gains: dict[str, Any] | None = None) -> None:
        """Switch the law (its adaptive state starts fresh); optional gain changes."""
        key = resolve_name(name)
        if gains:
            self.gains[key] = make_gains(key, gains, self.gains[key])
        self.controller = self._make_controller(key)
        self._reset_recovery()

    def set_recovery(self, method: str, margin: float | None = None) -> None:
        """Recovery "none" or "reseed" (and its margin); the law is rebuilt (fresh state)."""
        from teleop_live.recovery import METHODS

        if method not in METHODS:
            raise ConfigError(f"recovery must be one of {', '.join(METHODS)}, got '{method}'")
        if margin is not None and not 0.0 < margin < 1.0:
            raise ConfigError(f"recovery_margin must be in (0, 1), got {margin}")
        self.recovery = method
        if margin is not None:
            self.recovery_margin = float(margin)
        self.controller = self._make_controller(self.controller.name)
        self._reset_recovery()

    def set_gains(self, gains: dict[str, Any]) -> None:
        """Change the active controller's gains, keeping its adaptive state."""
        key = self.controller.name
        new = make_gains(key, gains, self.gains[key])
        self.gains[key] = new
        if not self.controller.set_gains(new):
            self.controller = self._make_controller(key)
        self._changed()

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
        self._reset_recovery()

    def set_torque_limit(self, value: float) -> None:
        self.torque_limit = float(value)
        self._changed()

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
        d["controller"]["recovery"] = self.recovery
        d["controller"]["recovery_margin"] = self.recovery_margin
        d["inertia"] = self.inertia.tolist()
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
        d["backend"] = self.backend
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
