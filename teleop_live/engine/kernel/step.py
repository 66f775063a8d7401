"""The compiled step: everything around the pinocchio calls, in numba, for any law.

A step is :func:`begin_step` (the channel's delivery (7), the errors, the envelope in force
(8), the transformed errors (9)-(11)), :func:`recover_step` (the envelope recovery of
:mod:`teleop_live.maths.recovery`, for a barrier law), the law's torque of each side (or
:func:`safe_torque` while a split node's link is down), and :func:`end_step` (the torque
limit, F_h, F_e, B(q', t) and the recorded row); it leaves the plant's input torque in
``u``. Pinocchio's forward dynamics follows, then :func:`finish_step` checks the
accelerations, counts violations, pushes the sample into the channel and integrates.

:func:`control_step_template` composes these with a law's compiled torque (and floor);
:mod:`teleop_live.engine.kernel.compose` makes one compiled ``control_step`` per law from it, so the
law runs inside the step with no call back to Python. A numpy-style law runs between
:func:`begin_step` and :func:`end_step` from Python instead (teleop_live/engine/simulation.py).

The maths each piece uses is written once, in its own module (surface, envelope, barrier,
rbf, recovery, linalg, the laws'); tests/oracle/ holds the independent numpy reference they
are checked against. State lives in F and I (teleop_live/core/blocks.py), parameters in P, offsets
in O (teleop_live/engine/kernel/slots.py); nothing is allocated. Compiled code is cached on disk
(numba ``cache=True``).
"""

from __future__ import annotations

import math

from numba import njit

from teleop_live.core.jit import JIT
from teleop_live.engine.kernel.slots import N_OFFSETS, f_slot, i_slot, p_slot, scalar
from teleop_live.maths.envelope import bound, transformed
from teleop_live.maths.linalg import interp
from teleop_live.maths.noise import normal
from teleop_live.maths.recovery import hand_back, reseed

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
F_EE_P = f_slot("ee_p")
F_EE_J = f_slot("ee_J")
F_U = f_slot("u")
F_REF = f_slot("ref")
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
F_TAU = f_slot("tau")
F_EXT = f_slot("ext")
F_B = f_slot("B")
F_FLOORS = f_slot("floors")
F_SIDE_SCALARS = f_slot("side_scalars")
F_STAMP = f_slot("stamp")
F_SENT = f_slot("sent")
F_SENSE_FILTER = f_slot("sense_filter")
F_SENSED = f_slot("sensed")
F_LS = f_slot("ls")
I_K = i_slot("k")
I_VIOLATION_SAMPLES = i_slot("violation_samples")
I_IN_VIOLATION = i_slot("in_violation")
I_RECOVERIES = i_slot("recoveries")
I_RECOVERING = i_slot("recovering")
I_CLIPPED = i_slot("clipped")
I_STARTED = i_slot("started")
I_LAW_COUNTS = i_slot("law_counts")
I_HANDLE_ACTIVE = i_slot("handle_active")
I_SCRIPT_ON = i_slot("script_on")
I_LAST = i_slot("last")
I_RAND = i_slot("rand")
I_NEWEST = i_slot("newest")
I_LINK_SAFE = i_slot("link_safe")
I_GE_BAD = i_slot("ge_bad")
P_SCALARS = p_slot("scalars")
P_K0 = p_slot("k0")
P_K_INF = p_slot("k_inf")
P_L = p_slot("l")
P_LAW = p_slot("law")
P_VISCOUS = p_slot("viscous")
P_COULOMB = p_slot("coulomb")
P_DIST_AMPLITUDE = p_slot("dist_amplitude")
P_PHASE = p_slot("phase")
P_HUMAN_FORCE = p_slot("human_force")
P_HUMAN_CART = p_slot("human_cart")
P_CART_FORCES = p_slot("cart_forces")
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
P_TRACE_T = p_slot("trace_t")
P_TRACE_D = p_slot("trace_d")
P_TONES = p_slot("tones")
P_HUMAN_BIAS = p_slot("human_bias")
S_DT = scalar("dt")
S_N = scalar("n")
S_LAW_M = scalar("law_m")
S_RECOVER = scalar("recover")
S_MARGIN = scalar("margin")
S_ENV_T0 = scalar("env_t0")
S_TORQUE_LIMIT = scalar("torque_limit")
S_ACCEL_ALPHA = scalar("accel_alpha")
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
S_TONES = scalar("tones")
S_HUMAN_SPACE = scalar("human_space")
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
S_DELAY_WINDOW = scalar("delay_window")
S_DRAWS = scalar("draws")
S_EFFORT_ACTIVE = scalar("effort_active")
S_STOPS_ACTIVE = scalar("stops_active")
S_SIDE = scalar("side")
S_WINDOW = scalar("window")
S_SAFE_B = scalar("safe_B")
S_LAW_Z = scalar("law_z")
S_LAW_W = scalar("law_w")
S_RAND_U_LOW = scalar("rand_u_low")
S_RAND_Z_LOW = scalar("rand_z_low")
S_REF_LAG = scalar("ref_lag")
S_REF_DECAY = scalar("ref_decay")
S_PORTS = scalar("ports")
S_WIDTH = scalar("width")
S_PAYLOAD = scalar("payload")
S_SENSE_NOISE = scalar("sense_noise")
S_SENSE_BIAS = scalar("sense_bias")
S_SENSE_ALPHA = scalar("sense_alpha")
S_SENSE_EVERY = scalar("sense_every")
S_SENSE_SEED = scalar("sense_seed")
S_SENSE_EE = scalar("sense_ee")
S_LOSS_MODEL_M = scalar("loss_model_m")  # each _m scalar below is followed by its _s twin
S_GE_P_M = scalar("ge_p_m")
S_GE_R_M = scalar("ge_r_m")
S_GE_LOSS_GOOD_M = scalar("ge_loss_good_m")
S_GE_LOSS_BAD_M = scalar("ge_loss_bad_m")
S_JITTER_DIST_M = scalar("jitter_dist_m")
S_JITTER_ALPHA_M = scalar("jitter_alpha_m")
S_TRACE_KNOTS_M = scalar("trace_knots_m")
NEVER = -(10**9)


