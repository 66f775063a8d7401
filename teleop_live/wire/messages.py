"""Pure builders of the ``info`` and ``state`` messages from a simulation (schema.py's contract)."""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from teleop_live.controllers import REGISTRY
from teleop_live.core.params import field_docs, params
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import list_presets
from teleop_live.wire import schema


@functools.cache
def _docs(cls: type) -> dict[str, str]:
    """Field docstrings of ``cls`` and its dataclass bases (a subclass's win). Cached: reading
    them parses the module's source, some 30 ms that would stall the loop at every info."""
    docs: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if dataclasses.is_dataclass(base):
            docs.update(field_docs(base))
    return docs


def _jsonable(value: Any) -> Any:
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


def controllers_info(gains: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """For each controller: field -> {value, default, doc, unit, min, max, paper, practice}.

    ``unit``, ``min`` and ``max`` are the ones declared in the gains dataclass's field metadata
    (:func:`teleop_live.core.params.param`; null if unbounded); ``doc`` is the field's docstring;
    ``paper`` is, for a practice option, the value that gives the paper's law as written, and
    ``practice`` the value its switch turns on (both null for every other field; practice null:
    the default).
    """
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name, cls in REGISTRY.items():
        defaults = cls.Gains()
        current = gains.get(name, defaults)
        docs = _docs(cls.Gains)
        out[name] = {
            field: {
                "value": _jsonable(getattr(current, field)),
                "default": _jsonable(getattr(defaults, field)),
                "doc": docs.get(field, ""),
                "unit": spec.unit,
                "min": spec.min,
                "max": spec.max,
                "paper": _jsonable(spec.paper),
                "practice": _jsonable(spec.practice),
            }
            for field, spec in params(cls.Gains).items()
        }
    return out


def build_info(sim: Simulation, speed: float) -> dict[str, Any]:
    """The ``info`` message: robot, URDFs, controllers and gains, delays, envelope, scenario."""
    sc = sim.scenario
    ch = sim.channel
    env = sim.environment
    half = sc.robot.spacing / 2.0
    return {
        "type": schema.INFO,
        "n": sim.n,
        "joint_names": list(sim.nominal[0].joint_names),
        "urdf_master": sc.urdf_path("master").read_text(encoding="utf-8"),
        "urdf_slave": sc.urdf_path("slave").read_text(encoding="utf-8"),
        # The end-effector links the simulation read the URDFs with: they decide the chain,
        # and so which joints are locked, for the dashboard's drawing too.
        "ee_frame": {
            side: arm.ee_frame for side, arm in zip(("master", "slave"), sim.nominal, strict=True)
        },
        "dt": sim.dt,
        "controller": sim.controller.name,
        "controllers": controllers_info(sim.gains),
        "delays": {
            "T_m": float(ch.specs[0].value),
            "T_s": float(ch.specs[1].value),
            "jitter_m": float(ch.jitter[0]),
            "jitter_s": float(ch.jitter[1]),
            "loss_m": float(ch.loss[0]),
            "loss_s": float(ch.loss[1]),
            "max_delay_rate": float(max(ch.max_rate)),
            **{
                f"{name}_{tag}": getattr(link, name)  # the network models, per direction
                for tag, link in zip("ms", ch.links, strict=True)
                for name in params(link)
            },
        },
        "envelope": {
            "k0": float(sim.envelope.k0[0]),
            "k_inf": float(sim.envelope.k_inf[0]),
            "l": float(sim.envelope.l[0]),
        },
        "torque_limit": float(sim.torque_limit) if sim.torque_limit > 0 else None,
        "effort_limits": {
            side: [float(v) if np.isfinite(v) else None for v in arm.effort_limits]
            for side, arm in zip(("master", "slave"), sim.nominal, strict=True)
        },
        "recovery": {
            "method": sim.recovery,
            "margin": float(sim.recovery_margin),
            "methods": list(schema.RECOVERY_METHODS),
            "active": bool(sim.recovering_enabled),
        },
        "handle_stiffness": float(sim.handle_stiffness),
        "demo": {"available": sim.human.kind != "none", "active": sim.script_on},
        "speed": float(speed),
        "scenario": sc.sim.name,
        "presets": list_presets(),
        "wall": {
            "point": list(env.point),
            "normal": list(env.normal),
            "stiffness": float(env.stiffness),
            "damping": float(env.damping),
            "offset": float(sim.wall_offset),
        }
        if env.wall
        else None,
        "base_offset": {"master": [0.0, -half, 0.0], "slave": [0.0, half, 0.0]},
    }


@dataclasses.dataclass
class LoopStatus:
    """The loop's figures a state message carries (filled by the server)."""

    seq: int = 0
    """Sequence number of the state message."""
    rtf: float = 0.0
    """Real-time factor over the last second."""
    lag: float = 0.0
    """Worst wall-minus-simulated time since the last state message, wall s."""
    speed: float = 1.0
    """Commanded speed factor."""
    paused: bool = False
    """Whether the loop is paused."""
    deadline_misses: int = 0
    """Wakeups that found the loop behind by more than the tolerance, so far."""
    commands_refused: int = 0
    """Commands answered with an error so far (bad on arrival or not applicable)."""
    commands_dropped: int = 0
    """Commands dropped unread over the command budget so far."""


def build_state(sim: Simulation, status: LoopStatus) -> dict[str, Any]:
    """The ``state`` message of the last step (before any step: the initial state)."""
    if sim.k > 0:  # the usual case: the row as one list, sliced (the state's rate is costly)
        values, layout = sim.row.tolist(), sim.layout
        return _state_message(sim, status, {name: values[sl] for name, sl in layout.items()})
    # nothing stepped yet: show the initial configuration, not zeros
    n = sim.n
    s = {name: v.copy() for name, v in sim.sample().items()}
    s["qm"], s["qs"] = sim.q[0].copy(), sim.q[1].copy()
    s["dqm"], s["dqs"] = sim.dq[0].copy(), sim.dq[1].copy()
    s["qm_delayed"], s["qs_delayed"] = sim.q[0].copy(), sim.q[1].copy()
    for name in ("kam", "kbm", "kas", "kbs"):
        s[name] = sim.k0[0 if name[1] == "a" else 1][0 if name[2] == "m" else 1][:n].copy()
    lists = {name: np.asarray(v, dtype=float).tolist() for name, v in s.items()}
    return _state_message(sim, status, lists)


def _norm(x: list[float]) -> float:
    """numpy.linalg.norm of a vector, bit for bit: sqrt(x . x)."""
    v = np.asarray(x, dtype=float)
    return math.sqrt(float(v.dot(v)))


def _state_message(
    sim: Simulation, status: LoopStatus, s: dict[str, list[float]]
) -> dict[str, Any]:
    ee_m, ee_s = sim.ee_positions()
    clamps = sim.barrier_clamps
    msg: dict[str, Any] = {
        "type": schema.STATE,
        "seq": status.seq,
        "t": s["t"][0],
        "Tm": s["Tm"][0],
        "Ts": s["Ts"][0],
        "Tm_set": float(sim.channel.target[0]),
        "Ts_set": float(sim.channel.target[1]),
        "xi_norm_m": _norm(s["xim"]),
        "xi_norm_s": _norm(s["xis"]),
        "fh_norm": _norm(s["fh"]),
        "fe_norm": _norm(s["fe"]),
        "po_m": float(sim.passivity.po_m),  # teleop_live/engine/passivity.py
        "po_s": float(sim.passivity.po_s),
        "rtf": float(status.rtf),
        "lag": float(status.lag),
        "speed": float(status.speed),
        "paused": bool(status.paused),
        "compiling": bool(sim.compiling),
        "controller": sim.controller.name,
        "deadline_misses": int(status.deadline_misses),
        "commands": {
            "refused": int(status.commands_refused),
            "dropped": int(status.commands_dropped),
        },
        "violations": {"m": int(sim.violation_samples[0]), "s": int(sim.violation_samples[1])},
        "barrier_clamps": {"m": int(clamps[0]), "s": int(clamps[1])},
        "recoveries": {"m": int(sim.recoveries[0]), "s": int(sim.recoveries[1])},
        "recovering": {"m": bool(sim.recovering[0]), "s": bool(sim.recovering[1])},
        "ee_m": ee_m.tolist(),
        "ee_s": ee_s.tolist(),
        "fh_cart": np.asarray(sim.fh_cart, dtype=float).tolist(),
        "fe_cart": np.asarray(sim.fe_cart, dtype=float).tolist(),
    }
    for name in schema.STATE_VECTORS:
        msg[name] = s[name]
    return msg
