"""The drag handle at the master's end effector: a gizmo whose pose becomes handle commands,
inside a grab zone that forgives a press that misses it.

While dragged, the gizmo's world position minus the master's base offset is sent as a
:class:`~teleop_live.wire.commands.Handle` command (``active``, ``target`` [x, y, z] in the master
base frame) at most ``rate`` times a second; on release ``active=False`` is sent and the gizmo
snaps back to the end effector. The GUI callback and the Python methods :meth:`drag` /
:meth:`release` go through the same :meth:`_on_phase`.

**The grab zone.** The gizmo's parts are thin (an arrow is picked within 13 mm of its axis on
the sandbox) and follow an arm that the demo moves at up to 1 m/s, while a browser without a
GPU shows a frame every 50-170 ms: a person pressing on the gizmo they see often presses where
it was, and a miss orbits the camera. So a faint sphere (``zone``) surrounds the gizmo and
takes any press inside its outline that no gizmo part takes. It is drawn back faces only:
three.js picks a back-face-only mesh at its far side, behind the gizmo, so a press on a gizmo
part still goes to the gizmo (its axis and plane drags as before) and only the rest of the
sphere's disc starts a zone drag. The sphere moves slowly: its centre follows the end effector
through a low-pass filter (``ZONE_TAU``) and its radius grows (up to ``ZONE_GROWTH`` times)
to cover where the end effector has been over the last ``ZONE_MEMORY`` s, so a moving arm's
gizmo stays inside a sphere that hardly moves under the pointer. While a zone drag lasts the
sphere stands still (viser locks the camera) and the handle's target moves with the pointer
in the plane facing the camera through the end effector as it was at the press; the gizmo is
drawn at the target.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np
import viser
import viser.transforms as tf

from teleop_live.wire import commands

ZONE_TAU = 0.4
"""Time constant of the grab zone's centre following the end effector, s."""
ZONE_MEMORY = 1.5
"""The grab zone covers where the end effector was over this long, s."""
ZONE_GROWTH = 2.0
"""The grab zone's largest radius, as a multiple of its configured one."""
ZONE_COLOR = (47, 111, 214)
ZONE_OPACITY = 0.12


