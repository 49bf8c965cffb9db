"""The paper arm in MuJoCo next to bracing, per RK4 step, measured in the same run.

    python benches/mujoco/run.py [--repeat 7] [--write-mjcf benches/mujoco/paper_arm.xml]

The MJCF is generated here from models/paper_arm.toml and scenarios/paper.toml, never written
by hand: nested bodies with hinge joints, each link's mass, COM and inertia, the motors'
reflected inertia I_m k² as ``armature`` and the dynamics' total viscous friction D + D_m as
``damping`` (both read from ``BracedSystem``), one unit-gear motor per joint, the elbow as a
sphere of radius r = 1 cm centred on the elbow point, the table plane at z = offset - r (so the
elbow point itself stays on z = offset, as in bracing), ``integrator="RK4"`` and ``timestep`` =
the scenario's dt. Its sanity check: MuJoCo's mass matrix (``mj_fullM``, armature included) and
gravity torques (``qfrc_bias`` at q̇ = 0) against ``Model.mass_matrix(q, armature=True)`` and
``Model.gravity_torques`` at random q.

Then, for the 20-s run (duration / dt steps), the median over ``--repeat`` of the cost per step:

- MuJoCo, ``mujoco.rollout`` (the C loop) with the constant control g(q0) + J_e(q0)ᵀ (0, 0, -30 N)
  (gravity compensation pressing the elbow onto the table, so the contact is active);
- MuJoCo, ``mj_step`` from a Python loop with a Python PD + gravity + press controller
  (``ctrl = qfrc_bias + Kp (q0 - q) - Kd q̇ + J_eᵀ (0, 0, -30 N)``, J_e from ``mj_jac`` each
  step), what a MuJoCo user writes;
- MuJoCo, the same Python loop with a task-space controller shaped like a bracing controller
  (M, the hand's and elbow's Jacobians and two solves per step; see ``mujoco_task_space_loop``);
- bracing, ``Scenario.paper().run()`` (the bracing controller, ``Result.wall_time`` / steps);
- bracing with the built-in gravity compensation (the contact holds the elbow on the table);
- bracing with the same PD + gravity + press controller written in Python (``bracing.Controller``).

MuJoCo's contact is soft (a penalty-like constraint solved each step) while bracing solves the
augmented M* system exactly; the comparison is the cost per step of the same arm, integrator
and step. Not a test and not run by CI (mujoco is not in python/requirements-test.txt):
``pip install mujoco`` first. Timings depend on the machine and its load; the script prints
the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import time
from collections.abc import Callable
from typing import Any

import mujoco  # type: ignore[import-untyped]
import mujoco.rollout  # type: ignore[import-untyped]
import numpy as np
import numpy.typing as npt

import bracing

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper.toml"
ELBOW_RADIUS = 0.01  # m: the sphere's centre sits at the elbow point, so the plane is at -r
KP, KD = 100.0, 10.0  # the Python PD controller's gains (N·m/rad, N·m·s/rad)
PRESS = 30.0  # N: every control also pushes the elbow onto the table (the paper's f_nd)

Array = npt.NDArray[np.float64]


def _vec(v: Any) -> str:
    return " ".join(repr(float(x)) for x in v)


def mjcf(scenario: bracing.Scenario) -> str:
    """The scenario's arm as MJCF: bodies from its model's spec, motors from BracedSystem."""
    spec = json.loads(scenario.load_model().to_json())
    system = scenario.braced_system()
    armature, damping = system.motor_armature, system.total_damping
    points = {p["name"]: p for p in spec["points"]}
    (contact,) = scenario.contacts
    elbow = points[contact.point]
    surface = contact.surface
    if not isinstance(surface, bracing.Plane):
        raise SystemExit("this generator places the table as a plane")
    normal = np.asarray(surface.normal, dtype=float)
    if not np.allclose(normal, [0.0, 0.0, 1.0]):
        raise SystemExit("this generator places the table as the plane z = offset")

    bodies, close = [], []
    for i, link in enumerate(spec["links"]):
        joint, inertial = link["joint"], link["inertial"]
        if joint["type"] != "revolute" or any(joint["origin"]["rpy"]):
            raise SystemExit(f"joint {i}: only revolute joints without rotation are generated")
        inertia, tip = inertial["inertia"], 2 * np.asarray(inertial["com"])  # tip: visual only
        diag = [inertia["ixx"], inertia["iyy"], inertia["izz"]]
        if any(inertia.get(k, 0.0) for k in ("ixy", "ixz", "iyz")):
            raise SystemExit(f"link {i}: products of inertia are not generated")
        # MuJoCo rejects a zero principal inertia; the rod's axial one never enters (planar arm).
        diag = [max(d, 1e-9) for d in diag]
        indent = "  " * (i + 2)
        bodies.append(
            f'{indent}<body name="{link["name"]}" pos="{_vec(joint["origin"]["xyz"])}">\n'
            f'{indent}  <joint name="j{i + 1}" type="hinge" axis="{_vec(joint["axis"])}" '
            f'armature="{float(armature[i])!r}" damping="{float(damping[i])!r}"/>\n'
            f'{indent}  <inertial pos="{_vec(inertial["com"])}" mass="{inertial["mass"]!r}" '
            f'diaginertia="{_vec(diag)}"/>\n'
            f'{indent}  <geom type="capsule" fromto="0 0 0 {_vec(tip)}" '
            f'size="0.01" contype="0" conaffinity="0" mass="0"/>'
        )
        for point in spec["points"]:
            if point["link"] == link["name"]:
                bodies.append(
                    f'{indent}  <site name="{point["name"]}" pos="{_vec(point["position"])}"/>'
                )
        if link["name"] == elbow["link"]:
            bodies.append(
                f'{indent}  <geom name="elbow" type="sphere" pos="{_vec(elbow["position"])}" '
                f'size="{ELBOW_RADIUS!r}" mass="0" friction="{contact.friction!r} 0.005 0.0001"/>'
            )
        close.append(f"{indent}</body>")
    motors = "\n".join(f'    <motor joint="j{i + 1}" gear="1"/>' for i in range(len(spec["links"])))
    return f"""<mujoco model="{spec["name"]}">
  <!-- generated by benches/mujoco/run.py from scenarios/paper.toml and its model -->
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{scenario.simulation.dt!r}" integrator="RK4" gravity="{_vec(spec["gravity"])}"/>
  <worldbody>
    <geom name="table" type="plane" size="2 2 0.1" pos="0 0 {surface.offset - ELBOW_RADIUS!r}"/>
{chr(10).join(bodies)}
{chr(10).join(reversed(close))}
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def sanity(mj: mujoco.MjModel, model: bracing.Model, samples: int = 20) -> tuple[float, float]:
    """Max |M_mujoco - (M + J_m)| and max |g_mujoco - g| over random q."""
    data = mujoco.MjData(mj)
    rng = np.random.default_rng(12)
    full = np.zeros((mj.nv, mj.nv))
    dm = dg = 0.0
    for _ in range(samples):
        q = rng.uniform(-np.pi, np.pi, mj.nq)
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj, data)
        mujoco.mj_fullM(mj, data, full)
        dm = max(dm, float(np.abs(full - model.mass_matrix(q, armature=True)).max()))
        dg = max(dg, float(np.abs(data.qfrc_bias - model.gravity_torques(q)).max()))
    return dm, dg


