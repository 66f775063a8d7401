"""The interface every law implements, shipped or a user's: gains, state, torque.

A law is one class (usually one file) with

- ``name`` and ``Gains``: a frozen dataclass whose fields are declared with
  :func:`teleop_live.core.params.param` (default, bounds, unit, doc). The scenario's
  ``[gains.<name>]``, the ``gains`` command, the dashboard's Gains tab and the docs' tables are
  all derived from it;
- ``needs``: which nominal-model terms the step computes for it, from ``"M"`` (M_o(q)),
  ``"h"`` (C_o(q, q') q' + G_o(q)), ``"G"`` (G_o(q)) and, for a law with ports, ``"X"``
  (both end effectors' position and Jacobian, and the port force at the end effector: two
  kinematics calls and a solve a step, so only a law that reads them asks);
- its torque, in one of two styles:

  * **compiled** (runs inside the step, at the kernel's speed): set ``kernel`` to a
    :class:`Kernel` of numba functions (see below) and, if needed, override :meth:`params`,
    :meth:`state_size` and :meth:`work_size`;
  * **numpy** (runs in Python between two compiled halves of the step, at its own speed):
    leave ``kernel`` None and implement :meth:`torque` on a :class:`ControlInput`.

The compiled torque is called once per side per step (side 0 master, 1 slave)::

    torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi,
           M, h, p, z, c, work, tau)

with (n,) float arrays unless noted: the own side's ``q``, ``dq`` and ``ddq`` (the low-passed
q'' it sends); the other side's delayed ``q_d``, ``dq_d``, ``ddq_d`` (their lagged reference r,
r', r'' when :meth:`Controller.reference_lag` is above 0); the errors (7) ``e``, ``de``; the
active envelope bound of (9) ``k`` and its derivatives; the transformed errors (10)-(11)
``xi``, ``dxi``; ``M`` (n, n) M_o(q) (zeros unless the law needs "M"); ``h`` the nominal
C_o q' + G_o when the law needs "h", else G_o(q); ``p`` the side's row of :meth:`params`; ``z`` the
side's law state (:meth:`state_size` floats, kept between steps); ``c`` (2,) int64 counters the
loop reports (0: steps at which the law departed from its equation at a barrier, 1: steps at
which it capped an adaptive gain); ``work`` (:meth:`work_size` floats of scratch); ``tau`` the
output torque, N m. It must not allocate.
**A law with ports** (``ports = True``: wave variables, passivity, the 4-channel architecture,
model-mediated teleoperation) reads the force at its own port and chooses what crosses the
channel besides the positions. Its compiled torque takes six more arguments::

    torque(..., tau, f, f_ee, x, J, recv, send)

``f`` (n,) the force at the own port as its sensor gives it, in joint space (F_h on the
master, F_e on the slave: the torque the hand applies to the master, the one the slave applies
to its environment, J^T f either way); ``f_ee`` (3,) the same force at the end effector
(the least-squares f with J^T f = the joint-space force: exact for a force applied at the end
effector); ``x`` (3,) the own end effector's position and ``J`` (3, n) its translational
Jacobian (the master's from its nominal model, the slave's from the actual arm, in each arm's
base frame); ``recv`` (:meth:`Controller.payload` floats) the other side's payload as the
channel delivered it (with the same delay, jitter, loss and hold as the positions; zeros
before the first delivery); ``send`` (as many floats) the payload this side sends this step,
which the law writes. ``x``, ``J`` and ``f_ee`` are given only to a law that ``needs`` "X"
(else ``f_ee`` is zero and ``x``, ``J`` are whatever the hand or the wall needed). The sensor's
model (noise, bias, a first-order filter, a rate) is the
scenario's ``[sensor]``.
A law with ``uses_barrier`` also gives ``floor(dt, xi, dxi, p, work) -> float``: the smallest
barrier margin D its sampled loop integrates at, which the envelope recovery of
:mod:`teleop_live.maths.recovery` uses.

Options every law accepts (and may ignore): ``safe`` asks for the discrete-time-safe form of
a barrier law (:mod:`teleop_live.maths.barrier`); ``inertia`` is the smallest eigenvalue of each
arm's nominal M_o at its initial pose, (2,), for laws whose constants scale with it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

NEEDS = frozenset({"M", "h", "G", "X"})
"""The nominal-model terms a law may ask for ("X": a law with ports reads the end effectors)."""


@dataclass(frozen=True)
class ArmContext:
    """What the loop knows about the arms and the channel when it builds a law, for laws whose
    default gains follow from them (set as :attr:`Controller.context` before the first step).
    Arrays are per side, (2,) or (2, n); side 0 master, 1 slave."""

    mass: np.ndarray
    """Each arm's nominal M_o at its initial pose, (2, n, n), kg m^2."""
    T_m: float
    """Configured master-to-slave delay, s."""
    T_s: float
    """Configured slave-to-master delay, s."""
    torque_limit: np.ndarray | None
    """The torque limit per side and joint in force, (2, n), N m; None if unlimited."""
    k_inf: np.ndarray
    """The envelope's final bound per side and joint (the smaller of k_a, k_b), (2, n), rad."""

    @property
    def inertia_diag(self) -> np.ndarray:
        """The diagonal of each arm's M_o at its initial pose, (2, n), kg m^2."""
        return np.diagonal(self.mass, axis1=1, axis2=2)


