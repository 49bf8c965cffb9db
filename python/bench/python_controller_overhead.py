"""Per-call overhead of a controller written in Python.

    python python/bench/python_controller_overhead.py [--repeat 5]

Runs the paper arm braced on the table (torque actuation, 20 s at 5 ms, zero-order hold: one
controller call per step) with the built-in ``GravityCompensation`` and with Python
controllers of increasing work, and prints the extra wall time per call over the built-in one
(minimum over ``--repeat`` runs):

- ``constant``: returns a preallocated array (the bare cost of the callback: re-taking the
  GIL, building the state object, calling, converting the result);
- ``gravity``: returns ``state.gravity`` (one attribute read: the same controller as the
  built-in one);
- ``reads a, bT, points``: also reads the reaction coefficients and a point position.

Not a test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import numpy.typing as npt

import bracing

Vec = npt.NDArray[np.float64]


class Constant:
    def __init__(self) -> None:
        self.u = np.zeros(4)

    def control(self, t: float, state: bracing.ControlState) -> Vec:
        return self.u


class Gravity:
    def control(self, t: float, state: bracing.ControlState) -> Vec:
        return state.gravity


class Reads:
    def control(self, t: float, state: bracing.ControlState) -> Vec:
        a, bt = state.a, state.bT
        hand = state.points["hand"]
        u: Vec = state.gravity + 0.0 * (a[0] + bt[0, 0] + hand[0])
        return u


def scenario(controller: Any) -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.actuation = "torque"
    sc.simulation.on_pull = "continue"
    sc.controller = controller
    return sc


def best(sc: bracing.Scenario, repeat: int) -> float:
    return min(sc.run().wall_time for _ in range(repeat))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    calls = 4001  # one call per step, and the final sample
    builtin = best(scenario(bracing.GravityCompensation()), args.repeat)
    print(f"paper arm, 4000 steps, one controller call per step (min of {args.repeat}):")
    per_step = builtin / calls * 1e6
    print(f"  built-in GravityCompensation   {builtin * 1e3:7.1f} ms   {per_step:6.2f} µs/step")
    for label, ctrl in [
        ("constant", Constant()),
        ("gravity", Gravity()),
        ("reads a, bT, points", Reads()),
    ]:
        t = best(scenario(ctrl), args.repeat)
        extra = (t - builtin) / calls * 1e6
        print(
            f"  Python: {label:<22} {t * 1e3:7.1f} ms   {extra:6.2f} µs per call over the built-in"
        )
    # For scale: the cost of the Python method call alone.
    c = Constant()
    start = time.perf_counter()
    for _ in range(calls):
        c.control(0.0, None)  # type: ignore[arg-type]
    elapsed = time.perf_counter() - start
    print(f"  (the Python method call alone: {elapsed / calls * 1e6:.2f} µs)")


if __name__ == "__main__":
    main()
