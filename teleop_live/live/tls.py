"""Mutual TLS and access control for a split deployment across machines (``teleop-live tls``).

:func:`make_deployment` writes, into one directory:

- a self-signed certificate authority (``ca.pem``, ``ca.key``; keep the key off the robots)
  and one certificate per identity, signed by it, its common name the identity: ``router``
  (with the router's host names and addresses as subject alternative names), ``master``,
  ``slave`` and ``operator`` (the dashboard or any command client). EC P-256 keys, made by
  the ``openssl`` command line (:func:`openssl_commands` lists the commands);
- ``router.json5``: a router listening on ``tls/...`` (loopback by default) that requires a
  client certificate from the CA (``enable_mtls``), with an access-control list, default
  deny, by certificate common name: only ``master`` publishes ``teleop/channel/m2s``, the
  merged ``state``, ``info`` and the clock, only ``slave`` publishes ``teleop/channel/s2m``
  and its hello, each node its own ``node/<side>/**``, only ``operator`` publishes
  ``teleop/cmd``; every identity may subscribe and query under ``teleop/**``;
- ``master.json5``, ``slave.json5``, ``operator.json5``: client configs presenting that
  identity's certificate (``teleop-live node master --zenoh-config DIR/master.json5``,
  ``teleop-live dashboard --zenoh-config DIR/operator.json5``).

A client without a certificate from the CA does not get a session; one with another
identity's certificate connects but its publications outside its rights are dropped at the
router. The key expressions assume the default prefix ``teleop``.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from teleop_live.core.errors import TeleopError
from teleop_live.live import bus

IDENTITIES = ("router", "master", "slave", "operator")
"""The certificates made: the router's and one per kind of client."""
CLIENTS = ("master", "slave", "operator")
DEFAULT_TLS_ENDPOINT = "tls/127.0.0.1:7447"
DAYS = 825
"""Validity of the certificates, days."""


def openssl_commands(out: Path, name: str, hosts: tuple[str, ...]) -> list[list[str]]:
    """The openssl commands making ``name``'s key and certificate (the CA's for "ca")."""
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    if name == "ca":
        return [[
            "openssl", "req", "-x509", *ec, "-keyout", str(out / "ca.key"), "-out",
            str(out / "ca.pem"), "-days", str(DAYS), "-subj", "/CN=teleop-live-ca",
            "-addext", "basicConstraints=critical,CA:TRUE",
            "-addext", "keyUsage=critical,keyCertSign,cRLSign",
        ]]  # fmt: skip
    return [
        [
            "openssl", "req", *ec, "-keyout", str(out / f"{name}.key"), "-out",
            str(out / f"{name}.csr"), "-subj", f"/CN={name}",
        ],
        [
            "openssl", "x509", "-req", "-in", str(out / f"{name}.csr"), "-CA",
            str(out / "ca.pem"), "-CAkey", str(out / "ca.key"), "-CAcreateserial", "-out",
            str(out / f"{name}.pem"), "-days", str(DAYS), "-extfile", str(out / f"{name}.ext"),
        ],
    ]  # fmt: skip


def _extensions(name: str, hosts: tuple[str, ...]) -> str:
    names = hosts if name == "router" else (name,)
    alt = ",".join(
        f"IP:{h}" if h.replace(".", "").isdigit() or ":" in h else f"DNS:{h}" for h in names
    )
    return (
        "basicConstraints=critical,CA:FALSE\n"
        "keyUsage=critical,digitalSignature,keyEncipherment\n"
        "extendedKeyUsage=serverAuth,clientAuth\n"
        f"subjectAltName={alt}\n"
    )


def make_certs(out: Path, hosts: tuple[str, ...] = ("localhost", "127.0.0.1")) -> None:
    """The CA and one certificate per identity in ``out`` (made if missing)."""
    if shutil.which("openssl") is None:
        raise TeleopError("teleop-live tls needs the openssl command (apt install openssl)")
    out.mkdir(parents=True, exist_ok=True)
    for name in ("ca", *IDENTITIES):
        if name != "ca":
            (out / f"{name}.ext").write_text(_extensions(name, hosts), encoding="utf-8")
        for cmd in openssl_commands(out, name, hosts):
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise TeleopError(f"{' '.join(cmd[:3])} failed: {done.stderr.strip()[-300:]}")
        for leftover in (out / f"{name}.csr", out / f"{name}.ext"):
            leftover.unlink(missing_ok=True)
    (out / "ca.srl").unlink(missing_ok=True)
    for key in out.glob("*.key"):
        key.chmod(0o600)


