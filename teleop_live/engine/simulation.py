"""The closed loop: two arms, the delayed channel, a controller, at a fixed step.

One :meth:`Simulation.step` at t_k = k dt:

1. the channel delivers each side the other's sample sent T ago (7);
2. errors e, e', the envelopes (8) and the transformed errors (10)-(11);
3. the nominal-model terms the controller needs (M_o, C_o q' + G_o, G_o), one arm at a time;
4. the controller's torques, optionally saturated at the torque limit;
5. F_h on the master (scenario script + GUI sliders + drag-handle spring J^T K (p* - p)),
   F_e at the slave (wall), and the disturbance B(q', t);
6. forward dynamics of the *actual* arms (articulated-body algorithm);
7. the sample is recorded, both arms' samples are pushed into the channel;
8. semi-implicit (symplectic) Euler: q' += dt q'', then q += dt q'.

With ``[controller] recovery = "reseed"`` and a barrier law, step 2 uses the envelope in
force, which :mod:`teleop_live.maths.recovery` re-seeds when a side reaches its barrier and hands
back to the configured envelope once the error fits it again; the recording holds the
envelope in force, so xi = e / k holds for every sample.

Arrays carry a side axis first (0 master, 1 slave). A run is deterministic for a given
scenario and seed. The loop never divides by D <= 0 (see the controllers), counts samples
outside the envelope, and stops with :class:`SimulationDiverged` before a non-finite value
could be recorded.

Steps 1-5 and 7-8 run compiled (:mod:`teleop_live.engine.kernel`), around pinocchio's calls for
steps 3 and 6. A law in the compiled style runs inside that step (one compiled step per
law, :mod:`teleop_live.engine.kernel.compose`); a numpy-style law runs in Python between its two
halves (:mod:`teleop_live.controllers.base`). tests/oracle/ holds an independent numpy
reference of the whole loop the tests hold the step equal to.

**One arm** of a split deployment is :class:`~teleop_live.engine.arm.ArmSimulation`: the same
state, packing and step, its own arm stepped, and the API its node drives.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from teleop_live import __version__
from teleop_live.controllers import (
    REGISTRY,
    SAFE_LAW_GAINS,
    ArmContext,
    Controller,
    load,
    make_gains,
    spec_of,
)  # fmt: skip
from teleop_live.core.errors import ConfigError, TeleopError
from teleop_live.core.params import DELAY_RATE, RECOVERY_MARGIN, params, to_dict, violation_of
from teleop_live.engine.compiles import StepCompiles, process_compiles
from teleop_live.engine.kernel.slots import (
    INT_BLOCKS,
    float_blocks,
    offsets,
)  # fmt: skip
from teleop_live.engine.packing import pack
from teleop_live.engine.passivity import PassivityObserver
from teleop_live.engine.stepping import Kernels, both_stepper, kernels, sample_calls
from teleop_live.maths.recovery import CAUSES, METHODS
from teleop_live.spec.channel import Channel, DelaySpec, LinkModel, capacity, payload_room
from teleop_live.spec.plant import (
    Disturbance,
    HumanForce,
    JointStops,
    effort_limits,
    handle_stiffness,
    per_joint,
)
from teleop_live.spec.robot import ModelPerturbation, RobotModel
from teleop_live.spec.row import (
    BLOCKS,
    PORT_BLOCKS,
    RECORDED,
    SIDES,
    row_width,
    sample_layout,
)

__all__ = [
    "BLOCKS", "RECORDED", "SIDES", "Simulation", "SimulationDiverged",
    "row_width", "sample_layout",
]  # fmt: skip
from teleop_live.core.blocks import Layout
from teleop_live.spec.scenario import Scenario

LEAD = 1.0
"""s: how far ahead of a side's clock the other side's samples may be and still be kept."""

LINK_FIELDS = params(LinkModel)
"""The network models' settings of a direction, by name (set_channel takes each with _m/_s)."""


class SimulationDiverged(TeleopError):
    """The plant state became non-finite or absurdly large; the run stops before recording it."""


