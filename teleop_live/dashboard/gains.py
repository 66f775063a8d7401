"""The controller, its recovery and its gains (pyroki's WeightTuner pattern, compacted).

One number input per gain field of the active controller (``info["controllers"][name]``),
labelled with its unit, grouped in folders: the sliding **surface** (12)-(14), the
**reaching** law, the RBF **network** and its adaptation (3)-(4), (20); gains of other laws
(P+d, PD+d) in one folder. One "reset gains" button returns every gain to its default. A
list-valued gain gets one input per element.

A **practice** folder holds the law's practice options (the fields whose parameter declares
the value of the paper's law, ``paper``): one switch each, on = its ``practice`` value (else
its default), off = the paper's value, and a line saying which are on ("the law as written"
when none is).

Each change is sent with an id and its answer is shown under the inputs: "applied K1 = 80 1/s"
or, when the simulation refuses it, its reason in red, and the input goes back to the value in
force (:mod:`teleop_live.dashboard.feedback`).
"""

from __future__ import annotations

from typing import Any

import viser

from teleop_live.core.params import RECOVERY_METHODS
from teleop_live.dashboard.feedback import CommandFeedback, Outcome, refusal_markdown
from teleop_live.dashboard.numbers import NumberField
from teleop_live.dashboard.sync import is_quiet, quiet, set_quietly
from teleop_live.wire import commands

#: Folder -> the gain fields it holds (the paper's grouping); any other field goes to "other".
GROUPS: dict[str, tuple[str, ...]] = {
    "surface": ("a1", "a2", "g1", "g2", "mu", "lambda1"),
    "reaching": ("K1", "K2", "rho", "k1"),
    "network": (
        "neurons", "q_range", "dq_range", "ddq_range", "width",
        "Gamma", "Pi", "delta1", "delta2", "delta3", "inertia_ref",
    ),
}  # fmt: skip
#: Folders open on first view (the network's eleven fields are tuned least).
EXPANDED = ("practice", "surface", "reaching", "gains", "other")
PRACTICE = "practice"
"""The folder of the practice options (fields with a ``paper`` value), after the others."""
DIMENSIONLESS = "-"


def practice_line(fields: dict[str, dict[str, Any]]) -> str:
    """Which practice options are on, in words (markdown)."""
    on = [
        f"{name} = {_number_text(spec.get('value'))}"
        + ("" if unit_text(spec) == DIMENSIONLESS else f" {unit_text(spec)}")
        for name, spec in fields.items()
        if spec.get("paper") is not None and spec.get("value") != spec.get("paper")
    ]
    if not any(spec.get("paper") is not None for spec in fields.values()):
        return ""
    return f"practice on: {', '.join(on)}" if on else "the law as written (no practice option on)"


def group_of(field: str) -> str:
    """The folder of a gain field."""
    for group, names in GROUPS.items():
        if field in names:
            return group
    return "other"


def unit_text(spec: dict[str, Any]) -> str:
    """The unit shown after a gain's name: the declared one, or "-" if dimensionless."""
    return str(spec.get("unit") or "") or DIMENSIONLESS


def label(field: str, spec: dict[str, Any], index: int | None = None) -> str:
    """``K1 (1/s)``, ``g1 (-)``, ``k1[2] (N m)``."""
    name = field if index is None else f"{field}[{index + 1}]"
    return f"{name} ({unit_text(spec)})"


def _bound(spec: dict[str, Any], key: str, index: int | None) -> float | None:
    value = spec.get(key)
    if isinstance(value, list):
        value = value[index] if index is not None and index < len(value) else None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _number_text(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f"{float(v):g}" for v in value) + "]"
    return f"{float(value):g}"


