"""What the dashboard scales to the arm, from the info message alone (the dashboard never
imports the simulation): the torque limits in force per joint, and the F_h sliders' ranges.

The simulation saturates each joint torque at ``torque_limit`` when the scenario sets one
(> 0), else at the URDF's per-joint effort limits (info ``effort_limits``), else not at all.
"""

from __future__ import annotations

import math
from typing import Any

#: F_h slider half-range, N m, for a joint with no limit in force (the command's own bound
#: is far larger; a person dragging a slider wants a span an arm can take).
DEFAULT_FH_SPAN = 20.0


def _finite(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) and value > 0 else None


def limits_in_force(info: dict[str, Any], side: str = "master") -> list[float | None]:
    """The torque limit in force on each joint of ``side``, N m (None: none)."""
    n = int(info["n"])
    global_limit = _finite(info.get("torque_limit"))
    if global_limit is not None:
        return [global_limit] * n
    given = (info.get("effort_limits") or {}).get(side) or []
    return [_finite(given[j]) if j < len(given) else None for j in range(n)]


def limits_text(info: dict[str, Any]) -> str:
    """In words: which torque limits are in force ("the URDF's effort limits: ...")."""
    if _finite(info.get("torque_limit")) is not None:
        return f"in force: {float(info['torque_limit']):g} N m on every joint"
    limits = limits_in_force(info)
    if all(v is None for v in limits):
        return "in force: none (torques are not saturated)"
    values = ", ".join("none" if v is None else f"{v:g}" for v in limits)
    return f"in force: the URDF's effort limits, per joint: {values} N m"


def fh_span(info: dict[str, Any]) -> list[float]:
    """Each F_h slider's half-range, N m: the joint's limit in force, else
    :data:`DEFAULT_FH_SPAN`."""
    return [v if v is not None else DEFAULT_FH_SPAN for v in limits_in_force(info)]


def slider_step(span: float) -> float:
    """A round step giving about 200 steps over +-span (0.01 N m for the SO-101's 2.94)."""
    raw = 2.0 * span / 200.0
    exponent = math.floor(math.log10(raw))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        step = mantissa * 10.0**exponent
        if step >= raw:
            return step
    return 10.0 ** (exponent + 1)
