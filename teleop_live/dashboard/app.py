"""The dashboard process: a viser server that shows and commands the simulation over Zenoh.

Zenoh callbacks only store the latest messages; one refresh thread applies them to the scene
(``scene_rate``), the plots (``plot_rate``) and the status, flushes the drag handle, and notices
a silent simulation (no state for ``stale_after`` s), re-querying its info until it is back.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
import viser
import zenoh

from teleop_live import schema
from teleop_live.commands import Command
from teleop_live.dashboard.config import DashboardConfig, load_config
from teleop_live.dashboard.gains import GainsPanel
from teleop_live.dashboard.handle import DragHandle
from teleop_live.dashboard.history import History
from teleop_live.dashboard.link import ZenohLink
from teleop_live.dashboard.panels import ControlPanel
from teleop_live.dashboard.plots import PlotPanel
from teleop_live.dashboard.scene import (
    FOV_Y,
    REFERENCE_REACH,
    ArmScene,
    base_offsets,
    camera_pose,
)
from teleop_live.dashboard.status import Color, connection_badge, format_status, violation_badge

log = logging.getLogger(__name__)

_STRUCTURE = ("n", "urdf_master", "urdf_slave", "base_offset", "joint_names")
_INFO_RETRY = 1.0  # s between info queries while none has arrived


class Dashboard:
    """The viser dashboard of one simulation, reached under ``prefix`` on a Zenoh session."""

    def __init__(
        self,
        session: zenoh.Session,
        prefix: str = schema.DEFAULT_PREFIX,
        host: str = "127.0.0.1",
        port: int = 8080,
        config: DashboardConfig | None = None,
        *,
        owns_session: bool = False,
        verbose: bool = False,
    ) -> None:
        self.config = config if config is not None else load_config()
        self.prefix = prefix
        self.server = viser.ViserServer(host=host, port=port, label="teleop-live", verbose=verbose)
        """The viser server (shared scene and GUI: every browser tab sees the same)."""
        self.ready = threading.Event()
        """Set once an info message has been received and the scene and panels are built."""
        label, color = connection_badge(None, False)
        self.connection_badge = self.server.gui.add_button(label, color=color, order=0)
        """Green "connected" or red "simulation stopped / not connected"."""
        label, color = violation_badge(None)
        self.violation_badge = self.server.gui.add_button(label, color=color, order=1)
        """Green "no violations" or red with the counts per side."""
        self.status = self.server.gui.add_markdown(format_status(None, False, False), order=2)
        self._lock = threading.Lock()
        self._state: dict[str, Any] | None = None
        self._state_seq = 0  # bumped per state received
        self._state_wall = -np.inf  # monotonic time of the last state
        self._pending_info: dict[str, Any] | None = None
        self._last_event: dict[str, Any] | None = None
        self.info: dict[str, Any] | None = None
        self.connected = False
        """True while state messages arrive."""
        self.history: History | None = None
        self.scene: ArmScene | None = None
        self.handle: DragHandle | None = None
        self.panel: ControlPanel | None = None
        self.gains: GainsPanel | None = None
        self.plots: PlotPanel | None = None
        self._stop = threading.Event()
        self.link = ZenohLink(
            session,
            prefix,
            on_state=self._on_state,
            on_info=self._on_info,
            on_event=self._on_event,
            owns_session=owns_session,
        )
        self._thread = threading.Thread(target=self._run, name="dashboard-refresh", daemon=True)
        self._thread.start()

    @classmethod
    def open(
        cls, zenoh_config: zenoh.Config, prefix: str = schema.DEFAULT_PREFIX, **kwargs: Any
    ) -> Dashboard:
        """Open a Zenoh session from ``zenoh_config`` (closed with the dashboard)."""
        return cls(zenoh.open(zenoh_config), prefix, owns_session=True, **kwargs)

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    # --- Zenoh side (Zenoh's threads) --------------------------------------------------
    def _on_state(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._state = msg
            self._state_seq += 1
            self._state_wall = time.monotonic()
            if self.history is not None and len(msg.get("qm", ())) == self.history.n:
                self.history.append(msg)

    def _on_info(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._pending_info = msg

    def _on_event(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._last_event = msg
        if msg.get("kind") in ("error", "violation"):
            log.warning("simulation %s: %s", msg.get("kind"), msg.get("message"))

    def send(self, command: Command | dict[str, Any]) -> None:
        """Send one command to the simulation (a command instance, or its JSON dict)."""
        self.link.send(command)

    # --- the Python face of the drag handle (same path as the GUI gizmo) ----------------
    def drag_handle(self, target_world: np.ndarray | tuple[float, float, float]) -> None:
        """Drag the master's handle to ``target_world`` (m, world frame)."""
        if self.handle is None:
            raise RuntimeError("the dashboard has no info yet: no handle to drag")
        self.handle.drag(target_world)

    def release_handle(self) -> None:
        """Release the handle (F_h from the handle returns to zero)."""
        if self.handle is not None:
            self.handle.release()

    # --- refresh thread ------------------------------------------------------------------
    def _apply_info(self, info: dict[str, Any]) -> None:
        old = self.info
        if old is None or any(old.get(k) != info.get(k) for k in _STRUCTURE):
            self._teardown()
            cfg = self.config
            # Built into locals and published together, so readers never see a half-built set.
            scene = ArmScene(self.server, info, cfg.force_scale)
            # 0 in the config: the simulation's spring, derived from the arm's inertia.
            stiffness = cfg.handle_stiffness or float(info.get("handle_stiffness") or 200.0)
            panel = ControlPanel(
                self.server,
                self.send,
                info,
                handle_stiffness=stiffness,
                on_ghosts=self._show_ghosts,
                order=10,
            )
            handle = DragHandle(
                self.server,
                self.send,
                base_offsets(info)["master"],
                cfg.handle_rate,
                stiffness=lambda: panel.stiffness.value,
                scale=0.24 * scene.reach,
            )
            gains = GainsPanel(self.server, self.send, info, order=13)
            plots = PlotPanel(self.server, int(info["n"]), cfg.plot_max_points)
            with self._lock:
                self.history = History(int(info["n"]), cfg.plot_window)
                self.scene, self.panel, self.handle = scene, panel, handle
                self.gains, self.plots = gains, plots
            self._set_camera(info)
        else:
            assert self.panel is not None and self.gains is not None and self.scene is not None
            self.panel.sync(info)
            self.gains.sync(info)
            if old.get("wall") != info.get("wall"):
                self.scene.set_wall(info.get("wall"))
        self.info = info
        self.ready.set()

    def _show_ghosts(self, visible: bool) -> None:
        if self.scene is not None:
            self.scene.set_ghosts_visible(visible)

    def _set_camera(self, info: dict[str, Any]) -> None:
        reach = self.scene.reach if self.scene is not None else REFERENCE_REACH
        position, look_at = camera_pose(base_offsets(info), reach)
        self.server.initial_camera.fov = float(np.radians(FOV_Y))
        self.server.initial_camera.position = tuple(position)
        self.server.initial_camera.look_at = tuple(look_at)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)

    def _teardown(self) -> None:
        with self._lock:
            parts = (self.handle, self.scene, self.panel, self.gains, self.plots)
            self.scene = self.handle = self.panel = self.gains = self.plots = None
        for part in parts:
            if part is not None:
                part.remove()

    def _run(self) -> None:
        cfg = self.config
        tick = 1.0 / max(cfg.scene_rate, cfg.plot_rate, cfg.handle_rate, 10.0)
        next_scene = next_plot = next_status = next_query = 0.0
        drawn_seq = -1
        need_query = True
        last_status = ""
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                with self._lock:
                    info, self._pending_info = self._pending_info, None
                    state, seq, state_wall = self._state, self._state_seq, self._state_wall
                    event = self._last_event
                connected = now - state_wall <= cfg.stale_after
                if connected and not self.connected:
                    need_query = True  # (re)connected: the sim may have restarted
                self.connected = connected
                if info is None and now >= next_query and (self.info is None or need_query):
                    info = self.link.query_info(timeout=0.5)
                    next_query = now + _INFO_RETRY
                    need_query = False
                if info is not None:
                    self._apply_info(info)
                if self.handle is not None:
                    self.handle.flush()
                if state is not None and seq != drawn_seq and now >= next_scene and self.scene:
                    if len(state.get("qm", ())) == self.scene.n:
                        self.scene.update(state)
                        assert self.handle is not None
                        self.handle.follow(self.scene.ee_world["master"])
                    drawn_seq = seq
                    next_scene = now + 1.0 / cfg.scene_rate
                if now >= next_plot and self.plots is not None and self.history is not None:
                    with self._lock:
                        rows_history = self.history
                    self.plots.update(rows_history)
                    next_plot = now + 1.0 / cfg.plot_rate
                if now >= next_status:
                    if state is not None and self.panel is not None:
                        self.panel.show_state(state)
                    text = format_status(state, connected, self.info is not None, event)
                    if text != last_status:
                        self.status.content = text
                        last_status = text
                        self._set_badge(self.connection_badge, *connection_badge(state, connected))
                        self._set_badge(self.violation_badge, *violation_badge(state))
                    next_status = now + 0.2
            except Exception:
                log.exception("dashboard refresh failed")
            self._stop.wait(tick)

    @staticmethod
    def _set_badge(badge: viser.GuiButtonHandle, label: str, color: Color) -> None:
        if badge.label != label:
            badge.label = label
        if badge.color != color:
            badge.color = color

    # --- lifetime --------------------------------------------------------------------------
    def close(self) -> None:
        """Stop refreshing, release the handle, close Zenoh (if owned) and stop viser."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        if self.handle is not None and self.handle.dragging:
            self.handle.release()
        self.link.close()
        self.server.stop()

    def __enter__(self) -> Dashboard:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def run_dashboard(
    zenoh_config: zenoh.Config,
    prefix: str = schema.DEFAULT_PREFIX,
    host: str = "127.0.0.1",
    port: int = 8080,
    stop_event: threading.Event | None = None,
    config: DashboardConfig | None = None,
) -> None:
    """Serve the dashboard until ``stop_event`` is set or Ctrl-C."""
    stop = stop_event if stop_event is not None else threading.Event()
    with Dashboard.open(zenoh_config, prefix, host=host, port=port, config=config) as dashboard:
        print(f"teleop-live dashboard at {dashboard.url}", flush=True)
        try:
            while not stop.wait(0.2):
                pass
        except KeyboardInterrupt:
            pass
