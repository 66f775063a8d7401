"""Zenoh configurations: the embedded default, a routed deployment, and explicit test peers.

The embedded default (``web_config/zenoh/embedded.json5``) is a peer listening on
``tcp/127.0.0.1:7447`` with multicast and gossip scouting off: the simulation opens it and every
other local process connects to its listen endpoint (:func:`client_config`). The routed
deployment (``web_config/zenoh/router.json5``) makes every process a client of a router at
``tcp/127.0.0.1:7447``; ``web_config/zenoh/router_listen.json5`` is that router (``teleop-live
router``). A user-given file is used as is by every process.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import zenoh

from teleop_live.core.errors import TeleopError
from teleop_live.core.resources import zenoh_dir

ZENOH_DIR = zenoh_dir()
EMBEDDED = ZENOH_DIR / "embedded.json5"
ROUTER = ZENOH_DIR / "router.json5"
ROUTER_LISTEN = ZENOH_DIR / "router_listen.json5"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: How a peer retries its connect endpoints (Zenoh's ``connect/retry``), ms.
RECONNECT = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}


def load_config(path: str | Path) -> zenoh.Config:
    """Read a Zenoh JSON5 config; :class:`TeleopError` with a one-line message if it is bad."""
    p = Path(path)
    if not p.is_file():
        raise TeleopError(f"zenoh config not found: {path}")
    try:
        return zenoh.Config.from_file(str(p))
    except Exception as exc:  # zenoh.ZError carries a multi-line parser report
        first = " ".join(str(exc).split())
        raise TeleopError(f"zenoh config {p.name} is not valid: {first[:200]}") from None


def peer_config(
    *, listen: list[str] | None = None, connect: list[str] | None = None
) -> zenoh.Config:
    """A peer on explicit endpoints with multicast and gossip scouting off (tests, clients)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect or [])))
    # A link lost to a stopped sim is retried every 0.25 s, backing off to 1 s (Zenoh's
    # default backs off to 4 s): a restarted sim is reached within a second of listening.
    conf.insert_json5("connect/retry", json.dumps(RECONNECT))
    return conf


def check_endpoint(endpoint: str) -> str:
    """Validate a ``tcp/HOST:PORT`` endpoint; returns it. TeleopError otherwise."""
    host, port = split_endpoint(endpoint)
    if not host or not 0 < port < 65536:
        raise TeleopError(f"bad zenoh endpoint {endpoint!r} (want tcp/HOST:PORT)")
    return endpoint


def split_endpoint(endpoint: str) -> tuple[str, int]:
    """``tcp/127.0.0.1:7447`` -> ("127.0.0.1", 7447)."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        raise TeleopError(f"bad zenoh endpoint {endpoint!r} (want tcp/HOST:PORT)")
    return host.strip("[]"), int(port)


def ensure_free(
    endpoint: str,
    who: str = "another teleop-live sim?",
    fix: str = "pick another with --zenoh-listen tcp/127.0.0.1:PORT",
) -> None:
    """Fail clearly if the TCP port of ``endpoint`` is already taken on its host (the
    message names ``who`` may hold it and how to ``fix`` it)."""
    host, port = split_endpoint(endpoint)
    with socket.socket() as s:
        # As Zenoh's own listener does: a port whose last connections linger in TIME_WAIT
        # (a sim just stopped or killed, its peers still connected) is free to listen on;
        # without this a restarted sim was refused for a minute ("port in use").
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            raise TeleopError(f"zenoh port in use: {endpoint} ({who}); {fix}") from None


def sim_config(path: str | Path | None = None, listen: str | None = None) -> zenoh.Config:
    """The simulation's config: ``path`` as is, else the embedded default on ``listen``."""
    if path is not None:
        return load_config(path)
    conf = load_config(EMBEDDED)
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps([check_endpoint(listen)]))
    return conf


def embedded_endpoint(listen: str | None = None) -> str:
    """The endpoint the embedded sim listens on: ``listen`` or the file's first endpoint."""
    if listen is not None:
        return check_endpoint(listen)
    endpoints = json.loads(load_config(EMBEDDED).get_json("listen/endpoints"))
    return str(endpoints[0]) if endpoints else DEFAULT_ENDPOINT


def client_config(path: str | Path | None = None, connect: str | None = None) -> zenoh.Config:
    """A dashboard's or client's config: ``path`` as is, else a peer connecting to the sim."""
    if path is not None:
        return load_config(path)
    return peer_config(connect=[embedded_endpoint(connect)])


def free_endpoint() -> str:
    """A ``tcp/127.0.0.1:PORT`` endpoint on a currently free port (tests, benches)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def router_config(path: str | Path | None = None, listen: str | None = None) -> zenoh.Config:
    """A router's config: ``path`` as is, else router_listen.json5 (on ``listen``)."""
    if path is not None:
        return load_config(path)
    conf = load_config(ROUTER_LISTEN)
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps([check_endpoint(listen)]))
    return conf


def routed_client_config(
    path: str | Path | None = None, connect: str | None = None
) -> zenoh.Config:
    """A client of a router (a node, the dashboard of a split deployment): ``path`` as is,
    else router.json5 (connecting to ``connect``). Peers do not route through a router with
    gossip off: every process of a split deployment is a client."""
    if path is not None:
        return load_config(path)
    conf = load_config(ROUTER)
    if connect is not None:
        conf.insert_json5("connect/endpoints", json.dumps([check_endpoint(connect)]))
    return conf


def routed_client_json5(connect: str) -> str:
    """router.json5's text with its endpoint replaced (a file for a child process)."""
    text = ROUTER.read_text(encoding="utf-8")
    return text.replace(f'"{DEFAULT_ENDPOINT}"', json.dumps(check_endpoint(connect)), 1)
