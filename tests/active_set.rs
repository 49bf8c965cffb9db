//! The exact active set (open / sticking / sliding per contact) against hand-solved cases: a
//! block pushed on a plane (stick, the static band where sticking is kept, slide from rest in
//! either direction), a rod lying on the table on two contacts (both sticking, their common
//! tangential force split by their friction capacities; both sliding; one end lifting off
//! under a torque), Painlevé's rod (no consistent mode: the typed error naming the contact;
//! with the end pulled up, the sliding solution with m_c < 0 is not taken and it opens), and a
//! point mass on a plane (sliding from rest along the force in 3-D; a turning sliding
//! direction against the Coulomb ODE integrated independently).

mod support;
use support::{block_model, prismatic_chain};

use bracing::{
    Actuation, BracedSystem, Contact, ContactMode, ContactSpec, Error, FrictionModel, Model,
    SystemSettings,
};

const G: f64 = 9.81;

fn table(point: &str, friction: f64, static_friction: f64) -> ContactSpec {
    ContactSpec {
        name: point.to_string(),
        point: point.to_string(),
        surface: bracing::contact::SurfaceSpec::Plane(bracing::contact::Plane {
            normal: [0.0, 0.0, 1.0],
            offset: 0.0,
        }),
        friction,
        static_friction: Some(static_friction),
        restitution: 0.0,
        bilateral: false,
    }
}

fn coulomb(model: Model, contacts: Vec<Contact>) -> BracedSystem {
    BracedSystem::with_settings(
        model,
        contacts,
        Actuation::Torque,
        SystemSettings {
            friction_model: FrictionModel::Coulomb,
            ..Default::default()
        },
    )
    .unwrap()
}

/// A rod of mass m = 2 kg, inertia I = 0.06 kg·m² about its centre (x axis), free in the
/// y–z plane: massless carriages along y and z, then the rod's rotation about x at its
/// centre. Points `left` and `right` at ∓l (l = 0.3 m) along the rod.
fn rod_model() -> Model {
    Model::from_toml_str(
        r#"
name = "rod"
gravity = [0.0, 0.0, -9.81]
[[links]]
name = "cy"
[links.joint]
type = "prismatic"
axis = [0.0, 1.0, 0.0]
[links.inertial]
mass = 0.0
com = [0.0, 0.0, 0.0]
inertia = { ixx = 0.0, iyy = 0.0, izz = 0.0 }
[[links]]
name = "cz"
[links.joint]
type = "prismatic"
axis = [0.0, 0.0, 1.0]
[links.inertial]
mass = 0.0
com = [0.0, 0.0, 0.0]
inertia = { ixx = 0.0, iyy = 0.0, izz = 0.0 }
[[links]]
name = "rod"
[links.joint]
type = "revolute"
axis = [1.0, 0.0, 0.0]
[links.inertial]
mass = 2.0
com = [0.0, 0.0, 0.0]
inertia = { ixx = 0.06, iyy = 0.06, izz = 0.001 }
[[points]]
name = "left"
link = "rod"
position = [0.0, -0.3, 0.0]
[[points]]
name = "right"
link = "rod"
position = [0.0, 0.3, 0.0]
"#,
    )
    .unwrap()
}

const ROD_M: f64 = 2.0;
const ROD_I: f64 = 0.06;
const ROD_L: f64 = 0.3;

/// Prepares, selects the modes with input `u` and returns them with every consistent
/// assignment.
fn modes_at(
    system: &BracedSystem,
    sd: &mut bracing::SystemData,
    q: &[f64],
    qd: &[f64],
    u: &[f64],
) -> (Vec<ContactMode>, Vec<Vec<ContactMode>>) {
    system.prepare(sd, q, qd).unwrap();
    let all = system.consistent_modes(sd, u, None).unwrap();
    system.update_modes(sd, u, None).unwrap();
    (sd.contact_modes().to_vec(), all)
}

