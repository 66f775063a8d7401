"""The status line: simulated time, real-time factor, lag, misses, violations, connection."""

from __future__ import annotations

from typing import Any

NOT_CONNECTED = "simulation stopped / not connected"
WAITING = "waiting for the simulation"


def format_status(
    state: dict[str, Any] | None,
    connected: bool,
    have_info: bool,
    last_event: dict[str, Any] | None = None,
) -> str:
    """The status markdown for the latest state (None before the first one)."""
    if not connected:
        head = f"**{NOT_CONNECTED if state is not None else WAITING}**"
        lines = [f"🔴 {head}"]
        if not have_info:
            lines.append("no info from the simulation yet")
    else:
        lines = ["🟢 **connected**"]
    if state is not None:
        paused = " (paused)" if state.get("paused") else ""
        lines.append(
            f"t = {state.get('t', 0.0):.3f} s{paused} · RTF {state.get('rtf', 0.0):.2f} · "
            f"lag {1e3 * state.get('lag', 0.0):.1f} ms · speed {state.get('speed', 1.0):g}x"
        )
        violations = state.get("violations") or {}
        vm, vs = int(violations.get("m", 0)), int(violations.get("s", 0))
        badge = "🟥 **VIOLATIONS**" if vm or vs else "✅ no violations"
        lines.append(
            f"{badge} master {vm} · slave {vs} · deadline misses {state.get('deadline_misses', 0)}"
        )
        lines.append(f"controller `{state.get('controller', '?')}`")
    if last_event is not None:
        lines.append(f"last {last_event.get('kind', 'event')}: {last_event.get('message', '')}")
    return "  \n".join(lines)
