"""The master's drag handle dragged in headless Chromium with real pointer events.

The gizmo is located from its projected screen position (the browser's camera as viser reports
it, and the canvas box), hovered, pressed and dragged with ``page.mouse``; the fake simulation
must then receive ``handle`` commands with ``active: true`` whose targets move the way the
pointer moved (by the amount drei's drag maths gives, to a millimetre), and ``active: false``
on release, after which the gizmo is back on the end effector, in the browser too.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from browser_support import (
    CHROMIUM,
    HOVERED_COLOR,
    CameraView,
    GizmoDrag,
    camera_view,
    color_distance,
    drag_gizmo,
    grab_point,
    hover_color,
    launch_chromium,
    open_dashboard,
    part_color,
    pixel_color,
    still_fake_sim,
    wait_client,
)
from test_dashboard_support import BASE, free_port, peer_config

from teleop_live.dashboard import Dashboard

PREFIX = "test_dash_drag"
VIEWPORT = {"width": 1024, "height": 640}
HUMAN_SCREENSHOT = Path("/tmp/dashboard_drag_screenshot.png")
BASE_MASTER = np.array(BASE["master"], dtype=float)
WAIT = 20.0  # s, bound on any one wait (generous: the browser renders in software)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]
sync_api = pytest.importorskip("playwright.sync_api")


@dataclass
class Rig:
    dash: Dashboard
    sim: Any  # a still FakeSim
    page: Any
    client: Any

    def view(self) -> CameraView:
        """The browser's camera, once it shows the dashboard's initial view."""
        cam = self.dash.server.initial_camera
        return camera_view(self.page, self.client, position=cam.position, look_at=cam.look_at)

    def origin(self) -> np.ndarray:
        assert self.dash.handle is not None
        return np.array(self.dash.handle.gizmo.position, dtype=float)

    def handle_commands(self, since: int) -> list[dict[str, Any]]:
        return [c for c in self.sim.commands[since:] if c["type"] == "handle"]

    def wait_target(self, since: int, target: np.ndarray, tol: float) -> list[dict[str, Any]]:
        """The handle commands from ``since`` up to the first active one within ``tol`` of
        ``target`` (master base frame)."""

        def near(c: dict[str, Any]) -> bool:
            return (
                c["type"] == "handle"
                and c["active"]
                and float(np.abs(np.array(c["target"]) - target).max()) < tol
            )

        found = self.sim.wait_command(lambda c: c in self.sim.commands[since:] and near(c), WAIT)
        cmds = self.handle_commands(since)
        return cmds[: cmds.index(found) + 1]


def _on_end_effector(dash: Dashboard) -> bool:
    if dash.scene is None or dash.handle is None:
        return False
    ee = dash.scene.ee_world["master"]
    return not np.allclose(ee, BASE_MASTER) and np.allclose(dash.handle.gizmo.position, ee)


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    port = free_port()
    sim_session = zenoh.open(peer_config(listen=port))
    sim = still_fake_sim(sim_session, PREFIX, t=0.0, rate=20.0)
    dash_session = zenoh.open(peer_config(connect=port))
    dash = Dashboard(dash_session, PREFIX, port=free_port())
    try:
        assert dash.ready.wait(10.0), "the dashboard never received the info"
        with sync_api.sync_playwright() as p:
            browser = launch_chromium(p)
            try:
                page = open_dashboard(browser, dash.url, VIEWPORT)
                page.get_by_text("connected", exact=True).first.wait_for(timeout=WAIT * 1000)
                client = wait_client(dash.server, timeout=WAIT)
                # The gizmo sits on the (still) end effector once a state has been drawn.
                deadline = time.monotonic() + WAIT
                while not _on_end_effector(dash):
                    assert time.monotonic() < deadline, "the gizmo never reached the end effector"
                    time.sleep(0.05)
                yield Rig(dash, sim, page, client)
            finally:
                browser.close()
    finally:
        dash.close()
        sim.close()
        dash_session.close()
        sim_session.close()


def _release_and_check(rig: Rig, drag: GizmoDrag, since: int, origin: np.ndarray) -> None:
    """Release; the sim gets active=false and nothing active after it; the gizmo returns to
    the end effector on the server and in the browser."""
    drag.release()
    end = rig.sim.wait_command(
        lambda c: c in rig.sim.commands[since:] and c["type"] == "handle" and not c["active"],
        WAIT,
    )
    time.sleep(0.3)
    after = rig.handle_commands(since)
    tail = after[after.index(end) + 1 :]
    assert not any(c["active"] for c in tail), f"handle active after release: {tail}"
    deadline = time.monotonic() + WAIT
    while not np.allclose(rig.origin(), origin, atol=1e-9):
        assert time.monotonic() < deadline, "the gizmo did not return to the end effector"
        time.sleep(0.05)


def test_drag_plane_slider_moves_the_target_by_the_drag(rig: Rig, tmp_path: Path) -> None:
    view = rig.view()
    origin = rig.origin()
    start_target = origin - BASE_MASTER
    part = "zx"  # the planar arm's plane: the slider faces this camera
    wanted = np.array([0.10, 0.0, 0.05])  # m, world frame: out and up

    # Projection check without the server: the pointer over the slider turns it yellow.
    _, pixel = grab_point(view, origin, part, page=rig.page)
    rig.page.mouse.move(5, view.rect[3] / 2)  # off the gizmo
    rig.page.wait_for_timeout(300)
    idle = pixel_color(rig.page, pixel)
    assert color_distance(idle, part_color(part)) < color_distance(idle, HOVERED_COLOR), idle
    hovered = hover_color(rig.page, pixel)
    assert color_distance(hovered, HOVERED_COLOR) < color_distance(hovered, part_color(part)), (
        f"hovering {pixel} did not highlight the slider: {hovered}"
    )

    since = len(rig.sim.commands)
    t0 = time.monotonic()
    drag = drag_gizmo(rig.page, view, origin, part, metres=wanted, steps=10, hold_s=0.3)
    try:
        assert np.allclose(drag.offset, wanted, atol=1e-9)  # a slider drag is exact
        cmds = rig.wait_target(since, start_target + wanted, tol=2e-3)
        shot = tmp_path / "drag.png"
        rig.page.screenshot(path=str(shot))
        shutil.copy(shot, HUMAN_SCREENSHOT)
        # The camera stayed put: the projection used for the drag still holds.
        moved = rig.view()
        assert np.allclose(moved.position, view.position, atol=1e-6)
        assert np.allclose(moved.rotation, view.rotation, atol=1e-6)
    finally:
        drag.release()
    drag_s = time.monotonic() - t0

    assert all(c["active"] for c in cmds)
    targets = np.array([c["target"] for c in cmds]) - start_target  # (k, 3) displacements
    # The press itself sends the grab pose (zero displacement); then the targets advance along
    # the drag, never back, staying in the plane (y unchanged).
    assert np.abs(targets[0]).max() < 1e-6, targets[0]
    direction = wanted / np.linalg.norm(wanted)
    along = targets @ direction
    assert np.all(np.diff(along) > -1e-4), along
    assert np.abs(targets[:, 1]).max() < 1e-6
    off_line = targets - np.outer(along, direction)
    assert np.abs(off_line).max() < 2e-3, off_line
    assert len(cmds) >= 3, f"too few updates in a {drag_s:.1f} s drag: {cmds}"

    _release_and_check(rig, drag, since, origin)
    # And in the browser: the slider is drawn at its old place again. drei only clears a
    # hover on a pointer move, so move the pointer off the gizmo first.
    rig.page.mouse.move(5, view.rect[3] / 2, steps=3)
    rig.page.wait_for_timeout(300)
    back = pixel_color(rig.page, pixel)
    assert color_distance(back, part_color(part)) < color_distance(back, HOVERED_COLOR), back


def test_drag_arrow_by_pixels_moves_along_the_axis(rig: Rig) -> None:
    view = rig.view()
    origin = rig.origin()
    start_target = origin - BASE_MASTER
    since = len(rig.sim.commands)
    with drag_gizmo(rig.page, view, origin, "z", pixels=(0.0, -40.0), steps=8, hold_s=0.3) as drag:
        expected = drag.offset  # drei's maths for where the pointer now is
        assert expected[2] > 0.05 and np.abs(expected[:2]).max() < 1e-12, expected
        cmds = rig.wait_target(since, start_target + expected, tol=1e-3)
    targets = np.array([c["target"] for c in cmds]) - start_target
    assert np.abs(targets[:, :2]).max() < 1e-6, "an arrow drag left its axis"
    assert np.all(np.diff(targets[:, 2]) > -1e-4), targets[:, 2]
    _release_and_check(rig, drag, since, origin)
