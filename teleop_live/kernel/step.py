"""The compiled step: one numba kernel for everything around the pinocchio calls.

:func:`control_step` does steps 1-5 of :mod:`teleop_live.sim` for both sides at once: the
channel's delivery (7), the errors, the envelope in force (8), the transformed errors
(9)-(11), the recovery of :mod:`teleop_live.recovery`, the law ((16)-(20), (38), P+d or PD+d,
with the safe form of :mod:`teleop_live.barrier`), the network and its adaptation (3)-(4),
(20), the torque limit, F_h, F_e and B(q', t), and the recorded row; it leaves the plant's
input torque in ``u``. Pinocchio's forward dynamics follows, then :func:`finish_step` checks
the accelerations, counts violations, pushes the sample into the channel and integrates.

The arithmetic follows the numpy reference (the modules named above) operation for
operation where it can; linear solves and library exp/pow may differ in the last bits, and
tests hold the two paths equal to 1e-12 per function and 1e-9 over whole runs. State lives
in F and I (teleop_live/state.py), parameters in P, offsets in O (teleop_live/kernel/layout.py);
nothing is allocated. Compiled code is cached on disk (numba ``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from teleop_live.kernel.layout import NN_MAX, f_slot, i_slot, p_slot, scalar

F_Q = f_slot("q")
F_DQ = f_slot("dq")
F_DDQ = f_slot("ddq")
F_DDQ_SENT = f_slot("ddq_sent")
F_ROW = f_slot("row")
F_K0_FORCE = f_slot("k0_force")
F_T0_FORCE = f_slot("t0_force")
F_AGES = f_slot("ages")
F_AGE_JUMP_T = f_slot("age_jump_t")
F_FH_CART = f_slot("fh_cart")
F_FE_CART = f_slot("fe_cart")
F_EXTRA_FH = f_slot("extra_fh")
F_HANDLE_TARGET = f_slot("handle_target")
F_HANDLE_STIFFNESS = f_slot("handle_stiffness")
F_W_HAT = f_slot("W_hat")
F_PSI = f_slot("psi")
F_EE_P = f_slot("ee_p")
F_EE_J = f_slot("ee_J")
F_U = f_slot("u")
F_RING = f_slot("ring")
F_SLEWED = f_slot("slewed")
F_TARGET = f_slot("target")
F_WALK = f_slot("walk")
F_WALK_T = f_slot("walk_t")
F_RAND_U = f_slot("rand_u")
F_RAND_Z = f_slot("rand_z")
F_OTHER = f_slot("other")
F_E = f_slot("e")
F_DE = f_slot("de")
F_KK = f_slot("kk")
F_KC = f_slot("kc")
F_K_ACT = f_slot("k_act")
F_XI = f_slot("xi")
F_DXI = f_slot("dxi")
F_S = f_slot("s")
F_DL = f_slot("dl")
F_LAM = f_slot("lam")
F_V = f_slot("v")
F_W = f_slot("w")
F_TAU = f_slot("tau")
F_EXT = f_slot("ext")
F_B = f_slot("B")
F_PHI = f_slot("phi")
F_X = f_slot("X")
F_MINV = f_slot("Minv")
F_CHOL = f_slot("chol")
F_VEC = f_slot("vec")
F_VEC2 = f_slot("vec2")
F_SIDE_SCALARS = f_slot("side_scalars")
F_STAMP = f_slot("stamp")
I_K = i_slot("k")
I_VIOLATION_SAMPLES = i_slot("violation_samples")
I_IN_VIOLATION = i_slot("in_violation")
I_RECOVERIES = i_slot("recoveries")
I_RECOVERING = i_slot("recovering")
I_CLIPPED = i_slot("clipped")
I_STARTED = i_slot("started")
I_BARRIER_CLAMPS = i_slot("barrier_clamps")
I_ROBUST_CAPPED = i_slot("robust_capped")
I_HANDLE_ACTIVE = i_slot("handle_active")
I_SCRIPT_ON = i_slot("script_on")
I_LAST = i_slot("last")
I_RAND = i_slot("rand")
I_NEWEST = i_slot("newest")
I_LINK_SAFE = i_slot("link_safe")
P_SCALARS = p_slot("scalars")
P_K0 = p_slot("k0")
P_K_INF = p_slot("k_inf")
P_L = p_slot("l")
P_CENTRES = p_slot("centres")
P_INV_TWO_B2 = p_slot("inv_two_b2")
P_GAMMA = p_slot("gamma")
P_DELTA1 = p_slot("delta1")
P_VISCOUS = p_slot("viscous")
P_COULOMB = p_slot("coulomb")
P_DIST_AMPLITUDE = p_slot("dist_amplitude")
P_PHASE = p_slot("phase")
P_HUMAN_FORCE = p_slot("human_force")
P_TIMES = p_slot("times")
P_FORCES = p_slot("forces")
P_WALL_POINT = p_slot("wall_point")
P_WALL_NORMAL = p_slot("wall_normal")
P_REST = p_slot("rest")
P_EFFORT = p_slot("effort")
P_STOP_LOWER = p_slot("stop_lower")
P_STOP_UPPER = p_slot("stop_upper")
P_STOP_K = p_slot("stop_k")
P_STOP_C = p_slot("stop_c")
S_DT = scalar("dt")
S_N = scalar("n")
S_LAW = scalar("law")
S_SAFE = scalar("safe")
S_RECOVER = scalar("recover")
S_MARGIN = scalar("margin")
S_ENV_T0 = scalar("env_t0")
S_TORQUE_LIMIT = scalar("torque_limit")
S_ACCEL_ALPHA = scalar("accel_alpha")
S_A1 = scalar("a1")
S_A2 = scalar("a2")
S_G1 = scalar("g1")
S_G2 = scalar("g2")
S_MU = scalar("mu")
S_K1 = scalar("K1")
S_K2 = scalar("K2")
S_RHO = scalar("rho")
S_PI = scalar("Pi")
S_DELTA2 = scalar("delta2")
S_DELTA3 = scalar("delta3")
S_NEURONS = scalar("neurons")
S_PD_KP = scalar("pd_Kp")
S_PD_B = scalar("pd_B")
S_PDD_KP = scalar("pdd_Kp")
S_PDD_KD = scalar("pdd_Kd")
S_PDD_KDIS = scalar("pdd_Kdis")
S_PDD_PEPS = scalar("pdd_Peps")
S_DIST_ACTIVE = scalar("dist_active")
S_DIST_OMEGA = scalar("dist_omega")
S_HUMAN_KIND = scalar("human_kind")
S_HUMAN_FREQUENCY = scalar("human_frequency")
S_OP_OFFSET = scalar("op_offset")
S_OP_AMPLITUDE = scalar("op_amplitude")
S_OP_OMEGA = scalar("op_omega")
S_OP_KP = scalar("op_kp")
S_OP_KD = scalar("op_kd")
S_KNOTS = scalar("knots")
S_WALL = scalar("wall")
S_WALL_STIFFNESS = scalar("wall_stiffness")
S_WALL_DAMPING = scalar("wall_damping")
S_MAX_DELAY = scalar("max_delay")
S_CAPACITY = scalar("capacity")
S_JITTER_M = scalar("jitter_m")
S_JITTER_S = scalar("jitter_s")
S_LOSS_M = scalar("loss_m")
S_LOSS_S = scalar("loss_s")
S_RATE_M = scalar("rate_m")
S_RATE_S = scalar("rate_s")
S_KIND_M = scalar("kind_m")
S_VALUE_M = scalar("value_m")
S_AMPLITUDE_M = scalar("amplitude_m")
S_FREQUENCY_M = scalar("frequency_m")
S_STEP_M = scalar("step_m")
S_LOWER_M = scalar("lower_m")
S_UPPER_M = scalar("upper_m")
S_KIND_S = scalar("kind_s")
S_VALUE_S = scalar("value_s")
S_AMPLITUDE_S = scalar("amplitude_s")
S_FREQUENCY_S = scalar("frequency_s")
S_STEP_S = scalar("step_s")
S_LOWER_S = scalar("lower_s")
S_UPPER_S = scalar("upper_s")
S_C_VELOCITY = scalar("c_velocity")
S_C_POSITION = scalar("c_position")
S_A_MAX = scalar("a_max")
S_D_TINY = scalar("d_tiny")
S_D_MIN = scalar("d_min")
S_DELAY_WINDOW = scalar("delay_window")
S_DRAWS = scalar("draws")
S_EFFORT_ACTIVE = scalar("effort_active")
S_STOPS_ACTIVE = scalar("stops_active")
S_SIDE = scalar("side")
S_WINDOW = scalar("window")
S_SAFE_B = scalar("safe_B")
NN_MAX_SLOT = NN_MAX  # stride of F["phi"] per side
NEVER = -(10**9)
JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


# --- the surface (6), (12)-(14) -----------------------------------------------------------
@njit(**JIT)
def sig(x: float, a: float) -> float:
    """sig(x)^a = |x|^a sign(x) (6)."""
    return abs(x) ** a * np.sign(x)


@njit(**JIT)
def beta(x: float, g2: float, mu: float) -> float:
    """beta(x) of (13) with the switch coefficients of (14)."""
    k1 = (2.0 - g2) * mu ** (g2 - 1.0)
    k2 = (g2 - 1.0) * mu ** (g2 - 2.0)
    ax = abs(x)
    if ax > mu:
        return max(ax, mu) ** g2 * np.sign(x)
    return k1 * x + k2 * np.sign(x) * x * x


@njit(**JIT)
def dbeta(x: float, g2: float, mu: float) -> float:
    k1 = (2.0 - g2) * mu ** (g2 - 1.0)
    k2 = (g2 - 1.0) * mu ** (g2 - 2.0)
    ax = abs(x)
    if ax > mu:
        return g2 * max(ax, mu) ** (g2 - 1.0)
    return k1 + 2.0 * k2 * ax


@njit(**JIT)
def lam(x: float, a1: float, a2: float, g1: float, g2: float, mu: float) -> float:
    """lambda(x) of (12)."""
    return a1 * sig(x, g1) + a2 * beta(x, g2, mu)


@njit(**JIT)
def dlam(x: float, a1: float, a2: float, g1: float, g2: float, mu: float) -> float:
    """lambda'(x)."""
    return a1 * g1 * abs(x) ** (g1 - 1.0) + a2 * dbeta(x, g2, mu)