# --- the channel (7) ----------------------------------------------------------------------
@njit(**JIT)
def _deliver(F, I, P, O, k, t):
    """The channel (7) at step k: the samples each side receives into F["other"], their ages
    into the first two side scalars (row 0: the master, receiving the slave's sample). One
    side of a split (side >= 0) receives only its own direction, capped at the newest sample
    received, and reports the age of the delivered data (its stamp). The network models
    (Gilbert-Elliott loss, the jitter's distribution, a delay trace) are those of
    teleop_live/spec/channel.py, draw for draw."""
    n = int(P[O[P_SCALARS] + S_N])
    dt = P[O[P_SCALARS] + S_DT]
    sc = O[P_SCALARS]
    cap = int(P[sc + S_CAPACITY])
    win = int(P[sc + S_WINDOW])
    side = int(P[sc + S_SIDE])
    max_delay = P[sc + S_MAX_DELAY]
    w = int(P[sc + S_WIDTH])  # a sample's floats in the ring: [q, q', q''] and room
    used = 3 * n + int(P[sc + S_PAYLOAD])  # what crosses: the sample and the law's payload
    ring = F[O[F_RING] : O[F_RING] + cap * 2 * w].reshape((cap, 2, w))
    rest = P[O[P_REST] : O[P_REST] + 2 * w].reshape((2, w))
    other = F[O[F_OTHER] : O[F_OTHER] + 2 * w].reshape((2, w))
    ages = F[O[F_SIDE_SCALARS] : O[F_SIDE_SCALARS] + 2]  # scratch: the delivered ages
    for d in range(2):
        receiver = 1 - d
        sender = d
        if side >= 0 and receiver != side:
            for c in range(used):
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
        elif kind == 2:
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
        else:  # a trace (kind 3): its knots, held outside them; row d of (2, width) blocks
            K = int(P[sc + S_TRACE_KNOTS_M + d])
            width = max(int(P[sc + S_TRACE_KNOTS_M]), int(P[sc + S_TRACE_KNOTS_M + 1]), 1)
            t0 = O[P_TRACE_T] + d * width
            d0 = O[P_TRACE_D] + d * width
            T_cfg = interp(t, P[t0 : t0 + K], P[d0 : d0 + K])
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
        if P[sc + S_LOSS_MODEL_M + d] != 0.0:  # Gilbert-Elliott: step the chain, then lose
            iu = I[O[I_RAND]]
            I[O[I_RAND]] = iu + 1
            u = F[O[F_RAND_U] + iu]
            bad = I[O[I_GE_BAD] + d]
            if bad != 0:
                bad = 1 if u >= P[sc + S_GE_R_M + d] else 0
            else:
                bad = 1 if u < P[sc + S_GE_P_M + d] else 0
            I[O[I_GE_BAD] + d] = bad
            loss = P[sc + S_GE_LOSS_BAD_M + d] if bad != 0 else P[sc + S_GE_LOSS_GOOD_M + d]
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
                dist = int(P[sc + S_JITTER_DIST_M + d])
                if dist == 1:  # normal: half-normal, J |z|
                    iz = I[O[I_RAND] + 1]
                    I[O[I_RAND] + 1] = iz + 1
                    extra = jitter * abs(F[O[F_RAND_Z] + iz])
                else:
                    iu = I[O[I_RAND]]
                    I[O[I_RAND]] = iu + 1
                    u = F[O[F_RAND_U] + iu]
                    if dist == 2:  # Pareto (Lomax): J ((1 - u)^(-1/alpha) - 1)
                        extra = jitter * ((1.0 - u) ** (-1.0 / P[sc + S_JITTER_ALPHA_M + d]) - 1.0)
                    else:  # uniform: J u
                        extra = jitter * u
                cand = min(nominal, math.floor((t - T - extra) / dt + 1e-9))
            j = min(max(cand, last), nominal)
        j = max(j, k - win + 1)
        if side >= 0:
            j = min(j, I[O[I_NEWEST] + d])  # what has not arrived is not delivered
        I[O[I_LAST] + d] = j
        if j >= 0:
            for c in range(used):
                other[receiver, c] = ring[j % cap, sender, c]
        else:
            for c in range(used):
                other[receiver, c] = rest[sender, c]
        if side >= 0 and j >= 0:
            ages[receiver] = (k - F[O[F_STAMP] + (j % cap) * 2 + sender]) * dt
        else:
            ages[receiver] = (k - j) * dt


