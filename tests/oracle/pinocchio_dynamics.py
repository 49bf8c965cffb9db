"""Independent reference values from Pinocchio for the rigid-body dynamics tests.

Builds a Pinocchio model from one of our model files (TOML), draws seeded random states and
writes Pinocchio's mass matrix, RNEA, h+g, g, point positions, velocities, Jacobians and drifts
(J̇q̇ = classical acceleration at q̈ = 0) to a JSON fixture that `tests/pinocchio.rs` compares
against. The test command regenerates the fixtures live (into target/) and runs the comparison
on them; the committed copies in tests/fixtures/ let `cargo test` run without Python.

    python tests/oracle/pinocchio_dynamics.py OUT_DIR
"""

from __future__ import annotations

import importlib.metadata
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


def state(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    q_ours: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    frames: dict[str, int],
) -> dict:
    """Pinocchio's dynamics at one state and the terms of each frame in ``frames`` (world
    aligned); ``q_ours`` is the state in our coordinates, as the fixture records it."""
    n = model.nv
    tau = pin.rnea(model, data, q, qd, qdd).copy()
    mass = pin.crba(model, data, q).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T
    nle = pin.nonLinearEffects(model, data, q, qd).copy()
    grav = pin.computeGeneralizedGravity(model, data, q).copy()
    pin.forwardKinematics(model, data, q, qd, np.zeros(n))
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = pin.LOCAL_WORLD_ALIGNED
    points = {
        name: {
            "position": data.oMf[fid].translation.tolist(),
            "velocity": pin.getFrameVelocity(model, data, fid, frame).linear.tolist(),
            "jacobian": pin.getFrameJacobian(model, data, fid, frame)[:3, :].tolist(),
            "drift": pin.getFrameClassicalAcceleration(model, data, fid, frame).linear.tolist(),
        }
        for name, fid in frames.items()
    }
    return {
        "q": q_ours.tolist(),
        "qd": qd.tolist(),
        "qdd": qdd.tolist(),
        "rnea": tau.tolist(),
        "mass_matrix": mass.tolist(),
        "bias": nle.tolist(),
        "gravity": grav.tolist(),
        "points": points,
    }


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
        states.append(state(model, data, q, q, qd, qdd, frames))
    return {
        "model": str(path.relative_to(ROOT)),
        "generator": f"pinocchio {pin.__version__}, numpy seed {seed}",
        "states": states,
    }


# Real robots from the installed `example-robot-data` package (not vendored), read by
# Pinocchio's own URDF parser; the fixture names the URDF so that tests/pinocchio.rs loads the
# same file with Model::from_urdf. (example-robot-data 6 ships no KUKA iiwa: xArm7 and Z1 stand
# in for it.)
URDF_ROBOTS = {
    "urdf_panda": "panda_description/urdf/panda.urdf",
    "urdf_ur5": "ur_description/urdf/ur5_robot.urdf",
    "urdf_kinova": "kinova_description/robots/kinova.urdf",
    "urdf_xarm7": "xarm_description/urdf/xarm7.urdf",
    "urdf_z1": "z1_description/urdf/z1.urdf",
}


def robots_dir() -> pathlib.Path:
    """The `robots` folder of the installed example-robot-data distribution."""
    dist = importlib.metadata.distribution("example-robot-data")
    return pathlib.Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def urdf_reference(urdf: pathlib.Path, seed: int) -> dict:
    """Pinocchio's dynamics of a URDF robot, in our coordinates (one angle per joint: a
    continuous joint's (cos q, sin q) pair is built from it), at every link origin."""
    model = pin.buildModelFromUrdf(str(urdf))  # mimic joints: independent, as our overlay
    data = model.createData()
    joints = list(range(1, model.njoints))
    # The body each joint moves: the first BODY frame on it (its URDF child link).
    bodies = [
        next(f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j)
        for j in joints
    ]
    links = {
        f.name: fid
        for fid, f in enumerate(model.frames)
        if f.type == pin.FrameType.BODY and f.parentJoint != 0
    }
    rng = np.random.default_rng(seed)
    n = model.nv
    states = []
    for _ in range(STATES):
        theta = rng.uniform(-np.pi, np.pi, n)
        qd = rng.uniform(-2.0, 2.0, n)
        qdd = rng.uniform(-5.0, 5.0, n)
        q = np.zeros(model.nq)
        for j in joints:
            jm = model.joints[j]
            if jm.nq == 2:
                q[jm.idx_q : jm.idx_q + 2] = np.cos(theta[jm.idx_v]), np.sin(theta[jm.idx_v])
            else:
                q[jm.idx_q] = theta[jm.idx_v]
        states.append(state(model, data, q, theta, qd, qdd, links))
    return {
        "model": "",
        "urdf": str(urdf),
        "joints": [model.names[j] for j in joints],
        "bodies": bodies,
        "generator": f"pinocchio {pin.__version__} buildModelFromUrdf, numpy seed {seed}",
        "states": states,
    }


def main() -> None:
    out = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "tests" / "fixtures"
    out.mkdir(parents=True, exist_ok=True)
    for seed, (name, path) in enumerate(sorted(MODELS.items())):
        ref = reference(name, path, seed=1000 + seed)
        (out / f"pinocchio_{name}.json").write_text(json.dumps(ref))
        print(f"{name}: {len(ref['states'])} states -> {out / f'pinocchio_{name}.json'}")
    if len(sys.argv) <= 1:
        return  # the URDF fixtures name an installed file: written only live (test.sh)
    robots = robots_dir()
    for seed, (name, rel) in enumerate(sorted(URDF_ROBOTS.items())):
        ref = urdf_reference(robots / rel, seed=2000 + seed)
        (out / f"pinocchio_{name}.json").write_text(json.dumps(ref))
        print(f"{name}: {len(ref['states'])} states -> {out / f'pinocchio_{name}.json'}")


if __name__ == "__main__":
    main()
