"""Reference values from Pinocchio for the braced (constrained) forward dynamics.

The paper's arm with its elbow held on the plane z = 0 (frictionless, K = 0): Pinocchio's
`forwardDynamics(model, data, q, v, tau, J, gamma)` solves M q̈ + b = τ + Jᵀλ, J q̈ = −γ with
J the elbow's z-row of its world-aligned Jacobian and γ its classical acceleration at q̈ = 0.
Written for two cases: joint torques only ("torque": D q̇ moved into τ) and motors in current
mode ("current": armature J_m = I_m k² added to Pinocchio's model, τ = K_m i − (D + D_m) q̇).
States put the elbow on the plane (q2 = π − 2 q1) with velocities tangent to it, and also
random off-plane states (the algebra holds at any state).

    python tests/oracle/pinocchio_constrained.py OUT_DIR
"""

from __future__ import annotations

import json
import pathlib
import sys
import tomllib

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from pinocchio_dynamics import ROOT, build  # noqa: E402

STATES = 60


def main() -> None:
    out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "tests" / "fixtures"
    out.mkdir(parents=True, exist_ok=True)
    path = ROOT / "models" / "paper_arm.toml"
    spec = tomllib.loads(path.read_text())
    motors = [link["joint"]["motor"] for link in spec["links"]]
    damping = np.array([link["joint"]["damping"] for link in spec["links"]])
    k = np.array([m["gear_ratio"] for m in motors])
    km = np.array([m["torque_constant"] for m in motors]) * k
    jm = np.array([m["rotor_inertia"] for m in motors]) * k**2
    dm = np.array([m["gear_damping"] for m in motors]) * k**2
    rng = np.random.default_rng(2024)
    cases = {}
    for mode in ("torque", "current"):
        model, frames = build(path)
        if mode == "current":
            model.armature = jm
        data = model.createData()
        fid = frames["elbow"]
        states = []
        for n in range(STATES):
            q = rng.uniform(-np.pi, np.pi, 4)
            if n % 2 == 0:  # on the plane
                q[0] = rng.uniform(-0.45 * np.pi, -0.05 * np.pi)
                q[1] = np.pi - 2.0 * q[0]
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            jc = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[2:3, :]
            qd = rng.uniform(-1.5, 1.5, 4)
            if n % 2 == 0:  # tangent to the plane
                qd -= jc[0] * (jc[0] @ qd) / (jc[0] @ jc[0])
            u = rng.uniform(-3.0, 3.0, 4)  # torque (N m) or current (A)
            pin.forwardKinematics(model, data, q, qd, np.zeros(4))
            drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            gamma = np.array([drift.linear[2]])
            if mode == "torque":
                tau = u - damping * qd
            else:
                tau = km * u - (damping + dm) * qd
            qdd = pin.forwardDynamics(model, data, q, qd, tau, jc, gamma)
            states.append(
                {
                    "q": q.tolist(),
                    "qd": qd.tolist(),
                    "u": u.tolist(),
                    "qdd": np.array(qdd).tolist(),
                    "f_n": np.array(data.lambda_c).tolist(),
                }
            )
        cases[mode] = states
    ref = {
        "model": str(path.relative_to(ROOT)),
        "generator": f"pinocchio {pin.__version__} forwardDynamics, numpy seed 2024",
        "cases": cases,
    }
    target = out / "pinocchio_constrained_paper_arm.json"
    target.write_text(json.dumps(ref))
    print(f"constrained paper arm: {STATES} states x {len(cases)} modes -> {target}")


if __name__ == "__main__":
    main()
