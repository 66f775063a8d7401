"""Where the compiled step finds everything: state blocks, scratch, and packed parameters.

Pure Python (no numba), so :mod:`teleop_live.engine.simulation` can lay its state out without
compiling.

- ``F`` (float64) and ``I`` (int64) hold the loop's persistent state (:func:`float_blocks`,
  :data:`INT_BLOCKS`) followed by the kernel's scratch (per-step temporaries, so the compiled
  step allocates nothing);
- ``P`` (float64) holds the configuration (the law's packed parameters, envelope, channel,
  plant, human, wall), packed by :meth:`teleop_live.engine.simulation.Simulation` whenever it
  changes (a command), never in the loop;
- ``O`` (int64) is the table of offsets of every block of ``F``, ``I`` and ``P``, in the
  order of :data:`F_SLOTS`, :data:`I_SLOTS` and :data:`P_SLOTS`; the kernel indexes it with
  the slot constants below.
"""

from __future__ import annotations

import numpy as np

from teleop_live.core.blocks import Layout
from teleop_live.spec.channel import INT_BLOCKS as CHANNEL_INT_BLOCKS
from teleop_live.spec.channel import state_blocks as channel_blocks
from teleop_live.spec.row import row_width


def float_blocks(n: int, capacity: int, payload: int = 0) -> list[tuple[str, tuple[int, ...]]]:
    """The float state and scratch of a loop with n joints and a channel history whose
    samples have room for ``payload`` floats of a law's payload."""
    state = [
        ("q", (2, n)), ("dq", (2, n)), ("ddq", (2, n)), ("ddq_sent", (2, n)),
        ("row", (row_width(n, payload, True),)),  # room for a law's ports (spec/row.py)
        ("k0_force", (2, 2, n)), ("t0_force", (2, 2, n)),
        ("ages", (2,)), ("age_jump_t", (2,)),
        ("fh_cart", (3,)), ("fe_cart", (3,)),
        ("extra_fh", (n,)), ("handle_target", (3,)), ("handle_stiffness", (1,)),
        # inputs the Python side fills from pinocchio when needed: the master's nominal end
        # effector (handle spring) and the slave's actual one (wall), position and Jacobian
        ("ee_p", (2, 3)), ("ee_J", (2, 3, n)),
        ("u", (2, n)),  # output: the plant's input torque
        # the lagged reference r of each receiving side (the reference lag; NaN: not yet
        # started, it starts at the delivered q_other(t - T))
        ("ref", (2, n)),
        # a law with ports: the payload each side sent at the last step (the channel carries
        # it with the sample), the port force sensor's filter and its output (joint space,
        # then at the end effector)
        ("sent", (2, max(payload, 1))),
        ("sense_filter", (2, n + 3)), ("sensed", (2, n + 3)),
    ]  # fmt: skip
    scratch = [
        ("other", (2, 3 * n + payload)), ("e", (2, n)), ("de", (2, n)),
        ("kk", (3, 2, 2, n)), ("kc", (2, 2, n)),
        ("k_act", (3, 2, n)), ("xi", (2, n)), ("dxi", (2, n)),
        ("tau", (2, n)), ("ext", (2, n)), ("B", (2, n)), ("floors", (2,)),
        ("side_scalars", (2, 8)),
        ("ls", (3 * max(n, 3) + 9,)),  # the sensor's least-norm solve: Q, then R
    ]  # fmt: skip
    return state + channel_blocks(n, capacity, payload) + scratch


SCRATCH = frozenset(
    ("other", "e", "de", "kk", "kc", "k_act", "xi", "dxi", "tau", "ext", "B", "floors",
     "side_scalars", "ee_p", "ee_J", "u", "ls")
)  # fmt: skip
"""Blocks of F that only the kernel writes, within a step (not state)."""


INT_BLOCKS: list[tuple[str, tuple[int, ...]]] = [
    # the offsets table O, first (the step's entry points find it at I[:N_OFFSETS]); a copy
    # of :func:`offsets`, written whenever the configuration is packed
    ("offsets", (0,)),  # sized below, once the slots are known
    ("k", (1,)),
    ("violation_samples", (2,)), ("in_violation", (2,)),
    ("recoveries", (2,)), ("recovering", (2,)), ("clipped", (2,)), ("started", (2,)),
    ("law_counts", (2, 2)),  # the law's counters c, per side (controllers/base.py)
    ("handle_active", (1,)), ("script_on", (1,)),
    ("link_safe", (1,)),  # one side of a split: 1 while its link is down (the safe law acts)
    *CHANNEL_INT_BLOCKS,
]  # fmt: skip

F_SLOTS = (
    "q", "dq", "ddq", "ddq_sent", "row", "k0_force", "t0_force", "ages", "age_jump_t",
    "fh_cart", "fe_cart", "extra_fh", "handle_target", "handle_stiffness",
    "ee_p", "ee_J", "u", "ref", "ring", "slewed", "target", "walk", "walk_t", "rand_u", "rand_z",
    "other", "e", "de", "kk", "kc", "k_act", "xi", "dxi", "tau", "ext", "B", "floors",
    "side_scalars", "stamp", "sent", "sense_filter", "sensed", "ls",
)  # fmt: skip
I_SLOTS = (
    "k", "violation_samples", "in_violation", "recoveries", "recovering", "clipped",
    "started", "law_counts", "handle_active", "script_on", "last", "rand",
    "newest", "link_safe", "ge_bad",
)  # fmt: skip

