"""Wall time of ``Scenario.paper().run()`` next to a plain Python + Pinocchio RK4 loop.

    python python/bench/python_pinocchio_rk4.py [--repeat 5]

The loop integrates the paper arm for 20 s at 5 ms (4000 RK4 steps, 16 000 evaluations) with a
trivial sampled controller (gravity compensation τ = g(q), held over each step), in two
variants:

- ``braced``: the elbow held on the plane z = 0 (frictionless) through
  ``pin.forwardDynamics(model, data, q, v, tau, J, gamma)`` with J the elbow's z row and γ its
  drift, as tests/oracle/pinocchio_constrained.py does;
- ``free``: the free arm through ``pin.aba``.

bracing runs the same braced arm with the same controller (torque actuation, K = 0) for
comparison (the final states agree to round-off, printed), and the full paper scenario (the
bracing controller, current actuation, friction). Prints the minimum and median over
``--repeat`` runs. Not a test: timings depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]
DT, DURATION, DAMPING = 0.005, 20.0, 2.9
Vec = npt.NDArray[np.float64]


def pinocchio_model() -> tuple[Any, int]:
    path = ROOT / "tests" / "oracle" / "pinocchio_dynamics.py"
    spec = importlib.util.spec_from_file_location("pinocchio_dynamics", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    model, frames = module.build(ROOT / "models" / "paper_arm.toml")
    return model, frames["elbow"]


def rk4_loop(model: Any, fid: int, braced: bool) -> Vec:
    """20 s of RK4 in plain Python; returns the final (q, q̇)."""
    data = model.createData()
    world = pin.LOCAL_WORLD_ALIGNED
    zero = np.zeros(model.nv)

    def accel(q: Vec, v: Vec, tau: Vec) -> Vec:
        tau = tau - DAMPING * v
        if not braced:
            return np.asarray(pin.aba(model, data, q, v, tau))
        pin.computeJointJacobians(model, data, q)
        jac = pin.getFrameJacobian(model, data, fid, world)[2:3, :]
        pin.forwardKinematics(model, data, q, v, zero)
        gamma = np.array([pin.getFrameClassicalAcceleration(model, data, fid, world).linear[2]])
        return np.asarray(pin.forwardDynamics(model, data, q, v, tau, jac, gamma))

    q = bracing.PAPER_INITIAL_Q.copy()
    v = np.zeros(model.nv)
    h = DT
    for _ in range(round(DURATION / DT)):
        tau = pin.computeGeneralizedGravity(model, data, q).copy()  # the sampled controller
        a1 = accel(q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
        a2 = accel(q2, v2, tau)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
        a3 = accel(q3, v3, tau)
        q4, v4 = q + h * v3, v + h * a3
        a4 = accel(q4, v4, tau)
        q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return np.concatenate([q, v])


def bracing_gravity_scenario() -> bracing.Scenario:
    sc = bracing.Scenario.paper()
    sc.name = "gravity compensation, braced"
    sc.actuation = "torque"
    sc.contacts[0].friction = 0.0
    sc.simulation.on_pull = "continue"  # a bilateral contact, as pin.forwardDynamics
    sc.controller = bracing.GravityCompensation()
    return sc


def timed(f: Callable[[], object], repeat: int) -> tuple[float, float, object]:
    times, out = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    model, fid = pinocchio_model()
    rows = []
    for braced in (True, False):

        def loop(b: bool = braced) -> Vec:
            return rk4_loop(model, fid, b)

        lo, med, x = timed(loop, args.repeat)
        label = "Python + Pinocchio RK4, " + (
            "braced (forwardDynamics)" if braced else "free (aba)"
        )
        rows.append((label, lo, med))
        if braced:
            pin_final = np.asarray(x)
    sc = bracing_gravity_scenario()
    lo, med, r = timed(sc.run, args.repeat)
    rows.append(("bracing Scenario.run, same braced arm and controller", lo, med))
    assert isinstance(r, bracing.Result)
    ours = np.concatenate([r.q[-1], r.qd[-1]])
    paper = bracing.Scenario.paper()
    lo, med, _ = timed(paper.run, args.repeat)
    rows.append(("bracing Scenario.paper().run() (bracing controller)", lo, med))
    print(f"20 s at 5 ms (4000 RK4 steps), min / median of {args.repeat}:")
    for label, lo, med in rows:
        print(f"  {label:<58} {lo * 1e3:8.1f} ms  {med * 1e3:8.1f} ms")
    base = rows[0][1]
    print(f"  speed-up of bracing over the braced Python loop: {base / rows[2][1]:.0f}x")
    diff = np.max(np.abs(ours - pin_final))
    print(f"  final state, bracing vs Pinocchio loop: max |Δ| = {diff:.2e}")


if __name__ == "__main__":
    main()
