"""The run matrix of ``teleop-live reproduce`` and its parallel execution.

Each run is one (scenario preset, controller) pair simulated for a fixed duration; its
recording goes to ``<out>/runs/<scenario>__<controller>.npz``. Runs are independent, so they
go to a pool of spawned processes (the simulation is deterministic per scenario and seed, so
the pool changes the wall time, never the numbers).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from teleop_live.controllers import load
from teleop_live.controllers.proposed import FF_PRACTICE, HOLD_PRACTICE, REF_LAG_PRACTICE
from teleop_live.core.errors import ConfigError
from teleop_live.run.runner import simulate
from teleop_live.spec.scenario import load_scenario

SIM = "paper_sim"
EXP_200 = "paper_exp_200ms"
EXP_600 = "paper_exp_600ms"
SCENARIOS = (SIM, EXP_200, EXP_600)
CONTROLLERS = ("proposed", "nftsm", "p_d", "pd_d")
"""(16), (38), P+d, PD+d: every controller runs on every scenario."""

LABELS = {"proposed": "(16) proposed", "nftsm": "(38) NFTSM", "p_d": "P+d", "pd_d": "PD+d"}
"""How the report and the figures name each controller."""

FULL_DURATION = {SIM: 20.0, EXP_200: 40.0, EXP_600: 40.0}
"""s: the presets' own durations (the spans of the paper's plots)."""
QUICK_DURATION = 2.0
"""s: every run's length with ``--quick`` (for tests; the verdicts mean nothing then)."""

COST = {"proposed": 4.0, "nftsm": 4.0, "p_d": 1.0, "pd_d": 1.0}
"""Relative cost per simulated second, to start the longest runs first."""


@dataclass(frozen=True)
class RunSpec:
    """One cell of the run matrix."""

    scenario: str
    """Preset name (web_config/scenarios/<scenario>.toml)."""
    controller: str
    """Controller registry name."""
    duration: float
    """Simulated length, s."""
    recovery: str = ""
    """``[controller] recovery`` for this run ("": the preset's, "none" for the paper's)."""
    practice: bool = False
    """Run the practice forms of (16) and (38) (:data:`PRACTICE_GAINS`) instead of the
    preset's law as written."""

    @property
    def key(self) -> str:
        """``<scenario>__<controller>`` (``__<recovery>`` when set, ``__practice`` for the
        practice forms): the recording's file stem and the metrics key."""
        tail = f"__{self.recovery}" if self.recovery else ""
        tail += "__practice" if self.practice else ""
        return f"{self.scenario}__{self.controller}{tail}"

    @property
    def label(self) -> str:
        tail = f" ({self.recovery})" if self.recovery else ""
        tail += " (practice)" if self.practice else ""
        return f"{self.scenario} / {self.controller}{tail}"


@dataclass(frozen=True)
class RunResult:
    """What a worker reports back (the numbers are read from the recording afterwards)."""

    spec: RunSpec
    """The run."""
    path: str
    """The recording written."""
    wall: float
    """Wall time of the run, s (not part of any metric: it varies)."""
    error: str | None
    """The simulation's divergence message, or None if it ran to the end."""


PRACTICAL = "reseed"
"""The recovery the practical law runs with; the presets keep the paper's "none"."""

PRACTICE_GAINS = {
    "ff_gain": FF_PRACTICE,
    "hold": HOLD_PRACTICE,
    "net_accel": 0.0,
    "ref_lag": REF_LAG_PRACTICE,
}
"""The practice forms (docs/findings.md, "The law in practice"): the share of the other arm's
acceleration fed forward, the hand the reaching gains hold, the network without q'' in its
input and the reference lag, the last three at their defaults outside the paper presets."""
PRACTICE_RUNS = (("nftsm", ""), ("proposed", PRACTICAL))
"""The practice runs on paper_sim, drawn beside the paper's on Figs 3-8: (38), and (16) with
the safe law and recovery (the practice form leans on both)."""


def run_matrix(quick: bool = False) -> list[RunSpec]:
    """Every (scenario, controller) pair, in report order, then (16) once more per scenario
    with the discrete-time-safe law and recovery on (the presets run the paper's (16))."""

    def length(s: str) -> float:
        return QUICK_DURATION if quick else FULL_DURATION[s]

    paper = [RunSpec(s, c, length(s)) for s in SCENARIOS for c in CONTROLLERS]
    practical = [RunSpec(s, "proposed", length(s), PRACTICAL) for s in SCENARIOS]
    practice = [RunSpec(SIM, c, length(SIM), rec, practice=True) for c, rec in PRACTICE_RUNS]
    return paper + practical + practice


def recording_path(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / f"{spec.key}.npz"


def run_one(spec: RunSpec, path: str, progress: bool = False) -> RunResult:
    """Simulate one run and write its recording (a worker entry point: top level, picklable)."""
    scenario = load_scenario(spec.scenario).with_controller(spec.controller)
    scenario = scenario.with_duration(spec.duration)
    if spec.recovery:
        ctl = dataclasses.replace(scenario.controller, recovery=spec.recovery)
        scenario = dataclasses.replace(scenario, controller=ctl)
    if spec.practice:
        gains = scenario.gains_for(spec.controller)
        key = load(spec.controller).name
        gains = dataclasses.replace(gains, **PRACTICE_GAINS)
        scenario = dataclasses.replace(scenario, gains={**scenario.gains, key: gains})
    start = time.perf_counter()
    _, _, error = simulate(scenario, out=path, progress=progress, label=spec.label)
    return RunResult(spec, path, time.perf_counter() - start, error)


def _line(done: int, total: int, r: RunResult) -> str:
    tail = f" (diverged: {r.error})" if r.error else ""
    return f"[{done}/{total}] {r.spec.label} ... {r.wall:.1f} s{tail}"


def run_all(
    specs: list[RunSpec],
    out: Path,
    jobs: int = 2,
    log: Callable[[str], None] | None = None,
) -> list[RunResult]:
    """Run every spec, ``jobs`` at a time, and return the results in ``specs`` order.

    ``log`` gets one line per finished run. With ``jobs == 1`` the runs go in this process
    and the runner's progress bar is shown on a terminal; with parallel workers the bars would
    overwrite each other on one line, so only the per-run lines are printed.
    """
    if jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}")
    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    (out / "runs").mkdir(parents=True, exist_ok=True)
    total = len(specs)
    results: dict[str, RunResult] = {}
    if jobs == 1:
        bar = sys.stderr.isatty()
        for spec in specs:
            r = run_one(spec, str(recording_path(out, spec)), progress=bar)
            results[spec.key] = r
            say(_line(len(results), total, r))
        return [results[s.key] for s in specs]
    # Longest first, so the two workers finish close together.
    order = sorted(specs, key=lambda s: -COST.get(s.controller, 1.0) * s.duration)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, total), mp_context=ctx) as pool:
        pending: set[Future[RunResult]] = {
            pool.submit(run_one, s, str(recording_path(out, s))) for s in order
        }
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(finished, key=lambda f: f.result().spec.key):
                r = fut.result()
                results[r.spec.key] = r
                say(_line(len(results), total, r))
    return [results[s.key] for s in specs]
