"""Recovery of the constraint after an excursion: the envelope re-seeded from the error.

Theorem 1 keeps every error inside its envelope only while the law has the authority the
barrier assumes. A push beyond the torque limit, a delay that jumps, or a step that crosses
the barrier in discrete time break that assumption, and from outside the envelope (16) has no
meaning (D <= 0). The method here is the restart of prescribed-performance control: when a
side's error reaches the barrier (D at or below the floor the sampled loop can integrate,
:func:`teleop_live.maths.barrier.barrier_floor`), its envelope is re-seeded so that the error sits
at ||xi|| <= ``margin`` again:

    k_j <- max(k_j(t), sqrt(n) |e_j| / margin)       for both bounds k_a, k_b of joint j   (R1)

and from there decays as (8) does, k(t') = (k_j - k_inf) exp(-l (t' - t)) + k_inf, towards
the same k_inf at the same rate l. Joints whose bound already holds the error keep their
envelope exactly ((8) is memoryless). The law stays (16) throughout, now on a feasible
constraint. The recovery ends once the error fits the configured envelope again with room,
||e / k_configured|| <= (1 + margin) / 2 (R2), 0.75 at the default margin: a band between the
re-seed (at the barrier) and the hand-back, so the two do not chatter, and D >= 0.44 on the
configured envelope when it is in force again.

Why this method: it keeps the barrier law and its Lyapunov function (a restart is a new
initial condition of Theorem 1, so the finite-time argument applies from there), the band
in force is explicit at every sample (recordings hold it, so xi = e / k still holds), and it
needs no second law. A hysteresis switch to (38) outside the envelope was the alternative:
(38) acts on the raw error with gains chosen for xi, its network's input w = M_o^-1 s differs
from (16)'s by the factor 1/(k D), so the learned weights do not carry over in either
direction, and it gives no constraint at all while it is in charge.
"""

from __future__ import annotations

from numba import njit

from teleop_live.core.jit import JIT
from teleop_live.core.params import RECOVERY_METHODS

METHODS = RECOVERY_METHODS
"""``[controller] recovery``: none (the paper's law as written) or reseed (the safe law + (R1))."""

CAUSES = ("delay_change", "saturation", "excursion")
"""Why a recovery started: the delivered delay jumped in the last DELAY_WINDOW s, the torque
limit clipped the side's torque at the previous step, or neither (a push, a disturbance)."""

DELAY_WINDOW = 0.25
"""A recovery that starts within this many seconds of a jump in the delivered delay is
attributed to the delay change, s."""


@njit(**JIT)
def reseed(k: float, e: float, root_n: float, margin: float) -> float:
    """(R1) for one bound of one joint: max(k(t), sqrt(n) |e| / margin)."""
    return max(k, root_n * abs(e) / margin)


@njit(**JIT)
def hand_back(margin: float) -> float:
    """The ||xi|| on the configured envelope below which a recovery ends (R2), (1 + margin) / 2."""
    return 0.5 * (1.0 + margin)


def cause(delay_jumped: bool, clipped: bool) -> str:
    """The cause recorded for a recovery (see :data:`CAUSES`)."""
    if delay_jumped:
        return "delay_change"
    if clipped:
        return "saturation"
    return "excursion"