def median_time(run: Callable[[], float], repeat: int) -> float:
    return statistics.median(run() for _ in range(repeat))


def press(mj: mujoco.MjModel, data: mujoco.MjData) -> Array:
    """Joint torques J_elbowᵀ (0, 0, -PRESS) at the current state (mj_forward done)."""
    jacp = np.zeros((3, mj.nv))
    body = mj.geom_bodyid[mj.geom("elbow").id]
    mujoco.mj_jac(mj, data, jacp, None, data.geom_xpos[mj.geom("elbow").id], body)
    return np.asarray(-PRESS * jacp[2])


def mujoco_rollout(
    mj: mujoco.MjModel, q0: Array, steps: int, contacts: list[int]
) -> Callable[[], float]:
    data = mujoco.MjData(mj)
    data.qpos[:] = q0
    mujoco.mj_forward(mj, data)
    control = np.tile(data.qfrc_bias + press(mj, data), (1, steps, 1))  # held
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    initial = np.zeros((1, mujoco.mj_stateSize(mj, spec)))
    mujoco.mj_getState(mj, data, initial[0], spec)
    state = np.zeros((1, steps, initial.shape[1]))

    def run() -> float:
        t0 = time.perf_counter()
        mujoco.rollout.rollout(mj, data, initial, control, nstep=steps, state=state)
        elapsed = time.perf_counter() - t0
        contacts.append(data.ncon)  # data holds the last step
        return elapsed / steps

    return run


def mujoco_python_loop(
    mj: mujoco.MjModel, q0: Array, steps: int, contacts: list[int]
) -> Callable[[], float]:
    data = mujoco.MjData(mj)

    def run() -> float:
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = q0
        mujoco.mj_forward(mj, data)
        ncon = 0
        t0 = time.perf_counter()
        for _ in range(steps):
            # qfrc_bias is c(q, q̇) + g(q) at the state mj_step last started from.
            tau = data.qfrc_bias + KP * (q0 - data.qpos) - KD * data.qvel
            data.ctrl[:] = tau + press(mj, data)
            mujoco.mj_step(mj, data)
            ncon += data.ncon
        elapsed = time.perf_counter() - t0
        contacts.append(ncon)
        return elapsed / steps

    return run


