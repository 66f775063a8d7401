"""Number fields that say when what was typed is not a number.

viser's number input drops what is not a digit in the browser: "abc" leaves the field empty,
the server is never told, and the answer to the previous command (perhaps a refusal) stays
on screen. So the dashboard's number fields are text inputs read here: every edit is parsed
(:func:`parse_number`) into a number (sent, and the simulation answers it), a start of one
("-", "1e", "": nothing sent yet, the person is still typing) or text that no typing can
turn into a number ("abc", "1,5"), refused at once with the reason and the value in force
(the text stays as typed: the browser sends every keystroke, and a value put back between two
of them would mix with the next). Either answer replaces the tab's last one, so no refusal
outlives the next edit.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import viser

from teleop_live.dashboard.sync import is_quiet

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_START = re.compile(r"[+-]?(\d*\.?\d*)([eE][+-]?\d*)?")


@dataclass(frozen=True)
class Parsed:
    """What a field's text says."""

    value: float | None = None
    """The number typed (None if it is not one)."""
    refusal: str | None = None
    """Why it can never be a number (None if it is one, or the start of one)."""

    @property
    def incomplete(self) -> bool:
        """The start of a number: nothing to send or refuse yet."""
        return self.value is None and self.refusal is None


def parse_number(text: str, *, integer: bool = False) -> Parsed:
    """Read a field's text: a finite number (a whole one if ``integer``), the start of one,
    or a refusal saying why not."""
    text = text.strip()
    if _NUMBER.fullmatch(text):
        value = float(text)
        if not math.isfinite(value):
            return Parsed(refusal=f"'{text}' is too large")
        if integer and value != int(value):
            return Parsed(refusal=f"'{text}' is not a whole number")
        return Parsed(value=int(value) if integer else value)
    if _START.fullmatch(text):
        return Parsed()
    if "," in text and _NUMBER.fullmatch(text.replace(",", ".", 1)):
        return Parsed(refusal=f"'{text}' is not a number (a decimal point, not a comma)")
    return Parsed(refusal=f"'{text}' is not a number")


def number_text(value: float) -> str:
    """How a number is shown in a field."""
    return f"{float(value):g}"


class NumberField:
    """A text input that holds a number (``value``) and refuses what is not one.

    ``on_change()`` is called after a user's edit that is a number in ``[low, high]``
    (``value`` is then the new one); ``on_refused(reason)`` after one that can never be a
    number, or is out of bounds (``value`` is still the one in force, and the reason says it).
    Assigning ``value`` from Python behaves as a user's edit, except inside
    :func:`~teleop_live.dashboard.sync.quiet` (the simulation's values shown, nothing sent).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        label: str,
        value: float,
        *,
        on_change: Callable[[], None],
        on_refused: Callable[[str], None],
        hint: str | None = None,
        integer: bool = False,
        low: float | None = None,
        high: float | None = None,
        order: float | None = None,
    ) -> None:
        self.label = label
        self.integer = integer
        self._value = int(value) if integer else float(value)
        self._on_change = on_change
        self._on_refused = on_refused
        self.handle = gui.add_text(label, number_text(value), hint=hint, order=order)
        """The viser text input."""
        self.handle.on_update(self._on_text)
        self.min = low
        """The least number taken (None: no bound); widened to show a value in force."""
        self.max = high
        """The largest number taken (None: no bound)."""

    @property
    def value(self) -> Any:
        """The number in the field (the last one typed, or shown from the simulation)."""
        return self._value

    @value.setter
    def value(self, value: float) -> None:
        if is_quiet():
            self._value = int(value) if self.integer else float(value)
        self.handle.value = number_text(value)  # (a user's edit: its callback reads it)

    def _on_text(self, _: Any) -> None:
        if is_quiet():
            return
        parsed = parse_number(str(self.handle.value), integer=self.integer)
        refusal = parsed.refusal
        if parsed.value is not None:
            if self.min is not None and parsed.value < self.min:
                refusal = f"{number_text(parsed.value)} is below {number_text(self.min)}"
            elif self.max is not None and parsed.value > self.max:
                refusal = f"{number_text(parsed.value)} is above {number_text(self.max)}"
            else:
                self._value = parsed.value
                self._on_change()
                return
        if refusal is not None:  # (the text stays: the person may be mid-word)
            self._on_refused(f"{refusal}: {self.label} stays {number_text(self._value)}")

    @property
    def disabled(self) -> bool:
        return bool(self.handle.disabled)

    @disabled.setter
    def disabled(self, disabled: bool) -> None:
        self.handle.disabled = disabled

    @property
    def hint(self) -> str | None:
        return self.handle.hint

    @hint.setter
    def hint(self, hint: str | None) -> None:
        self.handle.hint = hint

    def remove(self) -> None:
        self.handle.remove()
