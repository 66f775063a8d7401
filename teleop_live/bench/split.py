"""``teleop-live bench split``: the split deployment's figures, per process, end to end.

Processes, as ``serve --split`` runs them: a router, the slave and the master nodes, the
dashboard (if installed; no browser connects) and a counting subscriber; this process is a
Zenoh client sending ``human_force`` commands at 20 Hz to the master. Per process it prints:

- lag (p50, p99 over the loop's wakeups) and real-time factor (simulated over wall time), of
  the nodes (their summaries);
- transport delay p50 and p99: sent (the sender's clock) to arrival (the receiver's), of
  the samples a node received;
- CPU (share of one core over the run) and RSS, sampled from /proc every second: at start
  (ready), after the warm-up (the first 10 % of the run, at least 5 s: the kernels compiled,
  the buffers full) and at the end; the growth is counted from the warm-up;
- whether the process logged an exception (a traceback in its output) or exited badly;
- per node, the bytes on its TCP session to the router (``ss``: both ways, Zenoh's framing
  and every message included) per second after the warm-up, and the channel's payload per
  sample (frame bytes over the samples they carry); the link events heard during the run
  (not the one the slave sees when the master stops at the end) and the silences of the
  link the node counted (by the longest of 25, 50, 100, 200, 400, 800 ms reached).

``load=N`` (``--load N``) runs N busy-loop processes at normal priority beside them for the
run (the issue's overload test: N = 2 on a 2-core machine).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from teleop_live.bench.live import COMMAND_HZ, _Client, _free_port, _pct
from teleop_live.core.errors import TeleopError
from teleop_live.live import bus
from teleop_live.spec.scenario import list_presets
from teleop_live.wire import schema

CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")
RSS_GROWTH_LIMIT = 20 * 2**20
"""bytes: the most RSS a process may grow by after the warm-up (issue 11)."""


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of ``pid`` so far, s (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime, stime


def rss_bytes(pid: int) -> int:
    """Resident set size of ``pid``, bytes (0 once it is gone)."""
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE
    except OSError:
        return 0


class _Proc:
    """A child process with its output in a file, and its CPU and RSS samples."""

    def __init__(self, name: str, argv: list[str], log: Path) -> None:
        self.name, self.log = name, log
        with log.open("wb") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "teleop_live.cli.live", *argv], stdout=out, stderr=out
            )
        self.samples: list[tuple[float, float, int]] = []  # (wall, cpu s, rss bytes)

    def sample(self) -> None:
        if self.proc.poll() is None:
            pid = self.proc.pid
            self.samples.append((time.monotonic(), cpu_seconds(pid), rss_bytes(pid)))

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()

    def figures(self, warm: float) -> dict[str, Any]:
        s = self.samples
        if len(s) < 2:
            return {"cpu": None, "rss_start": None, "rss_warm": None, "rss_end": None}
        after = [x for x in s if x[0] >= warm] or s[-1:]
        text = self.log.read_text(errors="replace")
        return {
            "cpu": (s[-1][1] - s[0][1]) / max(s[-1][0] - s[0][0], 1e-9),
            "rss_start": s[0][2],
            "rss_warm": after[0][2],
            "rss_end": s[-1][2],
            "rss_max": max(x[2] for x in s),
            "rss_growth": s[-1][2] - after[0][2],
            "exception": "Traceback" in text,
        }


def tcp_bytes(pid: int, port: int) -> tuple[int, int] | None:
    """(sent, received) bytes of ``pid``'s TCP connections to local ``port`` so far (``ss``;
    None if it is not installed or the process has none)."""
    if shutil.which("ss") is None:
        return None
    try:
        out = subprocess.run(
            ["ss", "-tinpH", "state", "established", f"dport = :{port}"],
            capture_output=True, text=True, timeout=5, check=False,
        ).stdout  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return None
    sent = received = 0
    found = False
    mine = False
    for line in out.splitlines():
        if not line.startswith(("\t", " ")):
            mine = f"pid={pid}," in line
            continue
        if mine:
            got = dict(re.findall(r"(bytes_sent|bytes_received):(\d+)", line))
            sent += int(got.get("bytes_sent", 0))
            received += int(got.get("bytes_received", 0))
            found = True
    return (sent, received) if found else None


def _wait_file(path: Path, proc: _Proc, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.proc.poll() is not None or time.monotonic() > deadline:
            tail = proc.log.read_text(errors="replace")[-2000:]
            raise TeleopError(f"bench split: the {proc.name} process did not start:\n{tail}")
        time.sleep(0.05)


SUMMARY_KEYS = (
    "lag_p50",
    "lag_p99",
    "lag_max",
    "rtf",
    "transport_p50",
    "transport_p99",
    "steps",
    "received",
    "dropped",
    "link_changes",
    "error",
    "deadline_misses",
    "skipped_steps",
    "samples_sent",
    "frames_sent",
    "frame_bytes",
    "silence_max",
    "silences",
    "silence_causes",
)  # fmt: skip
"""The fields of a node's summary that its row of the figures carries."""


