"""Where the compiled step finds everything: state blocks, scratch, and packed parameters.

Pure Python (no numba), so :mod:`teleop_live.sim` can lay its state out without compiling.

- ``F`` (float64) and ``I`` (int64) hold the loop's persistent state (:func:`float_blocks`,
  :data:`INT_BLOCKS`) followed by the kernel's scratch (per-step temporaries, so the compiled
  step allocates nothing);
- ``P`` (float64) holds the configuration (gains, envelope, channel, plant, human, wall),
  packed by :func:`pack` whenever it changes (a command), never in the loop;
- ``O`` (int64) is the table of offsets of every block of ``F``, ``I`` and ``P``, in the
  order of :data:`F_SLOTS`, :data:`I_SLOTS` and :data:`P_SLOTS`; the kernel indexes it with
  the slot constants below.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from teleop_live.channel import INT_BLOCKS as CHANNEL_INT_BLOCKS
from teleop_live.channel import state_blocks as channel_blocks
from teleop_live.samples import row_width
from teleop_live.state import Layout

if TYPE_CHECKING:
    from teleop_live.sim import Simulation

NN_MAX = 1000
"""Most RBF neurons a law may have (SlidingGains.neurons is validated against it)."""


def float_blocks(n: int, capacity: int) -> list[tuple[str, tuple[int, ...]]]:
    """The float state and scratch of a loop with n joints and a channel history."""
    state = [
        ("q", (2, n)), ("dq", (2, n)), ("ddq", (2, n)), ("ddq_sent", (2, n)),
        ("row", (row_width(n),)),
        ("k0_force", (2, 2, n)), ("t0_force", (2, 2, n)),
        ("ages", (2,)), ("age_jump_t", (2,)),
        ("fh_cart", (3,)), ("fe_cart", (3,)),
        ("extra_fh", (n,)), ("handle_target", (3,)), ("handle_stiffness", (1,)),
        ("W_hat", (2 * NN_MAX * n,)), ("psi", (2,)),
        # inputs the Python side fills from pinocchio when needed: the master's nominal end
        # effector (handle spring) and the slave's actual one (wall), position and Jacobian
        ("ee_p", (2, 3)), ("ee_J", (2, 3, n)),
        ("u", (2, n)),  # output: the plant's input torque
    ]  # fmt: skip
    scratch = [
        ("other", (2, 3 * n)), ("e", (2, n)), ("de", (2, n)),
        ("kk", (3, 2, 2, n)), ("kc", (2, 2, n)),
        ("k_act", (3, 2, n)), ("xi", (2, n)), ("dxi", (2, n)),
        ("s", (2, n)), ("dl", (2, n)), ("lam", (2, n)), ("v", (2, n)), ("w", (2, n)),
        ("tau", (2, n)), ("ext", (2, n)), ("B", (2, n)),
        ("phi", (2, NN_MAX)), ("X", (2, 3 * n)),
        ("Minv", (2, n, n)), ("chol", (n, n)), ("vec", (n,)), ("vec2", (n,)),
        ("side_scalars", (2, 8)),
    ]  # fmt: skip
    return state + channel_blocks(n, capacity) + scratch


SCRATCH = frozenset(
    ("other", "e", "de", "kk", "kc", "k_act", "xi", "dxi", "s", "dl", "lam", "v", "w", "tau",
     "ext", "B", "phi", "X", "Minv", "chol", "vec", "vec2", "side_scalars", "ee_p", "ee_J",
     "u")
)  # fmt: skip
"""Blocks of F that only the kernel writes, within a step (not state)."""


INT_BLOCKS: list[tuple[str, tuple[int, ...]]] = [
    ("k", (1,)),
    ("violation_samples", (2,)), ("in_violation", (2,)),
    ("recoveries", (2,)), ("recovering", (2,)), ("clipped", (2,)), ("started", (2,)),
    ("barrier_clamps", (2,)), ("robust_capped", (2,)),
    ("handle_active", (1,)), ("script_on", (1,)),
    ("link_safe", (1,)),  # one side of a split: 1 while its link is down (the safe law acts)
    *CHANNEL_INT_BLOCKS,
]  # fmt: skip

F_SLOTS = (
    "q", "dq", "ddq", "ddq_sent", "row", "k0_force", "t0_force", "ages", "age_jump_t",
    "fh_cart", "fe_cart", "extra_fh", "handle_target", "handle_stiffness", "W_hat", "psi",
    "ee_p", "ee_J", "u", "ring", "slewed", "target", "walk", "walk_t", "rand_u", "rand_z",
    "other", "e", "de", "kk", "kc", "k_act", "xi", "dxi", "s", "dl", "lam", "v", "w", "tau",
    "ext", "B", "phi", "X", "Minv", "chol", "vec", "vec2", "side_scalars", "stamp",
)  # fmt: skip
I_SLOTS = (
    "k", "violation_samples", "in_violation", "recoveries", "recovering", "clipped",
    "started", "barrier_clamps", "robust_capped", "handle_active", "script_on", "last", "rand",
    "newest", "link_safe",
)  # fmt: skip

#: Scalars at the start of P, by name; the kernel reads P[O[P_SCALARS] + index].
SCALARS = (
    "dt", "n", "law", "safe", "recover", "margin", "env_t0", "torque_limit", "accel_alpha",
    "a1", "a2", "g1", "g2", "mu", "K1", "K2", "rho", "Pi", "delta2", "delta3", "neurons",
    "pd_Kp", "pd_B", "pdd_Kp", "pdd_Kd", "pdd_Kdis", "pdd_Peps",
    "dist_active", "dist_omega",
    "human_kind", "human_frequency", "op_offset", "op_amplitude", "op_omega", "op_kp",
    "op_kd", "knots",
    "wall", "wall_stiffness", "wall_damping",
    "max_delay", "capacity", "jitter_m", "jitter_s", "loss_m", "loss_s", "rate_m", "rate_s",
    "kind_m", "value_m", "amplitude_m", "frequency_m", "step_m", "lower_m", "upper_m",
    "kind_s", "value_s", "amplitude_s", "frequency_s", "step_s", "lower_s", "upper_s",
    "c_velocity", "c_position", "a_max", "d_tiny", "d_min", "delay_window", "draws",
    "effort_active", "stops_active",
    "side", "window", "safe_B",  # one side of a split (side -1: both arms, the single process)
)  # fmt: skip
LAWS = ("proposed", "nftsm", "p_d", "pd_d")
HUMAN_KINDS = ("none", "constant", "profile", "sine", "operator")
DELAY_KINDS = ("constant", "sine", "random_walk")


def param_blocks(n: int, neurons: int, knots: int) -> list[tuple[str, tuple[int, ...]]]:
    return [
        ("scalars", (len(SCALARS),)),
        ("k0", (2, 2, n)), ("k_inf", (2, 2, n)), ("l", (2, 2, n)),
        ("centres", (max(neurons, 1), 3 * n)), ("inv_two_b2", (3 * n,)),
        ("gamma", (2,)), ("delta1", (2,)),
        ("viscous", (n,)), ("coulomb", (n,)), ("dist_amplitude", (n,)), ("phase", (2, n)),
        ("human_force", (n,)), ("times", (max(knots, 1),)), ("forces", (max(knots, 1), n)),
        ("wall_point", (3,)), ("wall_normal", (3,)), ("rest", (2, 3 * n)),
        ("effort", (2, n)), ("stop_lower", (2, n)), ("stop_upper", (2, n)),
        ("stop_k", (2, n)), ("stop_c", (2, n)),
    ]  # fmt: skip


P_SLOTS = (
    "scalars", "k0", "k_inf", "l", "centres", "inv_two_b2", "gamma", "delta1", "viscous",
    "coulomb", "dist_amplitude", "phase", "human_force", "times", "forces", "wall_point",
    "wall_normal", "rest", "effort", "stop_lower", "stop_upper", "stop_k", "stop_c",
)  # fmt: skip


def f_slot(name: str) -> int:
    """Index in O of the F block ``name``."""
    return F_SLOTS.index(name)


def i_slot(name: str) -> int:
    return len(F_SLOTS) + I_SLOTS.index(name)


def p_slot(name: str) -> int:
    return len(F_SLOTS) + len(I_SLOTS) + P_SLOTS.index(name)


def scalar(name: str) -> int:
    return SCALARS.index(name)


def offsets(f: Layout, i: Layout, p: Layout) -> np.ndarray:
    """The offsets table O: F slots, then I slots, then P slots."""
    return np.concatenate([f.table(F_SLOTS), i.table(I_SLOTS), p.table(P_SLOTS)])


def pack(sim: Simulation) -> tuple[Layout, np.ndarray]:
    """The configuration of ``sim`` as (layout, P) for the kernel."""
    from teleop_live.barrier import A_MAX, C_POSITION, C_VELOCITY, D_TINY
    from teleop_live.controllers.proposed import D_MIN
    from teleop_live.recovery import DELAY_WINDOW
    from teleop_live.state import DRAWS_PER_STEP

    n = sim.n
    ctl = sim.controller
    g: Any = ctl.gains
    nn = getattr(ctl, "nn", None)
    human = sim.human
    knots = len(human.spec.times) if human.kind == "profile" else 0
    layout = Layout(param_blocks(n, nn.centres.shape[0] if nn is not None else 1, knots))
    P = np.zeros(layout.size)
    v = layout.views(P)
    s: dict[str, float] = {name: 0.0 for name in SCALARS}
    ch = sim.channel
    env = sim.scenario.environment
    dist = sim.disturbance
    limited = bool(np.isfinite(sim.stops.lower).any() or np.isfinite(sim.stops.upper).any())
    s.update(
        dt=sim.dt, n=n, law=LAWS.index(ctl.name), safe=float(ctl.safe),
        recover=float(sim.recovering_enabled), margin=sim.recovery_margin, env_t0=sim.env_t0,
        torque_limit=sim.torque_limit, accel_alpha=sim.accel_alpha,
        dist_active=float(dist.active), dist_omega=dist.omega,
        human_kind=HUMAN_KINDS.index(human.kind), human_frequency=human.spec.frequency,
        op_offset=human.spec.offset, op_amplitude=human.spec.amplitude,
        op_omega=human.spec.omega, op_kp=human.spec.kp, op_kd=human.spec.kd, knots=knots,
        wall=float(env.wall), wall_stiffness=env.stiffness, wall_damping=env.damping,
        max_delay=ch.max_delay, capacity=ch.capacity,
        jitter_m=ch.jitter[0], jitter_s=ch.jitter[1], loss_m=ch.loss[0], loss_s=ch.loss[1],
        rate_m=ch.max_rate[0], rate_s=ch.max_rate[1],
        c_velocity=C_VELOCITY, c_position=C_POSITION, a_max=A_MAX, d_tiny=D_TINY,
        d_min=D_MIN, delay_window=DELAY_WINDOW, draws=DRAWS_PER_STEP,
        effort_active=float(sim.effort_limit is not None),
        stops_active=float(limited),
        side=-1.0 if sim.side is None else float(sim.side), window=ch.window,
        safe_B=sim.safe_damping,
    )  # fmt: skip
    for d, tag in ((0, "m"), (1, "s")):
        spec = ch.specs[d]
        s[f"kind_{tag}"] = DELAY_KINDS.index(spec.kind)
        for key in ("value", "amplitude", "frequency", "step", "lower", "upper"):
            s[f"{key}_{tag}"] = getattr(spec, key)
    if ctl.name in ("proposed", "nftsm"):
        for key in ("a1", "a2", "g1", "g2", "mu", "K1", "K2", "rho", "Pi", "delta2", "delta3"):
            s[key] = getattr(g, key)
        s["neurons"] = g.neurons
        assert nn is not None
        v["centres"][:] = nn.centres
        v["inv_two_b2"][:] = nn.inv_two_b2
        v["gamma"][:] = nn.gamma
        v["delta1"][:] = nn.delta1
    elif ctl.name == "p_d":
        s["pd_Kp"], s["pd_B"] = g.Kp, g.B
    else:
        s["pdd_Kp"], s["pdd_Kd"], s["pdd_Kdis"], s["pdd_Peps"] = g.Kp, g.Kd, g.Kdis, g.Peps
    v["scalars"][:] = [float(s[name]) for name in SCALARS]
    v["k0"][:], v["k_inf"][:], v["l"][:] = sim.k0, sim.k_inf, sim.l
    v["viscous"][:], v["coulomb"][:] = dist.viscous, dist.coulomb
    v["dist_amplitude"][:], v["phase"][:] = dist.amplitude, dist.phase
    if human.kind in ("constant", "sine"):
        v["human_force"][:] = human.force
    if human.kind == "profile":
        v["times"][:] = human.times
        v["forces"][:] = human.forces
    v["wall_point"][:] = env.point
    normal = np.asarray(env.normal, dtype=float)
    v["wall_normal"][:] = normal / np.linalg.norm(normal)
    v["rest"][:] = ch.rest
    v["effort"][:] = np.inf if sim.effort_limit is None else sim.effort_limit
    stops = sim.stops
    v["stop_lower"][:], v["stop_upper"][:] = stops.lower, stops.upper
    v["stop_k"][:], v["stop_c"][:] = stops.stiffness, stops.damping
    return layout, P
