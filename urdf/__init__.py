"""The robot descriptions shipped with teleop-live, installed as ``teleop_live.urdf``.

Only data lives here; this file lets every kind of install (wheel or editable) map the folder
into the package, where :mod:`teleop_live.core.resources` reads it through importlib.resources.
"""
