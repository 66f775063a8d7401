"""The wall preset in headless Chromium: the forces and the passivity observer live in the
torques tab, the wall's stiffness typed in the Setup tab and in force.

One real simulation (``wall`` at 1 kHz: the hand pushes the slave into the wall), the real
dashboard and one page at 1280x800 (:func:`browser_support.live_dashboard`): the torques
tab shows the forces chart (||F_h|| against ||F_e||) and the passivity observer's chart and
values, PO_m growing while the hand pushes; "5000" typed in the Setup tab's wall stiffness
is applied, the simulation's wall and the info say 5000 N/m, and the page shows it in force.
The page is saved as ``/tmp/dash_wall.png``.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from browser_support import CHROMIUM, SCREENSHOT_TIMEOUT_MS, Live, live_dashboard

PREFIX = "test_dash_wall"
VIEWPORT = {"width": 1280, "height": 800}
WAIT = 30.0  # s, bound on any one wait (software WebGL on a loaded machine)
SHOT = Path("/tmp/dash_wall.png")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium"),
]
pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def rig() -> Iterator[Live]:
    with live_dashboard(PREFIX, "wall", viewport=VIEWPORT, wait=WAIT) as rig:
        yield rig


def _po_m(text: str) -> float:
    found = re.search(r"PO_m (\S+) J", text)
    assert found, text
    return float(found[1])


def test_forces_and_passivity_shown_and_the_wall_stiffness_changed_live(rig: Live) -> None:
    started = time.monotonic()
    page, ms = rig.page, WAIT * 1000
    rig.tab("torques, delays")
    page.locator(".u-legend", has_text="||F_h|| master").first.wait_for(timeout=ms)
    page.locator(".u-legend", has_text="PO_m master").first.wait_for(timeout=ms)
    line = page.get_by_text("now: PO_m").first
    line.wait_for(timeout=ms)
    deadline = time.monotonic() + WAIT
    while _po_m(line.inner_text()) <= 0.05:  # the hand pushes: energy in at the master
        assert time.monotonic() < deadline, line.inner_text()
        page.wait_for_timeout(200)
    assert "< 0" not in line.inner_text()

    rig.tab("Setup")
    in_force = page.get_by_text("in force: k 20000 N/m").first
    in_force.wait_for(timeout=ms)
    row = page.locator("label", has_text=re.compile(r"^stiffness \(N/m\)$")).first
    field = row.locator("xpath=ancestor::div[.//input][1]").locator("input:not([type=hidden])")
    field.last.click()
    page.keyboard.press("Control+A")
    page.keyboard.type("5000", delay=20)  # as a person types it
    page.get_by_text("applied wall stiffness 5000 N/m").first.wait_for(timeout=ms)
    page.get_by_text("in force: k 5000 N/m, c 20 N s/m").first.wait_for(timeout=ms)
    assert rig.plain.query_info()["wall"]["stiffness"] == 5000.0
    assert rig.sim.sim.environment.stiffness == 5000.0
    page.wait_for_timeout(500)  # the charts drawn a few more times
    page.screenshot(path=str(SHOT), timeout=SCREENSHOT_TIMEOUT_MS)
    typed = [c["stiffness"] for c in rig.commands if c["type"] == "wall"]
    print(f"\nforces, PO and the wall changed in {time.monotonic() - started:.1f} s ({SHOT}); "
          f"{line.inner_text()!r}; wall stiffnesses sent as typed: {typed}")  # fmt: skip
    assert typed[-1] == 5000.0
    assert not rig.console, rig.console
