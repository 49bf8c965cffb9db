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
``Model.gravity_torques`` at random q. The scenario's bracing controller is also written here
in Python/numpy on MuJoCo's quantities (``PythonBracing``, the paper and priority forms); its
check: at 20 random (t, q, q̇) its torque equals the core's (``BracedSystem.control``, τ = K_m i
in current mode) to 1e-9 relative, on bracing's own M̃, n, J, J̇q̇ and on MuJoCo's, and
``mj_jacDot`` equals central differences of ``mj_jacSite``; the script refuses to time it
otherwise.

Then, for the 20-s run (duration / dt steps), the median over ``--repeat`` rounds (each row
once per round) of the cost per step, in wall-clock time and in the process's CPU time:

- MuJoCo, ``mujoco.rollout`` (the C loop) with the constant control g(q0) + J_e(q0)ᵀ (0, 0, -30 N)
  (gravity compensation pressing the elbow onto the table, so the contact is active);
- MuJoCo, ``mj_step`` from a Python loop with a Python PD + gravity + press controller
  (``ctrl = qfrc_bias + Kp (q0 - q) - Kd q̇ + J_eᵀ (0, 0, -30 N)``, J_e from ``mj_jac`` each
  step), what a MuJoCo user writes;
- MuJoCo, the same Python loop with a task-space controller shaped like a bracing controller
  (M, the hand's and elbow's Jacobians and two solves per step; see ``mujoco_task_space_loop``);
- MuJoCo, a Python loop with the bracing controller itself in Python (``PythonBracing``: the
  reaction coefficients, the force part, the tasks in the null space; see
  ``mujoco_bracing_loop``), paper and priority forms: what a MuJoCo user writes to get bracing;
- bracing, ``Scenario.paper().run()`` (the bracing controller, ``Result.wall_time`` / steps),
  and the same with the priority form;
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
import functools
import json
import math
import os
import pathlib
import statistics
import time
from collections.abc import Callable
from typing import Any, Literal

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
Form = Literal["paper", "priority"]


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


Timing = tuple[float, float]
"""Seconds per step: wall clock, and the process's CPU time (what a loaded machine's waits for
the CPU do not count in)."""


def clocks() -> Timing:
    return time.perf_counter(), time.process_time()


def per_step(start: Timing, steps: int) -> Timing:
    wall, cpu = clocks()
    return (wall - start[0]) / steps, (cpu - start[1]) / steps


def median_times(rows: list[tuple[str, Callable[[], Timing]]], repeat: int) -> dict[str, Timing]:
    """Each row's medians over ``repeat`` runs after a warm-up round, the rows taken in turn (one
    run of each per round) so that a change of the machine's load hits every row."""
    for _, run in rows:
        run()  # a warm-up round, not counted
    samples: dict[str, list[Timing]] = {name: [] for name, _ in rows}
    for _ in range(repeat):
        for name, run in rows:
            samples[name].append(run())
    return {
        name: (statistics.median(t[0] for t in ts), statistics.median(t[1] for t in ts))
        for name, ts in samples.items()
    }


def press(mj: mujoco.MjModel, data: mujoco.MjData) -> Array:
    """Joint torques J_elbowᵀ (0, 0, -PRESS) at the current state (mj_forward done)."""
    jacp = np.zeros((3, mj.nv))
    body = mj.geom_bodyid[mj.geom("elbow").id]
    mujoco.mj_jac(mj, data, jacp, None, data.geom_xpos[mj.geom("elbow").id], body)
    return np.asarray(-PRESS * jacp[2])


def mujoco_rollout(
    mj: mujoco.MjModel, q0: Array, steps: int, contacts: list[int]
) -> Callable[[], Timing]:
    data = mujoco.MjData(mj)
    data.qpos[:] = q0
    mujoco.mj_forward(mj, data)
    control = np.tile(data.qfrc_bias + press(mj, data), (1, steps, 1))  # held
    spec = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    initial = np.zeros((1, mujoco.mj_stateSize(mj, spec)))
    mujoco.mj_getState(mj, data, initial[0], spec)
    state = np.zeros((1, steps, initial.shape[1]))

    def run() -> Timing:
        start = clocks()
        mujoco.rollout.rollout(mj, data, initial, control, nstep=steps, state=state)
        elapsed = per_step(start, steps)
        contacts.append(data.ncon)  # data holds the last step
        return elapsed

    return run


