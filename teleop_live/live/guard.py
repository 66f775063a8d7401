"""Commands from the bus, bounded before they are parsed: budget, size, grammar, ``id``.

Any peer on the bus may publish on ``<prefix>/cmd`` (on the embedded default, any local
process; in a split deployment, any operator the ACL admits). Everything that arrives there
goes through one :class:`CommandGuard`, in this order, each step cheaper than the next:

1. **Budget** (a token bucket: :meth:`CommandGuard.admit`, :meth:`CommandGuard.tick`): at
   most ``rate`` commands a second, in bursts of up to ``burst``. A command over the budget
   is dropped before its payload is even copied out of Zenoh, and counted; the server
   reports the count once a second as a ``warning`` event (``dropped``: how many). A
   dropped command gets no answer of its own.
2. **Size**: a payload over ``max_bytes`` (64 KiB by default) is refused unparsed.
3. **Grammar** (:data:`WIRE`, decoded by msgspec in C, failing at the first deviation): a
   JSON object of at most :data:`MAX_FIELDS` fields whose values are scalars, lists of at most
   :data:`MAX_LIST` scalars, or one level of objects of those (``gains``), strings of at most
   :data:`MAX_STRING` characters. That bounds the nesting at 3 levels. ``NaN``, ``Infinity``
   and numbers that overflow a double are not JSON and are refused here.
4. **Fields**: :func:`teleop_live.wire.commands.parse_command` (types, lengths, bounds, rules).
5. **Heavy commands**: a budget of their own per type, as the command declares it
   (``Command.budget``: two scenario loads a second, ...), spent by the commands applied;
   over it the command is refused and answered (by the loop, before applying it).

Every command that is not dropped is answered: applied, or an ``error`` event naming the
problem. The answer echoes the command's ``id`` when it can: an ``id`` that is not finite JSON,
or whose encoding is over :data:`MAX_ID_BYTES`, is replaced by :data:`ID_MARKER` and the
message says why. A payload that is not JSON at all, or too large to read, has no readable
``id``: its answer has ``"id": null``.

Nothing a peer sends reaches the log as a traceback: bad commands are counted, and a warning
line sums them up at most once every ``log_interval`` seconds.

This module imports neither the simulation nor Zenoh: the sim, the split nodes and any other
process that takes commands from the bus use it alike.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Annotated, Any, Union

import msgspec

from teleop_live.core.params import short_repr
from teleop_live.core.ratelimit import Budget
from teleop_live.wire.commands import Command, CommandError, parse_command
from teleop_live.wire.schema import decode

log = logging.getLogger("teleop_live.live")

MAX_COMMAND_BYTES = 65536
"""Largest command payload read, bytes (the longest real command is well under 2 kB)."""
LENIENT_BYTES = 4096
"""Longest refused payload read a second time, leniently, to name the field at fault and
echo its id (a real command is well under this; reading 40 kB again costs ~2 ms)."""
MAX_FIELDS = 32
"""Most fields in a command object (or in its ``gains``)."""
MAX_LIST = 256
"""Longest list in a command (one value per joint)."""
MAX_STRING = 4096
"""Longest string in a command (a scenario path), characters."""
MAX_ID_BYTES = 256
"""Longest ``id`` echoed, bytes of JSON."""
ID_MARKER = "<invalid id>"
"""What an answer carries in place of an ``id`` that cannot be echoed."""
COMMAND_RATE = 200.0
"""Default command budget, commands per second (the dashboard sends at most ~60 while a
slider or the handle moves)."""
COMMAND_BURST = 50
"""Default burst of the budget: commands accepted at once after a quiet second."""

_Key = Annotated[str, msgspec.Meta(max_length=64)]
_Scalar = Union[None, bool, int, float, Annotated[str, msgspec.Meta(max_length=MAX_STRING)]]  # noqa: UP007 (runtime aliases: msgspec reads them)
_Leaf = Union[_Scalar, Annotated[list[_Scalar], msgspec.Meta(max_length=MAX_LIST)]]  # noqa: UP007
_Value = Union[_Leaf, Annotated[dict[_Key, _Leaf], msgspec.Meta(max_length=MAX_FIELDS)]]  # noqa: UP007
WIRE = Annotated[dict[_Key, _Value], msgspec.Meta(max_length=MAX_FIELDS)]
"""The shape every command has on the wire, whatever its type (checked before its fields)."""

_DECODER = msgspec.json.Decoder(WIRE)
_ENCODER = msgspec.json.Encoder()


@dataclass(frozen=True)
class Refusal:
    """A command refused before it reached the loop: the answer's message and ``id``."""

    message: str
    """Why, for the ``error`` event ("bad command: ...")."""
    id: Any = None
    """The ``id`` to echo: the command's, :data:`ID_MARKER`, or None."""


