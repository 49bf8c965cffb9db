"""Cost per call of a standalone controller from Python.

    python benches/controller_call.py [--number 20000]

Times ``StandaloneController.command(t, q, qd)`` for each form of the paper's bracing
controller (current actuation), with ``timeit`` over the recorded states of a short paper run
(so each call sees a new state, in time order), and, for comparison, ``BracedSystem.control``,
which builds the controller afresh at every call. Prints the best of 5 repeats in µs per call.
Not a test and not run by CI: timings depend on the machine and its load; needs the package
installed.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

import bracing


def measure(form: str, number: int) -> tuple[float, float]:
    """(standalone, built per call) in s per call for the paper controller in ``form``."""
    sc = bracing.Scenario.paper()
    assert isinstance(sc.controller, bracing.BracingSpec)
    sc.controller.form = form  # type: ignore[assignment]
    sc.simulation.duration = 1.0
    r = sc.run()
    ts, qs, qds = list(r.t), list(r.q), list(r.qd)
    n = len(ts)
    ctrl = sc.standalone_controller()
    k = 0

    def call() -> None:
        nonlocal k
        ctrl.command(ts[k], qs[k], qds[k])
        k = (k + 1) % n

    standalone = min(timeit.repeat(call, number=number, repeat=5)) / number
    system, spec = sc.braced_system(), sc.controller
    q0, qd0 = np.asarray(qs[0]), np.asarray(qds[0])
    fresh = min(timeit.repeat(lambda: system.control(spec, 0.0, q0, qd0), number=2000, repeat=5))
    return standalone, fresh / 2000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--number", type=int, default=20000, help="calls per repeat")
    args = parser.parse_args()
    for form in ("paper", "priority", "inverse_dynamics"):
        standalone, fresh = measure(form, args.number)
        print(
            f"{form:>16}: StandaloneController.command {standalone * 1e6:6.2f} µs/call; "
            f"BracedSystem.control (built per call) {fresh * 1e6:6.2f} µs/call"
        )


if __name__ == "__main__":
    main()
