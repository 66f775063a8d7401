"""The batch API: :func:`simulate` runs a scenario to completion and returns the recorder;
:func:`summary` gives its metrics. ``teleop-live run`` (:mod:`teleop_live.cli.run`) and the
apps (reproduce, sweep) call them.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from teleop_live.engine.simulation import SIDES, Simulation, SimulationDiverged
from teleop_live.run.metrics import run_metrics
from teleop_live.run.recordings.mcap import McapRecorder
from teleop_live.run.recordings.npz import Checkpointer, Recorder
from teleop_live.spec.scenario import Scenario


class Progress:
    """A one-line progress bar on a terminal (silent otherwise)."""

    def __init__(self, total: int, label: str, enabled: bool) -> None:
        self.total, self.label, self.enabled = total, label, enabled
        self._shown = -1

    def update(self, done: int) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / max(self.total, 1))
        if pct != self._shown:
            self._shown = pct
            bar = "#" * (pct // 4)
            print(f"\r{self.label} [{bar:<25s}] {pct:3d}%", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr)


def simulate(
    scenario: Scenario,
    out: str | Path | None = None,
    progress: bool = False,
    label: str = "",
    writer: Callable[[str | Path, Simulation], Any] | None = None,
    sim: Simulation | None = None,
    annotate: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]] | None = None,
) -> tuple[Simulation, Recorder, str | None]:
    """Run ``scenario`` for its duration. Returns (sim, recorder, error or None).

    If ``out`` is given the recording is checkpointed every 2 s of wall time and written at
    the end, also when the run is interrupted (KeyboardInterrupt is re-raised after saving).
    An ``.mcap`` is streamed instead (:class:`~teleop_live.run.recordings.mcap.McapRecorder`): a
    chunk a second, closed with its index at the end. ``writer(out, sim)``, if given, makes the
    streamed recording instead (``append(row)``, ``close(meta)``): the CLI's ``--ros2`` passes
    :class:`teleop_live.ros2.bag.Ros2BagRecorder`, a rosbag2 of the ROS 2 topics. ``sim`` runs in
    place of a new Simulation of ``scenario`` (e.g. one already prepared). ``annotate(arrays,
    meta)``, if given, returns keys added to the meta before the recording is written, once,
    when the run ends uninterrupted (the CLI's ``--field``: the field's metrics).
    """
    sim = Simulation(scenario) if sim is None else sim
    steps = int(math.floor(scenario.sim.duration / scenario.sim.dt + 1e-9))
    every = scenario.sim.record_every
    rec = Recorder(sim.n, sim.meta(), capacity=steps // every + 1)
    stream: Any = None
    if writer is not None and out is not None:
        stream = writer(out, sim)
    elif out is not None and Path(out).suffix.lower() == ".mcap":
        urdfs = {side: sim.scenario.urdf_path(side).read_text(encoding="utf-8") for side in SIDES}
        stream = McapRecorder(out, sim.n, rec.meta, urdfs=urdfs)
    ckpt = Checkpointer(rec, None if stream is not None else out)
    bar = Progress(steps, label or scenario.sim.name, progress)
    error = None
    interrupted = False
    try:
        for k in range(steps):
            row = sim.step()
            if k % every == 0:
                rec.append(row)
                if stream is not None:
                    stream.append(row)
            if k % 1000 == 0:
                bar.update(k)
                ckpt.maybe_save()
        bar.update(steps)
    except SimulationDiverged as exc:
        error = str(exc)
    except BaseException:
        interrupted = True
        raise
    finally:
        bar.close()
        rec.meta["barrier_clamps"] = sim.barrier_clamps.tolist()
        rec.meta["robust_capped"] = sim.controller.robust_capped.tolist()
        rec.meta["recoveries"] = sim.recoveries.tolist()
        rec.meta["completed_steps"] = sim.k
        if annotate is not None and not interrupted:
            rec.meta.update(annotate(rec.arrays(), rec.meta))
        ckpt.save()
        if stream is not None:
            stream.close(rec.meta)
    return sim, rec, error


def summary(sim: Simulation, rec: Recorder, error: str | None) -> dict[str, Any]:
    metrics = run_metrics(rec.arrays(), rec.meta)
    metrics["controller"] = sim.controller.name
    metrics["scenario"] = sim.scenario.sim.name
    metrics["barrier_clamps"] = {
        "master": int(sim.barrier_clamps[0]),
        "slave": int(sim.barrier_clamps[1]),
    }
    capped = sim.controller.robust_capped
    metrics["robust_capped"] = {"master": int(capped[0]), "slave": int(capped[1])}
    metrics["recovery"] = sim.recovery if sim.recovering_enabled else "none"
    metrics["error"] = error
    return metrics
