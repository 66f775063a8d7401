"""The lab's ROS 2 messages of a simulation's latest step, CDR-encoded: live and in bags.

:class:`LabMessages` builds the encoders once per simulation (joint names, frames) and then
turns the last step into ``(topic, payload)`` pairs: :meth:`~LabMessages.state` (joint
states, constraint signals, /clock, delays), :meth:`~LabMessages.tf` (/tf and the F_h / F_e
wrenches) and :meth:`~LabMessages.latched` (the descriptions and /tf_static). The live bridge
puts them on Zenoh, the rosbag2 writer into an MCAP file: the same bytes both ways. A law with
ports' :meth:`~LabMessages.ports` (its payload and sensed forces, :func:`port_topics`) goes
into the rosbag2 only.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from teleop_live.ros2 import cdr
from teleop_live.ros2 import format as fmt
from teleop_live.ros2 import types as rt
from teleop_live.ros2.config import SIDES
from teleop_live.ros2.tf import ArmFrames
from teleop_live.ros2.topics import (
    CLOCK,
    CONSTRAINT,
    DELAY_LABELS,
    DELAYS,
    DESCRIPTION,
    JOINT_STATES,
    PORT_FORCE,
    PORT_RECEIVED,
    PORT_SENT,
    PORT_WRENCH,
    ROBOT_DESCRIPTION,
    TF,
    TF_STATIC,
    WRENCH_OUT,
    constraint_labels,
)  # fmt: skip
from teleop_live.spec.row import sample_layout

if TYPE_CHECKING:
    from teleop_live.engine.simulation import Simulation


def lab_topics(sides: tuple[str, ...], clock: bool) -> list[tuple[str, str, fmt.QoS]]:
    """(topic, type, QoS) of everything published for ``sides`` (and /clock, the delays)."""
    out: list[tuple[str, str, fmt.QoS]] = []
    for side in sides:
        out += [
            (JOINT_STATES.format(side=side), rt.JOINT_STATE, fmt.STATE_QOS),
            (CONSTRAINT.format(side=side), rt.FLOAT64_MULTI_ARRAY, fmt.STATE_QOS),
            (WRENCH_OUT[side], rt.WRENCH_STAMPED, fmt.STATE_QOS),
            (ROBOT_DESCRIPTION.format(side=side), rt.STRING, fmt.LATCHED_QOS),
        ]
    if "master" in sides:
        out.append((DESCRIPTION, rt.STRING, fmt.LATCHED_QOS))
    if clock:
        out += [(CLOCK, rt.CLOCK, fmt.STATE_QOS), (DELAYS, rt.FLOAT64_MULTI_ARRAY, fmt.STATE_QOS)]
    out += [(TF, rt.TF_MESSAGE, fmt.STATE_QOS), (TF_STATIC, rt.TF_MESSAGE, fmt.LATCHED_QOS)]
    return out


def port_topics(sides: tuple[str, ...]) -> list[tuple[str, str, fmt.QoS]]:
    """(topic, type, QoS) of a law with ports' payload and sensed forces for ``sides``."""
    out: list[tuple[str, str, fmt.QoS]] = []
    for side in sides:
        out += [
            (PORT_SENT.format(side=side), rt.FLOAT64_MULTI_ARRAY, fmt.STATE_QOS),
            (PORT_RECEIVED.format(side=side), rt.FLOAT64_MULTI_ARRAY, fmt.STATE_QOS),
            (PORT_FORCE.format(side=side), rt.FLOAT64_MULTI_ARRAY, fmt.STATE_QOS),
            (PORT_WRENCH.format(side=side), rt.WRENCH_STAMPED, fmt.STATE_QOS),
        ]
    return out


#: Per side: the recorded arrays (teleop_live.spec.row.PORT_RECORDED) each port topic carries.
PORT_ARRAYS = {
    "master": {PORT_SENT: "paym", PORT_RECEIVED: "pays_delayed", PORT_FORCE: "fh_sensed"},
    "slave": {PORT_SENT: "pays", PORT_RECEIVED: "paym_delayed", PORT_FORCE: "fe_sensed"},
}
PORT_EE = {"master": "fh_ee_sensed", "slave": "fe_ee_sensed"}
"""Per side: the sensed end-effector force (base frame) :data:`PORT_WRENCH` carries."""


