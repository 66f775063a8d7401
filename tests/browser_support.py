"""Driving the dashboard's drag handle in headless Chromium with real pointer events.

The master's handle is viser's transform-controls gizmo (``server.scene.add_transform_controls``
in ``teleop_live/dashboard/handle.py``), which the viser client draws with drei's
``PivotControls``. This module finds it on screen and drags it with Playwright's
``page.mouse`` (move, down, moves, up), the way a person would, so everything between the
browser and the simulation is exercised: three.js raycasting, drei's drag maths, viser's
TransformControls messages, :class:`~teleop_live.dashboard.handle.DragHandle` and Zenoh.

How a point is found (:class:`CameraView`)
    viser keeps, per connected browser, the camera the browser reports
    (``client.camera``: ``position`` and ``wxyz`` of ``T_world_camera`` in the OpenCV
    convention -- +z looks forward, +y points down the image --, the vertical ``fov`` in
    radians). With the canvas's bounding box in the page (CSS pixels, the units of
    ``page.mouse``), a world point ``p`` projects to::

        p_cam = R^T (p - t)
        x = left + width  * (1 + (p_cam.x / p_cam.z) / (tan(fov/2) * width/height)) / 2
        y = top  + height * (1 + (p_cam.y / p_cam.z) /  tan(fov/2)) / 2

    and a page pixel back-projects to a ray (:meth:`CameraView.ray`), which is how drei
    itself turns the pointer into a drag offset.

What can be grabbed (:class:`GizmoGeometry`; drei's ``PivotControls`` with ``fixed=False``, so
every size is in metres, proportional to ``scale``; the dashboard uses ``scale=0.18``, rotations
off and viser always turns scaling off)
    * three **arrows** along the gizmo's +x, +y, +z (positive half-axes only). What is
      raycast is an invisible cylinder of radius ``1.4 * scale / 20`` (12.6 mm) from the origin
      to ``scale`` (180 mm) along the axis; the visible line ends at ``0.8 * scale`` and a cone
      of radius ``scale / 20`` fills the rest. Dragging one moves the gizmo along that axis by
      the closest approach of the pointer's ray to the axis line.
    * three **plane sliders**, squares of side ``0.225 * scale`` (40.5 mm) in the xy, zx and
      yz planes through the origin, centred at ``1.7 * scale / 7`` (43.7 mm) along both of
      their in-plane axes. Dragging one moves the gizmo by the pointer ray's intersection with
      that plane minus the point first clicked. :meth:`GizmoDrag.offset_at` redoes drei's
      maths from the pressed point: exact for a slider; for an arrow the press lands on the
      cylinder's surface (12.6 mm off its axis, which matters when the axis is foreshortened:
      2.5 mm of 145 mm in the test), modelled here as a circular cylinder where three.js has
      an octagonal one (0.2 mm there).
    * ``depth_test=False`` only changes drawing (the gizmo shows through the arm). Picking is
      by raycast against objects that have pointer handlers, and the arm meshes have none, so
      only the gizmo's own parts (and HTML laid over the canvas: the GUI panel, labels,
      toasts) can be in the way. :func:`grab_point` checks both: the first part hit by the ray
      through the chosen pixel (and a few pixels around it) is the wanted one, and the element
      at that pixel is the canvas.
    * Hovered, a part turns yellow (``#ffff40``): :func:`hover_color` reads it back, a
      check of the projection that needs nothing from the server. drei clears a hover only on
      a pointer move, so a gizmo that jumps back on release stays yellow until the pointer
      moves.
    * The gizmo's axes are the world's (the dashboard never rotates it). From the dashboard's
      initial camera the zx slider (the planar arm's plane) and the three arrows are clear;
      the xy and yz sliders are seen nearly edge-on or overlap an arrow, and
      :func:`grab_point` refuses them.

    These sizes are drei's source (``src/web/pivotControls``: ``AxisArrow``, ``PlaneSlider``);
    viser 1.1.1 ships drei 10 inside a compressed bundle, so they are checked here by use: the
    hover highlight appears where projected, and a slider drag commands the displacement
    asked for to 1e-7 m.

Typical use::

    cam = dash.server.initial_camera
    view = camera_view(page, wait_client(dash.server), position=cam.position, look_at=cam.look_at)
    origin = wait_gizmo_still(dash)              # world frame, m
    drag = drag_gizmo(page, view, origin, "zx", metres=(0.10, 0.0, 0.05), steps=10, hold_s=0.3)
    ...                                          # the button is still down: F_h is applied
    drag.release()                               # mouse up: F_h returns to zero

The gizmo follows the end effector whenever it is not dragged, so ``origin`` must be read just
before grabbing it and the arm must be still then (a moving arm moves the target under the
pointer): pause a live simulation, grab, resume (:func:`wait_gizmo_still`). The camera must
not move during a drag (:func:`camera_view` waits for it to settle; nothing here orbits it).

Timing: the browser sends drag updates at most every 50 ms and the dashboard at most
``[handle] rate`` a second, holding back a faster one until its slot; a release drops a target
still held back. Rest (``hold_s``) before releasing when the last target matters.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser
import viser.transforms as tf

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 1280, "height": 800}
#: Timeout of each screenshot, ms. A software-rendering page on a loaded machine can stall for
#: half a minute (seen here with the load at 7 per core); Playwright's default is 30 s.
SCREENSHOT_TIMEOUT_MS = 90_000

#: drei's colours: the x, y, z arrows (and the yz, zx, xy sliders), and any hovered part.
AXIS_COLORS = {"x": (0xFF, 0x20, 0x60), "y": (0x20, 0xDF, 0x80), "z": (0x20, 0x80, 0xFF)}
HOVERED_COLOR = (0xFF, 0xFF, 0x40)

_AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
}
#: Plane sliders by name: (first, second) in-plane axis as drei orders them.
PLANES = {"xy": ("x", "y"), "zx": ("z", "x"), "yz": ("y", "z")}
_PLANE_ALIASES = {"yx": "xy", "xz": "zx", "zy": "yz"}
#: The colour of each slider is that of the axis normal to it.
_PLANE_NORMAL = {"xy": "z", "zx": "y", "yz": "x"}


# --- the browser ---------------------------------------------------------------------------


def launch_chromium(playwright: Any) -> Any:
    """Debian's chromium, headless, through Playwright (``playwright install`` is not needed)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def open_dashboard(browser: Any, url: str, viewport: dict[str, int] | None = None) -> Any:
    """A new page on the dashboard with the 3D canvas up and the software-WebGL toast closed."""
    page = browser.new_page(viewport=viewport or VIEWPORT)
    page.goto(url, timeout=60_000)
    page.wait_for_selector("canvas", timeout=60_000)
    dismiss_toasts(page)
    return page