@njit(**JIT)
def _lag(F, P, O, n):
    """The reference lag (SlidingGains.ref_lag, beta > 0): each receiving side tracks r
    instead of the delivered q_d, with beta r' + r = q_d, so r' = (q_d - r) / beta and
    r'' = (q_d' - r') / beta (the delivered q_d' gives r'' with no differencing). F["other"]
    then holds (r, r', r''), which the errors (7), the envelope, the recovery and the law see,
    and r steps on exactly over the step (q_d held: the zero-order hold). With beta = 0
    F["other"] is left as delivered and the loop keeps r at NaN (teleop_live/engine/simulation.py),
    so a lag switched on live starts at the next delivered sample, where the arms are.

    Why: the errors of (7) vanish on every motion of period T_m + T_s with the arms swinging
    in turn, which the law then keeps; at e = q - r = 0 the arms obey
    (beta s + 1)^2 = exp(-s (T_m + T_s)), whose roots but s = 0 all have Re s < 0 (for
    Re s >= 0, s != 0, the left side's modulus exceeds 1, the right side's does not), so the
    swing dies by 1 / (1 + (beta w)^2) per round trip (docs/findings.md,
    "The law in practice")."""
    sc = O[P_SCALARS]
    beta = P[sc + S_REF_LAG]
    if beta <= 0.0:
        return
    decay = P[sc + S_REF_DECAY]  # exp(-dt / beta), packed with beta
    side = int(P[sc + S_SIDE])
    w = int(P[sc + S_WIDTH])
    other = F[O[F_OTHER] : O[F_OTHER] + 2 * w].reshape((2, w))
    ref = F[O[F_REF] : O[F_REF] + 2 * n].reshape((2, n))
    for s in range(2):
        if side >= 0 and s != side:
            continue
        if math.isnan(ref[s, 0]):
            for j in range(n):
                ref[s, j] = other[s, j]
        for j in range(n):
            r = ref[s, j]
            qd = other[s, j]
            dr = (qd - r) / beta
            other[s, j] = r
            other[s, 2 * n + j] = (other[s, n + j] - dr) / beta
            other[s, n + j] = dr
            ref[s, j] = qd + (r - qd) * decay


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
                kk[0, b, s, j], kk[1, b, s, j], kk[2, b, s, j] = bound(
                    tt, k0, kinf[b, s, j], ll[b, s, j]
                )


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
            b = 1 if e[s, j] > 0.0 else 0  # (9)
            for m in range(3):
                ka[m, s, j] = kk[m, b, s, j]
            xi[s, j], dxi[s, j] = transformed(e[s, j], de[s, j], ka[0, s, j], ka[1, s, j])