class Kernel(NamedTuple):
    """The compiled functions of a law (numba dispatchers), see the module docstring."""

    torque: Any
    """torque(side, t, dt, q, dq, ddq, q_d, dq_d, ddq_d, e, de, k, dk, ddk, xi, dxi, M, h,
    p, z, c, work, tau) -> None."""
    floor: Any = None
    """floor(dt, xi, dxi, p, work) -> float, for a law that uses the barrier; else None."""


@dataclass(slots=True)
class ControlInput:
    """What a numpy-style law sees at one step, (2, n) arrays unless noted (side 0 master,
    1 slave). The arrays are views of the loop's state: read them, do not keep them."""

    t: float
    """Simulated time, s."""
    q: np.ndarray
    """Own joint positions, rad."""
    dq: np.ndarray
    """Own joint velocities, rad/s."""
    ddq: np.ndarray
    """Own joint accelerations as sent (low-passed), rad/s^2."""
    q_d: np.ndarray
    """The other side's delayed positions: q_s(t - T_s) at the master, q_m(t - T_m) at the
    slave (their lagged reference r, and below r' and r'', when the law's
    :meth:`Controller.reference_lag` is above 0)."""
    dq_d: np.ndarray
    """The other side's delayed velocities, rad/s."""
    ddq_d: np.ndarray
    """The other side's delayed accelerations, rad/s^2."""
    e: np.ndarray
    """Synchronization error e = q - q_d (7), rad."""
    de: np.ndarray
    """e' = q' - q'_d (7), rad/s."""
    k: np.ndarray
    """Active envelope bound of (9): k_b where e > 0, else k_a, rad."""
    dk: np.ndarray
    """k', rad/s."""
    ddk: np.ndarray
    """k'', rad/s^2."""
    xi: np.ndarray
    """Transformed error e / k (10)."""
    dxi: np.ndarray
    """xi' (11), 1/s."""
    M: np.ndarray | None = None
    """Nominal inertia M_o(q), (2, n, n); set when the law needs 'M'."""
    h: np.ndarray | None = None
    """Nominal C_o(q, q') q' + G_o(q); set when the law needs 'h'."""
    G: np.ndarray | None = None
    """Nominal gravity G_o(q); set when the law needs 'G'."""
    f: np.ndarray | None = None
    """A law with ports: the force at each side's port as sensed, joint space (F_h, F_e)."""
    f_ee: np.ndarray | None = None
    """A law with ports: the same force at each end effector, (2, 3), N."""
    x: np.ndarray | None = None
    """A law with ports: each end effector's position, (2, 3), m."""
    J: np.ndarray | None = None
    """A law with ports: each end effector's translational Jacobian, (2, 3, n)."""
    recv: np.ndarray | None = None
    """A law with ports: the other side's payload as delivered, (2, payload)."""
    send: np.ndarray | None = None
    """A law with ports: the payload each side sends this step, (2, payload): write it."""