#: Scalars at the start of P, by name; the kernel reads P[O[P_SCALARS] + index].
SCALARS = (
    "dt", "n", "law_m", "recover", "margin", "env_t0", "torque_limit", "accel_alpha",
    "dist_active", "dist_omega",
    "human_kind", "human_frequency", "op_offset", "op_amplitude", "op_omega", "op_kp",
    "op_kd", "knots",
    "wall", "wall_stiffness", "wall_damping",
    "max_delay", "capacity", "jitter_m", "jitter_s", "loss_m", "loss_s", "rate_m", "rate_s",
    "kind_m", "value_m", "amplitude_m", "frequency_m", "step_m", "lower_m", "upper_m",
    "kind_s", "value_s", "amplitude_s", "frequency_s", "step_s", "lower_s", "upper_s",
    "delay_window", "draws",
    "effort_active", "stops_active",
    "side", "window", "safe_B",  # one side of a split (side -1: both arms, the single process)
    "law_z", "law_w",  # the sizes of a side's law state and scratch in the step's ZW
    "rand_u_low", "rand_z_low",  # past these draw indices, the channel's blocks are refilled
    "ref_lag", "ref_decay",  # beta of the reference lag, s (0: none), and exp(-dt / beta)
    # a law with ports (ports 1): the ring's sample width (3 n + room), the law's payload,
    # and the port sensor: noise (std), bias, filter coefficient, steps per sample, seed
    "ports", "width", "payload",
    "sense_noise", "sense_bias", "sense_alpha", "sense_every", "sense_seed", "sense_ee",
    # the channel's network models, per direction (spec/channel.py LinkModel): the loss model
    # (0 Bernoulli, 1 Gilbert-Elliott) and its chain, the jitter's distribution (0 uniform,
    # 1 normal, 2 Pareto) and shape, and the knots of a delay trace (kind 3)
    "loss_model_m", "loss_model_s", "ge_p_m", "ge_p_s", "ge_r_m", "ge_r_s",
    "ge_loss_good_m", "ge_loss_good_s", "ge_loss_bad_m", "ge_loss_bad_s",
    "jitter_dist_m", "jitter_dist_s", "jitter_alpha_m", "jitter_alpha_s",
    "trace_knots_m", "trace_knots_s",
    "tones", "human_space",  # the multisine hand: its tones, and 1 at the end effector
)  # fmt: skip


def param_blocks(
    n: int, law_m: int, knots: int, payload: int = 0, trace: int = 0, tones: int = 0
) -> list[tuple[str, tuple[int, ...]]]:
    """The blocks of P for n joints, a law with ``law_m`` parameters per side, a human
    force profile (joint or Cartesian) of ``knots`` knots, samples with room for
    ``payload`` floats, delay traces of at most ``trace`` knots and a multisine hand of
    ``tones`` tones."""
    return [
        ("scalars", (len(SCALARS),)),
        ("k0", (2, 2, n)), ("k_inf", (2, 2, n)), ("l", (2, 2, n)),
        ("law", (2, max(law_m, 1))),
        ("viscous", (n,)), ("coulomb", (n,)), ("dist_amplitude", (n,)), ("phase", (2, n)),
        ("human_force", (n,)), ("times", (max(knots, 1),)), ("forces", (max(knots, 1), n)),
        ("wall_point", (3,)), ("wall_normal", (3,)), ("rest", (2, 3 * n + payload)),
        ("effort", (2, n)), ("stop_lower", (2, n)), ("stop_upper", (2, n)),
        ("stop_k", (2, n)), ("stop_c", (2, n)), ("human_cart", (3,)),
        ("cart_forces", (max(knots, 1), 3)),  # cartesian_profile: f at each knot, N
        ("trace_t", (2, max(trace, 1))), ("trace_d", (2, max(trace, 1))),  # per direction
        ("tones", (max(tones, 1), 2)),  # multisine: omega_i (rad/s), phi_i (rad)
        ("human_bias", (max(n, 3),)),  # multisine: its constant term, N m or N
    ]  # fmt: skip


P_SLOTS = (
    "scalars", "k0", "k_inf", "l", "law", "viscous",
    "coulomb", "dist_amplitude", "phase", "human_force", "times", "forces", "wall_point",
    "wall_normal", "rest", "effort", "stop_lower", "stop_upper", "stop_k", "stop_c",
    "human_cart", "cart_forces", "trace_t", "trace_d", "tones", "human_bias",
)  # fmt: skip


N_OFFSETS = len(F_SLOTS) + len(I_SLOTS) + len(P_SLOTS)
"""The length of the offsets table O (and of I's first block, which holds it)."""
INT_BLOCKS[0] = ("offsets", (N_OFFSETS,))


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