def echoable_id(value: Any) -> tuple[Any, str | None]:
    """``(value, None)`` if ``value`` can be echoed as an ``id``, else ``(ID_MARKER, why)``."""
    if isinstance(value, float) and not math.isfinite(value):
        return ID_MARKER, f"its id {value} is not a JSON number"
    try:
        size = len(_ENCODER.encode(value))
    except (TypeError, ValueError, OverflowError, UnicodeEncodeError) as exc:
        return ID_MARKER, f"its id cannot be encoded ({type(exc).__name__})"
    if size > MAX_ID_BYTES:
        return ID_MARKER, f"its id is {size} bytes of JSON, over the limit of {MAX_ID_BYTES}"
    if isinstance(value, (list, dict)) and not _finite(value):
        return ID_MARKER, "its id holds a number that is not finite"
    return value, None


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    return True


def _grammar_message(loose: dict[str, Any], exc: msgspec.ValidationError) -> str:
    """Why a JSON object is outside :data:`WIRE`, naming the first field at fault."""
    limits = (
        f"the grammar: at most {MAX_FIELDS} fields, each a scalar, a list of at most "
        f"{MAX_LIST} scalars or an object of those; strings of at most {MAX_STRING} characters"
    )
    if len(loose) > MAX_FIELDS:
        return f"{len(loose)} fields, over {limits}"
    for name, value in loose.items():
        if not isinstance(name, str) or len(name) > 64:
            return f"a field name of over 64 characters is outside {limits}"
        try:
            msgspec.convert(value, _Value)
        except msgspec.ValidationError as field_exc:
            text = str(field_exc).replace("`$", f"`{short_repr(name)[1:-1]}")
            return f"{short_repr(name)[1:-1]} is outside {limits} ({text})"
    return f"outside {limits} ({exc})"


