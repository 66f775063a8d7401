"""The law in practice (docs/findings.md, "The law in practice"): the fed-forward share, the
hand the reaching gains hold, the Cartesian hand, and what run says about the arm."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from teleop_live.cli import main
from teleop_live.controllers.base import ControlInput
from teleop_live.controllers.proposed import (
    FF_PRACTICE,
    REF_LAG_PRACTICE,
    ProposedController,
    SlidingGains,
)
from teleop_live.engine.simulation import Simulation
from teleop_live.maths.reaching import hold_gains, holding_accel
from teleop_live.spec.scenario import HumanSection, load_scenario, scenario_from_dict

URDF = Path(__file__).parent / "urdf"


def _input(rng: np.random.Generator, n: int = 2) -> ControlInput:
    def r(scale: float = 0.3) -> np.ndarray:
        return rng.uniform(-scale, scale, (2, n))

    k = np.full((2, n), 0.5)
    e = r(0.2)
    M = np.stack([np.array([[0.5, 0.1], [0.1, 0.3]])] * 2)
    return ControlInput(
        0.0, r(), r(), r(), r(), r(), r(2.0), e, r(), k, np.zeros((2, n)), np.zeros((2, n)),
        e / k, r(), M=M, h=r(),
    )  # fmt: skip


@pytest.mark.parametrize("c", [0.0, 0.25, 0.5])
def test_the_fed_forward_share_takes_c_of_the_other_arms_acceleration(c):
    """tau(c) = tau(1) - (1 - c) M_o q''_other: the only change the share makes to (16)."""
    gains = SlidingGains(Gamma=1e-12, Pi=1e-12, hold=0.0)
    rng = np.random.default_rng(1)
    inp = _input(rng)
    full = ProposedController(dataclasses.replace(gains, ff_gain=1.0), 2, 1e-3).torque(inp)
    part = ProposedController(dataclasses.replace(gains, ff_gain=c), 2, 1e-3).torque(inp)
    expect = full - (1.0 - c) * np.einsum("sij,sj->si", inp.M, inp.ddq_d)
    np.testing.assert_allclose(part, expect, rtol=1e-12, atol=1e-12)


def test_the_paper_presets_keep_the_law_as_written_and_the_others_practice():
    for preset in ("paper_sim", "paper_exp_200ms", "paper_exp_600ms"):
        g = load_scenario(preset).gains_for("proposed")
        assert g.ff_gain == 1.0 and g.hold == 0.0 and g.net_accel == 1.0, preset
        assert g.ref_lag == 0.0, preset
    for preset in ("so101", "ur5_600ms"):  # arms with friction: half the share fed forward
        g = load_scenario(preset).gains_for("proposed")
        assert g.ff_gain == FF_PRACTICE and g.hold > 0.0 and g.net_accel == 0.0
    own = scenario_from_dict({"robot": {"urdf": "ur5e.urdf"}}).gains_for("proposed")
    assert own.ff_gain == 1.0 and own.hold > 0.0  # a frictionless model: (16)'s share, the hold
    assert own.net_accel == 0.0 and load_scenario("sandbox").gains_for("proposed").net_accel == 0.0
    for sc in (own, *(load_scenario(p).gains_for("proposed") for p in ("sandbox", "so101"))):
        assert sc.ref_lag == REF_LAG_PRACTICE


def _flips(tau: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Sign flips of the step-to-step change of each joint's torque, per second."""
    d = np.sign(np.diff(tau, axis=0))
    return ((d[1:] * d[:-1]) < 0).sum(axis=0) / (t[-1] - t[0])


def test_the_sandbox_as_shipped_does_not_chatter():
    """The demo motion for 12 s: after 2 s the step-to-step change of every joint's torque
    flips sign at most 30 times a second (336 and 437 with the network reading q'' as (4)
    writes it, measured here too), inside the envelope with no recovery."""
    from teleop_live.run.runner import simulate

    sc = load_scenario("sandbox").with_duration(12.0)
    flips = {}
    for a in (0.0, 1.0):
        g = dataclasses.replace(sc.gains_for("proposed"), net_accel=a)
        sim, rec, err = simulate(dataclasses.replace(sc, gains={**sc.gains, "proposed": g}))
        assert err is None
        arr = rec.arrays()
        late = arr["t"] > 2.0
        flips[a] = [_flips(arr[f"tau{side}"][late], arr["t"][late]) for side in ("m", "s")]
        if a == 0.0:
            assert list(rec.meta["recoveries"]) == [0, 0]
            for side in ("m", "s"):
                assert np.linalg.norm(arr[f"xi{side}"], axis=1).max() < 1.0
    print(
        f"\nsandbox sign flips a second (master, slave): net_accel 0 {flips[0.0]}, 1 {flips[1.0]}"
    )
    assert max(f.max() for f in flips[0.0]) <= 30.0
    assert min(f.max() for f in flips[1.0]) > 100.0  # the loop through q'' is what chattered


