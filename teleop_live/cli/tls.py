"""``teleop-live tls DIR``: certificates and configs for mutual TLS and access control in a
split deployment (:mod:`teleop_live.live.tls`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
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


def cmd_tls(args: argparse.Namespace) -> int:
    from teleop_live.live.tls import make_deployment  # noqa: PLC0415

    hosts = tuple(args.host) or ("localhost", "127.0.0.1")
    for path in make_deployment(Path(args.dir), args.listen, args.connect, hosts):
        print(path)
    return 0
