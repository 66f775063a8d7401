"""Test support for the dashboard tests: Zenoh peers on loopback and a fake simulation.

The fake publishes info (also as a queryable) and state exactly as the wire contract says,
using Zenoh only, and records every command it receives on ``<prefix>/cmd``.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from teleop_live.wire import schema

URDF = (Path(__file__).resolve().parents[1] / "urdf" / "planar_2dof.urdf").read_text()
BASE = {"master": [0.0, -0.6, 0.0], "slave": [0.0, 0.6, 0.0]}
L1, L2 = 0.40, 0.35


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def peer_config(*, listen: int | None = None, connect: int | None = None) -> zenoh.Config:
    """A peer with multicast scouting off, listening on or connecting to a loopback port."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    if listen is not None:
        conf.insert_json5("listen/endpoints", f'["tcp/127.0.0.1:{listen}"]')
    else:
        conf.insert_json5("listen/endpoints", "[]")
    if connect is not None:
        conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{connect}"]')
    return conf


def make_info(controller: str = "nftsm") -> dict[str, Any]:
    """An info message for the 2-DOF planar arm."""
    gains = {
        "nftsm": {
            "lambda1": {"value": 5.0, "default": 5.0, "doc": "surface gain", "unit": "1/s",
                        "min": 0.0, "max": None},
            "k1": {"value": [20.0, 20.0], "default": [20.0, 20.0], "doc": "reaching gain",
                   "unit": "N m", "min": 0.0, "max": None},
        },
        "pd": {
            "kp": {"value": 50.0, "default": 50.0, "doc": "P gain", "unit": "N m/rad",
                   "min": 0.0, "max": 1000.0},
            "kd": {"value": 5.0, "default": 5.0, "doc": "D gain", "unit": "N m s/rad",
                   "min": 0.0, "max": 100.0},
        },
    }  # fmt: skip
    return {
        "type": "info",
        "n": 2,
        "joint_names": ["joint1", "joint2"],
        "urdf_master": URDF,
        "urdf_slave": URDF,
        "dt": 0.001,
        "controller": controller,
        "controllers": gains,
        "delays": {"T_m": 0.2, "T_s": 0.3, "jitter_m": 0.0, "jitter_s": 0.0,
                   "loss_m": 0.0, "loss_s": 0.0},
        "envelope": {"k0": 1.0, "k_inf": 0.2, "l": 1.0},
        "torque_limit": None,
        "speed": 1.0,
        "scenario": "paper_sim",
        "presets": ["paper_sim", "wall_contact"],
        "wall": {
            "point": [0.6, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0], "stiffness": 2000.0,
            "damping": 20.0, "offset": 0.0,
        },  # fmt: skip
        "base_offset": BASE,
    }  # fmt: skip


def fk(q: list[float]) -> list[float]:
    """End-effector position of the planar arm in its base frame (joints about -y)."""
    a, b = q[0], q[0] + q[1]
    return [L1 * math.cos(a) + L2 * math.cos(b), 0.0, L1 * math.sin(a) + L2 * math.sin(b)]


def make_state(seq: int, t: float, violations: dict[str, int] | None = None) -> dict[str, Any]:
    """A plausible state message at simulated time ``t``."""
    qm = [0.6 + 0.3 * math.sin(t), -0.9 + 0.2 * math.cos(t)]
    qs = [0.5 + 0.3 * math.sin(t - 0.3), -0.8 + 0.2 * math.cos(t - 0.3)]
    em = [qm[0] - qs[0], qm[1] - qs[1]]
    msg: dict[str, Any] = {
        "type": "state", "seq": seq, "t": t, "Tm": 0.2, "Ts": 0.3,
        "xi_norm_m": 0.4, "xi_norm_s": 0.3, "rtf": 1.0, "lag": 0.001, "speed": 1.0,
        "paused": False, "controller": "nftsm", "deadline_misses": 0,
        "violations": violations or {"m": 0, "s": 0}, "ee_m": fk(qm), "ee_s": fk(qs),
        "fh_cart": [5.0, 0.0, 2.0], "fe_cart": [-3.0, 0.0, 0.0],
    }  # fmt: skip
    for name in schema.STATE_VECTORS:
        msg[name] = [0.0, 0.0]
    msg.update(qm=qm, qs=qs, qm_delayed=qs, qs_delayed=qm, em=em, es=[-e for e in em])
    msg.update(kam=[0.8, 0.8], kbm=[0.9, 0.9], kas=[0.8, 0.8], kbs=[0.9, 0.9])
    msg.update(taum=[1.0, 0.5], taus=[-1.0, -0.5])
    return msg


class FakeSim:
    """Publishes info and state at ``rate`` Hz; records commands. Start/stop state with
    :meth:`pause_state` / :meth:`resume_state`."""

    def __init__(self, session: zenoh.Session, prefix: str, rate: float = 60.0) -> None:
        self.extra: dict[str, Any] = {}
        """Fields added to every state published (e.g. a split deployment's ``link``)."""
        self.session = session
        self.prefix = prefix
        self.rate = rate
        self.info = make_info()
        self.commands: list[dict[str, Any]] = []
        self.violations = {"m": 0, "s": 0}
        self._cond = threading.Condition()
        self._state_pub = session.declare_publisher(schema.key(prefix, schema.STATE))
        self._info_pub = session.declare_publisher(schema.key(prefix, schema.INFO))
        self._queryable = session.declare_queryable(schema.key(prefix, schema.INFO), self._answer)
        self._cmd_sub = session.declare_subscriber(schema.key(prefix, schema.CMD), self._on_cmd)
        self._publishing = threading.Event()
        self._publishing.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _answer(self, query: zenoh.Query) -> None:
        query.reply(schema.key(self.prefix, schema.INFO), schema.encode(self.info))

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        msg = schema.decode(sample.payload.to_bytes())
        schema.parse_command(msg, 2)  # a command the real sim would refuse fails the test
        with self._cond:
            self.commands.append(msg)
            self._cond.notify_all()

    def publish_info(self) -> None:
        """Publish the info message (as the sim does on a change)."""
        self._info_pub.put(schema.encode(self.info))

    def pause_state(self) -> None:
        """Stop publishing state (a stopped simulation)."""
        self._publishing.clear()

    def resume_state(self) -> None:
        """Publish state again."""
        self._publishing.set()

    def wait_command(self, predicate: Any, timeout: float = 5.0) -> dict[str, Any]:
        """The first recorded command that satisfies ``predicate``; fails after ``timeout``."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for cmd in self.commands:
                    if predicate(cmd):
                        return cmd
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no matching command in {self.commands!r}")
                self._cond.wait(left)

    def _run(self) -> None:
        seq = 0
        t0 = time.monotonic()
        while not self._stop.wait(1.0 / self.rate):
            if self._publishing.is_set():
                seq += 1
                state = make_state(seq, time.monotonic() - t0, self.violations)
                self._state_pub.put(schema.encode({**state, **self.extra}))

    def close(self) -> None:
        """Stop publishing and undeclare everything."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._cmd_sub.undeclare()
        self._queryable.undeclare()
        self._info_pub.undeclare()
        self._state_pub.undeclare()