# --- small linear algebra (no allocation) -------------------------------------------------
@njit(**JIT)
def solve(A: np.ndarray, b: np.ndarray, out: np.ndarray, work: np.ndarray) -> None:
    """out = A^-1 b by Gaussian elimination with partial pivoting (A (n, n) untouched;
    ``work`` (n, n) scratch)."""
    n = b.size
    for i in range(n):
        out[i] = b[i]
        for j in range(n):
            work[i, j] = A[i, j]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(work[r, c]) > abs(work[p, c]):
                p = r
        if p != c:
            for j in range(n):
                work[c, j], work[p, j] = work[p, j], work[c, j]
            out[c], out[p] = out[p], out[c]
        for r in range(c + 1, n):
            f = work[r, c] / work[c, c]
            for j in range(c, n):
                work[r, j] -= f * work[c, j]
            out[r] -= f * out[c]
    for c in range(n - 1, -1, -1):
        acc = out[c]
        for j in range(c + 1, n):
            acc -= work[c, j] * out[j]
        out[c] = acc / work[c, c]


@njit(**JIT)
def inverse_norm(A: np.ndarray, work: np.ndarray, col: np.ndarray, e: np.ndarray) -> float:
    """||A^-1||_F (>= lambda_max(A^-1)), column by column."""
    n = col.size
    total = 0.0
    for c in range(n):
        for i in range(n):
            e[i] = 0.0
        e[c] = 1.0
        solve(A, e, col, work)
        for i in range(n):
            total += col[i] * col[i]
    return math.sqrt(total)


