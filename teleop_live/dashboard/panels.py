"""The control panels: simulation, delays, F_h, envelope, torque limit, scenario, view.

Every callback only sends a Zenoh command (or changes what is drawn); values set from the
simulation's info are assigned quietly (see :mod:`sync`) and send nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser

from teleop_live import commands
from teleop_live.commands import command_params
from teleop_live.dashboard.sync import is_quiet, set_quietly
from teleop_live.params import Param

Send = Callable[[commands.Command], None]

#: Each input's range, unit and step come from the command field it sets (one definition).
DELAY = command_params(commands.Delay)
ENVELOPE = command_params(commands.Envelope)
FH = command_params(commands.HumanForce)["fh"]
STEPS = command_params(commands.Step)["n"]
SPEED = command_params(commands.Speed)["factor"]
STIFFNESS = command_params(commands.Handle)["stiffness"]
TORQUE_LIMIT = command_params(commands.TorqueLimit)["value"]


def label(name: str, spec: Param) -> str:
    """``name (unit)``, or the name alone for a dimensionless field."""
    return f"{name} ({spec.unit})" if spec.unit else name


class ControlPanel:
    """The control folders of one dashboard for an arm of ``n`` joints."""

    def __init__(
        self,
        server: viser.ViserServer,
        send: Send,
        info: dict[str, Any],
        *,
        handle_stiffness: float,
        on_ghosts: Callable[[bool], None],
        order: float,
    ) -> None:
        self._send = send
        gui = server.gui
        self.n = int(info["n"])
        self._folders: list[viser.GuiFolderHandle] = []

        with self._folder(gui, "Simulation", order):
            row = [gui.add_button(label) for label in ("pause", "resume", "reset")]
            for button, kind in zip(row, ("pause", "resume", "reset"), strict=True):
                button.on_click(lambda _, kind=kind: self._send(commands.COMMAND_TYPES[kind]()))
            low, high, _ = STEPS.gui_range()
            self.steps = gui.add_number("steps", 1, min=low, max=high, step=1)
            step = gui.add_button("single step")
            step.on_click(lambda _: self._send(commands.Step(n=int(self.steps.value))))
            low, high, inc = SPEED.gui_range()
            assert low is not None and high is not None
            self.speed = gui.add_slider("speed", low, high, inc, float(info.get("speed", 1.0)))
            self.speed.on_update(
                self._quiet_guard(lambda: commands.Speed(factor=float(self.speed.value)))
            )
            self.every_sample = gui.add_checkbox("publish every sample", False)
            self.every_sample.on_update(
                self._quiet_guard(
                    lambda: commands.Publish(every_sample=bool(self.every_sample.value))
                )
            )

        with self._folder(gui, "Delays", order + 1):
            self.delays: dict[str, viser.GuiSliderHandle] = {}
            for name, spec in DELAY.items():
                low, high, inc = spec.gui_range()
                assert low is not None and high is not None
                slider = gui.add_slider(label(name, spec), low, high, inc, low)
                slider.on_update(
                    self._quiet_guard(
                        lambda name=name: commands.Delay(**{name: float(self.delays[name].value)})
                    )
                )
                self.delays[name] = slider
            self.delivered = gui.add_markdown("delivered: -")

        with self._folder(gui, "Human force F_h", order + 2):
            names = list(info.get("joint_names") or [f"joint{j + 1}" for j in range(self.n)])
            low, high, inc = FH.gui_range()
            assert low is not None and high is not None
            self.fh = [
                gui.add_slider(label(f"F_h {name}", FH), low, high, inc, 0.0) for name in names
            ]
            for slider in self.fh:
                slider.on_update(self._quiet_guard(self._fh_command))
            zero = gui.add_button("zero F_h")
            zero.on_click(lambda _: self._zero_fh())
            low, high, _ = STIFFNESS.gui_range()
            self.stiffness = gui.add_number(
                label("handle stiffness", STIFFNESS), float(handle_stiffness), min=low, max=high
            )
            self.ghosts = gui.add_checkbox("show delayed ghosts", False)
            self.ghosts.on_update(lambda _: on_ghosts(self.ghosts.value))

        with self._folder(gui, "Envelope", order + 4):
            self.envelope: dict[str, viser.GuiNumberHandle] = {}
            for name, spec in ENVELOPE.items():
                low, high, inc = spec.gui_range()
                number = gui.add_number(label(name, spec), 1.0, min=low, max=high, step=inc)
                number.on_update(
                    self._quiet_guard(
                        lambda name=name: commands.Envelope(
                            **{name: float(self.envelope[name].value)}
                        )
                    )
                )
                self.envelope[name] = number
            low, high, _ = TORQUE_LIMIT.gui_range()
            self.torque_limit = gui.add_number(
                "torque limit (N m, 0 = none)", 0.0, min=low, max=high
            )
            self.torque_limit.on_update(
                self._quiet_guard(
                    lambda: commands.TorqueLimit(value=float(self.torque_limit.value))
                )
            )

        with self._folder(gui, "Scenario", order + 5):
            presets = list(info.get("presets") or []) or ["(none)"]
            self.scenario = gui.add_dropdown("preset", presets, initial_value=presets[0])
            load = gui.add_button("load scenario")
            load.on_click(lambda _: self._load_scenario())
        self.sync(info)

    def _folder(self, gui: Any, label: str, order: float) -> viser.GuiFolderHandle:
        folder = gui.add_folder(label, order=order)
        self._folders.append(folder)
        return folder

    def _quiet_guard(self, make: Callable[[], commands.Command]) -> Callable[[Any], None]:
        def callback(_: Any) -> None:
            if not is_quiet():
                self._send(make())

        return callback

    def _fh_command(self) -> commands.HumanForce:
        return commands.HumanForce(fh=tuple(float(s.value) for s in self.fh))

    def _zero_fh(self) -> None:
        for slider in self.fh:
            set_quietly(slider, 0.0)
        self._send(self._fh_command())

    def _load_scenario(self) -> None:
        if self.scenario.value != "(none)":
            self._send(commands.LoadScenario(name=str(self.scenario.value)))

    def sync(self, info: dict[str, Any]) -> None:
        """Show the values of a new info message (sends nothing)."""
        delays = info.get("delays") or {}
        for name, slider in self.delays.items():
            if name in delays:
                set_quietly(slider, float(delays[name]))
        envelope = info.get("envelope") or {}
        for name, number in self.envelope.items():
            if name in envelope:
                set_quietly(number, float(envelope[name]))
        limit = info.get("torque_limit")
        set_quietly(self.torque_limit, float(limit) if limit else 0.0)
        if "speed" in info:
            set_quietly(self.speed, float(info["speed"]))
        presets = list(info.get("presets") or [])
        if presets and tuple(presets) != tuple(self.scenario.options):
            self.scenario.options = presets
        if info.get("scenario") in presets:
            set_quietly(self.scenario, info["scenario"])

    def show_state(self, state: dict[str, Any]) -> None:
        """The delays being delivered (they slew towards the sliders' settings)."""
        parts = []
        for key, name in (("Tm", "T_m"), ("Ts", "T_s")):
            got, want = state.get(key), state.get(f"{key}_set")
            if got is None:
                continue
            text = f"{name} {float(got):.3f} s"
            if want is not None and abs(float(want) - float(got)) > 0.0015:
                text += f" → {float(want):.3f} s"
            parts.append(text)
        content = "delivered: " + (" · ".join(parts) if parts else "-")
        if self.delivered.content != content:
            self.delivered.content = content

    def remove(self) -> None:
        """Remove every folder."""
        for folder in self._folders:
            folder.remove()
