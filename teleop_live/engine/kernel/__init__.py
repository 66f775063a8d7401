"""The compiled step: :mod:`.step` (numba) around the pinocchio calls, :mod:`.layout` (where it
finds the state, the scratch and the packed parameters), :mod:`.compose` (one step per law),
:mod:`.interpret` and :mod:`.warm` (the first run after an install). The independent numpy
reference it is held to is tests/oracle/."""
