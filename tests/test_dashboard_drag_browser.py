"""The master's drag handle dragged in headless Chromium with real pointer events.

A real simulation (:class:`~teleop_live.live.server.SimServer`, the ``sandbox`` preset) and the
dashboard talk over Zenoh on loopback; a subscriber on the simulation's session records every
command it receives, and a plain Zenoh client every state and event. The gizmo is located from
its projected screen position (the browser's camera as viser reports it, and the canvas box),
hovered, pressed and dragged with ``page.mouse``. The simulation is paused while the gizmo is
grabbed (the arm, and so the gizmo, keep still), so targets can be checked to the millimetre:
``handle`` commands with ``active: true`` whose targets move the way the pointer did, by the
amount drei's drag maths gives, then ``active: false`` on release and the gizmo back on the end
effector, in the browser too. Resumed, the simulation applies F_h while the handle is held and
none once released.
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
from browser_support import (
    CHROMIUM,
    HOVERED_COLOR,
    SCREENSHOT_TIMEOUT_MS,
    CameraView,
    GizmoDrag,
    camera_view,
    color_distance,
    drag_gizmo,
    grab_point,
    hover_color,
    live_dashboard,
    part_color,
    pixel_color,
    wait_gizmo_still,
)
from PIL import Image
from test_live_support import PlainClient

from teleop_live.dashboard import Dashboard
from teleop_live.dashboard.scene import base_offsets

PREFIX = "test_dash_drag"
VIEWPORT = {"width": 1024, "height": 640}
HUMAN_SCREENSHOT = Path("/tmp/dashboard_drag_screenshot.png")  # mid-drag, sim paused
HUMAN_CLOSEUP = Path("/tmp/dashboard_drag_closeup.png")  # the same, around the gizmo
HUMAN_FH_SCREENSHOT = Path("/tmp/dashboard_drag_fh_screenshot.png")  # held, sim running
WAIT = 20.0  # s, bound on any one wait (generous: the browser renders in software)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]
sync_api = pytest.importorskip("playwright.sync_api")


@dataclass
class Rig:
    dash: Dashboard
    plain: PlainClient  # sees every command, state and event
    commands: list[dict[str, Any]]
    page: Any
    client: Any  # viser's handle of the browser

    @property
    def base(self) -> np.ndarray:
        assert self.dash.info is not None
        return base_offsets(self.dash.info)["master"]

    def view(self) -> CameraView:
        """The browser's camera, once it shows the dashboard's initial view."""
        cam = self.dash.server.initial_camera
        return camera_view(self.page, self.client, position=cam.position, look_at=cam.look_at)

    def pause(self, paused: bool) -> None:
        """Pause or resume the simulation and wait until its state says so."""
        self.plain.send({"type": "pause" if paused else "resume"})
        self.plain.state(lambda s: s["paused"] is paused, timeout=WAIT)

    def handle_commands(self, since: int) -> list[dict[str, Any]]:
        return [c for c in self.commands[since:] if c["type"] == "handle"]

    def wait_handle(self, since: int, predicate: Any) -> list[dict[str, Any]]:
        """The handle commands from ``since`` up to the first satisfying ``predicate``."""
        found = self.plain.wait(
            self.commands, lambda c: c["type"] == "handle" and predicate(c), WAIT, since
        )
        cmds = self.handle_commands(since)
        return cmds[: cmds.index(found) + 1]

    def wait_target(self, since: int, target: np.ndarray, tol: float) -> list[dict[str, Any]]:
        """... up to the first active one within ``tol`` of ``target`` (master base frame)."""
        return self.wait_handle(
            since,
            lambda c: c["active"] and float(np.abs(np.array(c["target"]) - target).max()) < tol,
        )


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    # F_h from the handle only: the demo motion off.
    with live_dashboard(PREFIX, "sandbox", viewport=VIEWPORT, demo=False, wait=WAIT) as live:
        rig = Rig(live.dash, live.plain, live.commands, live.page, live.client)
        rig.pause(True)  # still arms while the gizmo is grabbed
        rig.view()  # the page has loaded (it is busy for a while) and shows its camera
        yield rig


def _closeup(page: Any, view: CameraView, world: np.ndarray, path: Path, half: int = 80) -> None:
    """A screenshot of the page around a world point, for a person to look at."""
    x, y = view.project(world)
    left, top, width, height = view.rect
    x0 = int(min(max(x - half, left), left + width - 2 * half))
    y0 = int(min(max(y - half, top), top + height - 2 * half))
    clip = {"x": x0, "y": y0, "width": 2 * half, "height": 2 * half}
    page.screenshot(path=str(path), clip=clip, timeout=SCREENSHOT_TIMEOUT_MS)
    image = Image.open(path)
    image.resize((image.width * 3, image.height * 3), Image.Resampling.NEAREST).save(path)


def _release_and_check(rig: Rig, drag: GizmoDrag, since: int, origin: np.ndarray) -> None:
    """Release: the sim gets active=false and nothing active after it; the gizmo returns to
    the end effector on the server."""
    drag.release()
    end = rig.wait_handle(since, lambda c: not c["active"])[-1]
    time.sleep(0.3)
    after = rig.handle_commands(since)
    tail = after[after.index(end) + 1 :]
    assert not any(c["active"] for c in tail), f"handle active after release: {tail}"
    assert np.allclose(wait_gizmo_still(rig.dash, timeout=WAIT), origin, atol=1e-9)


def test_drag_plane_slider_moves_the_target_by_the_drag(rig: Rig, tmp_path: Path) -> None:
    view = rig.view()
    origin = wait_gizmo_still(rig.dash, timeout=WAIT)
    start_target = origin - rig.base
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

    since = len(rig.commands)
    drag = drag_gizmo(rig.page, view, origin, part, metres=wanted, steps=10, hold_s=0.3)
    try:
        assert np.allclose(drag.offset, wanted, atol=1e-9)  # a slider drag is exact
        cmds = rig.wait_target(since, start_target + wanted, tol=1e-3)
        shot = tmp_path / "drag.png"
        rig.page.screenshot(path=str(shot), timeout=SCREENSHOT_TIMEOUT_MS)
        shutil.copy(shot, HUMAN_SCREENSHOT)
        _closeup(rig.page, view, origin + 0.5 * wanted, HUMAN_CLOSEUP)
        # The camera stayed put: the projection used for the drag still holds.
        moved = rig.view()
        assert np.allclose(moved.position, view.position, atol=1e-6)
        assert np.allclose(moved.rotation, view.rotation, atol=1e-6)
    finally:
        drag.release()

    assert all(c["active"] for c in cmds)
    targets = np.array([c["target"] for c in cmds]) - start_target  # (k, 3) displacements
    # The press itself sends the grab pose (zero displacement); then the targets advance along
    # the drag, never back, staying on its line (and in the arm's plane).
    assert np.abs(targets[0]).max() < 1e-6, targets[0]
    direction = wanted / np.linalg.norm(wanted)
    along = targets @ direction
    assert np.all(np.diff(along) > -1e-4), along
    assert np.abs(targets[:, 1]).max() < 1e-6
    assert np.abs(targets - np.outer(along, direction)).max() < 1e-3, targets
    assert len(cmds) >= 3, f"too few updates: {cmds}"

    _release_and_check(rig, drag, since, origin)
    # And in the browser: the slider is drawn at its old place again. drei only clears a
    # hover on a pointer move, so move the pointer off the gizmo first.
    rig.page.mouse.move(5, view.rect[3] / 2, steps=3)
    rig.page.wait_for_timeout(300)
    back = pixel_color(rig.page, pixel)
    assert color_distance(back, part_color(part)) < color_distance(back, HOVERED_COLOR), back


def test_drag_arrow_by_pixels_moves_along_the_axis(rig: Rig) -> None:
    view = rig.view()
    origin = wait_gizmo_still(rig.dash, timeout=WAIT)
    start_target = origin - rig.base
    since = len(rig.commands)
    with drag_gizmo(rig.page, view, origin, "z", pixels=(0.0, -40.0), steps=8, hold_s=0.3) as drag:
        expected = drag.offset  # drei's maths for where the pointer now is
        assert expected[2] > 0.05 and np.abs(expected[:2]).max() < 1e-12, expected
        cmds = rig.wait_target(since, start_target + expected, tol=1e-3)
    targets = np.array([c["target"] for c in cmds]) - start_target
    assert np.abs(targets[:, :2]).max() < 1e-6, "an arrow drag left its axis"
    assert np.all(np.diff(targets[:, 2]) > -1e-4), targets[:, 2]
    _release_and_check(rig, drag, since, origin)


def test_held_handle_applies_fh_and_release_removes_it(rig: Rig) -> None:
    view = rig.view()
    origin = wait_gizmo_still(rig.dash, timeout=WAIT)
    since = len(rig.commands)
    events = len(rig.plain.events)
    wanted = np.array([0.05, 0.0, 0.05])
    with drag_gizmo(rig.page, view, origin, "zx", metres=wanted, steps=6, hold_s=0.3):
        rig.wait_target(since, origin - rig.base + wanted, tol=1e-3)
        rig.pause(False)
        # Held: the spring pulls the end effector towards the target (up and out).
        pulled = rig.plain.state(
            lambda s: not s["paused"] and np.linalg.norm(s["fh_cart"]) > 1.0, timeout=WAIT
        )
        fh = np.array(pulled["fh_cart"])
        assert fh @ wanted > 0.0 and abs(fh[1]) < 1e-9, fh
        rig.page.wait_for_timeout(300)  # the F_h arrow drawn
        rig.page.screenshot(path=str(HUMAN_FH_SCREENSHOT), timeout=SCREENSHOT_TIMEOUT_MS)
    rig.wait_handle(since, lambda c: not c["active"])
    # Released: F_h from the handle is zero again.
    rig.plain.state(
        lambda s: np.abs(s["fh_cart"]).max() == 0.0 and max(map(abs, s["fh"])) == 0.0, timeout=WAIT
    )
    rig.pause(True)
    acks = [e for e in rig.plain.events[events:] if e.get("command") == "handle"]
    errors = [e for e in rig.plain.events[events:] if e.get("kind") == "error"]
    assert acks and not errors, errors