class Controller:
    """A bilateral teleoperation law for both sides (see the module docstring)."""

    name: ClassVar[str]
    Gains: ClassVar[type]
    needs: ClassVar[frozenset[str]] = frozenset()
    equation: ClassVar[str] = ""
    """Where the law comes from (the paper's equation numbers, a reference)."""
    uses_barrier: ClassVar[bool] = False
    """Whether the law has a barrier (and ``kernel.floor``): only such a law gets the envelope
    recovery."""
    kernel: ClassVar[Kernel | None] = None
    """The compiled style's functions; None for a numpy-style law."""
    context: ArmContext | None = None
    """The arms and the channel the law was built for (set by the loop; None outside one)."""
    ports: ClassVar[bool] = False
    """Whether the law reads its port (the sensed force, the end effector) and sends a
    payload: its compiled torque then takes ``f, f_ee, x, J, recv, send`` (module
    docstring)."""
    gains_from: ClassVar[str | None] = None
    """Another law whose scenario gains this one takes when the scenario gives none of its
    own."""

    def __init__(
        self,
        gains: Any,
        n: int,
        dt: float,
        *,
        safe: bool = False,
        inertia: np.ndarray | None = None,
    ) -> None:
        if not isinstance(gains, self.Gains):
            raise TypeError(f"{self.name} takes {self.Gains.__name__}, got {type(gains).__name__}")
        self.gains = gains
        self.n = n
        self.dt = dt
        self.safe = safe
        self.inertia = inertia
        zs, ws = max(self.state_size(), 1), max(self.work_size(), 1)
        self.zw = np.zeros(2 * zs + 2 * ws)
        """``z`` then ``work``, flat: what the compiled step takes (one argument for both)."""
        self.z = self.zw[: 2 * zs].reshape(2, zs)
        """The law's state of both sides (the compiled torque's ``z``; a view of ``zw``)."""
        self.counts = np.zeros((2, 2), dtype=np.int64)
        """Per side: steps at which the law departed from its equation at the barrier (D
        clamped), steps at which it capped an adaptive gain (the compiled torque's ``c``)."""
        self.work = self.zw[2 * zs :].reshape(2, ws)
        """The law's scratch of both sides (the compiled torque's ``work``; a view of ``zw``)."""
        self.reset()

    @property
    def barrier_clamps(self) -> np.ndarray:
        """Steps at which the law departed from its equation at the barrier, per side."""
        return self.counts[:, 0]

    @property
    def robust_capped(self) -> np.ndarray:
        """Steps at which the safe form capped the adaptive robust gain, per side."""
        return self.counts[:, 1]

    def bind_state(self, counts: np.ndarray) -> None:
        """Keep the counters in the loop's state (a (2, 2) int64 view); they start at zero."""
        self.counts = counts
        self.reset()

    def reset(self) -> None:
        """Forget the law's state (on construction and on simulation reset)."""
        self.z[:] = 0.0
        self.counts[:] = 0

    def set_gains(self, gains: Any) -> bool:
        """Take new gains, keeping the law's state; False if the law must be rebuilt instead
        (e.g. its state changes size)."""
        size = self.state_size()
        self.gains = gains
        if self.state_size() != size or self.work_size() > self.work.shape[1]:
            return False
        return True

    # --- the compiled style -------------------------------------------------------------
    def params(self) -> np.ndarray:
        """The compiled torque's ``p``, (2, m): by default the gains' numeric fields in
        declaration order, the same on both sides."""
        g = self.gains
        try:
            row = [float(getattr(g, f.name)) for f in dataclasses.fields(g)]
        except (TypeError, ValueError):
            raise TypeError(
                f"{self.name}: the default params() packs numeric gains only; override "
                "params() to pack the others"
            ) from None
        return np.array([row, row], dtype=float).reshape(2, len(row))

    def state_size(self) -> int:
        """Floats of law state per side (``z``)."""
        return 0

    @classmethod
    def payload(cls, n: int) -> int:
        """Floats this law sends per side and step besides the positions, for an n-joint arm
        (0, the default: nothing; only a law with ``ports`` sends)."""
        return 0

    def work_size(self) -> int:
        """Floats of scratch per side (``work``)."""
        return 0

    # --- the numpy style ----------------------------------------------------------------
    def torque(self, inp: ControlInput) -> np.ndarray:
        """Control torques tau of both sides, (2, n), N m, integrating the law's state.

        A numpy-style law implements this. For a compiled law it calls the law's compiled
        torque on each side from Python: the same code as in the step, at Python's speed
        (for tests, notebooks and checks)."""
        kern = self.kernel
        if kern is None or kern.torque is None:
            raise NotImplementedError(f"{self.name} has neither a kernel nor a torque()")
        n = self.n
        p = np.ascontiguousarray(self.params(), dtype=float)
        M = np.zeros((2, n, n)) if inp.M is None else inp.M
        h = inp.h if "h" in self.needs else inp.G
        h = np.zeros((2, n)) if h is None else h
        tau = np.zeros((2, n))
        c = np.ascontiguousarray
        for s in range(2):
            args = (
                s, float(inp.t), self.dt, c(inp.q[s]), c(inp.dq[s]), c(inp.ddq[s]),
                c(inp.q_d[s]), c(inp.dq_d[s]), c(inp.ddq_d[s]), c(inp.e[s]), c(inp.de[s]),
                c(inp.k[s]), c(inp.dk[s]), c(inp.ddk[s]), c(inp.xi[s]), c(inp.dxi[s]),
                c(M[s]), c(h[s]), p[s], self.z[s], self.counts[s], self.work[s], tau[s],
            )  # fmt: skip
            if self.ports:
                size = max(self.payload(n), 1)
                zeros = np.zeros((2, size))
                f = np.zeros((2, n)) if inp.f is None else inp.f
                f_ee = np.zeros((2, 3)) if inp.f_ee is None else inp.f_ee
                x = np.zeros((2, 3)) if inp.x is None else inp.x
                J = np.zeros((2, 3, n)) if inp.J is None else inp.J
                recv = zeros if inp.recv is None else inp.recv
                send = np.zeros((2, size)) if inp.send is None else inp.send
                out = c(send[s])
                kern.torque(*args, c(f[s]), c(f_ee[s]), c(x[s]), c(J[s]), c(recv[s]), out)
                if inp.send is not None:
                    inp.send[s] = out
            else:
                kern.torque(*args)
        return tau

    def barrier_floor(self, inp: ControlInput) -> np.ndarray:
        """The smallest barrier margin D the sampled loop integrates the law at, (2,)."""
        kern = self.kernel
        if not self.uses_barrier or kern is None or kern.floor is None:
            raise NotImplementedError(f"{self.name} has no barrier")
        p = np.ascontiguousarray(self.params(), dtype=float)
        c = np.ascontiguousarray
        return np.array([
            kern.floor(self.dt, c(inp.xi[s]), c(inp.dxi[s]), p[s], self.work[s]) for s in range(2)
        ])  # fmt: skip

    def reference_lag(self) -> float:
        """beta of the reference lag the loop applies to what this law tracks, s: the errors
        are taken against r, beta r' + r = q_other(t - T), and ``q_d``, ``dq_d``, ``ddq_d``
        are r, r', r'' (0, the default: the delivered sample as it is)."""
        return 0.0

    def state(self) -> dict[str, np.ndarray]:
        """The law's state for display and checkpoints (empty for static laws)."""
        return {}

    def note(self) -> str | None:
        """One line on how the law's gains follow from the arm, for ``run`` and the live
        servers to print (None: nothing to say)."""
        return None


def check_law(cls: Any, where: str = "") -> None:
    """TypeError naming what a law class lacks (a loaded user law is checked on load)."""
    what = f"{where}: " if where else ""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f"{what}{cls!r} is not a teleop_live Controller subclass")
    for attr in ("name", "Gains"):
        if not hasattr(cls, attr):
            raise TypeError(f"{what}{cls.__name__} has no '{attr}'")
    if not dataclasses.is_dataclass(cls.Gains):
        raise TypeError(f"{what}{cls.__name__}.Gains must be a dataclass")
    if not set(cls.needs) <= NEEDS:
        raise TypeError(f"{what}{cls.__name__}.needs must be a subset of {sorted(NEEDS)}")
    if cls.kernel is None and cls.torque is Controller.torque:
        raise TypeError(f"{what}{cls.__name__} has neither a kernel nor a torque()")
    if not cls.ports and cls.payload.__func__ is not Controller.payload.__func__:
        raise TypeError(f"{what}{cls.__name__} sends a payload: set ports = True")
    if cls.uses_barrier and (cls.kernel is None or cls.kernel.floor is None):
        raise TypeError(f"{what}{cls.__name__} uses the barrier but gives no kernel.floor")
