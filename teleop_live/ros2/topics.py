"""The lab's ROS 2 topic names (docs/ros2.md): the live node's and the rosbag2 recording's.

Relative names go under the node's namespace (``--ros-namespace``); ``/clock``, ``/tf`` and
``/tf_static`` are absolute, as ROS 2 tools expect them.
"""

from __future__ import annotations

JOINT_STATES = "teleop/{side}/joint_states"
CONSTRAINT = "teleop/{side}/constraint"
ROBOT_DESCRIPTION = "teleop/{side}/robot_description"
WRENCH_OUT = {"master": "teleop/master/f_h", "slave": "teleop/slave/f_e"}
DELAYS = "teleop/delays"
PORT_SENT = "teleop/{side}/port/sent"
PORT_RECEIVED = "teleop/{side}/port/received"
PORT_FORCE = "teleop/{side}/port/f"
PORT_WRENCH = "teleop/{side}/port/f_ee"
"""A law with ports, in a rosbag2 (docs/ros2.md): the payload sent and received, the force
sensed in joint space and at the end effector."""
CLOCK = "/clock"
TF, TF_STATIC = "/tf", "/tf_static"
DESCRIPTION = "robot_description"
IN_WRENCH = "teleop/cmd/human_wrench"
IN_EFFORT = "teleop/cmd/human_effort"
IN_DELAYS = "teleop/cmd/delays"
IN_PAUSE = "teleop/cmd/pause"


def constraint_labels(n: int) -> list[str]:
    """The order of a constraint message's values (also its dimension's label)."""
    return [
        *(f"e{j}" for j in range(n)), *(f"k_a{j}" for j in range(n)),
        *(f"k_b{j}" for j in range(n)), *(f"xi{j}" for j in range(n)),
        "xi_norm", "recovering",
    ]  # fmt: skip


DELAY_LABELS = ["T_m", "T_s", "T_m_set", "T_s_set"]
