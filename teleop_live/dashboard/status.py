"""The status line (simulated time, real-time factor, lag, misses, violations, connection) and
the two badges shown above it: connection and constraint (violations, or a recovery in
progress), coloured to be read at a glance."""

from __future__ import annotations

from typing import Any, Literal

Color = Literal["green", "red", "orange"]

SIM_STOPPED = "sim stopped"
WAITING = "waiting for the sim"
CONNECTED = "connected"
NOT_CONNECTED = SIM_STOPPED  # the name this label had before


def connection_badge(state: dict[str, Any] | None, connected: bool) -> tuple[str, Color]:
    """(label, colour) of the connection badge: green "connected" while state arrives, red
    "sim stopped" once it has stopped arriving, orange "waiting for the sim" before any."""
    if connected:
        return CONNECTED, "green"
    return (SIM_STOPPED, "red") if state is not None else (WAITING, "orange")


def violation_badge(state: dict[str, Any] | None) -> tuple[str, Color]:
    """(label, colour) of the constraint badge: orange while a side recovers (its envelope
    re-seeded after an excursion), red once any envelope was left, green otherwise."""
    violations = (state or {}).get("violations") or {}
    vm, vs = int(violations.get("m", 0)), int(violations.get("s", 0))
    recovering = (state or {}).get("recovering") or {}
    sides = [name for key, name in (("m", "master"), ("s", "slave")) if recovering.get(key)]
    if sides:
        return f"recovering: {' and '.join(sides)} (band re-seeded)", "orange"
    if vm or vs:
        return f"VIOLATIONS: master {vm}, slave {vs}", "red"
    return "no violations", "green"


def format_status(
    state: dict[str, Any] | None,
    connected: bool,
    have_info: bool,
    last_event: dict[str, Any] | None = None,
    silent_for: float | None = None,
    notes: list[str] | None = None,
) -> str:
    """The status markdown for the latest state (None before the first one); ``silent_for``:
    seconds since the last state; ``notes``: sentences about what the arms do (in bold)."""
    lines = []
    if not connected and state is not None:
        quiet = f" for {silent_for:.0f} s" if silent_for is not None else ""
        lines.append(f"**{SIM_STOPPED}**: no state{quiet}; picked up again when it is back")
    elif not connected:
        lines.append(f"**{WAITING}**")
    if not have_info:
        lines.append("no info from the simulation yet")
    if state is not None:
        paused = " (paused)" if state.get("paused") else ""
        lines.append(
            f"t = {state.get('t', 0.0):.2f} s{paused} · RTF {state.get('rtf', 0.0):.2f} · "
            f"lag {1e3 * state.get('lag', 0.0):.1f} ms · {state.get('speed', 1.0):g}x"
        )
        violations = state.get("violations") or {}
        lines.append(
            f"violations: master {int(violations.get('m', 0))} · "
            f"slave {int(violations.get('s', 0))}"
        )
        recoveries = state.get("recoveries") or {}
        if recoveries.get("m") or recoveries.get("s"):
            lines.append(
                f"recoveries: master {int(recoveries.get('m', 0))} · "
                f"slave {int(recoveries.get('s', 0))}"
            )
        lines.append(
            f"`{state.get('controller', '?')}` · deadline misses {state.get('deadline_misses', 0)}"
        )
    for note in notes or ():
        lines.append(f"**{note}**")
    if last_event is not None and last_event.get("kind") != "info":
        lines.append(f"last {last_event.get('kind', 'event')}: {last_event.get('message', '')}")
    return "  \n".join(lines)