@njit(**JIT)
def interp(t, times, values):
    """teleop_live.numerics.interp: linear between knots, held outside them."""
    K = times.size
    if t <= times[0]:
        return values[0]
    if t >= times[K - 1]:
        return values[K - 1]
    i = 0
    while times[i + 1] < t:
        i += 1
    w = (t - times[i]) / (times[i + 1] - times[i])
    return values[i] + w * (values[i + 1] - values[i])


# --- the channel (7) ----------------------------------------------------------------------
@njit(**JIT)
def _deliver(F, I, P, O, k, t):
    """The channel (7) at step k: the samples each side receives into F["other"], their ages
    into the first two side scalars (row 0: the master, receiving the slave's sample). One
    side of a split (side >= 0) receives only its own direction, capped at the newest sample
    received, and reports the age of the delivered data (its stamp)."""
    n = int(P[O[P_SCALARS] + S_N])
    dt = P[O[P_SCALARS] + S_DT]
    sc = O[P_SCALARS]
    cap = int(P[sc + S_CAPACITY])
    win = int(P[sc + S_WINDOW])
    side = int(P[sc + S_SIDE])
    max_delay = P[sc + S_MAX_DELAY]
    ring = F[O[F_RING] : O[F_RING] + cap * 2 * 3 * n].reshape((cap, 2, 3 * n))
    rest = P[O[P_REST] : O[P_REST] + 2 * 3 * n].reshape((2, 3 * n))
    other = F[O[F_OTHER] : O[F_OTHER] + 2 * 3 * n].reshape((2, 3 * n))
    ages = F[O[F_SIDE_SCALARS] : O[F_SIDE_SCALARS] + 2]  # scratch: the delivered ages
    for d in range(2):
        receiver = 1 - d
        sender = d
        if side >= 0 and receiver != side:
            for c in range(3 * n):
                other[receiver, c] = rest[sender, c]
            ages[receiver] = 0.0
            continue
        base = sc + S_KIND_M + 7 * d
        kind = int(P[base])
        value = P[base + 1]
        if kind == 0:
            T_cfg = value
        elif kind == 1:
            T_cfg = value + P[base + 2] * math.sin(2.0 * math.pi * P[base + 3] * t)
        else:
            walk = O[F_WALK] + d
            walk_t = O[F_WALK_T] + d
            step_t = t - F[walk_t]
            if step_t > 0.0:
                iz = I[O[I_RAND] + 1]
                I[O[I_RAND] + 1] = iz + 1
                lower, upper = P[base + 5], P[base + 6]
                x = F[walk] + P[base + 4] * math.sqrt(step_t) * F[O[F_RAND_Z] + iz]
                span = upper - lower
                x = (x - lower) % (2.0 * span)
                F[walk] = lower + (x if x <= span else 2.0 * span - x)
                F[walk_t] = t
            T_cfg = F[walk]
        T = min(max(T_cfg, 0.0), max_delay)
        # slew (a playout buffer): |dT/dt| <= rate
        F[O[F_TARGET] + d] = T
        prev = F[O[F_SLEWED] + d]
        rate = P[sc + S_RATE_M + d]
        if math.isnan(prev) or rate <= 0.0:
            F[O[F_SLEWED] + d] = T
        else:
            limit = rate * dt
            T = prev + min(max(T - prev, -limit), limit)
            F[O[F_SLEWED] + d] = T
        nominal = min(k - 1, math.floor((t - T) / dt + 1e-9))
        nominal = max(nominal, k - win + 1)
        last = I[O[I_LAST] + d]
        loss = P[sc + S_LOSS_M + d]
        jitter = P[sc + S_JITTER_M + d]
        lost = False
        if loss > 0.0:
            iu = I[O[I_RAND]]
            I[O[I_RAND]] = iu + 1
            lost = F[O[F_RAND_U] + iu] < loss
        if lost:
            j = min(last, nominal) if last > NEVER else nominal
        else:
            cand = nominal
            if jitter > 0.0:
                iu = I[O[I_RAND]]
                I[O[I_RAND]] = iu + 1
                extra = jitter * F[O[F_RAND_U] + iu]
                cand = min(nominal, math.floor((t - T - extra) / dt + 1e-9))
            j = min(max(cand, last), nominal)
        j = max(j, k - win + 1)
        if side >= 0:
            j = min(j, I[O[I_NEWEST] + d])  # what has not arrived is not delivered
        I[O[I_LAST] + d] = j
        if j >= 0:
            for c in range(3 * n):
                other[receiver, c] = ring[j % cap, sender, c]
        else:
            for c in range(3 * n):
                other[receiver, c] = rest[sender, c]
        if side >= 0 and j >= 0:
            ages[receiver] = (k - F[O[F_STAMP] + (j % cap) * 2 + sender]) * dt
        else:
            ages[receiver] = (k - j) * dt


@njit(**JIT)
def _envelope(F, P, O, t, n, in_force):
    """k, k', k'' of (8) into F["kk"] (3, 2 bounds, 2 sides, n): the envelope in force
    (re-seeded where a recovery runs) or the configured one."""
    kk = F[O[F_KK] : O[F_KK] + 3 * 4 * n].reshape((3, 2, 2, n))
    k0c = P[O[P_K0] : O[P_K0] + 4 * n].reshape((2, 2, n))
    kinf = P[O[P_K_INF] : O[P_K_INF] + 4 * n].reshape((2, 2, n))
    ll = P[O[P_L] : O[P_L] + 4 * n].reshape((2, 2, n))
    k0f = F[O[F_K0_FORCE] : O[F_K0_FORCE] + 4 * n].reshape((2, 2, n))
    t0f = F[O[F_T0_FORCE] : O[F_T0_FORCE] + 4 * n].reshape((2, 2, n))
    env_t0 = P[O[P_SCALARS] + S_ENV_T0]
    for b in range(2):
        for s in range(2):
            for j in range(n):
                if in_force:
                    tt = t - t0f[b, s, j]
                    k0 = k0f[b, s, j]
                else:
                    tt = t - env_t0
                    k0 = k0c[b, s, j]
                l = ll[b, s, j]
                decay = (k0 - kinf[b, s, j]) * math.exp(-l * tt)
                kk[0, b, s, j] = decay + kinf[b, s, j]
                kk[1, b, s, j] = -l * decay
                kk[2, b, s, j] = l * l * decay