#[test]
fn pushed_block_sticks_keeps_sticking_in_the_static_band_and_slides_from_rest() {
    let (mu_s, mu_k) = (0.5, 0.3);
    let (my, n) = (1.5, G);
    let model = block_model();
    let contact = Contact::new(&model, &table("foot", mu_k, mu_s)).unwrap();
    let system = coulomb(model, vec![contact]);
    let mut sd = system.create_data();
    use ContactMode::{Sliding, Sticking};
    // F < μ_k N: only sticking (sliding from rest would decelerate: (F − μ_k N)/m_y < 0).
    let (modes, all) = modes_at(&system, &mut sd, &[0.0, 0.0], &[0.0, 0.0], &[2.0, 0.0]);
    assert_eq!(all, vec![vec![Sticking]]);
    assert_eq!(modes, vec![Sticking]);
    assert!((sd.tangential_forces().norm() - 2.0).abs() < 1e-12);
    assert!(sd.qdd()[0].abs() < 1e-12);
    // μ_k N ≤ F ≤ μ_s N: sticking and sliding are both consistent; sticking is kept.
    let (modes, all) = modes_at(&system, &mut sd, &[0.0, 0.0], &[0.0, 0.0], &[4.0, 0.0]);
    assert_eq!(all, vec![vec![Sticking], vec![Sliding]]);
    assert_eq!(modes, vec![Sticking]);
    assert!((sd.friction_margins()[0] - (mu_s * n - 4.0)).abs() < 1e-12);
    // F > μ_s N, either way: sliding along F, ÿ = (F − μ_k N sign F)/m_y, f_n = N.
    for f in [6.0, -6.0] {
        let (modes, all) = modes_at(&system, &mut sd, &[0.0, 0.0], &[0.0, 0.0], &[f, 0.0]);
        assert_eq!(all, vec![vec![Sliding]], "F = {f}");
        assert_eq!(modes, vec![Sliding]);
        let expect = (f - mu_k * n * f.signum()) / my;
        assert!(
            (sd.qdd()[0] - expect).abs() < 1e-12,
            "ÿ {} vs {expect}",
            sd.qdd()[0]
        );
        assert!(sd.qdd()[1].abs() < 1e-12);
        assert!((sd.normal_forces()[0] - n).abs() < 1e-12);
        assert!((sd.friction_forces()[0] - mu_k * n).abs() < 1e-12);
    }
    // Pulled up harder than its weight: only open.
    let (modes, all) = modes_at(&system, &mut sd, &[0.0, 0.0], &[0.0, 0.0], &[1.0, 12.0]);
    assert_eq!(all, vec![vec![ContactMode::Open]]);
    assert_eq!(modes, vec![ContactMode::Open]);
}

fn rod_system(mu_k: f64, mu_s: f64) -> BracedSystem {
    let model = rod_model();
    let contacts = ["left", "right"]
        .iter()
        .map(|p| Contact::new(&model, &table(p, mu_k, mu_s)).unwrap())
        .collect();
    coulomb(model, contacts)
}