@njit(**JIT)
def _recover(F, I, P, O, t, n):
    """Re-seed / hand back the envelope of each side (teleop_live/maths/recovery.py); returns
    whether the envelope in force changed. Needs F["xi"], F["kk"] in force and the law's
    barrier floor of each side in F["floors"]."""
    sc = O[P_SCALARS]
    margin = P[sc + S_MARGIN]
    xi = F[O[F_XI] : O[F_XI] + 2 * n].reshape((2, n))
    e = F[O[F_E] : O[F_E] + 2 * n].reshape((2, n))
    kk = F[O[F_KK] : O[F_KK] + 3 * 4 * n].reshape((3, 2, 2, n))
    k0f = F[O[F_K0_FORCE] : O[F_K0_FORCE] + 4 * n].reshape((2, 2, n))
    t0f = F[O[F_T0_FORCE] : O[F_T0_FORCE] + 4 * n].reshape((2, 2, n))
    k0c = P[O[P_K0] : O[P_K0] + 4 * n].reshape((2, 2, n))
    kinf = P[O[P_K_INF] : O[P_K_INF] + 4 * n].reshape((2, 2, n))
    ll = P[O[P_L] : O[P_L] + 4 * n].reshape((2, 2, n))
    env_t0 = P[sc + S_ENV_T0]
    changed = False
    root_n = math.sqrt(n)
    limit = hand_back(margin)
    own = int(P[sc + S_SIDE])
    for side in range(2):
        if own >= 0 and side != own:
            continue
        acc = 0.0
        for j in range(n):
            acc += xi[side, j] * xi[side, j]
        D = 1.0 - acc
        rec = O[I_RECOVERING] + side
        if D <= F[O[F_FLOORS] + side]:
            for j in range(n):  # (R1)
                k0f[0, side, j] = reseed(kk[0, 0, side, j], e[side, j], root_n, margin)
                k0f[1, side, j] = reseed(kk[0, 1, side, j], e[side, j], root_n, margin)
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
                kc = bound(t - env_t0, k0c[b, side, j], kinf[b, side, j], ll[b, side, j])[0]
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
def _least_norm_force(J, tau, n, Q, R):
    """The f of least norm with J^T f = tau, J (3, n), by modified Gram-Schmidt (an error of
    about cond(J) eps, not its square): for n <= 3, J = Q R and f = Q R^-T tau; for n > 3 the
    least-squares f of J^T = Q R, f = R^-1 Q^T tau. A column that Gram-Schmidt finds dependent
    (below 1e-10 of the largest) is dropped: at a singular pose the component along it is 0.
    ``Q`` (3 max(n, 3)) and ``R`` (9) are scratch."""
    rows = 3 if n <= 3 else n
    cols = n if n <= 3 else 3
    big = 0.0
    for c in range(cols):
        for r in range(rows):
            x = J[r, c] if n <= 3 else J[c, r]
            Q[r * cols + c] = x
            big = max(big, abs(x))
    for c in range(cols):
        for i in range(c):
            acc = 0.0
            for r in range(rows):
                acc += Q[r * cols + i] * Q[r * cols + c]
            R[i * 3 + c] = acc
            for r in range(rows):
                Q[r * cols + c] -= acc * Q[r * cols + i]
        norm = 0.0
        for r in range(rows):
            norm += Q[r * cols + c] * Q[r * cols + c]
        norm = math.sqrt(norm)
        R[c * 3 + c] = norm
        keep = norm > 1e-10 * big
        for r in range(rows):
            Q[r * cols + c] = Q[r * cols + c] / norm if keep else 0.0
    tol = 1e-10 * big
    if n <= 3:  # R^T z = tau (forward), f = Q z
        z0 = tau[0] / R[0] if R[0] > tol else 0.0
        z1 = z2 = 0.0
        if cols > 1 and R[4] > tol:
            z1 = (tau[1] - R[1] * z0) / R[4]
        if cols > 2 and R[8] > tol:
            z2 = (tau[2] - R[2] * z0 - R[5] * z1) / R[8]
        f0 = Q[0] * z0
        f1 = Q[cols] * z0
        f2 = Q[2 * cols] * z0
        if cols > 1:
            f0 += Q[1] * z1
            f1 += Q[cols + 1] * z1
            f2 += Q[2 * cols + 1] * z1
        if cols > 2:
            f0 += Q[2] * z2
            f1 += Q[cols + 2] * z2
            f2 += Q[2 * cols + 2] * z2
        return f0, f1, f2
    y0 = y1 = y2 = 0.0  # y = Q^T tau, then R f = y (backward)
    for r in range(n):
        y0 += Q[r * 3 + 0] * tau[r]
        y1 += Q[r * 3 + 1] * tau[r]
        y2 += Q[r * 3 + 2] * tau[r]
    f2 = y2 / R[8] if R[8] > tol else 0.0
    f1 = (y1 - R[5] * f2) / R[4] if R[4] > tol else 0.0
    f0 = (y0 - R[1] * f1 - R[2] * f2) / R[0] if R[0] > tol else 0.0
    return f0, f1, f2


