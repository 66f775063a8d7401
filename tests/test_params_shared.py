"""The quantities the scenario and the commands share (teleop_live/core/params.py): each is declared
once, and the scenario loader and the command parser refuse and accept the same edge values."""

from __future__ import annotations

import math

import pytest

from teleop_live.core import params
from teleop_live.core.errors import ConfigError
from teleop_live.core.params import Param
from teleop_live.dashboard.config import DashboardConfig, DashboardConfigError
from teleop_live.spec.scenario import (
    ChannelSection,
    ControllerSection,
    EnvelopeBound,
    scenario_from_dict,
)
from teleop_live.wire import schema
from teleop_live.wire.commands import (
    CommandError,
    Delay,
    Envelope,
    TorqueLimit,
    command_params,
    parse_command,
)
from teleop_live.wire.commands import Controller as ControllerCommand


def _edges(spec: Param) -> list[float]:
    """Values at and just beyond each bound of ``spec``, and one inside."""
    values = []
    for bound in (spec.lo, spec.hi):
        if bound is not None:
            step = max(abs(bound), 1.0) * 1e-9
            values += [bound - step, bound, bound + step]
    if spec.lo is not None and spec.hi is not None:
        values.append(0.5 * (spec.lo + spec.hi))
    return values


def _scenario_accepts(section: str, key: str, value) -> bool:
    try:
        scenario_from_dict({section: {key: value}})
    except ConfigError:
        return False
    return True


def _command_accepts(command: dict) -> bool:
    try:
        parse_command({"v": schema.SCHEMA_VERSION, **command}, n=2)
    except CommandError:
        return False
    return True


# (scenario section, key) <-> (command type, field): the same quantity on both sides
SHARED = [
    ("channel", "loss_m", "delay", "loss_m", params.LOSS),
    ("channel", "loss_s", "delay", "loss_s", params.LOSS),
    ("channel", "max_delay_rate", "delay", "max_delay_rate", params.DELAY_RATE),
    ("channel", "T_m", "delay", "T_m", params.DELAY),  # the default max_delay: MAX_DELAY
    ("channel", "T_s", "delay", "T_s", params.DELAY),
    ("channel", "jitter_m", "delay", "jitter_m", params.DELAY),
    ("channel", "jitter_s", "delay", "jitter_s", params.DELAY),
    ("envelope", "k0", "envelope", "k0", params.ENVELOPE_BOUND),
    ("envelope", "k_inf", "envelope", "k_inf", params.ENVELOPE_BOUND),
    ("envelope", "l", "envelope", "l", params.ENVELOPE_RATE),
    ("controller", "torque_limit", "torque_limit", "value", params.TORQUE_LIMIT),
]


@pytest.mark.parametrize(
    ("section", "key", "kind", "field", "spec"), SHARED, ids=[f"{s[0]}.{s[1]}" for s in SHARED]
)
def test_the_scenario_and_the_commands_agree_on_each_edge(section, key, kind, field, spec):
    values = _edges(spec)
    assert len(values) >= 6
    for value in values:
        in_scenario = _scenario_accepts(section, key, value)
        in_command = _command_accepts({"type": kind, field: value})
        assert in_scenario == in_command == (spec.violation(value) is None), (key, value)
    for value in (math.inf, -math.inf):  # neither takes a non-finite number
        assert not _scenario_accepts(section, key, value)
        assert not _command_accepts({"type": kind, field: value})


@pytest.mark.parametrize("value", ["none", "reseed", "Reseed", "", "off"])
def test_the_recovery_methods_are_the_same_set(value):
    in_scenario = _scenario_accepts("controller", "recovery", value)
    in_command = _command_accepts({"type": "controller", "name": "proposed", "recovery": value})
    assert in_scenario == in_command == (value in params.RECOVERY_METHODS)
    assert schema.RECOVERY_METHODS is params.RECOVERY_METHODS


LIKE = {
    (ChannelSection, "loss_m"): params.LOSS,
    (ChannelSection, "loss_s"): params.LOSS,
    (ChannelSection, "max_delay_rate"): params.DELAY_RATE,
    (EnvelopeBound, "k0"): params.ENVELOPE_BOUND,
    (EnvelopeBound, "k_inf"): params.ENVELOPE_BOUND,
    (EnvelopeBound, "l"): params.ENVELOPE_RATE,
    (ControllerSection, "torque_limit"): params.TORQUE_LIMIT,
    (ControllerSection, "recovery"): params.RECOVERY,
    (ControllerSection, "recovery_margin"): params.RECOVERY_MARGIN,
    **{(Delay, name): params.DELAY for name in ("T_m", "T_s", "jitter_m", "jitter_s")},
    (Delay, "loss_m"): params.LOSS,
    (Delay, "loss_s"): params.LOSS,
    (Delay, "max_delay_rate"): params.DELAY_RATE,
    (Envelope, "k0"): params.ENVELOPE_BOUND,
    (Envelope, "k_inf"): params.ENVELOPE_BOUND,
    (Envelope, "l"): params.ENVELOPE_RATE,
    (TorqueLimit, "value"): params.TORQUE_LIMIT,
    (ControllerCommand, "recovery"): params.RECOVERY,
}


@pytest.mark.parametrize(
    ("where", "quantity"), LIKE.items(), ids=[f"{c.__name__}.{n}" for c, n in LIKE]
)
def test_each_shared_field_carries_its_quantitys_bounds(where, quantity):
    cls, name = where
    spec = params.params(cls)[name]
    for attr in ("lo", "hi", "lo_open", "hi_open", "choices", "unit"):
        assert getattr(spec, attr) == getattr(quantity, attr), (cls.__name__, name, attr)


def test_the_default_max_delay_is_the_commands_cap():
    assert ChannelSection().max_delay == params.MAX_DELAY == command_params(Delay)["T_m"].hi


def test_the_dashboards_handle_stiffness_tops_at_the_commands():
    top = params.HANDLE_STIFFNESS_MAX
    assert DashboardConfig(handle_stiffness=top).handle_stiffness == top
    with pytest.raises(DashboardConfigError, match="handle_stiffness must be in"):
        DashboardConfig(handle_stiffness=top * (1 + 1e-9))
    assert _command_accepts({"type": "handle", "active": False, "stiffness": top})
    assert not _command_accepts({"type": "handle", "active": False, "stiffness": top * (1 + 1e-9)})


def test_a_field_like_a_quantity_cannot_restate_its_bounds():
    with pytest.raises(TypeError, match="takes its bounds"):
        params.param(0.0, like=params.LOSS, le=1.0)
    with pytest.raises(TypeError, match="takes its bounds"):
        params.param("none", like=params.RECOVERY, choices=("none",))
    spec = params.param(0.0, like=params.LOSS, doc="one line", step=0.01).metadata[params.META_KEY]
    assert (spec.lo, spec.hi, spec.doc, spec.step) == (0.0, 0.99, "one line", 0.01)