@njit(**JIT)
def _transform(F, O, n):
    """Active bounds (9) and xi, xi' (10)-(11) from F["e"], F["de"] and F["kk"]."""
    kk = F[O[F_KK] : O[F_KK] + 3 * 4 * n].reshape((3, 2, 2, n))
    ka = F[O[F_K_ACT] : O[F_K_ACT] + 3 * 2 * n].reshape((3, 2, n))
    e = F[O[F_E] : O[F_E] + 2 * n].reshape((2, n))
    de = F[O[F_DE] : O[F_DE] + 2 * n].reshape((2, n))
    xi = F[O[F_XI] : O[F_XI] + 2 * n].reshape((2, n))
    dxi = F[O[F_DXI] : O[F_DXI] + 2 * n].reshape((2, n))
    for s in range(2):
        for j in range(n):
            b = 1 if e[s, j] > 0.0 else 0
            for m in range(3):
                ka[m, s, j] = kk[m, b, s, j]
            k = ka[0, s, j]
            xi[s, j] = e[s, j] / k
            dxi[s, j] = de[s, j] / k - ka[1, s, j] * e[s, j] / (k * k)


@njit(**JIT)
def _surface(F, P, O, n, use_e):
    """s of (12) and lambda' into F["s"], F["dl"]; on xi (16) or on the raw error (38)."""
    sc = O[P_SCALARS]
    a1, a2, g1, g2, mu = (
        P[sc + S_A1], P[sc + S_A2], P[sc + S_G1], P[sc + S_G2], P[sc + S_MU]
    )  # fmt: skip
    x = F[O[F_E] : O[F_E] + 2 * n] if use_e else F[O[F_XI] : O[F_XI] + 2 * n]
    dx = F[O[F_DE] : O[F_DE] + 2 * n] if use_e else F[O[F_DXI] : O[F_DXI] + 2 * n]
    s = F[O[F_S] : O[F_S] + 2 * n]
    dl = F[O[F_DL] : O[F_DL] + 2 * n]
    for i in range(2 * n):
        s[i] = dx[i] + lam(x[i], a1, a2, g1, g2, mu)
        dl[i] = dlam(x[i], a1, a2, g1, g2, mu)


@njit(**JIT)
def barrier_floor(xi, dxi, s, dl, K1, dt, c_vel, c_pos, d_tiny):
    """teleop_live.barrier.barrier_floor for one side ((n,) arrays)."""
    n = xi.size
    xx = 0.0
    xs = 0.0
    vs = 0.0
    dl_max = dl[0]
    for j in range(n):
        xx += xi[j] * dxi[j]
        xs += xi[j] * s[j]
        vs += dxi[j] * s[j]
        dl_max = max(dl_max, dl[j])
    vs = abs(vs)
    B = max(abs(xx), abs(xx + xs))
    room = max(c_vel - dt * (K1 + dl_max), 0.1 * c_vel)
    d_vel = dt * B / room
    qa = 2.0 * abs(xx) * abs(xs)
    qb = vs + abs(xx) * dl_max
    qc = c_pos / (dt * dt)
    disc = math.sqrt(qb * qb + 4.0 * qa * qc)
    d_pos = (qb + disc) / (2.0 * qc)
    return max(d_vel, d_pos, d_tiny)


@njit(**JIT)
def velocity_gain(xi, dxi, s, dl, K1, D):
    """teleop_live.barrier.velocity_gain for one side."""
    xx = 0.0
    xs = 0.0
    dl_max = dl[0]
    for j in range(xi.size):
        xx += xi[j] * dxi[j]
        xs += xi[j] * s[j]
        dl_max = max(dl_max, dl[j])
    B = max(abs(xx), abs(xx + xs))
    return K1 + dl_max + B / D


@njit(**JIT)
def robust_coefficient(psi_coef, D, k_min, inv_m_max, dt, used, a_max):
    """teleop_live.barrier.robust_coefficient for one side."""
    room = max(a_max - dt * used, 0.0)
    cap = room * D * k_min * k_min / (dt * inv_m_max * inv_m_max)
    return min(psi_coef, cap)


