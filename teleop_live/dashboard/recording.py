"""Record and download: the session recorded on the simulation's side, fetched into the browser.

"record" sends ``{"type": "record", "active": true, "format": "npz"|"mcap"}``; the simulation
writes every stepped sample into a file it names in its own directory and says so in
``recording`` events (started, stopped, saved with its size) and in ``info["recording"]``.
"download" asks the simulation for the newest file over Zenoh (a query on
``<prefix>/recording?name=<file>``: the dashboard never reads the simulation's disk, so the two
may run on different machines) and hands the bytes to the browser that clicked
(``client.send_file_download``), which saves it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from teleop_live.dashboard.feedback import CommandFeedback, Outcome
from teleop_live.wire import commands

START = {"start .npz": "npz", "start .mcap": "mcap"}
STOP = "stop and save"
Fetch = Callable[[str], bytes]


def size_text(n: int) -> str:
    """``1.10 MB``, ``820 kB``."""
    return f"{n / 1e6:.2f} MB" if n >= 1e6 else f"{n / 1e3:.0f} kB"


class RecordPanel:
    """The record buttons, the recording's status and the download button."""

    def __init__(
        self,
        server: viser.ViserServer,
        feedback: CommandFeedback,
        fetch: Fetch,
        info: dict[str, Any],
    ) -> None:
        gui = server.gui
        self._feedback = feedback
        self._fetch = fetch
        self.buttons = gui.add_button_group(
            "record", tuple(START), hint="record every simulated sample on the simulation's side"
        )
        self.buttons.on_click(lambda event: self._on_click(str(event.target.value)))
        self.status = gui.add_markdown("not recording")
        self.download = gui.add_button(
            "download", icon=viser.Icon.DOWNLOAD, disabled=True, hint="the newest recording"
        )
        self.download.on_click(self._on_download)
        self.active = False
        self.file: dict[str, Any] | None = None
        """The newest finished recording (``info["recording"]["files"][-1]``)."""
        self._name: str | None = None
        self._t0: float | None = None
        self._last_t: float | None = None
        feedback.listen("record", self._on_outcome)
        self.sync(info)

    # --- the buttons (viser's threads) ---------------------------------------------------
    def _on_click(self, choice: str) -> None:
        if choice == STOP:
            self._feedback.send(commands.Record(active=False), "stop recording")
        elif choice in START:
            fmt = START[choice]
            self._feedback.send(commands.Record(active=True, format=fmt), f"record .{fmt}")

    def _on_download(self, event: viser.GuiEvent) -> None:
        if self.file is None or event.client is None:
            return
        name = str(self.file["name"])
        self.download.disabled = True
        try:
            data = self._fetch(name)
        except Exception as exc:  # shown, not raised in viser's thread pool
            self.status.content = f"<span style='color:#c92a2a'>download failed: {exc}</span>"
            return
        finally:
            self.download.disabled = self.file is None
        event.client.send_file_download(name, data, save_immediately=True)
        self.status.content = f"sent {name} ({size_text(len(data))}) to the browser"

    def _on_outcome(self, outcome: Outcome) -> None:
        if not outcome.applied:
            self.status.content = outcome.markdown()

    # --- from the simulation (the refresh thread) ----------------------------------------
    def sync(self, info: dict[str, Any]) -> None:
        """Follow ``info["recording"]``: recording or not, the newest file."""
        rec = info.get("recording") or {}
        active = bool(rec.get("active"))
        if active != self.active or tuple(self.buttons.options) == ():
            self.buttons.options = (STOP,) if active else tuple(START)
        if active:
            self._name = rec.get("name")
            t0 = rec.get("t0")
            self._t0 = float(t0) if isinstance(t0, (int, float)) else self._t0
        self.active = active
        files = rec.get("files") or []
        self.file = files[-1] if files else None
        if self.file is not None:
            self.download.label = f"download {self.file['name']}"
        self.download.disabled = self.file is None
        if not active:
            self._name = None
            self._show_file()

    def on_event(self, event: dict[str, Any]) -> None:
        """A ``recording`` event: started (its start time), stopped, saved."""
        state = event.get("state")
        if state == "started":
            self._name = event.get("name")
            self._t0 = event.get("t")
            self.status.content = (
                f"<span style='color:#c92a2a'>&#9679; recording {self._name}</span>"
            )
        elif state == "stopped":
            self.status.content = f"saving {event.get('name')}..."

    def show_state(self, state: dict[str, Any]) -> None:
        """While recording: how long it has been going."""
        t = state.get("t")
        self._last_t = float(t) if isinstance(t, (int, float)) else None
        if not self.active or self._last_t is None:
            return
        if self._t0 is None:
            self._t0 = self._last_t
        seconds = max(0.0, self._last_t - self._t0)
        text = (
            f"<span style='color:#c92a2a'>&#9679; recording {self._name or ''}: "
            f"{seconds:.1f} s</span>"
        )
        if self.status.content != text:
            self.status.content = text

    def _show_file(self) -> None:
        if self.file is None:
            text = "not recording"
        else:
            f = self.file
            text = f"saved {f['name']}: {f['samples']} samples, {size_text(int(f['bytes']))}"
        if self.status.content != text and not self.status.content.startswith("sent "):
            self.status.content = text

    def remove(self) -> None:
        """Remove the controls."""
        self._feedback.forget("record")
        for handle in (self.buttons, self.status, self.download):
            handle.remove()
