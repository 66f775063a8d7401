"""Pure builders of the ``info`` and ``state`` messages from a simulation (schema.py's contract)."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np

from teleop_live import schema
from teleop_live.config import field_docs
from teleop_live.controllers import REGISTRY
from teleop_live.scenario import list_presets
from teleop_live.sim import Simulation

_UNIT = re.compile(r",\s*([^,]+?)\.?\s*$")
_NOT_UNIT = {"in", "and", "or", "the", "per", "of", "to", "one", "all", "else", "if"}


def unit_from_doc(doc: str) -> str:
    """The unit in a docstring's trailing ``', unit.'`` (e.g. ``'gain, N m/rad.'``), else ''."""
    m = _UNIT.search(doc)
    if not m:
        return ""
    unit = m.group(1).strip()
    words = unit.split()
    ok = (
        len(unit) <= 20
        and any(c.isalpha() for c in unit)
        and all(len(w) <= 8 and w.lower() not in _NOT_UNIT for w in words)
        and re.fullmatch(r"[A-Za-z0-9/^()*\-. ]+", unit) is not None
        and unit[0] not in "(-"
    )
    return unit if ok else ""


def _docs(cls: type) -> dict[str, str]:
    """Field docstrings of ``cls`` and its dataclass bases (a subclass's win)."""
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
    """For each controller: field -> {value, default, doc, unit, min, max}."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for name, cls in REGISTRY.items():
        defaults = cls.Gains()
        current = gains.get(name, defaults)
        docs = _docs(cls.Gains)
        out[name] = {
            f.name: {
                "value": _jsonable(getattr(current, f.name)),
                "default": _jsonable(getattr(defaults, f.name)),
                "doc": docs.get(f.name, ""),
                "unit": unit_from_doc(docs.get(f.name, "")),
                "min": None,
                "max": None,
            }
            for f in dataclasses.fields(cls.Gains)
        }
    return out


def build_info(sim: Simulation, speed: float) -> dict[str, Any]:
    """The ``info`` message: robot, URDFs, controllers and gains, delays, envelope, scenario."""
    sc = sim.scenario
    ch = sim.channel
    env = sc.environment
    half = sc.robot.spacing / 2.0
    return {
        "type": schema.INFO,
        "n": sim.n,
        "joint_names": list(sim.nominal[0].joint_names),
        "urdf_master": sc.urdf_path("master").read_text(encoding="utf-8"),
        "urdf_slave": sc.urdf_path("slave").read_text(encoding="utf-8"),
        "dt": sim.dt,
        "controller": sim.controller.name,
        "controllers": controllers_info(sim.gains),
        "delays": {
            "T_m": float(ch.delays[0].spec.value),
            "T_s": float(ch.delays[1].spec.value),
            "jitter_m": float(ch.jitter[0]),
            "jitter_s": float(ch.jitter[1]),
            "loss_m": float(ch.loss[0]),
            "loss_s": float(ch.loss[1]),
        },
        "envelope": {
            "k0": float(sim.envelope.k0[0]),
            "k_inf": float(sim.envelope.k_inf[0]),
            "l": float(sim.envelope.l[0]),
        },
        "torque_limit": float(sim.torque_limit) if sim.torque_limit > 0 else None,
        "handle_stiffness": float(sim.handle_stiffness),
        "speed": float(speed),
        "scenario": sc.sim.name,
        "presets": list_presets(),
        "wall": {"point": list(env.point), "normal": list(env.normal)} if env.wall else None,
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


def build_state(sim: Simulation, status: LoopStatus) -> dict[str, Any]:
    """The ``state`` message of the last step (before any step: the initial state)."""
    s = sim.sample()
    if sim.k == 0:  # nothing stepped yet: show the initial configuration, not zeros
        n = sim.n
        s = {name: v.copy() for name, v in s.items()}
        s["qm"], s["qs"] = sim.q[0].copy(), sim.q[1].copy()
        s["dqm"], s["dqs"] = sim.dq[0].copy(), sim.dq[1].copy()
        s["qm_delayed"], s["qs_delayed"] = sim.q[0].copy(), sim.q[1].copy()
        for name in ("kam", "kbm", "kas", "kbs"):
            s[name] = sim.k0[0 if name[1] == "a" else 1][0 if name[2] == "m" else 1][:n].copy()
    ee_m, ee_s = sim.ee_positions()
    clamps = sim.barrier_clamps
    msg: dict[str, Any] = {
        "type": schema.STATE,
        "seq": status.seq,
        "t": float(s["t"][0]),
        "Tm": float(s["Tm"][0]),
        "Ts": float(s["Ts"][0]),
        "xi_norm_m": float(np.linalg.norm(s["xim"])),
        "xi_norm_s": float(np.linalg.norm(s["xis"])),
        "rtf": float(status.rtf),
        "lag": float(status.lag),
        "speed": float(status.speed),
        "paused": bool(status.paused),
        "controller": sim.controller.name,
        "deadline_misses": int(status.deadline_misses),
        "violations": {"m": int(sim.violation_samples[0]), "s": int(sim.violation_samples[1])},
        "barrier_clamps": {"m": int(clamps[0]), "s": int(clamps[1])},
        "ee_m": ee_m.tolist(),
        "ee_s": ee_s.tolist(),
        "fh_cart": np.asarray(sim.fh_cart, dtype=float).tolist(),
        "fe_cart": np.asarray(sim.fe_cart, dtype=float).tolist(),
    }
    for name in schema.STATE_VECTORS:
        msg[name] = np.asarray(s[name], dtype=float).tolist()
    return msg