#[test]
fn rod_on_two_contacts_sticks_slides_and_lifts_one_end() {
    use ContactMode::{Open, Sliding, Sticking};
    let (mu_k, mu_s) = (0.2, 0.4);
    let system = rod_system(mu_k, mu_s);
    let mut sd = system.create_data();
    let (q, qd) = ([0.0; 3], [0.0; 3]);
    let w = ROD_M * G;
    // Pushed along y below μ_s m g: both stick, f_n = mg/2 each, and the common tangential
    // force F (their y rows are the same) splits in proportion to μ_s f_n: evenly.
    let (modes, all) = modes_at(&system, &mut sd, &q, &qd, &[3.0, 0.0, 0.0]);
    assert_eq!(all, vec![vec![Sticking, Sticking]]);
    assert_eq!(modes, vec![Sticking, Sticking]);
    for i in 0..2 {
        assert!((sd.normal_forces()[i] - w / 2.0).abs() < 1e-12);
        let ft = sd.tangential_forces();
        let along_y =
            ft[2 * i] * sd.tangent_basis(i)[0][1] + ft[2 * i + 1] * sd.tangent_basis(i)[1][1];
        assert!(
            (along_y + 1.5).abs() < 1e-12,
            "contact {i}: f_t,y = {along_y}"
        );
    }
    assert!(sd.qdd().norm() < 1e-12);
    // The coefficients under these modes: f_n = a − bᵀτ, and f_t = a_t − b_tᵀτ carrying the
    // common force −F on the first kept y row (the split is in tangential_forces).
    let tau = [3.0, 0.0, 0.0];
    let c = sd.coefficients();
    assert_eq!(c.modes, &[Sticking, Sticking]);
    let row = |a: &nalgebra::DVector<f64>, b: &nalgebra::DMatrix<f64>, k: usize| {
        a[k] - (0..3).map(|j| b[(k, j)] * tau[j]).sum::<f64>()
    };
    for i in 0..2 {
        assert!((row(c.a, c.bt, i) - w / 2.0).abs() < 1e-12);
    }
    let total_y: f64 = (0..4)
        .map(|k| row(c.at, c.btt, k) * sd.tangent_basis(k / 2)[k % 2][1])
        .sum();
    assert!(
        (total_y + 3.0).abs() < 1e-12,
        "common tangential force {total_y}"
    );
    // Pushed above μ_s m g: both slide from rest, ÿ = (F − μ_k m g)/m.
    let f = 10.0;
    let (modes, all) = modes_at(&system, &mut sd, &q, &qd, &[f, 0.0, 0.0]);
    assert_eq!(all, vec![vec![Sliding, Sliding]]);
    assert_eq!(modes, vec![Sliding, Sliding]);
    assert!((sd.qdd()[0] - (f - mu_k * w) / ROD_M).abs() < 1e-12);
    assert!(sd.qdd()[1].abs() < 1e-12 && sd.qdd()[2].abs() < 1e-12);
    for i in 0..2 {
        assert!((sd.normal_forces()[i] - w / 2.0).abs() < 1e-12);
    }
    // A torque τ > m g l about x lifts the right end (both closed it would need
    // f_right = mg/2 − τ/(2l) < 0): the right contact opens and the left one alone holds,
    // sticking (nothing pushes along y), with f_l (1/m + l²/I) = g + l τ/I, and the right end
    // accelerating up: z̈ + l θ̈ > 0.
    let tau = 1.5 * w * ROD_L;
    let (modes, all) = modes_at(&system, &mut sd, &q, &qd, &[0.0, 0.0, tau]);
    assert_eq!(all, vec![vec![Sticking, Open]]);
    assert_eq!(modes, vec![Sticking, Open]);
    let fl = (G + ROD_L * tau / ROD_I) / (1.0 / ROD_M + ROD_L * ROD_L / ROD_I);
    assert!(
        (sd.normal_forces()[0] - fl).abs() < 1e-12,
        "{} vs {fl}",
        sd.normal_forces()[0]
    );
    assert_eq!(sd.normal_forces()[1], 0.0);
    let (zdd, thdd) = (sd.qdd()[1], sd.qdd()[2]);
    assert!((zdd - (-G + fl / ROD_M)).abs() < 1e-12);
    assert!((thdd - (tau - ROD_L * fl) / ROD_I).abs() < 1e-10);
    assert!(zdd + ROD_L * thdd > 0.0, "the right end rises");
}

