"""The drag handle at the master's end effector: a gizmo whose pose becomes handle commands.

While dragged, the gizmo's world position minus the master's base offset is sent as a
:class:`~teleop_live.commands.Handle` command (``active``, ``target`` [x, y, z] in the master
base frame) at most ``rate`` times a second; on release ``active=False`` is sent and the gizmo
snaps back to the end effector. The GUI callback and the Python methods :meth:`drag` /
:meth:`release` go through the same :meth:`_on_phase`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import viser

from teleop_live import commands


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

    @property
    def dragging(self) -> bool:
        """True between the start and the end of a drag."""
        return self._dragging

    async def _on_gizmo(self, event: viser.TransformControlsEvent) -> None:
        # async (awaited on viser's event loop, nothing awaited inside): phases keep their
        # order, so an "update" cannot overtake the "end" and leave the handle active.
        self._on_phase(event.phase, np.asarray(event.target.position, dtype=float))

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
        """Keep the gizmo on the end effector while it is not dragged."""
        if not self._dragging:
            self.gizmo.position = np.asarray(ee_world, dtype=float)

    def remove(self) -> None:
        """Release (if dragged) and remove the gizmo."""
        self.release()
        self.gizmo.remove()
