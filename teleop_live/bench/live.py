"""``teleop-live bench live``: the live server's figures of docs/benchmarks.md, measured end to end.

Processes, as ``serve`` runs them: the sim (``python -m teleop_live.cli.live sim``), the dashboard
(if it is installed; no browser connects), a counting subscriber (``listen``), and this process
as a Zenoh client sending ``human_force`` commands at 20 Hz, each with an ``id``.

- lag: wall minus simulated time, from the ``lag`` field of the state messages (the lag at the
  loop's latest wakeup, before it steps), and over every wakeup (the sim's own summary);
- real-time factor: simulated time over wall time for the whole run (sim summary);
- command to effect: send time to the receipt of the server's ``applied`` event (an upper
  bound: it includes the way back), and send time to the first state message showing the
  new F_h (includes waiting for the next 60 Hz state); the server's receipt-to-applied figure;
- state rate: at the subscriber process. The dashboard's own scene and plot redraw rates are
  not visible from outside; the state rate bounds them.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import socket
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from teleop_live.core.errors import TeleopError
from teleop_live.live import bus
from teleop_live.live.children import HELPER_NICE, Child, read_json, wait_ready
from teleop_live.spec.scenario import list_presets
from teleop_live.wire import schema

COMMAND_HZ = 20.0
WARMUP = 1.5  # s of state messages ignored for the rtf window (it spans the last second)
TARGETS = {
    "lag_p99": ("lag p99 (state messages)", "<= 5 ms"),
    "rtf": ("real-time factor", "speed +- 1 %"),
    "sim_cpu": ("sim process CPU, share of one core", "<= 15 % at speed 1"),
    "latency_p95": ("command to effect p95 (applied event)", "< 20 ms"),
    "state_rate": ("state rate at the subscriber (scene)", ">= 30 Hz"),
    "plot_rate": ("state rate at the subscriber (plots)", ">= 10 Hz"),
}


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a running process, s (Linux /proc; None elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    import os

    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


class _Client:
    """This process's Zenoh client: sends human_force with ids, times acks and states."""

    def __init__(self, session: zenoh.Session, prefix: str) -> None:
        self.sent: dict[str, tuple[float, list[float]]] = {}
        self.ack: list[float] = []
        self.seen: list[float] = []
        self.lags: list[float] = []
        self.rtfs: list[tuple[float, float]] = []
        self.states = 0
        self._open: dict[str, tuple[float, list[float]]] = {}
        self._lock = threading.Lock()
        self._pub = session.declare_publisher(schema.key(prefix, schema.CMD))
        self._subs = [
            session.declare_subscriber(schema.key(prefix, schema.STATE), self._on_state),
            session.declare_subscriber(schema.key(prefix, schema.EVENT), self._on_event),
        ]

    def send(self, i: int) -> None:
        fh = [0.01 * (i % 40 + 1), -0.005 * (i % 40 + 1)]
        cid = f"bench-{i}"
        now = time.monotonic()
        with self._lock:
            self.sent[cid] = (now, fh)
            self._open[cid] = (now, fh)
        self._pub.put(schema.encode({"type": "human_force", "fh": fh, "id": cid}))

    def _on_state(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        msg = json.loads(sample.payload.to_bytes())
        with self._lock:
            self.states += 1
            self.lags.append(msg["lag"])
            self.rtfs.append((now, msg["rtf"]))
            for cid, (sent, fh) in list(self._open.items()):
                if msg["fh"] == fh:
                    self.seen.append(now - sent)
                    del self._open[cid]
                elif now - sent > 1.0:
                    del self._open[cid]  # superseded before any state showed it

    def _on_event(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        msg = json.loads(sample.payload.to_bytes())
        cid = msg.get("id")
        if msg.get("kind") == "info" and isinstance(cid, str) and cid in self.sent:
            with self._lock:
                self.ack.append(now - self.sent[cid][0])

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._pub.undeclare()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_children(
    children: list[Child],
    scenario: str,
    endpoint: str,
    files: tuple[Path, Path, Path],
    *,
    dashboard: bool,
    duration: float,
    speed: float,
    ros2_rate: float | None,
) -> tuple[Child, Child]:
    """Start the sim (waiting for it), the dashboard and the listener, appended to
    ``children`` as they start; the sim and the listener."""
    ready, sim_sum, sub_sum = files
    sim = Child(
        "sim",
        [
            "sim",
            scenario,
            "--zenoh-listen",
            endpoint,
            "--quiet",
            "--ready-file",
            str(ready),
            "--summary-file",
            str(sim_sum),
            "--speed",
            str(speed),
            *([] if ros2_rate is None else ["--ros2", "--ros2-rate", str(ros2_rate)]),
        ],
    )
    children.append(sim)
    wait_ready(sim, ready, {"flag": False})
    if dashboard:
        children.append(
            Child(
                "dashboard",
                [
                    "dashboard",
                    "--zenoh-connect",
                    endpoint,
                    "--port",
                    str(_free_port()),
                    "--nice",
                    str(HELPER_NICE),
                ],  # fmt: skip
                quiet=True,
            )
        )
    listener = Child(
        "listener",
        [
            "listen",
            "--zenoh-connect",
            endpoint,
            "--duration",
            str(duration),
            "--summary-file",
            str(sub_sum),
            "--nice",
            str(HELPER_NICE),
        ],
    )
    children.append(listener)
    return sim, listener


def _measure(
    endpoint: str, prefix: str, sim: Child, duration: float, ros2_rate: float | None
) -> tuple[_Client, dict[str, Any] | None, float | None]:
    """Send commands at ``COMMAND_HZ`` for ``duration`` s after the warm-up; the client, the
    ROS 2 probe's figures (None without ROS 2) and the sim's CPU share over that time."""
    with zenoh.open(bus.peer_config(connect=[endpoint])) as session:
        client = _Client(session, prefix)
        probe = None
        if ros2_rate is not None:
            from teleop_live.ros2.probe import Ros2Probe

            probe = Ros2Probe(session)
        time.sleep(WARMUP)  # past the start: the figures are the steady state
        cpu0, t0 = cpu_seconds(sim.proc.pid), time.monotonic()
        i = 0
        while time.monotonic() - t0 < duration:
            client.send(i)
            i += 1
            time.sleep(max(0.0, t0 + i / COMMAND_HZ - time.monotonic()))
        cpu1, t1 = cpu_seconds(sim.proc.pid), time.monotonic()
        time.sleep(0.3)  # the last acks
        client.close()
        ros2 = None if probe is None else probe.figures()
        if probe is not None:
            probe.close()
    sim_cpu = None if cpu0 is None or cpu1 is None else (cpu1 - cpu0) / (t1 - t0)
    return client, ros2, sim_cpu


def _figures(
    client: _Client,
    sim_s: dict[str, Any],
    sub_s: dict[str, Any],
    sim_cpu: float | None,
    ros2: dict[str, Any] | None,
    *,
    duration: float,
    scenario: str,
    dashboard: bool,
    speed: float,
    ros2_rate: float | None,
) -> dict[str, Any]:
    """The figures of a run, from the client, the two summaries and the run's settings."""
    rtf_states = [r for (t, r) in client.rtfs if t - client.rtfs[0][0] > WARMUP]
    return {
        "duration": duration,
        "scenario": scenario,
        "dashboard": dashboard,
        "lag_p50": _pct(client.lags, 50),
        "lag_p99": _pct(client.lags, 99),
        "lag_wakeup_p50": sim_s["lag_p50"],
        "lag_wakeup_p99": sim_s["lag_p99"],
        "lag_max": sim_s["lag_max"],
        "speed": speed,
        "rtf": sim_s["rtf"],
        "sim_cpu": sim_cpu,
        "rtf_min_1s": min(rtf_states) if rtf_states else None,
        "rtf_max_1s": max(rtf_states) if rtf_states else None,
        "deadline_misses": sim_s["deadline_misses"],
        "dropped_steps": sim_s["dropped_steps"],
        "steps": sim_s["steps"],
        "commands_sent": len(client.sent),
        "commands_acked": len(client.ack),
        "latency_p50": _pct(client.ack, 50),
        "latency_p95": _pct(client.ack, 95),
        "latency_state_p50": _pct(client.seen, 50),
        "latency_state_p95": _pct(client.seen, 95),
        "latency_server_p50": sim_s["latency_p50"],
        "latency_server_p95": sim_s["latency_p95"],
        "state_rate": sub_s["rate"],
        "plot_rate": sub_s["rate"],
        "states_received": sub_s["received"],
        "states_sent": sim_s["states_sent"],
        "seq_gaps": sub_s["seq_gaps"],
        "ros2_rate": ros2_rate,
        "ros2": ros2,
        "ros2_publish_us_p50": (sim_s.get("ros2") or {}).get("publish_us_p50"),
        "ros2_publish_us_p99": (sim_s.get("ros2") or {}).get("publish_us_p99"),
    }


def run_live_bench(
    duration: float,
    scenario: str = "sandbox",
    *,
    with_dashboard: bool = True,
    speed: float = 1.0,
    ros2_rate: float | None = None,
) -> dict[str, Any]:
    """Run the live processes for ``duration`` s and measure; returns the figures (s, Hz).

    ``speed`` is the sim's speed factor (simulated seconds per wall second); the sim
    process's CPU share is its CPU time over the command phase divided by that phase's wall
    time (so 0.10 is 10 % of one core). ``ros2_rate``: the sim runs with ``--ros2`` at that
    rate and this process also subscribes to its ROS 2 joint states and /clock
    (:class:`~teleop_live.ros2.probe.Ros2Probe`)."""
    if scenario not in list_presets() and not Path(scenario).is_file():
        scenario = "paper_sim"
    endpoint = bus.free_endpoint()
    dashboard = with_dashboard and importlib.util.find_spec("teleop_live.dashboard") is not None
    prefix = schema.DEFAULT_PREFIX
    with tempfile.TemporaryDirectory(prefix="teleop-bench-") as tmp:
        ready, sim_sum, sub_sum = Path(tmp, "ready"), Path(tmp, "sim.json"), Path(tmp, "sub.json")
        children: list[Child] = []
        try:
            sim, listener = _start_children(
                children, scenario, endpoint, (ready, sim_sum, sub_sum),
                dashboard=dashboard, duration=duration, speed=speed, ros2_rate=ros2_rate,
            )  # fmt: skip
            client, ros2, sim_cpu = _measure(endpoint, prefix, sim, duration, ros2_rate)
            listener.proc.wait(timeout=30)
        finally:
            for child in reversed(children):
                child.stop()
        sim_s, sub_s = read_json(sim_sum), read_json(sub_sum)
    if sim_s is None or sub_s is None:
        raise TeleopError("bench live: a process ended without its summary")
    return _figures(
        client, sim_s, sub_s, sim_cpu, ros2,
        duration=duration, scenario=scenario, dashboard=dashboard, speed=speed,
        ros2_rate=ros2_rate,
    )  # fmt: skip


def _verdict(key: str, r: dict[str, Any]) -> tuple[str, bool]:
    v = r[key]
    if v is None:
        return "-", False
    if key == "lag_p99":
        return f"{v * 1e3:.2f} ms", v <= 0.005
    if key == "rtf":
        return f"{v:.4f}", abs(v - r["speed"]) <= 0.01 * r["speed"]
    if key == "sim_cpu":
        return f"{100 * v:.1f} %", r["speed"] != 1.0 or v <= 0.15
    if key == "latency_p95":
        return f"{v * 1e3:.2f} ms", v < 0.020
    return f"{v:.1f} Hz", v >= (30.0 if key == "state_rate" else 10.0)


def report(r: dict[str, Any]) -> str:
    """The figures against their targets (docs/benchmarks.md), as a table."""
    ms = lambda v: "-" if v is None else f"{v * 1e3:.2f} ms"  # noqa: E731 (a local formatter)
    lines = [
        f"bench live: {r['duration']:.0f} s of {r['scenario']} at speed {r['speed']:g}, "
        "sim + subscriber"
        + (f" + ROS 2 at {r['ros2_rate']:g} Hz" if r.get("ros2_rate") else "")
        + (" + dashboard" if r["dashboard"] else "")
        + " + command client (20 Hz)",
        "",
        f"| {'what':<40} | {'measured':>12} | {'target':<14} | met |",
        f"| {'-' * 40} | {'-' * 12} | {'-' * 14} | --- |",
    ]
    for key, (label, target) in TARGETS.items():
        text, ok = _verdict(key, r)
        lines.append(f"| {label:<40} | {text:>12} | {target:<14} | {'yes' if ok else 'NO':<3} |")
    lines += [
        "",
        f"lag p50 {ms(r['lag_p50'])} (state messages); over every wakeup p50 "
        f"{ms(r['lag_wakeup_p50'])}, p99 {ms(r['lag_wakeup_p99'])}, max {ms(r['lag_max'])}",
        f"rtf over 1 s windows: min {r['rtf_min_1s']:.4f}, max {r['rtf_max_1s']:.4f}; "
        f"{r['deadline_misses']} deadline misses, {r['dropped_steps']} dropped steps "
        f"in {r['steps']} steps",
        f"command to effect: applied event p50 {ms(r['latency_p50'])}, p95 "
        f"{ms(r['latency_p95'])}; first state showing it p50 {ms(r['latency_state_p50'])}, "
        f"p95 {ms(r['latency_state_p95'])}; inside the server p50 "
        f"{ms(r['latency_server_p50'])}, p95 {ms(r['latency_server_p95'])} "
        f"({r['commands_acked']}/{r['commands_sent']} acknowledged)",
        f"state: {r['states_sent']} sent, {r['states_received']} received by the subscriber "
        f"({r['seq_gaps']} gaps); the dashboard's redraw rates are bounded by this rate",
    ]
    if r.get("ros2") is not None:
        from teleop_live.ros2.probe import report as ros2_report

        lines += ros2_report(r["ros2"])
        if r.get("ros2_publish_us_p50") is not None:
            lines.append(
                f"ros2 joint-state group (both JointStates and /clock) built and put in the "
                f"loop: p50 {r['ros2_publish_us_p50']:.0f} us, "
                f"p99 {r['ros2_publish_us_p99']:.0f} us"
            )
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """``teleop-live bench live`` (registered by :mod:`teleop_live.cli.bench`)."""
    results = run_live_bench(
        args.duration, args.scenario, speed=getattr(args, "speed", 1.0),
        ros2_rate=getattr(args, "ros2_rate", None) if getattr(args, "ros2", False) else None,
    )  # fmt: skip
    if getattr(args, "json", False):
        print(json.dumps(results, indent=2))
    else:
        print(report(results))
    return 0