def _rule(rid: str, messages: list[str], keys: list[str], flows: list[str]) -> dict:
    return {
        "id": rid, "permission": "allow", "flows": flows, "messages": messages,
        "key_exprs": keys,
    }  # fmt: skip


def access_control(prefix: str = "teleop") -> dict:
    """The router's ACL: default deny; what each identity may publish, serve and read."""
    k = lambda *names: [f"{prefix}/{n}" for n in names]  # noqa: E731 (a local helper)
    read = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
    deliver = [
        "put", "delete", "reply", "declare_subscriber", "declare_queryable", "query",
        "liveliness_token",
    ]  # fmt: skip
    publish = ["put", "liveliness_token"]  # a node's samples, and its liveliness token
    rules = [
        _rule(
            "master publishes",
            publish,
            k(
                "channel/m2s",
                "state",
                "info",
                "event",
                "node/clock",
                "node/master/**",
            ),
            ["ingress"],
        ),  # fmt: skip
        _rule(
            "master serves",
            ["declare_queryable", "reply"],
            k(
                "info",
                "node/clock",
                "node/master/ping",
            ),
            ["ingress"],
        ),  # fmt: skip
        _rule("slave publishes", publish, k("channel/s2m", "event", "node/slave/**"), ["ingress"]),
        _rule("operator commands", ["put"], k("cmd"), ["ingress"]),
        _rule("members read", read, k("**"), ["ingress"]),
        _rule("members are delivered to", deliver, k("**"), ["egress"]),
    ]
    subjects = [{"id": name, "cert_common_names": [name]} for name in CLIENTS]
    subjects.append({"id": "members", "cert_common_names": list(CLIENTS)})
    policies = [
        {"id": "master", "rules": ["master publishes", "master serves"], "subjects": ["master"]},
        {"id": "slave", "rules": ["slave publishes"], "subjects": ["slave"]},
        {"id": "operator", "rules": ["operator commands"], "subjects": ["operator"]},
        {
            "id": "members",
            "rules": ["members read", "members are delivered to"],
            "subjects": ["members"],
        },
    ]
    return {
        "enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
        "policies": policies,
    }  # fmt: skip


def _scouting_off() -> dict:
    return {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


def router_json(out: Path, listen: str = DEFAULT_TLS_ENDPOINT, prefix: str = "teleop") -> dict:
    tls = {
        "root_ca_certificate": str(out / "ca.pem"),
        "listen_certificate": str(out / "router.pem"),
        "listen_private_key": str(out / "router.key"),
        "enable_mtls": True,
    }
    return {
        "mode": "router", "listen": {"endpoints": [listen]}, "connect": {"endpoints": []},
        "scouting": _scouting_off(), "transport": {"link": {"tls": tls}},
        "access_control": access_control(prefix),
    }  # fmt: skip


def client_json(out: Path, name: str, connect: str = DEFAULT_TLS_ENDPOINT) -> dict:
    tls = {
        "root_ca_certificate": str(out / "ca.pem"),
        "connect_certificate": str(out / f"{name}.pem"),
        "connect_private_key": str(out / f"{name}.key"),
        "enable_mtls": True,
        "verify_name_on_connect": True,
    }
    retry = {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2}
    return {
        "mode": "client", "connect": {"endpoints": [connect], "retry": retry},
        "scouting": _scouting_off(), "transport": {"link": {"tls": tls}},
    }  # fmt: skip


def make_deployment(
    out: Path,
    listen: str = DEFAULT_TLS_ENDPOINT,
    connect: str | None = None,
    hosts: tuple[str, ...] = ("localhost", "127.0.0.1"),
) -> list[Path]:
    """Certificates and the router's and clients' configs in ``out``; the files written."""
    for endpoint in (listen, connect or listen):
        if not endpoint.startswith("tls/"):
            raise TeleopError(f"a TLS deployment's endpoints are tls/HOST:PORT, got '{endpoint}'")
        bus.check_endpoint("tcp/" + endpoint.removeprefix("tls/"))
    make_certs(out, hosts)
    written = []
    files = {"router": router_json(out, listen)}
    files.update({name: client_json(out, name, connect or listen) for name in CLIENTS})
    for name, conf in files.items():
        path = out / f"{name}.json5"
        header = f"// teleop-live tls: the {name}'s Zenoh config (mutual TLS"
        header += ", access control)\n" if name == "router" else ")\n"
        path.write_text(header + json.dumps(conf, indent=2) + "\n", encoding="utf-8")
        written.append(path)
    return written
