"""BracedSystem against Pinocchio (and a numpy assembly of the paper's equations on Pinocchio's
terms), against itself (f_n = a − bᵀτ, the augmented matrix, the constrained map, the two
solvers), and against the core's simulation (the values a run records)."""

from __future__ import annotations

import pickle
from collections.abc import Iterator
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import pytest
from conftest import MODEL_FILES, ROOT, _oracle_build

import bracing

Vec = npt.NDArray[np.float64]
TOL = 1e-10
STATES = 40
Q0 = bracing.PAPER_INITIAL_Q

# The paper arm's motors (models/paper_arm.toml): K, R, L, I_m, k, d_m.
K, R, L, IM, GEAR, DM = 0.2, 0.6, 0.17, 1.64e-4, 3.0, 0.1
KM, JM, DMJ = K * GEAR, IM * GEAR**2, DM * GEAR**2
D = 2.9


def close(actual: Any, expected: Any, what: str, tol: float = TOL) -> None:
    actual = np.asarray(actual)
    expected = np.asarray(expected, dtype=float)
    assert actual.dtype == np.float64, what
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    err = float(np.max(np.abs(actual - expected), initial=0.0))
    assert err <= tol * scale, f"{what}: max error {err:.3e} > {tol:.0e} (scale {scale:.1f})"


@pytest.fixture(scope="module")
def pinocchio_arm() -> tuple[Any, int]:
    model, frames = _oracle_build()(MODEL_FILES["paper_arm"])
    return model, frames["elbow"]


def on_plane_states(seed: int, n: int = STATES) -> Iterator[tuple[Vec, Vec, Vec]]:
    """(q, qd, u) with the elbow on z = 0 (q2 = π − 2 q1) for even n, random states otherwise;
    velocities tangent to the plane for the on-plane states."""
    rng = np.random.default_rng(seed)
    model = bracing.Model.paper_arm()
    for k in range(n):
        q = rng.uniform(-np.pi, np.pi, 4)
        if k % 2 == 0:
            q[0] = rng.uniform(-0.45 * np.pi, -0.05 * np.pi)
            q[1] = np.pi - 2.0 * q[0]
        qd = rng.uniform(-1.5, 1.5, 4)
        if k % 2 == 0:
            jc = model.point_jacobian(q, "elbow")[2]
            qd -= jc * (jc @ qd) / (jc @ jc)
        yield q, qd, rng.uniform(-3.0, 3.0, 4)


def elbow_system(actuation: Any, friction: float = 0.0, **kw: Any) -> bracing.BracedSystem:
    """The paper arm with its elbow on z = 0; ``kw``: SystemSettings fields."""
    contact = bracing.ContactSpec(
        "elbow", bracing.Plane(), friction=friction, name="elbow_on_table", bilateral=True
    )
    settings = bracing.SystemSettings(**{"friction_model": "regularized", **kw})
    return bracing.BracedSystem(bracing.Model.paper_arm(), [contact], actuation, settings)


# ---- Pinocchio ----------------------------------------------------------------------------


