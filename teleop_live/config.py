"""TO BE REMOVED when issue 18 merges: merged into :mod:`teleop_live.params`; the lead's
files (controllers/__init__.py, sim.py) still import these names from here."""

from teleop_live.params import build, to_dict  # noqa: F401