@njit(**JIT)
def _sense(F, I, P, O, k, n):
    """A law with ports: the force at each side's port as its sensor gives it, into
    F["sensed"] (per side: n joint-space values, then 3 at the end effector). The true force
    is F["ext"] (F_h at the master, F_e at the slave); at the end effector it is the f with
    J^T f = F_ext of least norm (:func:`_least_norm_force`: exact for a force at the end
    effector). The sensor adds a bias and noise (std
    ``sense_noise``, :func:`teleop_live.maths.noise.normal`), low-passes the result (first
    order, coefficient ``sense_alpha``; 1: none) and gives a new reading every
    ``sense_every`` steps, holding it in between."""
    sc = O[P_SCALARS]
    side = int(P[sc + S_SIDE])
    sigma = P[sc + S_SENSE_NOISE]
    bias = P[sc + S_SENSE_BIAS]
    alpha = P[sc + S_SENSE_ALPHA]
    every = int(P[sc + S_SENSE_EVERY])
    seed = int(P[sc + S_SENSE_SEED])
    m = n + 3
    ext = F[O[F_EXT] : O[F_EXT] + 2 * n].reshape((2, n))
    filt = F[O[F_SENSE_FILTER] : O[F_SENSE_FILTER] + 2 * m].reshape((2, m))
    out = F[O[F_SENSED] : O[F_SENSED] + 2 * m].reshape((2, m))
    ls_q = F[O[F_LS] : O[F_LS] + 3 * max(n, 3)]
    ls_r = F[O[F_LS] + 3 * max(n, 3) : O[F_LS] + 3 * max(n, 3) + 9]
    for s in range(2):
        if side >= 0 and s != side:
            continue
        J = F[O[F_EE_J] + s * 3 * n : O[F_EE_J] + (s + 1) * 3 * n].reshape((3, n))
        fee0 = fee1 = fee2 = 0.0
        if P[sc + S_SENSE_EE] != 0.0:  # a law that needs "X": the force at the end effector
            fee0, fee1, fee2 = _least_norm_force(J, ext[s], n, ls_q, ls_r)
        for c in range(m):
            if c < n:
                raw = ext[s, c]
            elif c == n:
                raw = fee0
            elif c == n + 1:
                raw = fee1
            else:
                raw = fee2
            if sigma > 0.0:
                raw += sigma * normal(seed, k, s * m + c)
            raw += bias
            if alpha >= 1.0:
                filt[s, c] = raw
            else:
                filt[s, c] += alpha * (raw - filt[s, c])
        if every <= 1 or k % every == 0:
            for c in range(m):
                out[s, c] = filt[s, c]


