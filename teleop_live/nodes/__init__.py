"""The split deployment: one arm per process (:mod:`.node`: the live loop with a node's role),
its link (:mod:`.link`: the loop's transport), its settings (:mod:`.config`) and the processes
of ``serve --split`` (:mod:`.launch`)."""
