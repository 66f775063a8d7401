"""The parts of issue 22 that need no browser: what scales with the arm, the drift sentence,
the warnings' book, the joint selector's choices, the framing, the split deployment's
disabled controls."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from teleop_live.dashboard.history import History
from teleop_live.dashboard.motion import drift_note
from teleop_live.dashboard.plots import JOINT_COLORS, PlotPanel, joint_color, joint_groups
from teleop_live.dashboard.scaling import fh_span, limits_in_force, limits_text, slider_step
from teleop_live.dashboard.scene import FOV_Y, frame_points
from teleop_live.dashboard.status import WarningBook, format_status

SO101 = {"n": 6, "torque_limit": None, "effort_limits": {"master": [2.94] * 6, "slave": [2.94] * 6}}


def test_limits_and_fh_span_follow_the_arm() -> None:
    assert limits_in_force(SO101) == [2.94] * 6
    assert fh_span(SO101) == [2.94] * 6
    assert "URDF's effort limits" in limits_text(SO101) and "2.94" in limits_text(SO101)
    capped = {**SO101, "torque_limit": 30.0}
    assert limits_in_force(capped) == [30.0] * 6 and "30 N m on every joint" in limits_text(capped)
    bare = {"n": 2, "torque_limit": None, "effort_limits": {"master": [None, 5.0]}}
    assert limits_in_force(bare) == [None, 5.0] and fh_span(bare) == [20.0, 5.0]
    assert slider_step(2.94) == pytest.approx(0.05) and slider_step(150.0) == pytest.approx(2.0)


def _history(qm, qs, em=0.001, fh=0.0, rate=60.0, seconds=3.0) -> History:  # noqa: ANN001
    h = History(2, 10.0)
    for k in range(int(seconds * rate)):
        t = k / rate
        h.append(
            {
                "t": t,
                "qm": list(qm(t)),
                "qs": list(qs(t)),
                "em": [em, em],
                "es": [em, em],
                "fh": [fh, fh],
            }
        )
    return h


def test_drift_note_says_what_the_errors_cannot_see() -> None:
    sag = _history(lambda t: (0.4 - 0.05 * t, 0.6), lambda t: (0.4 - 0.05 * t, 0.6))
    note = drift_note(sag.window_rows(), sag.columns, 2)
    assert note is not None and note.startswith("arms drifting together") and "common mode" in note
    swing = _history(
        lambda t: (0.46 + 0.16 * np.sin(np.pi * t), 0.38),
        lambda t: (0.46 - 0.16 * np.sin(np.pi * t), 0.38),
    )
    note = drift_note(swing.window_rows(), swing.columns, 2)
    assert note is not None and note.startswith("arms swinging unforced"), note
    pushed = _history(lambda t: (0.4 - 0.05 * t, 0.6), lambda t: (0.4 - 0.05 * t, 0.6), fh=1.0)
    assert drift_note(pushed.window_rows(), pushed.columns, 2) is None  # someone pushes
    seen = _history(lambda t: (0.4 - 0.05 * t, 0.6), lambda t: (0.4, 0.6), em=0.05)
    assert drift_note(seen.window_rows(), seen.columns, 2) is None  # e shows it
    still = _history(lambda t: (0.4, 0.6), lambda t: (0.4, 0.6))
    assert drift_note(still.window_rows(), still.columns, 2) is None


def test_start_up_lag_is_summarised_once_and_other_warnings_listed() -> None:
    book = WarningBook()
    lag = {"kind": "warning", "message": "loop fell behind by 210 ms; dropped 159 steps (x)"}
    assert book.add(lag, 0.3, 0.0) and book.add({**lag, "message": lag["message"]}, 1.0, 0.1)
    book.add({"kind": "warning", "message": "loop fell behind by 90 ms; dropped 12 steps"}, 40.0, 1)
    book.add({"kind": "warning", "message": "loop fell behind by 95 ms; dropped 13 steps"}, 41.0, 2)
    assert not book.add({"kind": "info", "message": "applied pause"}, 41.0, 2)
    lines = book.lines(3.0)
    assert len(lines) == 2
    assert "warning (2x): loop fell behind by 95 ms" in lines[0]
    assert "start-up" in lines[1] and "210 ms" in lines[1] and "318 steps" in lines[1]
    assert book.lines(100.0)[-1].count("start-up") == 1  # the listed one expired, not this
    book.restarted(50.0)
    book.restarted(0.1)  # a reset: the start-up starts afresh
    assert book.lines(100.0) == []
    text = format_status({"t": 1.0}, True, True, {"kind": "warning", "message": "x"}, None, [], [])
    assert "last warning" not in text


def test_joint_selector_and_colours() -> None:
    assert joint_groups(2) == [("all", (0, 1))]
    groups = joint_groups(6)
    assert groups[:2] == [("joints 1-3", (0, 1, 2)), ("joints 4-6", (3, 4, 5))]
    assert ("joint 5", (4,)) in groups
    assert len(set(JOINT_COLORS)) == len(JOINT_COLORS) and joint_color(8) == joint_color(0)


def test_frame_points_keeps_every_point_inside_the_view() -> None:
    rng = np.random.default_rng(3)
    offsets = {"master": np.array([0.0, -0.4, 0.0]), "slave": np.array([0.0, 0.4, 0.0])}
    points = rng.uniform(-0.5, 0.5, (40, 3)) + np.array([0.3, 0.0, 0.3])
    for aspect in (0.6, 1.0, 1.6):
        position, look_at = frame_points(points, offsets, aspect, FOV_Y, fill=0.8)
        forward = (look_at - position) / np.linalg.norm(look_at - position)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        rel = points - position
        depth = rel @ forward
        tan = np.tan(np.radians(FOV_Y) / 2)
        sx, sy = (rel @ right) / depth / (tan * aspect), (rel @ up) / depth / tan
        assert np.abs(sx).max() <= 0.8 + 1e-6 and np.abs(sy).max() <= 0.8 + 1e-6
        assert max(np.abs(sx).max(), np.abs(sy).max()) == pytest.approx(0.8, abs=1e-3)


def test_positions_follow_the_joint_selector() -> None:
    """On a 6-joint arm the positions chart shows the selected joints, series and data
    alike, and both selectors show the choice."""
    server = viser.ViserServer(port=0, verbose=False)
    try:
        plots = PlotPanel(server, 6, 50)
        assert len(plots.selectors) == 2
        history = History(6, 10.0)
        for k in range(20):
            history.append(
                {
                    "t": k * 0.01,
                    "qm": [0.1 * j for j in range(6)],
                    "qs": [-0.1 * j for j in range(6)],
                }
            )
        assert plots.update(history)
        positions = next(c for c in plots.charts if c.selected).handle
        labels = [s["label"] for s in positions.series[1:]]
        assert labels == [f"q{j} {side}" for j in (1, 2, 3) for side in ("master", "slave")]
        assert len(positions.data) == 7
        plots.selectors[0].value = "joint 5"  # the person's choice, above the positions
        assert [s["label"] for s in positions.series[1:]] == ["q5 master", "q5 slave"]
        assert len(positions.data) == 3
        np.testing.assert_allclose(positions.data[1], 0.4)
        np.testing.assert_allclose(positions.data[2], -0.4)
        assert plots.selectors[1].value == "joint 5" and plots.shown_joints == (4,)
        torques = [c for c in plots.charts if c.joint is not None]
        assert [c.joint for c in torques if c.handle.visible] == [4]
        plots.selectors[1].value = "joints 4-6"  # above the torques
        assert plots.selectors[0].value == "joints 4-6"
        assert len(positions.series) == 7 and len(positions.data) == 7
        assert plots.update(history)
        np.testing.assert_allclose(positions.data[5], 0.5)
    finally:
        server.stop()


def test_grab_zone_covers_the_end_effectors_recent_path() -> None:
    """The zone's centre lags the end effector; its radius grows (up to ZONE_GROWTH times)
    to hold where the end effector was over the last ZONE_MEMORY s, and shrinks back when
    the arm is still."""
    from teleop_live.dashboard.handle import ZONE_GROWTH, ZONE_MEMORY, DragHandle

    server = viser.ViserServer(port=0, verbose=False)
    try:
        handle = DragHandle(server, lambda _: None, np.zeros(3), 50.0, lambda: 200.0,
                            zone_radius=0.1)  # fmt: skip
        assert handle.zone is not None
        path = [(k / 40, np.array([0.3 + 0.1 * np.sin(2 * k / 40), 0.0, 0.2])) for k in range(120)]
        for now, ee in path:
            handle._follow_zone(ee, now)
            radius = 0.1 * float(np.mean(handle.zone.scale))
            centre = np.asarray(handle.zone.position)
            recent = [p for t, p in path if now - ZONE_MEMORY <= t <= now]
            reach = max(float(np.linalg.norm(p - centre)) for p in recent)
            assert radius >= min(reach, (ZONE_GROWTH - 0.5) * 0.1) - 1e-3, (now, radius, reach)
        assert float(np.mean(handle.zone.scale)) > 1.2  # it grew while the arm moved
        still = path[-1][1]
        for k in range(200):  # 5 s still
            handle._follow_zone(still, path[-1][0] + (k + 1) / 40)
        assert float(np.mean(handle.zone.scale)) == pytest.approx(1.0, abs=0.03)
        np.testing.assert_allclose(handle.zone.position, still, atol=1e-3)
    finally:
        server.stop()
