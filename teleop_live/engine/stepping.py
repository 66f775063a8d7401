"""The stepping: the function one step of the loop is, bound to a simulation's state.

:func:`both_stepper` (both arms, the single process) and :func:`side_stepper` (one arm of a
split deployment) bind everything a step touches (views of the state, pinocchio's functions
and the compiled functions, :class:`Kernels`) into a closure, so that the step itself is a few
pinocchio calls, two kernel calls and no lookups. A numpy-style law runs in Python between
the compiled halves (:func:`numpy_law`). Which functions are bound, compiled or interpreted,
is the compile lifecycle's choice (:meth:`~teleop_live.engine.simulation.Simulation.prepare`).
The functions take the simulation untyped: it imports this module.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from teleop_live.controllers import ControlInput
from teleop_live.core.errors import ConfigError


class Kernels(NamedTuple):
    """The compiled functions a step calls (or their interpreted copies)."""

    control: Any  # the law's composed control step (None: a numpy-style law)
    begin: Any
    recover: Any
    safe: Any
    end: Any
    finish: Any


def kernels(control: Any, interpreted: bool = False) -> Kernels:
    from teleop_live.engine.kernel import step as kernel
    from teleop_live.engine.kernel.interpret import interpreted as python

    fns = Kernels(
        control, kernel.begin_step, kernel.recover_step, kernel.safe_torque,
        kernel.end_step, kernel.finish_step,
    )  # fmt: skip
    if interpreted:
        fns = Kernels(*(None if f is None else python(f) for f in fns))
    return fns


def sample_calls(sim: Any, fns: Kernels) -> list[tuple[Any, tuple[Any, ...]]]:
    """Each compiled function this law's step calls, with arguments of the types the
    step hands it (on scratch copies of the state)."""
    arm = sim.nominal[0]
    M = arm.mass_matrix(sim.q0[0])
    h = arm.nonlinear_effects(sim.q0[0], sim.dq0[0])
    F, I = sim.F.copy(), sim.I.copy()
    P, O = sim._params, sim._offsets
    ctl = sim.controller
    calls: list[tuple[Any, tuple[Any, ...]]] = []
    if fns.control is not None:
        calls.append((fns.control, (F, I, P, M, M, h, h, ctl.zw.copy())))
    else:
        calls += [
            (fns.begin, (F, I, P, O)), (fns.recover, (F, I, P, O)),
            (fns.safe, (F, P, O, h, h)), (fns.end, (F, I, P, O)),
        ]  # fmt: skip
    calls.append((fns.finish, (F, I, P, h * 0.0, h * 0.0)))
    return calls


def dynamics(sim: Any) -> tuple[Any, Any, Any, Any]:
    """Pinocchio's M_o, h and G of the nominal arms, and the actual arms' q''."""
    import pinocchio as pin

    crba, nle, grav = pin.crba, pin.nonLinearEffects, pin.computeGeneralizedGravity
    if not all(m._crba_full for m in sim.nominal):  # old pinocchio: upper triangle only
        by_model = {id(m.model): m for m in sim.nominal}
        crba = lambda m, d, q: by_model[id(m)].mass_matrix(q)  # noqa: E731
    return crba, nle, grav, pin.aba


def numpy_law(sim: Any, kernel: Kernels) -> Callable[..., None]:
    """A numpy-style law's control step, with the compiled one's signature: the two
    compiled halves of the step and the law's torque in Python between them. ``h`` is
    C_o q' + G_o if the law needs "h", else G_o (what the steppers pass either way)."""
    f, n, ctl = sim._f, sim.n, sim.controller
    other = f["other"]
    inp = ControlInput(
        0.0, f["q"], f["dq"], f["ddq_sent"], other[:, :n], other[:, n : 2 * n],
        other[:, 2 * n : 3 * n], f["e"], f["de"], f["k_act"][0], f["k_act"][1], f["k_act"][2],
        f["xi"], f["dxi"],
    )  # fmt: skip
    if ctl.ports:  # views of the state the step fills before the law
        pay = sim.payload
        inp.f, inp.f_ee = f["sensed"][:, :n], f["sensed"][:, n:]
        inp.x, inp.J = f["ee_p"], f["ee_J"]
        inp.recv, inp.send = other[:, 3 * n : 3 * n + pay], f["sent"][:, :pay]
    tau = f["tau"]
    floors = f["floors"]
    sides = sim._sides
    F, I, P, O = sim.F, sim.I, sim._params, sim._offsets
    needs = ctl.needs
    floor = ctl.kernel.floor if ctl.kernel is not None else None
    recover = sim.recovering_enabled and floor is not None
    lp = np.ascontiguousarray(ctl.params(), dtype=float)
    safe = sim._link_safe
    mats = np.zeros((2, n, n))
    uses_h, uses_g = "h" in needs, "G" in needs
    _, _, grav, _ = dynamics(sim)
    q = f["q"]

    def gravity() -> np.ndarray:  # G_o besides h, for a law that needs both
        G = np.zeros((2, n))
        for s in sides:
            arm = sim.nominal[s]
            G[s] = grav(arm.model, arm.data, q[s])
        return G

    def law(F_: Any, I_: Any, P_: Any, M0: Any, M1: Any, h0: Any, h1: Any, ZW: Any) -> None:
        kernel.begin(F, I, P, O)
        if recover and not safe[0]:
            assert floor is not None  # recover needs one
            for s in sides:
                floors[s] = floor(sim.dt, f["xi"][s], f["dxi"][s], lp[s], ctl.work[s])
            kernel.recover(F, I, P, O)
        if sim.side is not None and safe[0]:
            kernel.safe(F, P, O, h0, h1)  # h is G_o under the safe law
        else:
            inp.t = sim.t
            if "M" in needs:
                mats[0], mats[1] = M0, M1
                inp.M = mats
            inp.h = np.stack((h0, h1)) if uses_h else None
            inp.G = (gravity() if uses_h else np.stack((h0, h1))) if uses_g else None
            out = np.asarray(ctl.torque(inp), dtype=float)
            if out.shape != (2, n):
                raise ConfigError(f"{ctl.name}.torque() must return (2, {n}), got {out.shape}")
            for s in sides:
                tau[s] = out[s]
        kernel.end(F, I, P, O)

    return law