@njit(**JIT)
def _human(F, I, P, O, t, n, ext):
    """F_h on the master into ext[0]: the scenario's script, the sliders, the handle."""
    sc = O[P_SCALARS]
    kind = int(P[sc + S_HUMAN_KIND])
    if I[O[I_SCRIPT_ON]] == 0 or I[O[I_HANDLE_ACTIVE]] != 0:
        kind = 0  # the scripted F_h is off, or the handle overrides it
    force = P[O[P_HUMAN_FORCE] : O[P_HUMAN_FORCE] + n]
    wave = 0.0  # multisine: sum_i sin(omega_i t + phi_i)
    if kind == 8:
        for i in range(int(P[sc + S_TONES])):
            wave += math.sin(P[O[P_TONES] + 2 * i] * t + P[O[P_TONES] + 2 * i + 1])
    cart_ms = kind == 8 and P[sc + S_HUMAN_SPACE] != 0.0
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
        elif kind == 4:
            om = P[sc + S_OP_OMEGA]
            amp = P[sc + S_OP_AMPLITUDE]
            qd = P[sc + S_OP_OFFSET] + amp * math.sin(om * t)
            dqd = amp * om * math.cos(om * t)
            f = P[sc + S_OP_KP] * (qd - q) + P[sc + S_OP_KD] * (dqd - dq)
        elif kind == 8 and not cart_ms:  # multisine per joint: bias + force wave
            f = P[O[P_HUMAN_BIAS] + j] + force[j] * wave
        else:
            f = 0.0  # a Cartesian kind: added below through J^T
        ext[0, j] = f + F[O[F_EXTRA_FH] + j]
    if kind == 7:  # cartesian_profile: F_h = J^T f(t), f piecewise linear between knots
        J = F[O[F_EE_J] : O[F_EE_J] + 3 * n].reshape((3, n))
        K = int(P[sc + S_KNOTS])
        times = P[O[P_TIMES] : O[P_TIMES] + K]
        table = P[O[P_CART_FORCES] : O[P_CART_FORCES] + 3 * K].reshape((K, 3))
        f0 = interp(t, times, table[:, 0])
        f1 = interp(t, times, table[:, 1])
        f2 = interp(t, times, table[:, 2])
        for j in range(n):
            acc = 0.0
            acc += J[0, j] * f0
            acc += J[1, j] * f1
            acc += J[2, j] * f2
            ext[0, j] = ext[0, j] + acc
    elif cart_ms:  # multisine at the end effector: F_h = J^T (bias + f wave)
        J = F[O[F_EE_J] : O[F_EE_J] + 3 * n].reshape((3, n))
        for j in range(n):
            acc = 0.0
            for c in range(3):
                acc += J[c, j] * (P[O[P_HUMAN_BIAS] + c] + P[O[P_HUMAN_CART] + c] * wave)
            ext[0, j] = ext[0, j] + acc
    elif kind == 5 or kind == 6:  # cartesian (5), cartesian_sine (6): F_h = J^T f at the ee
        J = F[O[F_EE_J] : O[F_EE_J] + 3 * n].reshape((3, n))
        scale = 1.0
        if kind == 6:
            scale = math.sin(2.0 * math.pi * P[sc + S_HUMAN_FREQUENCY] * t)
        for j in range(n):
            acc = 0.0
            for c in range(3):
                acc += J[c, j] * P[O[P_HUMAN_CART] + c]
            ext[0, j] = ext[0, j] + scale * acc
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
def begin_step(F, I, P, O):
    """Steps 1-2: the delivery (7), e and e', the envelope in force (8) and the transformed
    errors (9)-(11) of both sides."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    k = I[O[I_K]]
    t = k * P[sc + S_DT]
    I[O[I_STARTED]] = -1
    I[O[I_STARTED] + 1] = -1
    _deliver(F, I, P, O, k, t)  # (7)
    _lag(F, P, O, n)
    w = int(P[sc + S_WIDTH])
    other = F[O[F_OTHER] : O[F_OTHER] + 2 * w].reshape((2, w))
    for s in range(2):
        for j in range(n):
            F[O[F_E] + s * n + j] = F[O[F_Q] + s * n + j] - other[s, j]
            F[O[F_DE] + s * n + j] = F[O[F_DQ] + s * n + j] - other[s, n + j]
    in_force = I[O[I_RECOVERING]] != 0 or I[O[I_RECOVERING] + 1] != 0
    _envelope(F, P, O, t, n, in_force)  # (8)
    _transform(F, O, n)  # (9)-(11)
    _forces(F, I, P, O, t, n)  # F_h, F_e, B: of the state at step start, before the law
    if P[sc + S_PORTS] != 0.0:
        _sense(F, I, P, O, k, n)


@njit(**JIT)
def recover_step(F, I, P, O):
    """The envelope recovery, once the law's floors are in F["floors"]: notice a moving
    delivered delay, re-seed or hand back (teleop_live/maths/recovery.py), and redo (8)-(11) if the
    envelope in force changed."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    dt = P[sc + S_DT]
    t = I[O[I_K]] * dt
    side = int(P[sc + S_SIDE])
    ages = F[O[F_SIDE_SCALARS] : O[F_SIDE_SCALARS] + 2]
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


