"""Step cost of every law against the bare pinocchio loop (``teleop-live bench``,
:mod:`teleop_live.cli.bench`).

The *bare loop* is what docs/benchmarks.md names: M, C, G and forward dynamics of both arms, nothing
else (``crba``, ``computeCoriolisMatrix``, ``computeGeneralizedGravity``, ``aba``, twice).
Every figure is measured in the same run, interleaved, best of several repeats (the machine
is shared: ratios are what to read, not absolute microseconds). ``--controllers`` adds a
user's laws (``path/to/law.py:ClassName``); a numpy-style law is reported at its own speed,
marked as such, and held to no target. ``bench live`` measures the
live server (see :mod:`teleop_live.bench.live`).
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

from teleop_live.controllers import DEFAULT, SHIPPED, load, spec_of
from teleop_live.engine.simulation import Simulation
from teleop_live.spec.robot import RobotModel
from teleop_live.spec.scenario import (
    URDF_DIR,
    InitialSection,
    PlantSection,
    RobotSection,
    load_scenario,
)

TARGET_RATIO = 1.6
"""The default law on the 2-DOF arm, at most this many times the bare loop."""
EVERY_RATIO = 2.5
"""Every shipped law on every arm, at most this many times the bare loop."""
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
    """Best-of-repeats microseconds per step: 'bare' and each law, interleaved (laws by
    name; ``controllers`` are names or specs)."""
    bare = BareLoop(urdf)
    sims = {load(spec).name: Simulation(_scenario(urdf, spec)) for spec in controllers}
    for sim in sims.values():
        sim.prepare()  # compiled (here, if it is not cached): bench measures the compiled step
    for sim in sims.values():
        sim.run(200)  # warm-up (and past the first, trivial steps)
    best: dict[str, Any] = {"bare": np.inf, **{name: np.inf for name in sims}}
    for _ in range(repeats):
        best["bare"] = min(best["bare"], _time(bare.step, steps))
        for name, sim in sims.items():
            best[name] = min(best[name], _time(sim.step, steps))
    best["numpy_style"] = [name for name, sim in sims.items() if not sim.compiled]  # type: ignore[assignment]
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


def run_core(
    steps: int,
    repeats: int,
    show_profile: bool,
    extra: tuple[str, ...] = (),
    arms: tuple[str, ...] = ARMS,
) -> dict[str, Any]:
    # with --controllers: the default law (the reference) and those; else every shipped law
    shipped = [DEFAULT] if extra else [cls.name for cls in SHIPPED]
    controllers = shipped + [spec_of(load(s).name) for s in extra if load(s).name not in shipped]
    laws = [load(c).name for c in controllers]
    results: dict[str, Any] = {"arms": {}, "growth": {}, "laws": laws}
    for name in arms:
        results["arms"][name] = measure(URDF_DIR / f"{name}.urdf", controllers, steps, repeats)
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(2, 8) if set(arms) == set(ARMS) else ():
            path = Path(tmp) / f"chain{n}.urdf"
            path.write_text(chain_urdf(n))
            results["growth"][n] = measure(path, [DEFAULT], max(steps // 2, 200), repeats)
        if show_profile:
            results["profile"] = profile(URDF_DIR / "planar_2dof.urdf", DEFAULT, steps)
    return results


def report(results: dict[str, Any]) -> str:
    lines = ["step cost, microseconds per step (best of repeats; ratio = step / bare loop)", ""]
    laws = results["laws"]
    shipped = {cls.name for cls in SHIPPED}
    for arm, row in results["arms"].items():
        bare = row["bare"]
        n = RobotModel.from_urdf(URDF_DIR / f"{arm}.urdf").n
        lines.append(f"{arm} ({n} joints): bare pinocchio loop {bare:8.1f} us")
        for name in laws:
            style = ", numpy style" if name in row.get("numpy_style", []) else ""
            mine = "" if name in shipped else f" (user law{style})"
            lines.append(f"  {name:12s} {row[name]:8.1f} us   ratio {row[name] / bare:6.2f}{mine}")
    r = results["arms"].get("planar_2dof")
    ratio = r[DEFAULT] / r["bare"] if r is not None else float("nan")
    verdict = "met" if ratio <= TARGET_RATIO else "NOT met"
    worst = max(
        ((row[name] / row["bare"], f"{name} on {arm}") for arm, row in results["arms"].items()
         for name in laws if name in shipped),
    )  # fmt: skip
    every = "met" if worst[0] <= EVERY_RATIO else "NOT met"
    lines += [
        "",
        f"target: {DEFAULT} on 2-DOF <= {TARGET_RATIO:.1f}x bare: {ratio:.2f}x ({verdict})",
    ]
    if shipped <= set(laws):
        lines.append(
            f"target: every shipped law on every arm <= {EVERY_RATIO:.1f}x bare: worst "
            f"{worst[0]:.2f}x, {worst[1]} ({every})"
        )
    for arm in ("so101", "ur5e"):
        if arm in results["arms"]:
            r6 = results["arms"][arm]
            lines.append(
                f"  6-DOF {arm}: {DEFAULT} {r6[DEFAULT] / r6['bare']:.2f}x bare "
                f"({r6[DEFAULT]:.1f} us per step, both arms)"
            )
    lines.append("")
    g = results["growth"]
    if not g:
        return "\n".join(lines)
    lines.append(f"growth, serial chains of n revolute joints ({DEFAULT}):")
    lines.append(f"  {'n':>2s} {'bare us':>9s} {'step us':>9s} {'step/bare':>10s}")
    for n, row in g.items():
        ratio_n = row[DEFAULT] / row["bare"]
        lines.append(f"  {n:>2d} {row['bare']:9.1f} {row[DEFAULT]:9.1f} {ratio_n:10.2f}")
    step_growth = g[7][DEFAULT] / g[2][DEFAULT]
    bare_growth = g[7]["bare"] / g[2]["bare"]
    verdict = "met" if step_growth <= bare_growth else "NOT met"
    lines.append(
        f"  2 -> 7 joints: step cost x{step_growth:.2f}, pinocchio calls x{bare_growth:.2f} "
        f"({verdict})"
    )
    if "profile" in results:
        lines += [
            "",
            f"where the time goes (cProfile, {DEFAULT}, 2-DOF, by own time):",
            results["profile"],
        ]
    return "\n".join(lines)
