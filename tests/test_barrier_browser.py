"""A hard drag of the master's handle in headless Chromium: the barrier recovers, and once the
handle is released the violation and recovery events stop.

Issue 7, the browser line: before the discrete-time-safe law and the envelope recovery, one
hard drag on ``sandbox`` left the master's error outside its envelope for good and the server
sent a violation event every second until the session ended. Here a real
:class:`~teleop_live.live.server.SimServer` on ``sandbox`` (``recovery = "reseed"``) and the
real dashboard talk over Zenoh on loopback; Chromium shows the dashboard and the gizmo is
grabbed and dragged with ``page.mouse`` at its projected screen position
(:mod:`browser_support`), never through the Python API. The simulation runs until the envelope
has narrowed, is paused while the gizmo is grabbed and pulled far (the arm keeps still under
the pointer), resumed while the handle is held, so the spring pulls the master's end effector
hard enough that its error leaves the configured envelope, then the mouse button is released.
Every event and state is timestamped on arrival at a plain Zenoh client.

Asserted: while held, a ``recovery`` event for the master arrives (before any violation), a
state shows the master's error outside the configured envelope (||e_m / k(t)|| > 1 with k of
(8) as configured) and the re-seeded band in force; from 2 s after the mouse-up on (watched
for 5 s of wall time and at least 3 s of simulated time) no ``violation`` or ``recovery``
event arrives, and every state has ``recovering`` false on both sides, ||xi|| < 1 on both
sides, and unchanged ``recoveries`` and ``violations`` counts. With ``recovery = "none"`` (the
law as it was) the same drag fails the quiet check: violation events every second or so.
"""

from __future__ import annotations

import json
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from browser_support import (
    CHROMIUM,
    SCREENSHOT_TIMEOUT_MS,
    CameraView,
    camera_view,
    drag_gizmo,
    launch_chromium,
    open_dashboard,
    wait_client,
    wait_gizmo_still,
)
from test_dashboard_support import free_port, peer_config
from test_live_support import PlainClient

from teleop_live.dashboard import Dashboard
from teleop_live.dashboard.scene import base_offsets
from teleop_live.live.config import ServerConfig
from teleop_live.live.server import SimServer

PREFIX = "test_barrier_browser"
VIEWPORT = {"width": 1024, "height": 640}
HUMAN_SCREENSHOT = Path("/tmp/barrier_drag_screenshot.png")  # held, sim running, recovering
WAIT = 20.0  # s, bound on any one wait (generous: the browser renders in software)

#: The drag, world frame, m: out and down in the arm's plane on the zx slider. From the
#: sandbox pose (end effector near (0.63, 0.38) in x-z) the 200 N/m spring pulls with ~85 N:
#: the torque limit clips and the master's error reaches its barrier, and so does the
#: slave's once the delayed master reaches it (both sides recover in the headless engine).
PULL = np.array([0.30, 0.0, -0.30])
SETTLED_T = 4.0  # s of simulated time before the drag: the envelope has narrowed to ~0.13 rad
HOLD_S = 1.5  # s the handle is held with the simulation running (wall and simulated time)
QUIET_AFTER_S = 2.0  # s after the release from which no violation or recovery may come
WATCH_S = 5.0  # s after the release that the events and states are watched

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]
sync_api = pytest.importorskip("playwright.sync_api")


@dataclass
class Stamped:
    """Messages with their monotonic arrival times, filled by a Zenoh callback."""

    items: list[tuple[float, dict[str, Any]]] = field(default_factory=list)
    cond: threading.Condition = field(default_factory=threading.Condition)

    def callback(self, sample: zenoh.Sample) -> None:
        msg = json.loads(sample.payload.to_bytes())
        with self.cond:
            self.items.append((time.monotonic(), msg))
            self.cond.notify_all()

    def wait(
        self, predicate: Callable[[dict[str, Any]], bool], since: int = 0, timeout: float = WAIT
    ) -> tuple[float, dict[str, Any]]:
        """The first ``(arrival, message)`` from index ``since`` satisfying ``predicate``."""
        deadline = time.monotonic() + timeout
        with self.cond:
            i = since
            while True:
                while i < len(self.items):
                    if predicate(self.items[i][1]):
                        return self.items[i]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0:
                    last = self.items[-1][1] if self.items else None
                    raise AssertionError(f"no matching message within {timeout} s; last {last}")
                self.cond.wait(left)

    def between(self, t0: float, t1: float = np.inf) -> list[tuple[float, dict[str, Any]]]:
        with self.cond:
            return [(t, m) for t, m in self.items if t0 <= t < t1]


