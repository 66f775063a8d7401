"""A scenario to completion: the runner, the metrics, the run's figures, and
:mod:`.recordings` (npz, csv, MCAP, the live session's and the split deployment's)."""
