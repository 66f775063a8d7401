"""The first run after an install: the step runs interpreted while another process compiles
it, then switches, with the same numbers as a run compiled from its first step."""

from __future__ import annotations

import numpy as np
import pytest

from teleop_live.dashboard.status import format_status
from teleop_live.engine.compiles import StepCompiles
from teleop_live.engine.kernel import warm
from teleop_live.engine.kernel.interpret import interpreted
from teleop_live.engine.kernel.step import begin_step
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import load_scenario


class FakeCompiler:
    """Stands for the compile process: done after ``polls`` polls (the cache is warm
    already, so the switch loads the compiled step)."""

    started: list[str] = []

    def __init__(self, spec: str) -> None:
        FakeCompiler.started.append(spec)
        self.polls = 0

    def done(self) -> bool:
        self.polls += 1
        return self.polls > 5

    def error(self) -> None:
        return None

    def stop(self) -> None:
        pass


class _Forgetful(StepCompiles):
    """A compile lifecycle that keeps nothing ready: every Simulation checks the cache again."""

    def mark_ready(self, kernels) -> None:
        pass


@pytest.fixture
def cold(monkeypatch) -> StepCompiles:
    """A compile lifecycle of its own, under which every Simulation sees a cold cache once:
    its first stepper is the interpreted one."""
    monkeypatch.setattr(warm, "Compiler", FakeCompiler)
    monkeypatch.setattr(warm, "background", lambda: True)
    FakeCompiler.started = []
    seen: set[int] = set()
    real = Simulation._cached

    def cached(self, fns):
        if id(self) not in seen:
            seen.add(id(self))
            return False
        return real(self, fns)

    monkeypatch.setattr(Simulation, "_cached", cached)
    return _Forgetful()


@pytest.mark.parametrize("preset", ["paper_sim", "so101"])
def test_a_run_that_starts_interpreted_equals_one_compiled_throughout(cold, preset):
    sc = load_scenario(preset).with_duration(1.0)
    ref = Simulation(sc, compiles=cold)
    ref.prepare()  # compiled from the first step (it was seen cold once: this compiles here)
    rows_ref = np.array([ref.step().copy() for _ in range(800)])
    sim = Simulation(sc, compiles=cold)
    rows, compiling = [], []
    for _ in range(800):
        rows.append(sim.step().copy())
        compiling.append(sim.compiling)
    assert FakeCompiler.started, "no compile process was started"
    assert compiling[0] and not compiling[-1], "it should start interpreted and switch"
    switched = compiling.index(False)
    assert 64 <= switched < 800
    np.testing.assert_array_equal(np.array(rows), rows_ref)
    assert np.array_equal(sim.I, ref.I) and np.array_equal(sim.controller.z, ref.controller.z)


def test_the_interpreted_copy_is_python_calling_python():
    fn = interpreted(begin_step)
    assert not hasattr(fn, "py_func") and fn.__code__ is begin_step.py_func.__code__
    assert not hasattr(fn.__globals__["_deliver"], "py_func")  # its callees too


def test_the_dashboard_says_the_step_is_compiling():
    state = {"t": 1.0, "rtf": 0.3, "lag": 0.2, "speed": 1.0, "compiling": True}
    text = format_status(state, True, True)
    assert "compiling the step (first run only)" in text
    assert "compiling" not in format_status({**state, "compiling": False}, True, True)


def test_interpret_mode_never_compiles(monkeypatch):
    monkeypatch.setenv(warm.MODE_ENV, "interpret")
    sc = load_scenario("paper_sim").with_duration(0.1)
    sim = Simulation(sc)
    rows = np.array([sim.step().copy() for _ in range(50)])
    assert sim._control is not None and not sim.compiling
    monkeypatch.setenv(warm.MODE_ENV, "wait")
    ref = Simulation(sc)
    np.testing.assert_array_equal(rows, np.array([ref.step().copy() for _ in range(50)]))
    monkeypatch.setenv(warm.MODE_ENV, "fast")
    with pytest.raises(Exception, match="TELEOP_LIVE_COMPILE must be one of"):
        Simulation(sc).step()
