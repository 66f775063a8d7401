"""How much hand the barrier law holds, and reaching gains sized from the arm to hold it.

The hand on the master
----------------------
A person's torque F_h on the master is not in (16): with the nominal model exact it enters
the transformed error as a disturbance, xi'' = v + M_o^-1 F_h / k + ..., so on joint j the
law must find an acceleration d_j = F_h,j / M_o,jj (a push on that joint, the others held by
the law) from its reaching terms. At rest (xi' = 0) the surface is s = lambda(xi) and
tau1 = M_o v gives

    A(x) = k_inf K1 lambda(x)                 (the acceleration held at |xi| = x)         (H1)

while the sampled loop integrates (16) only down to the floor D_f(x) of
:func:`teleop_live.maths.barrier.barrier_floor`, which grows with K1 and with lambda (its barrier
terms scale with xi^T s / D). The hand is held inside the envelope without recovery when some
x < 1 has A(x) >= d_j with D = 1 - x^2 at least :data:`FLOOR_MARGIN` (3) floors there:

    F_max,j = A_max M_o,jj,         A_max = max { A(x) : 1 - x^2 >= 3 D_f(x) }           (H2)

A_max depends only on the gains, k_inf and dt: at 1 kHz and k_inf = 0.05 rad it is 20 rad/s^2
with the defaults (K1 = 100, a1 = a2 = 2); at K1 = 250 it is about 390 rad/s^2 with the surface
10 times steeper, 790 at 30 times and 850 at 40 times, where it peaks: steeper still, the floor
eats the envelope (at 60 times it is back to 810). A wrist of 3e-4 kg m^2 (the UR5e's last
joint) under 0.2 N m needs 670 rad/s^2, held with the surface 30 times steeper; the xArm7's
lightest joint needs 1430, beyond what a 1 kHz loop holds by the law at this envelope.

The torque limit bounds it too: |tau_j| <= limit_j, so F_max,j <= limit_j minus what gravity
and the motion take.

The reaching gains from the arm
-------------------------------
:func:`hold_gains` raises K1 and scales the surface slopes (a1, a2 together, so lambda's shape
is kept) to the smallest pair on a grid whose A_max (H2) holds ``hold`` N m on every joint of
both arms, from the nominal inertia at the initial pose. Gains that already hold it are kept
as given; if no pair on the grid holds it the given gains are kept too (steeper gains that do
not hold only raise the floor) and the shortfall is reported (:class:`Holding`). Raising K1
and a1, a2 keeps (16) and its finite-time argument unchanged: they are the law's own gains,
positive as Theorem 1 asks, only chosen from the arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from teleop_live.maths.barrier import C_VELOCITY, D_TINY

FLOOR_MARGIN = 3.0
"""The hold point must have D at least this many times the barrier floor (H2)."""
K1_STEPS = (1.0, 1.5, 2.0, 2.5)
"""K1 tried, as multiples of the given K1 (capped at K1_CAP_DT / dt)."""
SLOPE_STEPS = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 13.0, 16.0, 20.0, 25.0, 30.0, 40.0)
"""Surface slopes tried, as multiples of the given a1 and a2 (up to 40: A_max peaks there at
the defaults, module docstring)."""
K1_CAP_DT = 0.25
"""dt K1 never exceeds this (half the velocity budget of :data:`barrier.C_VELOCITY`)."""
X_GRID = np.linspace(0.05, 0.99, 95)
"""The |xi| at which (H1) and the floor are evaluated."""


@dataclass(frozen=True)
class Holding:
    """What the reaching gains hold on an arm (:func:`hold_gains`)."""

    K1: float
    """The reaching gain used, 1/s."""
    a1: float
    """The surface's a1 used, 1/s."""
    a2: float
    """The surface's a2 used, 1/s."""
    accel: float
    """A_max of (H2) with these gains, rad/s^2."""
    need: float
    """The acceleration ``hold`` asks on the weakest joint, rad/s^2."""
    capacity: np.ndarray
    """F_max of (H2) per side and joint, (2, n), N m (the torque limit included)."""
    raised: bool
    """Whether the gains differ from the given ones."""

    @property
    def holds(self) -> bool:
        """Whether ``hold`` is held on every joint."""
        return self.accel >= self.need

    def note(self, hold: float) -> str:
        """One line for the user: what was chosen and what the arm holds."""
        weakest = float(self.capacity.min())
        if self.holds:
            what = "raised to" if self.raised else "as given:"
            return (
                f"reaching gains {what} K1 = {self.K1:g}, a1 = {self.a1:g}, a2 = {self.a2:g} "
                f"(hold {hold:g} N m per joint; the weakest joint holds {weakest:.3g} N m)"
            )
        return (
            f"the barrier law cannot hold {hold:g} N m of hand on every joint of this arm at "
            f"this step: the weakest joint holds {weakest:.3g} N m (needs {self.need:.0f} "
            f"rad/s^2, at most {self.accel:.0f}); a harder push is held by the recovery"
        )