/// Painlevé's rod: tilted by θ, its lower end on the table sliding along −y (the end leading,
/// the rod leaning back). With the end at r = (0, −l cos θ, −l sin θ) from the centre and the
/// friction force +μ_k f_n along y, the end's normal acceleration is `w = q₀ + m_c f_n` with
/// `m_c = 1/m + l² cos θ (cos θ − μ_k sin θ)/I`: negative once μ_k > cot θ. With the free
/// acceleration q₀ < 0 no mode is consistent (the typed error naming the contact); with
/// q₀ > 0 sliding with f_n = −q₀/m_c > 0 solves the LCP too, but has m_c ≤ 0 and is not
/// taken: the contact opens.
#[test]
fn painleve_rod_is_a_typed_error_or_opens() {
    let (mu_k, theta) = (2.0f64, 0.9f64);
    let model = rod_model();
    let contact = Contact::new(&model, &table("left", mu_k, mu_k)).unwrap();
    let system = coulomb(model, vec![contact]);
    let mut sd = system.create_data();
    let (l, m, i) = (ROD_L, ROD_M, ROD_I);
    // The left end at (y − l cos θ, z − l sin θ): on the table.
    let q = [0.0, l * theta.sin(), theta];
    let m_c = 1.0 / m + l * l * theta.cos() * (theta.cos() - mu_k * theta.sin()) / i;
    assert!(m_c < 0.0, "Painlevé needs m_c < 0: {m_c}");
    let qd = [-1.0, 0.0, 0.0];
    // Free normal acceleration of the end (θ̇ = 0): z̈ − l cos θ θ̈ = −g − l cos θ τ_θ/I.
    let free = |tau: f64| -G - l * theta.cos() * tau / i;
    system.prepare(&mut sd, &q, &qd).unwrap();
    assert!((sd.constraint_residual()[0]).abs() < 1e-15);
    let err = system
        .update_modes(&mut sd, &[0.0, 0.0, 0.0], None)
        .unwrap_err();
    match &err {
        Error::InconsistentContact { contact, .. } => assert_eq!(contact, "left"),
        e => panic!("expected InconsistentContact, got {e:?}"),
    }
    system.prepare(&mut sd, &q, &qd).unwrap();
    assert!(
        system
            .consistent_modes(&mut sd, &[0.0; 3], None)
            .unwrap()
            .is_empty()
    );
    // A torque that lifts the end: q₀ = g > 0.
    let tau = -2.0 * G * i / (l * theta.cos());
    let q0 = free(tau);
    assert!((q0 - G).abs() < 1e-12);
    system.prepare(&mut sd, &q, &qd).unwrap();
    let all = system
        .consistent_modes(&mut sd, &[0.0, 0.0, tau], None)
        .unwrap();
    assert_eq!(all, vec![vec![ContactMode::Open]]);
    system
        .update_modes(&mut sd, &[0.0, 0.0, tau], None)
        .unwrap();
    assert_eq!(sd.contact_modes(), &[ContactMode::Open]);
    let qdd = sd.qdd();
    let w = qdd[1] - l * theta.cos() * qdd[2];
    assert!(
        (w - q0).abs() < 1e-12,
        "the end accelerates up at q₀: {w} vs {q0}"
    );
    // The sliding solution the LCP also has: f_n = −q₀/m_c > 0 with w = 0.
    assert!(-q0 / m_c > 0.0);
}

/// A point mass m = 1 kg on three prismatic joints x, y, z (massless carriages): its
/// Delassus matrix is the identity, isotropic in the table's tangent plane.
fn point_model() -> Model {
    prismatic_chain(
        "point",
        &[
            ("cx", [1.0, 0.0, 0.0], 0.0),
            ("cy", [0.0, 1.0, 0.0], 0.0),
            ("mass", [0.0, 0.0, 1.0], 1.0),
        ],
        "foot",
    )
}

/// From rest in the 2-D tangent plane: a horizontal force F at an angle, |F| > μ_s m g,
/// slides the mass along F (opposite the friction), ẍ = (|F| − μ_k m g) F̂/m; below μ_s m g
/// it sticks with f_t = −F.
#[test]
fn a_point_mass_starts_sliding_along_the_force_in_3d() {
    use ContactMode::{Sliding, Sticking};
    let (mu_k, mu_s) = (0.3, 0.5);
    let model = point_model();
    let contact = Contact::new(&model, &table("foot", mu_k, mu_s)).unwrap();
    let system = coulomb(model, vec![contact]);
    let mut sd = system.create_data();
    let (q, qd) = ([0.0; 3], [0.0; 3]);
    for (fx, fy) in [(3.0, 4.0), (-1.2, 5.5), (0.0, -6.0)] {
        let f = f64::hypot(fx, fy);
        assert!(f > mu_s * G);
        let (modes, all) = modes_at(&system, &mut sd, &q, &qd, &[fx, fy, 0.0]);
        assert_eq!(all, vec![vec![Sliding]], "F = ({fx}, {fy})");
        assert_eq!(modes, vec![Sliding]);
        let a = (f - mu_k * G) / f;
        assert!(
            (sd.qdd()[0] - a * fx).abs() < 1e-12,
            "ẍ {} vs {}",
            sd.qdd()[0],
            a * fx
        );
        assert!((sd.qdd()[1] - a * fy).abs() < 1e-12);
        assert!(sd.qdd()[2].abs() < 1e-12);
        assert!((sd.friction_forces()[0] - mu_k * G).abs() < 1e-12);
    }
    let (modes, _) = modes_at(&system, &mut sd, &q, &qd, &[2.4, -3.2, 0.0]);
    assert_eq!(modes, vec![Sticking]);
    let tb = [sd.tangent_basis(0)[0], sd.tangent_basis(0)[1]];
    let ft = sd.tangential_forces();
    let world = tb[0] * ft[0] + tb[1] * ft[1];
    assert!((world.x + 2.4).abs() < 1e-12 && (world.y - 3.2).abs() < 1e-12);
    assert!(sd.qdd().norm() < 1e-12);
}

