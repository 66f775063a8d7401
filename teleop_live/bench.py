"""Step cost of every controller against the bare pinocchio loop (``teleop-live bench``,
:mod:`teleop_live.cli.bench`).

The *bare loop* is what product.md names: M, C, G and forward dynamics of both arms, nothing
else (``crba``, ``computeCoriolisMatrix``, ``computeGeneralizedGravity``, ``aba``, twice).
Every figure is measured in the same run, interleaved, best of several repeats (the machine
is shared: ratios are what to read, not absolute microseconds). ``bench live`` measures the
live server (see :mod:`teleop_live.live.benchlive`).
"""

from __future__ import annotations

import cProfile
import dataclasses
import io
import pstats
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from teleop_live.controllers import REGISTRY
from teleop_live.robot import RobotModel
from teleop_live.scenario import URDF_DIR, InitialSection, PlantSection, RobotSection, load_scenario
from teleop_live.sim import Simulation

TARGET_RATIO = 3.0
STRETCH_RATIO = 2.0
#: The arms measured: the paper's two and the two 6-DOF presets' (SO-101, UR5e).
ARMS = ("planar_2dof", "phantom_3dof", "so101", "ur5e")


def chain_urdf(n: int) -> str:
    """A serial arm of n revolute joints (alternating pitch and yaw axes), for the growth test."""
    links = ['<link name="base_link"/>']
    parent = "base_link"
    for j in range(n):
        axis = "0 -1 0" if j % 2 == 0 else "0 0 1"
        offset = "0 0 0" if j == 0 else "0.2 0 0"
        links.append(
            f'<joint name="j{j + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="l{j + 1}"/><origin xyz="{offset}"/><axis xyz="{axis}"/>'
            f'<limit lower="-3" upper="3" effort="50" velocity="10"/></joint>'
            f'<link name="l{j + 1}"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>'
            f'<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>'
            f"</inertial></link>"
        )
        parent = f"l{j + 1}"
    return f'<robot name="chain{n}">{"".join(links)}</robot>'


class BareLoop:
    """M, C, G and forward dynamics of both arms, nothing else."""

    def __init__(self, urdf: Path) -> None:
        self.arms = [RobotModel.from_urdf(urdf) for _ in range(2)]
        n = self.arms[0].n
        rng = np.random.default_rng(0)
        self.q = rng.uniform(-1, 1, (64, n))
        self.dq = rng.uniform(-1, 1, (64, n))
        self.tau = np.zeros(n)
        self.i = 0

    def step(self) -> None:
        i = self.i = (self.i + 1) & 63
        q, dq, tau = self.q[i], self.dq[i], self.tau
        for arm in self.arms:
            m, d = arm.model, arm.data
            pin.crba(m, d, q)
            pin.computeCoriolisMatrix(m, d, q, dq)
            pin.computeGeneralizedGravity(m, d, q)
            pin.aba(m, d, q, dq, tau)


#: Arms measured in their own preset (its armature, friction and gains), not paper_sim's.
PRESET_OF = {"so101": "so101", "ur5e": "ur5_600ms"}


def _scenario(urdf: Path, controller: str):
    preset = PRESET_OF.get(urdf.stem)
    if preset is not None:
        return load_scenario(preset).with_controller(controller).with_duration(1e6)
    sc = load_scenario("paper_sim")
    n = RobotModel.from_urdf(urdf).n
    q_m = tuple(0.3 + 0.05 * j for j in range(n))
    q_s = tuple(0.2 + 0.05 * j for j in range(n))
    return dataclasses.replace(
        sc.with_controller(controller).with_duration(1e6),
        robot=RobotSection(urdf=str(urdf)),
        initial=InitialSection(q_m=q_m, q_s=q_s),
        human=dataclasses.replace(sc.human, kind="none"),
        plant=PlantSection(
            mass_scale=(1.2,), inertia_scale=(1.2,), length_scale=(1.02,),
            viscous=(0.1,), coulomb=(0.05,), disturbance=(0.1,),
        ),
    )  # fmt: skip


def _time(fn, steps: int) -> float:
    """Microseconds per call of fn over ``steps`` calls."""
    t0 = time.perf_counter()
    for _ in range(steps):
        fn()
    return (time.perf_counter() - t0) / steps * 1e6