def rest_floor(x: np.ndarray, K1: float, a1: float, a2: float, g1: float, g2: float,
               mu: float, dt: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`teleop_live.maths.barrier.barrier_floor` of one joint at rest (xi = x > 0, xi' = 0),
    for an array of x at once: there xi^T xi' = 0 and xi'^T s = 0, so the position term
    vanishes and the floor is dt x lambda(x) / max(C_VELOCITY - dt (K1 + lambda'(x)),
    0.1 C_VELOCITY). Returns (floor, lambda(x))."""
    k1 = (2.0 - g2) * mu ** (g2 - 1.0)  # (14)
    k2 = (g2 - 1.0) * mu ** (g2 - 2.0)
    outside = x > mu
    beta = np.where(outside, np.maximum(x, mu) ** g2, k1 * x + k2 * x * x)
    dbeta = np.where(outside, g2 * np.maximum(x, mu) ** (g2 - 1.0), k1 + 2.0 * k2 * x)
    lam_x = a1 * x**g1 + a2 * beta
    dlam_x = a1 * g1 * x ** (g1 - 1.0) + a2 * dbeta
    room = np.maximum(C_VELOCITY - dt * (K1 + dlam_x), 0.1 * C_VELOCITY)
    return np.maximum(dt * x * lam_x / room, D_TINY), lam_x


def holding_accel(K1: float, a1: float, a2: float, g1: float, g2: float, mu: float,
                  k_inf: float, dt: float) -> float:  # fmt: skip
    """A_max of (H2): the largest static acceleration held with D >= FLOOR_MARGIN floors."""
    floor, lam_x = rest_floor(X_GRID, K1, a1, a2, g1, g2, mu, dt)
    ok = 1.0 - X_GRID * X_GRID >= FLOOR_MARGIN * floor
    if not ok[0]:
        return 0.0
    last = int(np.argmin(ok)) if not ok.all() else ok.size  # the first x that fails, or all
    return float(k_inf * K1 * lam_x[:last].max())


def hold_gains(gains, hold: float, mass: np.ndarray, k_inf: float, dt: float,
               limit: np.ndarray | None) -> Holding:  # fmt: skip
    """The reaching gains (K1, a1, a2) that hold ``hold`` N m on every joint (module
    docstring). ``gains`` has K1, a1, a2, g1, g2, mu (SlidingGains); ``mass`` is each arm's
    nominal M_o at its initial pose, (2, n, n); ``limit`` the torque limit in force, (2, n)."""
    inv_diag = 1.0 / np.array([np.diag(M) for M in mass])  # (2, n): 1 / M_o,jj
    need = hold * float(inv_diag.max())
    K1_cap = K1_CAP_DT / dt

    def holding(K1: float, a1: float, a2: float, accel: float, raised: bool) -> Holding:
        cap = accel / inv_diag
        if limit is not None:
            cap = np.minimum(cap, limit)
        return Holding(K1, a1, a2, accel, need, cap, raised)

    g = gains
    given = holding_accel(g.K1, g.a1, g.a2, g.g1, g.g2, g.mu, k_inf, dt)
    if given >= need or hold <= 0.0:
        return holding(g.K1, g.a1, g.a2, given, False)
    for slope in SLOPE_STEPS:  # the smallest change first: slopes, then K1, grow together
        for k1 in K1_STEPS:
            K1 = min(g.K1 * k1, max(K1_cap, g.K1))
            a1, a2 = g.a1 * slope, g.a2 * slope
            accel = holding_accel(K1, a1, a2, g.g1, g.g2, g.mu, k_inf, dt)
            if accel >= need:
                return holding(_round(K1), _round(a1), _round(a2), accel, True)
    return holding(g.K1, g.a1, g.a2, given, False)


def _round(x: float) -> float:
    """Three significant digits (the gains a user reads back)."""
    return float(f"{x:.3g}") if math.isfinite(x) else x
