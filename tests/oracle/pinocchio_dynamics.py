"""Independent reference values from Pinocchio for the rigid-body dynamics tests.

Builds a Pinocchio model from one of our model files (TOML), draws seeded random states and
writes Pinocchio's mass matrix, RNEA, h+g, g, point positions, velocities, Jacobians and drifts
(J̇q̇ = classical acceleration at q̈ = 0) to a JSON fixture that `tests/pinocchio.rs` compares
against. The test command regenerates the fixtures live (into target/) and runs the comparison
on them; the committed copies in tests/fixtures/ let `cargo test` run without Python.

    python tests/oracle/pinocchio_dynamics.py OUT_DIR
"""

from __future__ import annotations

import json
import pathlib
import sys
import tomllib

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parents[2]
MODELS = {
    "paper_arm": ROOT / "models" / "paper_arm.toml",
    "spatial7": ROOT / "models" / "spatial7.toml",
    "tree": ROOT / "tests" / "models" / "tree.toml",
}
STATES = 60


def build(path: pathlib.Path) -> tuple[pin.Model, dict[str, int]]:
    spec = tomllib.loads(path.read_text())
    model = pin.Model()
    model.gravity = pin.Motion(np.array(spec.get("gravity", [0, 0, -9.81])), np.zeros(3))
    joint_of: dict[str, int] = {"base": 0}
    previous = "base"
    for link in spec["links"]:
        parent = link.get("parent", previous)
        j = link["joint"]
        origin = j.get("origin", {})
        placement = pin.SE3(
            pin.rpy.rpyToMatrix(np.array(origin.get("rpy", [0.0, 0.0, 0.0]))),
            np.array(origin.get("xyz", [0.0, 0.0, 0.0])),
        )
        axis = np.array(j["axis"], dtype=float)
        axis /= np.linalg.norm(axis)
        if j["type"] == "revolute":
            joint = pin.JointModelRevoluteUnaligned(axis)
        else:
            joint = pin.JointModelPrismaticUnaligned(axis)
        jid = model.addJoint(joint_of[parent], joint, placement, link["name"])
        ine = link["inertial"]
        t = ine["inertia"]
        inertia = np.array(
            [
                [t["ixx"], t.get("ixy", 0.0), t.get("ixz", 0.0)],
                [t.get("ixy", 0.0), t["iyy"], t.get("iyz", 0.0)],
                [t.get("ixz", 0.0), t.get("iyz", 0.0), t["izz"]],
            ]
        )
        model.appendBodyToJoint(
            jid, pin.Inertia(ine["mass"], np.array(ine["com"]), inertia), pin.SE3.Identity()
        )
        joint_of[link["name"]] = jid
        previous = link["name"]
    frames = {}
    for p in spec.get("points", []):
        jid = joint_of[p["link"]]
        frame = pin.Frame(
            p["name"], jid, pin.SE3(np.eye(3), np.array(p["position"])), pin.FrameType.OP_FRAME
        )
        frames[p["name"]] = model.addFrame(frame)
    return model, frames


def reference(name: str, path: pathlib.Path, seed: int) -> dict:
    model, frames = build(path)
    data = model.createData()
    rng = np.random.default_rng(seed)
    n = model.nv
    states = []
    for _ in range(STATES):
        q = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-2.0, 2.0, n)
        qdd = rng.uniform(-5.0, 5.0, n)
        tau = pin.rnea(model, data, q, qd, qdd).copy()
        mass = pin.crba(model, data, q).copy()
        mass = np.triu(mass) + np.triu(mass, 1).T
        nle = pin.nonLinearEffects(model, data, q, qd).copy()
        grav = pin.computeGeneralizedGravity(model, data, q).copy()
        pin.forwardKinematics(model, data, q, qd, np.zeros(n))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        points = {}
        for pname, fid in frames.items():
            frame = pin.LOCAL_WORLD_ALIGNED
            points[pname] = {
                "position": data.oMf[fid].translation.tolist(),
                "velocity": pin.getFrameVelocity(model, data, fid, frame).linear.tolist(),
                "jacobian": pin.getFrameJacobian(model, data, fid, frame)[:3, :].tolist(),
                "drift": pin.getFrameClassicalAcceleration(model, data, fid, frame).linear.tolist(),
            }
        states.append(
            {
                "q": q.tolist(),
                "qd": qd.tolist(),
                "qdd": qdd.tolist(),
                "rnea": tau.tolist(),
                "mass_matrix": mass.tolist(),
                "bias": nle.tolist(),
                "gravity": grav.tolist(),
                "points": points,
            }
        )
    return {
        "model": str(path.relative_to(ROOT)),
        "generator": f"pinocchio {pin.__version__}, numpy seed {seed}",
        "states": states,
    }


def main() -> None:
    out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "tests" / "fixtures"
    out.mkdir(parents=True, exist_ok=True)
    for seed, (name, path) in enumerate(sorted(MODELS.items())):
        ref = reference(name, path, seed=1000 + seed)
        (out / f"pinocchio_{name}.json").write_text(json.dumps(ref))
        print(f"{name}: {len(ref['states'])} states -> {out / f'pinocchio_{name}.json'}")


if __name__ == "__main__":
    main()
