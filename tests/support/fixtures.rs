//! Seeded generators, the test models, contacts, braced systems, settings and initial states,
//! reference files and temporary folders.

use bracing::contact::{Plane, SurfaceSpec};
use bracing::model::{ModelSpec, PAPER_INITIAL_Q};
use bracing::sim::{InitialCurrent, InitialState, PullPolicy, SampleMode, SimulationSettings};
use bracing::{Actuation, BracedSystem, Contact, ContactSpec, Data, Model, SystemSettings};
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::path::PathBuf;

// --- Random numbers ---------------------------------------------------------------------------

/// A reproducible random-number generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` values drawn uniformly from `lo..hi` (half open).
pub fn random(rng: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

/// Joint positions, velocities and accelerations `(q, q̇, q̈)`.
pub type JointState = (Vec<f64>, Vec<f64>, Vec<f64>);

/// A random state `(q, q̇, q̈)`: q in [−π, π], q̇ in [−2, 2], q̈ in [−5, 5] (uniform, per entry).
pub fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> JointState {
    let n = model.dof();
    let q = (0..n).map(|_| rng.random_range(-PI..=PI)).collect();
    let qd = (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect();
    let qdd = (0..n).map(|_| rng.random_range(-5.0..=5.0)).collect();
    (q, qd, qdd)
}

// --- Files ------------------------------------------------------------------------------------

/// Path of a file of this package.
pub fn package_path(relative: &str) -> String {
    format!("{}/{relative}", env!("CARGO_MANIFEST_DIR"))
}

/// The text of the Pinocchio reference file `pinocchio_{name}.json`: from `BRACING_PINOCCHIO_DIR`
/// when set (`./test.sh` regenerates the files live into `target/pinocchio/`), otherwise the
/// committed copy in `tests/fixtures/`.
pub fn pinocchio_reference(name: &str) -> String {
    let dir = std::env::var_os("BRACING_PINOCCHIO_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures"));
    let path = dir.join(format!("pinocchio_{name}.json"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An empty temporary folder `bracing-test-{tag}-{process id}` (emptied if it exists).
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bracing-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// --- Models -----------------------------------------------------------------------------------

/// The 7-joint spatial test arm, `models/spatial7.toml`.
pub fn spatial7() -> Model {
    Model::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/models/spatial7.toml"))
        .expect("models/spatial7.toml is valid")
}

/// The branching test tree, `tests/models/tree.toml`.
pub fn tree() -> Model {
    Model::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/tree.toml"
    ))
    .expect("tests/models/tree.toml is valid")
}

/// The three test models with their names: the paper arm, spatial7 and tree.
pub fn all_models() -> Vec<(&'static str, Model)> {
    vec![
        ("paper_arm", Model::paper_arm()),
        ("spatial7", spatial7()),
        ("tree", tree()),
    ]
}

/// The test models ([`all_models`]), each with fresh [`Data`] and its own generator, seeded
/// `seed + i` for the model at place i (0, 1, 2) of the list.
pub fn seeded_models(seed: u64) -> Vec<(&'static str, Model, Data, ChaCha8Rng)> {
    all_models()
        .into_iter()
        .enumerate()
        .map(|(i, (name, model))| {
            let data = model.create_data();
            (name, model, data, rng(seed + i as u64))
        })
        .collect()
}

/// The paper arm's description with every joint's damping replaced by `damping` and, when
/// `motors` is false, the motors removed.
pub fn paper_spec(damping: f64, motors: bool) -> ModelSpec {
    let mut spec = Model::paper_arm().spec().clone();
    for link in &mut spec.links {
        link.joint.damping = damping;
        if !motors {
            link.joint.motor = None;
        }
    }
    spec
}

/// The paper arm with joint damping `damping` (the paper's is 2.9), with or without motors.
pub fn paper_arm(damping: f64, motors: bool) -> Model {
    Model::new(paper_spec(damping, motors)).expect("edited paper arm is valid")
}

// --- Contacts and braced systems --------------------------------------------------------------

/// A plane contact `n̂·r = offset` of a named point.
pub fn plane_contact(
    name: &str,
    point: &str,
    normal: [f64; 3],
    offset: f64,
    friction: f64,
) -> ContactSpec {
    ContactSpec {
        name: name.into(),
        point: point.into(),
        surface: SurfaceSpec::Plane(Plane { normal, offset }),
        friction,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    }
}

/// The elbow held on the plane z = 0 (the paper's table), friction `friction`.
pub fn elbow_on_table(friction: f64) -> ContactSpec {
    plane_contact("elbow_on_table", "elbow", [0.0, 0.0, 1.0], 0.0, friction)
}

/// A braced system of `model` with the given contacts and actuation (default settings).
pub fn braced(model: Model, specs: &[ContactSpec], actuation: Actuation) -> BracedSystem {
    braced_with(
        model,
        specs,
        actuation,
        SystemSettings {
            friction_model: bracing::FrictionModel::Regularized,
            ..Default::default()
        },
    )
}

/// A braced system of `model` with the given contacts, actuation and settings.
pub fn braced_with(
    model: Model,
    specs: &[ContactSpec],
    actuation: Actuation,
    settings: SystemSettings,
) -> BracedSystem {
    let contacts = specs
        .iter()
        .map(|c| Contact::new(&model, c).expect("valid contact"))
        .collect();
    BracedSystem::with_settings(model, contacts, actuation, settings).expect("valid system")
}

/// `model` with its elbow on the table z = 0 ([`elbow_on_table`]), friction `friction`
/// (default settings).
pub fn on_table(model: Model, friction: f64, actuation: Actuation) -> BracedSystem {
    braced(model, &[elbow_on_table(friction)], actuation)
}

// --- Simulation settings and states -----------------------------------------------------------

/// Settings with the given step, duration and sampling; pulling contacts continue.
pub fn settings(dt: f64, duration: f64, sample: SampleMode) -> SimulationSettings {
    SimulationSettings {
        dt,
        duration,
        sample,
        on_pull: PullPolicy::Continue,
        pull_tolerance: 1e-9,
        ..Default::default()
    }
}

/// [`settings`] for a [`moving_start`]: its contacts start moving off their surfaces, which
/// the run then keeps (Ċ constant), so the initial rate check is off.
pub fn moving_settings(dt: f64, duration: f64, sample: SampleMode) -> SimulationSettings {
    SimulationSettings {
        initial_rate_tolerance: f64::INFINITY,
        ..settings(dt, duration, sample)
    }
}

/// An initial state with zero initial currents.
pub fn initial(q: &[f64], qd: &[f64]) -> InitialState {
    InitialState {
        q: q.to_vec(),
        qd: qd.to_vec(),
        current: InitialCurrent::Zero,
    }
}

/// The paper's q0 (`PAPER_INITIAL_Q`) moving at q̇ = (0.05, −0.1, 0.2, −0.1) rad/s, the initial
/// currents from the controller. The velocity is not tangent to the contacts (Ċ ≠ 0): run it
/// with [`moving_settings`].
pub fn moving_start() -> InitialState {
    InitialState {
        q: PAPER_INITIAL_Q.to_vec(),
        qd: vec![0.05, -0.1, 0.2, -0.1],
        current: InitialCurrent::Controller,
    }
}

/// The contact Jacobian J_c (p × s) of `system` at `q`.
pub fn contact_jacobian(system: &BracedSystem, q: &[f64]) -> DMatrix<f64> {
    let mut sd = system.create_data();
    let zeros = vec![0.0; system.dof()];
    system.prepare(&mut sd, q, &zeros).expect("prepare");
    sd.contact_jacobian().clone()
}

/// Projects `v` onto the null space of `J` (rows of J need not be orthogonal):
/// `v − Jᵀ (J Jᵀ)⁻¹ J v`.
pub fn project_null(j: &DMatrix<f64>, v: &[f64]) -> Vec<f64> {
    let v = DVector::from_column_slice(v);
    let jjt = j * j.transpose();
    let lambda = jjt.lu().solve(&(j * &v)).expect("J has full row rank");
    (v - j.transpose() * lambda).as_slice().to_vec()
}

/// A random velocity of `scale` (rad/s per entry, uniform in ±scale) tangent to the contacts of
/// `system` at `q` (J_c q̇ = 0), using the system's own contact Jacobian.
pub fn tangent_velocity(
    system: &BracedSystem,
    q: &[f64],
    scale: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let v = random(rng, system.dof(), -scale, scale);
    project_null(&contact_jacobian(system, q), &v)
}

/// A configuration of the paper arm with the elbow on the table (z = 0) at y = −2l sin q1,
/// q1 ∈ [−0.35π, −0.1π], links 3–4 at least `min_sin_q4` from aligned (|sin q4| ≥ it).
pub fn plane_configuration(rng: &mut ChaCha8Rng, min_sin_q4: f64) -> Vec<f64> {
    loop {
        let q1 = rng.random_range(-0.35 * PI..-0.1 * PI);
        // Elbow height l (cos q1 + cos(q1 + q2)) = 0 on the paper's branch q1 + q2 = −π − q1.
        let q2 = -PI - 2.0 * q1;
        let q3 = rng.random_range(0.5 * PI..1.1 * PI);
        let q4 = rng.random_range(-0.8 * PI..-0.1 * PI);
        if q4.sin().abs() >= min_sin_q4 {
            return vec![q1, q2, q3, q4];
        }
    }
}

/// A chain of prismatic joints from the world, one link per `(name, axis, mass)` in order
/// (centre of mass at the joint; inertia 0.01·1 kg·m², or 0 for a massless carriage), gravity
/// −9.81 along z, and the point `point` at the last link's origin: the point masses and blocks
/// of the contact tests.
pub fn prismatic_chain(name: &str, joints: &[(&str, [f64; 3], f64)], point: &str) -> Model {
    let mut toml = format!("name = \"{name}\"\ngravity = [0.0, 0.0, -9.81]\n");
    for (link, axis, mass) in joints {
        let i = if *mass > 0.0 { 0.01 } else { 0.0 };
        toml += &format!(
            "[[links]]\nname = \"{link}\"\n[links.joint]\ntype = \"prismatic\"\n\
             axis = {axis:?}\n[links.inertial]\nmass = {mass:?}\ncom = [0.0, 0.0, 0.0]\n\
             inertia = {{ ixx = {i:?}, iyy = {i:?}, izz = {i:?} }}\n"
        );
    }
    let last = joints.last().expect("at least one joint").0;
    toml +=
        &format!("[[points]]\nname = \"{point}\"\nlink = \"{last}\"\nposition = [0.0, 0.0, 0.0]\n");
    Model::from_toml_str(&toml).unwrap()
}

/// A block on two prismatic joints: y (carriage 0.5 kg), then z (block 1 kg), point `foot` at
/// the block (the pushed block of the contact tests), `tests/models/block.toml`.
pub fn block_model() -> Model {
    Model::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/models/block.toml"
    ))
    .expect("tests/models/block.toml is valid")
}
