"""The compiled step: :mod:`.step` (numba) around the pinocchio calls, :mod:`.layout` (where it
finds the state, the scratch and the packed parameters). The numpy reference path it mirrors
is :class:`teleop_live.sim.Simulation` with ``backend="numpy"``."""
