"""Shared fixtures: paths of the repo's URDFs and scenario presets."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def planar_urdf() -> Path:
    return ROOT / "urdf" / "planar_2dof.urdf"


@pytest.fixture
def phantom_urdf() -> Path:
    return ROOT / "urdf" / "phantom_3dof.urdf"


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the numba kernel once (or load it from its on-disk cache) before any test, so
    the subprocesses tests start (run, serve, sweep and reproduce workers) load the cache
    instead of each compiling it at the same time on a fresh clone."""
    from teleop_live.scenario import load_scenario
    from teleop_live.sim import Simulation

    Simulation(load_scenario("paper_sim")).prepare()
    # A shell without job control starts background commands with SIGINT ignored, and the
    # ignoring is inherited through exec: the Ctrl-C tests' children would never see their
    # SIGINT. Handled here, it is back to the default in every child.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
