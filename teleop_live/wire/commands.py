"""Every Zenoh command, one frozen dataclass each: the single definition of its fields.

A command class names its wire ``type``, and each field declares its type, bounds, unit and
doc once (:func:`~teleop_live.core.params.param`). From these definitions derive:

- the parser, :func:`parse_command` (JSON object -> command instance, or :class:`CommandError`);
- the server's dispatch: a handler registered per command class
  (:class:`~teleop_live.live.server.SimServer`);
- the dashboard's input ranges (``command_params(Delay)["T_s"].gui_range()``);
- the command table of docs/zenoh.md, :func:`command_table` (a test keeps the two equal).

Adding a field is one line here plus its handling in the server (or the simulation), e.g.
``recovery: str | None = param(None, like=RECOVERY, doc="...")``: a quantity that the
scenario also takes is declared once in :mod:`teleop_live.core.params` and named by ``like``. A
field's doc is its ``doc=`` (what the docs' table and the GUI show), not a docstring. Like
:mod:`teleop_live.wire.schema`, this module imports neither the simulation nor the dashboard.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from teleop_live.core.params import (
    DELAY,
    DELAY_RATE,
    ENVELOPE_BOUND,
    ENVELOPE_RATE,
    HANDLE_STIFFNESS,
    HANDLE_STIFFNESS_MAX,
    HUMAN_FORCE,
    LOSS,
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


class CommandError(ValueError):
    """A command that cannot be applied; the message names the problem."""


C = TypeVar("C", bound="Command")

COMMAND_TYPES: dict[str, type[Command]] = {}
"""Wire ``type`` -> command class, in the order of docs/zenoh.md."""


def command(kind: str, example: dict[str, Any]) -> Any:
    """Register a command class under wire type ``kind``, with an example for docs/zenoh.md."""

    def register(cls: type[C]) -> type[C]:
        cls.type = kind
        cls.example = example
        COMMAND_TYPES[kind] = cls
        return cls

    return register


@dataclass(frozen=True, kw_only=True)
class Command:
    """The base of every command: ``type`` names it on the wire; ``id`` (any JSON value,
    optional) is echoed in the events that answer it."""

    type: ClassVar[str] = ""
    example: ClassVar[dict[str, Any]] = {}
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
@command("human_force", {"fh": [1.0, 0.5]})
@dataclass(frozen=True, kw_only=True)
class HumanForce(Command):
    """F_h from the sliders, added to the scenario's F_h."""

    fh: tuple[float, ...] = param(
        like=HUMAN_FORCE, length="n", slider=(-20.0, 20.0), step=0.1,
        doc="n floats, one per joint",
    )  # fmt: skip


@command("handle", {"active": True, "target": [0.5, 0, 0.4], "stiffness": 200})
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


@command("delay", {"T_m": 0.3, "T_s": 0.3})
@dataclass(frozen=True, kw_only=True)
class Delay(Command):
    """Constant delays, jitter and loss of the channel; the fields left out stay. A delay above
    the scenario's `[channel] max_delay` (5 s by default) is refused by the simulation."""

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


@command("controller", {"name": "p_d", "gains": {"Kp": 20}})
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


@command("demo", {"active": False})
@dataclass(frozen=True, kw_only=True)
class Demo(Command):
    """The scenario's scripted F_h on or off: the sandbox's demo motion (a virtual operator);
    a dragged handle overrides it while dragged."""

    active: bool = param(doc="true: the scripted F_h acts; false: only sliders and handle")


@command("gains", {"gains": {"K1": 80}})
@dataclass(frozen=True, kw_only=True)
class Gains(Command):
    """Change the active controller's gains, keeping its adaptive state."""

    gains: dict[str, Any] = param(
        doc="{field: value}; bounds and units per field in the info message"
    )


@command("envelope", {"k0": 1.0, "k_inf": 0.1, "l": 2})
@dataclass(frozen=True, kw_only=True)
class Envelope(Command):
    """New bounds k(t) of (8) for both sides; the envelope restarts now."""

    at_least_one: ClassVar[bool] = True

    k0: float | None = param(None, like=ENVELOPE_BOUND, step=0.01, doc="initial bound")
    k_inf: float | None = param(None, like=ENVELOPE_BOUND, step=0.01, doc="final bound")
    l: float | None = param(None, like=ENVELOPE_RATE, step=0.01, doc="decay rate")


@command("torque_limit", {"value": 10})
@dataclass(frozen=True, kw_only=True)
class TorqueLimit(Command):
    """Saturate every joint torque at +-value."""

    value: float = param(like=TORQUE_LIMIT, doc="0 for none")


@command("pause", {})
@dataclass(frozen=True, kw_only=True)
class Pause(Command):
    """Stop the clock (state keeps being published)."""


@command("resume", {})
@dataclass(frozen=True, kw_only=True)
class Resume(Command):
    """Run again from where it paused."""


@command("reset", {})
@dataclass(frozen=True, kw_only=True)
class Reset(Command):
    """Back to t = 0: initial state, empty channel, fresh adaptation."""


@command("step", {"n": 10})
@dataclass(frozen=True, kw_only=True)
class Step(Command):
    """Take n single steps; only while paused."""

    n: int = param(1, ge=1, le=100_000, doc="steps")


@command("speed", {"factor": 2})
@dataclass(frozen=True, kw_only=True)
class Speed(Command):
    """Simulated seconds per wall second."""

    factor: float = param(like=SPEED, slider=(0.1, 10.0), step=0.1, doc="speed factor")


@command("scenario", {"name": "paper_sim"})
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


@command("publish", {"every_sample": True})
@dataclass(frozen=True, kw_only=True)
class Publish(Command):
    """How often state is published."""

    every_sample: bool = param(doc="every simulated sample (true) or the fixed rate (false)")


@command("record", {"active": True, "format": "npz"})
@dataclass(frozen=True, kw_only=True)
class Record(Command):
    """Start or stop recording the live session: every sample the loop steps, into a file the
    server names in its own recording directory (never a path from the command). `recording`
    events say when it starts and stops and the file's size; a query on `<prefix>/recording`
    returns the file."""

    active: bool = param(doc="true: start (refused while recording); false: stop and save")
    format: str = param("npz", choices=RECORDING_FORMATS, doc="the file's format")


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


def command_table() -> str:
    """The command table of docs/zenoh.md, derived from the command classes."""
    lines = ["| type | what it does | fields | example |", "| --- | --- | --- | --- |"]
    for kind, cls in COMMAND_TYPES.items():
        fields = "<br>".join(command_fields(cls)) or "none"
        if cls.at_least_one:
            fields = "any of:<br>" + fields
        example = json.dumps(
            {"v": SCHEMA_VERSION, "type": kind, **cls.example}, separators=(",", ":")
        )
        doc = command_doc(cls).replace("|", "\\|")
        fields = fields.replace("|", "\\|")
        lines.append(f"| `{kind}` | {doc} | {fields} | `{example}` |")
    return "\n".join(lines) + "\n"
