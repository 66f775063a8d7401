"""A command declared in this file alone, driven over Zenoh: against the single-process server
and against a split deployment (router, master node, slave node), each a child process.

The declaration (:class:`TorqueCap`) carries everything: its field and bounds, the node that
applies it (the slave only), its own budget, and its effect. Nothing else in the package
knows it. The children import this file (``declare()``) before the server starts, as a user's
module of commands would be.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from split_support import Procs, Watcher

from teleop_live.core.params import TORQUE_LIMIT, param
from teleop_live.live import bus
from teleop_live.wire import schema
from teleop_live.wire.commands import COMMAND_TYPES, Command, CommandTarget, command

KIND = "test_torque_cap"
CAP = 0.25
"""N m: far below what paper_sim's laws ask for (tens of N m), so the cap shows at once."""
BUDGET = (0.2, 2)
"""Two at once, then one every 5 s: the third sent at once is refused by the guard."""
HERE = Path(__file__).resolve().parent
LAUNCH = (
    "import sys; sys.path.insert(0, {here!r}); import test_command_declared as t; t.declare(); "
    "from teleop_live.cli.live import main; sys.exit(main(sys.argv[1:]))"
)


@dataclass(frozen=True, kw_only=True)
class TorqueCap(Command):
    """Cap every joint torque at +-value, at the slave only (a test's throwaway command)."""

    value: float = param(like=TORQUE_LIMIT, doc="N m; 0 for none")

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_torque_limit(self.value)
        return True


def declare() -> type[Command]:
    """Register :class:`TorqueCap` (once per process)."""
    if KIND in COMMAND_TYPES:
        return COMMAND_TYPES[KIND]
    return command(KIND, {"value": CAP}, at=("slave",), budget=BUDGET)(TorqueCap)


@pytest.fixture
def declared() -> Iterator[type[Command]]:
    """The command registered in this process too (its table, its parser) for the test."""
    cls = declare()
    yield cls
    del COMMAND_TYPES[KIND]


class Launcher(Procs):
    """Children that import this file before the CLI runs."""

    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        log = (self.tmp / f"{name}.log").open("ab")
        code = LAUNCH.format(here=str(HERE))
        proc = subprocess.Popen([sys.executable, "-c", code, *argv], stdout=log, stderr=log)
        self.procs[name] = proc
        return proc


def test_the_declaration_is_all_there_is(declared: type[Command]) -> None:
    from teleop_live.live.guard import CommandGuard
    from teleop_live.wire.commands import command_table, parse_command

    cmd = parse_command({"type": KIND, "value": CAP}, 2)
    assert isinstance(cmd, TorqueCap) and cmd.at == ("slave",) and cmd.answerer() == "slave"
    assert f"| `{KIND}` |" in command_table() and "0.2 a second (bursts of 2)" in command_table()
    with pytest.raises(ValueError, match="value"):
        parse_command({"type": KIND, "value": -1.0}, 2)
    guard = CommandGuard(2)
    for _ in range(BUDGET[1]):
        assert guard.heavy_refusal(cmd) is None
        guard.heavy_applied(cmd)
    assert "too many test_torque_cap commands" in (guard.heavy_refusal(cmd) or "")
    with pytest.raises(ValueError, match="declared twice"):
        command(KIND, {})(TorqueCap)


def _answers(events: Callable[[], list[dict[str, Any]]], ids: set[str], timeout: float):
    deadline = time.monotonic() + timeout
    while True:
        got = {e.get("id"): e for e in events() if e.get("id") in ids}
        if got.keys() == ids:
            return got
        assert time.monotonic() < deadline, f"answers to {ids - got.keys()} not heard"
        time.sleep(0.02)


def _send_three(put: Callable[[dict[str, Any]], None], events, tag: str) -> dict[str, Any]:
    """One command, its answer, then two at once: the budget (burst 2) refuses the third."""
    put({"type": KIND, "value": CAP, "id": f"{tag}-1"})
    first = _answers(events, {f"{tag}-1"}, 60)
    put({"type": KIND, "value": CAP, "id": f"{tag}-2"})
    put({"type": KIND, "value": CAP, "id": f"{tag}-3"})
    return {**first, **_answers(events, {f"{tag}-2", f"{tag}-3"}, 30)}


