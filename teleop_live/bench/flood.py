"""``teleop-live bench flood``: the live loop under a flood of hostile commands, end to end.

Processes: the sim (``python -m teleop_live.cli.live sim``), or with ``--split`` a router and the
slave and master nodes; this process is one local Zenoh client that publishes bad commands
(:mod:`teleop_live.bench.hostile`, seeded) on ``<prefix>/cmd`` as fast as it can, and listens to
the state and the events. One run, two phases on the same processes:

- quiet (``--quiet-s``, 10 s by default): no command, the reference;
- flood (``--duration``): the client's tight loop of ``put``; then a valid command, which must
  be acknowledged.

Per phase, from the state messages at the client: the real-time factor (simulated over wall
time between the phase's first and last state) and the lag p50/p99 (the states' ``lag``);
from the loop's own summary at the end: every wakeup's lag p99, the deadline misses and the
dropped steps of the whole run. The accounting: commands sent by the client, received by the
loop's guard, answered (error events at the client), refused and dropped (the guard's
counts); every command received is refused or dropped (none applies), and each refused one
has its answer. Settings (the info message, the state's delays, speed, controller, paused
flag) must be the same before and after; the loop's output must hold no traceback; in a split
deployment no link-down event may come.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from teleop_live.bench.hostile import hostile_stream
from teleop_live.core.errors import TeleopError
from teleop_live.live import bus
from teleop_live.spec.scenario import list_presets
from teleop_live.wire import schema

SETTLE = 2.0  # s after the processes are up before the quiet phase (first states, compile)
PAYLOADS = 4096  # distinct hostile payloads, cycled
SETTINGS = ("controller", "speed", "paused", "Tm_set", "Ts_set")
"""State fields a bad command must not change (F_h moves with the sandbox's demo)."""
TARGETS = {"rtf": 0.99, "lag_p99": 0.005}
"""The issue's bar for the flood phase: RTF >= 0.99, lag p99 <= 5 ms."""


class _Listener:
    """This process's subscriptions: states (per phase), events, answers to ids."""

    def __init__(self, session: zenoh.Session, prefix: str) -> None:
        self.lock = threading.Lock()
        self.phase = "settle"
        self.states: dict[str, list[tuple[float, float, float]]] = {}  # (wall, t, lag)
        self.last_state: dict[str, Any] | None = None
        self.errors = 0
        self.drop_events: list[int] = []
        self.link_down: list[str] = []
        self.acks: set[str] = set()
        self.other_events: list[str] = []
        self._subs = [
            session.declare_subscriber(schema.key(prefix, schema.STATE), self._on_state),
            session.declare_subscriber(schema.key(prefix, schema.EVENT), self._on_event),
        ]

    def _on_state(self, sample: zenoh.Sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.states.setdefault(self.phase, []).append(
                (time.monotonic(), float(msg["t"]), float(msg["lag"]))
            )
            self.last_state = msg

    def _on_event(self, sample: zenoh.Sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        kind = msg.get("kind")
        with self.lock:
            if kind == "error":
                self.errors += 1
            elif kind == "warning" and "dropped" in msg:
                self.drop_events.append(int(msg["dropped"]))
            elif kind == "link" and msg.get("state") == "down":
                self.link_down.append(str(msg.get("message")))
            elif kind == "info" and isinstance(msg.get("id"), str):
                self.acks.add(msg["id"])
            else:
                self.other_events.append(f"{kind}: {msg.get('message')}")

    def settings(self) -> dict[str, Any]:
        with self.lock:
            last = dict(self.last_state or {})
        return {k: last.get(k) for k in SETTINGS}

    def phase_figures(self, phase: str) -> dict[str, float | None]:
        with self.lock:
            rows = list(self.states.get(phase, []))
        if len(rows) < 3:
            return {"rtf": None, "lag_p50": None, "lag_p99": None, "states": len(rows)}
        wall = rows[-1][0] - rows[0][0]
        lags = np.array([r[2] for r in rows])
        return {
            "rtf": (rows[-1][1] - rows[0][1]) / wall if wall > 0 else None,
            "lag_p50": float(np.percentile(lags, 50)),
            "lag_p99": float(np.percentile(lags, 99)),
            "states": len(rows),
        }

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


def _child(argv: list[str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as out:
        return subprocess.Popen(
            [sys.executable, "-m", "teleop_live.cli.live", *argv], stdout=out, stderr=out
        )


def _wait_file(path: Path, proc: subprocess.Popen[bytes], log: Path, what: str) -> None:
    deadline = time.monotonic() + 90.0
    while not path.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            tail = log.read_text(errors="replace")[-2000:]
            raise TeleopError(f"bench flood: the {what} process did not start:\n{tail}")
        time.sleep(0.05)


def _stop(proc: subprocess.Popen[bytes]) -> int | None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)
    return proc.returncode


def _query_info(session: zenoh.Session, prefix: str) -> dict[str, Any] | None:
    for reply in session.get(schema.key(prefix, schema.INFO), timeout=5.0):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    return None


def _start_loops(
    procs: dict[str, subprocess.Popen[bytes]],
    tmp: Path,
    endpoint: str,
    scenario: str,
    loops: tuple[str, ...],
    *,
    split: bool,
) -> zenoh.Config:
    """Start the sim, or the router and the nodes, into ``procs`` and wait for the loops to be
    ready; the Zenoh configuration this process connects with."""
    if split:
        client_file = tmp / "client.json5"
        client_file.write_text(bus.routed_client_json5(endpoint), encoding="utf-8")
        procs["router"] = _child(
            ["router", "--listen", endpoint, "--ready-file", str(tmp / "router.ready")],
            tmp / "router.log",
        )
        _wait_file(tmp / "router.ready", procs["router"], tmp / "router.log", "router")
        for side in ("slave", "master"):
            procs[side] = _child(
                ["node", side, scenario, "--zenoh-config", str(client_file), "--quiet",
                 "--ready-file", str(tmp / f"{side}.ready"),
                 "--summary-file", str(tmp / f"{side}.json")],
                tmp / f"{side}.log",
            )  # fmt: skip
        conf = bus.routed_client_config(connect=endpoint)
    else:
        procs["sim"] = _child(
            ["sim", scenario, "--zenoh-listen", endpoint, "--quiet", "--ready-file",
             str(tmp / "sim.ready"), "--summary-file", str(tmp / "sim.json")],
            tmp / "sim.log",
        )  # fmt: skip
        conf = bus.peer_config(connect=[endpoint])
    for name in loops:
        _wait_file(tmp / f"{name}.ready", procs[name], tmp / f"{name}.log", name)
    return conf


@dataclass
class _Phases:
    """What the client saw of the quiet and the flood phases."""

    listener: _Listener
    sent: int
    flood_wall: float
    ack_id: str
    info_before: dict[str, Any] | None
    info_after: dict[str, Any] | None
    settings_before: dict[str, Any]
    settings_after: dict[str, Any]


def _run_phases(
    conf: zenoh.Config, prefix: str, payloads: list[bytes], duration: float, quiet_s: float
) -> _Phases:
    """Settle, the quiet phase, the flood of ``payloads`` for ``duration`` s, then a valid
    command and its acknowledgement."""
    with zenoh.open(conf) as session:
        listener = _Listener(session, prefix)
        pub = session.declare_publisher(schema.key(prefix, schema.CMD))
        time.sleep(SETTLE)
        info_before = _query_info(session, prefix)
        settings_before = listener.settings()
        listener.phase = "quiet"
        time.sleep(quiet_s)
        listener.phase = "flood"
        sent, t0 = 0, time.monotonic()
        put = pub.put
        while time.monotonic() - t0 < duration:  # bounded: `duration` s
            for payload in payloads:
                put(payload)
            sent += PAYLOADS
        flood_wall = time.monotonic() - t0
        listener.phase = "after"
        time.sleep(1.5)  # the last answers and the last drop report
        ack_id = "bench-flood-valid"
        pub.put(schema.encode({"type": "demo", "active": True, "id": ack_id}))
        give_up = time.monotonic() + 5.0
        while ack_id not in listener.acks and time.monotonic() < give_up:
            time.sleep(0.05)
        info_after = _query_info(session, prefix)
        settings_after = listener.settings()
        listener.close()
    return _Phases(
        listener, sent, flood_wall, ack_id, info_before, info_after, settings_before,
        settings_after,
    )  # fmt: skip


def _loop_figures(summaries: dict[str, Any]) -> dict[str, Any]:
    """Per loop, the fields of its summary the report reads (None without a summary)."""
    return {
        name: None
        if s is None
        else {
            k: s.get(k)
            for k in (
                "rtf",
                "lag_p50",
                "lag_p99",
                "lag_max",
                "deadline_misses",
                "dropped_steps",
                "steps",
                "commands_received",
                "commands_dropped",
                "commands_refused",
                "commands_applied",
                "commands_rejected",
                "commands_elsewhere",
                "link_changes",
                "error",
            )
        }
        for name, s in summaries.items()
    }  # fmt: skip


def _figures(
    ph: _Phases,
    summaries: dict[str, Any],
    logs: dict[str, str],
    codes: dict[str, int | None],
    *,
    split: bool,
    scenario: str,
    duration: float,
    quiet_s: float,
) -> dict[str, Any]:
    """The figures of a run, from the phases, the loops' summaries, the logs and exit codes."""
    listener = ph.listener
    answering = summaries["master" if split else "sim"] or {}
    return {
        "mode": "split" if split else "sim",
        "scenario": scenario,
        "duration": duration,
        "quiet_s": quiet_s,
        "sent": ph.sent,
        "send_rate": ph.sent / ph.flood_wall if ph.flood_wall > 0 else 0.0,
        "answered": listener.errors,
        "drop_events": len(listener.drop_events),
        "dropped_reported": sum(listener.drop_events),
        "valid_acknowledged": ph.ack_id in listener.acks,
        "link_down": listener.link_down,
        "quiet": listener.phase_figures("quiet"),
        "flood": listener.phase_figures("flood"),
        "settings_unchanged": ph.settings_before == ph.settings_after,
        "info_unchanged": ph.info_before is not None and ph.info_before == ph.info_after,
        "loops": _loop_figures(summaries),
        "tracebacks": {name: text.count("Traceback") for name, text in logs.items()},
        "exit": codes,
        "received": answering.get("commands_received"),
    }


def run_flood_bench(
    duration: float = 60.0,
    scenario: str = "sandbox",
    *,
    split: bool = False,
    quiet_s: float = 10.0,
    seed: int = 1,
) -> dict[str, Any]:
    """Run the quiet and the flood phases; returns the figures (s, counts)."""
    if scenario not in list_presets() and not Path(scenario).is_file():
        raise TeleopError(f"bench flood: no preset or file {scenario!r}")
    endpoint = bus.free_endpoint()
    prefix = schema.DEFAULT_PREFIX
    procs: dict[str, subprocess.Popen[bytes]] = {}
    with tempfile.TemporaryDirectory(prefix="teleop-bench-flood-") as tmp_dir:
        tmp = Path(tmp_dir)
        loops = ("master", "slave") if split else ("sim",)
        try:
            conf = _start_loops(procs, tmp, endpoint, scenario, loops, split=split)
            stream = hostile_stream(seed, 2)
            payloads = [next(stream)[0] for _ in range(PAYLOADS)]
            phases = _run_phases(conf, prefix, payloads, duration, quiet_s)
        finally:
            codes = {name: _stop(p) for name, p in reversed(list(procs.items()))}
        summaries = {}
        for name in loops:
            path = tmp / f"{name}.json"
            summaries[name] = json.loads(path.read_text()) if path.exists() else None
        logs = {name: (tmp / f"{name}.log").read_text(errors="replace") for name in procs}
    return _figures(
        phases, summaries, logs, codes,
        split=split, scenario=scenario, duration=duration, quiet_s=quiet_s,
    )  # fmt: skip


def expected_answers(r: dict[str, Any]) -> int | None:
    """Error events the refusals should have made: every refusal of the sim; in a split
    deployment every refusal of the master (which answers for the guard of both nodes) and
    those of the slave's loop (a command it could not apply)."""
    loops = r["loops"]
    if r["mode"] == "sim":
        return None if loops["sim"] is None else loops["sim"]["commands_rejected"]
    master, slave = loops["master"], loops["slave"]
    if master is None or slave is None:
        return None
    return master["commands_rejected"] + slave["commands_rejected"] - slave["commands_refused"]


def verdict(r: dict[str, Any]) -> tuple[bool, list[str]]:
    """The issue's bar, and what missed it."""
    why: list[str] = []
    flood = r["flood"]
    if flood["rtf"] is None or flood["rtf"] < TARGETS["rtf"]:
        why.append(f"flood rtf {flood['rtf']}")
    # the lag bar is the sim's: a split node wakes every 8 ms by design (docs/split.md), so
    # there the bar is the real-time factor and no link-down
    if r["mode"] == "sim" and (flood["lag_p99"] is None or flood["lag_p99"] > TARGETS["lag_p99"]):
        why.append(f"flood lag p99 {flood['lag_p99']}")
    for name, s in r["loops"].items():
        if s is None:
            why.append(f"{name}: no summary")
            continue
        if s["rtf"] is None or s["rtf"] < TARGETS["rtf"]:
            why.append(f"{name}: rtf {s['rtf']}")
        # every command received is dropped, refused (by the guard or when applied), or the
        # one valid command sent at the end
        kept = s["commands_received"] - s["commands_dropped"]
        done = s["commands_rejected"] + s["commands_applied"] + s["commands_elsewhere"]
        if kept != done or s["commands_applied"] > 1:
            why.append(
                f"{name}: {kept} commands kept, {s['commands_rejected']} refused, "
                f"{s['commands_applied']} applied, {s['commands_elsewhere']} left to the other node"
            )
    if r["answered"] != expected_answers(r):
        why.append(f"{r['answered']} answers for {expected_answers(r)} refusals")
    if any(r["tracebacks"].values()):
        why.append(f"tracebacks in the output: {r['tracebacks']}")
    if not r["settings_unchanged"] or not r["info_unchanged"]:
        why.append("a setting changed")
    if not r["valid_acknowledged"]:
        why.append("the valid command after the flood was not acknowledged")
    if r["link_down"]:
        why.append(f"{len(r['link_down'])} link-down events")
    return not why, why


def report(r: dict[str, Any]) -> str:
    ms = lambda v: "-" if v is None else f"{v * 1e3:.2f}"  # noqa: E731 (local formatters)
    f4 = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
    lost = None if r["received"] is None else r["sent"] - r["received"]
    lines = [
        f"bench flood ({r['mode']}): {r['scenario']}, {r['quiet_s']:.0f} s quiet then "
        f"{r['duration']:.0f} s of hostile commands from one local client",
        f"client: {r['sent']} commands sent, {r['send_rate']:.0f}/s; "
        f"{r['received']} reached the loop ({lost} lost in the client's own queue)",
        "",
        "| phase | rtf (states) | lag p50 ms | lag p99 ms | states |",
        "| ----- | ------------ | ---------- | ---------- | ------ |",
    ]
    for phase in ("quiet", "flood"):
        p = r[phase]
        lines.append(
            f"| {phase:<5} | {f4(p['rtf']):>12} | {ms(p['lag_p50']):>10} | "
            f"{ms(p['lag_p99']):>10} | {p['states']:>6} |"
        )
    lines.append("")
    for name, s in r["loops"].items():
        if s is None:
            lines.append(f"{name}: no summary")
            continue
        lines.append(
            f"{name} (whole run): rtf {f4(s['rtf'])}, wakeup lag p99 {ms(s['lag_p99'])} ms, "
            f"max {ms(s['lag_max'])} ms, {s['deadline_misses']} deadline misses, "
            f"{s['dropped_steps']} dropped steps; commands received {s['commands_received']}, "
            f"dropped over the budget {s['commands_dropped']}, refused {s['commands_rejected']} "
            f"({s['commands_refused']} unread), applied {s['commands_applied']}, left to the "
            f"other node {s['commands_elsewhere']}"
            + (f"; link down {s['link_changes']['down']}x" if s.get("link_changes") else "")
        )
    lines.append(
        f"answers: {r['answered']} error events; {r['drop_events']} drop reports summing "
        f"{r['dropped_reported']}; valid command after the flood acknowledged: "
        f"{'yes' if r['valid_acknowledged'] else 'NO'}; settings unchanged: "
        f"{'yes' if r['settings_unchanged'] and r['info_unchanged'] else 'NO'}; tracebacks: "
        f"{sum(r['tracebacks'].values())}"
    )
    ok, why = verdict(r)
    lines.append(
        (
            "PASS: flood rtf >= 0.99, no link-down, every command answered or counted as "
            "dropped, no traceback, settings unchanged"
            if r["mode"] == "split"
            else "PASS: flood rtf >= 0.99, lag p99 <= 5 ms, every command answered or counted "
            "as dropped, no traceback, settings unchanged"
        )
        if ok
        else "FAIL: " + "; ".join(why)
    )
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """``teleop-live bench flood`` (registered by :mod:`teleop_live.cli.bench`)."""
    r = run_flood_bench(
        args.duration,
        args.scenario,
        split=getattr(args, "split", False),
        quiet_s=getattr(args, "quiet_s", 10.0),
    )
    print(json.dumps(r, indent=2) if getattr(args, "json", False) else report(r))
    return 0 if verdict(r)[0] else 1
