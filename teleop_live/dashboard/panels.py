"""The control tabs: Run (simulation, demo motion, speed, F_h), Channel (delays, network
models) and Setup (envelope, torque limit, the wall of a contact scenario, single steps,
publishing, view, scenario).

Every callback only sends a Zenoh command (or changes what is drawn); values set from the
simulation's info are assigned quietly (see :mod:`sync`) and send nothing. Each tab ends with a
line showing the answer to its last command (:mod:`feedback`); a refused value is put back to
the one in force.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager
from typing import Any

import viser

from teleop_live.core.params import Param
from teleop_live.dashboard.feedback import CommandFeedback, Outcome, refusal_markdown
from teleop_live.dashboard.numbers import NumberField
from teleop_live.dashboard.scaling import fh_spans, limits_text
from teleop_live.dashboard.sync import is_quiet, set_flag_quietly, set_quietly
from teleop_live.wire import commands
from teleop_live.wire.commands import command_params

#: Each input's range, unit and step come from the command field it sets (one definition).
DELAY = command_params(commands.Delay)
NETWORK_MODELS = frozenset(
    name
    for name in DELAY
    if name.startswith(("loss_model_", "ge_", "jitter_dist_", "jitter_alpha_"))
)
"""The delay command's fields of the network models: in a folder per direction."""
ENVELOPE = command_params(commands.Envelope)
FH = command_params(commands.HumanForce)["fh"]
STEPS = command_params(commands.Step)["n"]
SPEED = command_params(commands.Speed)["factor"]
STIFFNESS = command_params(commands.Handle)["stiffness"]
TORQUE_LIMIT = command_params(commands.TorqueLimit)["value"]
WALL = command_params(commands.Wall)

#: The command types whose answers each tab shows.
ANSWERS = {
    "Run": ("pause", "resume", "reset", "demo", "speed", "human_force"),
    "Channel": ("delay",),
    "Setup": ("envelope", "torque_limit", "wall", "step", "publish", "scenario"),
}


#: Why a split deployment's controls are disabled (their hint).
SPLIT_REASON = (
    "not available in a split deployment: each node runs at its own wall clock, so these "
    "cannot pause, step or change speed (the single-process server can)"
)


def _nothing() -> None:
    pass


def wall_text(wall: dict[str, Any]) -> str:
    """The wall in force, one line of markdown (the info's ``wall``)."""
    point = ", ".join(f"{float(x):.3g}" for x in wall.get("point") or ())
    return (
        f"in force: k {float(wall.get('stiffness', 0.0)):g} N/m, "
        f"c {float(wall.get('damping', 0.0)):g} N s/m, through ({point}) m"
    )


def label(name: str, spec: Param) -> str:
    """``name (unit)``, or the name alone for a dimensionless field."""
    return f"{name} ({spec.unit})" if spec.unit else name


