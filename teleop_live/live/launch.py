"""``teleop-live serve``: the sim and the dashboard (or a counting listener) as two processes.

The sim listens (on the embedded loopback endpoint, or as ``--zenoh-config`` says) and the
other process connects to it; they talk only over Zenoh. The split deployment's ``serve
--split`` is :func:`teleop_live.nodes.launch.serve_split`.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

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


def format_sim_summary(s: dict[str, Any]) -> str:
    lag = f"{s['lag_p99'] * 1e3:.2f} ms" if s["lag_p99"] is not None else "-"
    return (
        f"sim: {s['steps']} steps, {s['sim_time']:.2f} s simulated in {s['wall_time']:.2f} s "
        f"(rtf {s['rtf']:.3f}), {s['states_sent']} state messages sent, "
        f"{s['deadline_misses']} deadline misses, lag p99 {lag}, "
        f"violations m {s['violations']['m']} s {s['violations']['s']}"
    )


def serve_local(args: argparse.Namespace) -> int:
    """Start the sim process, then the dashboard (or listener) process; stop both on a signal."""
    if args.duration is not None and args.duration <= 0:
        raise TeleopError(f"--duration must be > 0, got {args.duration}")
    if args.headless and args.duration is None:
        args.duration = 10.0
    zconf: list[str] = []
    client: list[str] = []
    if args.zenoh_config is not None:
        bus.load_config(args.zenoh_config)  # fail here, with one line, if it is bad
        zconf = ["--zenoh-config", args.zenoh_config]
        client = zconf
    else:
        endpoint = bus.embedded_endpoint(args.zenoh_listen)
        bus.ensure_free(endpoint)
        zconf = ["--zenoh-listen", endpoint]
        client = ["--zenoh-connect", endpoint]
    scenario = args.scenario or default_scenario()
    dirs = [arg for d in scenario_dirs(args.scenario_dir) for arg in ("--scenario-dir", d)]
    if args.record_dir is not None:
        dirs += ["--record-dir", str(Path(args.record_dir).expanduser().resolve())]
    with tempfile.TemporaryDirectory(prefix="teleop-serve-") as tmp:
        ready, sim_sum, sub_sum = Path(tmp, "ready"), Path(tmp, "sim.json"), Path(tmp, "sub.json")
        sim_argv = [
            "sim",
            scenario,
            *zconf,
            "--prefix",
            args.prefix,
            "--rate-hz",
            str(args.rate_hz),
            "--ready-file",
            str(ready),
            "--summary-file",
            str(sim_sum),
            *dirs,
            *ros2_cli.argv(args),
        ]
        with Supervision() as run:
            children, stopping = run.children, run.stopping
            sim = Child("sim", [*sim_argv, "--quiet"] if args.headless else sim_argv)
            children.append(sim)
            wait_ready(sim, ready, stopping)
            if args.headless:
                other = Child(
                    "listener",
                    [
                        "listen",
                        *client,
                        "--prefix",
                        args.prefix,
                        "--duration",
                        str(args.duration),
                        "--summary-file",
                        str(sub_sum),
                        "--nice",
                        str(HELPER_NICE),
                    ],
                )
            else:
                other = Child(
                    "dashboard",
                    [
                        "dashboard",
                        *client,
                        "--prefix",
                        args.prefix,
                        "--host",
                        args.host,
                        "--port",
                        str(args.port),
                        "--nice",
                        str(HELPER_NICE),
                    ],
                )
                print(
                    f"teleop-live: dashboard at http://{args.host}:{args.port} (Ctrl-C to stop)",
                    flush=True,
                )
            children.append(other)
            supervise(children, other, args, stopping)
        codes = run.codes
        if not args.headless:
            return 0 if all(code in (0, -signal.SIGINT, 130) for code in codes.values()) else 1
        return _headless_report(read_json(sim_sum), read_json(sub_sum))


def _headless_report(sim: dict[str, Any] | None, sub: dict[str, Any] | None) -> int:
    if sim is None or sub is None:
        print("teleop-live: a process ended without a summary", file=sys.stderr)
        return 1
    print(format_sim_summary(sim))
    print(
        f"subscriber: {sub['received']} state messages received ({sub['rate']:.1f} Hz), "
        f"{sub['seq_gaps']} gaps, events {sub['events']}"
    )
    ok = sub["received"] > 0 and sim["rtf"] >= 0.9
    if not ok:
        why = "no state message arrived" if sub["received"] == 0 else "the loop fell behind"
        print(f"teleop-live: FAILED: {why} (rtf {sim['rtf']:.3f})", file=sys.stderr)
    return 0 if ok else 1