def both_stepper(sim: Any, fns: Kernels) -> Callable[[], np.ndarray]:
    F, I, P = sim.F, sim.I, sim._params
    q, dq, u, row = sim._f["q"], sim._f["dq"], sim._f["u"], sim.row
    q0, q1, dq0, dq1, u0, u1 = q[0], q[1], dq[0], dq[1], u[0], u[1]
    (m0, d0), (m1, d1) = ((m.model, m.data) for m in sim.nominal)
    (a0, e0), (a1, e1) = ((m.model, m.data) for m in sim.actual)
    fd0, fd1 = (  # pinocchio's ABA has no mimic joints: such an arm solves with M
        (lambda q, dq, u, m=m: m.forward_dynamics(q, dq, u)) if m._has_mimic else None
        for m in sim.actual
    )
    crba, nle, grav, aba = dynamics(sim)
    finish = fns.finish
    ctl = sim.controller
    ZW = ctl.zw
    uses_m, uses_h = "M" in ctl.needs, "h" in ctl.needs
    dummy = np.zeros((sim.n, sim.n))
    ee_p, ee_J = sim._f["ee_p"], sim._f["ee_J"]
    handle, wall = sim._handle_active, sim.environment.wall
    cart = sim.human.spec.at_end_effector  # F_h = J^T f needs the master's J too
    ends = ctl.ports and "X" in ctl.needs  # a law that reads both end effectors
    cart, wall = cart or ends, wall or ends
    nom_m, act_s = sim.nominal[0], sim.actual[1]
    refill = refill_for(sim)
    control = numpy_law(sim, fns) if fns.control is None else fns.control

    def step() -> np.ndarray:
        if handle[0] or cart:
            ee_p[0], ee_J[0] = nom_m.ee_position(q0), nom_m.ee_jacobian(q0)
        if wall:
            ee_p[1], ee_J[1] = act_s.ee_position(q1), act_s.ee_jacobian(q1)
        if uses_m:
            M0, M1 = crba(m0, d0, q0), crba(m1, d1, q1)
        else:
            M0 = M1 = dummy
        if uses_h:
            control(F, I, P, M0, M1, nle(m0, d0, q0, dq0), nle(m1, d1, q1, dq1), ZW)
        else:
            control(F, I, P, M0, M1, grav(m0, d0, q0), grav(m1, d1, q1), ZW)
        ddq0 = aba(a0, e0, q0, dq0, u0) if fd0 is None else fd0(q0, dq0, u0)
        ddq1 = aba(a1, e1, q1, dq1, u1) if fd1 is None else fd1(q1, dq1, u1)
        done = finish(F, I, P, ddq0, ddq1)
        if done:
            refill(done)
        return row

    return step


