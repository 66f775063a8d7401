"""What the dashboard's page shows, measured inside the page: chart redraws with new data and
scene renders with new poses, per second.

:data:`HOOKS` is an init script (``page.add_init_script`` before ``page.goto``). It wraps two
browser APIs, changing nothing they do:

* **charts**: uPlot starts every redraw of a chart with a full ``clearRect`` of the chart's
  canvas and draws its series as ``Path2D`` objects (its path builders call ``lineTo`` on
  them) stroked on that canvas. Each canvas inside a ``.uplot`` element keeps a signature of
  the coordinates stroked since its last clear; at each clear the finished redraw is logged
  as ``[time, canvas id, signature]``. A redraw whose signature differs from the same chart's
  previous one drew new data (a hover or a resize redraws the same data, and is not counted).
* **scene**: viser exposes its scene's nodes to end-to-end tests
  (``window.__viserMutable.nodeRefFromName``: name -> three.js object) and the renderer's
  counters (``window.__viserTestpoints.rendererInfo``, three.js' ``renderer.info``).
  :data:`MEASURE` samples them on every animation frame for a given time: a frame in which
  three.js rendered (``info.render.frame`` moved) and the master arm's joint frames are at a
  new pose is a scene update the user saw.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

HOOKS = """
(() => {
  const P = Path2D.prototype;
  const lineTo = P.lineTo;
  P.lineTo = function (x, y) {
    this.__sig = ((this.__sig || 0) * 31 + x * 1000.0 + y * 7.0) % 1e9;
    return lineTo.call(this, x, y);
  };
  const C = CanvasRenderingContext2D.prototype;
  const clearRect = C.clearRect;
  const stroke = C.stroke;
  window.__charts = { frames: [], ids: 0 };
  C.clearRect = function (x, y, w, h) {
    const c = this.canvas;
    if (x === 0 && y === 0 && w === c.width && h === c.height && c.closest &&
        c.closest(".uplot")) {
      if (c.__chart === undefined) c.__chart = window.__charts.ids++;
      if (c.__sig !== undefined)
        window.__charts.frames.push([performance.now(), c.__chart, c.__sig]);
      c.__sig = 0;
    }
    return clearRect.call(this, x, y, w, h);
  };
  C.stroke = function (path) {
    if (path instanceof Path2D && this.canvas.__sig !== undefined)
      this.canvas.__sig = (this.canvas.__sig * 17 + (path.__sig || 0)) % 1e9;
    return stroke.apply(this, arguments);
  };
})();
"""

MEASURE = """
(seconds) => new Promise((resolve) => {
  const info = window.__viserTestpoints.rendererInfo;
  const refs = window.__viserMutable.nodeRefFromName;
  const names = Object.keys(refs).filter((n) => n.startsWith("/master/") && refs[n]);
  const pose = () =>
    names.map((n) => (refs[n] ? refs[n].quaternion.toArray().join(",") : "")).join(";");
  let last = pose(), lastFrame = info.render.frame, renders = 0, updates = 0;
  const t0 = performance.now();
  const tick = () => {
    const frame = info.render.frame;
    if (frame !== lastFrame) {
      renders += 1;
      lastFrame = frame;
      const now = pose();
      if (now !== last) updates += 1;
      last = now;
    }
    const elapsed = performance.now() - t0;
    if (elapsed < seconds * 1000) { requestAnimationFrame(tick); return; }
    const charts = {};
    for (const [t, id, sig] of window.__charts.frames) {
      if (t < t0 || t > t0 + elapsed) continue;
      (charts[id] = charts[id] || []).push(sig);
    }
    const visible = [...document.querySelectorAll(".uplot canvas")]
      .filter((c) => c.__chart !== undefined && c.getBoundingClientRect().width > 0)
      .map((c) => c.__chart);
    resolve({ seconds: elapsed / 1000, renders, updates, nodes: names.length, charts, visible });
  };
  requestAnimationFrame(tick);
})
"""


@dataclass(frozen=True)
class Rates:
    """What the page showed over ``seconds``."""

    seconds: float
    scene_renders: float
    """Frames three.js rendered, per second."""
    scene_updates: float
    """Rendered frames with the master arm at a new pose, per second."""
    chart_updates: dict[int, float]
    """Per visible chart: redraws with new data, per second."""
    nodes: int
    """Master joint frames watched."""

    @property
    def slowest_chart(self) -> float:
        return min(self.chart_updates.values(), default=0.0)

    def text(self) -> str:
        charts = ", ".join(f"{v:.1f}" for v in self.chart_updates.values())
        return (
            f"scene {self.scene_updates:.1f} Hz updates ({self.scene_renders:.1f} renders/s); "
            f"charts with new data {charts} Hz over {self.seconds:.1f} s"
        )


def measure(page: Any, seconds: float) -> Rates:
    """Sample the page for ``seconds`` (needs :data:`HOOKS` installed before the page loaded)."""
    r = page.evaluate(MEASURE, seconds)
    dur = float(r["seconds"])
    charts = {}
    for cid in r["visible"]:
        sigs = r["charts"].get(str(cid), [])
        new = sum(1 for a, b in zip(sigs, sigs[1:], strict=False) if a != b)
        charts[int(cid)] = new / dur
    return Rates(dur, r["renders"] / dur, r["updates"] / dur, charts, int(r["nodes"]))