@njit(**JIT)
def _recover(F, I, P, O, t, n):
    """Re-seed / hand back the envelope of each side (teleop_live/recovery.py); returns
    whether the envelope in force changed. Needs F["xi"], F["dxi"] and F["kk"] in force."""
    sc = O[P_SCALARS]
    dt = P[sc + S_DT]
    margin = P[sc + S_MARGIN]
    xi = F[O[F_XI] : O[F_XI] + 2 * n].reshape((2, n))
    dxi = F[O[F_DXI] : O[F_DXI] + 2 * n].reshape((2, n))
    e = F[O[F_E] : O[F_E] + 2 * n].reshape((2, n))
    kk = F[O[F_KK] : O[F_KK] + 3 * 4 * n].reshape((3, 2, 2, n))
    k0f = F[O[F_K0_FORCE] : O[F_K0_FORCE] + 4 * n].reshape((2, 2, n))
    t0f = F[O[F_T0_FORCE] : O[F_T0_FORCE] + 4 * n].reshape((2, 2, n))
    k0c = P[O[P_K0] : O[P_K0] + 4 * n].reshape((2, 2, n))
    kinf = P[O[P_K_INF] : O[P_K_INF] + 4 * n].reshape((2, 2, n))
    ll = P[O[P_L] : O[P_L] + 4 * n].reshape((2, 2, n))
    env_t0 = P[sc + S_ENV_T0]
    _surface(F, P, O, n, False)
    s = F[O[F_S] : O[F_S] + 2 * n].reshape((2, n))
    dl = F[O[F_DL] : O[F_DL] + 2 * n].reshape((2, n))
    changed = False
    root_n = math.sqrt(n)
    limit = 0.5 * (1.0 + margin)
    own = int(P[sc + S_SIDE])
    for side in range(2):
        if own >= 0 and side != own:
            continue
        acc = 0.0
        for j in range(n):
            acc += xi[side, j] * xi[side, j]
        D = 1.0 - acc
        floor = barrier_floor(
            xi[side], dxi[side], s[side], dl[side], P[sc + S_K1], dt,
            P[sc + S_C_VELOCITY], P[sc + S_C_POSITION], P[sc + S_D_TINY],
        )  # fmt: skip
        rec = O[I_RECOVERING] + side
        if D <= floor:
            for j in range(n):  # (R1)
                need = root_n * abs(e[side, j]) / margin
                k0f[0, side, j] = max(kk[0, 0, side, j], need)
                k0f[1, side, j] = max(kk[0, 1, side, j], need)
                t0f[0, side, j] = t
                t0f[1, side, j] = t
            if I[rec] == 0:
                I[rec] = 1
                I[O[I_RECOVERIES] + side] += 1
                jumped = t - F[O[F_AGE_JUMP_T] + side] <= P[sc + S_DELAY_WINDOW]
                if jumped:
                    I[O[I_STARTED] + side] = 0
                elif I[O[I_CLIPPED] + side] != 0:
                    I[O[I_STARTED] + side] = 1
                else:
                    I[O[I_STARTED] + side] = 2
            changed = True
        elif I[rec] != 0:
            total = 0.0
            for j in range(n):  # (R2) on the configured envelope
                b = 1 if e[side, j] > 0.0 else 0
                kc = (k0c[b, side, j] - kinf[b, side, j]) * math.exp(
                    -ll[b, side, j] * (t - env_t0)
                ) + kinf[b, side, j]
                x = e[side, j] / kc
                total += x * x
            if total <= limit * limit:
                for b in range(2):
                    for j in range(n):
                        k0f[b, side, j] = k0c[b, side, j]
                        t0f[b, side, j] = env_t0
                I[rec] = 0
                changed = True
    return changed


# --- the laws -----------------------------------------------------------------------------
@njit(**JIT)
def _features(F, P, O, n, side, N):
    """phi(X) of (4) for one side into F["phi"][side]; X = [q, q', q''_sent] (3)."""
    X = F[O[F_X] + side * 3 * n : O[F_X] + (side + 1) * 3 * n]
    for j in range(n):
        X[j] = F[O[F_Q] + side * n + j]
        X[n + j] = F[O[F_DQ] + side * n + j]
        X[2 * n + j] = F[O[F_DDQ_SENT] + side * n + j]
    centres = P[O[P_CENTRES] : O[P_CENTRES] + N * 3 * n].reshape((N, 3 * n))
    inv = P[O[P_INV_TWO_B2] : O[P_INV_TWO_B2] + 3 * n]
    phi = F[O[F_PHI] + side * NN_MAX_SLOT : O[F_PHI] + side * NN_MAX_SLOT + N]
    for i in range(N):
        acc = 0.0
        for j in range(3 * n):
            d = X[j] - centres[i, j]
            acc += d * d * inv[j]
        phi[i] = math.exp(-acc)
    return phi


