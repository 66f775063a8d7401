"""The split deployment's commands: ``router``, ``node master|slave`` and ``serve --split``.

- ``teleop-live router [--listen tcp/127.0.0.1:7447] [--zenoh-config FILE]``: a Zenoh router
  (zenoh-python's ``mode: "router"``; no zenohd needed), on loopback by default;
- ``teleop-live node master|slave [SCENARIO] [--zenoh-connect EP | --zenoh-config FILE]``:
  one side (:class:`~teleop_live.live.node.NodeServer`), a client of the router;
- ``teleop-live tls DIR``: certificates and configs for mutual TLS and access control
  (:mod:`teleop_live.live.tls`);
- ``teleop-live serve --split``: the router, both nodes and the dashboard (or a counting
  subscriber with ``--headless``) as child processes on this machine.

Each process runs until its ``--duration`` ends or SIGINT/SIGTERM, writes its *ready file*
once it serves and its *summary file* on the way out (as the processes of ``serve`` do).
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

from teleop_live import schema
from teleop_live.errors import TeleopError
from teleop_live.live import bus
from teleop_live.live.config import ServerConfig
from teleop_live.live.nodeconfig import CLOCKS, NODE_WAKE_PERIOD, NodeConfig
from teleop_live.ros2 import cli as ros2_cli

CONNECT_TIMEOUT = 30.0
"""s a node keeps trying to reach its router at start."""


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``router``, ``node`` and ``tls``."""
    from teleop_live.live.commands import _record_dir_arg, _scenario_dir_arg  # noqa: PLC0415

    p = sub.add_parser(
        "router",
        help="run a Zenoh router for a split deployment (loopback by default)",
        description="A Zenoh router the master and slave nodes and the dashboard connect to.",
    )
    p.add_argument(
        "--listen", metavar="ENDPOINT", help="endpoint to listen on (default tcp/127.0.0.1:7447)"
    )
    p.add_argument(
        "--zenoh-config", metavar="FILE", help="the router's Zenoh config, used as is "
        "(e.g. web_config/zenoh/tls/router.json5)",
    )  # fmt: skip
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_router)

    p = sub.add_parser(
        "node",
        help="run one side (master or slave) of a split deployment",
        description="One arm, its half of the controller and its end of the delayed channel, "
        "paced to this machine's clock, exchanging samples with the other node over Zenoh.",
    )
    p.add_argument("side", choices=("master", "slave"))
    p.add_argument("scenario", nargs="?", help="preset name or TOML file (default: sandbox)")
    p.add_argument(
        "--zenoh-connect", metavar="ENDPOINT",
        help="the router to connect to (default tcp/127.0.0.1:7447)",
    )  # fmt: skip
    p.add_argument(
        "--zenoh-config", metavar="FILE",
        help="Zenoh client config used as is (e.g. web_config/zenoh/tls/master.json5)",
    )  # fmt: skip
    p.add_argument("--prefix", default=schema.DEFAULT_PREFIX, help="key-expression prefix")
    p.add_argument("--rate-hz", type=float, default=60.0, help="state messages per second")
    p.add_argument(
        "--link-timeout", type=float, default=NodeConfig.link_timeout, metavar="S",
        help="s without a sample before the link is down and the safe law acts (2; a node "
        "that dies is seen at once by its liveliness token)",
    )  # fmt: skip
    p.add_argument(
        "--wake-period", type=float, default=NODE_WAKE_PERIOD, metavar="S",
        help="the loop wakes at most this often, taking the steps due and sending them in "
        f"one frame ({NODE_WAKE_PERIOD:g})",
    )  # fmt: skip
    p.add_argument(
        "--wait-for-slave", type=float, default=NodeConfig.wait_for_slave, metavar="S",
        help="master: s to wait for the slave before starting alone (30)",
    )  # fmt: skip
    p.add_argument(
        "--clock", choices=tuple(CLOCKS), default=NodeConfig.clock,
        help="the clock grid: monotonic (one host, default) or realtime (synchronised hosts)",
    )  # fmt: skip
    p.add_argument("--out", metavar="FILE.npz", help="record this side's samples (.npz, .csv)")
    ros2_cli.add_args(p)
    _scenario_dir_arg(p)
    _record_dir_arg(p)
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument(
        "--until", type=float, metavar="S", help="stop once the session's simulated time is S"
    )
    p.add_argument("--summary-file", help=argparse.SUPPRESS)
    p.add_argument("--ready-file", help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_node)

    p = sub.add_parser(
        "tls",
        help="make certificates and Zenoh configs for a split deployment with mutual TLS",
        description="A self-signed CA, certificates for the router, master, slave and operator "
        "identities (openssl), the router's config (mutual TLS, access control by identity) and "
        "one client config per identity, in DIR.",
    )
    p.add_argument("dir", help="directory to write into (made if missing)")
    p.add_argument(
        "--listen", default="tls/127.0.0.1:7447", metavar="ENDPOINT",
        help="the router's endpoint (default tls/127.0.0.1:7447)",
    )  # fmt: skip
    p.add_argument(
        "--connect", metavar="ENDPOINT",
        help="the endpoint the clients connect to (default: --listen)",
    )  # fmt: skip
    p.add_argument(
        "--host", action="append", default=[], metavar="NAME",
        help="a host name or address of the router for its certificate (repeatable; default "
        "localhost and 127.0.0.1)",
    )  # fmt: skip
    p.set_defaults(func=cmd_tls)