@dataclass
class Rig:
    dash: Dashboard
    plain: PlainClient  # sends commands
    events: Stamped  # every event, as a plain client sees it
    states: Stamped  # every state, likewise
    commands: Stamped  # every command the simulation's session receives
    page: Any
    client: Any  # viser's handle of the browser

    def view(self) -> CameraView:
        cam = self.dash.server.initial_camera
        return camera_view(self.page, self.client, position=cam.position, look_at=cam.look_at)

    def pause(self, paused: bool) -> None:
        self.plain.send({"type": "pause" if paused else "resume"})
        self.states.wait(lambda s: s["paused"] is paused, len(self.states.items))


@pytest.fixture()
def rig() -> Iterator[Rig]:
    port = free_port()
    sim_session = zenoh.open(peer_config(listen=port))
    server = SimServer(sim_session, "sandbox", ServerConfig(prefix=PREFIX))
    server.sim.set_script(False)  # F_h from the handle only: the demo motion off
    plain_session = zenoh.open(peer_config(connect=port))
    plain = PlainClient(plain_session, PREFIX)
    events, states, commands = Stamped(), Stamped(), Stamped()
    decls = [
        plain_session.declare_subscriber(f"{PREFIX}/event", events.callback),
        plain_session.declare_subscriber(f"{PREFIX}/state", states.callback),
        # On the simulation's own session: what it receives (peers do not route for others).
        sim_session.declare_subscriber(f"{PREFIX}/cmd", commands.callback),
    ]
    dash_session = zenoh.open(peer_config(connect=port))
    server.start()
    dash = Dashboard(dash_session, PREFIX, port=free_port())
    try:
        assert dash.ready.wait(WAIT), "the dashboard never received the info"
        with sync_api.sync_playwright() as p:
            browser = launch_chromium(p)
            try:
                page = open_dashboard(browser, dash.url, VIEWPORT)
                page.get_by_text("connected", exact=True).first.wait_for(timeout=WAIT * 1000)
                client = wait_client(dash.server, timeout=WAIT)
                yield Rig(dash, plain, events, states, commands, page, client)
            finally:
                browser.close()
    finally:
        dash.close()
        for decl in decls:
            decl.undeclare()
        plain.close()
        server.stop()
        dash_session.close()
        plain_session.close()
        sim_session.close()


def _barrier_events(items: list[tuple[float, dict[str, Any]]]) -> list[tuple[float, dict]]:
    return [(t, m) for t, m in items if m.get("kind") in ("violation", "recovery")]


def _k(envelope: dict[str, float], t: float) -> float:
    """The configured bound (8) at ``t``, rad (the same for every joint and bound here)."""
    return (envelope["k0"] - envelope["k_inf"]) * np.exp(-envelope["l"] * t) + envelope["k_inf"]


def _configured_xi(state: dict[str, Any], envelope: dict[str, float]) -> float:
    """||e_m / k(t)|| of a state against the configured master envelope (8) (not the one in
    force, which a recovery widens): >= 1 is outside the constraint as configured."""
    return float(np.linalg.norm(np.asarray(state["em"]) / _k(envelope, state["t"])))