@njit(**JIT)
def safe_torque(F, P, O, g0, g1):
    """The safe law of a split node whose link is down: tau = G_o(q) - B q', own side."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    side = int(P[sc + S_SIDE])
    for j in range(n):
        g = g0[j] if side == 0 else g1[j]
        F[O[F_TAU] + side * n + j] = g - P[sc + S_SAFE_B] * F[O[F_DQ] + side * n + j]


@njit(**JIT)
def end_step(F, I, P, O):
    """Steps 4-5 once F["tau"] holds the law's torques: the other arm of a split node zeroed,
    the torque limit, the plant's input ``u`` (with F_h, F_e and B(q', t) of
    :func:`begin_step`) and the row (but q'')."""
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    k = I[O[I_K]]
    t = k * P[sc + S_DT]
    side = int(P[sc + S_SIDE])
    ages = F[O[F_SIDE_SCALARS] : O[F_SIDE_SCALARS] + 2]
    w = int(P[sc + S_WIDTH])
    other = F[O[F_OTHER] : O[F_OTHER] + 2 * w].reshape((2, w))
    tau = F[O[F_TAU] : O[F_TAU] + 2 * n].reshape((2, n))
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
    if P[sc + S_PORTS] != 0.0:
        _port_row(F, P, O, n, row + 3 + 11 * m + 2)


@njit(**JIT)
def _port_row(F, P, O, n, at):
    """A law with ports: its blocks of the row from ``at`` (spec/row.py PORT_BLOCKS): the
    payload each side sent and received, the sensed force in joint space and at the end
    effector; the other side's half of each zero on one side of a split."""
    sc = O[P_SCALARS]
    side = int(P[sc + S_SIDE])
    w = int(P[sc + S_WIDTH])
    room = w - 3 * n
    pay = int(P[sc + S_PAYLOAD])
    for s in range(2):
        own = side < 0 or s == side
        for c in range(pay):
            F[at + s * pay + c] = F[O[F_SENT] + s * room + c] if own else 0.0
            F[at + 2 * pay + s * pay + c] = F[O[F_OTHER] + s * w + 3 * n + c] if own else 0.0
        base = at + 4 * pay
        for c in range(n):
            F[base + s * n + c] = F[O[F_SENSED] + s * (n + 3) + c] if own else 0.0
        for c in range(3):
            F[base + 2 * n + s * 3 + c] = F[O[F_SENSED] + s * (n + 3) + n + c] if own else 0.0


@njit(**JIT)
def no_floor(dt, xi, dxi, p, work):
    """The floor of a law without a barrier (never called: such a law gets no recovery)."""
    return 0.0


