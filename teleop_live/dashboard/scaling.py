"""What the dashboard scales to the arm, from the info message alone (the dashboard never
imports the simulation): the torque limits in force per joint, and the F_h sliders' ranges.

The simulation saturates each joint torque at ``torque_limit`` when the scenario sets one
(> 0), else at the URDF's per-joint effort limits (info ``effort_limits``), else not at all.

An F_h slider spans +-the joint's limit in force (a larger F_h is clipped by the saturation
anyway). A joint with no limit spans +-:data:`FH_GRAVITY_FACTOR` times its gravity torque
scale (:func:`gravity_torque_scale`, from the master's URDF in the info; at least
:data:`FH_MIN_FRACTION` of the arm's largest): room to hold the arm stretched out against
gravity and as much again to move it, on an arm of any size and mass; :data:`DEFAULT_FH_SPAN`
only when the URDF gives no mass at all. Steps are round, about 200 to a range
(:func:`slider_step`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from teleop_live.core.errors import RobotModelError
from teleop_live.spec.urdf_tree import UrdfTree, parse_urdf

#: F_h slider half-range, N m, for a joint with no limit in force whose arm has no masses
#: (the command's own bound is far larger; a person dragging a slider wants a span an arm
#: can take).
DEFAULT_FH_SPAN = 20.0
#: A joint without a torque limit: its F_h slider spans this many times its gravity torque
#: scale.
FH_GRAVITY_FACTOR = 2.0
#: A joint its links barely load (a wrist roll, its CoM near the axis) still spans this
#: fraction of the arm's largest gravity-derived span, so its slider can move it.
FH_MIN_FRACTION = 0.1
#: Gravity the scale is computed with, m/s^2 (the engine's default; info does not carry it).
GRAVITY = 9.81


@dataclass(frozen=True)
class FhSpan:
    """One F_h slider's range and why."""

    span: float
    """Half-range, N m: the slider goes from -span to +span."""
    step: float
    """Slider step, N m."""
    source: str
    """"limit" (the joint's torque limit in force), "gravity" (FH_GRAVITY_FACTOR times its
    gravity torque scale) or "default" (DEFAULT_FH_SPAN)."""

    @property
    def hint(self) -> str:
        """The slider's hint: its range and where it comes from."""
        why = {
            "limit": "this joint's torque limit in force",
            "gravity": f"this joint has no torque limit: {FH_GRAVITY_FACTOR:g}x the largest "
            "gravity torque its links can put on it",
            "default": "this joint has no torque limit",
        }[self.source]
        return f"+-{self.span:g} N m: {why}"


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


def _mass_and_com(tree: UrdfTree, link: str) -> tuple[float, float]:
    """A link's mass, kg, and the distance of its centre of mass from its frame, m (0, 0
    without an <inertial> or a readable mass)."""
    inertial = tree.elements[link].find("inertial")
    if inertial is None:
        return 0.0, 0.0
    mass_e, origin = inertial.find("mass"), inertial.find("origin")
    try:
        mass = float(mass_e.get("value", "0")) if mass_e is not None else 0.0
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()] if origin is not None else []
    except ValueError:
        return 0.0, 0.0
    if not math.isfinite(mass) or mass <= 0.0:
        return 0.0, 0.0
    return mass, math.hypot(*xyz) if len(xyz) == 3 else 0.0


def gravity_torque_scale(tree: UrdfTree, gravity: float = GRAVITY) -> list[float]:
    """Per chain joint, N m: an upper bound of the gravity torque on it at any pose,
    ``g sum_k m_k d_k`` over the links k it carries (locked ones included), with d_k the
    joint offsets from it down to link k plus the link's CoM offset: the torque of the arm
    stretched out level and at right angles to the axis. Pose-free, and blind to the axis'
    direction: a vertical axis (gravity does not load it) gets what its links would weigh at
    those levers, the scale of what it takes to move them."""
    out = []
    for name in tree.chain:
        start = tree.joint(name).child
        total, stack = 0.0, [(start, 0.0)]
        while stack:
            link, lever = stack.pop()
            mass, com = _mass_and_com(tree, link)
            total += mass * (lever + com)
            stack += [(j.child, lever + math.hypot(*j.xyz)) for j in tree.child_joints(link)]
        out.append(gravity * total)
    return out


def _round_up(value: float, digits: int = 2) -> float:
    """``value`` rounded up to ``digits`` significant digits (2.747 -> 2.8)."""
    exponent = math.floor(math.log10(value)) - digits + 1
    scale = 10.0**exponent
    return round(math.ceil(value / scale * (1 - 1e-12)) * scale, -exponent)


def master_tree(info: dict[str, Any]) -> UrdfTree | None:
    """The master's kept tree from the info's URDF (with its ``ee_frame``), or None."""
    xml = info.get("urdf_master")
    if not isinstance(xml, str):
        return None
    ee = (info.get("ee_frame") or {}).get("master")
    try:
        tree = parse_urdf(xml, "master URDF", ee)
    except RobotModelError:
        return None
    return tree if tree.n == int(info["n"]) else None


def fh_spans(info: dict[str, Any], tree: UrdfTree | None = None) -> list[FhSpan]:
    """Each F_h slider's range: the joint's limit in force, else :data:`FH_GRAVITY_FACTOR`
    times its :func:`gravity_torque_scale` (at least :data:`FH_MIN_FRACTION` of the arm's
    largest; 2 significant digits, rounded up) from ``tree`` (default: the master's, read
    from ``info``), else :data:`DEFAULT_FH_SPAN`."""
    limits = limits_in_force(info)
    scales: list[float] | None = None
    if any(v is None for v in limits):
        tree = tree if tree is not None else master_tree(info)
        scales = gravity_torque_scale(tree) if tree is not None else None
    if scales:
        floor = FH_MIN_FRACTION * max(scales)
        scales = [max(v, floor) for v in scales]
    out = []
    for j, limit in enumerate(limits):
        if limit is not None:
            span, source = limit, "limit"
        elif scales is not None and scales[j] > 0.0:
            span, source = _round_up(FH_GRAVITY_FACTOR * scales[j]), "gravity"
        else:
            span, source = DEFAULT_FH_SPAN, "default"
        out.append(FhSpan(span, slider_step(span), source))
    return out


def fh_span(info: dict[str, Any]) -> list[float]:
    """Each F_h slider's half-range, N m (:func:`fh_spans`)."""
    return [s.span for s in fh_spans(info)]


def slider_step(span: float) -> float:
    """A round step giving about 200 steps over +-span (0.01 N m for the SO-101's 2.94)."""
    raw = 2.0 * span / 200.0
    exponent = math.floor(math.log10(raw))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        step = mantissa * 10.0**exponent
        if step >= raw:
            return step
    return 10.0 ** (exponent + 1)
