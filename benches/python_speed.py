"""Python at Rust speed? ``Scenario.run()`` against the core's own run time, and
``Model.rnea`` against ``pinocchio.rnea``, measured in the same process.

    python benches/python_speed.py [--repeat 21]

For each controller form (current actuation, the 20-s paper run) it prints the median over
``--repeat`` runs of: the whole ``Scenario.run()`` as Python sees it, ``Result.wall_time`` (the
core's stepping loop alone, timed in Rust), their ratio, and the cost of the first read of the
recorded series as numpy arrays (``result.q``, ``result.f_n``). Then ``Model.rnea`` and
``pinocchio.rnea`` per call on the paper arm (Pinocchio's model built from
models/paper_arm.toml by tests/oracle/pinocchio_dynamics.py) and their ratio. Not a test and
not run by CI: timings depend on the machine and its load; needs the package installed and
``pin`` (python/requirements-test.txt).
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import statistics
import time
import timeit
from typing import Any

import numpy as np

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[1]


def pinocchio_model() -> Any:
    path = ROOT / "tests" / "oracle" / "pinocchio_dynamics.py"
    spec = importlib.util.spec_from_file_location("pinocchio_dynamics", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build(ROOT / "models" / "paper_arm.toml")[0]


def runs(form: str, repeat: int) -> None:
    sc = bracing.Scenario.paper()
    sc.controller.form = form
    total, core, numpy_read = [], [], []
    result: bracing.Result | None = None
    arrays: object = None
    for _ in range(repeat):
        # The previous run's result (and its arrays) is freed before the clock starts: freeing
        # a recording is not part of the next run.
        result = arrays = None
        t0 = time.perf_counter()
        result = sc.run()
        t1 = time.perf_counter()
        arrays = (result.q, result.f_n)
        t2 = time.perf_counter()
        assert arrays is not None
        total.append(t1 - t0)
        core.append(result.wall_time)
        numpy_read.append(t2 - t1)
    med = statistics.median
    ratio = med(t / c for t, c in zip(total, core, strict=True))
    print(
        f"{form:17s} Scenario.run() {med(total) * 1e3:7.2f} ms   core loop "
        f"{med(core) * 1e3:7.2f} ms   ratio {ratio:5.3f}   first numpy read "
        f"{med(numpy_read) * 1e6:6.1f} µs"
    )


def rnea(repeat: int, number: int = 20000) -> None:
    import pinocchio as pin

    model = bracing.Model.paper_arm()
    pmodel = pinocchio_model()
    pdata = pmodel.createData()
    q, qd, qdd = (np.random.default_rng(k).uniform(-1.0, 1.0, 4) for k in range(3))
    assert np.allclose(model.rnea(q, qd, qdd), pin.rnea(pmodel, pdata, q, qd, qdd), atol=1e-12)

    def per_call(stmt: Any) -> float:
        return min(timeit.repeat(stmt, repeat=repeat, number=number)) / number * 1e9

    ours = per_call(lambda: model.rnea(q, qd, qdd))
    theirs = per_call(lambda: pin.rnea(pmodel, pdata, q, qd, qdd))
    print(
        f"rnea from Python: bracing {ours:.0f} ns, pinocchio {theirs:.0f} ns per call "
        f"(min of {repeat} × {number}); ratio {ours / theirs:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21)
    args = parser.parse_args()
    for form in ["paper", "priority", "inverse_dynamics"]:
        runs(form, args.repeat)
    rnea(args.repeat)


if __name__ == "__main__":
    main()