def _check_answers(got: dict[str, Any], tag: str) -> None:
    for i in (1, 2):
        e = got[f"{tag}-{i}"]
        assert e["kind"] == "info" and e["message"] == f"applied {KIND}", e
    refused = got[f"{tag}-3"]
    assert refused["kind"] == "error" and "too many test_torque_cap commands" in refused["message"]


def _peak(states: list[dict[str, Any]], name: str) -> float:
    return max(float(np.max(np.abs(s[name]))) for s in states)


def test_a_declared_command_drives_the_single_server(tmp_path: Path, declared) -> None:
    endpoint = bus.free_endpoint()
    procs = Launcher(tmp_path)
    lock = threading.Lock()
    states: list[tuple[float, dict[str, Any]]] = []
    events: list[dict[str, Any]] = []
    infos: list[dict[str, Any]] = []

    def keep(into: list, stamped: bool):
        def callback(sample: zenoh.Sample) -> None:
            msg = schema.decode(sample.payload.to_bytes())
            with lock:
                into.append((time.monotonic(), msg) if stamped else msg)
                del into[:-3000]

        return callback

    try:
        procs.start("sim", ["sim", "paper_sim", "--zenoh-listen", endpoint, "--duration", "120"])
        session = zenoh.open(bus.client_config(connect=endpoint))
        prefix = schema.DEFAULT_PREFIX
        subs = [
            session.declare_subscriber(schema.key(prefix, schema.STATE), keep(states, True)),
            session.declare_subscriber(schema.key(prefix, schema.EVENT), keep(events, False)),
            session.declare_subscriber(schema.key(prefix, schema.INFO), keep(infos, False)),
        ]
        deadline = time.monotonic() + 90
        while not states:
            assert time.monotonic() < deadline, f"no state: {procs.logs()}"
            assert procs.procs["sim"].poll() is None, procs.logs()
            time.sleep(0.05)

        def put(msg: dict[str, Any]) -> None:
            session.put(schema.key(prefix, schema.CMD), json.dumps(msg).encode())

        def heard() -> list[dict[str, Any]]:
            with lock:
                return list(events)

        got = _send_three(put, heard, "one")
        applied_at = time.monotonic()
        _check_answers(got, "one")
        time.sleep(1.0)
        with lock:
            after = [s for when, s in states if when > applied_at + 0.2]
            info = infos[-1]
        assert len(after) > 10
        # one process: the simulation applies it to both arms
        assert _peak(after, "taus") <= CAP + 1e-9 and _peak(after, "taum") <= CAP + 1e-9
        assert info["torque_limit"] == pytest.approx(CAP)
        for sub in subs:
            sub.undeclare()
        session.close()
    finally:
        procs.close()


def test_a_declared_command_drives_the_split_deployment(tmp_path: Path, declared) -> None:
    procs = Launcher(tmp_path)
    watcher = None
    try:
        procs.router()
        procs.node("slave")
        procs.node("master")
        watcher = Watcher(procs.endpoint)
        watcher.wait("state", lambda m: m.get("t", 0) > 0.5, 120, 0.0)

        def heard() -> list[dict[str, Any]]:
            with watcher.lock:
                return [m for _, m in watcher.events]

        before = time.monotonic()
        with watcher.lock:
            earlier = [m for when, m in watcher.states if when < before]
        assert _peak(earlier[-30:], "taus") > 4 * CAP  # the law asks for more than the cap
        got = _send_three(watcher.command, heard, "split")
        applied_at = time.monotonic()
        _check_answers(got, "split")
        # answered by the node its declaration names, once
        assert got["split-1"].get("node") == "slave"
        applied = [e for e in heard() if e.get("id") == "split-1"]
        assert len(applied) == 1, applied
        time.sleep(1.5)
        with watcher.lock:
            after = [m for when, m in watcher.states if when > applied_at + 0.5]
        assert len(after) > 10
        # applied at the slave alone: its torques are capped, the master's are not
        assert _peak(after, "taus") <= CAP + 1e-9
        assert _peak(after, "taum") > 4 * CAP
    finally:
        if watcher is not None:
            watcher.close()
        procs.close()
