"""CLI: ``serve`` (sim + dashboard as two processes), ``sim``, ``dashboard``, ``listen``.

``serve`` runs ``python -m teleop_live.live sim ...`` and ``... dashboard ...``
(or ``listen`` with ``--headless``) as child processes that talk only over Zenoh. With the
embedded default the sim listens on ``tcp/127.0.0.1:7447`` (``--zenoh-listen`` to change it;
a port in use is an error, not silently replaced) and the other process connects to it. With
``--zenoh-config FILE`` both children open that file as is (e.g. the router config).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from teleop_live import schema
from teleop_live.errors import TeleopError
from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.ros2 import cli as ros2_cli

DEFAULT_SCENARIO = "sandbox"
READY_TIMEOUT = 60.0  # s for the sim process to import, load and listen
STOP_TIMEOUT = 5.0  # s a child gets to stop after SIGINT before it is killed
HELPER_NICE = 5  # the dashboard and the listener yield the CPU to the 1 kHz loop


def default_scenario() -> str:
    """``sandbox`` if that preset exists, else ``paper_sim``."""
    from teleop_live.scenario import list_presets  # noqa: PLC0415 (pinocchio only when run)

    return DEFAULT_SCENARIO if DEFAULT_SCENARIO in list_presets() else "paper_sim"


def _zenoh_args(p: argparse.ArgumentParser, *, listen: bool) -> None:
    p.add_argument(
        "--zenoh-config",
        metavar="FILE",
        help="Zenoh JSON5 config used as is "
        "(default: the embedded loopback peer, web_config/zenoh/embedded.json5)",
    )
    if listen:
        p.add_argument(
            "--zenoh-listen",
            metavar="ENDPOINT",
            help="endpoint the embedded sim listens on (default tcp/127.0.0.1:7447)",
        )
    else:
        p.add_argument(
            "--zenoh-connect",
            metavar="ENDPOINT",
            help="endpoint of the sim to connect to (default tcp/127.0.0.1:7447)",
        )
    p.add_argument("--prefix", default=schema.DEFAULT_PREFIX, help="key-expression prefix")


def _scenario_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario-dir",
        action="append",
        default=[],
        metavar="DIR",
        help="a directory whose .toml files a Zenoh 'scenario' command may load by path "
        "(repeatable; default none: only presets load, by name)",
    )


def _record_dir_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--record-dir",
        metavar="DIR",
        help="where recordings started from the dashboard (a Zenoh 'record' command) are "
        "written (default: a temporary directory, removed when the sim stops)",
    )


def scenario_dirs(args: argparse.Namespace) -> tuple[str, ...]:
    """The ``--scenario-dir`` directories, absolute; TeleopError if one is not a directory."""
    dirs = []
    for d in args.scenario_dir:
        p = Path(d).expanduser()
        if not p.is_dir():
            raise TeleopError(f"--scenario-dir {d} is not a directory")
        dirs.append(str(p.resolve()))
    return tuple(dirs)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``serve``, ``sim``, ``dashboard`` and ``listen`` (and the split deployment's
    ``router`` and ``node``, :mod:`teleop_live.live.split`)."""
    p = sub.add_parser(
        "serve",
        help="run the live simulation and the web dashboard",
        description="Start the simulation and the dashboard as two processes "
        "talking over Zenoh; Ctrl-C stops both.",
    )
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    p.add_argument("--host", default="127.0.0.1", help="dashboard bind address (loopback)")
    p.add_argument("--port", type=int, default=8080, help="dashboard HTTP port")
    _zenoh_args(p, listen=True)
    p.add_argument(
        "--headless",
        action="store_true",
        help="no dashboard: a counting subscriber instead; prints a summary",
    )
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--rate-hz", type=float, default=60.0, help="state messages per second")
    p.add_argument(
        "--split",
        action="store_true",
        help="the split deployment: a Zenoh router (on --zenoh-listen), the master and the "
        "slave as two nodes, and the dashboard, as processes",
    )
    _scenario_dir_arg(p)
    _record_dir_arg(p)
    ros2_cli.add_args(p)
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("sim", help="run only the live simulation server (Zenoh)")
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    _zenoh_args(p, listen=True)
    p.add_argument("--rate-hz", type=float, default=60.0, help="state messages per second")
    p.add_argument("--speed", type=float, default=1.0, help="initial speed factor")
    _scenario_dir_arg(p)
    _record_dir_arg(p)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    ros2_cli.add_args(p)
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("dashboard", help="run only the web dashboard (connects over Zenoh)")
    p.add_argument("--host", default="127.0.0.1", help="bind address (loopback)")
    p.add_argument("--port", type=int, default=8080, help="HTTP port")
    _zenoh_args(p, listen=False)
    p.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_dashboard)

    p = sub.add_parser("listen", help="count the state messages of a running sim")
    _zenoh_args(p, listen=False)
    p.add_argument("--duration", type=float, default=5.0, help="seconds to count")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for a first state")
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--nice", type=int, default=0, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_listen)

    from teleop_live.live import split  # noqa: PLC0415 (the split deployment's commands)

    split.register(sub)