def mujoco_python_loop(
    mj: mujoco.MjModel, q0: Array, steps: int, contacts: list[int]
) -> Callable[[], Timing]:
    data = mujoco.MjData(mj)

    def run() -> Timing:
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = q0
        mujoco.mj_forward(mj, data)
        ncon = 0
        start = clocks()
        for _ in range(steps):
            # qfrc_bias is c(q, q̇) + g(q) at the state mj_step last started from.
            tau = data.qfrc_bias + KP * (q0 - data.qpos) - KD * data.qvel
            data.ctrl[:] = tau + press(mj, data)
            mujoco.mj_step(mj, data)
            ncon += data.ncon
        elapsed = per_step(start, steps)
        contacts.append(ncon)
        return elapsed

    return run


def mujoco_task_space_loop(mj: mujoco.MjModel, q0: Array, steps: int) -> Callable[[], Timing]:
    """The shape of a bracing controller in Python on MuJoCo: per step M (mj_fullM), the hand's
    and the elbow's Jacobians (mj_jacSite) and the operational-space law
    τ = J_hᵀ Λ (Kp e - Kd ẋ) + c + g + J_eᵀ (0, 0, -PRESS), Λ = (J_h M⁻¹ J_hᵀ)⁻¹, the hand's
    (y, z) held at its start (the paper's task-1 gains)."""
    data = mujoco.MjData(mj)
    hand, elbow = mj.site("hand").id, mj.site("elbow").id
    mass = np.zeros((mj.nv, mj.nv))
    jac_h, jac_e = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    kp, kd = 300.0, 50.0

    def run() -> Timing:
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = q0
        mujoco.mj_forward(mj, data)
        target = data.site_xpos[hand][1:].copy()
        start = clocks()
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
        return per_step(start, steps)

    return run


Solve = Callable[[Array], Array]
"""x ↦ M̃⁻¹ applied to each row of x (k × s): MuJoCo's ``mj_solveM`` on its factor of M̃."""


def bracing_spec(scenario: bracing.Scenario) -> bracing.BracingSpec:
    """The scenario's controller, which must be the bracing controller."""
    spec = scenario.controller
    if not isinstance(spec, bracing.BracingSpec):
        raise SystemExit("the scenario's controller is not the bracing controller")
    return spec