def test_the_network_without_q_dd_does_not_read_the_acceleration():
    """net_accel = 0: the torque does not move with the own sampled q'' (the one-step loop
    tau_k = f(tau_(k-1)) through q'' is open); at 1 it does, through the trained network."""
    rng = np.random.default_rng(3)
    inp = _input(rng)
    other = dataclasses.replace(inp, ddq=inp.ddq + 1.0)
    for a, moves in ((0.0, False), (1.0, True)):
        law = ProposedController(SlidingGains(net_accel=a, hold=0.0), 2, 1e-3)
        law.W[:] = rng.normal(0.0, 1.0, law.W.shape)  # a network that has learned something
        z = law.z.copy()
        first = law.torque(inp)
        law.z[:] = z
        second = law.torque(other)
        assert np.allclose(first, second, rtol=0, atol=1e-12) is not moves, a


def _limit(sim: Simulation) -> np.ndarray:
    return np.full(sim.n, sim.torque_limit) if sim.torque_limit > 0 else sim.effort_limit[0]


def test_so101_as_shipped_no_longer_echoes_its_start():
    """(16) as written saturates the servos every 200 ms for the whole run (the start's burst
    circulating through both delays); with the share, after 2 s the torque stays under half
    the servos' limit and nothing recovers."""
    sim = Simulation(load_scenario("so101"))
    rows = np.array([sim.step().copy() for _ in range(int(20.0 / sim.dt))])
    lay, t = sim.layout, rows[:, 0]
    late = t > 2.0
    peak = max(np.abs(rows[late, lay["taum"]]).max(), np.abs(rows[late, lay["taus"]]).max())
    print(f"\nso101 peak torque after 2 s: {peak:.3f} N m (limit {_limit(sim).min()})")
    assert peak < 0.5 * _limit(sim).min()
    assert sim.recoveries.tolist() == [0, 0]


def test_so101_a_released_push_dies_within_two_round_trips():
    """1 N m on every joint of the master for 0.3 s, then let go (the arms otherwise at rest):
    two round trips later the torque differs from the one that held the arms before the push
    by less than a quarter of the limit."""
    sc = load_scenario("so101")
    change, sim = _released_push(sc, np.ones(6))
    print(f"\nso101 torque change two round trips after the release: {change:.3f} N m")
    assert change < 0.25 * _limit(sim).min()
    assert sim.recoveries.tolist() == [0, 0]


def _released_push(sc, force: np.ndarray) -> tuple[float, Simulation]:
    """``force`` on the master for 0.3 s at t = 4 s, then let go, the arms otherwise at rest:
    the largest change of either arm's torque, two round trips after the release and up to
    t = 10 s, from the torque that held them before the push."""
    sim = Simulation(dataclasses.replace(sc, human=HumanSection()))
    rt = sc.channel.T_m.value + sc.channel.T_s.value
    t0, t1 = 4.0, 4.3
    rows = []
    for _ in range(int(10.0 / sim.dt)):
        sim.set_human_force(force if t0 <= sim.t < t1 else np.zeros(sim.n))
        rows.append(sim.step().copy())
    R = np.array(rows)
    t, lay = R[:, 0], sim.layout
    rest = np.searchsorted(t, t0) - 1
    after = t >= t1 + 2 * rt
    change = max(
        np.abs(R[after][:, lay[key]] - R[rest, lay[key]]).max() for key in ("taum", "taus")
    )
    return float(change), sim