def dismiss_toasts(page: Any, timeout: float = 3.0) -> None:
    """Close viser's notifications (the software-WebGL warning) that show within ``timeout``.

    Clicked from JavaScript: on a loaded machine Playwright's actionability checks on the
    animated toast can stall for its whole timeout."""
    deadline = time.monotonic() + timeout
    selector = "button.mantine-Notification-closeButton"
    while time.monotonic() < deadline:
        closed = page.evaluate(
            f"(() => {{ const b = document.querySelectorAll('{selector}');"
            " b.forEach((x) => x.click()); return b.length; })()"
        )
        if closed:
            return
        page.wait_for_timeout(100)


def wait_client(
    server: viser.ViserServer, exclude: Sequence[int] = (), timeout: float = 30.0
) -> viser.ClientHandle:
    """The browser connected to ``server`` (not in ``exclude``) once it has reported a camera."""
    deadline = time.monotonic() + timeout
    while True:
        for cid, client in server.get_clients().items():
            if cid in exclude:
                continue
            try:
                client.camera.update_timestamp  # noqa: B018 (raises until a camera arrived)
            except AssertionError:
                continue
            return client
        if time.monotonic() > deadline:
            raise AssertionError(f"no browser with a camera connected within {timeout} s")
        time.sleep(0.05)