/// Pushes with a constant joint force.
struct Constant(Vec<f64>);
impl bracing::control::Controller for Constant {
    fn control(
        &mut self,
        _: &bracing::control::State<'_>,
        _: &mut bracing::control::ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        u.copy_from_slice(&self.0);
        Ok(())
    }
}

/// Sliding in the tangent plane with a turning direction: the mass slides along x at 0.5 m/s
/// and is pushed along y by a constant F = 4 N > μ_k m g. Then `m v̇ = F − μ_k m g v/|v|`: the
/// sliding direction turns from x towards y without the speed reaching 0. The run is
/// compared with this ODE integrated here by RK4 at 1e-5 s (its own error ≈ 1e-18 m).
#[test]
fn sliding_in_the_tangent_plane_turns_as_the_coulomb_ode() {
    use bracing::sim::{InitialState, SimulationSettings};
    let mu_k = 0.3;
    let force = [0.0, 4.0];
    let model = point_model();
    let contact = Contact::new(&model, &table("foot", mu_k, mu_k)).unwrap();
    let system = coulomb(model, vec![contact]);
    let (dt, duration) = (0.001, 1.0);
    let settings = SimulationSettings {
        dt,
        duration,
        ..Default::default()
    };
    let initial = InitialState {
        q: vec![0.0, 0.0, 0.0],
        qd: vec![0.5, 0.0, 0.0],
        current: Default::default(),
    };
    let push = Constant(vec![force[0], force[1], 0.0]);
    let mut sim = bracing::Simulation::new(system, Box::new(push), settings, &initial).unwrap();
    sim.run().unwrap();
    let result = sim.into_result();
    assert!(
        result.events.iter().all(|e| !matches!(
            e.kind,
            bracing::sim::EventKind::Stick { .. } | bracing::sim::EventKind::LiftOff { .. }
        )),
        "{:?}",
        result.events
    );
    // The reference: y = (x, y, ẋ, ẏ).
    let c = mu_k * G;
    let f = |y: &[f64; 4]| {
        let s = y[2].hypot(y[3]);
        [y[2], y[3], force[0] - c * y[2] / s, force[1] - c * y[3] / s]
    };
    let mut y = [0.0, 0.0, 0.5, 0.0];
    let h = 1e-5;
    let per = (dt / h).round() as usize;
    let series = &result.series;
    let mut worst = 0.0f64;
    let mut min_speed = f64::INFINITY;
    for k in 0..series.t.len() {
        if k > 0 {
            for _ in 0..per {
                let k1 = f(&y);
                let k2 = f(&std::array::from_fn(|i| y[i] + 0.5 * h * k1[i]));
                let k3 = f(&std::array::from_fn(|i| y[i] + 0.5 * h * k2[i]));
                let k4 = f(&std::array::from_fn(|i| y[i] + h * k3[i]));
                for i in 0..4 {
                    y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            }
        }
        assert!((series.t[k] - k as f64 * dt).abs() < 1e-12);
        assert_eq!(series.contact_modes[k], 2.0, "sliding at {}", series.t[k]);
        for i in 0..2 {
            worst = worst.max((series.q[3 * k + i] - y[i]).abs());
            worst = worst.max((series.qd[3 * k + i] - y[2 + i]).abs());
        }
        assert!(series.q[3 * k + 2].abs() < 1e-12, "on the table");
        min_speed = min_speed.min(y[2].hypot(y[3]));
    }
    // The direction turned by more than 60° and the speed stayed away from 0.
    assert!(y[3].atan2(y[2]) > 60f64.to_radians(), "{y:?}");
    assert!(min_speed > 0.2, "{min_speed}");
    assert!(worst < 1e-10, "largest deviation from the ODE: {worst:e}");
}
