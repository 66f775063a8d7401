"""The packing: a simulation's configuration as the flat parameter array P that the step
reads (its layout in :mod:`teleop_live.engine.kernel.slots`).

One function of the simulation's configuration (the law and its gains, the scenario's
human, environment, channel, disturbance and joint stops); it changes nothing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from teleop_live.core.blocks import Layout
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import JITTER_DISTS, LOSS_MODELS
from teleop_live.engine.kernel.slots import SCALARS, param_blocks
from teleop_live.maths.recovery import DELAY_WINDOW
from teleop_live.spec.channel import DELAY_KINDS
from teleop_live.spec.scenario import HUMAN_KINDS, PROFILE_KINDS


def _sensor(sim: Any) -> dict[str, float]:
    """The port force sensor's scalars (scenario ``[sensor]``)."""
    sensor = sim.scenario.sensor
    dt = sim.dt
    fc, rate = sensor.cutoff, sensor.rate
    return dict(
        sense_noise=sensor.noise, sense_bias=sensor.bias,
        sense_alpha=1.0 if fc <= 0.0 else dt / (dt + 1.0 / (2.0 * math.pi * fc)),
        sense_every=1.0 if rate <= 0.0 else float(max(1, round(1.0 / (rate * dt)))),
        sense_seed=float(sim.scenario.sim.seed % (1 << 32)),
    )  # fmt: skip


def pack(sim: Any) -> tuple[Layout, np.ndarray]:
    """The configuration of ``sim`` (a :class:`~teleop_live.engine.simulation.Simulation`;
    not imported here: the simulation imports this module) as (layout, P) for the step
    (teleop_live/engine/kernel/slots.py): every scalar and block the step reads that no
    step changes. Packed whenever a command changes the configuration, never in the loop."""
    n = sim.n
    ctl = sim.controller
    law = np.ascontiguousarray(ctl.params(), dtype=float)
    if law.ndim != 2 or law.shape[0] != 2:
        raise ConfigError(f"{ctl.name}.params() must be (2, m), got shape {law.shape}")
    human = sim.human
    knots = len(human.spec.times) if human.kind in PROFILE_KINDS else 0
    ch = sim.channel
    room = ch.width - 3 * n
    traces = [len(spec.times) if spec.kind == "trace" else 0 for spec in ch.specs]
    tones = human.omegas.size if human.kind == "multisine" else 0
    layout = Layout(param_blocks(n, law.shape[1], knots, room, max(traces), tones))
    P = np.zeros(layout.size)
    v = layout.views(P)
    s: dict[str, float] = {name: 0.0 for name in SCALARS}
    lag = ctl.reference_lag()
    uniforms, normals = ch.draws_per_step()
    env = sim.environment  # the wall in force (Simulation.set_wall)
    dist = sim.disturbance
    stops = sim.stops
    limited = bool(np.isfinite(stops.lower).any() or np.isfinite(stops.upper).any())
    s.update(
        dt=sim.dt, n=n, law_m=law.shape[1], recover=float(sim.recovering_enabled),
        margin=sim.recovery_margin, env_t0=sim.env_t0, torque_limit=sim.torque_limit,
        accel_alpha=sim.accel_alpha,
        dist_active=float(dist.active), dist_omega=dist.omega,
        human_kind=HUMAN_KINDS.index(human.kind), human_frequency=human.spec.frequency,
        op_offset=human.spec.offset, op_amplitude=human.spec.amplitude,
        op_omega=human.spec.omega, op_kp=human.spec.kp, op_kd=human.spec.kd, knots=knots,
        wall=float(env.wall), wall_stiffness=env.stiffness, wall_damping=env.damping,
        max_delay=ch.max_delay, capacity=ch.capacity,
        jitter_m=ch.jitter[0], jitter_s=ch.jitter[1], loss_m=ch.loss[0], loss_s=ch.loss[1],
        rate_m=ch.max_rate[0], rate_s=ch.max_rate[1],
        delay_window=DELAY_WINDOW, draws=uniforms,
        effort_active=float(sim.effort_limit is not None), stops_active=float(limited),
        tones=tones, human_space=float(human.kind == "multisine" and human.spec.at_end_effector),
        side=-1.0 if sim.side is None else float(sim.side), window=ch.window,
        safe_B=sim.safe_damping,
        law_z=ctl.z.shape[1], law_w=ctl.work.shape[1],
        rand_u_low=ch.stream.U.size - uniforms, rand_z_low=ch.stream.Z.size - normals,
        ref_lag=lag, ref_decay=math.exp(-sim.dt / lag) if lag > 0.0 else 0.0,
        ports=float(ctl.ports), width=ch.width, payload=sim.payload,
        sense_ee=float(ctl.ports and "X" in ctl.needs),
        **_sensor(sim),
    )  # fmt: skip
    for d, tag in ((0, "m"), (1, "s")):
        spec = ch.specs[d]
        s[f"kind_{tag}"] = DELAY_KINDS.index(spec.kind)
        for key in ("value", "amplitude", "frequency", "step", "lower", "upper"):
            s[f"{key}_{tag}"] = getattr(spec, key)
        link = ch.links[d]
        s[f"loss_model_{tag}"] = LOSS_MODELS.index(link.loss_model)
        s[f"jitter_dist_{tag}"] = JITTER_DISTS.index(link.jitter_dist)
        for key in ("ge_p", "ge_r", "ge_loss_good", "ge_loss_bad", "jitter_alpha"):
            s[f"{key}_{tag}"] = getattr(link, key)
        s[f"trace_knots_{tag}"] = traces[d]
    v["scalars"][:] = [float(s[name]) for name in SCALARS]
    v["k0"][:], v["k_inf"][:], v["l"][:] = sim.k0, sim.k_inf, sim.l
    v["law"][:, : law.shape[1]] = law
    v["viscous"][:], v["coulomb"][:] = dist.viscous, dist.coulomb
    v["dist_amplitude"][:], v["phase"][:] = dist.amplitude, dist.phase
    if human.kind in ("constant", "sine"):
        v["human_force"][:] = human.force
    if human.kind == "profile":
        v["times"][:] = human.times
        v["forces"][:] = human.forces
    if human.kind == "cartesian_profile":
        v["times"][:] = human.times
        v["cart_forces"][:] = human.cartesian_forces
    if human.kind == "multisine":
        v["tones"][:, 0], v["tones"][:, 1] = human.omegas, human.phis
        v["human_bias"][: human.bias.size] = human.bias
        if not human.spec.at_end_effector:
            v["human_force"][:] = human.force
    v["human_cart"][:] = human.cartesian
    v["wall_point"][:] = env.point
    normal = np.asarray(env.normal, dtype=float)
    v["wall_normal"][:] = normal / np.linalg.norm(normal)
    v["rest"][:] = ch.rest
    v["effort"][:] = np.inf if sim.effort_limit is None else sim.effort_limit
    v["stop_lower"][:], v["stop_upper"][:] = stops.lower, stops.upper
    v["stop_k"][:], v["stop_c"][:] = stops.stiffness, stops.damping
    for d, spec in enumerate(ch.specs):
        if spec.kind == "trace":
            v["trace_t"][d, : traces[d]] = spec.times
            v["trace_d"][d, : traces[d]] = spec.delays
    return layout, P
