"""Per-call time of ``Model.rnea`` next to ``pinocchio.rnea`` on the paper arm (same process).

    python python/bench/rnea_vs_pinocchio.py [--repeat 31] [--number 20000]

Prints the median and the minimum over ``repeat`` timeit runs of ``number`` calls each, in ns
per call, for bracing and Pinocchio (the Pinocchio model is built from models/paper_arm.toml by
tests/oracle/pinocchio_dynamics.py's ``build``), plus a few other calls for reference. Not a
test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import statistics
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]


def pinocchio_build() -> Callable[[pathlib.Path], tuple[Any, dict[str, int]]]:
    path = ROOT / "tests" / "oracle" / "pinocchio_dynamics.py"
    spec = importlib.util.spec_from_file_location("pinocchio_dynamics", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    build: Callable[[pathlib.Path], tuple[Any, dict[str, int]]] = module.build
    return build


def per_call_ns(stmt: Callable[[], object], repeat: int, number: int) -> tuple[float, float]:
    """(median, min) over `repeat` runs of `number` calls, ns per call."""
    runs = [t / number * 1e9 for t in timeit.repeat(stmt, repeat=repeat, number=number)]
    return statistics.median(runs), min(runs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=31)
    parser.add_argument("--number", type=int, default=20000)
    args = parser.parse_args()

    model = bracing.Model.paper_arm()
    pmodel, _ = pinocchio_build()(ROOT / "models" / "paper_arm.toml")
    pdata = pmodel.createData()
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, 4) for _ in range(3))
    assert np.allclose(model.rnea(q, qd, qdd), pin.rnea(pmodel, pdata, q, qd, qdd), atol=1e-12)

    rows = [
        ("pinocchio.rnea(model, data, q, v, a)", lambda: pin.rnea(pmodel, pdata, q, qd, qdd)),
        ("bracing  model.rnea(q, qd, qdd)", lambda: model.rnea(q, qd, qdd)),
        ("pinocchio.crba(model, data, q)", lambda: pin.crba(pmodel, pdata, q)),
        ("bracing  model.mass_matrix(q)", lambda: model.mass_matrix(q)),
        ("bracing  model.point_jacobian(q, 'hand')", lambda: model.point_jacobian(q, "hand")),
        ("bracing  model.bias(q, qd)", lambda: model.bias(q, qd)),
        ("bracing  model.point_position(q, 'hand')", lambda: model.point_position(q, "hand")),
        (
            "bracing  model.rnea(list, list, list)",
            lambda: model.rnea([0.1] * 4, [0.2] * 4, [0.3] * 4),
        ),
        ("numpy    np.empty(4)  (allocation floor)", lambda: np.empty(4)),
    ]
    print(f"{'ns per call':45s} {'median':>8s} {'min':>8s}")
    for label, stmt in rows:
        median, best = per_call_ns(stmt, args.repeat, args.number)
        print(f"{label:45s} {median:8.0f} {best:8.0f}")


if __name__ == "__main__":
    main()
