"""Typed errors. Every error a user can cause derives from :class:`TeleopError`.

The CLI catches :class:`TeleopError`, prints its message on one line and exits with status 2.
"""


class TeleopError(Exception):
    """Base class of every error caused by user input (scenario, URDF, command)."""


class ConfigError(TeleopError, ValueError):
    """A scenario or gain value is missing, unknown, of the wrong type or out of range."""


class RobotModelError(TeleopError):
    """A URDF cannot be found, parsed, or has joints this project does not simulate."""
