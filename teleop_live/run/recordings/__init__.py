"""Recordings: :mod:`.npz` (npz and csv, and reading any of them back), :mod:`.mcap`
(streamed MCAP), :mod:`.session` (the live server's record button), :mod:`.split` (a split
deployment's two halves, and joining them). The rosbag2 writer needs the ROS 2 encoders and
lives with them, in :mod:`teleop_live.ros2.bag`."""