class DragHandle:
    """The transform gizmo and its rate-limited command stream."""

    def __init__(
        self,
        server: viser.ViserServer,
        send: Callable[[commands.Command], None],
        base_master: np.ndarray,
        rate: float,
        stiffness: Callable[[], float],
        scale: float = 0.18,
        zone_radius: float = 0.0,
    ) -> None:
        self._send = send
        self._base = np.asarray(base_master, dtype=float).reshape(3)  # T_world_base (3,)
        self._period = 1.0 / rate
        self._stiffness = stiffness
        self._lock = threading.Lock()
        self._dragging = False
        self._last_sent = -np.inf
        self._pending: np.ndarray | None = None  # a target not sent yet (rate limit)
        self.gizmo = server.scene.add_transform_controls(
            "/handle",
            scale=scale,
            disable_rotations=True,
            depth_test=False,
            position=self._base,
        )
        self.gizmo.on_update(self._on_gizmo)
        self.zone_radius = float(zone_radius)
        """The grab zone's radius when the arm is still, m (0: no zone)."""
        self.zone: viser.IcosphereHandle | None = None
        self._zone_centre = self._base.copy()
        self._zone_seen: deque[tuple[float, np.ndarray]] = deque()  # (time, end effector)
        self._zone_time = -np.inf
        self._zone_scale = 1.0
        # (end effector at the press, depth scale, point pressed) while a zone drag lasts
        self._zone_grab: tuple[np.ndarray, float, np.ndarray] | None = None
        self.zone_drags = 0
        """Drags started on the zone (not on a gizmo part) so far."""
        self.gizmo_drags = 0
        """Drags started on a gizmo part so far."""
        if self.zone_radius > 0:
            zone = server.scene.add_icosphere(
                "/handle_zone",
                radius=self.zone_radius,
                color=ZONE_COLOR,
                subdivisions=2,
                opacity=ZONE_OPACITY,
                side="back",
                cast_shadow=False,
                receive_shadow=False,
                position=self._base,
            )
            zone.on_drag(self._on_zone)
            self.zone = zone

    @property
    def dragging(self) -> bool:
        """True between the start and the end of a drag."""
        return self._dragging

    async def _on_gizmo(self, event: viser.TransformControlsEvent) -> None:
        # async (awaited on viser's event loop, nothing awaited inside): phases keep their
        # order, so an "update" cannot overtake the "end" and leave the handle active.
        if event.phase == "start":
            self.gizmo_drags += 1
        self._on_phase(event.phase, np.asarray(event.target.position, dtype=float))

    async def _on_zone(self, event: viser.SceneNodeDragEvent[viser.IcosphereHandle]) -> None:
        # The pointer moves on a plane facing the camera through the point pressed (on the
        # sphere's far side); scaled to the end effector's depth, so the target moves as the
        # pointer does on screen.
        start = np.asarray(event.start_position, dtype=float)
        end = np.asarray(event.end_position, dtype=float)
        if event.phase == "start":
            camera = event.client.camera
            eye = np.asarray(camera.position, dtype=float)
            forward = tf.SO3(np.asarray(camera.wxyz, dtype=float)).as_matrix()[:, 2]
            origin = np.asarray(self.gizmo.position, dtype=float)
            depth = float(forward @ (start - eye))
            scale = float(forward @ (origin - eye)) / depth if depth > 1e-9 else 1.0
            self._zone_grab = (origin, scale, start)
            self.zone_drags += 1
        grab = self._zone_grab
        if grab is None:
            return
        origin, scale, first = grab
        if event.phase == "end":
            self._zone_grab = None
            self._on_phase("end", origin)
            return
        target = origin + scale * (end - first)
        self.gizmo.position = target
        self._on_phase("start" if event.phase == "start" else "update", target)

    def drag(self, target_world: np.ndarray | tuple[float, float, float]) -> None:
        """Move the handle to ``target_world`` (m, world frame) as a browser drag would."""
        target = np.asarray(target_world, dtype=float).reshape(3)
        self.gizmo.position = target
        self._on_phase("start" if not self._dragging else "update", target)

    def release(self) -> None:
        """End a drag as a browser release would."""
        self._on_phase("end", np.asarray(self.gizmo.position, dtype=float))

    def _on_phase(self, phase: str, position_world: np.ndarray) -> None:
        with self._lock:
            if phase == "end":
                was_dragging = self._dragging
                self._dragging = False
                self._pending = None
                if was_dragging:
                    self._send(commands.Handle(active=False))
                return
            self._dragging = True
            target = position_world - self._base  # master base frame, (3,)
            now = time.monotonic()
            if phase == "start" or now - self._last_sent >= self._period:
                self._send_target(target, now)
            else:
                self._pending = target

    def _send_target(self, target: np.ndarray, now: float) -> None:
        self._pending = None
        self._last_sent = now
        self._send(
            commands.Handle(
                active=True,
                target=tuple(float(x) for x in target),
                stiffness=float(self._stiffness()),
            )
        )

    def flush(self) -> None:
        """Send a target held back by the rate limit once its slot has come."""
        with self._lock:
            now = time.monotonic()
            if (
                self._dragging
                and self._pending is not None
                and now - self._last_sent >= self._period
            ):
                self._send_target(self._pending, now)

    def follow(self, ee_world: np.ndarray) -> None:
        """Keep the gizmo on the end effector while it is not dragged (and the grab zone
        around where it has been)."""
        if self._dragging:
            return
        ee = np.asarray(ee_world, dtype=float).reshape(3)
        self.gizmo.position = ee
        if self.zone is not None:
            self._follow_zone(ee, time.monotonic())

    def _follow_zone(self, ee: np.ndarray, now: float) -> None:
        assert self.zone is not None
        dt = now - self._zone_time
        self._zone_time = now
        if not np.isfinite(dt) or dt > 2 * ZONE_MEMORY:
            self._zone_centre = ee.copy()  # first update, or after a long silence
            self._zone_seen.clear()
        else:
            self._zone_centre += (1.0 - np.exp(-dt / ZONE_TAU)) * (ee - self._zone_centre)
        self._zone_seen.append((now, ee))
        while self._zone_seen and self._zone_seen[0][0] < now - ZONE_MEMORY:
            self._zone_seen.popleft()
        seen = np.array([p for _, p in self._zone_seen])  # (k, 3)
        spread = float(np.sqrt(np.max(np.sum((seen - self._zone_centre) ** 2, axis=1))))
        # The end effector's recent path inside, with the still radius as margin.
        scale = min(ZONE_GROWTH, max(1.0, (spread + 0.5 * self.zone_radius) / self.zone_radius))
        self.zone.position = self._zone_centre
        if abs(scale - self._zone_scale) > 0.02:
            self.zone.scale = self._zone_scale = scale

    def remove(self) -> None:
        """Release (if dragged) and remove the gizmo."""
        self.release()
        self.gizmo.remove()
        if self.zone is not None:
            self.zone.remove()
