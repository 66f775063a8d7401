"""Every Zenoh command, declared once: one frozen dataclass each.

A declaration carries all there is to know about a command:

- its wire ``type`` and an example (:func:`command`);
- its fields, each with its type, bounds, unit and doc (:func:`~teleop_live.core.params.param`);
- which node of a split deployment applies it (``at``) and which one answers it
  (:meth:`Command.answerer`), and whether a split deployment takes it at all (``split``);
- its own budget, for a command that costs the loop far more than a step (``budget``);
- its effect, :meth:`Command.apply`, on a :class:`CommandTarget`: the live server, or one
  node of a split deployment.

The parser (:func:`parse_command`), the server's and the nodes' dispatch, the guard's budgets,
the dashboard's input ranges (``command_params(Delay)["T_s"].gui_range()``) and the command
table of docs/zenoh.md (:func:`command_table`) all read these declarations. Adding a command
is its declaration here (or in a module that is imported before the server starts: the
registry is :data:`COMMAND_TYPES`), plus a control in the dashboard where it shows one.
Like :mod:`teleop_live.wire.schema`, this module imports neither the simulation nor the
dashboard.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np

from teleop_live.core.params import (
    DELAY,
    DELAY_RATE,
    ENVELOPE_BOUND,
    ENVELOPE_RATE,
    GE_LOSS_BAD,
    GE_P,
    GE_R,
    HANDLE_STIFFNESS,
    HANDLE_STIFFNESS_MAX,
    HUMAN_FORCE,
    JITTER_ALPHA,
    JITTER_DIST,
    LOSS,
    LOSS_MODEL,
    RECORDING_FORMATS,
    RECOVERY,
    SPEED,
    TORQUE_LIMIT,
    Param,
    check_params,
    from_json,
    param,
    params,
    short_repr,
)

SCHEMA_VERSION = 1

SIDES = ("master", "slave")
"""The nodes of a split deployment, in the order ``at`` lists them."""


class CommandError(ValueError):
    """A command that cannot be applied; the message names the problem."""


C = TypeVar("C", bound="Command")

COMMAND_TYPES: dict[str, type[Command]] = {}
"""Wire ``type`` -> command class, in the order of docs/zenoh.md."""


class CommandTarget(Protocol):
    """What a command's effect acts on: the live server, or one node of a split deployment.

    ``sim`` is the simulation it steps (a node's holds its own arm). The methods are the
    effects that act on the loop rather than on the simulation; a node of a split deployment
    gives its own where they differ (a reset or a new scenario starts a new session)."""

    sim: Any

    def check_law(self, name: str) -> None: ...
    def pause_clock(self) -> None: ...
    def resume_clock(self) -> None: ...
    def step_paused(self, n: int) -> None: ...
    def set_speed(self, factor: float) -> None: ...
    def set_every_sample(self, on: bool) -> None: ...
    def reset_session(self) -> None: ...
    def load_scenario(self, name: str | None, path: str | None) -> None: ...
    def start_recording(self, fmt: str, command_id: Any) -> None: ...
    def stop_recording(self, command_id: Any) -> None: ...


def command(
    kind: str,
    example: dict[str, Any],
    *,
    at: tuple[str, ...] = SIDES,
    split: bool = True,
    budget: tuple[float, int] | None = None,
) -> Any:
    """Register a command class under wire type ``kind``.

    - ``example``: its fields in docs/zenoh.md's example;
    - ``at``: the nodes of a split deployment that apply it (the first answers it unless the
      class's :meth:`~Command.answerer` says otherwise);
    - ``split``: False for a command that only the single-process server can apply (the
      master refuses it, the slave ignores it);
    - ``budget``: (commands a second, burst) of its own, within the overall budget, for a
      command that costs the loop far more than a step; over it the guard refuses it.
    """
    if kind in COMMAND_TYPES:
        raise ValueError(f"command type '{kind}' is declared twice")
    if not at or any(side not in SIDES for side in at):
        raise ValueError(f"command '{kind}': at must name sides among {SIDES}, got {at}")
    if budget is not None and not (budget[0] > 0 and budget[1] >= 1):
        raise ValueError(f"command '{kind}': budget is (rate > 0, burst >= 1), got {budget}")

    def register(cls: type[C]) -> type[C]:
        if cls.apply is Command.apply:
            raise TypeError(f"command '{kind}' ({cls.__name__}) declares no effect: apply()")
        cls.type = kind
        cls.example = example
        cls.at = tuple(side for side in SIDES if side in at)
        cls.split = split
        cls.budget = budget
        COMMAND_TYPES[kind] = cls
        return cls

    return register


@dataclass(frozen=True, kw_only=True)
class Command:
    """The base of every command: ``type`` names it on the wire; ``id`` (any JSON value,
    optional) is echoed in the events that answer it."""

    type: ClassVar[str] = ""
    example: ClassVar[dict[str, Any]] = {}
    at: ClassVar[tuple[str, ...]] = SIDES
    """The nodes of a split deployment that apply it (:func:`command`)."""
    split: ClassVar[bool] = True
    """Whether a split deployment takes it (:func:`command`)."""
    budget: ClassVar[tuple[float, int] | None] = None
    """Its own (rate, burst), or None (:func:`command`)."""
    at_least_one: ClassVar[bool] = False
    """Whether every field is optional but one of them must be given."""

    id: Any = None
    """Any JSON value; echoed in the events that answer the command."""

    def __post_init__(self) -> None:
        check_params(self, CommandError)
        if self.at_least_one and not self.changes():
            names = ", ".join(command_params(type(self)))
            raise CommandError(f"{self.type} needs at least one of {names}")
        self.check()

    def check(self) -> None:
        """Rules across fields (a subclass's); raise :class:`CommandError`."""

    def apply(self, target: CommandTarget) -> bool:
        """Its effect on ``target`` (the loop thread calls it); True if the info message
        changed. Raise :class:`~teleop_live.core.errors.TeleopError` (or ValueError) to
        refuse it: the answer is an ``error`` event with the message."""
        raise NotImplementedError(f"{type(self).__name__} declares no effect")

    def answerer(self) -> str:
        """The node of a split deployment that answers it (its ``applied`` event)."""
        return self.at[0]

    def changes(self) -> dict[str, Any]:
        """The fields given (not None), without ``id``."""
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name != "id" and getattr(self, f.name) is not None
        }

    def to_json(self) -> dict[str, Any]:
        """The wire form (without ``v``): ``type``, the fields given, ``id`` if set."""
        out: dict[str, Any] = {"type": self.type}
        for name, value in self.changes().items():
            out[name] = list(value) if isinstance(value, tuple) else value
        if self.id is not None:
            out["id"] = self.id
        return out


def command_params(cls: type[Command]) -> dict[str, Param]:
    """Field name -> :class:`~teleop_live.core.params.Param` of a command, without ``id``."""
    return {name: spec for name, spec in params(cls).items() if name != "id"}


# --- the commands, in the order of docs/zenoh.md ---------------------------------------------
@command("human_force", {"fh": [1.0, 0.5]}, at=("master",))
@dataclass(frozen=True, kw_only=True)
class HumanForce(Command):
    """F_h from the sliders, added to the scenario's F_h."""

    fh: tuple[float, ...] = param(
        like=HUMAN_FORCE, length="n", slider=(-20.0, 20.0), step=0.1,
        doc="n floats, one per joint",
    )  # fmt: skip

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_human_force(np.asarray(self.fh))
        return False


@command("handle", {"active": True, "target": [0.5, 0, 0.4], "stiffness": 200}, at=("master",))
@dataclass(frozen=True, kw_only=True)
class Handle(Command):
    """The drag handle: a spring J^T K (target - p) on the master's end effector while active."""

    active: bool = param(doc="true while dragged; false releases it (F_h from it is zero)")
    target: tuple[float, ...] | None = param(
        None, unit="m", length=3, doc="[x, y, z] in the master's base frame (needed if active)"
    )
    stiffness: float | None = param(
        None, like=HANDLE_STIFFNESS, slider=(0.1, HANDLE_STIFFNESS_MAX), doc="the spring's K"
    )

    def check(self) -> None:
        if self.active and self.target is None:
            raise CommandError("an active handle needs target")

    def apply(self, target: CommandTarget) -> bool:
        where = np.asarray(self.target) if self.active and self.target is not None else None
        target.sim.set_handle(where, self.stiffness)
        return False


@command("delay", {"T_m": 0.3, "T_s": 0.3})
@dataclass(frozen=True, kw_only=True)
class Delay(Command):
    """Constant delays, jitter and loss of the channel, and its network models per direction
    (Gilbert-Elliott loss, the jitter's distribution: docs/scenario.md); the fields left out
    stay. A delay above the scenario's `[channel] max_delay` (5 s by default) is refused by
    the simulation."""

    at_least_one: ClassVar[bool] = True

    T_m: float | None = param(None, like=DELAY, doc="master-to-slave delay")
    T_s: float | None = param(None, like=DELAY, doc="slave-to-master delay")
    jitter_m: float | None = param(None, like=DELAY, doc="extra random delay on T_m")
    jitter_s: float | None = param(None, like=DELAY, doc="extra random delay on T_s")
    loss_m: float | None = param(
        None, like=LOSS, doc="probability a master-to-slave sample is lost"
    )
    loss_s: float | None = param(
        None, like=LOSS, doc="probability a slave-to-master sample is lost"
    )
    max_delay_rate: float | None = param(
        None, like=DELAY_RATE, doc="rate the delivered delays slew at (0: at once)"
    )
    loss_model_m: str | None = param(
        None, like=LOSS_MODEL, doc="master-to-slave losses: independent, or in bursts"
    )
    loss_model_s: str | None = param(None, like=LOSS_MODEL, doc="the same, slave to master")
    ge_p_m: float | None = param(
        None, like=GE_P, step=0.001, doc="Gilbert-Elliott: P(good to bad) per step, master to slave"
    )
    ge_p_s: float | None = param(None, like=GE_P, step=0.001, doc="the same, slave to master")
    ge_r_m: float | None = param(
        None, like=GE_R, doc="Gilbert-Elliott: P(bad to good) per step; bursts of 1/r steps"
    )
    ge_r_s: float | None = param(None, like=GE_R, doc="the same, slave to master")
    ge_loss_good_m: float | None = param(
        None, like=LOSS, doc="Gilbert-Elliott: loss probability in the good state"
    )
    ge_loss_good_s: float | None = param(None, like=LOSS, doc="the same, slave to master")
    ge_loss_bad_m: float | None = param(
        None, like=GE_LOSS_BAD, doc="Gilbert-Elliott: loss probability in the bad state"
    )
    ge_loss_bad_s: float | None = param(None, like=GE_LOSS_BAD, doc="the same, slave to master")
    jitter_dist_m: str | None = param(
        None, like=JITTER_DIST, doc="distribution of jitter_m's extra delay"
    )
    jitter_dist_s: str | None = param(None, like=JITTER_DIST, doc="the same, on T_s")
    jitter_alpha_m: float | None = param(
        None,
        like=JITTER_ALPHA,
        slider=(1.1, 10.0),
        step=0.1,
        doc="shape alpha of a Pareto jitter_m",
    )
    jitter_alpha_s: float | None = param(
        None, like=JITTER_ALPHA, slider=(1.1, 10.0), step=0.1, doc="the same, on T_s"
    )

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_channel(**self.changes())  # refuses a delay beyond max_delay
        return True

    def answerer(self) -> str:
        """Both nodes apply it (the laws' default gains follow both delays); T_m, its jitter,
        loss and network models act at the slave's receiver and T_s's at the master's, which
        answers unless only the master-to-slave direction changes."""
        given = self.changes().keys()
        if any(key.endswith("_s") for key in given) or "max_delay_rate" in given:
            return "master"
        return "slave"


@command("controller", {"name": "p_d", "gains": {"Kp": 20}}, budget=(10.0, 10))
@dataclass(frozen=True, kw_only=True)
class Controller(Command):
    """Switch the law (its adaptive state starts fresh), optionally with gain changes."""

    name: str = param(
        doc="a law the server knows: the info message's `controllers` (the shipped ones, "
        "installed plugins, and files the operator loaded)"
    )
    gains: dict[str, Any] = param(default_factory=dict, doc="{field: value} of that controller")
    recovery: str | None = param(
        None, like=RECOVERY, doc="at the barrier: `reseed` (safe law) or `none`"
    )

    def apply(self, target: CommandTarget) -> bool:
        target.check_law(self.name)  # a file or module must have been loaded by the operator
        if self.recovery is not None:
            target.sim.recovery = self.recovery
        target.sim.set_controller(self.name, dict(self.gains))
        return True


@command("demo", {"active": False}, at=("master",))
@dataclass(frozen=True, kw_only=True)
class Demo(Command):
    """The scenario's scripted F_h on or off: the sandbox's demo motion (a virtual operator);
    a dragged handle overrides it while dragged."""

    active: bool = param(doc="true: the scripted F_h acts; false: only sliders and handle")

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_script(self.active)
        return True


@command("gains", {"gains": {"K1": 80}})
@dataclass(frozen=True, kw_only=True)
class Gains(Command):
    """Change the active controller's gains, keeping its adaptive state."""

    gains: dict[str, Any] = param(
        doc="{field: value}; bounds and units per field in the info message"
    )

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_gains(dict(self.gains))
        return True


@command("envelope", {"k0": 1.0, "k_inf": 0.1, "l": 2}, budget=(50.0, 20))
@dataclass(frozen=True, kw_only=True)
class Envelope(Command):
    """New bounds k(t) of (8) for both sides; the envelope restarts now."""

    at_least_one: ClassVar[bool] = True

    k0: float | None = param(None, like=ENVELOPE_BOUND, step=0.01, doc="initial bound")
    k_inf: float | None = param(None, like=ENVELOPE_BOUND, step=0.01, doc="final bound")
    l: float | None = param(None, like=ENVELOPE_RATE, step=0.01, doc="decay rate")

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_envelope(**self.changes())
        return True


@command("torque_limit", {"value": 10})
@dataclass(frozen=True, kw_only=True)
class TorqueLimit(Command):
    """Saturate every joint torque at +-value."""

    value: float = param(like=TORQUE_LIMIT, doc="0 for none")

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_torque_limit(self.value)
        return True


@command("wall", {"stiffness": 5000, "offset": 0.01}, budget=(50.0, 20))
@dataclass(frozen=True, kw_only=True)
class Wall(Command):
    """The wall's stiffness, damping and place along its normal, in force from the next step
    (a scenario with `[environment] wall = true`; refused without one); the fields left out
    stay."""

    at_least_one: ClassVar[bool] = True

    stiffness: float | None = param(
        None, unit="N/m", ge=0.0, le=1e6, step=100.0, doc="the wall's spring"
    )
    damping: float | None = param(
        None, unit="N s/m", ge=0.0, le=1e4, step=1.0, doc="the wall's damper"
    )
    offset: float | None = param(
        None, unit="m", ge=-0.5, le=0.5, step=0.001,
        doc="the wall's place along its normal from the scenario's point (> 0: out, "
        "towards the slave; 0: the scenario's)",
    )  # fmt: skip

    def apply(self, target: CommandTarget) -> bool:
        target.sim.set_wall(**self.changes())  # refused without a wall
        return True

    def answerer(self) -> str:
        """The slave, where the wall acts, answers; the master applies it too, for the info
        message that shows it."""
        return "slave"


@command("pause", {}, split=False)
@dataclass(frozen=True, kw_only=True)
class Pause(Command):
    """Stop the clock (state keeps being published)."""

    def apply(self, target: CommandTarget) -> bool:
        target.pause_clock()
        return False


@command("resume", {}, split=False)
@dataclass(frozen=True, kw_only=True)
class Resume(Command):
    """Run again from where it paused."""

    def apply(self, target: CommandTarget) -> bool:
        target.resume_clock()
        return False


@command("reset", {}, budget=(10.0, 10))
@dataclass(frozen=True, kw_only=True)
class Reset(Command):
    """Back to t = 0: initial state, empty channel, fresh adaptation."""

    def apply(self, target: CommandTarget) -> bool:
        target.reset_session()
        return True


@command("step", {"n": 10}, split=False)
@dataclass(frozen=True, kw_only=True)
class Step(Command):
    """Take n single steps; only while paused."""

    n: int = param(1, ge=1, le=100_000, doc="steps")

    def apply(self, target: CommandTarget) -> bool:
        target.step_paused(self.n)
        return False


@command("speed", {"factor": 2}, split=False)
@dataclass(frozen=True, kw_only=True)
class Speed(Command):
    """Simulated seconds per wall second."""

    factor: float = param(like=SPEED, slider=(0.1, 10.0), step=0.1, doc="speed factor")

    def apply(self, target: CommandTarget) -> bool:
        target.set_speed(self.factor)
        return True


@command("scenario", {"name": "paper_sim"}, budget=(2.0, 5))
@dataclass(frozen=True, kw_only=True)
class LoadScenario(Command):
    """Load a scenario: a preset by name, or a TOML file inside a `--scenario-dir`."""

    name: str | None = param(None, doc="a preset (info `presets`)")
    path: str | None = param(
        None, doc="a file inside a directory the server was given with `--scenario-dir`"
    )

    def check(self) -> None:
        if (self.name is None) == (self.path is None):
            raise CommandError("scenario needs exactly one of name or path")
        field = "name" if self.name is not None else "path"
        if not getattr(self, field):
            raise CommandError(f"scenario {field} must be a non-empty string")

    def apply(self, target: CommandTarget) -> bool:
        target.load_scenario(self.name, self.path)
        return True


@command("publish", {"every_sample": True})
@dataclass(frozen=True, kw_only=True)
class Publish(Command):
    """How often state is published."""

    every_sample: bool = param(doc="every simulated sample (true) or the fixed rate (false)")

    def apply(self, target: CommandTarget) -> bool:
        target.set_every_sample(self.every_sample)
        return False


@command("record", {"active": True, "format": "npz"}, at=("master",), budget=(5.0, 5))
@dataclass(frozen=True, kw_only=True)
class Record(Command):
    """Start or stop recording the live session: every sample the loop steps, into a file the
    server names in its own recording directory (never a path from the command). `recording`
    events say when it starts and stops and the file's size; a query on `<prefix>/recording`
    returns the file."""

    active: bool = param(doc="true: start (refused while recording); false: stop and save")
    format: str = param("npz", choices=RECORDING_FORMATS, doc="the file's format")

    def apply(self, target: CommandTarget) -> bool:
        if self.active:
            target.start_recording(self.format, self.id)
        else:
            target.stop_recording(self.id)
        return True


def command_doc(cls: type[Command]) -> str:
    """The class docstring of a command on one line."""
    return " ".join((cls.__doc__ or "").split())


COMMANDS: dict[str, str] = {kind: command_doc(cls) for kind, cls in COMMAND_TYPES.items()}
"""Command type -> what it does, on one line."""


# --- parsing --------------------------------------------------------------------------------
def parse_command(obj: dict[str, Any], n: int) -> Command:
    """Validate a decoded command for an arm with ``n`` joints into its command class.

    Checks the schema version, the type, every field's presence, type, shape, finiteness and
    range, and the rules across fields. Raises nothing but :class:`CommandError`. Gain names,
    controller and preset names are checked by the server, which knows them.
    """
    if not isinstance(obj, dict):
        raise CommandError("payload must be a JSON object")
    version = obj.get("v", SCHEMA_VERSION)
    if isinstance(version, bool) or version != SCHEMA_VERSION:
        raise CommandError(
            f"schema version {short_repr(version)} is not supported (this is {SCHEMA_VERSION})"
        )
    kind = obj.get("type")
    cls = COMMAND_TYPES.get(kind) if isinstance(kind, str) else None
    if cls is None or not isinstance(kind, str):
        raise CommandError(
            f"unknown command type {short_repr(kind)}; known: {', '.join(COMMAND_TYPES)}"
        )
    body = {k: v for k, v in obj.items() if k not in ("v", "type")}
    return from_json(cls, body, n=n, error=CommandError, label=kind, skip=("id",), id=obj.get("id"))


# --- the table of docs/zenoh.md --------------------------------------------------------------
def _field_cell(name: str, spec: Param, required: bool, default: Any) -> str:
    words = [spec.doc] if spec.doc else []
    if spec.describe():
        words.append(spec.describe())
    if not required and default not in (None, dataclasses.MISSING) and not callable(default):
        words.append(f"default {default}")
    elif not required:
        words.append("optional")
    return f"`{name}`: " + "; ".join(words)


def command_fields(cls: type[Command]) -> list[str]:
    """One description per field of ``cls`` (as the table of docs/zenoh.md shows them)."""
    out = []
    for f in dataclasses.fields(cls):
        if f.name == "id":
            continue
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        out.append(_field_cell(f.name, command_params(cls)[f.name], required, f.default))
    return out


def command_split(cls: type[Command]) -> str:
    """Where a split deployment applies ``cls`` and which node answers it (docs/zenoh.md)."""
    if not cls.split:
        return "not taken: the master refuses it (each node runs at its own clock)"
    where = "both nodes" if cls.at == SIDES else f"the {cls.at[0]}"
    if cls.answerer is not Command.answerer:
        return f"{where}; " + " ".join((cls.answerer.__doc__ or "").split())
    return where + ("; the master answers" if cls.at == SIDES else "")


def command_budget(cls: type[Command]) -> str:
    """A command's own budget, as docs/zenoh.md says it."""
    if cls.budget is None:
        return "the overall one"
    rate, burst = cls.budget
    return f"{rate:g} a second (bursts of {burst})"


def command_table() -> str:
    """The command table of docs/zenoh.md, derived from the command declarations."""
    lines = [
        "| type | what it does | fields | split deployment | budget | example |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind, cls in COMMAND_TYPES.items():
        fields = "<br>".join(command_fields(cls)) or "none"
        if cls.at_least_one:
            fields = "any of:<br>" + fields
        example = json.dumps(
            {"v": SCHEMA_VERSION, "type": kind, **cls.example}, separators=(",", ":")
        )
        cells = [command_doc(cls), fields, command_split(cls), command_budget(cls)]
        cells = [c.replace("|", "\\|") for c in cells]
        lines.append(f"| `{kind}` | " + " | ".join(cells) + f" | `{example}` |")
    return "\n".join(lines) + "\n"