def _start_processes(
    procs: list[_Proc],
    busy: list[subprocess.Popen[bytes]],
    tmp: Path,
    endpoint: str,
    scenario: str,
    duration: float,
    *,
    dashboard: bool,
    load: int,
) -> None:
    """Start the router, the dashboard, the nodes (waiting for each to be ready), the
    listener and the ``load`` busy loops, appended to ``procs`` and ``busy`` as they start."""
    client_file = tmp / "client.json5"
    client_file.write_text(bus.routed_client_json5(endpoint), encoding="utf-8")
    client = ["--zenoh-config", str(client_file)]
    router = _Proc(
        "router",
        ["router", "--listen", endpoint, "--ready-file", str(tmp / "router.ready")],
        tmp / "router.log",
    )
    procs.append(router)
    _wait_file(tmp / "router.ready", router)
    if dashboard:  # first: its start (viser) would starve the nodes' first seconds
        argv = ["dashboard", *client, "--port", str(_free_port())]
        procs.append(_Proc("dashboard", argv, tmp / "dashboard.log"))
    for side in ("slave", "master"):
        argv = [
            "node", side, scenario, *client, "--quiet", "--ready-file",
            str(tmp / f"{side}.ready"), "--summary-file", str(tmp / f"{side}.json"),
        ]  # fmt: skip
        procs.append(_Proc(side, argv, tmp / f"{side}.log"))
    for p in procs:
        if p.name in ("master", "slave"):
            _wait_file(tmp / f"{p.name}.ready", p)
    argv = [
        "listen", *client, "--duration", str(duration + 1.0), "--summary-file",
        str(tmp / "listener.json"),
    ]  # fmt: skip
    procs.append(_Proc("listener", argv, tmp / "listener.log"))
    for _ in range(load):  # normal priority, as the overload test asks
        busy.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))


@dataclass
class _Measured:
    """What the measurement loop saw: the command client, the link events, the TCP bytes."""

    cmd: _Client
    warm: float
    """When the warm-up ended (monotonic s)."""
    run_end: float
    links: list[tuple[float, dict[str, Any]]]
    tcp: dict[str, list[tuple[float, tuple[int, int] | None]]]