def side_stepper(sim: Any, fns: Kernels) -> Callable[[], np.ndarray]:
    """The step of one side: pinocchio for the own arm only (the kernel reads nothing of
    the other arm's slots), G_o instead of h under the safe law."""
    assert sim._params is not None and sim._offsets is not None
    own = sim.side
    F, I, P = sim.F, sim.I, sim._params
    q, dq, u, row = sim._f["q"][own], sim._f["dq"][own], sim._f["u"][own], sim.row
    nominal, actual = sim.nominal[own], sim.actual[own]
    m, d = nominal.model, nominal.data
    a, ad = actual.model, actual.data
    crba, nle, grav, aba = dynamics(sim)
    if actual._has_mimic:  # pinocchio's ABA has no mimic joints: such an arm solves with M
        forward = actual.forward_dynamics
    else:
        forward = lambda q, dq, u: aba(a, ad, q, dq, u)  # noqa: E731
    finish = fns.finish
    ctl = sim.controller
    ZW = ctl.zw
    uses_m, uses_h = "M" in ctl.needs, "h" in ctl.needs
    dummy = np.zeros((sim.n, sim.n))
    zeros = np.zeros(sim.n)
    ee_p, ee_J = sim._f["ee_p"], sim._f["ee_J"]
    handle, wall = sim._handle_active, sim.environment.wall
    ends = ctl.ports and "X" in ctl.needs  # the own end effector for the law
    cart = sim.human.spec.at_end_effector or ends
    wall = wall or ends
    safe = sim._link_safe
    refill = refill_for(sim)
    control = numpy_law(sim, fns) if fns.control is None else fns.control

    def step() -> np.ndarray:
        if own == 0 and (handle[0] or cart):
            ee_p[0], ee_J[0] = nominal.ee_position(q), nominal.ee_jacobian(q)
        if own == 1 and wall:
            ee_p[1], ee_J[1] = actual.ee_position(q), actual.ee_jacobian(q)
        if safe[0]:
            g = grav(m, d, q)
            control(F, I, P, dummy, dummy, g, g, ZW)
        else:
            M = crba(m, d, q) if uses_m else dummy
            h = nle(m, d, q, dq) if uses_h else grav(m, d, q)
            control(F, I, P, M, M, h, h, ZW)
        ddq = forward(q, dq, u)
        done = finish(F, I, P, ddq if own == 0 else zeros, zeros if own == 0 else ddq)
        if done:
            refill(done)
        return row

    return step


def refill_for(sim: Any) -> Callable[[int], None]:
    """What a step does when :func:`~teleop_live.engine.kernel.step.finish_step` returns
    non-zero: 1, the step diverged; 2, the channel's random blocks run low (refilled now, so the
    draws are those of a refill at the start of the next step)."""
    channel = sim.channel
    stream = channel.stream
    stream.refill_if_low(*channel.draws_per_step())  # the state may have been restored

    def refill(code: int) -> None:
        if code == 1:
            raise sim._diverged(sim.t)
        stream.refill_if_low(*channel.draws_per_step())  # the counts the packing used

    return refill