def test_hard_drag_recovers_and_events_stop_after_release(rig: Rig, tmp_path: Path) -> None:
    began = time.monotonic()
    info = rig.dash.info
    assert info is not None and info["recovery"]["active"], info and info["recovery"]
    envelope = info["envelope"]
    # Run until the envelope has narrowed, with nothing wrong so far.
    rig.states.wait(lambda s: not s["paused"] and s["t"] >= SETTLED_T)
    rig.pause(True)
    view = rig.view()
    origin = wait_gizmo_still(rig.dash, timeout=WAIT)
    before = rig.states.items[-1][1]  # paused: the state the drag starts from
    assert before["recoveries"] == {"m": 0, "s": 0} and not any(before["recovering"].values())
    assert before["violations"] == {"m": 0, "s": 0} and before["xi_norm_m"] < 0.5, before
    assert not _barrier_events(rig.events.items), rig.events.items

    # Grab the zx slider at its projected position and pull hard, the simulation paused.
    target = origin + PULL - base_offsets(info)["master"]
    since_cmd = len(rig.commands.items)
    drag = drag_gizmo(rig.page, view, origin, "zx", metres=PULL, steps=12, hold_s=0.3)
    try:
        assert view.contains(drag.pixel), f"the pointer left the canvas: {drag.pixel}"
        assert np.allclose(drag.offset, PULL, atol=1e-9)
        rig.commands.wait(
            lambda c: (
                c["type"] == "handle"
                and c["active"]
                and float(np.abs(np.array(c["target"]) - target).max()) < 1e-3
            ),
            since_cmd,
        )
        # Held, running: the spring pulls the master's end effector.
        since_state = len(rig.states.items)
        resumed = time.monotonic()
        rig.pause(False)
        _, first = rig.events.wait(
            lambda e: e.get("kind") in ("recovery", "violation") and e.get("side") == "m"
        )
        rig.page.wait_for_timeout(300)  # the widened band drawn
        shot = tmp_path / "barrier_drag.png"
        rig.page.screenshot(path=str(shot), timeout=SCREENSHOT_TIMEOUT_MS)
        shutil.copy(shot, HUMAN_SCREENSHOT)
        # Hold for HOLD_S of wall time and of simulated time (the loop runs slower than the
        # wall clock on a loaded machine, and the spring acts in simulated time).
        time.sleep(max(0.0, resumed + HOLD_S - time.monotonic()))
        rig.states.wait(lambda s: s["t"] >= before["t"] + HOLD_S, since_state, WAIT)
        released = time.monotonic()
    finally:
        drag.release()
    got_release, _ = rig.commands.wait(
        lambda c: c["type"] == "handle" and not c["active"], since_cmd
    )
    during_states = [s for t, s in rig.states.items[since_state:] if t < released]
    t_released = during_states[-1]["t"]  # simulated time at the release
    # Watch WATCH_S of wall time, and at least WATCH_S - QUIET_AFTER_S of simulated time.
    time.sleep(max(0.0, released + WATCH_S - time.monotonic()))
    rig.states.wait(lambda s: s["t"] >= t_released + WATCH_S - QUIET_AFTER_S, since_state, WAIT)
    watched = time.monotonic()

    # During the drag: the error left the configured envelope and the barrier recovered it.
    during = _barrier_events(rig.events.between(resumed, released))
    after = _barrier_events(rig.events.between(released))
    kinds = [(m["kind"], m["side"], m.get("cause")) for _, m in during + after]
    assert first["kind"] == "recovery", first  # the reseed acted before any violation
    peak = max(_configured_xi(s, envelope) for s in during_states)
    assert peak > 1.0, f"the drag never took ||e_m / k|| past 1 (peak {peak:.2f})"
    assert max(s["recoveries"]["m"] for s in during_states) >= 1, during_states[-1]
    widened = [s for s in during_states if max(s["kbm"]) > 1.01 * _k(envelope, s["t"])]
    assert widened, "no state showed the re-seeded (widened) master envelope"

    # After the release: quiet from QUIET_AFTER_S on, over the rest of the watch.
    late = [(round(t - released, 3), m) for t, m in after if t > released + QUIET_AFTER_S]
    assert not late, f"barrier events more than {QUIET_AFTER_S} s after the release: {late}"
    quiet = [s for t, s in rig.states.between(released + QUIET_AFTER_S, watched)]
    assert len(quiet) >= 10, f"too few states after the release: {len(quiet)}"
    assert all(not s["paused"] for s in quiet)
    span = quiet[-1]["t"] - quiet[0]["t"]  # simulated time watched for quiet
    assert span >= 1.0, f"the quiet part covers only {span:.2f} s of simulated time"
    for s in quiet:
        assert not any(s["recovering"].values()), s["recovering"]
        assert s["xi_norm_m"] < 1.0 and s["xi_norm_s"] < 1.0, (s["xi_norm_m"], s["xi_norm_s"])
        assert s["recoveries"] == quiet[0]["recoveries"], (s["recoveries"], quiet[0])
        assert s["violations"] == quiet[0]["violations"], (s["violations"], quiet[0])

    assert max(map(abs, quiet[-1]["fh"])) == 0.0, quiet[-1]["fh"]  # released: no F_h

    last = max((t for t, _ in during + after), default=None)
    print(
        f"\nbarrier drag: {len(during)} events while held, {len(after)} after the release;"
        f" kinds {kinds}; last {None if last is None else round(last - released, 3)} s after"
        f" the release (sim got it {got_release - released:.3f} s after);"
        f" recovering at release {during_states[-1]['recovering']},"
        f" held {released - resumed:.2f} s wall / {t_released - before['t']:.2f} s sim;"
        f" quiet watched {watched - released - QUIET_AFTER_S:.2f} s wall / {span:.2f} s sim;"
        f" peak ||e_m/k_conf|| {peak:.2f}; recoveries {quiet[-1]['recoveries']},"
        f" violation samples {quiet[-1]['violations']}; test {time.monotonic() - began:.1f} s"
    )