def _measure(
    procs: list[_Proc], busy: list[subprocess.Popen[bytes]], endpoint: str, duration: float
) -> _Measured:
    """Send commands for ``duration`` s, sampling every process each second and the nodes'
    TCP bytes at the start, the warm-up and the end; the busy loops are killed at the end."""
    links: list[tuple[float, dict[str, Any]]] = []
    tcp: dict[str, list[tuple[float, tuple[int, int] | None]]] = {"master": [], "slave": []}
    port = int(endpoint.rsplit(":", 1)[1])
    nodes = {p.name: p for p in procs if p.name in ("master", "slave")}

    def on_event(sample: zenoh.Sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        if msg.get("kind") == "link":
            links.append((time.monotonic(), msg))

    with zenoh.open(bus.routed_client_config(connect=endpoint)) as session:
        events = session.declare_subscriber(
            schema.key(schema.DEFAULT_PREFIX, schema.EVENT), on_event
        )
        cmd = _Client(session, schema.DEFAULT_PREFIX)
        t0 = time.monotonic()
        warm = t0 + max(5.0, 0.1 * duration)
        i = 0
        next_sample = t0
        while time.monotonic() - t0 < duration:
            cmd.send(i)
            i += 1
            if time.monotonic() >= next_sample:
                for p in procs:
                    p.sample()
                if not tcp["master"] or tcp["master"][0][0] < warm <= time.monotonic():
                    for name, p in nodes.items():  # at the start, then the warm-up
                        tcp[name][:] = [(time.monotonic(), tcp_bytes(p.proc.pid, port))]
                next_sample += 1.0
            time.sleep(max(0.0, t0 + i / COMMAND_HZ - time.monotonic()))
        for p in procs:
            p.sample()
        for name, p in nodes.items():
            tcp[name].append((time.monotonic(), tcp_bytes(p.proc.pid, port)))
        run_end = time.monotonic()
        for proc in busy:
            proc.kill()
        time.sleep(0.3)
        events.undeclare()
        cmd.close()
    return _Measured(cmd, warm, run_end, links, tcp)


def _node_row(name: str, summary: dict[str, Any], m: _Measured) -> dict[str, Any]:
    """A node's figures from its summary: lag, RTF, transport, link-downs, bytes on TCP."""
    row: dict[str, Any] = {key: summary.get(key) for key in SUMMARY_KEYS}
    row["link_downs_in_run"] = [
        msg.get("cause") for w, msg in m.links
        if msg.get("node") == name and msg.get("link") == "down" and w <= m.run_end
    ]  # fmt: skip
    (w0, b0), (w1, b1) = m.tcp[name][0], m.tcp[name][-1]
    if b0 is not None and b1 is not None and w1 > w0:
        row["tcp_sent_per_s"] = (b1[0] - b0[0]) / (w1 - w0)
        row["tcp_received_per_s"] = (b1[1] - b0[1]) / (w1 - w0)
    sent = summary.get("samples_sent") or 0
    if sent and summary.get("frame_bytes"):
        row["bytes_per_sample"] = summary["frame_bytes"] / sent
    return row


def _figures(
    m: _Measured,
    figures: dict[str, dict[str, Any]],
    codes: dict[str, int],
    summaries: dict[str, Any],
    *,
    duration: float,
    scenario: str,
    load: int,
) -> dict[str, Any]:
    """The figures of a run: the commands', then per process its own and its summary's."""
    out: dict[str, Any] = {
        "duration": duration,
        "scenario": scenario,
        "load": load,
        "commands_sent": len(m.cmd.sent),
        "commands_acked": len(m.cmd.ack),
        "latency_p50": _pct(m.cmd.ack, 50),
        "latency_p95": _pct(m.cmd.ack, 95),
        "states_at_client": m.cmd.states,
        "processes": {},
    }
    for name, fig in figures.items():
        row: dict[str, Any] = {**fig, "exit": codes.get(name)}
        summary = summaries.get(name)
        if summary is not None and name in ("master", "slave"):
            row.update(_node_row(name, summary, m))
        elif summary is not None:
            row.update(states_received=summary["received"], rate=summary["rate"])
        out["processes"][name] = row
    return out


def run_split_bench(
    duration: float, scenario: str = "sandbox", *, with_dashboard: bool = True, load: int = 0
) -> dict[str, Any]:
    """Run the split deployment for ``duration`` s (beside ``load`` busy-loop processes) and
    measure; the figures (s, bytes)."""
    if scenario not in list_presets() and not Path(scenario).is_file():
        scenario = "paper_sim"
    endpoint = bus.free_endpoint()
    dashboard = with_dashboard and importlib.util.find_spec("teleop_live.dashboard") is not None
    with tempfile.TemporaryDirectory(prefix="teleop-bench-split-") as tmp_dir:
        tmp = Path(tmp_dir)
        procs: list[_Proc] = []
        busy: list[subprocess.Popen[bytes]] = []
        codes: dict[str, int] = {}
        try:
            _start_processes(
                procs, busy, tmp, endpoint, scenario, duration, dashboard=dashboard, load=load
            )
            measured = _measure(procs, busy, endpoint, duration)
        finally:
            for proc in busy:
                proc.kill()
                proc.wait()
            for p in reversed(procs):
                codes[p.name] = p.stop()
        summaries = {
            name: json.loads(path.read_text()) if path.exists() else None
            for name in ("master", "slave", "listener")
            for path in (tmp / f"{name}.json",)
        }
        figures = {p.name: p.figures(measured.warm) for p in procs}
    return _figures(
        measured, figures, codes, summaries, duration=duration, scenario=scenario, load=load
    )


def passed(r: dict[str, Any]) -> tuple[bool, list[str]]:
    """The issues' bar: RSS growth < 20 MB everywhere, no exception, nodes' RTF >= 0.99, and
    no link-down (so no safe law) during the run."""
    why = []
    for name, p in r["processes"].items():
        if p.get("rss_growth") is None or p["rss_growth"] >= RSS_GROWTH_LIMIT:
            why.append(f"{name}: RSS growth {p.get('rss_growth')}")
        if p.get("exception") or p.get("error"):
            why.append(f"{name}: an exception ({p.get('error') or 'traceback in its output'})")
        if p.get("exit") not in (0, -signal.SIGINT, 130):
            why.append(f"{name}: exit status {p.get('exit')}")
        if name in ("master", "slave") and (p.get("rtf") or 0.0) < 0.99:
            why.append(f"{name}: rtf {p.get('rtf')}")
        if p.get("link_downs_in_run"):
            why.append(f"{name}: link down {len(p['link_downs_in_run'])}x during the run")
    return not why, why


def report(r: dict[str, Any]) -> str:
    ms = lambda v: "-" if v is None else f"{v * 1e3:.2f}"  # noqa: E731 (local formatters)
    mb = lambda v: "-" if v is None else f"{v / 2**20:.1f}"  # noqa: E731
    lines = [
        f"bench split: {r['duration']:.0f} s of {r['scenario']}: router, slave, master, "
        f"dashboard, subscriber, command client ({COMMAND_HZ:.0f} Hz)"
        + (f", {r['load']} busy-loop processes" if r.get("load") else ""),
        "",
        "| process   | lag p50 ms | lag p99 ms | rtf    | transport p50 ms | p99 ms | CPU % "
        "| RSS start MB | warm MB | end MB | growth MB | exception |",
        "| --------- | ---------- | ---------- | ------ | ---------------- | ------ | ----- "
        "| ------------ | ------- | ------ | --------- | --------- |",
    ]
    for name, p in r["processes"].items():
        rtf = "-" if p.get("rtf") is None else f"{p['rtf']:.4f}"
        cpu = "-" if p.get("cpu") is None else f"{100 * p['cpu']:.1f}"
        exc = "yes" if p.get("exception") or p.get("error") else "no"
        lines.append(
            f"| {name:<9} | {ms(p.get('lag_p50')):>10} | {ms(p.get('lag_p99')):>10} | "
            f"{rtf:>6} | {ms(p.get('transport_p50')):>16} | {ms(p.get('transport_p99')):>6} | "
            f"{cpu:>5} | {mb(p.get('rss_start')):>12} | {mb(p.get('rss_warm')):>7} | "
            f"{mb(p.get('rss_end')):>6} | {mb(p.get('rss_growth')):>9} | {exc:<9} |"
        )
    for side in ("master", "slave"):
        p = r["processes"].get(side, {})
        if "steps" in p:
            dropped = ", ".join(f"{k} {v}" for k, v in p["dropped"].items() if v) or "none"
            lines.append(
                f"{side}: {p['steps']} steps, {p['received']} samples received, dropped: "
                f"{dropped}; link down {len(p.get('link_downs_in_run', []))}x during the run "
                f"({p['link_changes']['down']}x in all), {p['skipped_steps']} steps skipped, "
                f"{p['deadline_misses']} deadline misses, lag max {ms(p['lag_max'])} ms"
            )
            silences = ", ".join(f"{k} {v}" for k, v in (p.get("silences") or {}).items() if v)
            kb = lambda v: "-" if v is None else f"{v / 1e3:.1f}"  # noqa: E731
            per = p.get("bytes_per_sample")
            lines.append(
                f"{side}: {'-' if per is None else f'{per:.1f}'} channel bytes per sample "
                f"({p.get('frames_sent')} frames for {p.get('samples_sent')} samples); TCP to "
                f"the router {kb(p.get('tcp_sent_per_s'))} kB/s out, "
                f"{kb(p.get('tcp_received_per_s'))} kB/s in; silences of the link (longest "
                f"{ms(p.get('silence_max'))} ms): {silences or 'none over 25 ms'} "
                f"({p.get('silence_causes')})"
            )
    lines.append(
        f"commands: {r['commands_acked']}/{r['commands_sent']} acknowledged (applied event "
        f"p50 {ms(r['latency_p50'])} ms, p95 {ms(r['latency_p95'])} ms); "
        f"{r['states_at_client']} merged states at the client"
    )
    ok, why = passed(r)
    lines.append(
        "PASS: RSS growth < 20 MB in every process, no exception, rtf >= 0.99, no link-down"
        if ok
        else "FAIL: " + "; ".join(why)
    )
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """``teleop-live bench split`` (registered by :mod:`teleop_live.cli.bench`)."""
    results = run_split_bench(args.duration, args.scenario, load=getattr(args, "load", 0) or 0)
    if getattr(args, "json", False):
        print(json.dumps(results, indent=2))
    else:
        print(report(results), flush=True)
    return 0 if passed(results)[0] else 1
