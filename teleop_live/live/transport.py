"""What the live loop takes: a role (which arms it runs, which commands it takes and answers)
and a transport (where its samples, state and info go, and its pacing policies).

:class:`~teleop_live.live.server.SimServer` is the one loop. Each iteration calls its
transport at fixed points, in this order::

    woke = now        drain the commands         transport.drained(woke)
    republish a stale info                       now
    running = transport.before_advance(now, last)    (whether the role may step now)
    advance (if running)                         transport.after_advance(now)
    now               transport.watch(now)  (stepping, not paused)
    publish the state (transport.publish_state)  sleep (transport.idle, transport.early)

and, inside the advance, :meth:`Transport.skip_behind` before stepping and
:meth:`Transport.after_step` after each step. :class:`InProcess` is the single server's: both
arms in one process, nothing crosses; a node of a split deployment runs one arm over Zenoh
with :class:`~teleop_live.nodes.link.SplitTransport` (the sample frames, the session clock,
the link's health, the recording's halves).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from teleop_live.core.errors import TeleopError
from teleop_live.engine.simulation import Simulation
from teleop_live.run.recordings.session import SessionRecorder
from teleop_live.spec.scenario import Scenario
from teleop_live.wire import schema
from teleop_live.wire.messages import build_state


@dataclass(frozen=True)
class Role:
    """Which arms a loop runs: ``both`` (the single server) or one side of a split
    deployment (``master``, ``slave``); what it takes and answers follows."""

    name: str

    @property
    def split(self) -> bool:
        """One arm of a split deployment."""
        return self.name != "both"

    @property
    def serves(self) -> bool:
        """Speaks for the deployment: the state and info, the queryables, the answers to
        refused commands (the single server; in a split deployment the master, for both)."""
        return self.name != "slave"

    @property
    def leads(self) -> bool:
        """Chooses the session's clock (the master of a split deployment; the slave joins)."""
        return self.name == "master"

    def takes(self, cmd: schema.Command) -> bool:
        """Whether this loop applies ``cmd`` at all: a node, as the command's declaration
        says (the nodes of its ``at``; one that a split deployment does not take reaches the
        master only, which refuses it). One it does not take costs nothing, not even its
        budget, and gets no answer from here."""
        if not self.split:
            return True
        if not cmd.split:
            return self.leads
        return self.name in cmd.at

    def acknowledges(self, cmd: schema.Command) -> bool:
        """Whether this loop answers ``cmd`` with an ``applied`` event (in a split
        deployment one node answers each command)."""
        return not self.split or cmd.answerer() == self.name

    def check(self, cmd: schema.Command) -> None:
        """Refuse a command this role cannot apply (raises :class:`TeleopError`)."""
        if self.split and not cmd.split:
            raise TeleopError(
                f"{cmd.type} is not available in a split deployment: each node runs at its "
                "own wall clock (use the single-process server for it)"
            )


BOTH = Role("both")
"""The single server's role: both arms."""


class Transport:
    """The hooks the loop calls and its pacing policies; the defaults are the single
    server's (nothing crosses), but for :meth:`declare` (:class:`InProcess`).

    A transport is bound to one loop (:meth:`bind`) and runs on its threads: the hooks of
    the iteration on the loop thread, :meth:`declare`, :meth:`started` and :meth:`stopping`
    on the thread that starts and stops the loop.
    """

    loop: Any
    """The :class:`~teleop_live.live.server.SimServer` (untyped here: no import cycle)."""
    early: float = 0.0
    """s: a state falling due this soon after a wakeup is published with it (the loop does
    not wake again for it)."""
    drops_backlog: bool = True
    """Far behind (more than ``max_catch_up`` steps due): drop the backlog (simulated time
    slips); False: catch up over the next wakeups (:meth:`skip_behind` bounds it)."""

    def bind(self, loop: Any) -> None:
        """Attach to ``loop`` (at the end of its construction)."""
        self.loop = loop

    def make_simulation(self, scenario: Scenario) -> Any:
        """The simulation the loop runs."""
        return Simulation(scenario)

    def make_recorder(
        self, record_dir: Any, max_s: float, on_saved: Callable[..., None]
    ) -> SessionRecorder:
        """The session's recorder (``record`` commands; ``<prefix>/recording`` queries)."""
        return SessionRecorder(record_dir, max_s, on_saved)

    # --- life cycle (the caller's thread) ---------------------------------------------------
    def declare(self) -> None:
        """Declare the publishers, subscribers and queryables (:meth:`SimServer.start`)."""

    def started(self) -> None:
        """The loop thread runs."""

    def stopping(self, timeout: float) -> None:
        """The loop is asked to stop (before its thread is joined)."""

    # --- the iteration (the loop thread) ----------------------------------------------------
    def begin(self) -> float:
        """The loop starts: its first instant (the last wakeup, the first state's due time)."""
        loop = self.loop
        loop.pacer.rebase()
        return loop.pacer.wall0

    def drained(self, woke: float) -> None:
        """The commands are drained: the budget's drop report."""
        self.loop._report_drops(woke)

    def before_advance(self, now: float, last: float) -> bool:
        """Before the advance (``last``: the previous iteration's instant); whether the role
        may step now."""
        return True

    def skip_behind(self, due: int, lag: float) -> int:
        """The steps skipped before stepping, ``due`` being due (none: catch up or drop)."""
        return 0

    def lag_message(self, lag: float) -> str:
        """The warning of a loop lagging its clock by ``lag`` s."""
        return f"loop lags wall time by {lag * 1e3:.0f} ms"

    def after_step(self) -> None:
        """After each step (a node keeps its sample for the next frame)."""

    def after_advance(self, now: float) -> None:
        """After the advance (a node sends its frames)."""

    def watch(self, now: float) -> None:
        """While stepping, after the advance (a node watches its link)."""

    def publish_state(self, now: float) -> None:
        """Publish the state (the loop's rate, or each sample)."""
        loop = self.loop
        loop._put(schema.STATE, schema.encode(build_state(loop.sim, loop._loop_status(now))))
        loop.seq += 1
        loop.states_sent += 1

    def idle(self, active: bool) -> bool:
        """Whether the loop waits for a command rather than for the clock (``active``:
        stepping and not paused when the iteration began)."""
        return self.loop.paused

    # --- the effects of commands (the loop thread) -------------------------------------------
    def reset_session(self) -> None:
        loop = self.loop
        loop._stop_recording("the simulation was reset")
        loop.sim.reset()
        loop._reset_loop()

    def scenario_loaded(self) -> None:
        """Another scenario's simulation runs."""

    def recording_started(self) -> None:
        """A session recording started."""

    def recording_stopped(self) -> None:
        """A session recording was asked to stop (whether one was active or not)."""

    # --- figures -----------------------------------------------------------------------------
    def figures(self) -> dict[str, Any]:
        """The transport's entries of the loop's summary."""
        return {}


class InProcess(Transport):
    """The single server: both arms in one process, the state and info on its prefix."""

    def declare(self) -> None:
        loop, session, key = self.loop, self.loop.session, self.loop.key
        for name in (schema.STATE, schema.INFO, schema.EVENT):
            loop._pubs[name] = session.declare_publisher(key(name))
        loop._decls = [
            loop._declare_commands(),
            session.declare_queryable(key(schema.INFO), loop._on_query),
            session.declare_queryable(key(schema.RECORDING), loop._on_recording_query),
        ]
