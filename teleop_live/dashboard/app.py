"""The dashboard process: a viser server that shows and commands the simulation over Zenoh.

Zenoh callbacks only store the latest messages; one refresh thread applies them to the scene
(``scene_rate``), the plots (``plot_rate``) and the status, flushes the drag handle, and notices
a silent simulation: after ``stale_after`` s without state it shows "sim stopped", and once
state arrives again (a restarted sim on the same endpoint: Zenoh reconnects on its own) it asks
for the info again and picks the sim up, with no page reload. Each task keeps its own period
(deadlines advance by whole periods), so the rates shown are the ones configured.

Layout (:mod:`layout`): the controls docked left in tabs, the scene between, the plots docked
right. Every command is sent with an id and its answer shown (:mod:`feedback`).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
import viser
import zenoh

from teleop_live.dashboard.config import DashboardConfig, load_config
from teleop_live.dashboard.feedback import CommandFeedback
from teleop_live.dashboard.gains import GainsPanel
from teleop_live.dashboard.handle import DragHandle
from teleop_live.dashboard.history import History
from teleop_live.dashboard.layout import Layout
from teleop_live.dashboard.link import ZenohLink
from teleop_live.dashboard.motion import drift_note
from teleop_live.dashboard.panels import ControlPanel
from teleop_live.dashboard.plots import PlotPanel
from teleop_live.dashboard.recording import RecordPanel
from teleop_live.dashboard.scaling import limits_in_force
from teleop_live.dashboard.scene import (
    FOV_Y,
    REFERENCE_REACH,
    VIEW_ASPECT,
    ArmScene,
    base_offsets,
    camera_pose,
    frame_points,
    light_scene,
)
from teleop_live.dashboard.status import (
    Color,
    WarningBook,
    connection_badge,
    format_status,
    violation_badge,
)
from teleop_live.wire import schema
from teleop_live.wire.commands import Command

log = logging.getLogger(__name__)

_STRUCTURE = ("n", "urdf_master", "urdf_slave", "base_offset", "joint_names")
_INFO_RETRY = 1.0  # s between info queries while none has arrived
_STATUS_PERIOD = 0.2  # s between status refreshes
#: A new arm's parts replace the old ones this long after the old ones were last updated, s.
#: viser's client applies the GUI updates it has received at the end of each batch of
#: messages (a batch per rendered frame: up to half a second in a software-rendering
#: browser), after any removal in it: an update sent just before its component is removed
#: logs "Tried to update non-existent component". So the old charts and panels stop being
#: updated first and are removed only once the browsers have applied the last updates.
SWITCH_QUIET = 1.0
#: ... and the old charts, which were updated most often, are only hidden then, and removed
#: this long after, s: a page far behind (software WebGL beside a load of 15 on 2 cores
#: applied its batches over a second apart) may still hold their last updates at the switch.
RETIRE_AFTER = 10.0


class _Every:
    """A periodic task's deadline: due every ``period`` s, never drifting, never bunching
    (after a stall the next deadline is one period from now)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.next = 0.0

    def due(self, now: float) -> bool:
        """Whether the task is due at ``now`` (then its next deadline is set)."""
        if now < self.next:
            return False
        self.next += self.period
        if self.next <= now:
            self.next = now + self.period
        return True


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
        self.layout = Layout(self.server, self.config.controls_width, self.config.plots_width)
        light_scene(self.server)
        self.ready = threading.Event()
        """Set once an info message has been received and the scene and panels are built."""
        label, color = connection_badge(None, False)
        self.connection_badge = self.server.gui.add_button(label, color=color, order=0)
        """Green "connected", red "sim stopped", orange "waiting for the sim"."""
        label, color = violation_badge(None)
        self.violation_badge = self.server.gui.add_button(label, color=color, order=1)
        """Green "no violations", red with the counts per side, orange while recovering."""
        self.status = self.server.gui.add_markdown(format_status(None, False, False), order=2)
        self._lock = threading.Lock()
        self._state: dict[str, Any] | None = None
        self._state_seq = 0  # bumped per state received
        self._state_wall = -np.inf  # monotonic time of the last state
        self._pending_info: dict[str, Any] | None = None
        self._events: list[dict[str, Any]] = []  # not yet shown
        self._last_event: dict[str, Any] | None = None
        self.warnings = WarningBook()
        """The simulation's warnings: the start-up transient summarised, the rest listed."""
        self.info: dict[str, Any] | None = None
        self.connected = False
        """True while state messages arrive."""
        self.history: History | None = None
        self.scene: ArmScene | None = None
        self.handle: DragHandle | None = None
        self.panel: ControlPanel | None = None
        self.gains: GainsPanel | None = None
        self.plots: PlotPanel | None = None
        self.record: RecordPanel | None = None
        self.scene_updates = 0
        """Scene updates sent to the browsers so far."""
        self.plot_updates = 0
        """Plot updates sent to the browsers so far."""
        self._frame_due = False  # a new arm: frame it once its first pose is drawn
        self._switch: tuple[dict[str, Any], float] | None = None  # (info, when) of a new arm
        self._retired: list[tuple[float, PlotPanel]] = []  # (when to remove, old charts)
        self.framings = 0
        """Times the camera was set to frame a new arm (every open page's and a fresh one's)."""
        self._stop = threading.Event()
        # set by a new state and by close(): the refresh loop, idle until the next state when
        # its scene is drawn up to the newest one, waits on it (no spin between states)
        self._wake = threading.Event()
        self.feedback = CommandFeedback(self.send)
        """Sends the GUI's commands with ids and shows the simulation's answers."""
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
        self._wake.set()

    def _on_info(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._pending_info = msg

    def _on_event(self, msg: dict[str, Any]) -> None:
        with self._lock:
            self._events.append(msg)
            del self._events[:-256]  # a flood of events cannot grow the list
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
    def _apply_info(self, info: dict[str, Any], now: float | None = None) -> None:
        old = self.info
        if old is not None and any(old.get(k) != info.get(k) for k in _STRUCTURE):
            # Another arm: the old parts go quiet now and are replaced SWITCH_QUIET s later.
            now = time.monotonic() if now is None else now
            when = self._switch[1] if self._switch is not None else now + SWITCH_QUIET
            self._switch = (info, when)
            return
        self._switch = None
        self._install(info)

    def _install(self, info: dict[str, Any]) -> None:
        old = self.info
        if old is None or any(old.get(k) != info.get(k) for k in _STRUCTURE):
            self._teardown()
            self._build(info)
            self._set_camera(info)
            self._frame_due = True
        else:
            assert self.panel is not None and self.gains is not None and self.scene is not None
            self.panel.sync(info)
            self.gains.sync(info)
            if self.plots is not None:
                self.plots.set_limits(limits_in_force(info))
            if self.record is not None:
                self.record.sync(info)
            if old.get("wall") != info.get("wall"):
                self.scene.set_wall(info.get("wall"))
            if old.get("scenario") != info.get("scenario"):
                self._frame_due = True  # another scenario on the same arm: framed afresh
        self.info = info
        self.ready.set()

    def _build(self, info: dict[str, Any]) -> None:
        """The scene, handle, tabs' controls and plots for one arm (info's structure)."""
        cfg, tabs = self.config, self.layout.tabs
        # Built into locals and published together, so readers never see a half-built set.
        scene = ArmScene(self.server, info, cfg.newtons_per_metre, cfg.arrow_cap)
        # 0 in the config: the simulation's spring, derived from the arm's inertia.
        stiffness = cfg.handle_stiffness or float(info.get("handle_stiffness") or 200.0)
        built: dict[str, Any] = {}

        def recording_controls() -> None:
            built["record"] = RecordPanel(
                self.server, self.feedback, self.link.query_recording, info
            )

        panel = ControlPanel(
            self.server,
            self.feedback,
            info,
            tabs,
            handle_stiffness=stiffness,
            on_ghosts=self._show_ghosts,
            run_extra=recording_controls,
        )
        handle = DragHandle(
            self.server,
            self.send,
            base_offsets(info)["master"],
            cfg.handle_rate,
            stiffness=lambda: panel.stiffness.value,
            scale=0.24 * scene.reach,
            zone_radius=cfg.grab_zone * scene.reach,
        )
        with tabs["Gains"]:
            gains = GainsPanel(self.server, self.feedback, info)
        plots = PlotPanel(
            self.server,
            int(info["n"]),
            cfg.plot_max_points,
            cfg.plot_height,
            tabs=tuple(self.layout.plots.values()),
            limits=limits_in_force(info),
        )
        with self._lock:
            self.history = History(int(info["n"]), cfg.plot_window)
            self.scene, self.panel, self.handle = scene, panel, handle
            self.gains, self.plots, self.record = gains, plots, built["record"]

    def _fit_plots(self) -> None:
        """The torque charts share the height of the tallest open page's view."""
        heights = []
        for client in list(self.server.get_clients().values()):
            try:
                heights.append(int(client.camera.image_height))
            except AssertionError:
                continue
        if heights and self.plots is not None:
            self.plots.fit_height(max(heights))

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

    def _frame(self) -> None:
        """Frame both arms as drawn now: the camera a fresh page opens with, and every open
        page's, each for its own view's aspect. Only for a new arm or scenario: a reset, or
        anything else, keeps the camera a user has orbited to."""
        scene = self.scene
        if scene is None:
            return
        points = scene.drawn_points()
        fov = float(np.radians(FOV_Y))
        position, look_at = frame_points(points, scene.offsets, VIEW_ASPECT, FOV_Y)
        initial = self.server.initial_camera
        initial.fov, initial.up = fov, (0.0, 0.0, 1.0)
        initial.position, initial.look_at = tuple(position), tuple(look_at)
        for client in list(self.server.get_clients().values()):
            try:
                camera = client.camera
                width, height = camera.image_width, camera.image_height
            except AssertionError:  # no camera reported yet: it opens with the initial one
                continue
            aspect = width / height if width > 0 and height > 0 else VIEW_ASPECT
            if self.framings:  # a switch: framed for this page's own view
                position, look_at = frame_points(points, scene.offsets, aspect, FOV_Y)
            else:  # the first arm: the camera every fresh page opens with
                position, look_at = initial.position, initial.look_at
            with client.atomic():
                camera.fov = fov
                camera.up_direction = (0.0, 0.0, 1.0)
                camera.position = position
                camera.look_at = look_at
        self.framings += 1

    def _teardown(self) -> None:
        with self._lock:
            parts = (self.handle, self.scene, self.panel, self.gains, self.plots, self.record)
            self.scene = self.handle = self.panel = self.gains = self.plots = self.record = None
        for part in parts:
            if isinstance(part, PlotPanel):
                part.hide()
                self._retired.append((time.monotonic() + RETIRE_AFTER, part))
            elif part is not None:
                part.remove()

    def _run(self) -> None:
        cfg = self.config
        scene_tick, plot_tick = _Every(1.0 / cfg.scene_rate), _Every(1.0 / cfg.plot_rate)
        status_tick, handle_tick = _Every(_STATUS_PERIOD), _Every(1.0 / cfg.handle_rate)
        next_query = 0.0
        drawn_seq = -1
        need_query = True
        last_status = ""
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                with self._lock:
                    info, self._pending_info = self._pending_info, None
                    state, seq, state_wall = self._state, self._state_seq, self._state_wall
                    events, self._events = self._events, []
                connected = now - state_wall <= cfg.stale_after
                if connected and not self.connected:
                    need_query = True  # (re)connected: the sim may have restarted
                self.connected = connected
                if info is None and now >= next_query and (self.info is None or need_query):
                    info = self.link.query_info(timeout=0.5)
                    next_query = now + _INFO_RETRY
                    need_query = info is None and connected
                if info is not None:
                    self._apply_info(info, now)
                if self._switch is not None and now >= self._switch[1]:
                    switch, self._switch = self._switch[0], None
                    self._install(switch)
                switching = self._switch is not None
                while self._retired and self._retired[0][0] <= now:
                    self._retired.pop(0)[1].remove()
                self._handle_events(events)
                if self.handle is not None and handle_tick.due(now):
                    self.handle.flush()
                if (
                    state is not None
                    and seq != drawn_seq
                    and self.scene
                    and not switching
                    and scene_tick.due(now)
                ):
                    if len(state.get("qm", ())) == self.scene.n:
                        self.scene.update(state)
                        assert self.handle is not None
                        self.handle.follow(self.scene.ee_world["master"])
                        self.scene_updates += 1
                        if self._frame_due:
                            self._frame_due = False
                            self._frame()
                    drawn_seq = seq
                if (
                    self.plots is not None
                    and self.history is not None
                    and not switching
                    and plot_tick.due(now)
                ):
                    with self._lock:
                        history = self.history
                    if connected and self.plots.update(history):
                        self.plot_updates += 1
                if status_tick.due(now):
                    if not switching:
                        self._fit_plots()
                    last_status = self._show_status(
                        state, connected, now - state_wall, last_status, switching
                    )
            except Exception:
                log.exception("dashboard refresh failed")
            wake = min(plot_tick.next, status_tick.next, handle_tick.next)
            if self._state_seq != drawn_seq:  # a state to draw: at the scene's next tick
                wake = min(wake, scene_tick.next)
            self._wake.wait(min(0.05, max(0.0, wake - time.monotonic())))
            self._wake.clear()

    def _handle_events(self, events: list[dict[str, Any]]) -> None:
        with self._lock:
            state = self._state
        sim_t = float(state["t"]) if state is not None and "t" in state else None
        now = time.monotonic()
        for event in events:
            self.feedback.on_event(event)
            if self.warnings.add(event, sim_t, now):
                continue
            if event.get("kind") == "recording" and self.record is not None:
                self.record.on_event(event)
            if event.get("kind") != "info":
                self._last_event = event

    def _show_status(
        self,
        state: dict[str, Any] | None,
        connected: bool,
        silent: float,
        last: str,
        switching: bool = False,
    ) -> str:
        if state is not None and self.panel is not None and not switching:
            self.panel.show_state(state)
        if state is not None and self.record is not None and not switching:
            self.record.show_state(state)
        silent_for = silent if np.isfinite(silent) else None
        notes = []
        with self._lock:
            history = self.history
            rows = history.window_rows() if history is not None else None
            arm_note = self.scene.locked_note if self.scene is not None else None
        if connected and history is not None and rows is not None:
            note = drift_note(rows, history.columns, history.n)
            if note is not None:
                notes.append(note)
        if state is not None and "t" in state:
            self.warnings.restarted(float(state["t"]))
        text = format_status(
            state,
            connected,
            self.info is not None,
            self._last_event,
            silent_for,
            notes,
            self.warnings.lines(time.monotonic()),
            arm_note,
        )
        if text != last:  # the badges first: whoever sees the new text sees them with it
            self._set_badge(self.connection_badge, *connection_badge(state, connected))
            self._set_badge(self.violation_badge, *violation_badge(state))
            self.status.content = text
        return text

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
        self._wake.set()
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