class PythonBracing:
    """The scenario's bracing controller written in Python/numpy (paper or priority form), on
    the quantities a MuJoCo user has; the same law as ``BracingController`` in the core.

    Per call, with one contact on a plane of unit normal n̂, friction K and regularization ε,
    M̃ the mass matrix with armature (used through its factor: ``solve``), n = c + g + D̃ q̇, J_p
    and J̇_p q̇ the contact point's Jacobian and drift:

    - the contact rows: J_c = n̂ᵀJ_p, ṙ_t = (1 − n̂n̂ᵀ) J_p q̇, W = J_c − K (ṙ_t / √(|ṙ_t|² + ε²))ᵀ J_p,
      γ = −n̂ᵀ J̇_p q̇ (a plane has no curvature term);
    - the reaction coefficients f_n = a − bᵀτ: y = M̃⁻¹J_cᵀ, m_c = W y, bᵀ = yᵀ / m_c,
      a = (γ + yᵀn) / m_c;
    - the force part τ_f = (bᵀ)⁺(a − f_nd), (bᵀ)⁺ = b (bᵀb)⁻¹, M₁ = I − (bᵀ)⁺bᵀ;
    - per task k (S_k its directions, J_k its point's Jacobian):
      Δτ_k = (S_kJ_k)ᵀ(K_p S_k(r_d − r) + K_d S_k(ṙ_d − J_k q̇)), all tasks' rows in one stack;
    - paper form: τ = τ_f + M₁M₁Δτ₁ + M₁M₂Δτ₂, M₂ = I − M₁M₁ (M₁⁺ = M₁, as the core takes it);
    - priority form: Q = M̃⁻¹ − M̃⁻¹Wᵀbᵀ, N₀ = M₁, B_k = S_kJ_k Q N_k, λ_k² from σ_min(B_k)
      (λ_max²(1 − (σ/ε_d)²) below ε_d), X_k = (B_kB_kᵀ + λ_k²)⁻¹B_k, τ = τ_f + Σ N_k Δτ_k,
      N_{k+1} = N_k − B_kᵀX_k.

    Only what the paper scenario uses: one bilateral contact on a plane, regularized friction,
    no Baumgarte, one force target, position tasks on circles or constant points, no
    feed-forward, phases, posture or null damping. In current mode τ = K_m i: this returns τ.
    ``points`` orders the rows of ``torque``'s positions and Jacobians.
    """

    def __init__(self, scenario: bracing.Scenario, form: Form) -> None:
        spec = bracing_spec(scenario)
        if spec.feedforward != "none" or spec.phases or spec.posture or spec.null_damping:
            raise SystemExit("feed-forward, phases, posture and null damping are not written here")
        if form == "paper" and len(spec.tasks) != 2:
            raise SystemExit("the paper form takes exactly two tasks")
        settings = scenario.braced_system().settings
        if settings.friction_model != "regularized" or settings.baumgarte is not None:
            raise SystemExit("only regularized friction without Baumgarte is written here")
        (contact,) = scenario.contacts
        if not (isinstance(contact.surface, bracing.Plane) and contact.bilateral):
            raise SystemExit("only one bilateral contact on a plane is written here")
        (self.f_nd,) = spec.force_target
        self.form = form
        s = len(scenario.initial.q)
        self.eye = np.eye(s)
        normal = np.asarray(contact.surface.normal, dtype=float)
        normal /= np.linalg.norm(normal)
        self.normal, self.normal_row = normal, normal[None, :]
        self.tangent_projector = np.eye(3) - np.outer(normal, normal)
        self.friction = float(contact.friction)
        self.eps2 = settings.friction_regularization**2
        self.lambda_max, self.threshold = spec.damping.lambda_max, spec.damping.threshold
        self.points = sorted({t.point for t in spec.tasks} | {contact.point})
        c = 3 * self.points.index(contact.point)
        self.contact_rows = slice(c, c + 3)
        self._stack_tasks(spec.tasks)

    def _stack_tasks(self, tasks: list[bracing.TaskSpec]) -> None:
        """The tasks' rows in one stack (m = Σ m_k rows): the selection S (m × 3 points),
        K_p S and K_d S, the task of each row (m × tasks, 0/1), and F with
        K_p S r_d + K_d S ṙ_d = F (1, cos θ₁, sin θ₁, cos θ₂, …), θ_k = ω_k t + φ_k."""
        rows, blocks, coefficients, self.trajectories = [], [], [], []
        kp_rows, kd_rows = [], []
        for k, task in enumerate(tasks):
            traj = task.trajectory
            if traj is None:
                raise SystemExit(f"task {task.point!r}: only position tasks are written here")
            axes = np.asarray(task.axes if task.axes is not None else np.eye(3), dtype=float)
            axes /= np.linalg.norm(axes, axis=1, keepdims=True)
            if isinstance(traj, bracing.Circle):
                u = np.asarray(traj.u, dtype=float)
                u /= np.linalg.norm(u)
                v = np.asarray(traj.v, dtype=float)
                v -= u * (u @ v)
                v /= np.linalg.norm(v)
                w = (-1.0 if traj.clockwise else 1.0) * 2.0 * math.pi / traj.period
                self.trajectories.append((w, traj.phase))
                center = np.asarray(traj.center, dtype=float)
                u, v = traj.radius * u, traj.radius * v
            elif isinstance(traj, bracing.Constant):
                self.trajectories.append((0.0, 0.0))
                w, center = 0.0, np.asarray(traj.position, dtype=float)
                u = v = np.zeros(3)
            else:
                raise SystemExit(f"task {task.point!r}: only circles and constants are written")
            # r_d = c + u cos θ + v sin θ, ṙ_d = ω (v cos θ − u sin θ)
            for a in axes:
                row = np.zeros(3 * len(self.points))
                i = 3 * self.points.index(task.point)
                row[i : i + 3] = a
                rows.append(row)
                blocks.append(np.eye(len(tasks))[k])
                kp_rows.append(task.kp)
                kd_rows.append(task.kd)
                f = np.zeros(1 + 2 * len(tasks))
                f[0] = task.kp * (a @ center)
                f[1 + 2 * k] = a @ (task.kp * u + task.kd * w * v)
                f[2 + 2 * k] = a @ (task.kp * v - task.kd * w * u)
                coefficients.append(f)
        self.selection = np.array(rows)
        self.kp_selection = np.array(kp_rows)[:, None] * self.selection
        self.kd_rows = np.array(kd_rows)
        self.task_blocks = np.array(blocks)
        # Each task's rows are consecutive in the stack.
        self.task_slices = [slice(r[0], r[-1] + 1) for r in map(np.flatnonzero, self.task_blocks.T)]
        self.coefficients = np.array(coefficients)

    def torque(
        self,
        t: float,
        qd: Array,
        nle: Array,
        positions: Array,
        jacobians: Array,
        contact_drift: Array,
        solve: Solve,
    ) -> Array:
        """τ (N·m) at time t: n, the points' positions (points × 3) and Jacobians (3 points × s,
        stacked), J̇_p q̇, and M̃⁻¹ through ``solve``."""
        jp = jacobians[self.contact_rows]
        vt = self.tangent_projector @ (jp @ qd)
        jn2 = self.normal_row @ jp
        jn = jn2[0]
        w = jn - (self.friction / math.sqrt(vt @ vt + self.eps2)) * (vt @ jp)
        gamma = -(self.normal @ contact_drift)
        if self.form == "paper":
            y = solve(jn2)[0]
        else:
            minv = solve(self.eye)
            y = minv @ jn
        mc = w @ y
        b = y / mc
        a = (gamma + y @ nle) / mc
        k = b / (b @ b)
        tau = k * (a - self.f_nd)
        m1 = self.eye - np.multiply.outer(b, k)
        # The stacked tasks: f = K_p S(r_d − r) + K_d S(ṙ_d − J q̇), Δτ_k = (S_kJ_k)ᵀ f_k.
        trig = [1.0]
        for w_k, phase in self.trajectories:
            th = w_k * t + phase
            trig += (math.cos(th), math.sin(th))
        sj = self.selection @ jacobians
        f = (
            self.coefficients @ trig
            - self.kp_selection @ positions.reshape(-1)
            - self.kd_rows * (sj @ qd)
        )
        dtau = (sj.T * f) @ self.task_blocks  # s × tasks: column k is Δτ_k
        if self.form == "paper":
            m1_dtau = m1 @ dtau  # M₁Δτ₁, M₁Δτ₂
            return np.asarray(tau + m1 @ (m1_dtau[:, 0] + dtau[:, 1] - m1 @ m1_dtau[:, 1]))
        q_map = minv - np.multiply.outer(minv @ w, b)
        nproj = m1
        for task, rows in enumerate(self.task_slices):
            bk = sj[rows] @ q_map @ nproj
            gram = bk @ bk.T
            smin = math.sqrt(max(_smallest_eigenvalue(gram), 0.0))
            eps = self.threshold
            l2 = self.lambda_max**2 * (1.0 - (smin / eps) ** 2) if smin < eps and eps > 0 else 0.0
            floor = _EPSILON * (1.0 + float(np.abs(gram).max()))
            x = _damped_solve(gram, max(l2, floor), bk)
            tau = tau + nproj @ dtau[:, task]
            nproj = nproj - bk.T @ x
        return np.asarray(tau)


