"""Scenarios: TOML files describing robots, plant uncertainty, channel, envelope, controller.

Every section is a frozen dataclass validated on construction; :func:`load_scenario` reads a
file and raises :class:`~teleop_live.core.errors.ConfigError` naming the offending key. Values
marked CHOSEN in the preset files are ours: the paper's Table I did not survive. docs/scenario.md
lists every key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from teleop_live.core.errors import ConfigError
from teleop_live.core.params import (
    DELAY_RATE,
    ENVELOPE_BOUND,
    ENVELOPE_RATE,
    GE_LOSS_BAD,
    GE_P,
    GE_R,
    JITTER_ALPHA,
    JITTER_DIST,
    LOSS,
    LOSS_MODEL,
    MAX_DELAY,
    RECOVERY,
    RECOVERY_MARGIN,
    TORQUE_LIMIT,
    build,
    check,
    check_params,
    finite,
    in_range,
    non_negative,
    param,
    positive,
)
from teleop_live.core.resources import presets_dir, urdf_dir
from teleop_live.spec.channel import DelaySpec, LinkModel, read_trace


def _default_law() -> str:
    from teleop_live.controllers import DEFAULT

    return DEFAULT


PRESETS_DIR = presets_dir()
"""The shipped presets (web_config/scenarios/, inside the installed package)."""
URDF_DIR = urdf_dir()
"""The shipped URDFs (urdf/, inside the installed package)."""


@dataclass(frozen=True)
class SimSection:
    """[scenario]: name, duration and step."""

    name: str = "unnamed"
    """Scenario name (shown on the dashboard and in reports)."""
    description: str = ""
    """One line for humans."""
    duration: float = 10.0
    """Length of a batch run, s."""
    dt: float = 0.001
    """Fixed step of the loop and the integrator (semi-implicit Euler), s."""
    seed: int = 0
    """Seed of every random draw (jitter, loss, random-walk delays, disturbance phases)."""
    record_every: int = 1
    """Record one sample every this many steps."""

    def __post_init__(self) -> None:
        positive("duration", self.duration)
        in_range("dt", self.dt, 1e-5, 0.05)
        check(self.seed >= 0, "seed", f"must be >= 0, got {self.seed}")
        check(self.record_every >= 1, "record_every", "must be >= 1")


@dataclass(frozen=True)
class RobotSection:
    """[robot]: the arms. Master and slave share the URDF unless urdf_slave is given."""

    urdf: str = "planar_2dof.urdf"
    """URDF of the master (path relative to the scenario file, or a name in urdf/)."""
    urdf_slave: str = ""
    """URDF of the slave (default: the master's); it must have as many joints."""
    ee_frame: str = ""
    """End-effector link name (default: the tip of the longest chain of the URDF)."""
    armature: tuple[float, ...] = (0.0,)
    """Reflected rotor inertia added to each joint of both arms (nominal and actual), kg m^2."""
    gravity: tuple[float, ...] = (0.0, 0.0, -9.81)
    """Gravity in the base frame, m/s^2."""
    spacing: float = 1.6
    """Distance between the two bases on the dashboard (along y), m."""

    def __post_init__(self) -> None:
        check(bool(self.urdf), "urdf", "must name a URDF file")
        check(len(self.gravity) == 3, "gravity", "must have 3 components")
        for g in self.gravity:
            finite("gravity", g)
        non_negative("spacing", self.spacing)
        non_negative("armature", *self.armature)


@dataclass(frozen=True)
class PlantSection:
    """[plant]: how the actual arms differ from the nominal model, and B(q') of (1)."""

    mass_scale: tuple[float, ...] = (1.0,)
    """Actual/nominal link mass, per link (one value: every link)."""
    inertia_scale: tuple[float, ...] = (1.0,)
    """Actual/nominal link rotational inertia, per link."""
    length_scale: tuple[float, ...] = (1.0,)
    """Actual/nominal link length (joint offsets and CoM), per link."""
    viscous: tuple[float, ...] = (0.0,)
    """Viscous friction, per joint, N m s/rad."""
    coulomb: tuple[float, ...] = (0.0,)
    """Coulomb friction (smoothed with tanh(q'/0.01)), per joint, N m."""
    disturbance: tuple[float, ...] = (0.0,)
    """Amplitude of a bounded sinusoidal disturbance torque, per joint, N m."""
    disturbance_frequency: float = 0.5
    """Frequency of the disturbance, Hz (phases drawn from the seed)."""

    def __post_init__(self) -> None:
        for name in ("mass_scale", "inertia_scale", "length_scale"):
            for v in getattr(self, name):
                positive(name, v)
        for name in ("viscous", "coulomb", "disturbance"):
            for v in getattr(self, name):
                non_negative(name, v)
        non_negative("disturbance_frequency", self.disturbance_frequency)


@dataclass(frozen=True)
class InitialSection:
    """[initial]: initial joint positions and velocities (history before t = 0 is at rest)."""

    q_m: tuple[float, ...] = ()
    """Master joint positions, rad (default: zero where the joint's URDF range allows it,
    else the range's middle; printed when not all zero)."""
    q_s: tuple[float, ...] = ()
    """Slave joint positions, rad (default: as q_m, from the slave's URDF)."""
    dq_m: tuple[float, ...] = ()
    """Master joint velocities, rad/s (default zeros)."""
    dq_s: tuple[float, ...] = ()
    """Slave joint velocities, rad/s (default zeros)."""


@dataclass(frozen=True)
class ChannelSection:
    """[channel]: delays T_m (master to slave) and T_s (slave to master), jitter, loss."""

    T_m: DelaySpec = DelaySpec()
    """Master-to-slave delay: a number (s) or a table {kind, value, amplitude, ...}."""
    T_s: DelaySpec = DelaySpec()
    """Slave-to-master delay: a number (s) or a table."""
    jitter_m: float = 0.0
    """Extra random delay on T_m, uniform in [0, jitter_m), s."""
    jitter_s: float = 0.0
    """Extra random delay on T_s, s."""
    loss_m: float = param(0.0, like=LOSS)
    """Probability that a master-to-slave sample is lost (the last one is held), in [0, 0.99]."""
    loss_s: float = param(0.0, like=LOSS)
    """Probability that a slave-to-master sample is lost, in [0, 0.99]."""
    loss_model_m: str = param("bernoulli", like=LOSS_MODEL)
    """How master-to-slave samples are lost: 'bernoulli' (each with probability loss_m) or
    'gilbert_elliott' (in bursts: the ge_ keys)."""
    loss_model_s: str = param("bernoulli", like=LOSS_MODEL)
    """The same, slave to master."""
    ge_p_m: float = param(0.01, like=GE_P)
    """Gilbert-Elliott, master to slave: probability per step of going from good to bad."""
    ge_p_s: float = param(0.01, like=GE_P)
    """The same, slave to master."""
    ge_r_m: float = param(0.25, like=GE_R)
    """Gilbert-Elliott: probability per step of going from bad to good (bursts of 1/r steps)."""
    ge_r_s: float = param(0.25, like=GE_R)
    """The same, slave to master."""
    ge_loss_good_m: float = param(0.0, like=LOSS)
    """Gilbert-Elliott: loss probability in the good state."""
    ge_loss_good_s: float = param(0.0, like=LOSS)
    """The same, slave to master."""
    ge_loss_bad_m: float = param(1.0, like=GE_LOSS_BAD)
    """Gilbert-Elliott: loss probability in the bad state."""
    ge_loss_bad_s: float = param(1.0, like=GE_LOSS_BAD)
    """The same, slave to master."""
    jitter_dist_m: str = param("uniform", like=JITTER_DIST)
    """Distribution of jitter_m's extra delay: 'uniform' J u, 'normal' J |z|, 'pareto'
    J ((1 - u)^(-1/alpha) - 1)."""
    jitter_dist_s: str = param("uniform", like=JITTER_DIST)
    """The same, on T_s."""
    jitter_alpha_m: float = param(2.5, like=JITTER_ALPHA)
    """Shape alpha of a Pareto jitter on T_m (mean J / (alpha - 1))."""
    jitter_alpha_s: float = param(2.5, like=JITTER_ALPHA)
    """The same, on T_s."""
    max_delay: float = MAX_DELAY
    """Longest delay the channel keeps history for, s."""
    max_delay_rate: tuple[float, ...] = param((0.4,), like=DELAY_RATE)
    """Largest rate at which the delivered delay follows a change, s/s, in [0, 0.99]: one
    value for both directions or [T_m, T_s]. 0: a change takes effect at once. The default
    keeps 20 % below the largest rate (0.5) at which (16) as written holds the sandbox's
    constraint through live changes (docs/findings.md)."""
    accel_cutoff: float = 0.0
    """Cut-off of the first-order low-pass on the q'' each arm sends (and feeds its own NN),
    Hz; 0 (the default, as the paper writes it) sends the raw plant acceleration. A filter
    lags the feedforward M_o q''(t - T) and, under a 600 ms delay, destabilises (16)."""

    def __post_init__(self) -> None:
        non_negative("accel_cutoff", self.accel_cutoff)
        non_negative("jitter_m", self.jitter_m)
        non_negative("jitter_s", self.jitter_s)
        check_params(self)  # loss_m, loss_s, the network models, max_delay_rate
        for tag in ("m", "s"):
            bursty = getattr(self, f"loss_model_{tag}") == "gilbert_elliott"
            check(
                not (bursty and getattr(self, f"loss_{tag}") > 0.0),
                f"loss_{tag}",
                f"is the Bernoulli loss; with loss_model_{tag} = 'gilbert_elliott' give "
                f"ge_loss_good_{tag} and ge_loss_bad_{tag} instead",
            )
        in_range("max_delay", self.max_delay, 0.0, 60.0, open_lo=True)
        check(len(self.max_delay_rate) in (1, 2), "max_delay_rate", "must have 1 or 2 values")
        for name in ("T_m", "T_s"):
            spec: DelaySpec = getattr(self, name)
            jitter = self.jitter_m if name == "T_m" else self.jitter_s
            if spec.kind == "trace":
                i = spec.delays.index(spec.max)
                where = f"the trace {spec.file}" if spec.file else "the trace"
                check(
                    spec.max + jitter <= self.max_delay,
                    name,
                    f"{where} reaches {spec.max} s (at t = {spec.times[i]} s)"
                    + (f" plus jitter {jitter} s" if jitter else "")
                    + f", above max_delay = {self.max_delay} s",
                )
            check(
                spec.max + jitter <= self.max_delay,
                name,
                f"can reach {spec.max + jitter} s, above max_delay = {self.max_delay} s",
            )

    def link(self, direction: int) -> LinkModel:
        """The loss and jitter models of direction 0 (master to slave) or 1."""
        tag = "ms"[direction]
        return LinkModel(**{f.name: getattr(self, f"{f.name}_{tag}") for f in fields(LinkModel)})


@dataclass(frozen=True)
class EnvelopeBound:
    """One bound k(t) = (k0 - k_inf) exp(-l t) + k_inf of (8), per joint."""

    k0: tuple[float, ...] = param((1.5,), like=ENVELOPE_BOUND)
    """Initial bound, rad (per joint, or one value)."""
    k_inf: tuple[float, ...] = param((0.05,), like=ENVELOPE_BOUND)
    """Final bound, rad."""
    l: tuple[float, ...] = param((1.6,), like=ENVELOPE_RATE)
    """Decay rate, 1/s."""

    def __post_init__(self) -> None:
        check_params(self)


@dataclass(frozen=True)
class EnvelopeSection:
    """[envelope]: k0, k_inf, l for every bound; [envelope.master_a] etc. override one."""

    k0: tuple[float, ...] = (1.5,)
    """Initial bound, rad."""
    k_inf: tuple[float, ...] = (0.05,)
    """Final bound, rad."""
    l: tuple[float, ...] = (1.6,)
    """Decay rate, 1/s."""
    master_a: EnvelopeBound | None = None
    """Override of k_a at the master (the lower bound: e > -k_a)."""
    master_b: EnvelopeBound | None = None
    """Override of k_b at the master (the upper bound: e < k_b)."""
    slave_a: EnvelopeBound | None = None
    """Override of k_a at the slave."""
    slave_b: EnvelopeBound | None = None
    """Override of k_b at the slave."""

    def __post_init__(self) -> None:
        EnvelopeBound(self.k0, self.k_inf, self.l)  # validates

    def bound(self, which: str) -> EnvelopeBound:
        """The bound 'master_a', 'master_b', 'slave_a' or 'slave_b'."""
        override = getattr(self, which)
        return override if override is not None else EnvelopeBound(self.k0, self.k_inf, self.l)


@dataclass(frozen=True)
class ControllerSection:
    """[controller]: which law closes the loop."""

    name: str = dataclasses.field(default_factory=_default_law)
    """The law: a registry name (:mod:`teleop_live.controllers`; the default is the paper's
    law), an installed plugin's name, ``path/to/law.py:ClassName`` (relative to the working
    folder or to the scenario file) or ``module:ClassName``."""
    torque_limit: float = param(0.0, like=TORQUE_LIMIT)
    """Saturate every joint torque at +-torque_limit, N m (0: no limit)."""
    recovery: str = param("reseed", like=RECOVERY)
    """What the barrier law does at its barrier: "reseed" (the discrete-time-safe form of
    (16), and the envelope re-seeded from the error after an excursion, see
    teleop_live/maths/recovery.py) or "none" (the paper's (16) as written, for the reproduction)."""
    recovery_margin: float = param(0.5, like=RECOVERY_MARGIN)
    """||xi|| a recovery re-seeds the envelope to, in (0, 1); the recovery ends once ||xi||
    on the configured envelope is below (1 + margin) / 2."""

    def __post_init__(self) -> None:
        from teleop_live.controllers import resolve_name

        if ":" not in self.name:  # a file or module is loaded with the scenario's folder known
            resolve_name(self.name)
        check_params(self)  # torque_limit, recovery, recovery_margin


HUMAN_KINDS = (
    "none", "constant", "profile", "sine", "operator", "cartesian", "cartesian_sine",
    "cartesian_profile", "multisine",
)  # fmt: skip
"""The kinds of [human]; a kind's index is its code in the compiled step (``_human``)."""
CARTESIAN_KINDS = ("cartesian", "cartesian_sine", "cartesian_profile")
"""The kinds whose force is a force at the master's end effector, applied as J^T f."""
PROFILE_KINDS = ("profile", "cartesian_profile")
"""The kinds given as knots: ``times`` and one row of ``forces`` per time."""
SPACES = ("joint", "cartesian")
"""Where a multisine pushes: per joint, or at the master's end effector as J^T f."""
PHASES = ("schroeder", "random")
"""The phases of a multisine's tones: Schroeder's (a low crest factor), or uniform random."""


@dataclass(frozen=True)
class HumanSection:
    """[human]: the operator's force F_h on the master (joint torques)."""

    kind: str = "none"
    """none, constant, profile (piecewise linear), sine, operator (PD spring to q_d(t)), or a
    force at the master's end effector: cartesian (constant), cartesian_sine or
    cartesian_profile (piecewise linear), applied as F_h = J(q)^T f with J the translational
    Jacobian at the end effector (the handle's path); or multisine, bias + force sum_i
    sin(2 pi f_i t + phi_i), per joint or at the end effector (``space``)."""
    force: tuple[float, ...] = ()
    """constant: F_h; sine: its amplitude, per joint; cartesian, cartesian_sine: f (its
    amplitude) at the end effector, 3 components in the master's base frame; multisine: each
    tone's amplitude, per joint or 3 components (N m, N)."""
    times: tuple[float, ...] = ()
    """profile, cartesian_profile: knot times, s (increasing)."""
    forces: tuple[tuple[float, ...], ...] = ()
    """profile: F_h at each knot, per joint; cartesian_profile: f at each knot, 3 components
    in the master's base frame (N m, N; linear in between, held before the first knot and
    after the last)."""
    frequency: float = 0.0
    """sine: frequency, Hz."""
    offset: float = 0.0
    """operator: q_d = offset + amplitude sin(omega t) on every joint, rad."""
    amplitude: float = 0.0
    """operator: amplitude of q_d, rad."""
    omega: float = 0.0
    """operator: angular frequency of q_d, rad/s."""
    kp: float = 0.0
    """operator: stiffness of the virtual operator, N m/rad."""
    kd: float = 0.0
    """operator: damping of the virtual operator, N m s/rad."""
    space: str = param("joint", choices=SPACES)
    """multisine: "joint" (``force`` and ``bias`` per joint, N m) or "cartesian" (3
    components at the master's end effector, N, applied as J^T f)."""
    f_min: float = param(0.1, gt=0.0, unit="Hz")
    """multisine: the lowest tone, Hz (log-spaced tones from f_min to f_max)."""
    f_max: float = param(10.0, gt=0.0, unit="Hz")
    """multisine: the highest tone, Hz (at least f_min)."""
    count: int = param(20, ge=1, unit="-")
    """multisine: how many tones, -."""
    period: float = param(10.0, gt=0.0, unit="s")
    """multisine: its period, s; every tone is an integer multiple of 1/period."""
    phases: str = param("schroeder", choices=PHASES)
    """multisine: Schroeder's phases or uniform random ones (drawn from ``seed``)."""
    seed: int = param(0, ge=0, unit="-")
    """multisine: seed of the random phases, -."""
    frequencies: tuple[float, ...] = ()
    """multisine: the tones given explicitly, Hz, each a multiple of 1/period (empty: from
    f_min, f_max, count)."""
    bias: tuple[float, ...] = ()
    """multisine: a constant force added, per joint or 3 components as ``force`` (empty:
    none; N m, N)."""

    @property
    def at_end_effector(self) -> bool:
        """Whether the force is applied at the master's end effector, as J^T f."""
        return self.kind in CARTESIAN_KINDS or (
            self.kind == "multisine" and self.space == "cartesian"
        )

    def __post_init__(self) -> None:
        check(self.kind in HUMAN_KINDS, "kind", f"must be one of {', '.join(HUMAN_KINDS)}")
        check_params(self)  # space, f_min, f_max, count, period, phases, seed
        if self.kind in PROFILE_KINDS:
            check(len(self.times) >= 1, "times", "must list at least one knot")
            check(len(self.times) == len(self.forces), "forces", "must have one row per time")
            check(
                all(b > a for a, b in zip(self.times, self.times[1:], strict=False)),
                "times",
                "must increase",
            )
        if self.kind == "cartesian_profile":
            check(
                all(len(row) == 3 for row in self.forces),
                "forces",
                "must have 3 components (N) per row for cartesian_profile",
            )
            check(
                all(math.isfinite(f) for row in self.forces for f in row),
                "forces",
                "must be finite",
            )
        elif self.kind in CARTESIAN_KINDS:
            check(len(self.force) == 3, "force", f"must have 3 components (N) for {self.kind}")
            check(all(math.isfinite(f) for f in self.force), "force", "must be finite")
        if self.kind == "multisine":
            self._check_multisine()
        if self.kind == "operator":
            positive("kp", self.kp)
            non_negative("kd", self.kd)
        non_negative("frequency", self.frequency)
        non_negative("omega", self.omega)

    def _check_multisine(self) -> None:
        cart = self.space == "cartesian"
        check(len(self.force) >= 1, "force", "must give each tone's amplitude for multisine")
        if cart:
            check(len(self.force) == 3, "force", "must have 3 components (N) for a Cartesian one")
            check(len(self.bias) in (0, 3), "bias", "must have 3 components (N) or none")
        check(all(math.isfinite(f) for f in self.force + self.bias), "force", "must be finite")
        check(self.f_max >= self.f_min, "f_max", f"must be at least f_min = {self.f_min} Hz")
        for f in self.frequencies:
            k = f * self.period
            check(
                f > 0.0 and abs(k - round(k)) <= 1e-9 * max(1.0, k),
                "frequencies",
                f"must be positive multiples of 1/period = {1.0 / self.period} Hz, got {f}",
            )


@dataclass(frozen=True)
class EnvironmentSection:
    """[environment]: an optional spring-damper wall at the slave's end effector (F_e)."""

    wall: bool = False
    """Whether the wall exists."""
    point: tuple[float, ...] = (0.6, 0.0, 0.0)
    """A point on the wall, slave base frame, m."""
    normal: tuple[float, ...] = (-1.0, 0.0, 0.0)
    """Unit normal pointing from the wall into free space."""
    stiffness: float = 2000.0
    """Wall stiffness, N/m."""
    damping: float = 20.0
    """Wall damping, N s/m."""

    def __post_init__(self) -> None:
        check(len(self.point) == 3, "point", "must have 3 components")
        check(len(self.normal) == 3, "normal", "must have 3 components")
        norm = math.sqrt(sum(x * x for x in self.normal))
        check(norm > 1e-9, "normal", "must not be zero")
        non_negative("stiffness", self.stiffness)
        non_negative("damping", self.damping)


@dataclass(frozen=True)
class SensorSection:
    """[sensor]: the force sensor at each port, as a law with ports reads it (F_h at the
    master, F_e at the slave, in joint space and at the end effector): the true force plus a
    bias and white noise, low-passed (first order) and sampled at a rate (held between
    samples). The defaults are an ideal sensor: the true force, every step."""

    noise: float = 0.0
    """Standard deviation of the noise on each component, N m (N at the end effector); 0:
    none."""
    bias: float = 0.0
    """Constant offset added to each component, N m (N at the end effector)."""
    cutoff: float = 0.0
    """Cut-off of the first-order low-pass, Hz; 0: unfiltered."""
    rate: float = 0.0
    """Readings per second, Hz (held in between; at most one per step); 0: every step."""

    def __post_init__(self) -> None:
        for name in ("noise", "cutoff", "rate"):
            non_negative(name, getattr(self, name))
        check(math.isfinite(self.bias), "bias", "must be finite")


SECTIONS: dict[str, type] = {
    "scenario": SimSection,
    "robot": RobotSection,
    "plant": PlantSection,
    "initial": InitialSection,
    "channel": ChannelSection,
    "envelope": EnvelopeSection,
    "controller": ControllerSection,
    "human": HumanSection,
    "environment": EnvironmentSection,
    "sensor": SensorSection,
}


@dataclass(frozen=True)
class Scenario:
    """A whole scenario. ``gains`` maps controller names to their Gains dataclass."""

    sim: SimSection = SimSection()
    robot: RobotSection = RobotSection()
    plant: PlantSection = PlantSection()
    initial: InitialSection = InitialSection()
    channel: ChannelSection = ChannelSection()
    envelope: EnvelopeSection = EnvelopeSection()
    controller: ControllerSection = ControllerSection()
    human: HumanSection = HumanSection()
    environment: EnvironmentSection = EnvironmentSection()
    sensor: SensorSection = SensorSection()
    gains: dict[str, Any] = field(default_factory=dict)
    path: str = ""
    """The file it was read from (URDF paths are relative to it)."""

    def urdf_path(self, side: str = "master") -> Path:
        name = (
            self.robot.urdf_slave if side == "slave" and self.robot.urdf_slave else self.robot.urdf
        )
        return resolve_urdf(name, Path(self.path).parent if self.path else None)

    def gains_for(self, name: str) -> Any:
        """The gains of controller ``name`` (the file's, or defaults); a law whose
        ``gains_from`` names another falls back to that one's (the paper compares (38) with
        (16) at equal gains)."""
        from teleop_live.controllers import load

        cls = load(name, self._folder)
        if cls.name in self.gains:
            return self.gains[cls.name]
        if cls.gains_from is not None and cls.gains_from in self.gains:
            return self.gains[cls.gains_from]
        return cls.Gains()

    @property
    def _folder(self) -> Path | None:
        return Path(self.path).parent if self.path else None

    def with_controller(self, name: str) -> Scenario:
        from teleop_live.controllers import resolve_name, spec_of

        key = resolve_name(name, self._folder)
        return dataclasses.replace(
            self, controller=dataclasses.replace(self.controller, name=spec_of(key))
        )

    def with_duration(self, duration: float) -> Scenario:
        return dataclasses.replace(self, sim=dataclasses.replace(self.sim, duration=duration))


def resolve_urdf(name: str, base: Path | None) -> Path:
    """A URDF path: absolute, relative to the scenario file, or a file in the urdf/ folder."""
    p = Path(name).expanduser()
    if p.is_absolute():
        return p
    candidates = ([base / p] if base is not None else []) + [Path.cwd() / p, URDF_DIR / p]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    return candidates[0].resolve()


def _delay(value: Any, where: str, base: Path | None = None) -> DelaySpec:
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number of seconds or a table")
    if isinstance(value, (int, float)):
        if not math.isfinite(value) or value < 0:
            raise ConfigError(f"{where} must be a delay >= 0 s, got {value}")
        return DelaySpec("constant", float(value))
    if isinstance(value, dict):
        file = value.get("file")
        if file is not None and value.get("kind") == "trace":
            if not isinstance(file, str) or not file:
                raise ConfigError(f"{where}.file must name a CSV file, got {file!r}")
            if "times" in value or "delays" in value:
                raise ConfigError(f"{where}: give file or times and delays, not both")
            path = Path(file).expanduser()
            if not path.is_absolute():
                path = (base if base is not None else Path.cwd()) / path
            times, delays = read_trace(path, f"{where}.file")
            value = {**value, "times": times, "delays": delays}
        return build(DelaySpec, value, where)
    raise ConfigError(f"{where} must be a number of seconds or a table, got {value!r}")


def scenario_from_dict(data: dict[str, Any], path: str = "") -> Scenario:
    """Validate a parsed TOML document into a :class:`Scenario`."""
    from teleop_live.controllers import REGISTRY, load, make_gains, resolve_name

    unknown = sorted(set(data) - set(SECTIONS) - {"gains"})
    if unknown:
        raise ConfigError(
            f"unknown section [{unknown[0]}] (known: {', '.join([*SECTIONS, 'gains'])})"
        )
    parts: dict[str, Any] = {}
    base = Path(path).parent if path else None
    for name, cls in SECTIONS.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{name}] must be a table")
        if name == "channel":
            table = dict(table)
            for key in ("T_m", "T_s"):
                if key in table:
                    table[key] = _delay(table[key], f"channel.{key}", base)
        parts["sim" if name == "scenario" else name] = build(cls, table, name)
    if ":" in parts["controller"].name:
        load(parts["controller"].name, base)  # a user's law: its gains table may follow
    gains_table = data.get("gains", {})
    if not isinstance(gains_table, dict):
        raise ConfigError("[gains] must be a table of [gains.<controller>] tables")
    gains: dict[str, Any] = {}
    for cname, values in gains_table.items():
        try:
            key = resolve_name(cname)
        except ConfigError:
            raise ConfigError(
                f"unknown key gains.{cname} (known controllers: {', '.join(REGISTRY)})"
            ) from None
        gains[key] = make_gains(key, values)
    return Scenario(**parts, gains=gains, path=path)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file (or a preset name such as 'paper_sim')."""
    p = Path(path)
    if not p.suffix and not p.exists():
        p = PRESETS_DIR / f"{p.name}.toml"
    if not p.is_file():
        raise ConfigError(f"scenario file not found: {path}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p.name} is not valid TOML: {exc}") from None
    return scenario_from_dict(data, str(p.resolve()))


def list_presets() -> list[str]:
    """Names of the scenario files in web_config/scenarios/."""
    return sorted(f.stem for f in PRESETS_DIR.glob("*.toml"))
