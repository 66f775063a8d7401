"""The split deployment's processes: the router's checks, a node's client session, and
``serve --split`` (the router, both nodes and the dashboard, or a counting subscriber with
``--headless``, as child processes on this machine).

The commands ``router``, ``node master|slave`` and ``tls`` are :mod:`teleop_live.cli.router`,
:mod:`teleop_live.cli.node` and :mod:`teleop_live.cli.tls`. Each process runs until its
``--duration`` ends or SIGINT/SIGTERM, writes its *ready file* once it serves and its *summary
file* on the way out (as the processes of ``serve`` do).
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from teleop_live.core.errors import TeleopError
from teleop_live.live import bus
from teleop_live.live.children import (
    HELPER_NICE,
    Child,
    Supervision,
    default_scenario,
    read_json,
    scenario_dirs,
    supervise,
    wait_ready,
)
from teleop_live.ros2 import cli as ros2_cli

CONNECT_TIMEOUT = 30.0
"""s a node keeps trying to reach its router at start."""


# --- the processes ----------------------------------------------------------------------------
def ensure_listenable(endpoint: str) -> None:
    """Fail clearly if another process listens on ``endpoint``'s port (one in TIME_WAIT, a
    router restarted while its old clients' connections linger, is free: SO_REUSEADDR)."""
    bus.ensure_free(endpoint, "another router?", "pick another with --listen")


def open_client(conf: zenoh.Config, timeout: float = CONNECT_TIMEOUT) -> zenoh.Session:
    """A client session, retried until its router answers (``timeout`` s)."""
    give_up = time.monotonic() + timeout
    while True:
        try:
            return zenoh.open(conf)
        except Exception as exc:  # no router yet
            if time.monotonic() > give_up:
                why = " ".join(str(exc).split())[:200]
                raise TeleopError(f"cannot reach the router: {why}") from None
            time.sleep(0.2)


def node_channel(side: str) -> str:
    from teleop_live.nodes.node import CHANNEL_OUT

    return CHANNEL_OUT[side]


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.2f} ms"


def format_node_summary(s: dict[str, Any]) -> str:
    dropped = ", ".join(f"{k} {v}" for k, v in s["dropped"].items() if v) or "none"
    return (
        f"{s['side']}: {s['steps']} steps, {s['sim_time']:.2f} s simulated in "
        f"{s['wall_time']:.2f} s (rtf {s['rtf']:.3f}), lag p99 {_ms(s['lag_p99'])}, "
        f"{s['samples_sent']} samples sent, {s['received']} received (transport p50 "
        f"{_ms(s['transport_p50'])}, p99 {_ms(s['transport_p99'])}), dropped: {dropped}; "
        f"link {s['link']} (down {s['link_changes']['down']}x, up {s['link_changes']['up']}x)"
    )


# --- serve --split ----------------------------------------------------------------------------
def serve_split(args: argparse.Namespace) -> int:
    """Start the router, the master and slave nodes, then the dashboard (or the counting
    subscriber with ``--headless``); stop them all on a signal or after ``--duration``."""
    if args.duration is not None and args.duration <= 0:
        raise TeleopError(f"--duration must be > 0, got {args.duration}")
    if args.zenoh_config is not None:
        raise TeleopError(
            "serve --split makes its own router and clients on --zenoh-listen; run "
            "`teleop-live router` and `teleop-live node` by hand for other configs"
        )
    if args.headless and args.duration is None:
        args.duration = 10.0
    endpoint = bus.embedded_endpoint(args.zenoh_listen)
    bus.ensure_free(endpoint)
    scenario = args.scenario or default_scenario()
    dirs = [arg for d in scenario_dirs(args.scenario_dir) for arg in ("--scenario-dir", d)]
    common = ["--prefix", args.prefix]
    with tempfile.TemporaryDirectory(prefix="teleop-split-") as tmp:
        client_file = Path(tmp, "client.json5")
        client_file.write_text(bus.routed_client_json5(endpoint), encoding="utf-8")
        client = ["--zenoh-config", str(client_file)]
        files = {name: Path(tmp, f"{name}.json") for name in ("router", "master", "slave", "sub")}
        ready = {name: Path(tmp, f"{name}.ready") for name in ("router", "master", "slave")}
        with Supervision() as run:
            children, stopping = run.children, run.stopping
            router = Child(
                "router",
                ["router", "--listen", endpoint, "--ready-file", str(ready["router"]), "--quiet"],
            )
            children.append(router)
            wait_ready(router, ready["router"], stopping)
            for side in ("slave", "master"):
                argv = [
                    "node", side, scenario, *client, *common, "--rate-hz", str(args.rate_hz),
                    "--ready-file", str(ready[side]), "--summary-file", str(files[side]), *dirs,
                    *ros2_cli.argv(args),
                ]  # fmt: skip
                if side == "master" and args.record_dir is not None:  # it records (`record`)
                    argv += ["--record-dir", str(Path(args.record_dir).expanduser().resolve())]
                children.append(Child(side, [*argv, "--quiet"] if args.headless else argv))
            for child in children[1:]:
                wait_ready(child, ready[child.name], stopping)
            if args.headless:
                helper = [
                    "listen", *client, *common, "--duration", str(args.duration),
                    "--summary-file", str(files["sub"]), "--nice", str(HELPER_NICE),
                ]  # fmt: skip
                other = Child("listener", helper)
            else:
                helper = [
                    "dashboard", *client, *common, "--host", args.host, "--port",
                    str(args.port), "--nice", str(HELPER_NICE),
                ]  # fmt: skip
                other = Child("dashboard", helper)
                print(
                    f"teleop-live: dashboard at http://{args.host}:{args.port} (router "
                    f"{endpoint}, master and slave nodes; Ctrl-C to stop)",
                    flush=True,
                )
            children.append(other)
            supervise(children, other, args, stopping)
        codes = run.codes
        summaries = {side: read_json(files[side]) for side in ("master", "slave")}
        sub = read_json(files["sub"])
    bad = {name: code for name, code in codes.items() if code not in (0, -signal.SIGINT, 130)}
    for name, code in bad.items():
        print(f"teleop-live: the {name} process exited with status {code}", file=sys.stderr)
    if not args.headless:
        return 1 if bad else 0
    return _headless_report(summaries, sub)


def _headless_report(nodes: dict[str, dict[str, Any] | None], sub: dict[str, Any] | None) -> int:
    if sub is None or any(s is None for s in nodes.values()):
        print("teleop-live: a process ended without a summary", file=sys.stderr)
        return 1
    for summary in nodes.values():
        assert summary is not None
        print(format_node_summary(summary))
    print(
        f"subscriber: {sub['received']} state messages received ({sub['rate']:.1f} Hz), "
        f"{sub['seq_gaps']} gaps, events {sub['events']}"
    )
    slow = [s for s in nodes.values() if s is not None and s["rtf"] < 0.9]
    ok = sub["received"] > 0 and not slow
    if not ok:
        why = "no state message arrived" if sub["received"] == 0 else "a node fell behind"
        print(f"teleop-live: FAILED: {why}", file=sys.stderr)
    return 0 if ok else 1