@njit(**JIT)
def _sliding_torque(F, I, P, O, M, h, side, n, proposed):
    """(16)-(20) (``proposed``) or (38) for one side: F["tau"][side], adaptation (20)."""
    sc = O[P_SCALARS]
    dt = P[sc + S_DT]
    K1, K2, rho = P[sc + S_K1], P[sc + S_K2], P[sc + S_RHO]
    N = int(P[sc + S_NEURONS])
    o = side * n
    s = F[O[F_S] + o : O[F_S] + o + n]
    dl = F[O[F_DL] + o : O[F_DL] + o + n]
    v = F[O[F_V] + o : O[F_V] + o + n]
    w = F[O[F_W] + o : O[F_W] + o + n]
    tmp = F[O[F_VEC] : O[F_VEC] + n]
    work = F[O[F_CHOL] : O[F_CHOL] + n * n].reshape((n, n))
    e = F[O[F_E] + o : O[F_E] + o + n]
    de = F[O[F_DE] + o : O[F_DE] + o + n]
    xi = F[O[F_XI] + o : O[F_XI] + o + n]
    dxi = F[O[F_DXI] + o : O[F_DXI] + o + n]
    k = F[O[F_K_ACT] + o : O[F_K_ACT] + o + n]
    dk = F[O[F_K_ACT] + 2 * n + o : O[F_K_ACT] + 2 * n + o + n]
    ddk = F[O[F_K_ACT] + 4 * n + o : O[F_K_ACT] + 4 * n + o + n]
    ddq_d = F[O[F_OTHER] + side * 3 * n + 2 * n : O[F_OTHER] + side * 3 * n + 3 * n]
    psi_i = O[F_PSI] + side
    delta1 = P[O[P_DELTA1] + side]
    coef = F[psi_i] / (2.0 * delta1)
    hold = False
    if proposed:
        acc = 0.0
        for j in range(n):
            acc += xi[j] * xi[j]
        D = 1.0 - acc
        if P[sc + S_SAFE] != 0.0:
            floor = barrier_floor(
                xi, dxi, s, dl, K1, dt, P[sc + S_C_VELOCITY], P[sc + S_C_POSITION],
                P[sc + S_D_TINY],
            )  # fmt: skip
            if D < floor:
                I[O[I_BARRIER_CLAMPS] + side] += 1
            D = max(D, floor)
            col = F[O[F_VEC2] : O[F_VEC2] + n]
            unit = F[O[F_MINV] + side * n * n : O[F_MINV] + side * n * n + n]
            inv_m = inverse_norm(M, work, col, unit)
            k_min = k[0]
            for j in range(n):
                k_min = min(k_min, k[j])
            used = velocity_gain(xi, dxi, s, dl, K1, D)
            capped = robust_coefficient(coef, D, k_min, inv_m, dt, used, P[sc + S_A_MAX])
            hold = capped < coef
            if hold:
                I[O[I_ROBUST_CAPPED] + side] += 1
            coef = capped
        else:
            if D <= P[sc + S_D_MIN]:
                I[O[I_BARRIER_CLAMPS] + side] += 1
            D = max(D, P[sc + S_D_MIN])
        for j in range(n):
            tmp[j] = s[j] / k[j]
        solve(M, tmp, w, work)
        for j in range(n):
            w[j] = w[j] / D
        xi_dxi = 0.0
        for j in range(n):
            xi_dxi += xi[j] * dxi[j]
        Dp = D ** ((rho - 1.0) / 2.0)
        for j in range(n):
            kj = k[j]
            r = (-2.0 * dk[j] * de[j] - ddk[j] * e[j]) / kj + 2.0 * dk[j] * dk[j] * e[j] / (kj * kj)
            inner = s[j] * xi_dxi / D + dl[j] * dxi[j] + K1 * s[j] + K2 * sig(s[j], rho) / Dp
            v[j] = -kj * inner - r
    else:
        for j in range(n):
            v[j] = -dl[j] * de[j] - K1 * s[j] - K2 * sig(s[j], rho)
        solve(M, s, w, work)
    phi = _features(F, P, O, n, side, N)
    W = F[O[F_W_HAT] + side * N * n : O[F_W_HAT] + (side + 1) * N * n].reshape((N, n))
    tau = F[O[F_TAU] + o : O[F_TAU] + o + n]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * (ddq_d[j] + v[j])
        nn = 0.0
        for m in range(N):
            nn += W[m, i] * phi[m]
        tau[i] = acc + h[i] + (-nn - coef * w[i])
    # (20), explicit Euler; psi_hat is held (not grown) while the robust gain is capped
    gamma = P[O[P_GAMMA] + side]
    a = dt * gamma
    delta2 = P[sc + S_DELTA2]
    for m in range(N):
        for j in range(n):
            W[m, j] += a * (phi[m] * w[j] - delta2 * W[m, j])
    ww = 0.0
    for j in range(n):
        ww += w[j] * w[j]
    before = F[psi_i]
    F[psi_i] += dt * P[sc + S_PI] * (ww / (2.0 * delta1) - P[sc + S_DELTA3] * F[psi_i])
    if hold and F[psi_i] > before:
        F[psi_i] = before


@njit(**JIT)
def _damping_torque(F, P, O, G, side, n, law):
    """P+d (law 2) or PD+d (law 3) for one side: F["tau"][side]."""
    sc = O[P_SCALARS]
    o = side * n
    for j in range(n):
        e = F[O[F_E] + o + j]
        dq = F[O[F_DQ] + o + j]
        if law == 2:
            t = -P[sc + S_PD_KP] * e - P[sc + S_PD_B] * dq + G[j]
        else:
            de = F[O[F_DE] + o + j]
            t = (
                -P[sc + S_PDD_KD] * de - P[sc + S_PDD_KP] * e
                - (P[sc + S_PDD_KDIS] + P[sc + S_PDD_PEPS]) * dq + G[j]
            )  # fmt: skip
        F[O[F_TAU] + o + j] = t


# --- what acts on the arms ----------------------------------------------------------------
@njit(**JIT)
def _forces(F, I, P, O, t, n):
    """F_h (master) and F_e (slave) into F["ext"], B(q', t) into F["B"]; one side of a split
    computes only its own arm's force (the other's is zero)."""
    sc = O[P_SCALARS]
    ext = F[O[F_EXT] : O[F_EXT] + 2 * n].reshape((2, n))
    side = int(P[sc + S_SIDE])
    if side == 1:
        for j in range(n):
            ext[0, j] = 0.0
    else:
        _human(F, I, P, O, t, n, ext)
    if side == 0:
        for j in range(n):
            ext[1, j] = 0.0
    else:
        _environment(F, P, O, n, ext)
    _disturbance(F, P, O, t, n)


@njit(**JIT)
def _human(F, I, P, O, t, n, ext):
    """F_h on the master into ext[0]: the scenario's script, the sliders, the handle."""
    sc = O[P_SCALARS]
    kind = int(P[sc + S_HUMAN_KIND])
    if I[O[I_SCRIPT_ON]] == 0 or I[O[I_HANDLE_ACTIVE]] != 0:
        kind = 0  # the scripted F_h is off, or the handle overrides it
    force = P[O[P_HUMAN_FORCE] : O[P_HUMAN_FORCE] + n]
    for j in range(n):
        q = F[O[F_Q] + j]
        dq = F[O[F_DQ] + j]
        if kind == 0:
            f = 0.0
        elif kind == 1:
            f = force[j]
        elif kind == 3:
            f = force[j] * math.sin(2.0 * math.pi * P[sc + S_HUMAN_FREQUENCY] * t)
        elif kind == 2:
            K = int(P[sc + S_KNOTS])
            times = P[O[P_TIMES] : O[P_TIMES] + K]
            col = P[O[P_FORCES] : O[P_FORCES] + K * n].reshape((K, n))[:, j]
            f = interp(t, times, col)
        else:
            om = P[sc + S_OP_OMEGA]
            amp = P[sc + S_OP_AMPLITUDE]
            qd = P[sc + S_OP_OFFSET] + amp * math.sin(om * t)
            dqd = amp * om * math.cos(om * t)
            f = P[sc + S_OP_KP] * (qd - q) + P[sc + S_OP_KD] * (dqd - dq)
        ext[0, j] = f + F[O[F_EXTRA_FH] + j]
    if I[O[I_HANDLE_ACTIVE]] != 0:
        J = F[O[F_EE_J] : O[F_EE_J] + 3 * n].reshape((3, n))
        stiffness = F[O[F_HANDLE_STIFFNESS]]
        for c in range(3):
            F[O[F_FH_CART] + c] = stiffness * (F[O[F_HANDLE_TARGET] + c] - F[O[F_EE_P] + c])
        for j in range(n):
            acc = 0.0
            for c in range(3):
                acc += J[c, j] * F[O[F_FH_CART] + c]
            ext[0, j] = ext[0, j] + acc