def measure(urdf: Path, controllers: list[str], steps: int, repeats: int) -> dict[str, float]:
    """Best-of-repeats microseconds per step: 'bare' and each controller, interleaved."""
    bare = BareLoop(urdf)
    sims = {name: Simulation(_scenario(urdf, name)) for name in controllers}
    for sim in sims.values():
        sim.run(200)  # warm-up (and past the first, trivial steps)
    best = {"bare": np.inf, **{name: np.inf for name in controllers}}
    for _ in range(repeats):
        best["bare"] = min(best["bare"], _time(bare.step, steps))
        for name, sim in sims.items():
            best[name] = min(best[name], _time(sim.step, steps))
    return best


def profile(urdf: Path, controller: str, steps: int, top: int = 12) -> str:
    sim = Simulation(_scenario(urdf, controller))
    sim.run(100)
    prof = cProfile.Profile()
    prof.enable()
    sim.run(steps)
    prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def run_core(steps: int, repeats: int, show_profile: bool) -> dict[str, Any]:
    controllers = list(REGISTRY)
    results: dict[str, Any] = {"arms": {}, "growth": {}}
    for name in ARMS:
        results["arms"][name] = measure(URDF_DIR / f"{name}.urdf", controllers, steps, repeats)
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(2, 8):
            path = Path(tmp) / f"chain{n}.urdf"
            path.write_text(chain_urdf(n))
            results["growth"][n] = measure(path, ["proposed"], max(steps // 2, 200), repeats)
        if show_profile:
            results["profile"] = profile(URDF_DIR / "planar_2dof.urdf", "proposed", steps)
    return results


def report(results: dict[str, Any]) -> str:
    lines = ["step cost, microseconds per step (best of repeats; ratio = step / bare loop)", ""]
    for arm, row in results["arms"].items():
        bare = row["bare"]
        n = RobotModel.from_urdf(URDF_DIR / f"{arm}.urdf").n
        lines.append(f"{arm} ({n} joints): bare pinocchio loop {bare:8.1f} us")
        for name in REGISTRY:
            lines.append(f"  {name:10s} {row[name]:8.1f} us   ratio {row[name] / bare:6.2f}")
    r = results["arms"]["planar_2dof"]
    ratio = r["proposed"] / r["bare"]
    verdict = "met" if ratio <= TARGET_RATIO else "NOT met"
    worst = max(
        ((row[name] / row["bare"], f"{name} on {arm}") for arm, row in results["arms"].items()
         for name in REGISTRY),
    )  # fmt: skip
    every = "met" if worst[0] <= TARGET_RATIO else "NOT met"
    stretch = "met" if ratio <= STRETCH_RATIO else "not met"
    lines += [
        "",
        f"target: proposed on 2-DOF <= {TARGET_RATIO:.1f}x bare: {ratio:.2f}x ({verdict}; "
        f"stretch {STRETCH_RATIO:.1f}x {stretch})",
        f"target: every law on every arm <= {TARGET_RATIO:.1f}x bare: worst {worst[0]:.2f}x, "
        f"{worst[1]} ({every})",
    ]
    for arm in ("so101", "ur5e"):
        if arm in results["arms"]:
            r6 = results["arms"][arm]
            lines.append(
                f"  6-DOF {arm}: proposed {r6['proposed'] / r6['bare']:.2f}x bare "
                f"({r6['proposed']:.1f} us per step, both arms)"
            )
    lines.append("")
    g = results["growth"]
    lines.append("growth, serial chains of n revolute joints (proposed controller):")
    lines.append(f"  {'n':>2s} {'bare us':>9s} {'step us':>9s} {'step/bare':>10s}")
    for n, row in g.items():
        ratio_n = row["proposed"] / row["bare"]
        lines.append(f"  {n:>2d} {row['bare']:9.1f} {row['proposed']:9.1f} {ratio_n:10.2f}")
    step_growth = g[7]["proposed"] / g[2]["proposed"]
    bare_growth = g[7]["bare"] / g[2]["bare"]
    verdict = "met" if step_growth <= bare_growth else "NOT met"
    lines.append(
        f"  2 -> 7 joints: step cost x{step_growth:.2f}, pinocchio calls x{bare_growth:.2f} "
        f"({verdict})"
    )
    if "profile" in results:
        lines += [
            "",
            "where the time goes (cProfile, proposed, 2-DOF, by own time):",
            results["profile"],
        ]
    return "\n".join(lines)