class CommandGuard:
    """The checks of this module for one command key, with their counts (any thread)."""

    def __init__(
        self,
        n: int,
        *,
        max_bytes: int = MAX_COMMAND_BYTES,
        rate: float = COMMAND_RATE,
        burst: int = COMMAND_BURST,
        log_interval: float = 10.0,
        name: str = "sim",
    ) -> None:
        self.n = n
        """Joints of the arm (an int: the loop may change it on a scenario switch)."""
        self.max_bytes = max_bytes
        self.budget = Budget(rate, burst)
        """Commands a second (``rate``) and at once (``burst``)."""
        self.log_interval = log_interval
        self.name = name
        self.refused = 0
        """Commands refused here (size, grammar, fields)."""
        self._heavy: dict[type[Command], Budget] = {}
        """The heavy commands' own budgets, by class, made from their declarations."""
        self._reported_dropped = 0
        self._log_lock = threading.Lock()
        self._logged_at = time.monotonic()
        self._logged_refused = 0
        self._logged_dropped = 0
        self._last_refusal = ""

    @property
    def rate(self) -> float:
        """The budget, commands per second."""
        return self.budget.rate

    @property
    def received(self) -> int:
        """Commands that arrived, dropped ones included."""
        return self.budget.received

    @property
    def admitted(self) -> int:
        """Commands within the budget, read or to be read."""
        return self.budget.admitted

    @property
    def dropped(self) -> int:
        """Commands over the budget, dropped unread."""
        return self.budget.dropped

    def admit(self) -> bool:
        """Count an arrival; False: over the budget, drop it unread (counted). On Zenoh's
        thread for every sample: a few bytecodes (:class:`Budget`)."""
        return self.budget.admit()

    def tick(self, now: float) -> None:
        """Refill the budget (the loop, at each wakeup)."""
        self.budget.tick(now)
        if self.budget.dropped != self._logged_dropped:
            self._maybe_log()

    def parse(self, payload: bytes, size: int | None = None) -> Command | Refusal:
        """The command, or the :class:`Refusal` to answer with (counted and logged).

        ``size`` is the payload's length when the caller did not copy an oversized payload
        out of its buffer (then ``payload`` may be empty)."""
        size = len(payload) if size is None else size
        if size > self.max_bytes:
            return self._refuse(
                f"bad command: {size} bytes, over the limit of {self.max_bytes}; not read", None
            )
        try:
            obj = _DECODER.decode(payload)  # strict JSON, checked against WIRE as it is read
        except (msgspec.DecodeError, RecursionError) as exc:  # ValidationError is one
            if size > LENIENT_BYTES:  # too long to read again: the strict reader's words
                if isinstance(exc, RecursionError):
                    what = "payload is not UTF-8 JSON: nested too deeply"
                elif isinstance(exc, msgspec.ValidationError):
                    what = f"outside the command grammar ({exc})"
                else:
                    what = f"payload is not UTF-8 JSON: {exc}"
                return self._refuse(
                    f"bad command: {what}; {size} bytes, over {LENIENT_BYTES} to name the field",
                    None,
                )
            # refused: read it again leniently (NaN, Infinity, 1e999 become floats), to answer
            # with the field at fault and the id
            try:
                loose = decode(payload)
            except CommandError as exc:
                return self._refuse(f"bad command: {exc}", None)
            try:
                obj = msgspec.convert(loose, WIRE)
            except msgspec.ValidationError as exc:
                cid, why = echoable_id(loose.get("id"))
                message = f"bad command: {_grammar_message(loose, exc)}"
                return self._refuse(_with_id_note(message, why), cid)
        cid, why = echoable_id(obj.get("id"))
        if why is not None:
            return self._refuse(f"bad command: {why}", cid)
        try:
            command = parse_command(obj, self.n)
        except CommandError as exc:
            return self._refuse(f"bad command: {exc}", cid)
        return command

    def heavy_refusal(self, command: Command) -> str | None:
        """Why a heavy command cannot be applied now (its type's budget is spent), or None.
        Only applied commands spend it (:meth:`heavy_applied`): a refused one costs the loop
        little (loop thread)."""
        heavy = self._heavy_budget(command)
        if heavy is None:
            return None
        heavy.tick(time.monotonic())
        if heavy.has_token():
            return None
        return (
            f"too many {command.type} commands: at most {heavy.rate:g} a second (bursts of "
            f"{heavy.burst}); not applied"
        )

    def heavy_applied(self, command: Command) -> None:
        """Spend a token of a heavy command's budget (loop thread, after applying it)."""
        heavy = self._heavy_budget(command)
        if heavy is not None:
            heavy.admit()

    def _heavy_budget(self, command: Command) -> Budget | None:
        """The budget of ``command``'s type, if it declares one (made on first use)."""
        cls = type(command)
        heavy = self._heavy.get(cls)
        if heavy is None and cls.budget is not None:
            heavy = self._heavy[cls] = Budget(*cls.budget)
        return heavy

    def internal_error(self, exc: BaseException) -> Refusal:
        """A refusal for a command that broke the guard itself (a bug: logged, rate-limited)."""
        return self._refuse(f"bad command: could not be read ({type(exc).__name__})", None)

    def take_dropped(self) -> int:
        """Commands dropped since the last call (for the once-a-second event)."""
        count = self.dropped - self._reported_dropped
        self._reported_dropped += count
        return count

    def figures(self) -> dict[str, int]:
        """The counts, for the state message and the summary."""
        return {
            "commands_received": self.received,
            "commands_dropped": self.dropped,
            "commands_refused": self.refused,
        }

    def _refuse(self, message: str, cid: Any) -> Refusal:
        self.refused += 1
        self._last_refusal = message
        self._maybe_log()
        return Refusal(message, cid)

    def _maybe_log(self) -> None:
        now = time.monotonic()
        if now - self._logged_at < self.log_interval:
            return
        with self._log_lock:
            if now - self._logged_at < self.log_interval:
                return
            refused = self.refused - self._logged_refused
            dropped = self.dropped - self._logged_dropped
            span = now - self._logged_at
            self._logged_at, self._logged_refused = now, self.refused
            self._logged_dropped = self.dropped
        if refused or dropped:
            log.warning(
                "teleop-live %s: %d bad commands refused and %d over the budget dropped in the "
                "last %.0f s (last refused: %s)",
                self.name, refused, dropped, span, short_repr(self._last_refusal),
            )  # fmt: skip


def _with_id_note(message: str, why: str | None) -> str:
    return message if why is None else f"{message}; {why}"