class Simulation:
    """The delayed master-slave loop. Not thread safe: drive it from one thread.

    One arm of a split deployment is :class:`~teleop_live.engine.arm.ArmSimulation`.
    """

    side: int | None = None
    """The arm this loop runs alone (0 master, 1 slave; :class:`~teleop_live.engine.arm.
    ArmSimulation`), or None: both."""

    def __init__(self, scenario: Scenario, compiles: StepCompiles | None = None) -> None:
        self.scenario = scenario
        self._sides = (0, 1) if self.side is None else (self.side,)
        self.dt = scenario.sim.dt
        self._load_arms(scenario)
        self._allocate_state(scenario)
        self._configure(scenario)
        self._bind_views()
        self.passivity = PassivityObserver(self._f["row"], sample_layout(self.n), self.dt)
        """PO_m, PO_s: the energy in at each port so far, summed by the live loop (zeroed by
        :meth:`reset`; :mod:`teleop_live.engine.passivity`)."""
        self._params: np.ndarray | None = None
        self._offsets: np.ndarray | None = None
        self._control: Any = None  # the compiled control step of the current law
        self.compiles = process_compiles() if compiles is None else compiles
        """The compile lifecycle of the steps (by default this process's, shared by every
        Simulation): which are ready, which law compiles in another process."""
        self._compiler: Any = None  # the process compiling it, while the steps run interpreted
        self._compile_here = False
        self._stepper = self._step_first
        self.controller: Controller = self._make_controller(scenario.controller.name)
        self.reset()

    def _load_arms(self, sc: Scenario) -> None:
        """The nominal and actual arms from the URDFs, and the initial state q0, q'0."""
        urdfs = (sc.urdf_path("master"), sc.urdf_path("slave"))
        ee = sc.robot.ee_frame or None
        pert = ModelPerturbation(sc.plant.mass_scale, sc.plant.inertia_scale, sc.plant.length_scale)
        arm = sc.robot.armature
        self.nominal = [RobotModel.from_urdf(u, None, ee, sc.robot.gravity, arm) for u in urdfs]
        self.actual = [RobotModel.from_urdf(u, pert, ee, sc.robot.gravity, arm) for u in urdfs]
        n = self.nominal[0].n
        if self.nominal[1].n != n:
            raise ConfigError(
                f"robot.urdf_slave has {self.nominal[1].n} joints, the master has {n}: "
                "joint-space teleoperation needs the same number"
            )
        self.n = n
        self.q0 = np.stack([
            self._initial(sc.initial.q_m, "q_m", self.nominal[0].default_pose()),
            self._initial(sc.initial.q_s, "q_s", self.nominal[1].default_pose()),
        ])  # fmt: skip
        self.pose_note = self._pose_note(sc)
        """One line naming the joints a default initial pose puts off zero (their URDF range
        excludes it), or None: ``run`` and the live servers print it."""
        self.dq0 = np.stack(
            [self._initial(sc.initial.dq_m, "dq_m"), self._initial(sc.initial.dq_s, "dq_s")]
        )

    def _allocate_state(self, sc: Scenario) -> None:
        """The persistent state: F and I, their views, and the channel that lives in them."""
        n = self.n
        ch = sc.channel
        lead = 0 if self.side is None else int(math.ceil(LEAD / self.dt))
        first = load(sc.controller.name, self._scenario_dir)
        self.payload_room = max(payload_room(n), first.payload(n))
        """Floats of a law's payload each sample has room for: enough for the shipped laws
        and the scenario's; a law switched to live must send no more."""
        room = self.payload_room
        # The persistent state: views into F and I (teleop_live/core/blocks.py).
        self._f_layout = Layout(float_blocks(n, capacity(ch.max_delay, self.dt) + lead, room))
        self._i_layout = Layout(INT_BLOCKS)
        self.F = np.zeros(self._f_layout.size)
        self.I = np.zeros(self._i_layout.size, dtype=np.int64)
        self._f = f = self._f_layout.views(self.F)
        self._i = i = self._i_layout.views(self.I)
        self.channel = Channel(
            n, self.dt, self.q0, (ch.T_m, ch.T_s), (ch.jitter_m, ch.jitter_s),
            (ch.loss_m, ch.loss_s), ch.max_delay, sc.sim.seed,
            tuple(per_joint(ch.max_delay_rate, 2, "channel.max_delay_rate")), f, i,
            self.side, lead, (ch.link(0), ch.link(1)), room,
        )  # fmt: skip
        self._link_safe = i["link_safe"]
        self._remote_cols = np.zeros(0, dtype=np.int64)
        """Columns of the other side's half of the row (side mode: kept at zero)."""

    def _configure(self, sc: Scenario) -> None:
        """The configuration the step reads: envelope, human, disturbance, the arms' inertia,
        gains, recovery, torque and effort limits, joint stops, the handle's stiffness."""
        n, f, ch = self.n, self._f, sc.channel
        fc = ch.accel_cutoff
        self.accel_alpha = 1.0 if fc <= 0 else self.dt / (self.dt + 1.0 / (2.0 * np.pi * fc))
        self.envelope = sc.envelope
        self.env_t0 = 0.0
        self.environment = sc.environment
        """The wall in force ([environment], as :meth:`set_wall` leaves it): the step reads it."""
        self.wall_offset = 0.0
        """m the wall stands along its normal from the scenario's point (:meth:`set_wall`)."""
        self._set_envelope_arrays()
        self.human = HumanForce(sc.human, n)
        self.disturbance = Disturbance(sc.plant, n, sc.sim.seed)
        # The smallest eigenvalue of each arm's M_o at its initial pose (scales NN constants).
        pairs = zip(self.nominal, self.q0, strict=True)
        self._mass = np.array([m.mass_matrix(q) for m, q in pairs])  # the laws' ArmContext
        self.inertia = np.array([np.linalg.eigvalsh(M)[0] for M in self._mass])
        self.gains = {name: sc.gains_for(name) for name in REGISTRY}
        """Gains by law name: the scenario's, else the law's defaults."""
        self.recovery = sc.controller.recovery
        self.recovery_margin = sc.controller.recovery_margin
        self.torque_limit = sc.controller.torque_limit
        self.effort_limit = effort_limits(self.nominal)  # (2, n) or None: when torque_limit = 0
        self.stops = JointStops.for_arms(self.actual, self.q0, self.dt)  # URDF position limits
        self._set_row(0, False)
        self.ddq, self.ddq_sent = f["ddq"], f["ddq_sent"]  # q'' and the q'' sent (low-passed)
        self.handle_stiffness_box = f["handle_stiffness"]
        limit = (
            np.full(n, self.torque_limit) if self.torque_limit > 0.0
            else None if self.effort_limit is None else self.effort_limit[0]
        )  # fmt: skip
        self.handle_stiffness_box[0] = handle_stiffness(self.nominal[0], self.q0[0], limit)

    def _bind_views(self) -> None:
        """Named views of the state that the loop and its readers use."""
        f, i = self._f, self._i
        self.fh_cart, self.fe_cart = f["fh_cart"], f["fe_cart"]
        self.k0_force, self.t0_force = f["k0_force"], f["t0_force"]  # the envelope in force
        self._ages, self._age_jump_t = f["ages"], f["age_jump_t"]
        self.violation_samples = i["violation_samples"]
        self.in_violation = i["in_violation"]
        self.recoveries = i["recoveries"]
        """Recoveries started so far, per side."""
        self.recovering = i["recovering"]
        """1 while a side's envelope is a re-seeded one (a recovery in force)."""
        self._clipped = i["clipped"]  # torque limit hit at the last step, per side
        self._started = i["started"]  # cause index of a recovery started at the last step
        self._k = i["k"]
        self._handle_active = i["handle_active"]
        self._script_on = i["script_on"]
        self._script_on[0] = 1

    # --- construction helpers -------------------------------------------------------------
    def notes(self) -> list[str]:
        """What ``run`` and the live servers print on start: the default pose where it is not
        all zeros, the joints locked off the chain, how the law's gains follow from the arm."""
        out = [self.pose_note] if self.pose_note else []
        locked = {arm.locked_note for arm in self.nominal if arm.locked_note}
        for i, note in enumerate(sorted(locked)):
            if len(locked) == 1 or i == 0:
                out.append(note if len(locked) == 1 else f"master: {note}")
            else:
                out.append(f"slave: {note}")
        law = self.controller.note()
        if law:
            out.append(f"{self.controller.name}: {law}")
        return out

    def _pose_note(self, sc: Scenario) -> str | None:
        parts = []
        given = (sc.initial.q_m, sc.initial.q_s)
        for side, arm in enumerate(self.nominal):
            if given[side]:
                continue
            names, pose = arm.joint_names, self.q0[side]
            moved = [f"{names[j]} {pose[j]:.4g}" for j in range(arm.n) if pose[j] != 0.0]
            if moved:
                parts.append(f"initial.{('q_m', 'q_s')[side]}: {', '.join(moved)} rad")
        if not parts:
            return None
        return (
            "initial pose inside the joint limits (zero where the URDF's range allows it, else "
            f"the range's middle): {'; '.join(parts)}; every other joint at 0"
        )

    def _initial(
        self, values: tuple[float, ...], name: str, default: np.ndarray | None = None
    ) -> np.ndarray:
        if not values:
            return np.zeros(self.nominal[0].n) if default is None else default.astype(float)
        arr = np.asarray(values, dtype=float)
        if arr.size != self.nominal[0].n:
            raise ConfigError(
                f"initial.{name} has {arr.size} values, the arm has {self.nominal[0].n} joints"
            )
        return arr

    def _set_envelope_arrays(self) -> None:
        """Parameters of the four bounds as (2 bounds [a, b], 2 sides, n) arrays."""
        n, env = self.n, self.envelope
        params = {"k0": [], "k_inf": [], "l": []}
        for bound in ("a", "b"):
            rows = {key: [] for key in params}
            for side in SIDES:
                spec = env.bound(f"{side}_{bound}")
                for key in params:
                    rows[key].append(
                        per_joint(getattr(spec, key), n, f"envelope.{side}_{bound}.{key}")
                    )
            for key, values in rows.items():
                params[key].append(values)
        self.k0, self.k_inf, self.l = (np.asarray(params[key]) for key in ("k0", "k_inf", "l"))
        self._changed()

    def _law_gains(self, key: str) -> Any:
        if key not in self.gains:
            self.gains[key] = self.scenario.gains_for(key)
        return self.gains[key]

    def _make_controller(self, name: str) -> Controller:
        cls = load(name, self._scenario_dir)
        if cls.payload(self.n) > self.payload_room:
            raise ConfigError(
                f"{cls.name} sends {cls.payload(self.n)} floats a step, this loop carries at "
                f'most {self.payload_room}: start it with [controller] name = "{name}"'
            )
        safe = self.recovery != "none"
        ctl = cls(self._law_gains(cls.name), self.n, self.dt, safe=safe, inertia=self.inertia)
        ctl.context = self.arm_context()
        ctl.bind_state(self._i["law_counts"])
        self._set_row(cls.payload(self.n), cls.ports)
        self._changed()
        return ctl

    def arm_context(self) -> ArmContext:
        """The arms and channel a law is built for (:class:`ArmContext`)."""
        limit = None
        if self.torque_limit > 0.0:
            limit = np.full((2, self.n), self.torque_limit)
        elif self.effort_limit is not None:
            limit = np.asarray(self.effort_limit, dtype=float)
        worst = [_largest_delay(spec) for spec in self.channel.specs]
        return ArmContext(
            mass=self._mass.copy(),
            T_m=worst[0], T_s=worst[1],
            torque_limit=limit, k_inf=self.k_inf.min(axis=0),
        )  # fmt: skip

    @property
    def _scenario_dir(self) -> Any:
        from pathlib import Path

        return Path(self.scenario.path).parent if self.scenario.path else None

    def _set_row(self, payload: int, ports: bool) -> None:
        """The row's layout and view for a law sending ``payload`` floats (and its ports)."""
        n = self.n
        self.layout = sample_layout(n, payload, ports)
        """Name -> slice of :attr:`row` (spec/row.py): the law's port blocks when it has ports."""
        self.row = self._f["row"][: row_width(n, payload, ports)]
        """The flat sample row of the last step (a view of the state)."""
        if self.side is not None:
            pairs = [pair for pair in (*BLOCKS, *PORT_BLOCKS) if len(pair) == 2]
            remote = [pair[1 - self.side] for pair in pairs if pair[0] in self.layout]
            self._remote_cols = np.concatenate(
                [np.arange(self.layout[name].start, self.layout[name].stop) for name in remote]
            )

    @property
    def payload(self) -> int:
        """Floats the current law sends per side and step besides the positions."""
        return self.controller.payload(self.n)

    @property
    def sample_width(self) -> int:
        """Floats of one sample the channel carries: [q, q', q''] and the law's payload."""
        return 3 * self.n + self.payload

    @property
    def sent(self) -> np.ndarray:
        """The payload each side sent at the last step, (2, payload)."""
        return self._f["sent"][:, : self.payload]

    @property
    def sensed(self) -> np.ndarray:
        """What the port force sensors read at the last step (a law with ports), (2, n + 3):
        per side the joint-space force, then the one at the end effector."""
        return self._f["sensed"]

    def _changed(self) -> None:
        """The configuration changed: the step repacks it before the next step."""
        self._params = None
        self._stepper = self._step_first

    @property
    def recovering_enabled(self) -> bool:
        """Whether the envelope recovery runs: a barrier law with recovery on."""
        return self.recovery != "none" and self.controller.uses_barrier

    # --- state ----------------------------------------------------------------------------
    @property
    def k(self) -> int:
        """Index of the next step."""
        return int(self._k[0])

    @property
    def q(self) -> np.ndarray:
        """Joint positions of both arms, (2, n), rad (a view of the state)."""
        return self._f["q"]

    @q.setter
    def q(self, value: np.ndarray) -> None:
        self._f["q"][:] = value

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities, (2, n), rad/s."""
        return self._f["dq"]

    @dq.setter
    def dq(self, value: np.ndarray) -> None:
        self._f["dq"][:] = value

    @property
    def extra_fh(self) -> np.ndarray:
        """F_h added to the scenario's (GUI sliders), (n,) N m (a view of the state)."""
        return self._f["extra_fh"]

    @extra_fh.setter
    def extra_fh(self, value: np.ndarray) -> None:
        self._f["extra_fh"][:] = value

    @property
    def handle_target(self) -> np.ndarray | None:
        """The drag handle's target (master base frame, m), or None when released."""
        return self._f["handle_target"].copy() if self._handle_active[0] else None

    @property
    def handle_stiffness(self) -> float:
        return float(self.handle_stiffness_box[0])

    @property
    def started(self) -> np.ndarray:
        """Cause index (recovery.CAUSES) of a recovery started at the last step, per side, -1
        if none: the cheap per-step check (a view of the state)."""
        return self._started

    @property
    def recovery_started(self) -> list[str | None]:
        """The cause of a recovery that started at the last step, per side (else None)."""
        return [CAUSES[c] if c >= 0 else None for c in self._started]

    def reset(self) -> None:
        """Back to t = 0: initial state, empty channel history, fresh adaptation."""
        self._k[0] = 0
        self.q = self.q0
        self.dq = self.dq0
        self.ddq[:] = 0.0
        self.ddq_sent[:] = 0.0
        self._f["ref"][:] = np.nan  # the reference lag starts at the first delivered sample
        self.env_t0 = 0.0
        self.controller.reset()
        self.channel.reset()
        self.violation_samples[:] = 0
        self.in_violation[:] = 0
        self.row[:] = 0.0
        self.recoveries[:] = 0
        self._link_safe[0] = 0
        self.passivity.reset()
        self._reset_recovery()

    def _reset_recovery(self) -> None:
        """The configured envelope in force on both sides; no recovery running."""
        self.k0_force[:] = self.k0
        self.t0_force[:] = self.env_t0
        self.recovering[:] = 0
        self._started[:] = -1
        self._ages[:] = np.nan  # last delivered sample ages, per receiving side
        self._age_jump_t[:] = -np.inf  # when the delivered delay last moved
        self._clipped[:] = 0
        self._changed()

    @property
    def t(self) -> float:
        """Time of the next step, s."""
        return self.k * self.dt

    @property
    def barrier_clamps(self) -> np.ndarray:
        """Steps at which the law departed from its equation at the barrier, per side."""
        return self.controller.barrier_clamps

    def sample(self) -> dict[str, np.ndarray]:
        """The last step's sample by name (views into the row: copy to keep)."""
        return {name: self.row[sl] for name, sl in self.layout.items()}

    # --- the loop -------------------------------------------------------------------------
    def step(self) -> np.ndarray:
        """Advance one step; returns the flat sample row of the step just taken."""
        return self._stepper()

    @property
    def _stepper(self) -> Callable[[], np.ndarray]:
        """The function one step is: bound as this instance's ``step`` too, so ``sim.step()``
        calls it with no method frame in between (a step is a few microseconds); a subclass
        that defines its own ``step`` keeps it."""
        return self.__dict__["_step_fn"]  # type: ignore[no-any-return]

    @_stepper.setter
    def _stepper(self, fn: Callable[[], np.ndarray]) -> None:
        self.__dict__["_step_fn"] = fn
        if type(self).step is Simulation.step:
            self.__dict__["step"] = fn

    def _step_first(self) -> np.ndarray:
        """The first step after a change of configuration: pack it, bind the step, take it."""
        self._stepper = self._make_stepper()
        return self._stepper()

    def _diverged(self, t: float) -> SimulationDiverged:
        return SimulationDiverged(
            f"simulation diverged at t = {t:.3f} s (joint acceleration not finite or > 1e8 "
            f"rad/s^2) under {self.controller.name}; lower the gains or set a torque limit"
        )

    def prepare(self, wait: bool = True) -> None:
        """Bind the compiled step of the current law now, so a live loop's first steps never
        stall; the state is not touched. It is loaded from numba's on-disk cache; if it is not
        there, ``wait`` compiles it here (about 40 s of CPU, once per law and install), else
        the compile runs in another process and the steps run interpreted until it is done
        (:mod:`teleop_live.engine.kernel.warm`; :attr:`compiling` says so)."""
        self._stepper = self._make_stepper(wait)

    @property
    def compiling(self) -> bool:
        """Whether the step is being compiled in another process (the steps meanwhile run
        interpreted: the same numbers, several times slower)."""
        return self._compiler is not None

    def _cached(self, fns: Kernels) -> bool:
        from teleop_live.engine.kernel.warm import load_cached

        return all(load_cached(fn, args) for fn, args in sample_calls(self, fns))

    @property
    def compiled(self) -> bool:
        """Whether the current law runs inside the compiled step (else in Python between
        its halves: a numpy-style law)."""
        kern = self.controller.kernel
        return kern is not None and kern.torque is not None

    def _make_stepper(self, wait: bool | None = None) -> Callable[[], np.ndarray]:
        """Pack the configuration and bind everything one step touches, so the step itself
        is a few pinocchio calls, two kernel calls and no lookups. On a cold cache (see
        :meth:`prepare`) the step runs interpreted while another process compiles it."""
        from teleop_live.engine.kernel import compose, warm

        if self.controller.reference_lag() <= 0.0:
            self._f["ref"][:] = np.nan  # no reference lag: r waits to start at the first sample
        p_layout, self._params = pack(self)
        self._offsets = offsets(self._f_layout, self._i_layout, p_layout)
        self._i["offsets"][:] = self._offsets  # the step's entry points read O from I
        kern = self.controller.kernel
        self._control = None
        if self.compiled:
            assert kern is not None
            self._control = compose.control_step(kern.torque, kern.floor, self.controller.ports)
        fns = kernels(self._control)
        if warm.mode() == "interpret":
            self._compiler = None
            return self._bind(kernels(self._control, interpreted=True))
        compiles = self.compiles
        if compiles.is_ready(fns):  # compiled (or loaded) in this process already
            self._compiler = None
            return self._bind(fns)
        if wait is None:
            wait = not warm.background() or self._compile_here
        if not wait and not self._cached(fns):
            spec = spec_of(self.controller.name)
            self._compiler = compiles.compiler(spec)
            if self._compiler is not None and self._compiler.done() and not self._compiler.error():
                wait = True  # it compiled, yet this step is not in the cache: compile it here
            elif self._compiler is None or self._compiler.done():
                self._compiler = compiles.start(spec)
                print(
                    f"compiling the step of {self.controller.name} (first run only, about a "
                    "minute); running it interpreted meanwhile", file=sys.stderr, flush=True,
                )  # fmt: skip
            if not wait:
                return self._while_compiling(self._bind(kernels(self._control, interpreted=True)))
        self._compiler = None
        for fn, args in sample_calls(self, fns):  # compile here what is not cached
            fn(*args)
        compiles.mark_ready(fns)
        return self._bind(fns)

    def _bind(self, fns: Kernels) -> Callable[[], np.ndarray]:
        """The step of both arms bound to ``fns`` (one arm's: :class:`ArmSimulation`)."""
        return both_stepper(self, fns)

    def _while_compiling(self, step: Callable[[], np.ndarray]) -> Callable[[], np.ndarray]:
        """``step`` (interpreted) until the compile process is done, then the compiled step."""
        compiler = self._compiler
        assert compiler is not None

        def stepping() -> np.ndarray:
            row = step()
            if self._k[0] % 64 == 0 and compiler.done():
                error = compiler.error()
                if error is not None:  # compile here instead (and say why)
                    print(f"the compile process failed ({error}); compiling here",
                          file=sys.stderr, flush=True)  # fmt: skip
                    self._compile_here = True
                self._stepper = self._make_stepper()
            return row

        return stepping

    @property
    def safe_damping(self) -> float:
        """B of the safe law, N m s/rad: the scenario's P+d damping (where it is left to be
        derived from the arm, the smallest of the derived per-joint values, which the step
        integrates on every joint)."""
        law, field = SAFE_LAW_GAINS
        given = float(getattr(self._law_gains(law), field))
        if given > 0.0:
            return given
        cls = load(law, self._scenario_dir)
        probe = cls(self._law_gains(law), self.n, self.dt)
        probe.context = self.arm_context()
        per_joint = getattr(probe, "gains_per_joint", None)
        if per_joint is None:
            return given
        names = [f.name for f in dataclasses.fields(probe.gains)]
        return float(per_joint()[names.index(field)].min())

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # --- live changes (called from the loop's thread) --------------------------------------
    def set_human_force(self, fh: np.ndarray) -> None:
        """F_h added to the scenario's (GUI sliders), (n,) N m."""
        fh = np.asarray(fh, dtype=float)
        if fh.shape != (self.n,):
            raise ConfigError(f"fh must have {self.n} values")
        self.extra_fh[:] = fh

    @property
    def script_on(self) -> bool:
        """Whether the scenario's scripted F_h ([human]: a profile, a sine, the virtual
        operator of the demo motion) acts; a dragged handle overrides it meanwhile."""
        return bool(self._script_on[0])

    def set_script(self, active: bool) -> None:
        """Turn the scenario's scripted F_h on or off (the dashboard's "demo motion")."""
        self._script_on[0] = int(bool(active))

    def set_handle(self, target: np.ndarray | None, stiffness: float | None = None) -> None:
        """Drag-handle spring to ``target`` (master base frame, m); None releases it."""
        if stiffness is not None:
            self.handle_stiffness_box[0] = float(stiffness)
        if target is None:
            self._handle_active[0] = 0
            self.fh_cart[:] = 0.0
        else:
            self._f["handle_target"][:] = np.asarray(target, dtype=float)
            self._handle_active[0] = 1

    def set_channel(self, **values: Any) -> None:
        """Constant delays T_m/T_s, jitter_m/jitter_s, loss_m/loss_s, max_delay_rate (both
        directions; s/s in [0, 0.99]) and the network models of each direction (the
        :class:`~teleop_live.spec.channel.LinkModel` fields with _m or _s: loss_model_m,
        ge_p_m, ..., jitter_dist_m, jitter_alpha_m) (any subset). A new delay is reached at
        that rate; a Gilbert-Elliott chain carries on in its state."""
        ch = self.channel
        known = ("T_m", "T_s", "jitter_m", "jitter_s", "loss_m", "loss_s", "max_delay_rate")
        links: list[dict[str, Any]] = [{}, {}]
        for key, value in values.items():  # check them all first: a refused change changes nothing
            name, _, tag = key.rpartition("_")
            if name in LINK_FIELDS and tag in ("m", "s"):
                links["ms".index(tag)][name] = value
                continue
            if key not in known:
                raise ConfigError(f"unknown channel setting {key}")
            if key in ("T_m", "T_s") and not 0.0 <= value <= ch.max_delay:
                raise ConfigError(f"{key} must be in [0, {ch.max_delay}] s, got {value}")
            if key == "max_delay_rate":
                problem = violation_of(DELAY_RATE, value, "max_delay_rate")
                if problem is not None:
                    raise ConfigError(problem)
        for d, changes in enumerate(links):
            for name, value in changes.items():
                problem = violation_of(LINK_FIELDS[name], value, f"{name}_{'ms'[d]}")
                if problem is not None:
                    raise ConfigError(problem)
        for d, changes in enumerate(links):
            if changes:
                ch.set_link(d, **changes)
        for key, value in values.items():
            if key.rpartition("_")[0] in LINK_FIELDS:
                continue
            if key == "max_delay_rate":
                ch.max_rate = [float(value), float(value)]
            elif key in ("T_m", "T_s"):
                spec = DelaySpec("constant", float(value))
                ch.set_delay(0 if key == "T_m" else 1, spec, self.t)
            elif key in ("jitter_m", "jitter_s"):
                ch.jitter[0 if key == "jitter_m" else 1] = float(value)
            else:
                ch.loss[0 if key == "loss_m" else 1] = float(value)
        self.controller.context = self.arm_context()  # gains that follow the delay follow it
        self._changed()

    def set_controller(self, name: str, gains: dict[str, Any] | None = None) -> None:
        """Switch the law (its adaptive state starts fresh); optional gain changes."""
        key = load(name, self._scenario_dir).name
        if gains:
            self.gains[key] = make_gains(key, gains, self._law_gains(key))
        self.controller = self._make_controller(key)
        self._reset_recovery()

    def set_recovery(self, method: str, margin: float | None = None) -> None:
        """Recovery "none" or "reseed" (and its margin); the law is rebuilt (fresh state)."""
        if method not in METHODS:
            raise ConfigError(f"recovery must be one of {', '.join(METHODS)}, got '{method}'")
        problem = (
            None if margin is None else violation_of(RECOVERY_MARGIN, margin, "recovery_margin")
        )
        if problem is not None:
            raise ConfigError(problem)
        self.recovery = method
        if margin is not None:
            self.recovery_margin = float(margin)
        self.controller = self._make_controller(self.controller.name)
        self._reset_recovery()

    def set_gains(self, gains: dict[str, Any]) -> None:
        """Change the active controller's gains, keeping its adaptive state."""
        key = self.controller.name
        new = make_gains(key, gains, self.gains[key])
        self.gains[key] = new
        if not self.controller.set_gains(new):
            self.controller = self._make_controller(key)
        self._changed()

    def set_envelope(self, **values: float) -> None:
        """New k0/k_inf/l for every bound; the envelope's clock restarts now."""
        env = dataclasses.replace(
            self.envelope,
            **{k: (float(v),) for k, v in values.items()},
            master_a=None, master_b=None, slave_a=None, slave_b=None,
        )  # fmt: skip
        self.envelope = env
        self._set_envelope_arrays()
        self.controller.context = self.arm_context()  # the hold follows k_inf
        self.env_t0 = self.t
        self._reset_recovery()

    def set_wall(
        self,
        stiffness: float | None = None,
        damping: float | None = None,
        offset: float | None = None,
    ) -> None:
        """The wall's stiffness (N/m), damping (N s/m) and place: ``offset`` m along its normal
        from the scenario's point (> 0: out towards free space, the slave's side), any subset;
        the next step reads them. Refused (ConfigError, nothing changed) without a wall."""
        env = self.environment
        if not env.wall:
            raise ConfigError(
                f"scenario {self.scenario.sim.name} has no wall ([environment] wall = false)"
            )
        changes: dict[str, Any] = {}
        if stiffness is not None:
            changes["stiffness"] = float(stiffness)
        if damping is not None:
            changes["damping"] = float(damping)
        if offset is not None:
            origin = np.asarray(self.scenario.environment.point, dtype=float)  # (3,)
            normal = np.asarray(env.normal, dtype=float)
            unit = normal / np.linalg.norm(normal)  # (3,)
            changes["point"] = tuple((origin + float(offset) * unit).tolist())
        self.environment = dataclasses.replace(env, **changes)  # validated: ConfigError
        if offset is not None:
            self.wall_offset = float(offset)
        self._changed()

    def set_torque_limit(self, value: float) -> None:
        self.torque_limit = float(value)
        self.controller.context = self.arm_context()  # gains that follow the limit follow it
        self._changed()

    def ee_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """End-effector positions of master and slave (each in its own base frame)."""
        return self.actual[0].ee_position(self.q[0]), self.actual[1].ee_position(self.q[1])

    # --- description ----------------------------------------------------------------------
    def meta(self) -> dict[str, Any]:
        """The fully resolved scenario, for a recording's ``meta``."""
        sc = self.scenario
        d = to_dict(dataclasses.replace(sc, gains={}))
        d["gains"] = {name: to_dict(g) for name, g in self.gains.items()}
        d["controller"]["name"] = spec_of(self.controller.name)
        d["controller"]["torque_limit"] = self.torque_limit
        d["controller"]["recovery"] = self.recovery
        d["controller"]["recovery_margin"] = self.recovery_margin
        d["environment"] = to_dict(self.environment)  # the wall in force
        d["inertia"] = self.inertia.tolist()
        d["robot"]["urdf_master_path"] = str(sc.urdf_path("master"))
        d["robot"]["urdf_slave_path"] = str(sc.urdf_path("slave"))
        d["models"] = {
            kind: [_model_params(m) for m in models]
            for kind, models in (("nominal", self.nominal), ("actual", self.actual))
        }
        d["n"] = self.n
        d["joint_names"] = self.nominal[0].joint_names
        d["integrator"] = "semi-implicit Euler"
        d["package_version"] = __version__
        d["law_style"] = "compiled" if self.compiled else "numpy"
        return d


def _model_params(robot: RobotModel) -> dict[str, Any]:
    m = robot.model
    return {
        "masses": [float(m.inertias[j].mass) for j in range(1, m.njoints)],
        "com": [m.inertias[j].lever.tolist() for j in range(1, m.njoints)],
        "joint_offsets": [m.jointPlacements[j].translation.tolist() for j in range(1, m.njoints)],
        "lower_limits": _finite_or_none(robot.lower_limits),
        "upper_limits": _finite_or_none(robot.upper_limits),
        "effort_limits": _finite_or_none(robot.effort_limits),
        "armature": np.asarray(m.armature).tolist(),
    }


def _largest_delay(spec: DelaySpec) -> float:
    """The largest one-way delay a delay spec gives, s (what a delay-dependent gain needs)."""
    if spec.kind == "sine":
        return float(spec.value + spec.amplitude)
    if spec.kind == "random_walk":
        return float(max(spec.upper, spec.value))
    if spec.kind == "trace":
        return float(spec.max)
    return float(spec.value)


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    """For JSON: None where a limit is absent (infinite)."""
    return [float(v) if np.isfinite(v) else None for v in values]