# --- projection -----------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraView:
    """One browser's camera and canvas: world points to page pixels and back.

    ``rotation`` and ``position`` are ``T_world_camera`` (OpenCV: +z forward, +y down);
    ``rect`` is the canvas's ``(left, top, width, height)`` in CSS pixels of the page.
    """

    position: np.ndarray
    rotation: np.ndarray
    fov: float
    rect: tuple[float, float, float, float]

    @property
    def _focal(self) -> tuple[float, float]:
        """Focal lengths in CSS pixels (fx, fy): square pixels, fov is vertical."""
        fy = 0.5 * self.rect[3] / np.tan(0.5 * self.fov)
        return fy, fy

    def project(self, world: Sequence[float] | np.ndarray) -> np.ndarray:
        """Page pixel ``(x, y)`` of a world point (m); raises if it is behind the camera."""
        p_cam = self.rotation.T @ (np.asarray(world, dtype=float).reshape(3) - self.position)
        if p_cam[2] <= 1e-6:
            raise ValueError(f"{world} is behind the camera")
        fx, fy = self._focal
        left, top, width, height = self.rect
        return np.array(
            [
                left + 0.5 * width + fx * p_cam[0] / p_cam[2],
                top + 0.5 * height + fy * p_cam[1] / p_cam[2],
            ]
        )

    def ray(self, pixel: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The world ray ``(origin, unit direction)`` through a page pixel."""
        fx, fy = self._focal
        left, top, width, height = self.rect
        x, y = float(pixel[0]), float(pixel[1])
        d_cam = np.array([(x - left - 0.5 * width) / fx, (y - top - 0.5 * height) / fy, 1.0])
        d = self.rotation @ d_cam
        return self.position.copy(), d / np.linalg.norm(d)

    def metres_per_pixel(self, world: Sequence[float] | np.ndarray) -> float:
        """Size of one pixel at the depth of ``world`` (m), for choosing tolerances."""
        p_cam = self.rotation.T @ (np.asarray(world, dtype=float).reshape(3) - self.position)
        return float(p_cam[2] / self._focal[1])

    def contains(self, pixel: Sequence[float] | np.ndarray, margin: float = 2.0) -> bool:
        """Whether a pixel is inside the canvas (by ``margin`` pixels)."""
        left, top, width, height = self.rect
        return (
            left + margin <= pixel[0] <= left + width - margin
            and top + margin <= pixel[1] <= top + height - margin
        )


#: The three.js canvas (three.js marks its own with ``data-engine``); the page's other
#: canvases are the charts' and viser's 2D overlay.
SCENE_CANVAS = "canvas[data-engine]"


def canvas_rect(page: Any) -> tuple[float, float, float, float]:
    """The 3D canvas's bounding box in the page, CSS pixels."""
    box = page.evaluate(
        f"(() => {{ const c = document.querySelector('{SCENE_CANVAS}')"
        " || document.querySelector('canvas'); const r = c.getBoundingClientRect();"
        " return [r.left, r.top, r.width, r.height]; })()"
    )
    return (float(box[0]), float(box[1]), float(box[2]), float(box[3]))


def camera_view(
    page: Any,
    client: viser.ClientHandle,
    *,
    position: Sequence[float] | None = None,
    look_at: Sequence[float] | None = None,
    atol: float = 1e-4,
    settle_s: float = 0.3,
    timeout: float = 60.0,
) -> CameraView:
    """The camera ``client`` reports, once it is at rest (and, if given, at ``position``
    looking at ``look_at``), with the canvas box read at the same time.

    The browser reports its camera whenever it changes (throttled). An unchanged reading over
    ``settle_s`` means it is at rest, but not that it is where it will stay: a new page shows
    viser's default view for a second or more before the server's ``initial_camera`` arrives.
    So pass the pose you expect (the dashboard's ``server.initial_camera``, or what
    :func:`set_camera` set). The projection always uses what the browser reported.
    """

    def read() -> CameraView:
        cam = client.camera
        return CameraView(
            position=np.array(cam.position, dtype=float),
            rotation=tf.SO3(np.array(cam.wxyz, dtype=float)).as_matrix(),
            fov=float(cam.fov),
            rect=canvas_rect(page),
        )

    def expected(view: CameraView) -> bool:
        if position is not None and not np.allclose(view.position, position, atol=atol):
            return False
        if look_at is not None and not np.allclose(client.camera.look_at, look_at, atol=atol):
            return False
        return True

    deadline = time.monotonic() + timeout
    last = read()
    while True:
        time.sleep(settle_s)
        now = read()
        same = (
            np.allclose(now.position, last.position, atol=1e-6)
            and np.allclose(now.rotation, last.rotation, atol=1e-6)
            and abs(now.fov - last.fov) < 1e-9
            and now.rect == last.rect
        )
        if same and expected(now):
            return now
        if time.monotonic() > deadline:
            raise AssertionError(
                f"the browser's camera did not settle within {timeout} s"
                f" (at {now.position}, wanted {position} looking at {look_at})"
            )
        last = now


def read_view(page: Any, client: viser.ClientHandle) -> CameraView:
    """The camera ``client`` reports now and the canvas's box."""
    cam = client.camera
    return CameraView(
        position=np.array(cam.position, dtype=float),
        rotation=tf.SO3(np.array(cam.wxyz, dtype=float)).as_matrix(),
        fov=float(cam.fov),
        rect=canvas_rect(page),
    )


def settled_view(
    page: Any, client: viser.ClientHandle, settle_s: float = 0.3, timeout: float = 30.0
) -> CameraView:
    """The camera ``client`` reports once it and the canvas have kept still for ``settle_s``
    (wherever it is: :func:`camera_view` also waits for a pose)."""
    deadline = time.monotonic() + timeout
    last = read_view(page, client)
    while True:
        time.sleep(settle_s)
        now = read_view(page, client)
        if np.allclose(now.position, last.position, atol=1e-6) and now.rect == last.rect:
            return now
        if time.monotonic() > deadline:
            raise AssertionError(f"the browser's camera did not settle within {timeout} s")
        last = now


def set_camera(
    client: viser.ClientHandle,
    position: Sequence[float],
    look_at: Sequence[float],
    up: Sequence[float] = (0.0, 0.0, 1.0),
) -> None:
    """Put a browser's camera at a known pose (then call :func:`camera_view` to read it back)."""
    client.camera.up_direction = np.asarray(up, dtype=float)
    client.camera.position = np.asarray(position, dtype=float)
    client.camera.look_at = np.asarray(look_at, dtype=float)


# --- the gizmo ------------------------------------------------------------------------------


@dataclass(frozen=True)
class GizmoGeometry:
    """Sizes of drei's PivotControls (``fixed=False``) at ``scale``, m; see the module doc."""

    scale: float = 0.18

    @property
    def arrow_length(self) -> float:
        """Length of an arrow's pickable cylinder (and of the arrow), from the origin."""
        return self.scale

    @property
    def arrow_radius(self) -> float:
        """Radius of an arrow's pickable cylinder (an octagonal prism in three.js)."""
        return 1.4 * self.scale / 20.0

    @property
    def square_side(self) -> float:
        """Side of a plane slider's square."""
        return 0.225 * self.scale

    @property
    def square_center(self) -> float:
        """Distance of a square's centre from the origin along each of its in-plane axes."""
        return 1.7 * self.scale / 7.0


def _canonical(part: str) -> str:
    part = _PLANE_ALIASES.get(part, part)
    if part not in _AXES and part not in PLANES:
        raise ValueError(f"unknown gizmo part {part!r}: one of x, y, z, xy, zx, yz")
    return part


def _ray_hits(
    ray: tuple[np.ndarray, np.ndarray], origin: np.ndarray, geometry: GizmoGeometry
) -> list[tuple[float, str]]:
    """Every gizmo part the ray hits, nearest first, as ``(distance along the ray, part)``.

    An arrow's pickable cylinder is an octagonal prism in three.js, a circular one here: the
    two differ by at most 8 % of its radius (1 mm at scale 0.18)."""
    p, d = ray
    hits: list[tuple[float, str]] = []
    w = p - origin
    r, length = geometry.arrow_radius, geometry.arrow_length
    for name, a in _AXES.items():
        # Finite cylinder |(x - origin) x a| = r, 0 <= (x - origin).a <= length.
        w_perp = w - (w @ a) * a
        d_perp = d - (d @ a) * a
        qa, qb, qc = d_perp @ d_perp, 2.0 * (w_perp @ d_perp), w_perp @ w_perp - r * r
        ts: list[float] = []
        if qa > 1e-12:
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                ts += [(-qb - np.sqrt(disc)) / (2.0 * qa), (-qb + np.sqrt(disc)) / (2.0 * qa)]
        for t in sorted(ts):
            s = (w + t * d) @ a
            if t > 0.0 and 0.0 <= s <= length:
                hits.append((float(t), name))
                break
    c, half = geometry.square_center, 0.5 * geometry.square_side
    for name, (a1, a2) in PLANES.items():
        e1, e2 = _AXES[a1], _AXES[a2]
        n = np.cross(e1, e2)
        if abs(d @ n) < 1e-12:
            continue
        t = -(w @ n) / (d @ n)
        if t <= 0.0:
            continue
        x = w + t * d
        if abs(x @ e1 - c) <= half and abs(x @ e2 - c) <= half:
            hits.append((float(t), name))
    return sorted(hits)


def _candidates(part: str, origin: np.ndarray, geometry: GizmoGeometry) -> Iterator[np.ndarray]:
    """Points on ``part`` to try grabbing, best first (world frame)."""
    if part in _AXES:
        for frac in (0.6, 0.5, 0.7, 0.4, 0.8, 0.3, 0.9):
            yield origin + frac * geometry.arrow_length * _AXES[part]
        return
    e1, e2 = (_AXES[a] for a in PLANES[part])
    c, q = geometry.square_center, 0.3 * geometry.square_side
    for u, v in ((0, 0), (q, 0), (0, q), (-q, 0), (0, -q), (q, q), (-q, -q), (q, -q), (-q, q)):
        yield origin + (c + u) * e1 + (c + v) * e2


def grab_point(
    view: CameraView,
    origin: Sequence[float] | np.ndarray,
    part: str,
    geometry: GizmoGeometry | None = None,
    page: Any | None = None,
    clearance_px: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A point of ``part`` (``"x"``, ``"y"``, ``"z"`` arrow or ``"xy"``, ``"zx"``, ``"yz"``
    slider) to press on: ``(world point, page pixel)``.

    The pixel is inside the canvas, the ray through it and through every pixel
    ``clearance_px`` around it hits ``part`` before any other part of the gizmo, and (given
    ``page``) the element there is the canvas, not an overlay. Raises if no such point exists
    (the part is edge-on, off screen, or covered).
    """
    geometry = geometry or GizmoGeometry()
    part = _canonical(part)
    origin = np.asarray(origin, dtype=float).reshape(3)
    ring = [(0.0, 0.0)] + [
        (clearance_px * np.cos(a), clearance_px * np.sin(a))
        for a in np.linspace(0, 2 * np.pi, 8, False)
    ]
    tried = []
    for world in _candidates(part, origin, geometry):
        try:
            pixel = view.project(world)
        except ValueError:
            continue
        tried.append(tuple(np.round(pixel, 1)))
        if not view.contains(pixel, margin=clearance_px + 1):
            continue
        ok = True
        for dx, dy in ring:
            hits = _ray_hits(view.ray(pixel + (dx, dy)), origin, geometry)
            if not hits or hits[0][1] != part:
                ok = False
                break
        if ok and page is not None and not canvas_at(page, pixel):
            ok = False
        if ok:
            return world, pixel
    raise AssertionError(f"no clear pixel on gizmo part {part!r} (tried {tried})")


def canvas_at(page: Any, pixel: Sequence[float] | np.ndarray) -> bool:
    """Whether the element at a page pixel is a canvas (not an overlay: a panel, a label)."""
    return bool(
        page.evaluate(
            "([x, y]) => { const e = document.elementFromPoint(x, y);"
            " return e !== null && e.tagName === 'CANVAS'; }",
            [float(pixel[0]), float(pixel[1])],
        )
    )


def pixel_color(page: Any, pixel: Sequence[float], radius: int = 1) -> tuple[int, int, int]:
    """The median colour of the ``(2 radius + 1)^2`` page pixels around ``pixel`` (a screenshot)."""
    import io

    from PIL import Image

    x, y = round(float(pixel[0])), round(float(pixel[1]))
    clip = {"x": x - radius, "y": y - radius, "width": 2 * radius + 1, "height": 2 * radius + 1}
    png = page.screenshot(clip=clip, timeout=SCREENSHOT_TIMEOUT_MS)
    arr = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
    med = np.median(arr, axis=0)
    return (int(med[0]), int(med[1]), int(med[2]))


def color_distance(a: Sequence[int], b: Sequence[int]) -> float:
    """Euclidean distance between two RGB colours (0..441)."""
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)))


def part_color(part: str) -> tuple[int, int, int]:
    """drei's colour of a gizmo part when not hovered."""
    part = _canonical(part)
    return AXIS_COLORS[part if part in _AXES else _PLANE_NORMAL[part]]


def hover_color(page: Any, pixel: Sequence[float], settle_s: float = 0.3) -> tuple[int, int, int]:
    """Move the pointer (button up) onto ``pixel`` and return the colour drawn there after
    ``settle_s``: :data:`HOVERED_COLOR` if it is on a gizmo part."""
    page.mouse.move(float(pixel[0]), float(pixel[1]), steps=3)
    page.wait_for_timeout(int(settle_s * 1000))
    return pixel_color(page, pixel)


# --- dragging -------------------------------------------------------------------------------


class GizmoDrag:
    """A drag in progress (the left button is down on the gizmo); made by :func:`drag_gizmo`.

    ``offset`` is the gizmo's displacement (world frame, m) that drei computes for the current
    pointer position, i.e. where the handle now is relative to where it was grabbed; the
    dashboard commands ``target = origin + offset - base_offset["master"]``.
    """

    def __init__(
        self,
        page: Any,
        view: CameraView,
        origin: np.ndarray,
        part: str,
        grab_world: np.ndarray,
        grab_pixel: np.ndarray,
        step_s: float,
        geometry: GizmoGeometry | None = None,
    ) -> None:
        self.page = page
        self.view = view
        self.origin = origin
        self.part = part
        self.grab_world = grab_world
        self.grab_pixel = grab_pixel
        # Where the press lands, as drei records it (its drag maths start from this point): on
        # a slider's plane, or on the surface of an arrow's cylinder.
        ray = view.ray(grab_pixel)
        hits = _ray_hits(ray, origin, geometry or GizmoGeometry())
        t = next((t for t, name in hits if name == part), None)
        self.click_world = grab_world.copy() if t is None else ray[0] + t * ray[1]
        self.pixel = grab_pixel.copy()
        self.step_s = step_s
        self.released = False

    # what drei does with a pointer position
    def offset_at(self, pixel: Sequence[float] | np.ndarray) -> np.ndarray:
        """The gizmo displacement drei computes with the pointer at ``pixel`` (world, m)."""
        p, d = self.view.ray(pixel)
        if self.part in _AXES:
            a = _AXES[self.part]
            # Closest approach of the ray to the line click + s a (drei's calculateOffset).
            w = p - self.click_world
            b, dd, e = a @ d, a @ w, d @ w
            denom = 1.0 - b * b
            if denom < 1e-12:
                return np.zeros(3)
            s = (dd - b * e) / denom
            return s * a
        e1, e2 = (_AXES[x] for x in PLANES[self.part])
        n = np.cross(e1, e2)
        t = ((self.origin - p) @ n) / (d @ n)
        return p + t * d - self.click_world

    @property
    def offset(self) -> np.ndarray:
        """The displacement for the pointer's current position (world, m)."""
        return self.offset_at(self.pixel)

    def constrain(self, metres: Sequence[float] | float) -> np.ndarray:
        """The part of a wanted displacement this part can make: the in-plane part for a
        slider, the component along the axis for an arrow (a number is along the arrow)."""
        if np.ndim(metres) == 0:
            if self.part not in _AXES:
                raise ValueError("a slider takes a 3-vector displacement")
            return float(metres) * _AXES[self.part]
        disp = np.asarray(metres, dtype=float).reshape(3)
        if self.part in _AXES:
            a = _AXES[self.part]
            return (disp @ a) * a
        n = np.cross(*(_AXES[x] for x in PLANES[self.part]))
        return disp - (disp @ n) * n

    # moving the pointer
    def _move_pixels(self, target: np.ndarray, steps: int) -> None:
        start = self.pixel.copy()
        for k in range(1, steps + 1):
            self._move_to_pixel(start + (target - start) * k / steps)

    def _move_to_pixel(self, pixel: np.ndarray) -> None:
        if self.released:
            raise RuntimeError("the drag was released")
        self.page.mouse.move(float(pixel[0]), float(pixel[1]))
        self.pixel = np.asarray(pixel, dtype=float)
        if self.step_s > 0:
            time.sleep(self.step_s)

    def move_to(
        self, metres: Sequence[float] | float, steps: int = 10, hold_s: float = 0.0
    ) -> np.ndarray:
        """Move the pointer so that the handle is ``metres`` from where it was grabbed (world
        frame; see :meth:`constrain`), in ``steps`` pointer moves along a straight line in the
        world, then keep still for ``hold_s``. Returns the displacement now commanded."""
        goal = self.constrain(metres)
        start = self.offset
        for k in range(1, max(1, steps) + 1):
            world = self.click_world + start + (goal - start) * k / max(1, steps)
            self._move_to_pixel(self.view.project(world))
        if hold_s > 0:
            time.sleep(hold_s)
        return self.offset

    def move_by_pixels(
        self, dx: float, dy: float, steps: int = 10, hold_s: float = 0.0
    ) -> np.ndarray:
        """Move the pointer by ``(dx, dy)`` page pixels in ``steps`` moves, then keep still for
        ``hold_s``. Returns the displacement now commanded (see :meth:`offset_at`)."""
        self._move_pixels(self.pixel + np.array([dx, dy], dtype=float), max(1, steps))
        if hold_s > 0:
            time.sleep(hold_s)
        return self.offset

    def hold(self, seconds: float) -> None:
        """Keep the button down and the pointer still (the handle keeps pulling)."""
        time.sleep(seconds)

    def release(self) -> np.ndarray:
        """Let go of the button where the pointer is. The dashboard then sends
        ``{"type": "handle", "active": false}`` and the gizmo goes back to the end effector.
        Returns the last displacement (world, m). A second call does nothing."""
        if not self.released:
            self.page.mouse.up()
            self.released = True
        return self.offset

    def __enter__(self) -> GizmoDrag:
        return self

    def __exit__(self, *_: object) -> None:
        self.release()


def drag_gizmo(
    page: Any,
    view: CameraView,
    origin: Sequence[float] | np.ndarray,
    part: str = "zx",
    metres: Sequence[float] | float | None = None,
    pixels: tuple[float, float] | None = None,
    steps: int = 10,
    hold_s: float = 0.2,
    *,
    step_s: float = 0.02,
    geometry: GizmoGeometry | None = None,
) -> GizmoDrag:
    """Grab the gizmo at ``origin`` (its world position now, m) by ``part`` with real pointer
    events and drag it, leaving the button down.

    The pointer hovers the grab point (:func:`grab_point`), presses, then moves in ``steps``
    moves (``step_s`` apart) either so that the handle is displaced by ``metres`` (world frame;
    a number for an arrow means along it) or by ``pixels = (dx, dy)`` on the page, and rests
    for ``hold_s`` so the last position reaches the simulation (the browser throttles drag
    messages to 20 Hz and the dashboard to its handle rate). Give neither to just press.

    Returns the :class:`GizmoDrag`: ``.offset`` is the displacement now commanded,
    ``.move_to`` / ``.move_by_pixels`` drag further, ``.release()`` lets go (also on leaving a
    ``with`` block).
    """
    if metres is not None and pixels is not None:
        raise ValueError("give metres or pixels, not both")
    part = _canonical(part)
    origin = np.asarray(origin, dtype=float).reshape(3)
    geometry = geometry or GizmoGeometry()
    world, pixel = grab_point(view, origin, part, geometry, page=page)
    page.mouse.move(float(pixel[0]), float(pixel[1]), steps=3)  # hover first, as a hand would
    page.wait_for_timeout(50)
    page.mouse.down()
    drag = GizmoDrag(page, view, origin, part, world, pixel, step_s, geometry)
    try:
        if metres is not None:
            drag.move_to(metres, steps=steps, hold_s=hold_s)
        elif pixels is not None:
            drag.move_by_pixels(pixels[0], pixels[1], steps=steps, hold_s=hold_s)
    except BaseException:
        drag.release()
        raise
    return drag


# --- the dashboard's side -------------------------------------------------------------------


@dataclass
class Live:
    """A live simulation, the dashboard on it and one Chromium page on the dashboard (made by
    :func:`live_dashboard`)."""

    sim: Any
    """The :class:`~teleop_live.live.server.SimServer`."""
    dash: Any
    """The :class:`~teleop_live.dashboard.Dashboard`."""
    plain: Any
    """A plain Zenoh client (``test_live_support.PlainClient``): every state and event."""
    commands: list[dict[str, Any]]
    """Every command the simulation received, in order."""
    page: Any
    client: viser.ClientHandle
    """viser's handle of the page's browser."""
    console: list[str] = field(default_factory=list)
    """The page's console errors, as it printed them."""

    def view(self) -> CameraView:
        """The camera the browser reports now and the canvas's box."""
        return read_view(self.page, self.client)

    def settled(self, timeout: float = 30.0) -> CameraView:
        """The browser's camera once it has kept still (:func:`settled_view`)."""
        return settled_view(self.page, self.client, timeout=timeout)

    def tab(self, name: str) -> None:
        """Click a tab (of the control panel or of the plot panel) by its name."""
        self.page.get_by_role("tab", name=name).click()

    def pause(self, paused: bool, timeout: float = 30.0) -> None:
        """Pause or resume the simulation and wait until its state says so."""
        self.plain.send({"type": "pause" if paused else "resume"})
        self.plain.state(lambda s: s["paused"] is paused, timeout=timeout)


@contextmanager
def live_dashboard(
    prefix: str,
    preset: str = "sandbox",
    *,
    viewport: dict[str, int] | None = None,
    demo: bool = True,
    config: Any = None,
    wait: float = 30.0,
) -> Iterator[Live]:
    """A real simulation of ``preset`` at 1 kHz (its demo motion ``demo``), the real
    dashboard (``config``: a ``DashboardConfig``) and one page on it in Chromium, connected,
    on Zenoh peers on loopback (multicast scouting off, free ports); a subscriber on the
    simulation's own session records every command it receives (peers do not route for each
    other). Everything is closed on leaving."""
    import zenoh
    from test_dashboard_support import free_port, peer_config
    from test_live_support import PlainClient

    from teleop_live.dashboard import Dashboard
    from teleop_live.live.config import ServerConfig
    from teleop_live.live.server import SimServer

    sync_api = __import__("playwright.sync_api", fromlist=["sync_playwright"])
    port = free_port()
    sim_session = zenoh.open(peer_config(listen=port))
    sessions = [sim_session]
    sim = SimServer(sim_session, preset, ServerConfig(prefix=prefix))
    if not demo:
        sim.sim.set_script(False)
    plain_session = zenoh.open(peer_config(connect=port))
    sessions.append(plain_session)
    plain = PlainClient(plain_session, prefix)
    commands: list[dict[str, Any]] = []
    recorder = sim_session.declare_subscriber(f"{prefix}/cmd", plain._callback(commands))
    dash_session = zenoh.open(peer_config(connect=port))
    sessions.append(dash_session)
    sim.start()
    dash = Dashboard(dash_session, prefix, port=free_port(), config=config)
    try:
        assert dash.ready.wait(wait), "the dashboard never received the info"
        with sync_api.sync_playwright() as p:
            browser = launch_chromium(p)
            try:
                console: list[str] = []
                page = open_dashboard(browser, dash.url, viewport)
                page.on("console", lambda m: console.append(m.text) if m.type == "error" else None)
                page.get_by_text("connected", exact=True).first.wait_for(timeout=wait * 1000)
                client = wait_client(dash.server, timeout=wait)
                yield Live(sim, dash, plain, commands, page, client, console)
            finally:
                browser.close()
    finally:
        dash.close()
        recorder.undeclare()
        plain.close()
        sim.stop()
        for session in sessions:
            session.close()


def wait_gizmo_still(dashboard: Any, still_s: float = 0.3, timeout: float = 20.0) -> np.ndarray:
    """The gizmo's world position (m) once it sits on the master's end effector and has not
    moved for ``still_s``: read it right before :func:`drag_gizmo`.

    A live simulation keeps the arm moving (the gizmo follows it at the scene rate), so pause
    it first (``{"type": "pause"}``), grab, then resume: while dragged the gizmo no longer
    follows the arm, and the handle command is applied once the simulation runs again.
    """
    deadline = time.monotonic() + timeout
    last: np.ndarray | None = None
    since = time.monotonic()
    while True:
        handle, scene = dashboard.handle, dashboard.scene
        if handle is not None and scene is not None:
            now = np.array(handle.gizmo.position, dtype=float)
            on_ee = np.allclose(now, scene.ee_world["master"], atol=1e-9)
            if last is None or not on_ee or not np.allclose(now, last, atol=1e-9):
                last, since = now, time.monotonic()
            elif time.monotonic() - since >= still_s:
                return now
        if time.monotonic() > deadline:
            raise AssertionError(
                f"the gizmo did not come to rest on the end effector in {timeout} s"
            )
        time.sleep(0.02)
