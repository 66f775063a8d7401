"""The field's measures of a run, from a recording's arrays and meta (so anyone can recompute):
position and force tracking, drift, free-motion speed against the envelope's bound, contact
with the wall, and the energy at the ports. docs/compare.md defines each and cites its source.

Sign conventions (teleop_live/spec/row.py): ``fh`` is F_h, the hand's joint torque on the
master (M q'' + ... = tau + F_h); ``fe`` is F_e, the slave's joint torque on its environment
(M q'' + ... = tau - F_e). Speeds and forces are joint-space Euclidean norms unless named
Cartesian (``_ee``). The arms come from the meta's URDFs (:func:`arms`), as the simulation
builds them. Every threshold below is CHOSEN.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from teleop_live.controllers import DEFAULT
from teleop_live.core.errors import TeleopError
from teleop_live.spec.plant import per_joint
from teleop_live.spec.robot import ModelPerturbation, RobotModel

CONTACT_FORCE = 0.05
"""|F_e| above which the slave is in contact, N m (CHOSEN: the wall's F_e is exactly 0 off it;
0.05 N m is 0.1 N at the sandbox's 0.5 m reach)."""
STEADY_SPEED = 0.05
"""Both arms' |q'| below this in steady contact, rad/s (CHOSEN: 2.5 cm/s at 0.5 m; a slave
held on a frictionless wall still slides along it at about 0.02 rad/s)."""
STEADY_DURATION = 0.2
"""The shortest stretch of steady contact that counts, s (CHOSEN)."""
REST_SPEED = 0.01
"""Both arms' |q'| below this at rest, rad/s (CHOSEN)."""
REST_WINDOW = 0.5
"""How long the speeds stay below REST_SPEED for a rest, s (CHOSEN)."""
HAND_FORCE = 0.05
"""|F_h| above which the hand is on the master, N m (CHOSEN, as CONTACT_FORCE)."""

THRESHOLDS = {
    "contact_force": CONTACT_FORCE, "steady_speed": STEADY_SPEED,
    "steady_duration": STEADY_DURATION, "rest_speed": REST_SPEED, "rest_window": REST_WINDOW,
    "hand_force": HAND_FORCE,
}  # fmt: skip


# --- the arms, the sampling -----------------------------------------------------------------
def arms(meta: dict[str, Any]) -> dict[str, list[RobotModel]]:
    """{"nominal": [master, slave], "actual": [master, slave]} from the meta's URDFs, built as
    teleop_live/engine/simulation.py builds them (the actual arms perturbed by [plant])."""
    robot, plant = meta["robot"], meta["plant"]
    urdfs = [Path(robot[f"urdf_{side}_path"]) for side in ("master", "slave")]
    for path in urdfs:
        if not path.is_file():
            raise TeleopError(f"the recording's URDF is not here: {path}")
    pert = ModelPerturbation(
        tuple(plant["mass_scale"]), tuple(plant["inertia_scale"]), tuple(plant["length_scale"])
    )
    ee = robot.get("ee_frame") or None
    grav, arm = tuple(robot["gravity"]), tuple(robot["armature"])
    return {
        "nominal": [RobotModel.from_urdf(u, None, ee, grav, arm) for u in urdfs],
        "actual": [RobotModel.from_urdf(u, pert, ee, grav, arm) for u in urdfs],
    }


def _period(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> float:
    """The sampling period, s (as teleop_live/run/metrics.py takes it)."""
    t = arrays["t"]
    return float(t[1] - t[0]) if t.size > 1 else float(meta["sim"]["dt"])


def delayed_master(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> np.ndarray:
    """q_m(t - T_m), (N, n): the recording's ``qm_delayed`` when it has one, else rebuilt as
    docs/recordings.md rebuilds e_m: ``qm[k - round(Tm[k] / h)]`` (h the sampling period;
    an index below 0: the initial state)."""
    if "qm_delayed" in arrays:
        return np.asarray(arrays["qm_delayed"], dtype=float)
    qm = arrays["qm"]
    k = np.arange(qm.shape[0])
    j = k - np.rint(arrays["Tm"] / _period(arrays, meta)).astype(int)
    q0 = np.asarray(meta.get("initial", {}).get("q_m") or qm[0], dtype=float)
    return np.where((j >= 0)[:, None], qm[np.maximum(j, 0)], q0)


def _norm(x: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x, axis=1)


def _fk(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """End-effector positions, (N, 3)."""
    return np.array([robot.ee_position(qk) for qk in q]).reshape(len(q), 3)


def _ee_speed(robot: RobotModel, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """|J(q) q'|, (N,), m/s."""
    return np.array(
        [np.linalg.norm(robot.ee_jacobian(qk) @ vk) for qk, vk in zip(q, dq, strict=True)]
    )


def _long_runs(mask: np.ndarray, count: int) -> np.ndarray:
    """The samples of ``mask`` that lie in a run of at least ``count`` True samples."""
    out = np.zeros(mask.size, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= count:
            out[start:stop] = True
    return out


def _samples(seconds: float, h: float) -> int:
    return max(1, int(math.ceil(seconds / h - 1e-9)))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _list(x: np.ndarray) -> list[float | None]:
    return [_finite(v) for v in np.asarray(x, dtype=float).ravel()]


def in_contact(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The samples with the slave in contact: |F_e| > CONTACT_FORCE, (N,) bool."""
    return _norm(arrays["fe"]) > CONTACT_FORCE


# --- the measures ---------------------------------------------------------------------------
def position_tracking(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list[RobotModel]]
) -> dict[str, Any]:
    """q_m(t - T_m) - q_s(t): RMS and max |.| per joint, rad; and the end effectors'
    |x_m(q_m(t - T_m)) - x_s(q_s(t))| (each side's nominal FK), RMS and max, m."""
    qmd = delayed_master(arrays, meta)
    err = qmd - arrays["qs"]  # (N, n)
    nom = models["nominal"]
    cart = _norm(_fk(nom[0], qmd) - _fk(nom[1], arrays["qs"]))
    return {
        "rms": _list(np.sqrt(np.mean(err**2, axis=0))),
        "max": _list(np.abs(err).max(axis=0)),
        "rms_ee": _finite(np.sqrt(np.mean(cart**2))),
        "max_ee": _finite(cart.max()),
    }


def steady_contact(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> np.ndarray:
    """The samples of steady contact, (N,) bool: in contact (:func:`in_contact`) with both
    |q'_m| and |q'_s| below STEADY_SPEED, in a stretch of at least STEADY_DURATION."""
    slow = (_norm(arrays["dqm"]) < STEADY_SPEED) & (_norm(arrays["dqs"]) < STEADY_SPEED)
    count = _samples(STEADY_DURATION, _period(arrays, meta))
    return _long_runs(in_contact(arrays) & slow, count)


def force_tracking(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> dict[str, Any] | None:
    """F_h against F_e = J_s^T f_e over steady contact (joint space): the means of
    |F_h| / |F_e| and of |F_h - F_e| / |F_e|; the same over the steady samples with the hand
    on (|F_h| > HAND_FORCE: ``_pushing``, None if none); None with no steady contact."""
    steady = steady_contact(arrays, meta)
    if not steady.any():
        return None
    h = _period(arrays, meta)
    pushing = steady & (_norm(arrays["fh"]) > HAND_FORCE)
    out: dict[str, Any] = {"samples": int(steady.sum()), "time": float(steady.sum() * h),
                           "time_pushing": float(pushing.sum() * h)}  # fmt: skip
    for mask, tail in ((steady, ""), (pushing, "_pushing")):
        fh, fe = arrays["fh"][mask], arrays["fe"][mask]
        size = _norm(fe)
        some = bool(mask.any())
        out[f"ratio{tail}"] = _finite(np.mean(_norm(fh) / size)) if some else None
        out[f"relative_error{tail}"] = _finite(np.mean(_norm(fh - fe) / size)) if some else None
    return out


def drift(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list[RobotModel]]
) -> dict[str, Any] | None:
    """|q_m - q_s| at rest after the last contact ends (rad per joint; and the end effectors'
    |x_m - x_s|, nominal FK, m): the mean over the rest samples and the value at the last one.
    Rest: both |q'| below REST_SPEED for REST_WINDOW or longer. With no contact, after the
    start; None if never at rest after it (also when the contact lasts to the end)."""
    contact = np.flatnonzero(in_contact(arrays))
    after = np.zeros(arrays["t"].size, dtype=bool)
    after[(contact[-1] + 1) if contact.size else 0 :] = True
    slow = (_norm(arrays["dqm"]) < REST_SPEED) & (_norm(arrays["dqs"]) < REST_SPEED)
    rest = _long_runs(after & slow, _samples(REST_WINDOW, _period(arrays, meta)))
    if not rest.any():
        return None
    qm, qs = arrays["qm"][rest], arrays["qs"][rest]
    gap = np.abs(qm - qs)
    nom = models["nominal"]
    cart = _norm(_fk(nom[0], qm) - _fk(nom[1], qs))
    return {
        "from": float(arrays["t"][rest][0]),
        "time": float(rest.sum() * _period(arrays, meta)),
        "mean": _list(gap.mean(axis=0)),
        "last": _list(gap[-1]),
        "mean_ee": _finite(cart.mean()),
        "last_ee": _finite(cart[-1]),
    }


def reference_lag(meta: dict[str, Any]) -> float:
    """beta, the paper's law's reference lag in the meta's gains (ref_lag), s; 0 without."""
    return float(meta.get("gains", {}).get(DEFAULT, {}).get("ref_lag", 0.0))


def speed_bound(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], free: np.ndarray
) -> tuple[np.ndarray, float, float]:
    """The envelope's bound on each joint's speed under law (16): k_inf / (T + 2 beta), rad/s,
    with T = T_m + T_s (the mean over the ``free`` samples), beta :func:`reference_lag` and
    k_inf the master's final bound (the larger of k_a and k_b) per joint; also T and beta.

    Why: with the pair moving together at q', the slave tracking its reference closely (e_s ~ 0)
    and each side's reference lagged by beta, q_s(t) ~ q_m(t - T_m - beta) and the master's
    reference is q_s(t - T_s - beta) ~ q_m(t - T - 2 beta); so e_m ~ q' (T + 2 beta), and
    |e_m| <= k_inf gives |q'| <= k_inf / (T + 2 beta). Split evenly between the sides the
    errors would allow twice that: the bound is an order, not a ceiling.
    """
    n = arrays["qm"].shape[1]
    env = meta["envelope"]
    bounds = []
    for b in ("a", "b"):
        override = env.get(f"master_{b}")
        bounds.append(per_joint(tuple(override["k_inf"] if override else env["k_inf"]), n, "k_inf"))
    k_inf = np.maximum(*bounds)
    T = float(np.mean((arrays["Tm"] + arrays["Ts"])[free])) if free.any() else 0.0
    beta = reference_lag(meta)
    return k_inf / (T + 2.0 * beta) if T + 2.0 * beta > 0 else np.full(n, np.inf), T, beta


def free_motion(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list[RobotModel]]
) -> dict[str, Any] | None:
    """The master's speed under the hand in free motion (|F_h| > HAND_FORCE, no contact):
    peak and mean |q'_m| (joint norm, rad/s), peak |q'_m,j| per joint, peak and mean EE speed
    |J_m q'_m| (nominal, m/s), beside :func:`speed_bound`; None if the hand never moves it free."""
    free = (_norm(arrays["fh"]) > HAND_FORCE) & ~in_contact(arrays)
    if not free.any():
        return None
    dq = arrays["dqm"][free]
    speed = _norm(dq)
    ee = _ee_speed(models["nominal"][0], arrays["qm"][free], dq)
    bound, T, beta = speed_bound(arrays, meta, free)
    return {
        "time": float(free.sum() * _period(arrays, meta)),
        "peak": _finite(speed.max()),
        "mean": _finite(speed.mean()),
        "peak_per_joint": _list(np.abs(dq).max(axis=0)),
        "peak_ee": _finite(ee.max()),
        "mean_ee": _finite(ee.mean()),
        "bound_per_joint": _list(bound),
        "bound": _finite(float(np.linalg.norm(bound))),
        "round_trip": T,
        "beta": beta,
    }


def least_norm_force(J: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """The Cartesian force f of least norm with J^T f = ``torque`` (J (3, n)), N: a joint
    torque read as a force at the end effector (exact for one applied there)."""
    return np.linalg.lstsq(J.T, torque, rcond=None)[0]


def wall_forces(arrays: dict[str, np.ndarray], models: dict[str, list[RobotModel]]) -> np.ndarray:
    """The slave's force on the wall, (N, 3), N: the f of least norm with J_s^T f = F_e (the
    slave's actual J, as the simulation's wall uses it)."""
    slave = models["actual"][1]
    out = np.zeros((arrays["t"].size, 3))
    for k in np.flatnonzero(in_contact(arrays)):
        J = slave.ee_jacobian(arrays["qs"][k])
        out[k] = least_norm_force(J, arrays["fe"][k])
    return out


def contact(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list[RobotModel]]
) -> dict[str, Any]:
    """The contact with the wall: its time, the peak force (N, :func:`wall_forces`; and the
    peak of ``fe_ee_sensed`` when recorded: a law that reads no end-effector force records
    zeros there), the peak penetration (m: -(x_s - p) . n_hat with the slave's actual FK and
    the meta's [environment] point p and normal n_hat; None with no wall) and the largest
    speed into the wall while in contact (m/s)."""
    touching = in_contact(arrays)
    h = _period(arrays, meta)
    t = arrays["t"]
    out: dict[str, Any] = {
        "contact": bool(touching.any()),
        "time": float(touching.sum() * h),
        "first": float(t[touching][0]) if touching.any() else None,
        "last": float(t[touching][-1]) if touching.any() else None,
        "peak_force": _finite(_norm(wall_forces(arrays, models)).max()) if t.size else 0.0,
        "peak_force_sensed": (
            _finite(_norm(arrays["fe_ee_sensed"]).max()) if "fe_ee_sensed" in arrays else None
        ),
        "penetration": None,
        "impact_speed": None,
    }
    env = meta.get("environment", {})
    if env.get("wall"):
        normal = np.asarray(env["normal"], dtype=float)
        normal = normal / np.linalg.norm(normal)
        slave = models["actual"][1]
        depth = -(_fk(slave, arrays["qs"]) - np.asarray(env["point"], dtype=float)) @ normal
        out["penetration"] = _finite(max(float(depth.max()), 0.0))
        if touching.any():
            vn = np.array(
                [-(slave.ee_jacobian(q) @ v) @ normal
                 for q, v in zip(arrays["qs"][touching], arrays["dqs"][touching], strict=True)]
            )  # fmt: skip
            out["impact_speed"] = _finite(max(float(vn.max()), 0.0))
    return out


def energy_series(
    arrays: dict[str, np.ndarray], meta: dict[str, Any],
    models: dict[str, list[RobotModel]] | None = None,
) -> dict[str, np.ndarray]:  # fmt: skip
    """The energies as time series, (N,) each, J (each sample's power held for one period h,
    so E[k] = h sum_{i <= k} P[i]):

    - ``hand``: PO_m(t) = int F_h . q'_m dt, the energy the hand puts into the master;
    - ``environment``: PO_s(t) = -int F_e . q'_s dt, the energy the environment puts into the
      slave (negative while the slave does work on it);
    - ``port``: E = PO_m + PO_s = int (F_h . q'_m - F_e . q'_s) dt, into the teleoperator at
      both ports. The issue's int (F_h q'_m + F_e q'_s) dt takes F_e as the environment's force
      on the slave, which is -``fe``: the same E;
    - ``controllers``: int ((tau_m - G_o(q_m)) . q'_m + (tau_s - G_o(q_s)) . q'_s) dt, what the
      controllers and the channel put into the arms beyond the nominal gravity compensation.
    """
    models = arms(meta) if models is None else models
    h = _period(arrays, meta)
    nom = models["nominal"]
    hand = np.einsum("ij,ij->i", arrays["fh"], arrays["dqm"])
    env = -np.einsum("ij,ij->i", arrays["fe"], arrays["dqs"])
    ctl = np.zeros(arrays["t"].size)
    for side, s in enumerate("ms"):
        q, dq, tau = arrays[f"q{s}"], arrays[f"dq{s}"], arrays[f"tau{s}"]
        g = np.array([nom[side].gravity(qk) for qk in q]).reshape(q.shape)
        ctl += np.einsum("ij,ij->i", tau - g, dq)
    po_m, po_s = np.cumsum(hand) * h, np.cumsum(env) * h
    return {
        "t": arrays["t"], "hand": po_m, "environment": po_s, "port": po_m + po_s,
        "controllers": np.cumsum(ctl) * h,
    }  # fmt: skip


def energy(
    arrays: dict[str, np.ndarray], meta: dict[str, Any], models: dict[str, list[RobotModel]]
) -> dict[str, Any]:
    """The final and least values of :func:`energy_series`, J."""
    e = energy_series(arrays, meta, models)
    out: dict[str, Any] = {}
    for key, name in (("port", "port"), ("controllers", "controllers"),
                      ("hand", "po_master"), ("environment", "po_slave")):  # fmt: skip
        series = e[key]
        out[f"{name}_final"] = _finite(series[-1]) if series.size else 0.0
        out[f"{name}_min"] = _finite(series.min()) if series.size else 0.0
    return out


def field_metrics(
    arrays: dict[str, np.ndarray], meta: dict[str, Any],
    models: dict[str, list[RobotModel]] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Every measure of this module, JSON-serialisable (floats, None, lists); the thresholds
    it used under ``thresholds``. ``models``: the meta's arms (:func:`arms`), if built."""
    models = arms(meta) if models is None else models
    return {
        "thresholds": dict(THRESHOLDS),
        "tracking": position_tracking(arrays, meta, models),
        "force_tracking": force_tracking(arrays, meta),
        "drift": drift(arrays, meta, models),
        "free_motion": free_motion(arrays, meta, models),
        "contact": contact(arrays, meta, models),
        "energy": energy(arrays, meta, models),
    }


def _fmt(x: Any, spec: str) -> str:
    if x is None:
        return "-"
    if isinstance(x, list):
        return " ".join(_fmt(v, spec) for v in x)
    return format(x, spec)


def format_field(m: dict[str, Any]) -> str:
    """The field's measures as lines for the terminal ("-": not measured)."""
    tr, ft, dr, fm, ct, en = (m[k] for k in ("tracking", "force_tracking", "drift",
                                               "free_motion", "contact", "energy"))  # fmt: skip
    none: dict[str, Any] = {}
    ft, dr, fm = ft or none, dr or none, fm or none
    rows = [
        ("tracking RMS / max (rad)", f"{_fmt(tr['rms'], '.4f')} / {_fmt(tr['max'], '.4f')}"),
        ("tracking EE RMS / max (m)", f"{_fmt(tr['rms_ee'], '.4f')} / {_fmt(tr['max_ee'], '.4f')}"),
        ("steady contact (s)", _fmt(ft.get("time"), ".3f")),
        ("|F_h| / |F_e|, rel. error", f"{_fmt(ft.get('ratio'), '.3f')}, "
                                      f"{_fmt(ft.get('relative_error'), '.3f')}"),
        ("  with the hand on", f"{_fmt(ft.get('ratio_pushing'), '.3f')}, "
                               f"{_fmt(ft.get('relative_error_pushing'), '.3f')}"),
        ("drift at rest (rad; m)", f"{_fmt(dr.get('mean'), '.4f')}; "
                                   f"{_fmt(dr.get('mean_ee'), '.4f')}"),
        ("free speed peak / mean (rad/s)", f"{_fmt(fm.get('peak'), '.3f')} / "
                                           f"{_fmt(fm.get('mean'), '.3f')}"),
        ("  per joint peak; bound (16)", f"{_fmt(fm.get('peak_per_joint'), '.3f')}; "
                                         f"{_fmt(fm.get('bound_per_joint'), '.3f')}"),
        ("free EE speed peak / mean (m/s)", f"{_fmt(fm.get('peak_ee'), '.3f')} / "
                                            f"{_fmt(fm.get('mean_ee'), '.3f')}"),
        ("contact (s)", _fmt(ct["time"], ".3f")),
        ("peak wall force (N)", _fmt(ct["peak_force"], ".2f")),
        ("penetration (mm)", _fmt(None if ct["penetration"] is None else 1e3 * ct["penetration"],
                                  ".2f")),
        ("port energy final / min (J)", f"{_fmt(en['port_final'], '.3f')} / "
                                        f"{_fmt(en['port_min'], '.3f')}"),
        ("controllers' energy (J)", _fmt(en["controllers_final"], ".3f")),
        ("PO_m min, PO_s min (J)", f"{_fmt(en['po_master_min'], '.3f')}, "
                                   f"{_fmt(en['po_slave_min'], '.3f')}"),
    ]  # fmt: skip
    return "\n".join(["field (docs/compare.md)"] + [f"  {a:32s}{b}" for a, b in rows])