def test_the_sandbox_a_released_push_dies_within_two_round_trips():
    """[20, 10] N m on the master for 0.3 s: with the reference lag (as shipped) the arms come
    to rest together and, two round trips after the release, the torque is within a quarter
    of the limit of the one that held them; with the errors of (7) as written the arms keep
    swinging in turn (a motion of period T_m + T_s that e = q - q_other(t - T) does not see)."""
    sc = load_scenario("sandbox")
    push = np.array([20.0, 10.0])
    shipped, sim = _released_push(sc, push)
    g = dataclasses.replace(sc.gains_for("proposed"), ref_lag=0.0)
    written, _ = _released_push(dataclasses.replace(sc, gains={**sc.gains, "proposed": g}), push)
    quarter = 0.25 * sim.torque_limit
    print(f"\nsandbox torque change two round trips after the release: {shipped:.3f} N m "
          f"(ref_lag {sc.gains_for('proposed').ref_lag} s), {written:.3f} (0, (7) as written); "
          f"a quarter of the limit is {quarter}")  # fmt: skip
    assert shipped < quarter
    assert sim.recoveries.tolist() == [0, 0]
    assert written > quarter  # what the lag removes


def test_the_reference_lag_is_a_first_order_lag_of_the_delivered_position():
    """The master's reference r = q - e and its rate r' = q' - e', from its recording, obey
    beta r' + r = q_s(t - T_s), with q_s read from the recording itself, and r' is the
    finite difference of r to O(dt / beta); at beta = 0 r is q_s(t - T_s) exactly."""
    from teleop_live.run.runner import simulate

    base = load_scenario("sandbox").with_duration(3.0)
    dt = base.sim.dt
    lag = round(base.channel.T_s.value / dt)
    for beta in (0.0, 0.1):
        g = dataclasses.replace(base.gains_for("proposed"), ref_lag=beta)
        _, rec, err = simulate(dataclasses.replace(base, gains={**base.gains, "proposed": g}))
        assert err is None
        a = rec.arrays()
        r, rate = (a["qm"] - a["em"])[lag:], (a["dqm"] - a["dem"])[lag:]
        delivered = a["qs"][:-lag]  # q_s(t - T_s)
        if beta == 0.0:
            np.testing.assert_allclose(r, delivered, rtol=0, atol=1e-14)
            continue
        np.testing.assert_allclose(beta * rate + r, delivered, rtol=0, atol=1e-12)
        fd = np.diff(r, axis=0) / dt
        # r steps exactly on the held q_d: its difference is r' (1 - dt / (2 beta) + ...)
        np.testing.assert_allclose(fd, rate[:-1], rtol=dt / beta, atol=1e-12)
        assert np.abs(r - delivered).max() > 1e-3  # it lags


def test_the_holding_acceleration_grows_with_the_gains_and_the_envelope():
    g = SlidingGains()
    base = holding_accel(g.K1, g.a1, g.a2, g.g1, g.g2, g.mu, 0.05, 1e-3)
    assert base == pytest.approx(0.05 * g.K1 * 3.96, rel=0.05)  # lambda near |xi| = 0.99
    assert holding_accel(2 * g.K1, g.a1, g.a2, g.g1, g.g2, g.mu, 0.05, 1e-3) > base
    assert holding_accel(g.K1, 3 * g.a1, 3 * g.a2, g.g1, g.g2, g.mu, 0.05, 1e-3) > base
    assert holding_accel(g.K1, g.a1, g.a2, g.g1, g.g2, g.mu, 0.1, 1e-3) > base


def test_hold_gains_raise_only_what_the_arm_needs():
    g = SlidingGains()
    heavy = np.stack([np.diag([2.0, 1.0])] * 2)
    kept = hold_gains(g, 0.2, heavy, 0.05, 1e-3, None)
    assert not kept.raised and kept.holds and (kept.K1, kept.a1) == (g.K1, g.a1)
    light = np.stack([np.diag([0.02, 0.004])] * 2)  # 0.2 N m on 0.004 kg m^2: 50 rad/s^2
    raised = hold_gains(g, 0.2, light, 0.05, 1e-3, None)
    assert raised.raised and raised.holds and raised.need == pytest.approx(50.0)
    assert raised.K1 >= g.K1 and raised.a1 >= g.a1 and (raised.K1, raised.a1) != (g.K1, g.a1)
    assert raised.capacity.min() >= 0.2 * 0.99
    wrist = np.stack([np.diag([0.02, 3e-4])] * 2)  # the UR5e's last joint: 670 rad/s^2
    steep = hold_gains(g, 0.2, wrist, 0.05, 1e-3, None)
    assert steep.holds and steep.K1 <= 0.25 / 1e-3 and steep.a1 > 10 * g.a1, steep
    tiny = np.stack([np.diag([0.02, 3e-5])] * 2)  # beyond what a 1 kHz loop holds
    short = hold_gains(g, 0.2, tiny, 0.05, 1e-3, None)
    assert not short.holds and not short.raised
    assert "cannot hold" in short.note(0.2)
    limited = hold_gains(g, 0.2, heavy, 0.05, 1e-3, np.full((2, 2), 0.1))
    assert limited.capacity.max() <= 0.1


