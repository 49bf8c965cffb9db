"""Every dynamics function against Pinocchio 4 on seeded random states, and the paper's values."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import pytest
from conftest import MODEL_FILES, Twin

import bracing

STATES = 60
TOL = 1e-10
Vec = npt.NDArray[np.float64]


def states(dof: int, seed: int) -> Iterator[tuple[Vec, Vec, Vec]]:
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        yield (
            rng.uniform(-np.pi, np.pi, dof),
            rng.uniform(-2.0, 2.0, dof),
            rng.uniform(-5.0, 5.0, dof),
        )


def close(actual: Vec, expected: Any, what: str) -> None:
    expected = np.asarray(expected, dtype=float)
    assert actual.dtype == np.float64, what
    assert actual.shape == expected.shape, what
    err = np.max(np.abs(actual - expected), initial=0.0)
    assert err <= TOL, f"{what}: max error {err:.3e} > {TOL:.0e}"


@pytest.fixture
def seed(twin: Twin) -> int:
    return 2000 + sorted(MODEL_FILES).index(twin.name)


def test_joint_space_functions_match_pinocchio(twin: Twin, seed: int) -> None:
    m, pm, pd = twin.model, twin.pin_model, twin.pin_data
    assert m.dof == pm.nv
    for k, (q, qd, qdd) in enumerate(states(m.dof, seed)):
        at = f"{twin.name} state {k}"
        close(m.rnea(q, qd, qdd), pin.rnea(pm, pd, q, qd, qdd), f"rnea, {at}")
        close(m.bias(q, qd), pin.nonLinearEffects(pm, pd, q, qd), f"bias, {at}")
        close(m.gravity_torques(q), pin.computeGeneralizedGravity(pm, pd, q), f"gravity, {at}")
        mass = pin.crba(pm, pd, q).copy()
        mass = np.triu(mass) + np.triu(mass, 1).T  # Pinocchio fills the upper triangle
        close(m.mass_matrix(q), mass, f"mass_matrix, {at}")
        close(
            m.mass_matrix(q, armature=True),
            mass + np.diag(twin.armature),
            f"mass_matrix(armature=True), {at}",
        )
        close(m.damping_torques(qd), m.damping * qd, f"damping_torques, {at}")


def test_point_functions_match_pinocchio(twin: Twin, seed: int) -> None:
    m, pm, pd = twin.model, twin.pin_model, twin.pin_data
    assert sorted(m.point_names) == sorted(twin.frames)
    world = pin.LOCAL_WORLD_ALIGNED
    for k, (q, qd, _) in enumerate(states(m.dof, seed + 100)):
        pin.forwardKinematics(pm, pd, q, qd, np.zeros(m.dof))
        pin.computeJointJacobians(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        for name, fid in twin.frames.items():
            at = f"{twin.name} point {name!r} state {k}"
            close(m.point_position(q, name), pd.oMf[fid].translation, f"position, {at}")
            close(
                m.point_velocity(q, qd, name),
                pin.getFrameVelocity(pm, pd, fid, world).linear,
                f"velocity, {at}",
            )
            close(
                m.point_jacobian(q, name),
                pin.getFrameJacobian(pm, pd, fid, world)[:3, :],
                f"jacobian, {at}",
            )
            close(
                m.point_drift(q, qd, name),
                pin.getFrameClassicalAcceleration(pm, pd, fid, world).linear,
                f"drift, {at}",
            )


def test_rnea_is_consistent_with_mass_matrix_and_bias(twin: Twin, seed: int) -> None:
    m = twin.model
    for q, qd, qdd in states(m.dof, seed + 200):
        close(m.rnea(q, qd, qdd), m.mass_matrix(q) @ qdd + m.bias(q, qd), "M qdd + h + g")
        close(m.bias(q, np.zeros(m.dof)), m.gravity_torques(q), "bias at rest")
        jac = m.point_jacobian(q, m.point_names[0])
        close(m.point_velocity(q, qd, m.point_names[0]), jac @ qd, "J qd")


def test_paper_check_values(paper: bracing.Model) -> None:
    q = bracing.PAPER_INITIAL_Q
    np.testing.assert_allclose(q, [-0.2 * np.pi, -0.6 * np.pi, 0.8 * np.pi, -0.4 * np.pi])
    elbow = paper.point_position(q, "elbow")
    hand = paper.point_position(q, "hand")
    np.testing.assert_allclose(elbow, [0.0, 0.5878, 0.0000], atol=5e-5)
    np.testing.assert_allclose(hand, [0.0, 1.0633, 0.6545], atol=5e-5)
    assert abs(elbow[2]) < 1e-12  # the elbow starts exactly on the surface z = 0


def test_paper_arm_description(paper: bracing.Model) -> None:
    assert paper.name == "paper_arm"
    assert paper.dof == 4
    assert paper.point_names == ["elbow", "hand"]
    assert paper.link_names == ["link1", "link2", "link3", "link4"]
    np.testing.assert_array_equal(paper.gravity, [0.0, 0.0, -9.81])
    np.testing.assert_array_equal(paper.damping, [2.9] * 4)
    np.testing.assert_allclose(paper.armature, [1.64e-4 * 3.0**2] * 4, rtol=1e-15)
    assert paper == bracing.Model.from_file(MODEL_FILES["paper_arm"])
    assert paper == bracing.Model.from_toml(bracing.PAPER_ARM_TOML)


def test_results_are_fresh_arrays(paper: bracing.Model) -> None:
    q = bracing.PAPER_INITIAL_Q
    a = paper.rnea(q, q, q)
    b = paper.rnea(q, q, q)
    assert a is not b and not np.shares_memory(a, b)
    a[:] = 0.0  # writeable and owned: changing it changes nothing else
    assert np.all(paper.rnea(q, q, q) == b)
    mass = paper.mass_matrix(q)
    jac = paper.point_jacobian(q, "hand")
    for out in (a, mass, jac, paper.point_position(q, "hand"), paper.gravity):
        assert out.dtype == np.float64 and out.flags.c_contiguous and out.flags.writeable
    assert mass.shape == (4, 4) and jac.shape == (3, 4)
    paper.gravity[:] = 0.0  # a copy: the model is immutable
    np.testing.assert_array_equal(paper.gravity, [0.0, 0.0, -9.81])


def test_paper_initial_q_is_read_only() -> None:
    with pytest.raises(ValueError, match="read-only"):
        bracing.PAPER_INITIAL_Q[0] = 0.0


def chain_toml(links: int) -> str:
    """A serial chain of `links` alternating revolute joints, no named points."""
    parts = ['name = "chain"']
    for i in range(links):
        axis = ["[1.0, 0.0, 0.0]", "[0.0, 1.0, 0.0]", "[0.0, 0.0, 1.0]"][i % 3]
        parts.append(
            f"""
