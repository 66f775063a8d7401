"""Z-width: the stability verdict on synthetic arrays, the k-section on a made-up stability
rule (every relation, every slot count), and one law at one delay on the real wall, where the
search finds the brute-force grid's boundary, through a pool of 2 and a Dask LocalCluster.

The real runs are p_d at 0.05 s each way on 3 s of the wall, 9 stiffnesses 1e5..1e7 N/m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleop_live.core.errors import ConfigError, TeleopError
from teleop_live.sweep import PoolExecutor, make_executor
from teleop_live.sweep.grid import apply
from teleop_live.sweep.stability import Criteria, stability_point, verdict
from teleop_live.sweep.zwidth import (
    AT_LEAST,
    BELOW,
    EXACT,
    base_document,
    bracket,
    format_table,
    log_grid,
    next_points,
    pair_document,
    zwidth,
)

DT = 0.001
LAW, DELAY, DURATION = "p_d", 0.05, 3.0
K_LO, K_HI, RTOL = 1e5, 1e7, 0.8
"""9 points a factor 1.78 apart; p_d's boundary at 0.05 s lies inside (about 2e6 N/m)."""


def _arrays(force: np.ndarray, q: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Recording arrays of a 2-joint run whose wall force is ``force`` on joint 1."""
    n = force.size
    zeros = np.zeros((n, 2))
    fe = np.column_stack([force, np.zeros(n)])
    qs = zeros if q is None else np.column_stack([q, np.zeros(n)])
    return {"t": np.arange(n) * DT, "fe": fe, "qm": zeros, "qs": qs, "dqm": zeros, "dqs": zeros}


def _ringing(rate: float, seconds: float = 4.0) -> np.ndarray:
    """A 10 N push with a 3 Hz oscillation of 5 N whose envelope is exp(rate t)."""
    t = np.arange(int(seconds / DT)) * DT
    return 10.0 + 5.0 * np.exp(rate * t) * np.sin(2 * np.pi * 3.0 * t)


# --- the verdict -------------------------------------------------------------------------------


def test_a_decaying_oscillation_is_stable_and_a_growing_one_is_not():
    decaying = verdict(_arrays(_ringing(-1.0)))
    assert decaying.stable and decaying.reason == "decayed"
    assert decaying.late < 0.5 * decaying.early  # e^-1 per window
    growing = verdict(_arrays(_ringing(+0.5)))
    assert not growing.stable and growing.reason == "sustained"
    assert growing.late > growing.early
    steady = verdict(_arrays(_ringing(0.0)))  # a limit cycle: it does not decay
    assert not steady.stable and steady.reason == "sustained"


def test_a_slow_decay_is_sustained_and_a_quiet_wall_is_stable_whatever_before():
    slow = verdict(_arrays(_ringing(-0.3)))  # e^-0.3 = 0.74 a window: above decay = 0.5
    assert not slow.stable and slow.reason == "sustained"
    quiet = _ringing(0.0)
    quiet[-1000:] = 10.0 + 0.1 * np.sin(np.arange(1000) * 0.02)  # 0.2 N m below the floor
    assert verdict(_arrays(quiet)).reason == "decayed"


def test_divergence_non_finite_values_and_a_runaway_arm_are_unstable():
    calm = _ringing(-1.0)
    assert verdict(_arrays(calm), diverged=True).reason == "diverged"
    broken = calm.copy()
    broken[1234] = np.nan
    v = verdict(_arrays(broken))
    assert not v.stable and v.reason == "diverged" and math.isnan(v.late)
    runaway = np.linspace(0.0, 4.0, calm.size)  # 4 rad from the start > pi
    v = verdict(_arrays(calm, q=runaway))
    assert not v.stable and v.reason == "bound" and v.excursion == pytest.approx(4.0)


def test_criteria_are_validated_by_name():
    with pytest.raises(ConfigError, match="stability criteria: decay must be in"):
        Criteria(decay=1.5)
    with pytest.raises(ConfigError, match="stability criteria: floor must be a number > 0"):
        Criteria(floor=-1.0)


# --- the k-section, on a made-up rule --------------------------------------------------------


def test_the_log_grid_has_its_ends_and_steps_within_the_tolerance():
    grid = log_grid(100.0, 1e6, 0.1)
    assert grid[0] == 100.0 and grid[-1] == pytest.approx(1e6)
    ratios = np.array(grid[1:]) / np.array(grid[:-1])
    assert np.all(ratios <= 1.1 + 1e-12) and np.allclose(ratios, ratios[0])
    with pytest.raises(ConfigError, match="need 0 < k_lo < k_hi"):
        log_grid(1e6, 100.0, 0.1)


@pytest.mark.parametrize("m", [1, 2, 3, 7])
@pytest.mark.parametrize("boundary", [0, 1, 17, 98, 99])
def test_the_k_section_ends_at_the_last_stable_index(boundary, m):
    n = 100
    known: dict[int, bool] = {}
    rounds = 0
    while todo := next_points(known, n, m):
        assert len(todo) <= max(m, 2) and not set(todo) & set(known)
        known.update({i: i <= boundary for i in todo})
        rounds += 1
    lo, hi = bracket(known, n)
    assert lo == boundary and hi == (boundary + 1 if boundary < n - 1 else None)
    assert rounds <= 1 + math.ceil(math.log(n) / math.log(m + 1))


class RuleExecutor:
    """Runs nothing: a run is stable where ``rule(stiffness)`` says so (no simulation)."""

    def __init__(self, rule, slots: int = 1) -> None:
        self.rule, self.slots, self.name = rule, slots, f"a rule, {slots} slots"
        self.rounds: list[int] = []

    def run(self, tasks, fn):
        self.rounds.append(len(tasks))
        for j, (data, _) in tasks:
            k = data["environment"]["stiffness"]
            stable = self.rule(data["controller"]["name"], data["channel"]["T_m"], k)
            reason = "decayed" if stable else "sustained"
            yield j, {"status": "ok", "verdict": {"stable": stable, "reason": reason}}

    def abort(self) -> None: ...


def test_zwidth_reports_a_bracket_zero_and_at_least_per_pair():
    limits = {("p_d", 0.05): 3e4, ("p_d", 0.5): 50.0, ("wave", 0.05): 1e9, ("wave", 0.5): 2e3}
    ex = RuleExecutor(lambda law, delay, k: k <= limits[(law, delay)], slots=2)
    out = zwidth(["p_d", "wave"], [0.05, 0.5], ex, k_lo=100.0, k_hi=1e6, rtol=0.1, log=print)
    grid, res = out["grid"], out["results"]
    exact = res[("p_d", 0.05)]
    assert exact.relation == EXACT and exact.k <= 3e4 < exact.k_unstable
    assert exact.k_unstable / exact.k == pytest.approx(grid[1] / grid[0])
    assert res[("p_d", 0.5)].relation == BELOW and res[("p_d", 0.5)].k == 0.0
    assert res[("wave", 0.05)].relation == AT_LEAST and res[("wave", 0.05)].k == grid[-1]
    assert res[("p_d", 0.5)].runs == 2 and res[("wave", 0.05)].runs == 2  # the ends decide
    assert out["runs"] == sum(z.runs for z in res.values())
    assert ex.rounds[0] == 8  # round 0: both ends of the 4 pairs
    text = "\n".join(format_table(out))
    assert ">= 1e+06" in text and "p_d" in text


def test_spare_slots_go_to_the_pairs_still_searching():
    ex = RuleExecutor(lambda law, delay, k: k <= 3e4, slots=6)
    out = zwidth(["p_d"], [0.05], ex, k_lo=100.0, k_hi=1e6, rtol=0.01, log=lambda s: None)
    assert max(ex.rounds) == 6  # a 6-section, not a bisection
    bisect = RuleExecutor(lambda law, delay, k: k <= 3e4, slots=1)
    again = zwidth(["p_d"], [0.05], bisect, k_lo=100.0, k_hi=1e6, rtol=0.01, log=lambda s: None)
    assert len(ex.rounds) < len(bisect.rounds)
    assert out["results"][("p_d", 0.05)].k == again["results"][("p_d", 0.05)].k


def test_a_stable_point_above_the_boundary_is_reported():
    ex = RuleExecutor(lambda law, delay, k: k <= 1e3 or 1e4 <= k <= 3e4, slots=8)
    out = zwidth(["p_d"], [0.05], ex, k_lo=100.0, k_hi=1e6, rtol=0.1, log=lambda s: None)
    z = out["results"][("p_d", 0.05)]
    assert z.non_monotonic and z.k <= 1e3 < z.k_unstable  # the lowest boundary


def test_a_failed_run_stops_the_search_naming_it():
    class Failing(RuleExecutor):
        def run(self, tasks, fn):
            for j, _ in tasks:
                yield j, {"status": "failed", "verdict": None, "error": "RuntimeError('x')"}

    with pytest.raises(TeleopError, match=r"z-width p_d at 0.05 s, stiffness 100 N/m: the run"):
        zwidth(["p_d"], [0.05], Failing(None), k_lo=100.0, k_hi=1e6, log=lambda s: None)


# --- one law, one delay, the real wall ---------------------------------------------------------


@pytest.fixture(scope="module")
def pool():
    with PoolExecutor(2) as ex:
        yield ex


@pytest.fixture(scope="module")
def brute(pool) -> int:
    """The brute-force boundary: the last stable index of the 9-point grid before the first
    unstable one, every point run."""
    grid = log_grid(K_LO, K_HI, RTOL)
    data, path = base_document("wall", DURATION, hold=True)
    doc = pair_document(data, path, LAW, DELAY)
    tasks = [(i, (apply(doc, ("environment", "stiffness"), k), path)) for i, k in enumerate(grid)]
    stable = {i: r["verdict"]["stable"] for i, r in pool.run(tasks, stability_point)}
    assert stable[0] and not stable[len(grid) - 1]  # the boundary lies inside the grid
    return min(i for i, s in stable.items() if not s) - 1


def _search(executor):
    return zwidth(
        [LAW],
        [DELAY],
        executor,
        k_lo=K_LO,
        k_hi=K_HI,
        rtol=RTOL,
        duration=DURATION,
        progress=False,
        log=lambda s: None,
    )


def test_the_search_on_a_pool_of_two_finds_the_brute_force_boundary(pool, brute):
    out = _search(pool)
    z = out["results"][(LAW, DELAY)]
    assert z.relation == EXACT and abs(z.index - brute) <= 1
    assert z.runs < len(out["grid"]) and out["runs_per_s"] > 0


def test_the_search_on_a_dask_local_cluster_finds_the_same(pool, brute):
    pytest.importorskip("distributed")
    with make_executor(None, "local") as ex:
        out = _search(ex)
    z = out["results"][(LAW, DELAY)]
    assert z.relation == EXACT and abs(z.index - brute) <= 1
    assert z == _search(pool)["results"][(LAW, DELAY)]  # the runs are deterministic