@njit(**JIT)
def _environment(F, P, O, n, ext):
    """F_e of the wall at the slave's end effector into ext[1] (as -J^T f)."""
    sc = O[P_SCALARS]
    if P[sc + S_WALL] != 0.0:
        J = F[O[F_EE_J] + 3 * n : O[F_EE_J] + 6 * n].reshape((3, n))
        acc = 0.0
        vn = 0.0
        for c in range(3):
            normal = P[O[P_WALL_NORMAL] + c]
            acc += (F[O[F_EE_P] + 3 + c] - P[O[P_WALL_POINT] + c]) * normal
            vc = 0.0
            for j in range(n):
                vc += J[c, j] * F[O[F_DQ] + n + j]
            vn += vc * normal
        depth = -acc
        push = 0.0
        if depth > 0.0:
            push = max(P[sc + S_WALL_STIFFNESS] * depth - P[sc + S_WALL_DAMPING] * vn, 0.0)
        for c in range(3):
            F[O[F_FE_CART] + c] = push * P[O[P_WALL_NORMAL] + c]
        for j in range(n):
            acc = 0.0
            for c in range(3):
                acc += J[c, j] * F[O[F_FE_CART] + c]
            ext[1, j] = -acc
    else:
        for j in range(n):
            ext[1, j] = 0.0


@njit(**JIT)
def _disturbance(F, P, O, t, n):
    """B(q', t) of both arms and the joint stops into F["B"] (scratch)."""
    sc = O[P_SCALARS]
    B = F[O[F_B] : O[F_B] + 2 * n].reshape((2, n))
    active = P[sc + S_DIST_ACTIVE] != 0.0
    omega = P[sc + S_DIST_OMEGA]
    phase = P[O[P_PHASE] : O[P_PHASE] + 2 * n].reshape((2, n))
    for s in range(2):
        for j in range(n):
            if active:
                dq = F[O[F_DQ] + s * n + j]
                B[s, j] = (
                    P[O[P_VISCOUS] + j] * dq
                    + P[O[P_COULOMB] + j] * math.tanh(dq / 0.01)
                    + P[O[P_DIST_AMPLITUDE] + j] * math.sin(omega * t + phase[s, j])
                )
            else:
                B[s, j] = 0.0
    if P[sc + S_STOPS_ACTIVE] != 0.0:  # the URDF's position limits as stops (plant.stop_torque)
        for s in range(2):
            for j in range(n):
                i = s * n + j
                q = F[O[F_Q] + i]
                dq = F[O[F_DQ] + i]
                over = q - P[O[P_STOP_UPPER] + i]
                under = P[O[P_STOP_LOWER] + i] - q
                K, C = P[O[P_STOP_K] + i], P[O[P_STOP_C] + i]
                stop = 0.0
                if over > 0.0:
                    stop = stop + min(-K * over - C * dq, 0.0)
                if under > 0.0:
                    stop = stop + max(K * under - C * dq, 0.0)
                B[s, j] = B[s, j] - stop


