"""What a run is: the scenario schema and its presets, the recorded row's layout, the arms
(URDF tree, pinocchio model, plant) and the delayed channel."""
