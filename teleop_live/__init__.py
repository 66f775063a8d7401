"""teleop-live: a live lab for delayed bilateral teleoperation."""

__version__ = "0.1.0"
