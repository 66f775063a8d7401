"""``teleop-live bench encode``: what a state message costs in ``every_sample`` mode.

With ``{"type": "publish", "every_sample": true}`` the loop builds and encodes one state
message per step, so at 1 kHz the message's cost adds to the step's. This measures, in one
process and with the best of several repeats, the microseconds per step of: the simulation
step, building the message (:func:`~teleop_live.wire.messages.build_state`), and encoding it
with the standard library's ``json`` and with ``msgspec`` (what :func:`schema.encode` uses).
"""

from __future__ import annotations

import argparse
import json
import timeit
from typing import Any

import msgspec

from teleop_live.engine.simulation import Simulation
from teleop_live.spec.scenario import load_scenario
from teleop_live.wire import schema
from teleop_live.wire.messages import LoopStatus, build_state

SCENARIOS = ("sandbox", "paper_exp_600ms")


def _json_encode(msg: dict[str, Any]) -> bytes:
    """The encoder the server used before: the standard library's json."""
    body = {"v": schema.SCHEMA_VERSION, **msg}
    return json.dumps(body, allow_nan=False, separators=(",", ":")).encode()


def measure(scenario: str, number: int = 2000, repeats: int = 5) -> dict[str, float]:
    """Microseconds per call of step, build_state, json and msgspec encoding."""
    sim = Simulation(load_scenario(scenario))
    sim.run(200)
    status = LoopStatus()
    msg = build_state(sim, status)
    encoder = msgspec.json.Encoder()

    def best(fn: Any) -> float:
        return min(timeit.repeat(fn, number=number, repeat=repeats)) / number * 1e6

    out = {
        "step": best(sim.step),
        "build_state": best(lambda: build_state(sim, status)),
        "json": best(lambda: _json_encode(msg)),
        "msgspec": best(lambda: encoder.encode({"v": schema.SCHEMA_VERSION, **msg})),
        "schema.encode": best(lambda: schema.encode(msg)),
    }
    total_json = out["step"] + out["build_state"] + out["json"]
    out["json_share"] = out["json"] / total_json
    out["msgspec_share"] = out["schema.encode"] / (
        out["step"] + out["build_state"] + out["schema.encode"]
    )
    return out


def report(results: dict[str, dict[str, float]]) -> str:
    lines = [
        "state message per step in every_sample mode (us, best of repeats):",
        f"  {'scenario':<16} {'step':>8} {'build':>8} {'json':>8} {'msgspec':>8}"
        f" {'json share':>11} {'msgspec share':>14}",
    ]
    for name, r in results.items():
        lines.append(
            f"  {name:<16} {r['step']:8.1f} {r['build_state']:8.1f} {r['json']:8.1f} "
            f"{r['schema.encode']:8.1f} {r['json_share']:11.1%} {r['msgspec_share']:14.1%}"
        )
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    results = {name: measure(name, number=args.steps) for name in SCENARIOS}
    print(json.dumps(results, indent=2) if args.json else report(results))
    return 0
