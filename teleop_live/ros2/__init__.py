"""ROS 2 over Zenoh: the lab joins a ROS 2 graph that runs rmw_zenoh, with no bridge process.

rmw_zenoh (ROS 2 Jazzy and newer) puts ROS 2 traffic on Zenoh in the format its design
document describes (ros2/rmw_zenoh, ``docs/design.md``); this package writes that format
(:mod:`.format`: key expressions, liveliness tokens, QoS strings, the attachment), CDR
payloads (:mod:`.cdr`, checked against ``rosbags``), the link transforms for ``/tf``
(:mod:`.tf`), the live server's publications and subscriptions (:mod:`.bridge`) and rosbag2
recordings (:mod:`.bag`). docs/ros2.md is the user's guide.
"""