class GainsPanel:
    """The Gains tab: controller and recovery dropdowns, the gains, one reset, feedback."""

    def __init__(
        self, server: viser.ViserServer, feedback: CommandFeedback, info: dict[str, Any]
    ) -> None:
        self.server = server
        self._feedback = feedback
        gui = server.gui
        controllers = info.get("controllers") or {}
        names = list(controllers) or [str(info.get("controller", "?"))]
        self._handles: list[Any] = []
        self.dropdown = gui.add_dropdown(
            "controller", names, initial_value=str(info.get("controller", names[0])), order=1
        )
        rec = info.get("recovery") or {}
        methods = [str(m) for m in rec.get("methods") or RECOVERY_METHODS]
        self.recovery = gui.add_dropdown(
            "recovery",
            methods,
            initial_value=str(rec.get("method", methods[0])),
            hint="at the barrier: reseed = discrete-time-safe (16) and the envelope "
            "re-seeded after an excursion; none = (16) as the paper writes it",
            order=2,
        )
        self._handles += [self.dropdown, self.recovery]
        self.dropdown.on_update(self._on_controller)
        self.recovery.on_update(self._on_controller)
        self._folders: list[viser.GuiFolderHandle] = []
        self.switches: dict[str, Any] = {}
        """Practice option -> its checkbox (on: the option's default; off: the paper's value)."""
        self.practice: Any = None
        """The line saying which practice options are on (None when the law has none)."""
        self.inputs: dict[str, list[NumberField]] = {}
        self.units: dict[str, str] = {}
        self._shape: tuple[str, tuple[tuple[str, int | None], ...]] | None = None
        self._fields: dict[str, dict[str, Any]] = {}
        self.reset = gui.add_button("reset gains", hint="every gain back to its default", order=90)
        self.reset.on_click(lambda _: self._reset_all())
        self.result = gui.add_markdown("", order=91)
        """The answer to the last gains or controller change."""
        self._handles += [self.reset, self.result]
        for kind in ("gains", "controller"):
            feedback.listen(kind, self._on_outcome)
        self.sync(info)

    def _on_controller(self, _: Any) -> None:
        if not is_quiet():
            name, recovery = str(self.dropdown.value), str(self.recovery.value)
            self._feedback.send(
                commands.Controller(name=name, recovery=recovery),
                f"controller {name} (recovery {recovery})",
            )

    @staticmethod
    def _active_fields(info: dict[str, Any]) -> dict[str, dict[str, Any]]:
        return (info.get("controllers") or {}).get(info.get("controller"), {}) or {}

    def sync(self, info: dict[str, Any]) -> None:
        """Follow a new info: options, active controller, gains (rebuilt if the fields changed)."""
        controllers = list(info.get("controllers") or {})
        if controllers and tuple(controllers) != tuple(self.dropdown.options):
            self.dropdown.options = controllers
        if info.get("controller") is not None:
            set_quietly(self.dropdown, str(info["controller"]))
        rec = info.get("recovery") or {}
        if rec.get("method") in self.recovery.options:
            set_quietly(self.recovery, str(rec["method"]))
        fields = self._active_fields(info)
        shape = (
            str(info.get("controller")),
            tuple(
                (name, len(spec["value"]) if isinstance(spec.get("value"), list) else None)
                for name, spec in fields.items()
            ),
        )
        if shape != self._shape:
            self._build(fields)
            self._shape = shape
        self._fields = fields
        self._show_values()

    def _show_values(self) -> None:
        """Put the values in force (the last info's) into the inputs and the switches."""
        for name, spec in self._fields.items():
            values = spec.get("value")
            values = values if isinstance(values, list) else [values]
            for handle, value in zip(self.inputs.get(name, []), values, strict=False):
                set_quietly(handle, value)
            if name in self.switches:
                with quiet():  # (set_quietly takes numbers and strings)
                    self.switches[name].value = spec.get("value") != spec.get("paper")
        if self.practice is not None:
            self.practice.content = practice_line(self._fields)

    def _build(self, fields: dict[str, dict[str, Any]]) -> None:
        for folder in self._folders:
            folder.remove()
        self._folders, self.inputs, self.units, self.switches = [], {}, {}, {}
        self.practice = None
        groups: dict[str, list[str]] = {}
        for name, spec in fields.items():
            group = PRACTICE if spec.get("paper") is not None else group_of(name)
            groups.setdefault(group, []).append(name)
        if list(groups) == ["other"]:  # a law with no surface or network: one "gains" folder
            groups = {"gains": groups["other"]}
        # the practice folder last: the surface and reaching gains keep their place at the top
        order = {name: k for k, name in enumerate((*GROUPS, "gains", "other", PRACTICE))}
        for group in sorted(groups, key=order.__getitem__):
            folder = self.server.gui.add_folder(
                group, order=20 + order[group], expand_by_default=group in EXPANDED
            )
            self._folders.append(folder)
            with folder:
                if group == PRACTICE:
                    self.practice = self.server.gui.add_markdown(practice_line(fields))
                    for name in groups[group]:
                        self._add_switch(name, fields[name])
                for name in groups[group]:
                    spec = fields[name]
                    value = spec.get("value")
                    count = len(value) if isinstance(value, list) else None
                    for index in range(count) if count is not None else [None]:
                        self._add_field(name, spec, index)

    def _add_field(self, name: str, spec: dict[str, Any], index: int | None) -> None:
        value: Any = spec["value"]
        if index is not None:
            value = value[index]
        doc = str(spec.get("doc") or name)
        number = NumberField(
            self.server.gui,
            label(name, spec, index),
            float(value),
            low=_bound(spec, "min", index),
            high=_bound(spec, "max", index),
            hint=f"{doc} [{unit_text(spec)}]",
            on_change=lambda name=name: self._on_gain(name),
            on_refused=self._refuse,
        )
        self.inputs.setdefault(name, []).append(number)
        self.units[name] = unit_text(spec)

    def _add_switch(self, name: str, spec: dict[str, Any]) -> None:
        doc = str(spec.get("doc") or name).split(".")[0]
        box = self.server.gui.add_checkbox(
            f"{name} on",
            spec.get("value") != spec.get("paper"),
            hint=f"{doc}. Off: {name} = {_number_text(spec.get('paper'))}, the paper's law",
        )
        box.on_update(lambda _, name=name: self._on_switch(name))
        self.switches[name] = box

    def _on_switch(self, name: str) -> None:
        if is_quiet():
            return
        spec = self._fields.get(name, {})
        on = spec.get("practice")
        on = spec.get("default") if on is None else on
        value = on if self.switches[name].value else spec.get("paper")
        gains = {name: value}
        self._feedback.send(commands.Gains(gains=gains), self._describe(gains))

    def _gain_value(self, name: str) -> float | list[float]:
        handles = self.inputs[name]
        if self._shape is not None and dict(self._shape[1]).get(name) is not None:
            return [float(h.value) for h in handles]
        return float(handles[0].value)

    def _describe(self, gains: dict[str, Any]) -> str:
        parts = []
        for name, value in gains.items():
            unit = self.units.get(name, "")
            unit = "" if unit == DIMENSIONLESS else f" {unit}"
            parts.append(f"{name} = {_number_text(value)}{unit}")
        return ", ".join(parts)

    def _on_gain(self, name: str) -> None:
        if not is_quiet():
            gains = {name: self._gain_value(name)}
            self._feedback.send(commands.Gains(gains=gains), self._describe(gains))

    def _reset_all(self) -> None:
        gains: dict[str, Any] = {}
        for name, spec in self._fields.items():
            default = spec.get("default", spec.get("value"))
            values = default if isinstance(default, list) else [default]
            for handle, value in zip(self.inputs.get(name, []), values, strict=False):
                set_quietly(handle, value)
            gains[name] = default
        self._feedback.send(commands.Gains(gains=gains), "every gain at its default")

    def _refuse(self, reason: str) -> None:
        self.result.content = refusal_markdown(reason)

    def _on_outcome(self, outcome: Outcome) -> None:
        self.result.content = outcome.markdown()
        if not outcome.applied:
            self._show_values()  # the refused value goes; the one in force comes back

    def remove(self) -> None:
        """Remove the inputs, folders and buttons."""
        self._feedback.forget("gains")
        self._feedback.forget("controller")
        for folder in self._folders:
            folder.remove()
        for handle in self._handles:
            handle.remove()