_EPSILON = float(np.finfo(float).eps)


def _smallest_eigenvalue(gram: Array) -> float:
    """λ_min of a small symmetric matrix (closed form up to 2 × 2)."""
    if len(gram) == 1:
        return float(gram[0, 0])
    if len(gram) == 2:
        a, b, d = float(gram[0, 0]), float(gram[0, 1]), float(gram[1, 1])
        return 0.5 * (a + d) - math.hypot(0.5 * (a - d), b)
    return float(np.linalg.eigvalsh(gram)[0])


def _damped_solve(gram: Array, damping: float, rhs: Array) -> Array:
    """(G + δ 1)⁻¹ rhs for a small symmetric G (closed form up to 2 × 2)."""
    if len(gram) == 1:
        return np.asarray(rhs / (float(gram[0, 0]) + damping))
    if len(gram) == 2:
        a, b, d = float(gram[0, 0]) + damping, float(gram[0, 1]), float(gram[1, 1]) + damping
        return np.asarray(np.array([[d, -b], [-b, a]]) @ rhs / (a * d - b * b))
    return np.asarray(np.linalg.solve(gram + damping * np.eye(len(gram)), rhs))


class MujocoTerms:
    """What ``PythonBracing`` needs, from MuJoCo at the state of ``data`` after ``mj_step1``
    (the position and velocity stages): n = ``qfrc_bias`` + D̃ q̇ (MuJoCo keeps the damping in
    ``qfrc_passive``), the points' site positions and Jacobians (``mj_jacSite``), the contact
    point's drift J̇_p q̇ (``mj_jacDot``), and M̃⁻¹ by ``mj_solveM`` on the factor of M̃
    (armature included) that ``mj_step1`` made. Buffers are allocated once."""

    def __init__(
        self, mj: mujoco.MjModel, data: mujoco.MjData, law: PythonBracing, damping: Array
    ) -> None:
        self.mj, self.data, self.damping = mj, data, damping
        self.ids = [int(mj.site(name).id) for name in law.points]
        self.jacobians = np.zeros((3 * len(self.ids), mj.nv))
        self.sites = [(i, self.jacobians[3 * j : 3 * j + 3]) for j, i in enumerate(self.ids)]
        first = self.ids[0]
        consecutive = self.ids == list(range(first, first + len(self.ids)))
        self.positions_view = data.site_xpos[first : first + len(self.ids)] if consecutive else None
        contact = mj.site(law.points[law.contact_rows.start // 3])
        self.contact_point = data.site_xpos[contact.id]  # a view
        self.contact_body = int(mj.site_bodyid[contact.id])
        self.jdot = np.zeros((3, mj.nv))
        self.out_row, self.out_square = np.zeros((1, mj.nv)), np.zeros((mj.nv, mj.nv))

    def update(self) -> tuple[Array, Array, Array]:
        """(n, positions, J̇_p q̇) at the current state; the Jacobians in place."""
        mj, data = self.mj, self.data
        for site, jac in self.sites:
            mujoco.mj_jacSite(mj, data, jac, None, site)
        mujoco.mj_jacDot(mj, data, self.jdot, None, self.contact_point, self.contact_body)
        qd = data.qvel
        positions = self.positions_view
        if positions is None:
            positions = data.site_xpos[self.ids]
        return data.qfrc_bias + self.damping * qd, positions, self.jdot @ qd

    def solve(self, x: Array) -> Array:
        """M̃⁻¹ applied to the rows of x (1 × s or s × s)."""
        out = self.out_row if len(x) == 1 else self.out_square
        mujoco.mj_solveM(self.mj, self.data, out, x)
        return out


def dense_solve(mass: Array, x: Array) -> Array:
    """M̃⁻¹ applied to the rows of x, from M̃ itself (the ``Solve`` of bracing's terms)."""
    return np.asarray(np.linalg.solve(mass, x.T).T)


def check_bracing_law(
    mj: mujoco.MjModel, scenario: bracing.Scenario, form: Form, samples: int = 20
) -> dict[str, float]:
    """``PythonBracing`` against the core's ``BracedSystem.control`` (τ = K_m u) at random
    (t, q, q̇): max relative difference |τ_py − τ|∞ / |τ|∞ with bracing's own M̃, n, J and J̇q̇,
    and with MuJoCo's (``MujocoTerms``); and MuJoCo's J̇_p q̇ (``mj_jacDot``) against central
    differences of ``mj_jacSite`` along q̇ (max relative difference)."""
    law = PythonBracing(scenario, form)
    spec = bracing.BracingSpec.from_dict(bracing_spec(scenario).to_dict())
    spec.form = form
    system = scenario.braced_system()
    model = system.model
    km, damping = system.motor_torque_constants, system.total_damping
    data = mujoco.MjData(mj)
    terms = MujocoTerms(mj, data, law, damping)
    probe = mujoco.MjData(mj)
    jac_plus, jac_minus = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    contact = law.points[law.contact_rows.start // 3]
    site = mj.site(contact).id
    rng = np.random.default_rng(18)
    worst = {"bracing terms": 0.0, "MuJoCo terms": 0.0, "mj_jacDot vs differences": 0.0}
    for _ in range(samples):
        t = float(rng.uniform(0.0, scenario.simulation.duration))
        q = rng.uniform(-np.pi, np.pi, mj.nq)
        qd = rng.normal(0.0, 1.0, mj.nv)
        ref = km * system.control(spec, t, q, qd)
        st = system.terms(q, qd)
        ours_tau = law.torque(
            t,
            qd,
            st.nonlinear_effects,
            np.array([model.point_position(q, p) for p in law.points]),
            np.vstack([model.point_jacobian(q, p) for p in law.points]),
            model.point_drift(q, qd, contact),
            functools.partial(dense_solve, st.mass_matrix),
        )
        data.qpos[:], data.qvel[:], data.time = q, qd, t
        mujoco.mj_step1(mj, data)
        nle, positions, drift = terms.update()
        mj_tau = law.torque(t, qd, nle, positions, terms.jacobians, drift, terms.solve)
        scale = float(np.abs(ref).max())
        worst["bracing terms"] = max(worst["bracing terms"], np.abs(ours_tau - ref).max() / scale)
        worst["MuJoCo terms"] = max(worst["MuJoCo terms"], np.abs(mj_tau - ref).max() / scale)
        h = 1e-6
        for sign, jac in ((1.0, jac_plus), (-1.0, jac_minus)):
            probe.qpos[:] = q + sign * h * qd
            mujoco.mj_kinematics(mj, probe)
            mujoco.mj_comPos(mj, probe)
            mujoco.mj_jacSite(mj, probe, jac, None, site)
        fd = (jac_plus - jac_minus) @ qd / (2 * h)
        rel = np.abs(drift - fd).max() / max(float(np.abs(fd).max()), 1e-12)
        worst["mj_jacDot vs differences"] = max(worst["mj_jacDot vs differences"], rel)
    return worst


def mujoco_bracing_loop(
    mj: mujoco.MjModel, scenario: bracing.Scenario, form: Form, steps: int, ends: list[str]
) -> Callable[[], Timing]:
    """The Python bracing controller on MuJoCo, the loop a MuJoCo user writes so that the
    controller sees the state it acts on: ``mj_step1`` (position and velocity stages at the
    current state), the controller, ``mj_forwardSkip(mjSTAGE_VEL)`` (actuation, acceleration,
    constraint with the new ctrl) and ``mj_RungeKutta(4)``; together exactly ``mj_step``
    (``mj_step2`` would integrate with Euler), with no stage computed twice. (``mj_step``'s
    derived quantities are those of the state it started from, one step old.)"""
    law = PythonBracing(scenario, form)
    data = mujoco.MjData(mj)
    terms = MujocoTerms(mj, data, law, scenario.braced_system().total_damping)
    q0 = np.asarray(scenario.initial.q, dtype=float)
    dt = scenario.simulation.dt
    hand = bracing_spec(scenario).tasks[0]
    axes, trajectory = np.asarray(hand.axes, dtype=float), hand.trajectory
    if trajectory is None:
        raise SystemExit("the first task is not a position task")
    skip = int(mujoco.mjtStage.mjSTAGE_VEL)

    def run() -> Timing:
        mujoco.mj_resetData(mj, data)
        data.qpos[:] = q0
        qd, ctrl, jacobians, solve = data.qvel, data.ctrl, terms.jacobians, terms.solve
        start = clocks()
        for k in range(steps):
            mujoco.mj_step1(mj, data)
            nle, positions, drift = terms.update()
            ctrl[:] = law.torque(k * dt, qd, nle, positions, jacobians, drift, solve)
            mujoco.mj_forwardSkip(mj, data, skip, 0)
            mujoco.mj_RungeKutta(mj, data, 4)
        elapsed = per_step(start, steps)
        # The state at the end, with the controller's command there: MuJoCo's contact force.
        mujoco.mj_step1(mj, data)
        nle, positions, drift = terms.update()
        ctrl[:] = law.torque(steps * dt, qd, nle, positions, jacobians, drift, solve)
        mujoco.mj_forwardSkip(mj, data, skip, 0)
        e = axes @ (trajectory.sample(steps * dt)[0] - data.site_xpos[mj.site(hand.point).id])
        force, f_n = np.zeros(6), 0.0
        for i in range(data.ncon):
            mujoco.mj_contactForce(mj, data, i, force)  # contact frame: normal first
            f_n += force[0]
        ends.append(
            f"hand error {np.linalg.norm(e) * 1e3:.1f} mm, MuJoCo's normal force {f_n:.1f} N "
            f"over {data.ncon} contact(s)"
        )
        return elapsed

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


def ours(scenario: bracing.Scenario) -> Callable[[], Timing]:
    def run() -> Timing:
        start = clocks()
        result = scenario.run()
        steps = len(result) - 1
        _, cpu = per_step(start, steps)  # the whole call: the core's run and its result
        if steps < round(scenario.simulation.duration / scenario.simulation.dt):
            raise SystemExit(f"{scenario.name}: the run stopped early after {steps} steps")
        return result.wall_time / steps, cpu

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--repeat", type=int, default=7, help="rounds (each row once per round; medians)"
    )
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

    forms: list[Form] = ["paper", "priority"]
    for form in forms:
        worst = check_bracing_law(mj, scenario, form)
        print(
            f"Python bracing controller ({form}) against BracedSystem.control over 20 random "
            f"states: max |τ_py - τ| / |τ| = {worst['bracing terms']:.1e} on bracing's M̃, n, J, "
            f"J̇q̇, {worst['MuJoCo terms']:.1e} on MuJoCo's; mj_jacDot against central "
            f"differences {worst['mj_jacDot vs differences']:.1e}"
        )
        if max(worst["bracing terms"], worst["MuJoCo terms"]) > 1e-9:
            raise SystemExit(f"the Python bracing controller ({form}) disagrees with the core")
        if worst["mj_jacDot vs differences"] > 1e-6:
            raise SystemExit("mj_jacDot disagrees with the differences of mj_jacSite")

    q0 = np.asarray(scenario.initial.q, dtype=float)
    steps = round(scenario.simulation.duration / scenario.simulation.dt)
    priority = scenario.copy()
    bracing_spec(priority).form = "priority"
    gravity = scenario.copy()
    gravity.controller = bracing.GravityCompensation()
    gravity.simulation.on_pull = "continue"
    python_pd = scenario.copy()
    python_pd.controller = PDGravity(q0, scenario.braced_system().motor_torque_constants)
    python_pd.simulation.on_pull = "continue"

    contacts: list[int] = []
    end_contacts: list[int] = []
    bracing_ends: dict[str, list[str]] = {form: [] for form in forms}
    rows = [
        ("MuJoCo mujoco.rollout, constant control", mujoco_rollout(mj, q0, steps, end_contacts)),
        (
            "MuJoCo Python loop, Python PD + gravity + press",
            mujoco_python_loop(mj, q0, steps, contacts),
        ),
        ("MuJoCo Python loop, Python task-space ctrl", mujoco_task_space_loop(mj, q0, steps)),
        *(
            (
                f"MuJoCo Python loop, Python bracing ({form})",
                mujoco_bracing_loop(mj, scenario, form, steps, bracing_ends[form]),
            )
            for form in forms
        ),
        ("bracing Scenario.paper().run() (bracing ctrl)", ours(scenario)),
        ("bracing run(), bracing ctrl, priority form", ours(priority)),
        ("bracing run(), built-in gravity compensation", ours(gravity)),
        ("bracing run(), Python PD + gravity + press", ours(python_pd)),
    ]
    load = os.getloadavg()
    print(
        f"mujoco {mujoco.__version__}, {steps} RK4 steps of {scenario.simulation.dt * 1e3:g} ms, "
        f"median of {args.repeat} rounds; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    times = median_times(rows, args.repeat)
    load = os.getloadavg()
    print(f"load average after the rounds {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(
        f"MuJoCo contacts: Python loop {contacts[-1] / steps:.2f} per step on average, "
        f"rollout {end_contacts[-1]} at its last step"
    )
    for form in forms:
        print(
            f"MuJoCo with the Python bracing controller ({form}) at 20 s: {bracing_ends[form][-1]}"
        )
    ref = times["bracing Scenario.paper().run() (bracing ctrl)"]
    print(
        f"{'':47s} {'µs/step':>9s} {'20-s run':>10s} {'/ ours':>8s}   "
        f"{'CPU µs/step':>11s} {'/ ours':>7s}"
    )
    for name, (wall, cpu) in times.items():
        print(
            f"{name:47s} {wall * 1e6:9.2f} {wall * steps * 1e3:8.2f} ms {wall / ref[0]:7.1f}×   "
            f"{cpu * 1e6:11.2f} {cpu / ref[1]:6.1f}×"
        )
    same = {
        "paper": times["bracing Scenario.paper().run() (bracing ctrl)"],
        "priority": times["bracing run(), bracing ctrl, priority form"],
    }
    python = {form: times[f"MuJoCo Python loop, Python bracing ({form})"] for form in forms}
    for clock, i in (("wall", 0), ("CPU", 1)):
        ratios = (f"{form} {python[form][i] / same[form][i]:.1f}×" for form in forms)
        print(
            f"the bracing controller in Python on MuJoCo / bracing, same form ({clock}): "
            + ", ".join(ratios)
        )


if __name__ == "__main__":
    main()
