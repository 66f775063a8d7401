"""``python -m teleop_live.engine.kernel SPEC``: compile the step of law SPEC into numba's disk
cache.

The process :class:`teleop_live.engine.kernel.warm.Compiler` starts on a cold cache; also a way to
warm the cache by hand after an install (``python -m teleop_live.engine.kernel proposed``).
"""

from __future__ import annotations

import os
import sys


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m teleop_live.engine.kernel SPEC", file=sys.stderr)
        return 2
    from teleop_live.engine.kernel.warm import MODE_ENV

    os.environ[MODE_ENV] = "wait"
    from teleop_live.engine.simulation import Simulation
    from teleop_live.spec.scenario import load_scenario

    Simulation(load_scenario("paper_sim").with_controller(args[0])).prepare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
