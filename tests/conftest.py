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
    """Compile every shipped law's step once (or load it from numba's on-disk cache) before
    any test: so the processes tests start (run, serve, sweep and reproduce workers) load
    the cache instead of each compiling it on a fresh clone, and no timing test shares the
    machine with a compile. The default law compiles here (with the pieces every step
    shares), the others in a process each, side by side."""
    from teleop_live.controllers import DEFAULT, SHIPPED
    from teleop_live.engine.simulation import Simulation
    from teleop_live.spec.scenario import load_scenario

    paper = load_scenario("paper_sim")
    Simulation(paper.with_controller(DEFAULT)).prepare()
    others = [Simulation(paper.with_controller(c.name)) for c in SHIPPED if c.name != DEFAULT]
    for sim in others:
        sim.prepare(wait=False)  # cached: bound now; else a compile process starts
    for sim in others:
        compiler = sim._compiler
        if compiler is not None:
            compiler.proc.wait()
            assert compiler.error() is None, compiler.error()
    # A shell without job control starts background commands with SIGINT ignored, and the
    # ignoring is inherited through exec: the Ctrl-C tests' children would never see their
    # SIGINT. Handled here, it is back to the default in every child.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
