"""SimServer: the live loop, the simulation paced to the wall clock in its own thread,
streaming over Zenoh.

One loop for every deployment: it takes a role (:class:`~teleop_live.live.transport.Role`:
both arms, or one side of a split deployment) and a transport (:mod:`.transport`: the single
server's :class:`~teleop_live.live.transport.InProcess`, or a node's link,
:class:`~teleop_live.nodes.link.SplitTransport`), whose hooks it calls at fixed points of each
iteration and whose policies (the wake, the early publication, what to do far behind) it
follows.

Threads: Zenoh's callback threads only parse commands (:func:`schema.parse_command`) and put
them on a queue, or answer the ``info`` query from a cached payload; the loop thread alone
touches the :class:`~teleop_live.engine.simulation.Simulation`. Between steps it drains the queue,
applies each command, and acknowledges it with an ``info`` event; a command that cannot be applied
becomes an ``error`` event and changes nothing.

Pacing: each wakeup computes the steps due from the monotonic clock times the speed factor and
takes at most ``max_catch_up`` (times the speed) of them; a larger backlog is dropped (simulated
time slips) and counted (a node of a split deployment catches up, and skips to its clock grid
when far behind). A wakeup that finds simulated time behind wall time by more than
``deadline_tolerance`` is a deadline miss.
"""

from __future__ import annotations

import gc
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from teleop_live.core.errors import ConfigError, TeleopError
from teleop_live.core.pacer import Pacer
from teleop_live.core.ratelimit import Budget
from teleop_live.engine.simulation import Simulation, SimulationDiverged
from teleop_live.live.access import allowed_path, preset_path
from teleop_live.live.config import ServerConfig
from teleop_live.live.guard import ID_MARKER, CommandGuard, Refusal
from teleop_live.live.transport import BOTH, InProcess, Role, Transport
from teleop_live.run.recordings.session import RecordingFile
from teleop_live.spec.row import SIDES
from teleop_live.spec.scenario import Scenario, load_scenario
from teleop_live.wire import schema
from teleop_live.wire.messages import LoopStatus, build_info

SIDE_KEYS = ("m", "s")
SIDE_NAMES = SIDES
_STEP_CHUNK = 1000  # most single steps taken per loop iteration while paused
QUERY_RATES = {"info": (50.0, 50), "recording": (4.0, 8)}
"""Queries a second and burst per queryable: an info reply is a cached payload (some 10 kB
with the URDFs), a recording reply reads a file of up to ~100 MB."""
_LAG_WINDOW = 120_000  # wakeup lags kept for the summary (2 min at 1 kHz)


@dataclass(frozen=True)
class _Pending:
    command: schema.Command
    received: float  # monotonic time of the Zenoh callback
    quiet: bool = False  # no "applied" event (a ROS 2 input stream)


def percentile(values: Any, q: float) -> float | None:
    """The q-th percentile of ``values`` (None if empty)."""
    arr = np.asarray(list(values), dtype=float)
    return float(np.percentile(arr, q)) if arr.size else None


