"""Mutual TLS and access control (teleop_live/live/tls.py): ``teleop-live tls`` makes the
certificates and configs; the router admits only clients with a certificate from its CA, and
lets each identity publish only its own keys; the nodes and an operator run through it.
"""

from __future__ import annotations

import json
import shutil
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from split_support import Procs, Watcher, link_event

from teleop_live.cli import main
from teleop_live.live import bus
from teleop_live.wire import schema

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


@pytest.fixture(scope="module")
def deployment(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("tls")
    endpoint = "tls/" + bus.free_endpoint().removeprefix("tcp/")
    assert main(["tls", str(out), "--listen", endpoint]) == 0
    return out, endpoint


def config(out: Path, name: str) -> zenoh.Config:
    return zenoh.Config.from_file(str(out / f"{name}.json5"))


@pytest.fixture
def router(deployment: tuple[Path, str]) -> Iterator[tuple[Path, str]]:
    with zenoh.open(config(deployment[0], "router")):
        yield deployment


def test_the_configs_bind_loopback_and_require_client_certificates(
    deployment: tuple[Path, str],
) -> None:
    out, endpoint = deployment
    assert endpoint.startswith("tls/127.0.0.1:")
    router = config(out, "router")
    assert json.loads(router.get_json("listen/endpoints")) == [endpoint]
    assert json.loads(router.get_json("transport/link/tls/enable_mtls")) is True
    acl = json.loads(router.get_json("access_control"))
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    for name in ("master", "slave", "operator"):
        assert (out / f"{name}.pem").is_file() and (out / f"{name}.key").stat().st_mode & 0o77 == 0


def test_a_client_without_credentials_can_neither_connect_nor_publish(
    router: tuple[Path, str],
) -> None:
    out, endpoint = router
    heard: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on_put(sample: zenoh.Sample) -> None:
        with lock:
            heard.append((str(sample.key_expr), sample.payload.to_bytes()))

    anonymous = json.loads((out / "operator.json5").read_text().split("\n", 1)[1])
    tls = anonymous["transport"]["link"]["tls"]
    del tls["connect_certificate"], tls["connect_private_key"]
    plain = {"mode": "client", "connect": {"endpoints": ["tcp/" + endpoint[4:]]}}
    plain["scouting"] = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    for conf in (anonymous, plain):  # no certificate; no TLS at all
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    with (
        zenoh.open(config(out, "master")) as master,
        zenoh.open(config(out, "slave")) as slave,
        zenoh.open(config(out, "operator")) as operator,
    ):
        master.declare_subscriber("teleop/**", on_put)
        time.sleep(0.3)
        puts = [
            (operator, "teleop/cmd", b"operator command"),
            (slave, "teleop/cmd", b"slave command"),
            (master, "teleop/cmd", b"master command"),
            (slave, "teleop/channel/s2m", b"slave sample"),
            (slave, "teleop/channel/m2s", b"forged master sample"),
            (operator, "teleop/channel/s2m", b"forged slave sample"),
            (operator, "teleop/state", b"forged state"),
            (slave, "teleop/node/master/state", b"forged master state"),
        ]
        for session, key, payload in puts:
            session.put(key, payload)
        time.sleep(0.3)
    with lock:
        got = sorted(payload for _, payload in heard)
    # the master's own command is not routed back to it (local delivery aside): count the rest
    assert [p for p in got if p != b"master command"] == [b"operator command", b"slave sample"]


def test_the_nodes_and_an_operator_run_through_the_tls_router(
    deployment: tuple[Path, str], tmp_path: Path
) -> None:
    out, _ = deployment
    procs = Procs(tmp_path)
    try:
        procs.router(config=out / "router.json5")
        watcher = Watcher(None, out / "operator.json5")
        try:
            start = time.monotonic()
            procs.node("slave", config=out / "slave.json5")
            procs.node("master", config=out / "master.json5")
            watcher.wait("state", lambda m: m["link"] == {"m": "up", "s": "up"}, 60, start)
            watcher.command({"type": "human_force", "fh": [0.3, 0.0], "id": "tls-1"})
            watcher.wait("event", lambda m: m.get("id") == "tls-1", 5, start)
            watcher.wait("state", lambda m: m["fh"] == [0.3, 0.0], 5, start)
            killed = time.monotonic()
            procs.kill("slave")
            _, down = watcher.wait("event", link_event("master", "down"), 5, killed)
            # the ACL lets the liveliness tokens through: the kill is seen by the token
            assert down["cause"] == "liveliness", down
        finally:
            watcher.close()
    finally:
        procs.close()
    assert schema.DEFAULT_PREFIX == "teleop"  # the ACL's key expressions