def test_a_light_arm_gets_gains_that_hold_the_hand_and_says_so(capsys):
    """The gains in the step are the raised ones (the law's packed K1), and run prints them."""
    sc = scenario_from_dict(
        {"robot": {"urdf": str(URDF / "locked_fingers.urdf")}, "scenario": {"duration": 0.2}}
    )
    sim = Simulation(sc)
    held = sim.controller.holding()
    assert held is not None
    p = sim.controller.params()[0]
    assert p[5] == held.K1 and p[0] == held.a1  # K1 and a1 of the packed parameters
    notes = sim.notes()
    assert any(n.startswith("locked off the chain") for n in notes), notes
    assert any(n.startswith("proposed: ") and "N m" in n for n in notes), notes


@pytest.mark.parametrize(
    "human",
    [
        {"kind": "sine", "force": [0.2] * 6, "frequency": 0.5},  # every joint
        {"kind": "cartesian_sine", "force": [5.0, 0.0, 0.0], "frequency": 0.5},  # the handle's
    ],
    ids=["joint", "cartesian"],
)
def test_the_ur5e_urdf_alone_holds_a_hand_by_the_law(human):
    """The UR5e's URDF and nothing else (default gains, no friction), 0.3 s each way, a
    person's sine on the master for 20 s: the law raises its reaching gains (the last wrist
    joint is 3e-4 kg m^2: 0.2 N m there is 670 rad/s^2) and holds the envelope with no
    recovery; the slave follows inside its own."""
    from teleop_live.run.runner import simulate

    sc = scenario_from_dict(
        {
            "scenario": {"name": "ur5e_hand", "duration": 20.0},
            "robot": {"urdf": str(Path(__file__).parents[1] / "urdf" / "ur5e.urdf")},
            "channel": {"T_m": 0.3, "T_s": 0.3},
            "human": human,
        }
    )
    sim, rec, err = simulate(sc)
    assert err is None
    held = sim.controller.holding()
    assert held is not None and held.holds and held.raised, held
    a = rec.arrays()
    assert list(rec.meta["recoveries"]) == [0, 0]  # master, slave
    peak = {side: np.linalg.norm(a[f"xi{side}"], axis=1).max() for side in ("m", "s")}
    assert peak["m"] < 1.0 and peak["s"] < 1.0, peak
    assert np.abs(a["fh"]).max() > 0.1 and peak["m"] > 0.01, peak  # the hand pushed the master


def test_run_prints_what_it_locked_and_what_the_gains_hold(tmp_path, capsys):
    path = tmp_path / "arm.toml"
    path.write_text(
        f'[robot]\nurdf = "{URDF / "locked_fingers.urdf"}"\n[scenario]\nduration = 0.1\n',
        encoding="utf-8",
    )
    assert main(["run", str(path)]) == 0
    err = capsys.readouterr().err
    assert "locked off the chain" in err and "proposed: " in err, err


@pytest.mark.parametrize("kind", ["cartesian", "cartesian_sine"])
def test_a_cartesian_hand_is_the_jacobian_transpose_of_its_force(kind):
    sc = load_scenario("ur5_600ms").with_duration(1.0)
    f = np.array([5.0, -3.0, 2.0])
    sc = dataclasses.replace(sc, human=HumanSection(kind=kind, force=tuple(f), frequency=0.5))
    sim = Simulation(sc)
    for _ in range(300):
        row = sim.step()
    t, q = row[0], row[sim.layout["qm"]]
    J = sim.nominal[0].ee_jacobian(q)
    scale = np.sin(2 * np.pi * 0.5 * t) if kind == "cartesian_sine" else 1.0
    np.testing.assert_allclose(row[sim.layout["fh"]], scale * J.T @ f, rtol=1e-9, atol=1e-9)
    assert np.abs(row[sim.layout["fh"]]).max() > 0.1