class SimServer:
    """Runs a :class:`Simulation` at the wall clock's pace and serves it on a Zenoh session.

    Use as a context manager (``with SimServer(session, "sandbox") as server: ...``) or call
    :meth:`start` and :meth:`stop`. The session is not closed unless ``owns_session``.
    ``transport`` and ``role``: the single server's by default (:mod:`.transport`).
    """

    def __init__(
        self,
        session: zenoh.Session,
        scenario: Scenario | str | Path,
        config: ServerConfig | None = None,
        *,
        owns_session: bool = False,
        transport: Transport | None = None,
        role: Role = BOTH,
    ) -> None:
        self.config = config if config is not None else ServerConfig()
        self.transport = transport if transport is not None else InProcess()
        """Where the loop's samples, state and info go (:mod:`.transport`)."""
        self.role = role
        """Which arms the loop runs, which commands it takes and answers."""
        self._tags = {"node": role.name} if role.split else {}
        """Fields every event carries (a node's name)."""
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.sim = self._make_simulation(sc)
        for note in self.sim.notes():
            print(note, file=sys.stderr, flush=True)
        self.session = session
        self._owns_session = owns_session
        self._n = self.sim.n  # read by the command callback (an int: atomic)
        self.guard = CommandGuard(
            self._n,
            max_bytes=self.config.command_max_bytes,
            rate=self.config.command_rate,
            burst=self.config.command_burst,
            name=type(self).__name__,
        )
        """Budget, size and grammar of the commands from the bus (:mod:`.guard`)."""
        self._drops_reported_at = 0.0
        self._query_budgets = {name: Budget(*rate) for name, rate in QUERY_RATES.items()}
        """The queryables' budgets (a query over it is answered with an error, unread)."""
        self._queue: queue.Queue[_Pending] = queue.Queue()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._pub_lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._info_payload = b""
        self.pacer = Pacer(self.sim.dt, self.config.speed, self.config.spin)
        self.paused = False
        self.every_sample = False
        self.error: str | None = None
        """Why the loop thread stopped, if it crashed (it should not)."""
        self._init_figures()
        self._pending_steps = 0
        self._prev_out = [False, False]  # in_violation at the last step, per side
        self._last_event: dict[str, float] = {}
        self._started = 0.0
        self._pubs: dict[str, Any] = {}
        self._decls: list[Any] = []
        self.scenario_dirs = tuple(Path(d) for d in self.config.scenario_dirs)
        """The only directories a ``scenario`` command may load a path from."""
        self.handlers: dict[type[schema.Command], Callable[[Any], bool]] = {}
        """In-process inputs that are not wire commands, class -> handler (the ROS 2
        bridge's); a wire command carries its own effect (:meth:`Command.apply`)."""
        self.recorder = self.transport.make_recorder(
            self.config.record_dir, self.config.record_max_s, self._on_recording_saved
        )
        """The session's recordings (``record`` commands; ``<prefix>/recording`` queries)."""
        self._info_stale = threading.Event()  # set off the loop: the loop republishes info
        self._after_info: queue.SimpleQueue[tuple[str, str, dict[str, Any]]] = queue.SimpleQueue()
        """Events to publish once the info is republished (a saved recording's)."""
        self.ros2: Any = None
        """The :class:`~teleop_live.ros2.bridge.Ros2Bridge` once started (``config.ros2``)."""
        self.transport.bind(self)

    def _init_figures(self) -> None:
        """The loop's figures (written by the loop thread, read by anyone: :meth:`summary`)."""
        self.seq = 0
        self.states_sent = 0
        self.steps = 0
        self.deadline_misses = 0
        self.dropped_steps = 0
        self.commands_applied = 0
        self.commands_rejected = 0
        self.commands_elsewhere = 0
        """Commands left to another node of a split deployment (their declaration's ``at``)."""
        self.latencies: deque[float] = deque(maxlen=self.config.latency_window)
        """Command receipt (Zenoh callback) to application (between steps), s."""
        self.lags: deque[float] = deque(maxlen=_LAG_WINDOW)
        """Wall minus simulated time at each wakeup, before stepping, wall s."""
        self._last_lag = 0.0
        self._rtf_window: deque[tuple[float, float]] = deque()
        self._sim_seconds = 0.0  # simulated time advanced, summed over resets
        self._active_wall = 0.0  # wall time spent running (not paused)

    def _make_simulation(self, scenario: Scenario) -> Simulation:
        """The simulation this server runs (a node of a split deployment runs one side)."""
        return self.transport.make_simulation(scenario)

    # --- life cycle -----------------------------------------------------------------------
    @classmethod
    def open(
        cls,
        zenoh_config: zenoh.Config,
        scenario: Scenario | str | Path,
        config: ServerConfig | None = None,
    ) -> SimServer:
        """Open a session on ``zenoh_config`` that the server owns (closed by :meth:`stop`)."""
        try:
            session = zenoh.open(zenoh_config)
        except Exception as exc:  # zenoh.ZError: e.g. the listen port is taken
            raise TeleopError(
                f"cannot open the zenoh session: {' '.join(str(exc).split())[:200]}"
            ) from None
        try:
            return cls(session, scenario, config, owns_session=True)
        except BaseException:
            session.close()
            raise

    def __enter__(self) -> SimServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def key(self, name: str) -> str:
        return schema.key(self.config.prefix, name)

    def start(self) -> None:
        """Declare the publishers, the command subscriber and the queryables (the
        transport's); run."""
        if self._thread is not None:
            return
        self.transport.declare()
        # load the step before the clock starts (on a cold cache it compiles in another
        # process, and the loop runs it interpreted meanwhile: the state says "compiling")
        self.sim.prepare(wait=False)
        self._started = time.monotonic()
        self._publish_info()
        self._start_ros2()
        gc.collect()
        gc.freeze()  # the long-lived objects built so far are never scanned again: shorter pauses
        name = f"teleop-{self.role.name if self.role.split else 'sim'}"
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()
        self.transport.started()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the loop thread, undeclare everything, close an owned session."""
        self._stop.set()
        self.transport.stopping(timeout)
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self.recorder.close()  # a recording in progress is saved (then its directory goes)
        if self.ros2 is not None:
            self.ros2.stop()
        if self._info_stale.is_set() and self._pubs:  # the loop has gone: say it here
            self._info_if_stale()
        for decl in [*self._decls, *self._pubs.values()]:
            try:
                decl.undeclare()
            except Exception:  # already gone with a closed session
                pass
        self._decls, self._pubs = [], {}
        if self._owns_session:
            self.session.close()
            self._owns_session = False

    def _start_ros2(self) -> None:
        """Join the ROS 2 graph on this session if ``config.ros2`` (before the loop runs)."""
        if self.config.ros2 is not None and self.ros2 is None:
            from teleop_live.ros2.bridge import Ros2Bridge  # noqa: PLC0415 (rosbags when asked)

            self.ros2 = Ros2Bridge(self, self.config.ros2)
            self.ros2.start()

    def submit(self, command: schema.Command, *, quiet: bool = False) -> None:
        """Queue a validated command for the loop (any thread; the ROS 2 inputs' path)."""
        self._queue.put(_Pending(command, time.monotonic(), quiet))
        self._wake.set()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def _declare_commands(self) -> Any:
        """The command subscriber: :meth:`_on_command`, inlined in a closure for the flood's
        path (the budget's check in a few bytecodes, no call), on Zenoh's thread."""
        budget, admitted = self.guard.budget, self._admitted

        def on_command(sample: Any) -> None:
            budget.received += 1
            if budget.admitted < budget._allowed:  # Budget.admit, inlined
                budget.admitted += 1
                admitted(sample)
            else:
                budget.dropped += 1

        return self.session.declare_subscriber(self.key(schema.CMD), on_command)

    # --- Zenoh callbacks (Zenoh's threads: never touch self.sim) ----------------------------
    def _on_command(self, sample: Any) -> None:
        """Over the budget: count and return, a few bytecodes (a flood costs the loop nothing
        more). Within it: read the command here and queue it for the loop.

        Measured under a flood of ~120,000 bad commands a second from one local client
        (``teleop-live bench flood``): reading the admitted ones here gave the loop a lag p99
        of 4.3-4.4 ms, reading them in the loop thread (0.5 ms a wakeup at most) 5.2-5.6 ms;
        3.6 ms quiet. Here it is."""
        if self.guard.admit():
            self._admitted(sample)

    def _admitted(self, sample: Any) -> None:
        """A command within the budget: read it, queue it for the loop (or answer it)."""
        received = time.monotonic()
        command = self._take_command(sample)
        if command is not None:
            self._queue.put(_Pending(command, received))
            self._wake.set()

    def _take_command(self, sample: Any) -> schema.Command | None:
        """Read an admitted sample: the command, or None if it was refused (then answered
        here with an ``error`` event). Never raises: nothing a peer sends becomes a
        traceback."""
        guard = self.guard
        try:
            data, size = _payload(sample, guard.max_bytes)
            result = guard.parse(data, size)
        except Exception as exc:  # a bug of ours, not the peer's: counted, answered, logged
            result = guard.internal_error(exc)
        if isinstance(result, Refusal):
            self.commands_rejected += 1
            if self.role.serves:  # in a split deployment the master answers, for both
                self.event("error", result.message, result.id)
            return None
        return result

    def _on_query(self, query: zenoh.Query) -> None:
        if not self._query_budgets["info"].admit_now():
            query.reply_err(f"busy: over the budget of {QUERY_RATES['info'][0]:g} info "
                            "queries a second".encode())  # fmt: skip
            return
        query.reply(self.key(schema.INFO), self._info_payload)

    def _on_recording_query(self, query: zenoh.Query) -> None:
        """``<prefix>/recording?name=<file>``: the file's bytes (the newest without a name),
        or an error reply naming the problem; only files this server wrote."""
        if not self._query_budgets["recording"].admit_now():
            query.reply_err(f"busy: over the budget of {QUERY_RATES['recording'][0]:g} "
                            "recording queries a second".encode())  # fmt: skip
            return
        name = query.parameters.get("name")
        try:
            payload = self.recorder.path_of(name or None).read_bytes()
        except (TeleopError, OSError) as exc:
            query.reply_err(str(exc).encode())
            return
        query.reply(self.key(schema.RECORDING), payload)

    # --- publishing -----------------------------------------------------------------------
    def event(self, kind: str, message: str, command_id: Any = None, **extra: Any) -> None:
        """Publish an event (any thread). Never fails to encode: an ``id`` or field that
        cannot be sent as JSON is replaced by a marker, and the message says so."""
        if self._tags:
            extra = {**self._tags, **extra}
        msg = {"type": schema.EVENT, "kind": kind, "message": message, "id": command_id, **extra}
        try:
            payload = schema.encode(msg)
        except (TypeError, ValueError, OverflowError, UnicodeEncodeError):
            safe = {k: v if isinstance(v, (str, int, bool)) or v is None else repr(v)[:200]
                    for k, v in extra.items()}  # fmt: skip
            msg = {"type": schema.EVENT, "kind": kind, "message": f"{message} (its id or a "
                   "field could not be encoded)", "id": ID_MARKER, **safe}  # fmt: skip
            payload = schema.encode(msg)
        self._put(schema.EVENT, payload)

    def _put(self, name: str, payload: bytes) -> None:
        with self._pub_lock:
            pub = self._pubs.get(name)
            if pub is not None:
                pub.put(payload)

    def _publish_info(self) -> None:
        if not self.role.serves:  # a slave's info is the master's
            return
        info = build_info(self.sim, self.pacer.speed)
        info["recording"] = self.recorder.info()
        self._info_payload = schema.encode(info)
        self._put(schema.INFO, self._info_payload)

    def _publish_state(self, now: float) -> None:
        self.transport.publish_state(now)

    def _loop_status(self, now: float) -> LoopStatus:
        """The loop's figures for a state message at wall time ``now``."""
        self._rtf_window.append((now, self._sim_seconds))
        while len(self._rtf_window) > 2 and now - self._rtf_window[1][0] >= 1.0:
            self._rtf_window.popleft()
        w0, s0 = self._rtf_window[0]
        rtf = 0.0 if self.paused or now - w0 < 1e-3 else (self._sim_seconds - s0) / (now - w0)
        return LoopStatus(
            seq=self.seq, rtf=rtf, lag=self._last_lag, speed=self.pacer.speed,
            paused=self.paused, deadline_misses=self.deadline_misses,
            commands_refused=self.commands_rejected, commands_dropped=self.guard.dropped,
        )  # fmt: skip

    # --- the loop (its own thread) --------------------------------------------------------
    def _run(self) -> None:
        """The loop: the transport's hooks at fixed points of each iteration (:mod:`.transport`
        gives their order)."""
        transport = self.transport
        period = 1.0 / self.config.publish_hz
        wake = self.config.wake_period
        next_pub = last = transport.begin()
        try:
            while not self._stop.is_set():
                woke = time.monotonic()
                self._drain()
                transport.drained(woke)
                self._info_if_stale()
                now = time.monotonic()
                running = transport.before_advance(now, last)
                active = running and not self.paused
                if active:
                    self._active_wall += now - last
                last = now
                stepped = self._advance(now) if running else 0
                transport.after_advance(now)
                now = time.monotonic()
                if active:
                    transport.watch(now)
                # a state falling due less than `early` after a wakeup goes out with it: the
                # loop does not wake again for it (the rate holds: next_pub advances by period)
                early = transport.early if active else 0.0
                if stepped and self.every_sample:
                    next_pub = now + period  # the loop published each sample already
                elif now >= next_pub - early:
                    self._publish_state(now)
                    next_pub = max(next_pub + period, now + 0.2 * period)
                if transport.idle(active):
                    if self._pending_steps == 0:
                        self._wake.wait(min(max(0.0, next_pub - time.monotonic()), 0.005))
                        self._wake.clear()
                else:  # wake every wake_period at most (a node: the steps due, in one frame)
                    due = max(self.pacer.next_deadline(), woke + wake)
                    if next_pub < due - transport.early:  # a state due well before: wake for it
                        due = next_pub
                    self.pacer.sleep_until(min(due, now + 0.05))
        except Exception as exc:  # keep the message: the CLI reports it
            self.error = f"{type(exc).__name__}: {exc}"
            who = self.role.name if self.role.split else "simulation"
            self.event("error", f"{who} loop stopped: {self.error}")

    def _report_drops(self, now: float) -> None:
        """Once a second at most: a ``warning`` event counting the commands dropped over the
        budget since the last one (loop thread)."""
        if now - self._drops_reported_at < 1.0:
            return
        self._drops_reported_at = now
        dropped = self.guard.take_dropped()
        if dropped:
            self.event(
                "warning",
                f"dropped {dropped} commands over the budget of "
                f"{self.guard.rate:g} a second",
                dropped=dropped, dropped_total=self.guard.dropped, budget=self.guard.rate,
            )  # fmt: skip

    def _advance(self, now: float) -> int:
        """Take the steps due (running) or pending single steps (paused); returns how many.
        Far behind, the transport's policy: drop the backlog, or skip to the clock grid."""
        if self.paused:
            count = min(self._pending_steps, _STEP_CHUNK)
            self._pending_steps -= count
            return self._steps(count)
        lag = self.pacer.lag(now)
        self.lags.append(lag)
        self._last_lag = lag
        if lag > self.config.deadline_tolerance:
            self.deadline_misses += 1
        due = self.pacer.steps_due(now)
        due -= self.transport.skip_behind(due, lag)
        limit = int(self.config.max_catch_up * max(1.0, self.pacer.speed))  # same wall backlog
        count = min(due, limit)
        taken = self._steps(count)
        self.pacer.done += taken
        if due > limit and self.transport.drops_backlog:
            self.dropped_steps += due - count
            self.pacer.drop_backlog(time.monotonic())
            self._rate_limited(
                "lag",
                "warning",
                f"loop fell behind by {lag * 1e3:.0f} ms; "
                f"dropped {due - count} steps (simulated time slips)",
            )
        elif lag > self.config.lag_warning:
            self._rate_limited("lag", "warning", self.transport.lag_message(lag))
        return taken

    def _steps(self, count: int) -> int:
        sim = self.sim
        step, started, outside, prev = sim.step, sim.started, sim.in_violation, self._prev_out
        recorder, ros2, observe = self.recorder, self.ros2, sim.passivity.observe
        for i in range(count):
            try:
                row = step()
            except SimulationDiverged as exc:
                self.paused = True
                self._pending_steps = 0
                self.event("error", f"{exc}; paused (reset to continue)")
                return i
            observe()  # PO_m, PO_s (teleop_live/engine/passivity.py)
            self.steps += 1
            self._sim_seconds += sim.dt
            if recorder.active is not None and not recorder.append(row):
                self._stop_recording(f"reached its limit of {self.config.record_max_s:g} s")
            self._after_step()
            if ros2 is not None:
                ros2.after_step()
            if started[0] >= 0 or started[1] >= 0:  # a recovery started (rare)
                self._recovery_events(sim)
            for side in (0, 1):  # per-step checks on plain ints: the loop's hot path
                now = bool(outside[side])
                if now and not prev[side]:
                    self._rate_limited(
                        f"violation_{side}", "violation",
                        f"{SIDE_NAMES[side]} error left its envelope at t = "
                        f"{sim.t - sim.dt:.3f} s",
                        side=SIDE_KEYS[side],
                    )  # fmt: skip
                prev[side] = now
            if self.every_sample:
                self._publish_state(time.monotonic())
        return count

    def _recovery_events(self, sim: Simulation) -> None:
        for side, why in enumerate(sim.recovery_started):
            if why is not None:
                self.event(
                    "recovery",
                    f"{SIDE_NAMES[side]} error reached its barrier at t = "
                    f"{sim.t - sim.dt:.3f} s ({why.replace('_', ' ')}); envelope re-seeded",
                    side=SIDE_KEYS[side], cause=why, count=int(sim.recoveries[side]),
                )  # fmt: skip

    def _after_step(self) -> None:
        """Called after each step: the transport's (a node keeps its sample for its frame)."""
        self.transport.after_step()

    def _rate_limited(self, what: str, kind: str, message: str, **extra: Any) -> None:
        now = time.monotonic()
        if now - self._last_event.get(what, -1e9) >= self.config.event_interval:
            self._last_event[what] = now
            self.event(kind, message, **extra)

    # --- commands (loop thread) -----------------------------------------------------------
    def _drain(self) -> None:
        self.guard.tick(time.monotonic())  # the command budget's refill
        while not self._queue.empty():
            try:
                pending = self._queue.get_nowait()
            except queue.Empty:
                return
            cmd = pending.command
            if not self.role.takes(cmd):
                self.commands_elsewhere += 1
                continue
            heavy = self.guard.heavy_refusal(cmd)
            if heavy is not None:
                self.commands_rejected += 1
                self.event("error", f"{cmd.type} not applied: {heavy}", cmd.id, command=cmd.type)
                continue
            try:
                info_changed = self._apply(cmd)
            except (TeleopError, ValueError) as exc:
                self.commands_rejected += 1
                self.event("error", f"{cmd.type} not applied: {exc}", cmd.id, command=cmd.type)
                continue
            self.guard.heavy_applied(cmd)
            self.latencies.append(time.monotonic() - pending.received)
            self.commands_applied += 1
            if info_changed:
                self._publish_info()
            if self.role.acknowledges(cmd) and not pending.quiet:
                self.event("info", f"applied {cmd.type}", cmd.id, command=cmd.type)

    def _apply(self, cmd: schema.Command) -> bool:
        """Apply one validated command: its declared effect on this server (or an in-process
        input's handler); True if the info message changed. The role refuses one it cannot
        apply (:meth:`Role.check`)."""
        self.role.check(cmd)
        handler = self.handlers.get(type(cmd))
        return handler(cmd) if handler is not None else cmd.apply(self)

    # --- the effects commands call (commands.CommandTarget; loop thread) -------------------
    def check_law(self, name: str) -> None:
        """Refuse a law from a file or module that the operator did not load: a peer on
        Zenoh cannot make the server import code."""
        from teleop_live.controllers import REGISTRY, loaded

        if ":" in name and not loaded(name):
            raise ConfigError(
                f"controller '{name}' is not loaded here: a law from a file or module is "
                "loaded by the operator (--controller, a scenario file), not by a command; "
                f"known: {', '.join(REGISTRY)}"
            )

    def pause_clock(self) -> None:
        self.paused = True

    def resume_clock(self) -> None:
        if self.paused:
            self.paused = False
            self.pacer.rebase()

    def step_paused(self, n: int) -> None:
        if not self.paused:
            raise TeleopError("step needs a paused simulation (send pause first)")
        self._pending_steps += n

    def set_speed(self, factor: float) -> None:
        self.pacer.set_speed(factor)

    def set_every_sample(self, on: bool) -> None:
        self.every_sample = on

    def reset_session(self) -> None:
        """The transport's (the single server resets its simulation; a split master starts a
        new session, which the slave follows)."""
        self.transport.reset_session()

    def load_scenario(self, name: str | None, path: str | None) -> None:
        if name is not None:
            source = preset_path(name)
        else:
            assert path is not None  # the command's own check: exactly one of the two
            source = allowed_path(path, self.scenario_dirs)
        sim = self._make_simulation(load_scenario(source))
        sim.prepare(wait=False)  # load the step before the loop takes it
        self._stop_recording("another scenario was loaded")
        self.sim = sim
        self._n = self.guard.n = self.sim.n
        self.pacer.dt = self.sim.dt
        self._reset_loop()
        self.transport.scenario_loaded()

    def start_recording(self, fmt: str, command_id: Any) -> None:
        sim = self.sim
        urdfs = {side: sim.scenario.urdf_path(side).read_text("utf-8") for side in SIDE_NAMES}
        name = self.recorder.start(
            fmt, n=sim.n, dt=sim.dt, meta=sim.meta(), urdfs=urdfs, label=sim.scenario.sim.name,
        )  # fmt: skip
        self.event(
            "recording", f"recording started: {name}", command_id,
            state="started", name=name, format=fmt, t=sim.t,
        )  # fmt: skip
        self.transport.recording_started()

    def stop_recording(self, command_id: Any) -> None:
        if self.recorder.active is None:
            raise TeleopError("not recording")
        self._stop_recording("", command_id)

    def _stop_recording(self, why: str, command_id: Any = None) -> None:
        """Stop the recording in progress, if any (a ``recording`` event says so now, and
        another once its file is saved); the loop republishes the info. The transport hears
        of it either way."""
        if self.recorder.active is not None:
            name = self.recorder.stop(why)
            self.event(
                "recording", f"recording stopped: {name}, saving" + (f" ({why})" if why else ""),
                command_id, state="stopped", name=name,
            )  # fmt: skip
            self._info_stale.set()
        self.transport.recording_stopped()

    def _on_recording_saved(self, saved: RecordingFile | BaseException, why: str) -> None:
        """A recording's file is complete (a writer thread): the loop republishes the info
        with it, then says so, so that a client hearing "saved" finds the file in the info."""
        if isinstance(saved, BaseException):
            self._after_info.put(
                ("error", f"recording failed: {type(saved).__name__}: {saved}", {})
            )
        else:
            mb = saved.bytes / 1e6
            self._after_info.put((
                "recording",
                f"recording saved: {saved.name}, {saved.samples} samples, {mb:.2f} MB"
                + (f" ({why})" if why else ""),
                {"state": "saved", **saved.to_json()},
            ))  # fmt: skip
        self._info_stale.set()
        self._wake.set()

    def _info_if_stale(self) -> None:
        """Loop thread: republish the info if a recording changed it off the loop, then the
        events that wait for it."""
        if not self._info_stale.is_set():
            return
        self._info_stale.clear()
        self._publish_info()
        while not self._after_info.empty():
            kind, message, extra = self._after_info.get_nowait()
            self.event(kind, message, **extra)

    def _reset_loop(self) -> None:
        self.pacer.rebase()
        self._pending_steps = 0
        self._prev_out = [False, False]  # in_violation at the last step, per side

    # --- figures --------------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """Figures of the run so far (any thread; a snapshot, not atomic)."""
        wall = self._active_wall
        lags = list(self.lags)
        lat = list(self.latencies)
        return {
            "scenario": self.sim.scenario.sim.name,
            "controller": self.sim.controller.name,
            "steps": self.steps,
            "sim_time": self._sim_seconds,
            "wall_time": wall,
            "rtf": self._sim_seconds / wall if wall > 0 else 0.0,
            "speed": self.pacer.speed,
            "states_sent": self.states_sent,
            "deadline_misses": self.deadline_misses,
            "dropped_steps": self.dropped_steps,
            "violations": {
                "m": int(self.sim.violation_samples[0]),
                "s": int(self.sim.violation_samples[1]),
            },
            "lag_p50": percentile(lags, 50),
            "lag_p99": percentile(lags, 99),
            "lag_max": max(lags) if lags else None,
            "commands_applied": self.commands_applied,
            "commands_rejected": self.commands_rejected,
            "commands_elsewhere": self.commands_elsewhere,
            **self.guard.figures(),
            "latency_p50": percentile(lat, 50),
            "latency_p95": percentile(lat, 95),
            "error": self.error,
            **({"ros2": self.ros2.summary()} if self.ros2 is not None else {}),
            **self.transport.figures(),
        }


def _payload(sample: Any, limit: int) -> tuple[bytes, int]:
    """A sample's bytes and size; an oversized payload is not copied out (empty bytes)."""
    payload = sample.payload
    try:
        size = len(payload)
    except TypeError:  # a payload without a length: read it to know
        data = payload.to_bytes()
        return data, len(data)
    return (b"" if size > limit else payload.to_bytes()), size
