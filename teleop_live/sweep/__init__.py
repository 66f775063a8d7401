"""Sweeps: grids of scenario keys, each point a normal run, on a process pool or Dask.

- :mod:`.values`: ``--set KEY=VALUES`` parsing (lists, ranges, TOML values);
- :mod:`.grid`: every point's scenario, from the parsed TOML, validated by the loader;
- :mod:`.worker`: one run (what an executor executes);
- :mod:`.executors`: this process, a spawned process pool, a Dask cluster;
- :mod:`.results`: results.csv, row by row, read back to resume;
- :mod:`.run`: the driver (resume, Ctrl-C, the measured speed-up);
- :mod:`.figures`: one key against the metrics, or a heat map of two;
- :mod:`.stability`: one contact run's stability verdict, judged in the worker;
- :mod:`.zwidth`: the Z-width per law and delay (a k-section over the wall's stiffness).

``teleop-live sweep`` is :mod:`teleop_live.cli.sweep`.
"""

from teleop_live.sweep.executors import DaskExecutor, InlineExecutor, PoolExecutor, make_executor
from teleop_live.sweep.grid import Point, SweepPlan, plan_sweep
from teleop_live.sweep.results import read_results
from teleop_live.sweep.run import SweepOutcome, run_sweep
from teleop_live.sweep.values import Axis, parse_set
from teleop_live.sweep.zwidth import ZWidth, zwidth

__all__ = [
    "Axis",
    "DaskExecutor",
    "InlineExecutor",
    "Point",
    "PoolExecutor",
    "SweepOutcome",
    "SweepPlan",
    "ZWidth",
    "make_executor",
    "parse_set",
    "plan_sweep",
    "read_results",
    "run_sweep",
    "zwidth",
]
