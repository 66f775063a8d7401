"""The charts' series (teleop_live/dashboard/plots.py), the force arrows' scale
(dashboard/scene.py) and the commands' answers (dashboard/feedback.py), without a browser."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from teleop_live.dashboard.feedback import CommandFeedback
from teleop_live.dashboard.history import History
from teleop_live.dashboard.plots import (
    STRIP,
    decimate,
    error_series,
    forces_series,
    passivity_series,
    passivity_text,
    xi_series,
)
from teleop_live.dashboard.scene import ArmScene
from teleop_live.engine.kernel.warm import MODE_ENV
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import load_scenario
from teleop_live.wire import commands, schema
from teleop_live.wire.messages import LoopStatus, build_state


def _history(e: np.ndarray, k: float = 0.5, xi: np.ndarray | None = None) -> History:
    """A 1-joint history at 1 kHz: e_m as given, the band [-k, k], ||xi_m|| as given."""
    h = History(1, window=100.0)
    for i, value in enumerate(e):
        h.append(
            {
                "t": i * 1e-3, "em": [float(value)], "es": [0.0], "kam": [k], "kbm": [k],
                "kas": [k], "kbs": [k], "taum": [0.0], "taus": [0.0],
                "xi_norm_m": float(xi[i]) if xi is not None else 0.1, "xi_norm_s": 0.1,
                "recovering": {"m": False, "s": False},
            }
        )  # fmt: skip
    return h


def test_a_one_sample_excursion_is_marked_after_decimation() -> None:
    e = np.zeros(1000)
    e[437] = 0.8  # one sample above k_b = 0.5
    h = _history(e)
    w = decimate(h.window_rows(), h.columns, max_points=50)  # 20 samples per point
    lower, upper, drawn, hi, lo, one, out_lo, rec_lo = error_series(w, "m", 0)
    assert len(drawn) <= 50 and np.all(upper == 0.5) and np.all(lower == -0.5)
    marked = np.flatnonzero(out_lo < 1.0)
    assert len(marked) == 1, marked  # the strip: one point, the one standing for sample 437
    k = marked[0]
    assert w.starts[k] <= 437 <= w.keep[k]
    assert out_lo[k] == pytest.approx(1.0 - STRIP) and np.all(one == 1.0)
    assert hi[k] == pytest.approx(0.8)  # the shading reaches the extreme, not the drawn point
    assert np.all(hi[np.arange(len(hi)) != k] == 0.5) and np.all(lo == -0.5)
    assert np.all(rec_lo == out_lo)  # no recovery: the orange strip has no height


def test_xi_at_one_is_marked() -> None:
    xi = np.full(300, 0.4)
    xi[100:120] = 1.3
    h = _history(np.zeros(300), xi=xi)
    w = decimate(h.window_rows(), h.columns, max_points=300)
    xm, xs, limit, hi, one, out_lo = xi_series(w)
    out = out_lo < 1.0
    assert np.array_equal(np.flatnonzero(out), np.arange(100, 120))
    assert np.all(hi[out] == pytest.approx(1.3)) and np.all(hi[~out] == 1.0)
    assert np.all(limit == 1.0)


def _arrows(npm: float, cap: float, reach: float) -> SimpleNamespace:
    return SimpleNamespace(newtons_per_metre=npm, arrow_cap=cap * reach, reach=reach)


def test_force_arrow_scale_and_cap() -> None:
    scene = _arrows(npm=200.0, cap=0.5, reach=0.75)  # cap 0.375 m
    vec, magnitude, capped = ArmScene.arrow_vector(scene, [20.0, 0.0, 0.0])  # type: ignore[arg-type]
    assert np.allclose(vec, [0.1, 0.0, 0.0]) and magnitude == 20.0 and not capped
    vec, magnitude, capped = ArmScene.arrow_vector(scene, [0.0, 300.0, 400.0])  # type: ignore[arg-type]
    assert magnitude == 500.0 and capped
    assert np.linalg.norm(vec) == pytest.approx(0.375) and np.allclose(vec / 0.375, [0, 0.6, 0.8])
    assert ArmScene.arrow_vector(scene, [0.1, 0.0, 0.0]) is None  # type: ignore[arg-type]
    assert ArmScene.arrow_vector(scene, [np.nan, 0.0, 0.0]) is None  # type: ignore[arg-type]


def test_feedback_matches_answers_to_commands() -> None:
    sent: list[commands.Command] = []
    feedback = CommandFeedback(sent.append)
    seen = []
    feedback.listen("gains", seen.append)
    ok = feedback.send(commands.Gains(gains={"K1": 80.0}), "K1 = 80 1/s")
    bad = feedback.send(commands.Gains(gains={"g1": 1.0}), "g1 = 1")
    assert [c.id for c in sent] == [ok, bad] and feedback.pending == 2
    assert feedback.on_event({"kind": "info", "message": "applied gains", "id": ok}).applied
    refused = feedback.on_event({"kind": "error", "message": "g1 must be in (1, 10]", "id": bad})
    assert refused is not None and not refused.applied
    assert "refused: g1 must be in (1, 10]" in refused.markdown()
    assert "applied K1 = 80 1/s" in seen[0].markdown()
    assert feedback.on_event({"kind": "info", "message": "applied gains", "id": "other"}) is None
    assert feedback.pending == 0


def test_the_state_message_carries_the_forces_and_the_passivity_observer(monkeypatch) -> None:
    """On the wall preset in contact: the state's ||F_h||, ||F_e|| are the norms of its fh,
    fe; po_m, po_s the observer's sums; the history keeps them for the charts."""
    monkeypatch.setenv(MODE_ENV, "interpret")  # the same numbers, no compile: a short run
    sim = Simulation(load_scenario("wall").with_controller("p_d"))
    for _ in range(1400):  # in contact from ~1.2 s
        sim.step()
        sim.passivity.observe()  # as the live loop does
    msg = schema.decode(schema.encode(build_state(sim, LoopStatus())))
    assert msg["fh_norm"] == pytest.approx(float(np.linalg.norm(msg["fh"])), rel=1e-12)
    assert msg["fe_norm"] == pytest.approx(float(np.linalg.norm(msg["fe"])), rel=1e-12)
    assert msg["fe_norm"] > 0.5 and msg["fh_norm"] > 0.5  # the hand pushes, the wall pushes back
    assert (msg["po_m"], msg["po_s"]) == (sim.passivity.po_m, sim.passivity.po_s)
    assert msg["po_m"] > 0.1 and msg["po_s"] < 0.0
    h = History(2, window=10.0)
    h.append(msg)
    h.append({**msg, "t": msg["t"] + 0.01})
    w = decimate(h.window_rows(), h.columns, max_points=10)
    fh, fe = forces_series(w)
    assert fh[-1] == msg["fh_norm"] and fe[-1] == msg["fe_norm"]
    po_m, po_s, total, zero, edge = passivity_series(w)
    assert (po_m[-1], po_s[-1]) == (msg["po_m"], msg["po_s"]) and total[-1] > 0.0
    assert np.all(zero == 0.0) and np.all(edge == 0.0)  # energy in: nothing shaded


def test_energy_the_loop_made_is_shaded_after_decimation() -> None:
    """One sample whose sum PO_m + PO_s is below 0 is shaded down to its value, on the point
    that stands for it; the line of values says so."""
    h = History(1, window=100.0)
    for i in range(1000):
        po_s = -0.3 if i == 612 else -0.1
        h.append({"t": i * 1e-3, "po_m": 0.2, "po_s": po_s, "fh_norm": 1.0, "fe_norm": 0.5})
    w = decimate(h.window_rows(), h.columns, max_points=50)
    *_, edge = passivity_series(w)
    marked = np.flatnonzero(edge < 0.0)
    assert len(marked) == 1 and w.starts[marked[0]] <= 612 <= w.keep[marked[0]]
    assert edge[marked[0]] == pytest.approx(-0.1)
    assert passivity_text(0.2, -0.1) == "now: PO_m 0.2 J · PO_s -0.1 J · sum 0.1 J"
    assert passivity_text(0.2, -0.3).endswith("sum -0.1 J **< 0: the loop made energy**")
    assert passivity_text(float("nan"), 0.0) == "now: -"
