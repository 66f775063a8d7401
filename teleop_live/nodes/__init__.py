"""The split deployment: one arm per process (:mod:`.node`), its settings (:mod:`.config`) and
the processes of ``serve --split`` (:mod:`.launch`)."""
