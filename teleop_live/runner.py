"""``teleop-live run``: a scenario as fast as possible, a recording, metrics.

Also the batch API: :func:`simulate` runs a scenario to completion and returns the recorder.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from teleop_live.mcap_recording import McapRecorder
from teleop_live.metrics import format_metrics, run_metrics
from teleop_live.recording import SUFFIXES, Checkpointer, Recorder
from teleop_live.scenario import Scenario, load_scenario
from teleop_live.sim import SIDES, Simulation, SimulationDiverged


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
    ros2: bool = False,
    sim: Simulation | None = None,
) -> tuple[Simulation, Recorder, str | None]:
    """Run ``scenario`` for its duration. Returns (sim, recorder, error or None).

    If ``out`` is given the recording is checkpointed every 2 s of wall time and written at
    the end, also when the run is interrupted (KeyboardInterrupt is re-raised after saving).
    An ``.mcap`` is streamed instead (:class:`~teleop_live.mcap_recording.McapRecorder`): a
    chunk a second, closed with its index at the end. With ``ros2`` the ``.mcap`` is a
    rosbag2 recording of the ROS 2 topics (:mod:`teleop_live.ros2.bag`). ``sim`` runs in
    place of a new Simulation of ``scenario`` (e.g. one already prepared).
    """
    sim = Simulation(scenario) if sim is None else sim
    steps = int(math.floor(scenario.sim.duration / scenario.sim.dt + 1e-9))
    every = scenario.sim.record_every
    rec = Recorder(sim.n, sim.meta(), capacity=steps // every + 1)
    stream: Any = None
    if ros2 and out is not None:
        from teleop_live.ros2.bag import Ros2BagRecorder

        stream = Ros2BagRecorder(out, sim)
    elif out is not None and Path(out).suffix.lower() == ".mcap":
        urdfs = {side: sim.scenario.urdf_path(side).read_text(encoding="utf-8") for side in SIDES}
        stream = McapRecorder(out, sim.n, rec.meta, urdfs=urdfs)
    ckpt = Checkpointer(rec, None if stream is not None else out)
    bar = Progress(steps, label or scenario.sim.name, progress)
    error = None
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
    finally:
        bar.close()
        rec.meta["barrier_clamps"] = sim.barrier_clamps.tolist()
        rec.meta["robust_capped"] = sim.controller.robust_capped.tolist()
        rec.meta["recoveries"] = sim.recoveries.tolist()
        rec.meta["completed_steps"] = sim.k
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


def cmd_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if args.controller:
        scenario = scenario.with_controller(args.controller)
    if args.duration is not None:
        if not (args.duration > 0 and math.isfinite(args.duration)):
            from teleop_live.errors import ConfigError

            raise ConfigError(f"--duration must be > 0 s, got {args.duration}")
        scenario = scenario.with_duration(args.duration)
    if args.out is not None and Path(args.out).suffix.lower() not in SUFFIXES:
        from teleop_live.errors import ConfigError

        raise ConfigError(f"--out must end in .npz, .csv or .mcap, got '{args.out}'")
    if args.ros2 and (args.out is None or Path(args.out).suffix.lower() != ".mcap"):
        from teleop_live.errors import ConfigError

        raise ConfigError("--ros2 writes a rosbag2 recording: it needs --out FILE.mcap")
    try:
        sim, rec, error = simulate(
            scenario, args.out, progress=sys.stderr.isatty() and not args.json, ros2=args.ros2
        )
    except KeyboardInterrupt:
        if args.out:
            print(f"\ninterrupted: the recording so far is in {args.out}", file=sys.stderr)
        raise
    m = summary(sim, rec, error)
    if args.json:
        print(json.dumps(m, indent=2))
    else:
        print(
            f"scenario {m['scenario']}, controller {m['controller']}: {m['samples']} samples, "
            f"{m['duration']:.3f} s simulated"
        )
        print(format_metrics(m))
        bc, rc = m["barrier_clamps"], m["robust_capped"]
        if m["recovery"] == "none":
            print(f"barrier crossings (D clamped): master {bc['master']}, slave {bc['slave']}")
        else:
            print(
                f"recovery {m['recovery']}: steps below the barrier floor {bc['master']} / "
                f"{bc['slave']}, robust gain capped {rc['master']} / {rc['slave']} (m / s)"
            )
        if args.out:
            print(f"recording: {args.out}")
    if args.figures:
        from teleop_live.runfigures import write_run_figures

        files = write_run_figures(rec.arrays(), rec.meta, Path(args.figures))
        print(
            f"figures: {', '.join(str(f) for f in files)}",
            file=sys.stderr if args.json else sys.stdout,
        )
    if error:
        print(f"teleop-live: error: {error}", file=sys.stderr)
        return 1
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run a scenario headless, as fast as possible")
    p.add_argument("scenario", help="scenario TOML file, or a preset name (paper_sim, ...)")
    p.add_argument("--controller", help="override the scenario's controller")
    p.add_argument("--duration", type=float, help="override the duration, s")
    p.add_argument("--out", help="write the recording here (.npz, .csv or .mcap)")
    p.add_argument(
        "--ros2",
        action="store_true",
        help="with --out FILE.mcap: a rosbag2 recording (CDR, ros2msg schemas; the live "
        "--ros2 topics; ros2 bag info/play take it; docs/ros2.md)",
    )
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the run's figures (PNG) into DIR")
    p.set_defaults(func=cmd_run)