@pytest.mark.parametrize("actuation", ["torque", "current"])
def test_forward_dynamics_matches_pinocchio(pinocchio_arm: tuple[Any, int], actuation: str) -> None:
    """pin.forwardDynamics(model, data, q, v, tau, J, gamma) with the elbow's z row, as
    tests/oracle/pinocchio_constrained.py does (armature for the motors in current mode)."""
    pm, fid = pinocchio_arm
    pm = pm.copy()
    if actuation == "current":
        pm.armature = np.full(4, JM)
    pd = pm.createData()
    system = elbow_system(actuation)
    world = pin.LOCAL_WORLD_ALIGNED
    for k, (q, qd, u) in enumerate(on_plane_states(4100 + len(actuation))):
        pin.computeJointJacobians(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        jc = pin.getFrameJacobian(pm, pd, fid, world)[2:3, :].copy()
        pin.forwardKinematics(pm, pd, q, qd, np.zeros(4))
        gamma = np.array([pin.getFrameClassicalAcceleration(pm, pd, fid, world).linear[2]])
        tau = u - D * qd if actuation == "torque" else KM * u - (D + DMJ) * qd
        qdd = pin.forwardDynamics(pm, pd, q, qd, tau, jc, gamma)
        fd = system.forward_dynamics(q, qd, u)
        at = f"{actuation} state {k}"
        close(fd.qdd, qdd, f"qdd, {at}")
        close(fd.f_n, pd.lambda_c, f"f_n, {at}")
        close(fd.f_t, [0.0], f"f_t, {at}")
        close(fd.tau, u if actuation == "torque" else KM * u, f"tau, {at}")
        close(system.contact_jacobian(q), jc, f"contact_jacobian, {at}")


def numpy_oracle(
    pm: Any,
    pd: Any,
    fid: int,
    q: Vec,
    qd: Vec,
    tau: Vec,
    damping: Vec,
    armature: Vec,
    surface: tuple[str, Any],
    friction: float,
    eps: float,
) -> dict[str, Any]:
    """The paper's equations for one contact with friction (plane or sphere), assembled in
    numpy from Pinocchio's M, h + g, point Jacobian and drift: the augmented system (36)–(41)
    and its solution, the reaction coefficients (16)–(20) and the constrained map."""
    world = pin.LOCAL_WORLD_ALIGNED
    mass = pin.crba(pm, pd, q).copy()
    mass = np.triu(mass) + np.triu(mass, 1).T + np.diag(armature)
    n_terms = pin.nonLinearEffects(pm, pd, q, qd) + damping * qd
    pin.computeJointJacobians(pm, pd, q)
    pin.updateFramePlacements(pm, pd)
    jp = pin.getFrameJacobian(pm, pd, fid, world)[:3, :].copy()
    r = pd.oMf[fid].translation.copy()
    pin.forwardKinematics(pm, pd, q, qd, np.zeros(len(q)))
    drift = pin.getFrameClassicalAcceleration(pm, pd, fid, world).linear.copy()
    rd = jp @ qd
    kind, params = surface
    if kind == "plane":
        normal, offset = params
        grad = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        value = grad @ r - offset
        curvature = 0.0
    else:
        center, radius, inside = params
        d = r - np.asarray(center)
        sign = -1.0 if inside else 1.0
        grad = sign * d / np.linalg.norm(d)
        value = sign * (np.linalg.norm(d) - radius)
        along = rd @ d / np.linalg.norm(d)
        curvature = sign * (rd @ rd - along**2) / np.linalg.norm(d)
    nrm = np.linalg.norm(grad)
    nhat = grad / nrm
    rt = rd - nhat * (nhat @ rd)
    that = rt / np.sqrt(rt @ rt + eps**2)
    jc = nhat @ jp
    jt = that @ jp
    w = jc - friction * jt
    gamma = -(nhat @ drift + curvature / nrm)
    s = len(q)
    m = np.zeros((s + 1, s + 1))
    m[:s, :s] = mass
    m[:s, s] = -w
    m[s, :s] = jc
    c = np.concatenate([tau - n_terms, [gamma]])
    x = np.linalg.solve(m, c)
    minv = np.linalg.inv(mass)
    mc = jc @ minv @ w
    a = (gamma + jc @ minv @ n_terms) / mc
    bt = (jc @ minv / mc)[None, :]
    return {
        "qdd": x[:s],
        "f_n": x[s:],
        "augmented": (m, c),
        "a": np.array([a]),
        "bT": bt,
        "Q": minv - np.outer(minv @ w, bt[0]),
        "qdd0": minv @ w * a - minv @ n_terms,
        "mass": mass,
        "jc": jc[None, :],
        "jt": jt[None, :],
        "gamma": np.array([gamma]),
        "residual": np.array([value]),
        "residual_rate": np.array([grad @ rd]),
        "sliding_speed": np.array([np.linalg.norm(rt)]),
    }


@pytest.mark.parametrize(
    ("surface", "actuation"),
    [
        (("plane", ((0.0, 0.0, 1.0), 0.05)), "torque"),
        (("plane", ((0.0, 0.3, 1.0), -0.1)), "current"),
        (("sphere", ((0.0, 0.6, -0.5), 0.5, False)), "torque"),
        (("sphere", ((0.0, 0.6, 0.4), 0.4, True)), "current"),
    ],
)
def test_every_function_matches_numpy_on_pinocchio_terms(
    pinocchio_arm: tuple[Any, int], surface: tuple[str, Any], actuation: Any
) -> None:
    """Friction K = 0.3 and curved surfaces, which pin.forwardDynamics has no model of: the
    paper's equations assembled from Pinocchio's terms (numpy_oracle) against forward_dynamics,
    reaction_coefficients, augmented_matrix, constrained_map, contact_jacobian and terms."""
    pm, fid = pinocchio_arm
    pd = pm.createData()
    model = bracing.Model.paper_arm()
    friction, eps = 0.3, 0.02
    shape: bracing.SurfaceSpec
    if surface[0] == "plane":
        normal, offset = surface[1]
        shape = bracing.Plane(normal=normal, offset=offset)
    else:
        center, radius, inside = surface[1]
        shape = bracing.Sphere(center, radius, inside=inside)
    contact = bracing.ContactSpec("elbow", shape, friction=friction, bilateral=True)
    settings = bracing.SystemSettings(friction_regularization=eps, friction_model="regularized")
    system = bracing.BracedSystem(model, [contact], actuation, settings)
    motors = actuation == "current"
    damping = np.full(4, D + (DMJ if motors else 0.0))
    armature = np.full(4, JM if motors else 0.0)
    checked = 0
    for k, (q, qd, u) in enumerate(on_plane_states(4200, 30)):
        tau = KM * u if motors else u
        ref = numpy_oracle(pm, pd, fid, q, qd, tau, damping, armature, surface, friction, eps)
        try:
            fd = system.forward_dynamics(q, qd, u)
        except bracing.ContactError:
            continue  # a state where this friction is Painlevé-inconsistent
        at = f"{surface} state {k}"
        close(fd.qdd, ref["qdd"], f"qdd, {at}")
        close(fd.f_n, ref["f_n"], f"f_n, {at}")
        close(fd.f_t, friction * ref["f_n"], f"f_t, {at}")
        a, bt = system.reaction_coefficients(q, qd)
        close(a, ref["a"], f"a, {at}")
        close(bt, ref["bT"], f"bT, {at}")
        m, c = system.augmented_matrix(q, qd, u)
        close(m, ref["augmented"][0], f"M*, {at}")
        close(c, ref["augmented"][1], f"c, {at}")
        qmap, qdd0 = system.constrained_map(q, qd)
        close(qmap, ref["Q"], f"Q, {at}")
        close(qdd0, ref["qdd0"], f"qdd0, {at}")
        close(system.contact_jacobian(q), ref["jc"], f"contact_jacobian, {at}")
        terms = system.terms(q, qd)
        for name, key in [
            ("mass_matrix", "mass"),
            ("contact_jacobian", "jc"),
            ("sliding_jacobian", "jt"),
            ("constraint_drift", "gamma"),
            ("residual", "residual"),
            ("residual_rate", "residual_rate"),
            ("sliding_speed", "sliding_speed"),
        ]:
            close(getattr(terms, name), ref[key], f"terms.{name}, {at}")
        checked += 1
    assert checked >= 20


# ---- the algebra ----------------------------------------------------------------------------


@pytest.mark.parametrize("actuation", ["torque", "current", "voltage"])
@pytest.mark.parametrize("solver", ["structured", "general"])
def test_reaction_coefficients_augmented_matrix_and_constrained_map(
    actuation: str, solver: str
) -> None:
    system = elbow_system(actuation, friction=0.1, solver=solver)
    reference = elbow_system(actuation, friction=0.1)
    rng = np.random.default_rng(7)
    km = system.motor_torque_constants
    for q, qd, u in on_plane_states(4300, 20):
        current = rng.uniform(-2.0, 2.0, 4)
        fd = system.forward_dynamics(q, qd, u, current)
        close(fd.qdd, reference.forward_dynamics(q, qd, u, current).qdd, "solvers agree")
        tau = {"torque": u, "current": km * u, "voltage": km * current}[actuation]
        close(fd.tau, tau, "tau")
        a, bt = system.reaction_coefficients(q, qd)
        assert a.shape == (1,) and bt.shape == (1, 4)
        close(fd.f_n, a - bt @ tau, "f_n = a − bᵀτ")
        m, c = system.augmented_matrix(q, qd, u, current)
        n = system.augmented_dim
        assert m.shape == (n, n) and c.shape == (n,)
        x = np.linalg.solve(m, c)
        close(x[:4], fd.qdd, "augmented: qdd")
        close(x[4:5], fd.f_n, "augmented: f_n")
        if actuation == "voltage":
            close(x[5:], fd.di_dt, "augmented: di/dt")
            close(fd.di_dt, (u - R * current - KM * qd) / L, "L di/dt = v − R i − K_m q̇")
        else:
            close(fd.di_dt, np.zeros(4), "di/dt")
        qmap, qdd0 = system.constrained_map(q, qd)
        close(qmap @ tau + qdd0, fd.qdd, "qdd = Q τ + qdd0")
        terms = system.terms(q, qd)
        close(terms.a, a, "terms.a")
        close(terms.bT, bt, "terms.bT")
        close(terms.contact_jacobian @ fd.qdd, terms.constraint_drift, "J_c qdd = γ")
        close(
            terms.mass_matrix @ fd.qdd + terms.nonlinear_effects,
            tau + terms.contact_force_map.T @ fd.f_n,
            "M̃ q̈ + n = τ + Wᵀ f_n",
        )
        mc = terms.contact_jacobian @ np.linalg.solve(terms.mass_matrix, terms.contact_force_map.T)
        close(terms.contact_matrix, mc, "m_c = J_c M̃⁻¹ Wᵀ")


def test_augmented_matrix_defaults_and_structure() -> None:
    system = elbow_system("voltage", friction=0.0)
    m, c = system.augmented_matrix(Q0, np.zeros(4))
    assert m.shape == (9, 9) and c.shape == (9,)
    mass = bracing.Model.paper_arm().mass_matrix(Q0, armature=True)
    close(m[:4, :4], mass, "M̃ block")
    close(m[5:, 5:], np.diag(np.full(4, L)), "L block")
    close(m[:4, 4], -m[4, :4], "symmetric contact columns without friction")
    close(c[5:], np.zeros(4), "v − R i − K_m q̇ at rest with zero inputs")


def test_free_arm_has_no_contacts() -> None:
    model = bracing.Model.paper_arm()
    system = bracing.BracedSystem(model)
    assert system.contact_count == 0 and system.state_dim == 8 and system.augmented_dim == 4
    fd = system.forward_dynamics(Q0, np.zeros(4), np.zeros(4))
    assert fd.f_n.shape == (0,)
    close(model.mass_matrix(Q0) @ fd.qdd + model.gravity_torques(Q0), np.zeros(4), "free fall")
    a, bt = system.reaction_coefficients(Q0, np.zeros(4))
    assert a.shape == (0,) and bt.shape == (0, 4)


def test_control_sets_the_force_exactly() -> None:
    sc = bracing.Scenario.paper()
    system = sc.braced_system()
    assert isinstance(sc.controller, bracing.BracingSpec)
    for q, qd, _ in on_plane_states(4400, 10):
        u = system.control(sc.controller, 1.5, q, qd)
        close(system.forward_dynamics(q, qd, u).f_n, [30.0], "f_n = f_nd", 1e-9)


# ---- against the core's simulation --------------------------------------------------------


def test_recorded_samples_equal_forward_dynamics() -> None:
    """A run records, at each sample, the solve with that sample's input: the same numbers
    BracedSystem.forward_dynamics gives at the recorded state (bit for bit)."""
    actuations: list[Any] = ["current", "voltage"]
    for actuation in actuations:
        sc = bracing.Scenario.paper()
        sc.actuation = actuation
        sc.simulation.duration = 0.5
        result = sc.run()
        system = sc.braced_system()
        for k in range(0, len(result), 17):
            current = result.current[k] if actuation == "voltage" else None
            fd = system.forward_dynamics(result.q[k], result.qd[k], result.input[k], current)
            np.testing.assert_array_equal(fd.f_n, result.f_n[k])
            np.testing.assert_array_equal(fd.tau, result.tau[k])
            np.testing.assert_array_equal(fd.f_t, result.f_t[k])
            terms = system.terms(result.q[k], result.qd[k])
            np.testing.assert_array_equal(terms.residual, result.residual[k])
            np.testing.assert_array_equal(terms.sliding_speed, result.sliding_speed[k])
            hand = system.model.point_position(result.q[k], "hand")
            np.testing.assert_allclose(hand, result.points["hand"][k], rtol=0, atol=1e-15)


# ---- the object -----------------------------------------------------------------------------


def test_description_and_motor_constants() -> None:
    system = elbow_system("voltage", friction=0.1, baumgarte=(40.0, 400.0))
    assert system.dof == 4 and system.contact_count == 1 and system.state_dim == 12
    assert system.actuation == "voltage" and system.settings.solver == "structured"
    assert (
        system.settings.baumgarte == bracing.Baumgarte(40.0, 400.0)
        and system.settings.friction_regularization == 0.01
    )
    assert system.contact_names == ["elbow_on_table"]
    np.testing.assert_array_equal(system.friction, [0.1])
    assert system.contacts == [
        bracing.ContactSpec(
            "elbow", bracing.Plane(), friction=0.1, name="elbow_on_table", bilateral=True
        )
    ]
    np.testing.assert_allclose(system.motor_torque_constants, np.full(4, KM), rtol=1e-15)
    np.testing.assert_allclose(system.motor_armature, np.full(4, JM), rtol=1e-15)
    np.testing.assert_allclose(system.total_damping, np.full(4, D + DMJ), rtol=1e-15)
    np.testing.assert_array_equal(system.resistances, np.full(4, R))
    np.testing.assert_array_equal(system.inductances, np.full(4, L))
    assert np.all(np.isinf(system.voltage_limits)) and np.all(np.isinf(system.current_limits))
    torque = elbow_system("torque")
    np.testing.assert_array_equal(torque.motor_torque_constants, np.zeros(4))
    np.testing.assert_array_equal(torque.total_damping, np.full(4, D))
    assert system.model == bracing.Model.paper_arm()
    assert repr(system) == (
        "<bracing.BracedSystem 'paper_arm': dof=4, contacts=['elbow_on_table'], "
        'actuation="voltage">'
    )


def test_contacts_as_dicts_and_spheres() -> None:
    model = bracing.Model.paper_arm()
    sphere = bracing.Sphere((0.0, 1.0, 0.5), 0.3, inside=True)
    spec = bracing.ContactSpec("hand", sphere, friction=0.2)
    a = bracing.BracedSystem(model, [spec], "torque")
    b = bracing.BracedSystem(model, [spec.to_dict()], "torque")
    # An empty name becomes the point's name.
    named = bracing.ContactSpec("hand", sphere, friction=0.2, name="hand")
    assert a.contacts == b.contacts == [named]
    assert a.contact_names == ["hand"]
    q, qd = Q0, np.full(4, 0.3)
    np.testing.assert_array_equal(
        a.forward_dynamics(q, qd, np.ones(4)).qdd, b.forward_dynamics(q, qd, np.ones(4)).qdd
    )


def test_pickle_and_results_protocol() -> None:
    system = elbow_system("current", friction=0.2, baumgarte=(1.0, 2.0), solver="general")
    q, qd, u = next(on_plane_states(4500, 1))
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        clone = pickle.loads(pickle.dumps(system, protocol=protocol))
        assert repr(clone) == repr(system) and clone.settings.baumgarte == bracing.Baumgarte(
            1.0, 2.0
        )
        assert clone.settings.solver == "general" and clone.contacts == system.contacts
        np.testing.assert_array_equal(
            clone.forward_dynamics(q, qd, u).qdd, system.forward_dynamics(q, qd, u).qdd
        )
    fd = system.forward_dynamics(q, qd, u)
    qdd, f_n, f_t, di_dt, tau = fd
    assert len(fd) == 5 and qdd is fd.qdd and tau is fd.tau
    assert set(fd.to_dict()) == {"qdd", "f_n", "f_t", "di_dt", "tau", "input"}
    again = pickle.loads(pickle.dumps(fd))
    for name, value in fd.to_dict().items():
        np.testing.assert_array_equal(getattr(again, name), value)
    assert repr(fd).startswith("ForwardDynamics(qdd=array([")
    for out in (qdd, f_n, f_t, di_dt, system.reaction_coefficients(q, qd)[1]):
        assert out.dtype == np.float64 and out.flags.c_contiguous and out.flags.writeable


# The pushed block of the contact tests, shared with the Rust tests.
BLOCK_TOML = (ROOT / "tests" / "models" / "block.toml").read_text()


def test_contact_state_of_a_pushed_block() -> None:
    # A block (carriage 0.5 kg along y, block 1 kg along z) on the table z = 0, μ_k = 0.3,
    # μ_s = 0.5: pushed along y by F it sticks (f_t = −F, margin μ_s m g − |F|) below
    # μ_s m g and slides (f_t folded into the normal row: zero tangential coefficients) above.
    model = bracing.Model.from_toml(BLOCK_TOML)
    spec = bracing.ContactSpec("foot", bracing.Plane(), friction=0.3, static_friction=0.5)
    system = bracing.BracedSystem(model, [spec], "torque", settings={"friction_model": "coulomb"})
    q, qd, g = np.zeros(2), np.zeros(2), 9.81
    st = system.contact_state(q, qd, np.array([2.0, 0.0]))
    assert st["modes"] == ["sticking"]
    tau = np.array([2.0, 0.0])
    np.testing.assert_allclose(st["f_n"], [g], rtol=1e-12)
    np.testing.assert_allclose(st["a"] - st["bT"] @ tau, st["f_n"], rtol=1e-12)
    f_t = st["a_t"] - st["bT_t"] @ tau
    np.testing.assert_allclose(f_t, st["f_t"], atol=1e-12)
    world = st["tangent_basis"].T @ st["f_t"]
    np.testing.assert_allclose(world, [0.0, -2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(st["friction_margins"], [0.5 * g - 2.0], rtol=1e-12)
    assert st["tangent_basis"].shape == (2, 3) and st["bT_t"].shape == (2, 2)
    st = system.contact_state(q, qd, np.array([6.0, 0.0]))
    assert st["modes"] == ["sliding"]
    np.testing.assert_allclose(st["f_n"], [g], rtol=1e-12)
    assert np.all(st["a_t"] == 0.0) and np.all(st["f_t"] == 0.0)
    assert st["friction_margins"][0] == 0.0 and st["impact_energy"] == 0.0
    st = system.contact_state(q, qd, np.array([0.0, 12.0]))
    assert st["modes"] == ["open"]
    assert st["f_n"][0] == 0.0