class LabMessages:
    """Encoders of one simulation's messages (see the module docstring)."""

    def __init__(self, sim: Simulation, sides: tuple[str, ...] = SIDES, clock: bool = True):
        self.sim = sim
        self.sides = sides
        self.clock = clock
        n = sim.n
        lay = self.layout = sample_layout(n)
        # each arm's own URDF joint names (the slave's URDF may name its joints differently)
        self._js = [cdr.joint_state(list(robot.joint_names)) for robot in sim.nominal]
        self._clock = cdr.clock()
        self._constraint = cdr.float64_multi_array(",".join(constraint_labels(n)), (n, n, n, n, 2))
        self._delays = cdr.float64_multi_array(",".join(DELAY_LABELS), (4,))
        self._tm, self._ts = lay["Tm"].start, lay["Ts"].start
        self._sides = [
            (
                i, JOINT_STATES.format(side=side), CONSTRAINT.format(side=side), lay[f"q{s}"],
                lay[f"dq{s}"], lay[f"tau{s}"], lay[f"e{s}"], lay[f"ka{s}"], lay[f"kb{s}"],
                lay[f"xi{s}"], lay[f"rec{s}"].start,
            )
            for i, (side, s) in enumerate((("master", "m"), ("slave", "s")))
            if side in sides
        ]  # fmt: skip
        half = sim.scenario.robot.spacing / 2.0
        offsets = {"master": (0.0, -half, 0.0), "slave": (0.0, half, 0.0)}
        self.frames: dict[str, ArmFrames] = {}
        self._models: dict[str, tuple[Any, Any, int]] = {}
        self._wrench: dict[str, cdr.FixedEncoder] = {}
        pairs: list[tuple[str, str]] = []
        for i, side in enumerate(SIDES):
            robot = sim.nominal[i]
            assert robot.tree is not None
            frames = ArmFrames(side, robot.tree, tuple(robot.joint_names), offsets[side])
            self.frames[side] = frames
            self._models[side] = (robot.model, robot.model.createData(), robot.ee_frame_id)
            self._wrench[side] = cdr.wrench_stamped(frames.ee_frame)
            if side in sides:
                pairs += frames.moving_pairs
        self._tf_sides = [(i, side, lay[f"q{side[0]}"]) for i, side in enumerate(SIDES)]
        self._tf_sides = [x for x in self._tf_sides if x[1] in sides]
        self._tf = cdr.tf_message(pairs)
        statics = [s for side in sides for s in self.frames[side].static()]
        self._tf_static = cdr.tf_message([(p, c) for p, c, _ in statics])
        self._static_values = [v for _, _, v in statics]
        self.has_ports = "paym" in sim.layout
        """Whether the law has ports (:meth:`ports`): the row's layout has their blocks."""
        # a law with ports: per side, (index, side, [(topic, encoder, slice)], f_ee, q slices)
        self._ports: list[tuple[int, str, list[tuple[str, cdr.FixedEncoder, slice]], slice, slice]]
        self._ports = []
        for i, side in enumerate(SIDES):
            if not self.has_ports or side not in sides:
                continue
            run = []
            for topic, name in PORT_ARRAYS[side].items():
                sl = sim.layout[name]
                width = sl.stop - sl.start
                labels = ",".join(f"{name}{j}" for j in range(width))
                run.append((topic.format(side=side), cdr.float64_multi_array(labels, (width,)), sl))
            self._ports.append((i, side, run, sim.layout[PORT_EE[side]], lay[f"q{side[0]}"]))

    def model(self, side: str) -> tuple[Any, Any, int]:
        """(pinocchio model, a Data of this object's own, end-effector frame id)."""
        return self._models[side]

    def _q(self, i: int, sl: slice) -> np.ndarray:
        sim = self.sim
        return sim.q[i] if sim.k == 0 else sim.row[sl]  # before any step: the initial q

    def _stamp(self) -> tuple[int, int]:
        sim = self.sim
        return cdr.stamp_of(0.0 if sim.k == 0 else float(sim.row[0]))

    def joints(self) -> list[tuple[str, bytes]]:
        """Each side's joint states, and /clock."""
        sim = self.sim
        row = sim.row
        initial = sim.k == 0  # nothing stepped yet: the initial configuration
        stamp = self._stamp()
        js = self._js
        out = []
        for i, js_topic, _, sl_q, sl_dq, sl_tau, *_ in self._sides:
            if initial:
                out.append((js_topic, js[i].encode(stamp, sim.q[i], sim.dq[i], row[sl_tau])))
            else:
                out.append((js_topic, js[i].encode(stamp, row[sl_q], row[sl_dq], row[sl_tau])))
        if self.clock:
            out.append((CLOCK, self._clock.encode(stamp)))
        return out

    def signals(self) -> list[tuple[str, bytes]]:
        """Each side's constraint signals, and the delays."""
        sim = self.sim
        row = sim.row
        stamp = self._stamp()
        con = self._constraint.encode
        out = []
        for _, _, con_topic, _, _, _, sl_e, sl_ka, sl_kb, sl_xi, rec in self._sides:
            xi = row[sl_xi]
            tail = (math.sqrt(float(xi @ xi)), row[rec])
            out.append((con_topic, con(stamp, row[sl_e], row[sl_ka], row[sl_kb], xi, tail)))
        if self.clock:
            target = sim.channel.target
            delays = (row[self._tm], row[self._ts], *target)
            out.append((DELAYS, self._delays.encode(stamp, delays)))
        return out

    def state(self) -> list[tuple[str, bytes]]:
        """:meth:`joints` then :meth:`signals`."""
        return [*self.joints(), *self.signals()]

    def tf(self) -> list[tuple[str, bytes]]:
        """/tf (both arms' moving joints) and the F_h / F_e wrenches in the end effectors'
        frames."""
        sim = self.sim
        stamp = self._stamp()
        values: list[list[float]] = []
        out = []
        for i, side, sl in self._tf_sides:
            q = self._q(i, sl)
            values.extend(self.frames[side].moving(q))
            model, data, ee = self._models[side]
            pin.framesForwardKinematics(model, data, q)
            force = sim.fh_cart if i == 0 else sim.fe_cart
            wrench = (data.oMf[ee].rotation.T @ force, (0.0, 0.0, 0.0))
            out.append((WRENCH_OUT[side], self._wrench[side].encode(stamp, *wrench)))
        out.append((TF, self._tf.encode(stamp, *values)))
        return out

    def ports(self, wrench: bool = True) -> list[tuple[str, bytes]]:
        """A law with ports (else nothing): each side's payload sent and received and its
        sensed joint-space force (Float64MultiArray), and, with ``wrench``, its sensed
        end-effector force as a WrenchStamped in the end effector's frame, as :meth:`tf`'s
        F_h / F_e (torque 0)."""
        sim = self.sim
        row = sim.row
        stamp = self._stamp()
        out = []
        for i, side, run, sl_ee, sl_q in self._ports:
            out += [(topic, enc.encode(stamp, row[sl])) for topic, enc, sl in run]
            if wrench:
                model, data, ee = self._models[side]
                pin.framesForwardKinematics(model, data, self._q(i, sl_q))
                force = data.oMf[ee].rotation.T @ row[sl_ee]
                topic = PORT_WRENCH.format(side=side)
                out.append((topic, self._wrench[side].encode(stamp, force, (0.0, 0.0, 0.0))))
        return out

    def latched(self) -> list[tuple[str, bytes]]:
        """The robot descriptions (URDF text) and /tf_static."""
        out = []
        for side in self.sides:
            text = cdr.string(self.sim.scenario.urdf_path(side).read_text(encoding="utf-8"))
            out.append((ROBOT_DESCRIPTION.format(side=side), text))
            if side == "master":
                out.append((DESCRIPTION, text))
        out.append((TF_STATIC, self._tf_static.encode((0, 0), *self._static_values)))
        return out
