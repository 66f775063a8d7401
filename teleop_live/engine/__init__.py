"""The step and the state it owns: :mod:`.simulation` (the loop's state, its packing, its
stepping) and :mod:`.kernel` (the compiled step, its slots and its compile)."""
