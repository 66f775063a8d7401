"""Each arm preset in headless Chromium: the real simulation's info and state (built by the
server's own message builders, published over loopback Zenoh), the dashboard drawing both arms
from primitives (the presets ship no meshes), labelled, framed by their reach.

Screenshots are kept in /tmp/dashboard_<preset>.png for a human to look at.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import zenoh
from browser_support import canvas_rect
from PIL import Image
from test_dashboard_browser import ARGS, CHROMIUM
from test_dashboard_support import free_port, peer_config

from teleop_live import schema
from teleop_live.dashboard import Dashboard
from teleop_live.live.messages import LoopStatus, build_info, build_state
from teleop_live.scenario import load_scenario
from teleop_live.sim import Simulation

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]
sync_api = pytest.importorskip("playwright.sync_api")


class PresetPublisher:
    """Publishes a preset's info (also as a queryable) and, at 20 Hz, the state of the
    simulation stepped 10 ms between messages (slow motion: cheap on a shared machine).
    Commands are ignored."""

    def __init__(self, session: zenoh.Session, prefix: str, preset: str) -> None:
        self.sim = Simulation(load_scenario(preset))
        self.info = build_info(self.sim, 1.0)
        self.prefix = prefix
        self._info_pub = session.declare_publisher(schema.key(prefix, schema.INFO))
        self._state_pub = session.declare_publisher(schema.key(prefix, schema.STATE))
        self._queryable = session.declare_queryable(schema.key(prefix, schema.INFO), self._answer)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _answer(self, query: zenoh.Query) -> None:
        query.reply(schema.key(self.prefix, schema.INFO), schema.encode(self.info))

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(1.0 / 20.0):
            self.sim.run(10)
            seq += 1
            self._state_pub.put(schema.encode(build_state(self.sim, LoopStatus(seq=seq))))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._queryable.undeclare()
        self._state_pub.undeclare()
        self._info_pub.undeclare()


@pytest.fixture(params=["so101", "ur5_600ms"])
def rig(request: pytest.FixtureRequest) -> Iterator[tuple[Dashboard, PresetPublisher, str]]:
    preset = request.param
    prefix = f"test_preset_{preset}"
    port = free_port()
    sim_session = zenoh.open(peer_config(listen=port))
    pub = PresetPublisher(sim_session, prefix, preset)
    dash_session = zenoh.open(peer_config(connect=port))
    dash = Dashboard(dash_session, prefix, port=free_port())
    try:
        assert dash.ready.wait(20.0), "the dashboard never received the info"
        yield dash, pub, preset
    finally:
        dash.close()
        pub.close()
        dash_session.close()
        sim_session.close()


def test_preset_renders_both_arms(
    rig: tuple[Dashboard, PresetPublisher, str], tmp_path: Path
) -> None:
    dash, pub, preset = rig
    scene = dash.scene
    assert scene is not None
    assert scene.drawn == {"master": "primitives", "slave": "primitives"}
    assert {side: label.text for side, label in scene.labels.items()} == {
        "master": "master",
        "slave": "slave",
    }
    assert scene.reach == pytest.approx(pub.sim.nominal[0].reach())
    assert dash.panel is not None
    assert dash.panel.stiffness.value == pytest.approx(pub.sim.handle_stiffness)
    # The master's end effector as drawn sits where the simulation puts it.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and scene.ee_world["master"][2] == 0.0:
        time.sleep(0.05)
    ee_sim = scene.offsets["master"] + pub.sim.ee_positions()[0]
    assert np.linalg.norm(scene.ee_world["master"] - ee_sim) < 0.25 * scene.reach
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(dash.url)
            page.wait_for_selector("canvas", timeout=30_000)
            page.get_by_text("connected", exact=True).first.wait_for(timeout=20_000)
            close = page.locator("button.mantine-Notification-closeButton")
            if close.count():
                try:
                    close.first.click(timeout=3_000)  # the software-WebGL warning toast
                except sync_api.TimeoutError:
                    pass
            time.sleep(1.0)  # a few scene updates (the screenshot waits for a frame)
            shot = tmp_path / f"{preset}.png"
            page.screenshot(path=str(shot), timeout=120_000)
            shutil.copy(shot, Path(f"/tmp/dashboard_{preset}.png"))
            left, top, width, height = canvas_rect(page)
        finally:
            browser.close()
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    # The 3D view between the docked panels, below the toast's height.
    view = image[int(top) + 160 : int(top + height) - 10, int(left) : int(left + width)]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    blue = b > r + 60  # the master's colour, shaded
    orange = (r > b + 80) & (g > b + 20) & (r > g + 30)  # the slave's
    assert blue.mean() > 0.002, "no master arm in the view"
    assert orange.mean() > 0.002, "no slave arm in the view"