class ControlPanel:
    """The Run, Channel and Setup tabs' controls for an arm of ``n`` joints."""

    def __init__(
        self,
        server: viser.ViserServer,
        feedback: CommandFeedback,
        info: dict[str, Any],
        tabs: Mapping[str, AbstractContextManager[Any]],
        *,
        handle_stiffness: float,
        on_ghosts: Callable[[bool], None],
        run_extra: Callable[[], None] | None = None,
    ) -> None:
        self._feedback = feedback
        self._gui = server.gui
        self.n = int(info["n"])
        self._handles: list[Any] = []
        self._info = info
        self.results: dict[str, viser.GuiMarkdownHandle] = {}
        self.split = False
        """Whether the simulation is a split deployment (its state carries ``link``)."""

        with tabs["Run"]:
            self._build_run_tab(info, handle_stiffness, run_extra)
        with tabs["Channel"]:
            self._build_channel_tab()
        with tabs["Setup"]:
            self._build_setup_tab(info, on_ghosts)

        for tab, kinds in ANSWERS.items():
            for kind in kinds:
                feedback.listen(kind, lambda outcome, tab=tab: self._on_outcome(tab, outcome))
        self.sync(info)

    def _build_run_tab(
        self,
        info: dict[str, Any],
        handle_stiffness: float,
        run_extra: Callable[[], None] | None,
    ) -> None:
        """The Run tab: simulation buttons, demo motion, speed, the F_h folder, its answer."""
        gui = self._gui
        self.run = self._keep(gui.add_button_group("simulation", ("pause", "resume", "reset")))
        self.run.on_click(lambda event: self._run_command(str(event.target.value)))
        demo = info.get("demo") or {}
        self.demo = self._keep(
            gui.add_checkbox(
                "demo motion",
                bool(demo.get("active", False)),
                disabled=not demo.get("available", False),
                hint="a virtual operator moves the master (the scenario's scripted F_h); "
                "dragging the handle overrides it while held",
            )
        )
        self.demo.on_update(
            self._quiet_guard(
                lambda: commands.Demo(active=bool(self.demo.value)),
                lambda: f"demo motion {'on' if self.demo.value else 'off'}",
            )
        )
        if run_extra is not None:
            run_extra()  # the recording controls, between the demo and the speed
        low, high, inc = SPEED.gui_range()
        assert low is not None and high is not None
        self.speed = self._keep(
            gui.add_slider("speed (x)", low, high, inc, float(info.get("speed", 1.0)))
        )
        self.speed.on_update(
            self._quiet_guard(
                lambda: commands.Speed(factor=float(self.speed.value)),
                lambda: f"speed {self.speed.value:g}x",
            )
        )
        self._build_fh_folder(info, handle_stiffness)
        self.results["Run"] = self._keep(gui.add_markdown(""))

    def _build_fh_folder(self, info: dict[str, Any], handle_stiffness: float) -> None:
        """The Run tab's F_h folder: one slider per joint, a zero button, the handle stiffness."""
        gui = self._gui
        folder = self._keep(gui.add_folder("human force F_h"))
        with folder:
            names = list(info.get("joint_names") or [f"joint{j + 1}" for j in range(self.n)])
            self.fh = [
                gui.add_slider(label(f"F_h {name}", FH), -s.span, s.span, s.step, 0.0, hint=s.hint)
                for name, s in zip(names, fh_spans(info), strict=True)
            ]
            for slider in self.fh:
                slider.on_update(self._quiet_guard(self._fh_command, self._fh_text))
            zero = gui.add_button("zero F_h")
            zero.on_click(lambda _: self._zero_fh())
            self.stiffness = self._number(
                "Run",
                label("handle stiffness", STIFFNESS),
                float(handle_stiffness),
                spec=STIFFNESS,
                hint=(
                    "the drag handle's spring: F_h = J^T K (target - p); this arm's "
                    f"default {float(info.get('handle_stiffness') or handle_stiffness):g}"
                    f" N/m pulls {0.01 * float(handle_stiffness):.3g} N per cm of drag"
                ),
            )

    def _build_channel_tab(self) -> None:
        """The Channel tab: one slider per delay, jitter and loss, a folder per direction of
        network models (loss model, Gilbert-Elliott chain, jitter distribution), the delays
        delivered, its answer."""
        gui = self._gui
        self.delays: dict[str, viser.GuiSliderHandle] = {}
        self.delay_choices: dict[str, viser.GuiDropdownHandle] = {}
        """The network models' choices (loss_model_m, jitter_dist_m ...), by field."""
        for name, spec in DELAY.items():
            if name not in NETWORK_MODELS:
                self._channel_control(name, spec)
        for tag, title in (("m", "network models, master to slave"),
                           ("s", "network models, slave to master")):  # fmt: skip
            with self._keep(gui.add_folder(title, expand_by_default=False)):
                for name, spec in DELAY.items():
                    if name in NETWORK_MODELS and name.endswith(f"_{tag}"):
                        self._channel_control(name, spec, in_folder=True)
        self.delivered = self._keep(gui.add_markdown("delivered: -"))
        self.results["Channel"] = self._keep(gui.add_markdown(""))

    def _channel_control(self, name: str, spec: Param, in_folder: bool = False) -> None:
        """The Channel tab's control of one field of the delay command: a dropdown for a
        choice, else a slider (kept for removal unless its folder is: it goes with it)."""
        gui = self._gui
        keep = (lambda handle: handle) if in_folder else self._keep
        if spec.choices:
            choices = list(spec.choices)
            dropdown = keep(
                gui.add_dropdown(name, choices, initial_value=choices[0], hint=spec.doc)
            )
            dropdown.on_update(
                self._quiet_guard(
                    lambda: commands.Delay(**{name: str(self.delay_choices[name].value)}),
                    lambda: f"{name} = {self.delay_choices[name].value}",
                )
            )
            self.delay_choices[name] = dropdown
            return
        low, high, inc = spec.gui_range()
        assert low is not None and high is not None
        slider = keep(gui.add_slider(label(name, spec), low, high, inc, low, hint=spec.doc))

        def what() -> str:
            return f"{name} = {self.delays[name].value:g} {spec.unit}".rstrip()

        slider.on_update(
            self._quiet_guard(
                lambda: commands.Delay(**{name: float(self.delays[name].value)}), what
            )
        )
        self.delays[name] = slider

    def _build_setup_tab(self, info: dict[str, Any], on_ghosts: Callable[[bool], None]) -> None:
        """The Setup tab: its folders (the wall's only for a scenario with one), then its
        answer."""
        self._build_envelope_folder()
        self._build_torque_folder(info)
        self._build_wall_folder()
        self._build_stepping_folder()
        self._build_view_folder(info, on_ghosts)
        self.results["Setup"] = self._keep(self._gui.add_markdown(""))

    def _build_envelope_folder(self) -> None:
        """The Setup tab's envelope folder: one number per field of the envelope k(t)."""
        folder = self._keep(self._gui.add_folder("envelope k(t) of (8)"))
        with folder:
            self.envelope: dict[str, NumberField] = {}
            for name, spec in ENVELOPE.items():
                self.envelope[name] = self._number(
                    "Setup",
                    label(name, spec),
                    1.0,
                    spec=spec,
                    hint=spec.doc,
                    make=lambda name=name: commands.Envelope(
                        **{name: float(self.envelope[name].value)}
                    ),
                    what=lambda name=name, spec=spec: (
                        f"{name} = {self.envelope[name].value:g} {spec.unit}"
                    ),
                )

    def _build_torque_folder(self, info: dict[str, Any]) -> None:
        """The Setup tab's torque limit folder: the limit typed and the limits in force."""
        folder = self._keep(self._gui.add_folder("torque limit"))
        with folder:
            self.torque_limit = self._number(
                "Setup",
                "torque limit (N m)",
                0.0,
                spec=TORQUE_LIMIT,
                hint="one limit on every joint; 0: the URDF's per-joint effort limits",
                make=lambda: commands.TorqueLimit(value=float(self.torque_limit.value)),
                what=lambda: f"torque limit {self.torque_limit.value:g} N m",
            )
            self.limits_in_force = self._gui.add_markdown(limits_text(info))
            """Which limits the simulation applies, in N m per joint."""

    def _build_wall_folder(self) -> None:
        """The Setup tab's wall folder: the wall's stiffness, damping and offset along its
        normal typed, and the wall in force; shown while the scenario has a wall (:meth:`sync`)."""
        self.wall_folder = self._keep(self._gui.add_folder("wall (the slave's environment)"))
        with self.wall_folder:
            self.wall: dict[str, NumberField] = {}
            for name, spec in WALL.items():
                self.wall[name] = self._number(
                    "Setup",
                    label(name, spec),
                    0.0,
                    spec=spec,
                    hint=spec.doc,
                    make=lambda name=name: commands.Wall(**{name: float(self.wall[name].value)}),
                    what=lambda name=name, spec=spec: (
                        f"wall {name} {self.wall[name].value:g} {spec.unit}"
                    ),
                )
            self.wall_in_force = self._gui.add_markdown("")
            """The wall the simulation applies (the info's)."""

    def _build_stepping_folder(self) -> None:
        """The Setup tab's stepping folder: single steps and publishing every sample."""
        gui = self._gui
        folder = self._keep(gui.add_folder("stepping"))
        with folder:
            self.steps = self._number("Setup", "steps", 1, spec=STEPS, integer=True)
            step = gui.add_button("single step (paused)")
            self.step_button = step
            step.on_click(
                lambda _: self._send(
                    commands.Step(n=int(self.steps.value)), f"{int(self.steps.value)} steps"
                )
            )
            self.every_sample = gui.add_checkbox("publish every sample", False)
            self.every_sample.on_update(
                self._quiet_guard(
                    lambda: commands.Publish(every_sample=bool(self.every_sample.value))
                )
            )

    def _build_view_folder(self, info: dict[str, Any], on_ghosts: Callable[[bool], None]) -> None:
        """The Setup tab's view and scenario folder: the ghosts and the scenario presets."""
        gui = self._gui
        folder = self._keep(gui.add_folder("view and scenario"))
        with folder:
            self.ghosts = gui.add_checkbox(
                "show delayed ghosts", False, hint="each arm as the other side sees it"
            )
            self.ghosts.on_update(lambda _: on_ghosts(self.ghosts.value))
            presets = list(info.get("presets") or []) or ["(none)"]
            self.scenario = gui.add_dropdown("preset", presets, initial_value=presets[0])
            load = gui.add_button("load scenario")
            load.on_click(lambda _: self._load_scenario())

    def _keep(self, handle: Any) -> Any:
        self._handles.append(handle)
        return handle

    def _number(
        self,
        tab: str,
        name: str,
        value: float,
        *,
        spec: Param | None = None,
        hint: str | None = None,
        integer: bool = False,
        make: Callable[[], commands.Command] | None = None,
        what: Callable[[], str] | None = None,
    ) -> NumberField:
        """A number field of ``tab`` (in the bounds of the command field ``spec`` sets): a
        number typed sends ``make()`` (if given), text is refused on the tab's answer line.
        (Removed with its folder.)"""
        low, high, _ = spec.gui_range() if spec is not None else (None, None, None)
        return NumberField(
            self._gui,
            name,
            value,
            hint=hint,
            integer=integer,
            low=low,
            high=high,
            on_change=(lambda: self._send(make(), what() if what else "")) if make else _nothing,
            on_refused=lambda reason: self._refuse(tab, reason),
        )

    def _refuse(self, tab: str, reason: str) -> None:
        self.results[tab].content = refusal_markdown(reason)

    def _send(self, command: commands.Command, what: str = "") -> None:
        self._feedback.send(command, what)

    def _quiet_guard(
        self, make: Callable[[], commands.Command], what: Callable[[], str] | None = None
    ) -> Callable[[Any], None]:
        def callback(_: Any) -> None:
            if not is_quiet():
                self._send(make(), what() if what is not None else "")

        return callback

    def _run_command(self, kind: str) -> None:
        self._send(commands.COMMAND_TYPES[kind](), kind)

    def _fh_command(self) -> commands.HumanForce:
        return commands.HumanForce(fh=tuple(float(s.value) for s in self.fh))

    def _fh_text(self) -> str:
        return "F_h = [" + ", ".join(f"{s.value:g}" for s in self.fh) + "] N m"

    def _zero_fh(self) -> None:
        for slider in self.fh:
            set_quietly(slider, 0.0)
        self._send(self._fh_command(), "F_h = 0")

    def _load_scenario(self) -> None:
        if self.scenario.value != "(none)":
            name = str(self.scenario.value)
            self._send(commands.LoadScenario(name=name), f"scenario {name}")

    def _on_outcome(self, tab: str, outcome: Outcome) -> None:
        self.results[tab].content = outcome.markdown()
        if not outcome.applied:
            self.sync(self._info)  # the refused value goes; the one in force comes back

    def sync(self, info: dict[str, Any]) -> None:
        """Show the values of a new info message (sends nothing)."""
        self._info = info
        delays = info.get("delays") or {}
        for name, slider in self.delays.items():
            if name in delays:
                set_quietly(slider, float(delays[name]))
        for name, dropdown in self.delay_choices.items():
            if name in delays:
                set_quietly(dropdown, str(delays[name]))
        envelope = info.get("envelope") or {}
        for name, number in self.envelope.items():
            if name in envelope:
                set_quietly(number, float(envelope[name]))
        limit = info.get("torque_limit")
        set_quietly(self.torque_limit, float(limit) if limit else 0.0)
        text = limits_text(info)
        if self.limits_in_force.content != text:
            self.limits_in_force.content = text
        self._sync_wall(info.get("wall"))
        if "speed" in info:
            set_quietly(self.speed, float(info["speed"]))
        demo = info.get("demo") or {}
        if "active" in demo:
            set_flag_quietly(self.demo, bool(demo["active"]))
            self.demo.disabled = not demo.get("available", False)
        presets = list(info.get("presets") or [])
        if presets and tuple(presets) != tuple(self.scenario.options):
            self.scenario.options = presets
        if info.get("scenario") in presets:
            set_quietly(self.scenario, info["scenario"])

    def _sync_wall(self, wall: dict[str, Any] | None) -> None:
        """The wall folder shows the wall in force, or hides without one."""
        self.wall_folder.visible = wall is not None
        if wall is None:
            return
        for name, number in self.wall.items():
            if isinstance(wall.get(name), (int, float)):
                set_quietly(number, float(wall[name]))
        text = wall_text(wall)
        if self.wall_in_force.content != text:
            self.wall_in_force.content = text

    def deployment(self, split: bool) -> None:
        """A split deployment (master and slave nodes, each on its own wall clock) refuses
        pause, resume, single steps and speed: those controls are disabled, their hint says
        why (reset still works)."""
        if split == self.split:
            return
        self.run.options = ("reset",) if split else ("pause", "resume", "reset")
        self.run.hint = SPLIT_REASON.replace("these", "pause and resume") if split else None
        for handle in (self.speed, self.steps, self.step_button):
            handle.disabled = split
            handle.hint = SPLIT_REASON if split else None
        self.split = split  # last: whoever reads it sees the controls already changed

    def show_state(self, state: dict[str, Any]) -> None:
        """The delays being delivered (they slew towards the sliders' settings); a split
        deployment's state (it carries ``link``) disables what it cannot do."""
        self.deployment("link" in state)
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
        """Remove every control."""
        for kinds in ANSWERS.values():
            for kind in kinds:
                self._feedback.forget(kind)
        for handle in self._handles:
            handle.remove()