def mujoco_task_space_loop(mj: mujoco.MjModel, q0: Array, steps: int) -> Callable[[], float]:
    """The shape of a bracing controller in Python on MuJoCo: per step M (mj_fullM), the hand's
    and the elbow's Jacobians (mj_jacSite) and the operational-space law
    τ = J_hᵀ Λ (Kp e - Kd ẋ) + c + g + J_eᵀ (0, 0, -PRESS), Λ = (J_h M⁻¹ J_hᵀ)⁻¹, the hand's
    (y, z) held at its start (the paper's task-1 gains)."""
    data = mujoco.MjData(mj)
    hand, elbow = mj.site("hand").id, mj.site("elbow").id
    mass = np.zeros((mj.nv, mj.nv))
    jac_h, jac_e = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    kp, kd = 300.0, 50.0

    def run() -> float:
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = q0
        mujoco.mj_forward(mj, data)
        target = data.site_xpos[hand][1:].copy()
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_fullM(mj, data, mass)
            mujoco.mj_jacSite(mj, data, jac_h, None, hand)
            mujoco.mj_jacSite(mj, data, jac_e, None, elbow)
            j = jac_h[1:]
            minv_jt = np.linalg.solve(mass, j.T)
            force = np.linalg.solve(
                j @ minv_jt, kp * (target - data.site_xpos[hand][1:]) - kd * (j @ data.qvel)
            )
            data.ctrl[:] = j.T @ force + data.qfrc_bias - PRESS * jac_e[2]
            mujoco.mj_step(mj, data)
        return (time.perf_counter() - t0) / steps

    return run


class PDGravity:
    """bracing.Controller: the same PD + gravity + press law, as motor currents i = τ / K_m."""

    def __init__(self, q0: Array, torque_constants: Array) -> None:
        self.q0 = q0
        self.inv_km = 1.0 / torque_constants

    def control(self, t: float, state: bracing.ControlState) -> Array:
        q, qd = state.q, state.qd
        tau = state.nonlinear_effects + KP * (self.q0 - q) - KD * qd
        tau -= PRESS * state.point_jacobians["elbow"][2]
        return np.asarray(tau * self.inv_km)


def ours(scenario: bracing.Scenario) -> Callable[[], float]:
    def run() -> float:
        result = scenario.run()
        steps = len(result) - 1
        if steps < round(scenario.simulation.duration / scenario.simulation.dt):
            raise SystemExit(f"{scenario.name}: the run stopped early after {steps} steps")
        return result.wall_time / steps

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per row (median)")
    parser.add_argument("--write-mjcf", type=pathlib.Path, help="also save the generated MJCF")
    args = parser.parse_args()

    scenario = bracing.Scenario.from_file(SCENARIO)
    xml = mjcf(scenario)
    if args.write_mjcf:
        args.write_mjcf.write_text(xml)
    mj = mujoco.MjModel.from_xml_string(xml)
    model = scenario.load_model()
    dm, dg = sanity(mj, model)
    print(
        f"MJCF check over 20 random q: max |M_mj - (M + J_m)| = {dm:.2e}, max |g_mj - g| = {dg:.2e}"
    )
    if dm > 1e-10 or dg > 1e-10:
        raise SystemExit("the generated MJCF does not match the model")

    q0 = np.asarray(scenario.initial.q, dtype=float)
    steps = round(scenario.simulation.duration / scenario.simulation.dt)
    gravity = scenario.copy()
    gravity.controller = bracing.GravityCompensation()
    gravity.simulation.on_pull = "continue"
    python_pd = scenario.copy()
    python_pd.controller = PDGravity(q0, scenario.braced_system().motor_torque_constants)
    python_pd.simulation.on_pull = "continue"

    contacts: list[int] = []
    end_contacts: list[int] = []
    rows = [
        ("MuJoCo mujoco.rollout, constant control", mujoco_rollout(mj, q0, steps, end_contacts)),
        (
            "MuJoCo Python loop, Python PD + gravity + press",
            mujoco_python_loop(mj, q0, steps, contacts),
        ),
        ("MuJoCo Python loop, Python task-space ctrl", mujoco_task_space_loop(mj, q0, steps)),
        ("bracing Scenario.paper().run() (bracing ctrl)", ours(scenario)),
        ("bracing run(), built-in gravity compensation", ours(gravity)),
        ("bracing run(), Python PD + gravity + press", ours(python_pd)),
    ]
    load = os.getloadavg()
    print(
        f"mujoco {mujoco.__version__}, {steps} RK4 steps of {scenario.simulation.dt * 1e3:g} ms, "
        f"median of {args.repeat}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    times = {name: median_time(run, args.repeat) for name, run in rows}
    print(
        f"MuJoCo contacts: Python loop {contacts[-1] / steps:.2f} per step on average, "
        f"rollout {end_contacts[-1]} at its last step"
    )
    ref = times[rows[3][0]]
    print(f"{'':47s} {'µs/step':>9s} {'20-s run':>10s} {'/ ours':>8s}")
    for name, per_step in times.items():
        print(
            f"{name:47s} {per_step * 1e6:9.2f} {per_step * steps * 1e3:8.2f} ms "
            f"{per_step / ref:7.1f}×"
        )


if __name__ == "__main__":
    main()
