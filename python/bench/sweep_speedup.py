"""Speed-up of ``bracing.sweep`` with more worker threads.

    python python/bench/sweep_speedup.py [--runs 16] [--repeat 3]

Runs ``--runs`` variants of the paper scenario (20 s each; the hand gain varies) one by one
with ``Scenario.run`` and with ``bracing.sweep`` on 1, 2 and all worker threads, checks that the
results are identical, and prints wall times and speed-ups (minimum over ``--repeat``). Not a
test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np

import bracing


def scenarios(n: int) -> list[bracing.Scenario]:
    out = []
    for k in range(n):
        sc = bracing.Scenario.paper()
        sc.name = f"kp {100 + 25 * k}"
        assert isinstance(sc.controller, bracing.BracingSpec)
        sc.controller.tasks[0].kp = 100.0 + 25.0 * k
        out.append(sc)
    return out


def best(
    f: Callable[[], list[bracing.Result | bracing.BracingError]], repeat: int
) -> tuple[float, list[bracing.Result | bracing.BracingError]]:
    times, out = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    scs = scenarios(args.runs)
    t_loop, reference = best(
        lambda: list[bracing.Result | bracing.BracingError](sc.run() for sc in scs), args.repeat
    )
    print(
        f"{args.runs} paper scenarios (20 s each) on {os.cpu_count()} cores, min of {args.repeat}:"
    )
    print(f"  Scenario.run one by one     {t_loop * 1e3:8.1f} ms")
    base = None
    for workers in (1, 2, None):

        def run(w: int | None = workers) -> list[bracing.Result | bracing.BracingError]:
            return bracing.sweep(scs, workers=w)

        t, results = best(run, args.repeat)
        for a, b in zip(results, reference, strict=True):
            assert isinstance(a, bracing.Result) and isinstance(b, bracing.Result)
            assert np.array_equal(a.q, b.q)
        base = base or t
        label = f"sweep(workers={workers})"
        print(f"  {label:<27} {t * 1e3:8.1f} ms   speed-up {base / t:4.2f}x over 1 worker")


if __name__ == "__main__":
    main()
