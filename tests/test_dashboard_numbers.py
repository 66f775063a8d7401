"""Number fields read as text: numbers taken, starts of numbers waited for, text refused."""

from __future__ import annotations

from typing import Any

import pytest
import viser

from teleop_live.dashboard.numbers import NumberField, parse_number
from teleop_live.dashboard.sync import set_quietly


@pytest.mark.parametrize(
    ("text", "value"),
    [("80", 80.0), (" -1.5 ", -1.5), (".5", 0.5), ("2.", 2.0), ("1e-3", 1e-3), ("+3E2", 300.0)],
)
def test_numbers_are_taken(text: str, value: float) -> None:
    assert parse_number(text).value == value


@pytest.mark.parametrize("text", ["", "-", "+", ".", "1e", "1e-", "-.", "2.5E+"])
def test_the_start_of_a_number_waits(text: str) -> None:
    parsed = parse_number(text)
    assert parsed.incomplete and parsed.value is None and parsed.refusal is None


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("abc", "'abc' is not a number"),
        ("1a", "'1a' is not a number"),
        ("1,5", "'1,5' is not a number (a decimal point, not a comma)"),
        ("1e999", "'1e999' is too large"),
        ("nan", "'nan' is not a number"),
        ("inf", "'inf' is not a number"),
    ],
)
def test_text_is_refused_with_the_reason(text: str, reason: str) -> None:
    assert parse_number(text).refusal == reason


def test_whole_numbers() -> None:
    assert parse_number("3", integer=True).value == 3
    assert parse_number("2.5", integer=True).refusal == "'2.5' is not a whole number"


@pytest.fixture
def server() -> Any:
    server = viser.ViserServer(port=0, verbose=False)
    yield server
    server.stop()


def test_a_field_sends_numbers_refuses_text_and_shows_the_value_in_force(server: Any) -> None:
    changes: list[float] = []
    refusals: list[str] = []
    field = NumberField(
        server.gui,
        "K1 (1/s)",
        100.0,
        low=0.0,
        on_change=lambda: changes.append(field.value),
        on_refused=refusals.append,
    )
    assert field.handle.value == "100"
    field.handle.value = "8"  # as the browser sends each keystroke
    field.handle.value = "80"
    field.handle.value = "80a"
    assert changes == [8.0, 80.0] and field.value == 80.0
    assert refusals == ["'80a' is not a number: K1 (1/s) stays 80"]
    assert field.handle.value == "80a"  # the text stays as typed, the value in force is 80
    field.handle.value = "-"
    field.handle.value = "-2"
    assert refusals[-1] == "-2 is below 0: K1 (1/s) stays 80" and field.value == 80.0
    assert changes == [8.0, 80.0]
    set_quietly(field, 120.0)  # the simulation's value: shown, nothing sent
    assert field.value == 120.0 and field.handle.value == "120" and changes == [8.0, 80.0]
    set_quietly(field, -5.0)  # one in force outside the bounds widens them
    assert field.min == -5.0 and field.value == -5.0
    field.value = 7.5  # from Python, as a user's edit
    assert changes[-1] == 7.5