# --- the processes ----------------------------------------------------------------------------
def cmd_router(args: argparse.Namespace) -> int:
    from teleop_live.live.processes import stop_on_signals, write_json

    if args.zenoh_config is None:
        _ensure_listenable(bus.check_endpoint(args.listen or bus.DEFAULT_ENDPOINT))
    conf = bus.router_config(args.zenoh_config, args.listen)
    endpoints = conf.get_json("listen/endpoints")
    try:
        session = zenoh.open(conf)
    except Exception as exc:  # zenoh.ZError: a port in use, a bad certificate path
        raise TeleopError(f"cannot open the router: {' '.join(str(exc).split())[:200]}") from None
    with stop_on_signals() as stop, session:
        if not args.quiet:
            print(f"teleop-live router: listening on {endpoints}", flush=True)
        write_json(args.ready_file, {"ready": True})
        stop.wait(args.duration)
    return 0


def cmd_tls(args: argparse.Namespace) -> int:
    from teleop_live.live.tls import make_deployment

    hosts = tuple(args.host) or ("localhost", "127.0.0.1")
    for path in make_deployment(Path(args.dir), args.listen, args.connect, hosts):
        print(path)
    return 0


def _ensure_listenable(endpoint: str) -> None:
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


def cmd_node(args: argparse.Namespace) -> int:
    from teleop_live.live.commands import default_scenario, scenario_dirs
    from teleop_live.live.node import NodeServer
    from teleop_live.live.processes import stop_on_signals, write_json

    if args.out is not None and Path(args.out).suffix.lower() not in (".npz", ".csv"):
        raise TeleopError(f"--out must end in .npz or .csv, got '{args.out}'")
    conf = bus.routed_client_config(args.zenoh_config, args.zenoh_connect)
    config = ServerConfig(
        prefix=args.prefix, publish_hz=args.rate_hz, scenario_dirs=scenario_dirs(args),
        record_dir=args.record_dir, ros2=ros2_cli.config(args, args.side),
        wake_period=args.wake_period,
        deadline_tolerance=max(ServerConfig.deadline_tolerance, 2 * args.wake_period),
    )  # fmt: skip
    node_config = NodeConfig(
        side=args.side, link_timeout=args.link_timeout, wait_for_slave=args.wait_for_slave,
        clock=args.clock,
    )  # fmt: skip
    scenario = args.scenario or default_scenario()
    with stop_on_signals() as stop:
        session = open_client(conf)
        try:
            server = NodeServer(session, scenario, config, node_config, owns_session=True)
        except BaseException:
            session.close()
            raise
        if args.out:
            server.record()
        with server:
            if not args.quiet:
                sim = server.sim
                print(
                    f"teleop-live node {args.side}: {sim.scenario.sim.name} at "
                    f"{1 / sim.dt:.0f} Hz, samples on {server.key(node_channel(args.side))}",
                    flush=True,
                )
            write_json(args.ready_file, {"ready": True})
            deadline = None if args.duration is None else time.monotonic() + args.duration
            while not stop.is_set() and server.running:
                if args.until is not None and server.sim.t >= args.until:
                    break
                left = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
                if left <= 0:
                    break
                stop.wait(left)
        summary = server.summary()
    if args.out:
        server.save_recording(args.out)
    write_json(args.summary_file, summary)
    if not args.quiet:
        print(format_node_summary(summary), flush=True)
    if summary["error"]:
        raise TeleopError(f"the {args.side} loop stopped: {summary['error']}")
    return 0


def node_channel(side: str) -> str:
    from teleop_live.live.node import CHANNEL_OUT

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
    from teleop_live.live.commands import (
        HELPER_NICE,
        Child,
        _read_json,
        _wait_ready,
        default_scenario,
        scenario_dirs,
        supervise,
    )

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
    dirs = [arg for d in scenario_dirs(args) for arg in ("--scenario-dir", d)]
    common = ["--prefix", args.prefix]
    with tempfile.TemporaryDirectory(prefix="teleop-split-") as tmp:
        client_file = Path(tmp, "client.json5")
        client_file.write_text(bus.routed_client_json5(endpoint), encoding="utf-8")
        client = ["--zenoh-config", str(client_file)]
        files = {name: Path(tmp, f"{name}.json") for name in ("router", "master", "slave", "sub")}
        ready = {name: Path(tmp, f"{name}.ready") for name in ("router", "master", "slave")}
        children: list[Child] = []
        stopping = {"flag": False}

        def on_signal(signum: int, frame: object) -> None:
            stopping["flag"] = True

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            router = Child(
                "router",
                ["router", "--listen", endpoint, "--ready-file", str(ready["router"]), "--quiet"],
            )
            children.append(router)
            _wait_ready(router, ready["router"], stopping)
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
                _wait_ready(child, ready[child.name], stopping)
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
        finally:
            codes = {c.name: c.stop() for c in reversed(children)}
            for s, h in old.items():
                signal.signal(s, h)
        summaries = {side: _read_json(files[side]) for side in ("master", "slave")}
        sub = _read_json(files["sub"])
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
