"""The controller dropdown and its gains panel (pyroki's WeightTuner pattern).

One number input per gain field of the active controller, from ``info["controllers"][name]``,
each with a reset button to its default. A list-valued gain gets one input per element.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from teleop_live import commands
from teleop_live.dashboard.sync import is_quiet, set_quietly

Send = Callable[[commands.Command], None]


def _label(field: str, spec: dict[str, Any], index: int | None = None) -> str:
    unit = spec.get("unit") or ""
    name = field if index is None else f"{field}[{index + 1}]"
    return f"{name} ({unit})" if unit else name


def _bound(spec: dict[str, Any], key: str, index: int | None) -> float | None:
    value = spec.get(key)
    if isinstance(value, list):
        value = value[index] if index is not None and index < len(value) else None
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


class GainsPanel:
    """The "Controller" folder: dropdown, and a gains folder rebuilt per controller."""

    def __init__(self, server: viser.ViserServer, send: Send, info: dict[str, Any], order: float):
        self.server = server
        self._send = send
        self._folder = server.gui.add_folder("Controller", order=order)
        controllers = info.get("controllers") or {}
        names = list(controllers) or [str(info.get("controller", "?"))]
        with self._folder:
            self.dropdown = server.gui.add_dropdown(
                "controller", names, initial_value=str(info.get("controller", names[0]))
            )
            rec = info.get("recovery") or {}
            methods = [str(m) for m in rec.get("methods") or ("none", "reseed")]
            self.recovery = server.gui.add_dropdown(
                "recovery",
                methods,
                initial_value=str(rec.get("method", methods[0])),
                hint="at the barrier: reseed = discrete-time-safe (16) and the envelope "
                "re-seeded after an excursion; none = (16) as the paper writes it",
            )
        self.dropdown.on_update(self._on_controller)
        self.recovery.on_update(self._on_controller)
        self._gains_folder: viser.GuiFolderHandle | None = None
        self.inputs: dict[str, list[viser.GuiNumberHandle]] = {}
        self._shape: tuple[str, tuple[tuple[str, int | None], ...]] | None = None
        self.sync(info)

    def _on_controller(self, _: Any) -> None:
        if not is_quiet():
            self._send(
                commands.Controller(
                    name=str(self.dropdown.value), recovery=str(self.recovery.value)
                )
            )

    @staticmethod
    def _fields(info: dict[str, Any]) -> dict[str, dict[str, Any]]:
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
        fields = self._fields(info)
        shape = (
            str(info.get("controller")),
            tuple(
                (name, len(spec["value"]) if isinstance(spec.get("value"), list) else None)
                for name, spec in fields.items()
            ),
        )
        if shape != self._shape:
            self._build(str(info.get("controller")), fields)
            self._shape = shape
        for name, spec in fields.items():
            values = spec.get("value")
            values = values if isinstance(values, list) else [values]
            for handle, value in zip(self.inputs.get(name, []), values, strict=False):
                set_quietly(handle, value)

    def _build(self, controller: str, fields: dict[str, dict[str, Any]]) -> None:
        if self._gains_folder is not None:
            self._gains_folder.remove()
        self.inputs = {}
        with self._folder:
            self._gains_folder = self.server.gui.add_folder(f"gains: {controller}")
        with self._gains_folder:
            for name, spec in fields.items():
                value = spec.get("value")
                count = len(value) if isinstance(value, list) else None
                for index in range(count) if count is not None else [None]:
                    self._add_field(name, spec, index)
            reset_all = self.server.gui.add_button("reset all gains")
        reset_all.on_click(lambda _: self._reset_all(fields))

    def _add_field(self, name: str, spec: dict[str, Any], index: int | None) -> None:
        value: Any = spec["value"]
        default: Any = spec.get("default", value)
        if index is not None:
            value = value[index]
            default = default[index] if isinstance(default, list) else default
        number = self.server.gui.add_number(
            _label(name, spec, index),
            float(value),
            min=_bound(spec, "min", index),
            max=_bound(spec, "max", index),
            hint=str(spec.get("doc") or name),
        )
        reset = self.server.gui.add_button(f"reset {_label(name, spec, index)}")
        self.inputs.setdefault(name, []).append(number)
        number.on_update(lambda _, name=name: self._on_gain(name))
        reset.on_click(lambda _, number=number, default=default: setattr(number, "value", default))

    def _gain_value(self, name: str) -> float | list[float]:
        handles = self.inputs[name]
        if self._shape is not None and dict(self._shape[1]).get(name) is not None:
            return [float(h.value) for h in handles]
        return float(handles[0].value)

    def _on_gain(self, name: str) -> None:
        if not is_quiet():
            self._send(commands.Gains(gains={name: self._gain_value(name)}))

    def _reset_all(self, fields: dict[str, dict[str, Any]]) -> None:
        gains: dict[str, Any] = {}
        for name, spec in fields.items():
            default = spec.get("default", spec.get("value"))
            values = default if isinstance(default, list) else [default]
            for handle, value in zip(self.inputs.get(name, []), values, strict=False):
                set_quietly(handle, value)
            gains[name] = default
        self._send(commands.Gains(gains=gains))

    def remove(self) -> None:
        """Remove the folder."""
        self._folder.remove()