def test_a_cartesian_kind_needs_three_components():
    from teleop_live.core.errors import ConfigError

    with pytest.raises(ConfigError, match="3 components"):
        scenario_from_dict({"human": {"kind": "cartesian", "force": [1.0, 2.0]}})


def test_the_floor_at_rest_is_the_barrier_floor():
    """reaching.rest_floor (vectorised, for the gains search) against barrier.barrier_floor."""
    from teleop_live.maths.barrier import barrier_floor
    from teleop_live.maths.reaching import X_GRID, rest_floor
    from teleop_live.maths.surface import dlam, lam

    for K1, a in ((100.0, 2.0), (250.0, 12.0)):
        floors, lams = rest_floor(X_GRID, K1, a, a, 1.5, 0.6, 0.05, 1e-3)
        for x, fl, lx in zip(X_GRID, floors, lams, strict=True):
            s = np.array([lam(x, a, a, 1.5, 0.6, 0.05)])
            dl = np.array([dlam(x, a, a, 1.5, 0.6, 0.05)])
            ref = barrier_floor(np.array([x]), np.zeros(1), s, dl, K1, 1e-3)
            assert fl == pytest.approx(ref, rel=1e-12) and lx == pytest.approx(s[0], rel=1e-12)


def test_the_gains_tab_switches_each_practice_option_and_says_which_are_on() -> None:
    import viser
    from test_dashboard_support import free_port

    from teleop_live.dashboard.feedback import CommandFeedback
    from teleop_live.dashboard.gains import GainsPanel
    from teleop_live.wire import commands
    from teleop_live.wire.messages import build_info

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    sent: list[commands.Command] = []
    try:
        info = build_info(Simulation(load_scenario("so101")), 1.0)
        panel = GainsPanel(server, CommandFeedback(sent.append), info)
        assert set(panel.switches) == {"ff_gain", "hold", "net_accel", "ref_lag"}
        assert all(box.value for box in panel.switches.values())
        assert (
            panel.practice.content.startswith("practice on: ")
            and "ff_gain = 0.5" in panel.practice.content
        )
        assert "hold = 0.2 N m" in panel.practice.content
        assert "net_accel = 0" in panel.practice.content
        assert "ref_lag = 0.1 s" in panel.practice.content
        panel.switches["net_accel"].value = False  # (4)'s input: the acceleration in
        panel._on_switch("net_accel")
        assert sent[-1].gains == {"net_accel": 1.0}
        panel.switches["ff_gain"].value = False  # a person unticks it
        panel._on_switch("ff_gain")
        assert isinstance(sent[-1], commands.Gains) and sent[-1].gains == {"ff_gain": 1.0}
        panel.switches["hold"].value = True
        panel._on_switch("hold")
        assert sent[-1].gains == {"hold": 0.2}
        panel.switches["ff_gain"].value = True  # on again: the practice value, not the default
        panel._on_switch("ff_gain")
        assert sent[-1].gains == {"ff_gain": 0.5}
        paper = build_info(Simulation(load_scenario("paper_sim")), 1.0)
        panel.sync(paper)
        assert not any(box.value for box in panel.switches.values())
        assert panel.practice.content == "the law as written (no practice option on)"
        p_d = {**paper, "controller": "p_d"}
        panel.sync(p_d)
        assert panel.switches == {} and panel.practice is None  # P+d has no practice option
    finally:
        server.stop()


def test_the_gains_follow_live_changes_of_the_envelope_and_the_limit():
    """A narrower envelope asks more of the reaching gains; a lower torque limit caps what a
    joint holds: the law's context (and so its packed gains) follows both commands."""
    sc = scenario_from_dict(
        {"robot": {"urdf": str(URDF / "locked_fingers.urdf")}, "scenario": {"duration": 1.0}}
    )
    sim = Simulation(sc)
    before = sim.controller.holding()
    assert before is not None
    sim.set_envelope(k_inf=0.02)
    narrow = sim.controller.holding()
    assert narrow is not None and narrow.need == before.need
    assert sim.controller.context.k_inf.min() == pytest.approx(0.02)
    assert (narrow.K1, narrow.a1) >= (before.K1, before.a1) and narrow.accel != before.accel
    sim.set_torque_limit(0.05)
    limited = sim.controller.holding()
    assert limited is not None and limited.capacity.max() <= 0.05
