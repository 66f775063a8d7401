"""The whole loop in numpy: the independent reference the compiled step is held to.

:class:`ReferenceSimulation` is a :class:`teleop_live.engine.simulation.Simulation` whose
:meth:`step`
computes each equation from the numpy modules of this folder (the surface, the envelope, the
barrier, the network, the recovery and the four laws, written out with numpy arrays over
both sides) instead of the compiled step. It was the product's numpy backend until the laws
became plugins; it stays here, unchanged in its arithmetic, as the slow reference.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from oracle.envelope import exp_envelope, transformed_error
from oracle.four_channel import FourChannelController
from oracle.law_base import ControlInput
from oracle.mmt import MmtController
from oracle.nftsm import NftsmController
from oracle.numerics import matvec, rowdot, tmatvec
from oracle.p_damping import PDampingController
from oracle.pd_damping import PDDampingController
from oracle.plant import disturbance, hand_force, human_force, multisine_wave, stops, wall_force
from oracle.ports import sense
from oracle.proposed import ProposedController
from oracle.recovery import fits, reseed_bounds
from oracle.tdpa import TdpaController
from oracle.wave import WaveController
from teleop_live.engine.arm import ArmSimulation
from teleop_live.engine.simulation import Simulation
from teleop_live.maths.recovery import CAUSES, DELAY_WINDOW, cause
from teleop_live.spec.row import row_width
from teleop_live.spec.scenario import Scenario

LAWS = {
    cls.name: cls
    for cls in (
        ProposedController, NftsmController, PDampingController, PDDampingController,
        WaveController, TdpaController, FourChannelController, MmtController,
    )
}  # fmt: skip


class ReferenceSimulation(Simulation):
    """The loop in numpy (see the module docstring); the shipped laws only."""

    def __init__(self, scenario: Scenario) -> None:
        self.ref: Any = None
        super().__init__(scenario)

    def _make_controller(self, name: str) -> Any:
        ctl = super()._make_controller(name)
        safe = self.recovery != "none"
        self.ref = LAWS[ctl.name](
            self.gains[ctl.name], self.n, self.dt, safe=safe, inertia=self.inertia
        )
        if getattr(self.ref, "ports", False):  # the gains in force: the shipped law derives them
            self.ref.per_joint = ctl.gains_per_joint()
        return ctl

    def set_gains(self, gains: dict[str, Any]) -> None:
        super().set_gains(gains)
        if not self.ref.set_gains(self.gains[self.controller.name]):
            self.controller = self._make_controller(self.controller.name)

    def reset(self) -> None:
        super().reset()
        if self.ref is not None:
            self.ref.reset()

    def _lag(
        self, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference lag beta r' + r = q_d of SlidingGains.ref_lag: (r, r', r'') in place
        of the delivered sample on each receiving side; r (kept in the state's "ref") starts
        at the first q_d and follows it exactly between samples (q_d held over the step)."""
        beta = float(getattr(self.gains[self.controller.name], "ref_lag", 0.0))
        sides = [0, 1] if self.side is None else [self.side]
        r = self._f["ref"]
        if beta <= 0.0:  # r waits, to start at the first sample once the lag is on
            r[sides] = np.nan
            return q_d, dq_d, ddq_d
        q_d, dq_d, ddq_d = q_d.copy(), dq_d.copy(), ddq_d.copy()
        for s in sides:
            if np.isnan(r[s, 0]):
                r[s] = q_d[s]
            rate = (q_d[s] - r[s]) / beta  # r'
            ddq_d[s] = (dq_d[s] - rate) / beta  # r'' = (q_d' - r') / beta
            now = r[s].copy()
            r[s] = q_d[s] + (now - q_d[s]) * math.exp(-self.dt / beta)
            q_d[s], dq_d[s] = now, rate
        return q_d, dq_d, ddq_d
        if self._lagged is None or np.isnan(self._lagged).any():
            self._lagged = q_d.copy()
        r = self._lagged.copy()
        q_d, dq_d, ddq_d = q_d.copy(), dq_d.copy(), ddq_d.copy()
        for s in sides:
            rate = (q_d[s] - r[s]) / beta  # r'
            ddq_d[s] = (dq_d[s] - rate) / beta  # r'' = (q_d' - r') / beta
            self._lagged[s] = r[s] + (1.0 - np.exp(-self.dt / beta)) * (q_d[s] - r[s])
            q_d[s], dq_d[s] = r[s], rate
        return q_d, dq_d, ddq_d

    def step(self) -> np.ndarray:
        """One step, each equation from its own numpy module (the old numpy backend)."""
        n, dt, k = self.n, self.dt, self.k
        t = k * dt
        own = self.side  # one side of a split deployment, or None (both arms)
        safe = own is not None and bool(self._link_safe[0])
        q, dq = self.q, self.dq
        other, ages = self.channel.deliver(k, t)  # (7)
        ports = bool(getattr(self.ref, "ports", False))
        pay = self.controller.payload(n)
        recv = other[:, 3 * n : 3 * n + pay].copy()
        q_d, dq_d, ddq_d = other[:, :n], other[:, n : 2 * n], other[:, 2 * n : 3 * n]
        q_d, dq_d, ddq_d = self._lag(q_d, dq_d, ddq_d)
        e = q - q_d
        de = dq - dq_d
        kk, dk, ddk = self._envelope_in_force(t)  # (8)
        inp = self._control_input(t, e, de, q_d, dq_d, ddq_d, kk, dk, ddk)
        needs = self.ref.needs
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
        if ports:  # the port's force (of the state at step start), as its sensor reads it
            F_port = self._port_forces(t, own)
            x, J = self._end_effectors()
            sense(self, k, F_port, J, own)
            inp.f, inp.f_ee = self._f["sensed"][:, :n].copy(), self._f["sensed"][:, n:].copy()
            inp.x, inp.J, inp.recv = x, J, recv
            inp.send = np.zeros((2, pay))
        if safe:
            assert inp.G is not None
            tau = inp.G - self.safe_damping * dq  # the safe law: the link is down
        elif own is not None:
            tau = self._own_law(inp)
        else:
            tau = self.ref.torque(inp)
        if ports:
            sides = [0, 1] if own is None else [own]
            self._f["sent"][sides, :pay] = inp.send[sides]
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
        B = disturbance(self.disturbance, t, dq) - stops(
            self.stops, q, dq
        )  # the stops enter the plant as -B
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
            out=self.row[: row_width(n)],
        )  # fmt: skip
        if ports:  # the port blocks (spec/row.py PORT_BLOCKS), the other side's zero on a split
            sensed = self._f["sensed"]
            port = [self._f["sent"][:, :pay], recv, sensed[:, :n], sensed[:, n:]]
            if own is not None:
                port = [np.where(np.arange(2)[:, None] == own, x, 0.0) for x in port]
            self.row[row_width(n) :] = np.concatenate([x.ravel() for x in port])
        if own is None:
            self.ddq_sent += self.accel_alpha * (ddq - self.ddq_sent)
            self.channel.push(k, q, dq, self.ddq_sent, self._f["sent"][:, :pay])
            self.ddq[:] = ddq
            dq += dt * ddq  # semi-implicit Euler (in place: q and dq are the state)
            q += dt * dq
        else:
            self.row[self._remote_cols] = 0.0
            self.ddq_sent[own] += self.accel_alpha * (ddq[own] - self.ddq_sent[own])
            self.channel.push(k, q, dq, self.ddq_sent, self._f["sent"][:, :pay])  # own half
            self.ddq[own] = ddq[own]
            dq[own] += dt * ddq[own]
            q[own] += dt * dq[own]
        self._k[0] = k + 1
        counts = self.controller.counts  # the loop reports the law's counters from I
        counts[:, 0], counts[:, 1] = self.ref.barrier_clamps, self.ref.robust_capped
        return self.row

    def _own_law(self, inp: ControlInput) -> np.ndarray:
        """The law on the own side only: it is vectorised over both, so it runs on both and
        the other side's law state (network, counters) is put back as it was."""
        other = 1 - (self.side or 0)
        ctl = self.ref
        arrays = [ctl.barrier_clamps, ctl.robust_capped]
        nn = getattr(ctl, "nn", None)
        if nn is not None:
            arrays += [nn.W, nn.psi]
        held = [a[other].copy() for a in arrays]
        tau = ctl.torque(inp)
        for a, value in zip(arrays, held, strict=True):
            a[other] = value
        return tau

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
        the configured one (teleop_live/maths/recovery.py). True if the envelope in force
        changed."""
        margin = self.recovery_margin
        D = 1.0 - rowdot(inp.xi, inp.xi)
        at_barrier = D <= self.ref.barrier_floor(inp)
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

    def _port_forces(self, t: float, own: int | None) -> np.ndarray:
        """F_h and F_e of this step, (2, n), the way the plant gets them below (the state at
        the step's start); the wall's fe_cart and the handle's fh_cart are set again there."""
        F = np.zeros((2, self.n))
        if own != 1:
            F[0] = self._human_force(t)
        if own != 0:
            F[1] = self._environment_force()
        return F

    def _end_effectors(self) -> tuple[np.ndarray, np.ndarray]:
        """Each end effector's position (2, 3) and Jacobian (2, 3, n): the master's from its
        nominal model, the slave's from the actual arm (as the wall sees it)."""
        arms = (self.nominal[0], self.actual[1])
        x = np.stack([arm.ee_position(q) for arm, q in zip(arms, self.q, strict=True)])
        J = np.stack([arm.ee_jacobian(q) for arm, q in zip(arms, self.q, strict=True)])
        return x, J

    def _human_force(self, t: float) -> np.ndarray:
        q, dq = self.q[0], self.dq[0]
        scripted = self._script_on[0] and not self._handle_active[0]  # the handle overrides it
        fh = (human_force(self.human, t, q, dq) if scripted else np.zeros(self.n)) + self.extra_fh
        spec = self.human.spec
        if scripted and spec.kind == "multisine" and spec.space == "cartesian":
            J = self.nominal[0].ee_jacobian(q)
            bias = np.asarray(spec.bias or (0.0, 0.0, 0.0), dtype=float)
            f = bias + np.asarray(spec.force, dtype=float) * multisine_wave(spec, t)
            fh = fh + tmatvec(J, f)
        elif scripted and self.human.kind == "cartesian_profile":
            J = self.nominal[0].ee_jacobian(q)
            fh = fh + tmatvec(J, hand_force(self.human, t))
        elif scripted and self.human.kind in ("cartesian", "cartesian_sine"):
            J = self.nominal[0].ee_jacobian(q)
            scale = 1.0
            if self.human.kind == "cartesian_sine":
                scale = math.sin(2.0 * math.pi * self.human.spec.frequency * t)
            fh = fh + scale * tmatvec(J, self.human.cartesian)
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


class ReferenceArmSimulation(ReferenceSimulation, ArmSimulation):
    """One arm of a split deployment, in numpy: :class:`ReferenceSimulation`'s step on the
    state and the node API of :class:`~teleop_live.engine.arm.ArmSimulation`."""

    def __init__(self, scenario: Scenario, side: str) -> None:
        self.ref = None
        ArmSimulation.__init__(self, scenario, side)