def control_step_template(F, I, P, M0, M1, h0, h1, ZW):
    """Steps 1-5 for the law ``LAW_TORQUE`` (floor ``LAW_FLOOR``): not compiled as it stands;
    :mod:`teleop_live.engine.kernel.compose` binds the two names to a law's compiled functions and
    compiles one copy per law.

    From the state and pinocchio's M_o and h (C_o q' + G_o if the law needs "h", else G_o) of
    both arms to the plant's input torque F["u"] and the row (but q'') of this step. ``ZW``
    holds the law's state z of both sides (``law_z`` each), then its scratch (``law_w``
    each). One side of a split (scalar ``side`` >= 0) steps its own arm only: the other arm's
    M and h are not read, its torque and force are zero, its law state is untouched and its
    half of the row is zero; while ``link_safe`` is set, h is G_o and the safe law acts.

    The entry points take few arguments (each costs the call from Python a conversion): the
    offsets O are I's first block, and every per-side array is a flat slice (no reshape)."""
    O = I[:N_OFFSETS]
    sc = O[P_SCALARS]
    n = int(P[sc + S_N])
    dt = P[sc + S_DT]
    t = I[O[I_K]] * dt
    side = int(P[sc + S_SIDE])
    safe = side >= 0 and I[O[I_LINK_SAFE]] != 0
    begin_step(F, I, P, O)
    m = int(P[sc + S_LAW_M])
    zs = int(P[sc + S_LAW_Z])
    ws = int(P[sc + S_LAW_W])
    w = int(P[sc + S_WIDTH])
    room = w - 3 * n  # the ring's room for a payload, per sample (and F["sent"]'s, per side)
    pay = int(P[sc + S_PAYLOAD])
    lp0 = O[P_LAW]
    xi0 = O[F_XI]
    dxi0 = O[F_DXI]
    if P[sc + S_RECOVER] != 0.0 and not safe:
        for s in range(2):
            if side < 0 or s == side:
                w0 = 2 * zs + s * ws
                F[O[F_FLOORS] + s] = LAW_FLOOR(  # noqa: F821
                    dt, F[xi0 + s * n : xi0 + (s + 1) * n], F[dxi0 + s * n : dxi0 + (s + 1) * n],
                    P[lp0 + s * m : lp0 + (s + 1) * m], ZW[w0 : w0 + ws],
                )  # fmt: skip
        recover_step(F, I, P, O)
    if safe:
        safe_torque(F, P, O, h0, h1)
    else:
        for s in range(2):
            if side >= 0 and s != side:
                continue
            a = s * n  # this side's first element in the (2, n) blocks
            od = O[F_OTHER] + s * w
            ka = O[F_K_ACT] + a
            c = O[I_LAW_COUNTS] + 2 * s
            w0 = 2 * zs + s * ws
            if LAW_PORTS:  # noqa: F821  (a constant: numba compiles one branch)
                sn = O[F_SENSED] + s * (n + 3)
                jac = O[F_EE_J] + s * 3 * n
                sent = O[F_SENT] + s * room
                LAW_TORQUE(  # noqa: F821
                    s, t, dt, F[O[F_Q] + a : O[F_Q] + a + n], F[O[F_DQ] + a : O[F_DQ] + a + n],
                    F[O[F_DDQ_SENT] + a : O[F_DDQ_SENT] + a + n],
                    F[od : od + n], F[od + n : od + 2 * n], F[od + 2 * n : od + 3 * n],
                    F[O[F_E] + a : O[F_E] + a + n], F[O[F_DE] + a : O[F_DE] + a + n],
                    F[ka : ka + n], F[ka + 2 * n : ka + 3 * n], F[ka + 4 * n : ka + 5 * n],
                    F[xi0 + a : xi0 + a + n], F[dxi0 + a : dxi0 + a + n],
                    M0 if s == 0 else M1, h0 if s == 0 else h1,
                    P[lp0 + s * m : lp0 + (s + 1) * m],
                    ZW[s * zs : (s + 1) * zs], I[c : c + 2], ZW[w0 : w0 + ws],
                    F[O[F_TAU] + a : O[F_TAU] + a + n],
                    F[sn : sn + n], F[sn + n : sn + n + 3],
                    F[O[F_EE_P] + 3 * s : O[F_EE_P] + 3 * s + 3],
                    F[jac : jac + 3 * n].reshape((3, n)),
                    F[od + 3 * n : od + 3 * n + pay], F[sent : sent + pay],
                )  # fmt: skip
            else:
                LAW_TORQUE(  # noqa: F821
                    s, t, dt, F[O[F_Q] + a : O[F_Q] + a + n], F[O[F_DQ] + a : O[F_DQ] + a + n],
                    F[O[F_DDQ_SENT] + a : O[F_DDQ_SENT] + a + n],
                    F[od : od + n], F[od + n : od + 2 * n], F[od + 2 * n : od + 3 * n],
                    F[O[F_E] + a : O[F_E] + a + n], F[O[F_DE] + a : O[F_DE] + a + n],
                    F[ka : ka + n], F[ka + 2 * n : ka + 3 * n], F[ka + 4 * n : ka + 5 * n],
                    F[xi0 + a : xi0 + a + n], F[dxi0 + a : dxi0 + a + n],
                    M0 if s == 0 else M1, h0 if s == 0 else h1,
                    P[lp0 + s * m : lp0 + (s + 1) * m],
                    ZW[s * zs : (s + 1) * zs], I[c : c + 2], ZW[w0 : w0 + ws],
                    F[O[F_TAU] + a : O[F_TAU] + a + n],
                )  # fmt: skip
    end_step(F, I, P, O)


@njit(**JIT)
def finish_step(F, I, P, ddq0, ddq1):
    """Steps 7-8 once pinocchio gave q'': returns 1 (and changes nothing) if q'' is not
    finite or above 1e8, else counts violations, records q'', pushes the sample into the
    channel and integrates (semi-implicit Euler); then returns 2 if the channel's random
    blocks hold less than a step's draws (the caller refills them before the next step:
    :meth:`teleop_live.core.random_stream.RandomStream.refill_if_low`), else 0."""
    O = I[:N_OFFSETS]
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
    w = int(P[sc + S_WIDTH])
    pay = int(P[sc + S_PAYLOAD])
    slot = O[F_RING] + (k % cap) * 2 * w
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
            F[slot + s * w + j] = F[O[F_Q] + i]
            F[slot + s * w + n + j] = F[O[F_DQ] + i]
            F[slot + s * w + 2 * n + j] = F[O[F_DDQ_SENT] + i]
            F[O[F_DDQ] + i] = a
            F[O[F_DQ] + i] += dt * a
            F[O[F_Q] + i] += dt * F[O[F_DQ] + i]
        if pay > 0:  # the law's payload crosses with the sample
            sent = O[F_SENT] + s * (w - 3 * n)
            for c in range(pay):
                F[slot + s * w + 3 * n + c] = F[sent + c]
    I[O[I_K]] = k + 1
    if I[O[I_RAND]] > P[sc + S_RAND_U_LOW] or I[O[I_RAND] + 1] > P[sc + S_RAND_Z_LOW]:
        return 2
    return 0