[[links]]
name = "l{i}"
[links.joint]
type = "revolute"
axis = {axis}
origin = {{ xyz = [0.0, 0.01, 0.1] }}
[links.inertial]
mass = 0.5
com = [0.0, 0.0, 0.05]
inertia = {{ ixx = 0.001, iyy = 0.001, izz = 0.0005 }}
"""
        )
    return "\n".join(parts)


def test_long_chain_beyond_the_inline_buffers() -> None:
    # Vectors longer than 16 entries take the heap path in the binding's conversion.
    m = bracing.Model.from_toml(chain_toml(20))
    assert m.dof == 20
    assert m.point_names == []
    for q, qd, qdd in states(m.dof, 99):
        close(m.rnea(q, qd, qdd), m.mass_matrix(q) @ qdd + m.bias(q, qd), "M qdd + h + g")
        close(
            m.rnea(q.tolist(), qd[::-1][::-1], qdd.astype(np.float32)),
            m.rnea(q, qd, qdd.astype(np.float32).astype(np.float64)),
            "converted inputs",
        )
    with pytest.raises(bracing.ModelError, match=r'unknown point "tip"; the model defines \[\]'):
        m.point_position(np.zeros(20), "tip")


def test_package_docstring_example() -> None:
    import doctest

    failures, tried = doctest.testmod(bracing, verbose=False)
    assert tried > 0
    assert failures == 0


def test_planar_fast_path_is_reported() -> None:
    # The paper arm turns about +x only; spatial7's axes point every way (the Pinocchio checks
    # above run on both paths).
    assert bracing.Model.paper_arm().is_planar
    assert not bracing.Model.from_file(MODEL_FILES["spatial7"]).is_planar
