"""The tasks ``teleop-live compare`` runs every law on, as TOML documents, and the worker that
runs one and keeps its recording.

Every task starts from the ``wall`` preset (the sandbox's 2-DOF arms, a 20 kN/m wall 3 cm in
front of the slave, a hand that pushes 10 N for 3 s and lets go), with ``T_m = T_s`` the
delay, so that a law's numbers are comparable across tasks:

- ``contact``: the preset as it is (a push and a release): tracking, force tracking, drift,
  contact, energy and passivity;
- ``network``: the same with normal jitter (``NETWORK_JITTER``) and Gilbert-Elliott bursty
  loss (``NETWORK_GE``) both ways: does the law stay stable on a bad network;
- ``free``: no wall, a multisine hand at the master's end effector (``FREE_TONES``): the
  transmitted impedance Z_t = F_h / v_m in free motion (the feel);
- ``wall``: the wall, the multisine on top of a steady push (``WALL_BIAS``) that keeps the
  slave in contact: Z_t against the wall's Z_e (the transparency).

A task's document is validated by the scenario loader, so a task is an ordinary scenario
anyone can rerun (its TOML is written beside its recording).
"""

from __future__ import annotations

import time
import tomllib
import traceback
from pathlib import Path
from typing import Any

from teleop_live.controllers import spec_of
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import load_scenario, scenario_from_dict
from teleop_live.sweep.grid import apply
from teleop_live.sweep.worker import DIVERGED, FAILED, OK

TASKS = ("contact", "network", "free", "wall")
"""The tasks, in the report's order."""
NETWORK_JITTER = 0.02
"""s, CHOSEN: the scale of the half-normal jitter of the ``network`` task, both ways."""
NETWORK_GE = {"ge_p": 0.02, "ge_r": 0.25, "ge_loss_good": 0.0, "ge_loss_bad": 1.0}
"""CHOSEN: Gilbert-Elliott bursty loss of the ``network`` task: bursts of 4 steps on average,
7.4 % of the samples lost."""
FREE_TONES = {"f_min": 0.1, "f_max": 10.0, "count": 16, "period": 10.0}
"""CHOSEN: the multisine of the ``free`` and ``wall`` tasks (10 s period, 0.1-10 Hz)."""
FREE_FORCE = (1.0, 0.0, 0.0)
"""N, CHOSEN: each tone's amplitude at the master's end effector, along +x (into the wall)."""
WALL_BIAS = (6.0, 0.0, 0.0)
"""N, CHOSEN: the ``wall`` task's steady push under the multisine (it keeps contact)."""
SETTLE = 2.0
"""s: what the identification skips before its whole periods."""


def base(scenario: str | Path = "wall") -> tuple[dict[str, Any], str]:
    """The scenario's TOML document and path (the tasks' common start)."""
    sc = load_scenario(scenario)
    return tomllib.loads(Path(sc.path).read_text(encoding="utf-8")), sc.path


def document(
    data: dict[str, Any], path: str, task: str, law: str, delay: float, duration: float
) -> dict[str, Any]:
    """The TOML document of ``task`` for ``law`` at ``delay`` s each way, validated."""
    doc = apply(data, ("controller", "name"), spec_of(law))
    doc = apply(apply(doc, ("channel", "T_m"), float(delay)), ("channel", "T_s"), float(delay))
    doc = apply(doc, ("scenario", "duration"), float(duration))
    if task == "network":
        for tag in ("m", "s"):
            doc = apply(doc, ("channel", f"jitter_{tag}"), NETWORK_JITTER)
            doc = apply(doc, ("channel", f"jitter_dist_{tag}"), "normal")
            doc = apply(doc, ("channel", f"loss_model_{tag}"), "gilbert_elliott")
            for key, value in NETWORK_GE.items():
                doc = apply(doc, ("channel", f"{key}_{tag}"), value)
        # the jitter rides on the delay: the history must reach it
        doc = apply(doc, ("channel", "max_delay"), max(5.0, 2.0 * delay + 1.0))
    elif task in ("free", "wall"):
        human = {"kind": "multisine", "space": "cartesian", "force": list(FREE_FORCE),
                 **FREE_TONES}  # fmt: skip
        if task == "wall":
            human["bias"] = list(WALL_BIAS)
        doc = {**doc, "human": human}
        if task == "free":
            doc = apply(doc, ("environment", "wall"), False)
    elif task != "contact":
        raise ValueError(f"unknown compare task {task!r}")
    scenario_from_dict(doc, path)  # refused here, by the loader's own words, if it is wrong
    return doc


def record_point(data: dict[str, Any], path: str, out: str) -> dict[str, Any]:
    """Run the scenario ``data`` (a TOML document; ``path`` its file) and keep its recording
    at ``out`` (the numbers are computed from the file, by the parent). Returns ``{"status",
    "wall_s", "cpu_s", "error"}`` with the statuses of :mod:`teleop_live.sweep.worker`."""
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        _, _, error = simulate(scenario_from_dict(data, path), out=out)
        status = DIVERGED if error else OK
    except Exception as exc:  # noqa: BLE001 - reported in the table; the comparison goes on
        status = FAILED
        error = traceback.format_exception_only(exc)[-1].strip()
    return {
        "status": status,
        "wall_s": time.perf_counter() - start,
        "cpu_s": time.thread_time() - cpu,
        "error": error,
    }