# --- the step -----------------------------------------------------------------------------
@njit(**JIT)
def control_step(F, I, P, O, M0, M1, h0, h1):
    """Steps 1-5: from the state and pinocchio's M_o, C_o q' + G_o (or G_o) of both arms to
    the plant's input torque F["u"], and the row (but q'') of this step.

    One side of a split (scalar ``side`` >= 0) steps its own arm only: the other arm's M and
    h are not read, its torque and force are zero, its law state is untouched and its half
    of the row is zero; while ``link_safe`` is set, h is G_o and the safe law acts."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    dt = P[sc + S_DT]
    k = I[O[I_K]]
    t = k * dt
    side = int(P[sc + S_SIDE])
    safe = side >= 0 and I[O[I_LINK_SAFE]] != 0
    I[O[I_STARTED]] = -1
    I[O[I_STARTED] + 1] = -1
    _deliver(F, I, P, O, k, t)  # (7)
    ages = F[O[F_SIDE_SCALARS] : O[F_SIDE_SCALARS] + 2]
    other = F[O[F_OTHER] : O[F_OTHER] + 6 * n].reshape((2, 3 * n))
    for s in range(2):
        for j in range(n):
            F[O[F_E] + s * n + j] = F[O[F_Q] + s * n + j] - other[s, j]
            F[O[F_DE] + s * n + j] = F[O[F_DQ] + s * n + j] - other[s, n + j]
    in_force = I[O[I_RECOVERING]] != 0 or I[O[I_RECOVERING] + 1] != 0
    _envelope(F, P, O, t, n, in_force)  # (8)
    _transform(F, O, n)  # (9)-(11)
    if P[sc + S_RECOVER] != 0.0 and not safe:
        for r in range(2):  # notice a moving delivered delay
            if side >= 0 and r != side:
                continue
            prev = F[O[F_AGES] + r]
            moved = not (abs(ages[r] - prev) <= 2.0 * dt)
            if moved and math.isfinite(prev):
                F[O[F_AGE_JUMP_T] + r] = t
            if moved:
                F[O[F_AGES] + r] = ages[r]
        if _recover(F, I, P, O, t, n):
            in_force = I[O[I_RECOVERING]] != 0 or I[O[I_RECOVERING] + 1] != 0
            _envelope(F, P, O, t, n, in_force)
            _transform(F, O, n)
    law = int(P[sc + S_LAW])
    tau = F[O[F_TAU] : O[F_TAU] + 2 * n].reshape((2, n))
    if safe:  # the safe law of a node whose link is down: G_o(q) - B q'
        for j in range(n):
            tau[side, j] = (h0[j] if side == 0 else h1[j]) - P[sc + S_SAFE_B] * F[
                O[F_DQ] + side * n + j
            ]
    elif law < 2:
        _surface(F, P, O, n, law == 1)
        if side != 1:
            _sliding_torque(F, I, P, O, M0, h0, 0, n, law == 0)
        if side != 0:
            _sliding_torque(F, I, P, O, M1, h1, 1, n, law == 0)
    else:
        if side != 1:
            _damping_torque(F, P, O, h0, 0, n, law)
        if side != 0:
            _damping_torque(F, P, O, h1, 1, n, law)
    if side >= 0:
        for j in range(n):
            tau[1 - side, j] = 0.0  # the other arm is not controlled here
    limit = P[sc + S_TORQUE_LIMIT]
    if limit > 0.0 or P[sc + S_EFFORT_ACTIVE] != 0.0:  # the scenario's limit, else the URDF's
        for s in range(2):
            hit = 0
            for j in range(n):
                lim = limit if limit > 0.0 else P[O[P_EFFORT] + s * n + j]
                if abs(tau[s, j]) > lim:
                    hit = 1
                tau[s, j] = min(max(tau[s, j], -lim), lim)
            I[O[I_CLIPPED] + s] = hit
    _forces(F, I, P, O, t, n)
    ext = F[O[F_EXT] : O[F_EXT] + 2 * n].reshape((2, n))
    B = F[O[F_B] : O[F_B] + 2 * n].reshape((2, n))
    u = F[O[F_U] : O[F_U] + 2 * n].reshape((2, n))
    for j in range(n):
        u[0, j] = tau[0, j] + ext[0, j] - B[0, j]
        u[1, j] = tau[1, j] - ext[1, j] - B[1, j]
    # the row (sim.sample_layout): t, Ts, Tm, q, q', [q'' later], e, e', k_a, k_b, xi, tau,
    # F, q_delayed, recovering
    row = O[F_ROW]
    F[row] = t
    F[row + 1] = ages[0]
    F[row + 2] = ages[1]
    m = 2 * n
    kk = F[O[F_KK] : O[F_KK] + 12 * n].reshape((3, 2, 2, n))
    for s in range(2):
        for j in range(n):
            i = s * n + j
            F[row + 3 + i] = F[O[F_Q] + i]
            F[row + 3 + m + i] = F[O[F_DQ] + i]
            F[row + 3 + 3 * m + i] = F[O[F_E] + i]
            F[row + 3 + 4 * m + i] = F[O[F_DE] + i]
            F[row + 3 + 5 * m + i] = kk[0, 0, s, j]
            F[row + 3 + 6 * m + i] = kk[0, 1, s, j]
            F[row + 3 + 7 * m + i] = F[O[F_XI] + i]
            F[row + 3 + 8 * m + i] = tau[s, j]
            F[row + 3 + 9 * m + i] = ext[s, j]
            F[row + 3 + 10 * m + i] = other[s, j]
    F[row + 3 + 11 * m] = float(I[O[I_RECOVERING]])
    F[row + 3 + 11 * m + 1] = float(I[O[I_RECOVERING] + 1])
    if side >= 0:  # the other side's half of the row is zero
        r = 1 - side
        for b in range(11):
            for j in range(n):
                F[row + 3 + b * m + r * n + j] = 0.0


@njit(**JIT)
def finish_step(F, I, P, O, ddq0, ddq1):
    """Steps 7-8 once pinocchio gave q'': returns 1 (and changes nothing) if q'' is not
    finite or above 1e8, else counts violations, records q'', pushes the sample into the
    channel and integrates (semi-implicit Euler); returns 0."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    dt = P[sc + S_DT]
    for j in range(n):
        for x in (ddq0[j], ddq1[j]):
            if not math.isfinite(x) or abs(x) > 1e8:
                return 1
    k = I[O[I_K]]
    m = 2 * n
    row = O[F_ROW]
    alpha = P[sc + S_ACCEL_ALPHA]
    cap = int(P[sc + S_CAPACITY])
    slot = O[F_RING] + (k % cap) * 2 * 3 * n
    side = int(P[sc + S_SIDE])
    for s in range(2):
        if side >= 0 and s != side:
            continue  # the other arm is not integrated here, its sample comes from the network
        outside = 0
        for j in range(n):
            if abs(F[O[F_XI] + s * n + j]) >= 1.0:
                outside = 1
        I[O[I_VIOLATION_SAMPLES] + s] += outside
        I[O[I_IN_VIOLATION] + s] = outside
        for j in range(n):
            i = s * n + j
            a = ddq0[j] if s == 0 else ddq1[j]
            F[row + 3 + 2 * m + i] = a
            F[O[F_DDQ_SENT] + i] += alpha * (a - F[O[F_DDQ_SENT] + i])
            F[slot + s * 3 * n + j] = F[O[F_Q] + i]
            F[slot + s * 3 * n + n + j] = F[O[F_DQ] + i]
            F[slot + s * 3 * n + 2 * n + j] = F[O[F_DDQ_SENT] + i]
            F[O[F_DDQ] + i] = a
            F[O[F_DQ] + i] += dt * a
            F[O[F_Q] + i] += dt * F[O[F_DQ] + i]
    I[O[I_K]] = k + 1
    return 0