# --- the single processes -----------------------------------------------------------------
def cmd_sim(args: argparse.Namespace) -> int:
    from teleop_live.live.processes import run_sim  # noqa: PLC0415 (pinocchio only when run)

    if args.zenoh_config is None:
        bus.ensure_free(bus.embedded_endpoint(args.zenoh_listen))
    conf = bus.sim_config(args.zenoh_config, args.zenoh_listen)
    config = ServerConfig(
        prefix=args.prefix,
        publish_hz=args.rate_hz,
        speed=args.speed,
        scenario_dirs=scenario_dirs(args),
        record_dir=args.record_dir,
        ros2=ros2_cli.config(args),
    )
    summary = run_sim(
        conf, args.scenario or default_scenario(), config, duration=args.duration,
        ready_file=args.ready_file, summary_file=args.summary_file, quiet=args.quiet,
    )  # fmt: skip
    if not args.quiet:
        print(format_sim_summary(summary), flush=True)
    return 0


def _be_nice(increment: int) -> None:
    """Lower this process's priority (serve does it for the helpers of the 1 kHz loop)."""
    if increment > 0:
        os.nice(increment)


def cmd_dashboard(args: argparse.Namespace) -> int:
    from teleop_live.live.processes import run_dashboard_process  # noqa: PLC0415 (pinocchio only when run)

    conf = bus.client_config(args.zenoh_config, args.zenoh_connect)
    _be_nice(args.nice)
    run_dashboard_process(conf, args.prefix, args.host, args.port)
    return 0


def cmd_listen(args: argparse.Namespace) -> int:
    from teleop_live.live.processes import run_listener  # noqa: PLC0415 (pinocchio only when run)

    conf = bus.client_config(args.zenoh_config, args.zenoh_connect)
    _be_nice(args.nice)
    summary = run_listener(
        conf, args.prefix, args.duration, wait=args.wait, summary_file=args.summary_file
    )
    if args.summary_file is None:
        print(json.dumps(summary), flush=True)
    return 0 if summary["received"] else 1


def format_sim_summary(s: dict[str, Any]) -> str:
    lag = f"{s['lag_p99'] * 1e3:.2f} ms" if s["lag_p99"] is not None else "-"
    return (
        f"sim: {s['steps']} steps, {s['sim_time']:.2f} s simulated in {s['wall_time']:.2f} s "
        f"(rtf {s['rtf']:.3f}), {s['states_sent']} state messages sent, "
        f"{s['deadline_misses']} deadline misses, lag p99 {lag}, "
        f"violations m {s['violations']['m']} s {s['violations']['s']}"
    )


# --- serve: the two processes ---------------------------------------------------------------
class Child:
    """A ``python -m teleop_live.live ...`` child process."""

    def __init__(self, name: str, argv: list[str], *, quiet: bool = False) -> None:
        self.name = name
        out = subprocess.DEVNULL if quiet else None
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "teleop_live.live", *argv], stdout=out, stderr=out
        )

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """SIGINT, then SIGKILL after ``timeout``; returns the exit status."""
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


def _wait_ready(
    child: Child, ready: Path, stopping: dict[str, bool], timeout: float = READY_TIMEOUT
) -> None:
    deadline = time.monotonic() + timeout
    while not ready.exists() and not stopping["flag"]:
        if not child.alive():
            raise TeleopError(
                f"the {child.name} process exited with status {child.proc.returncode}"
            )
        if time.monotonic() > deadline:
            child.stop()
            raise TeleopError(f"the {child.name} process was not ready after {timeout:.0f} s")
        time.sleep(0.05)


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def supervise(
    children: list[Child], other: Child, args: argparse.Namespace, stopping: dict[str, bool]
) -> None:
    """Wait until a signal, the end of ``--duration`` (with a dashboard), the end of the
    headless subscriber ``other``, or any child exiting (said on stderr)."""
    deadline = None if args.duration is None else time.monotonic() + args.duration
    while not stopping["flag"]:
        if args.headless and not other.alive():
            return
        if not args.headless and deadline is not None and time.monotonic() > deadline:
            return
        dead = [c for c in children if not c.alive()]
        if dead:
            print(
                f"teleop-live: the {dead[0].name} process exited "
                f"(status {dead[0].proc.returncode}); stopping",
                file=sys.stderr,
            )
            return
        time.sleep(0.05)


def cmd_serve(args: argparse.Namespace) -> int:
    """Start the sim process, then the dashboard (or listener) process; stop both on a signal."""
    if args.split:
        from teleop_live.live.split import serve_split  # noqa: PLC0415

        return serve_split(args)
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
    dirs = [arg for d in scenario_dirs(args) for arg in ("--scenario-dir", d)]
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
        children: list[Child] = []
        stopping = {"flag": False}

        def on_signal(signum: int, frame: object) -> None:
            stopping["flag"] = True

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            sim = Child("sim", [*sim_argv, "--quiet"] if args.headless else sim_argv)
            children.append(sim)
            _wait_ready(sim, ready, stopping)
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
        finally:
            codes = {c.name: c.stop() for c in reversed(children)}
            for s, h in old.items():
                signal.signal(s, h)
        if not args.headless:
            return 0 if all(code in (0, -signal.SIGINT, 130) for code in codes.values()) else 1
        return _headless_report(_read_json(sim_sum), _read_json(sub_sum))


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
