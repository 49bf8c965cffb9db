//! Contacts that make and break, against closed forms: a bouncing mass (touch-down times,
//! rebound speeds, accumulation, rest), a pushed block (stick, Coulomb slide, stick again),
//! impacts (energy), and the bilateral regularized paper scenario against main's summaries.

mod support;
use support::{block_model, prismatic_chain};

use bracing::control::{ControlContext, Controller, State};
use bracing::sim::{EventKind, InitialState, SampleMode, SimulationSettings};
use bracing::{
    Actuation, BracedSystem, Contact, ContactMode, ContactSpec, FrictionModel, Model, Simulation,
    SystemSettings,
};

const G: f64 = 9.81;

/// A point mass on a vertical prismatic joint (m = 1 kg), point "ball" at the joint.
fn ball_model() -> Model {
    prismatic_chain("ball", &[("slider", [0.0, 0.0, 1.0], 1.0)], "ball")
}

/// A planar two-link arm about x with two tips (for impacts).
fn arm_model() -> Model {
    Model::from_toml_str(
        r#"
name = "arm2"
gravity = [0.0, 0.0, -9.81]
[[links]]
name = "upper"
[links.joint]
type = "revolute"
axis = [1.0, 0.0, 0.0]
[links.inertial]
mass = 1.0
com = [0.0, 0.25, 0.0]
inertia = { ixx = 0.02, iyy = 0.001, izz = 0.02 }
[[links]]
name = "lower"
[links.joint]
type = "revolute"
axis = [1.0, 0.0, 0.0]
origin = { xyz = [0.0, 0.5, 0.0] }
[links.inertial]
mass = 0.7
com = [0.0, 0.2, 0.0]
inertia = { ixx = 0.01, iyy = 0.001, izz = 0.01 }
[[points]]
name = "elbow"
link = "lower"
position = [0.0, 0.0, 0.0]
[[points]]
name = "tip"
link = "lower"
position = [0.0, 0.4, 0.0]
"#,
    )
    .unwrap()
}

fn table(point: &str, friction: f64, static_friction: f64, restitution: f64) -> ContactSpec {
    ContactSpec {
        name: point.to_string(),
        point: point.to_string(),
        surface: bracing::contact::SurfaceSpec::Plane(bracing::contact::Plane {
            normal: [0.0, 0.0, 1.0],
            offset: 0.0,
        }),
        friction,
        static_friction: Some(static_friction),
        restitution,
        bilateral: false,
    }
}

struct Zero;
impl Controller for Zero {
    fn control(
        &mut self,
        _: &State<'_>,
        _: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        u.fill(0.0);
        Ok(())
    }
}

/// Pushes the block's carriage with F = c t up to t_r, then F = c t_r − c_d (t − t_r).
struct Push {
    c: f64,
    t_r: f64,
    c_d: f64,
}
impl Push {
    fn force(&self, t: f64) -> f64 {
        if t <= self.t_r {
            self.c * t
        } else {
            self.c * self.t_r - self.c_d * (t - self.t_r)
        }
    }
}
impl Controller for Push {
    fn control(
        &mut self,
        s: &State<'_>,
        _: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        u[0] = self.force(s.t);
        u[1] = 0.0;
        Ok(())
    }
}

fn times(
    events: &[bracing::sim::Event],
    pick: impl Fn(&EventKind) -> Option<f64>,
) -> Vec<(f64, f64)> {
    events
        .iter()
        .filter_map(|e| pick(&e.kind).map(|v| (e.time, v)))
        .collect()
}

#[test]
fn bouncing_mass_matches_the_closed_form() {
    let (h, e) = (0.1, 0.5);
    let model = ball_model();
    let contact = Contact::new(&model, &table("ball", 0.0, 0.0, e)).unwrap();
    let system = BracedSystem::new(model, vec![contact], Actuation::Torque).unwrap();
    let settings = SimulationSettings {
        dt: 0.005,
        duration: 1.0,
        ..Default::default()
    };
    let initial = InitialState {
        q: vec![h],
        qd: vec![0.0],
        current: Default::default(),
    };
    let mut sim = Simulation::new(system, Box::new(Zero), settings, &initial).unwrap();
    sim.run().unwrap();
    let result = sim.into_result();
    let downs = times(&result.events, |k| match k {
        EventKind::TouchDown { speed, .. } => Some(*speed),
        _ => None,
    });
    let t1 = (2.0 * h / G).sqrt();
    let v1 = G * t1;
    let mut expected = t1;
    for (k, &(t, v)) in downs.iter().take(3).enumerate() {
        let ek = e.powi(k as i32);
        assert!(
            (t - expected).abs() < 1e-9,
            "touch-down {k}: {t} vs {expected}"
        );
        assert!(
            (v - ek * v1).abs() < 1e-9,
            "impact speed {k}: {v} vs {}",
            ek * v1
        );
        expected += 2.0 * e * ek * v1 / G;
    }
    // Rebound speeds from the impulses: Λ = m (1 + e) v⁻, rebound e v⁻.
    let impacts = times(&result.events, |k| match k {
        EventKind::Impact { impulse, .. } => Some(*impulse),
        _ => None,
    });
    for (k, &(_, imp)) in impacts.iter().take(3).enumerate() {
        let rebound = imp - e.powi(k as i32) * v1;
        assert!(
            (rebound - e.powi(k as i32 + 1) * v1).abs() < 1e-9,
            "rebound {k}"
        );
    }
    // It closes for good near the accumulation time, then rests with f_n = mg.
    let t_inf = t1 + 2.0 * e * v1 / (G * (1.0 - e));
    let closing = result
        .events
        .iter()
        .find_map(|ev| match ev.kind {
            EventKind::Impact { closed: true, .. } => Some(ev.time),
            _ => None,
        })
        .expect("the contact closes");
    assert!(
        (closing - t_inf).abs() < 1e-3,
        "closes at {closing}, accumulation {t_inf}"
    );
    let s = &result.series;
    let mut rested = 0;
    for k in 0..s.t.len() {
        if s.t[k] > closing + 0.01 {
            assert_eq!(s.contact_modes[k], f64::from(ContactMode::Sliding.code()));
            assert!(
                (s.f_n[k] - G).abs() < 1e-9,
                "f_n {} at {}",
                s.f_n[k],
                s.t[k]
            );
            assert!(s.q[k].abs() < 1e-9);
            rested += 1;
        }
    }
    assert!(rested > 100);
    // The energy lost adds up to the potential energy mgh (nothing moves at the end).
    let lost = *s.impact_energy.last().unwrap();
    assert!((lost - G * h).abs() < 1e-6, "lost {lost} vs {}", G * h);
}

/// Lifts the ball with F = c t.
struct Lift(f64);
impl Controller for Lift {
    fn control(
        &mut self,
        s: &State<'_>,
        _: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        u[0] = self.0 * s.t;
        Ok(())
    }
}

#[test]
fn a_resting_mass_lifts_off_when_the_force_exceeds_its_weight() {
    let c = 20.0;
    let model = ball_model();
    let contact = Contact::new(&model, &table("ball", 0.0, 0.0, 0.0)).unwrap();
    let system = BracedSystem::new(model, vec![contact], Actuation::Torque).unwrap();
    let settings = SimulationSettings {
        dt: 0.005,
        duration: 1.0,
        sample: SampleMode::Continuous,
        ..Default::default()
    };
    let initial = InitialState {
        q: vec![0.0],
        qd: vec![0.0],
        current: Default::default(),
    };
    let mut sim = Simulation::new(system, Box::new(Lift(c)), settings, &initial).unwrap();
    sim.run().unwrap();
    let result = sim.into_result();
    let t_l = G / c;
    let lifts: Vec<f64> = result
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::LiftOff { .. }))
        .map(|e| e.time)
        .collect();
    assert_eq!(lifts.len(), 1, "{:?}", result.events);
    assert!(
        (lifts[0] - t_l).abs() < 1e-9,
        "lift-off at {} vs {t_l}",
        lifts[0]
    );
    let s = &result.series;
    for k in 0..s.t.len() {
        let t = s.t[k];
        if t < t_l {
            assert!((s.f_n[k] - (G - c * t)).abs() < 1e-9, "f_n = mg − F at {t}");
            assert_eq!(s.contact_modes[k], 2.0);
            assert!(s.q[k].abs() < 1e-12);
        } else {
            assert_eq!(s.contact_modes[k], 0.0);
            assert_eq!(s.f_n[k], 0.0);
            let z = c * (t - t_l).powi(3) / 6.0;
            assert!((s.q[k] - z).abs() < 1e-9, "z({t}) = {} vs {z}", s.q[k]);
        }
    }
}

#[test]
fn pushed_block_sticks_slides_and_sticks_again() {
    let (mu_s, mu_k) = (0.5, 0.3);
    let (m1, m2) = (0.5, 1.0);
    let (my, n) = (m1 + m2, m2 * G);
    let push = Push {
        c: 10.0,
        t_r: 0.7,
        c_d: 10.0,
    };
    let model = block_model();
    let contact = Contact::new(&model, &table("foot", mu_k, mu_s, 0.0)).unwrap();
    let system = BracedSystem::new(model, vec![contact], Actuation::Torque).unwrap();
    let settings = SimulationSettings {
        dt: 0.005,
        duration: 1.8,
        sample: SampleMode::Continuous,
        ..Default::default()
    };
    let initial = InitialState {
        q: vec![0.0, 0.0],
        qd: vec![0.0, 0.0],
        current: Default::default(),
    };
    let (c, t_r, c_d) = (push.c, push.t_r, push.c_d);
    let mut sim = Simulation::new(system, Box::new(push), settings, &initial).unwrap();
    sim.run().unwrap();
    let result = sim.into_result();
    let slips: Vec<f64> = result
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Slip { .. }))
        .map(|e| e.time)
        .collect();
    let sticks: Vec<f64> = result
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Stick { .. }))
        .map(|e| e.time)
        .collect();
    let t_s = mu_s * n / c;
    assert_eq!(slips.len(), 1, "events {:?}", result.events);
    assert!(
        (slips[0] - t_s).abs() < 1e-9,
        "slip at {} vs {t_s}",
        slips[0]
    );
    // Sliding: y(t) = (c((t³ − t_s³)/3 − t_s²(t − t_s))/2 − μ_k N (t − t_s)²/2) / m_y.
    let y = |t: f64| {
        (c * ((t.powi(3) - t_s.powi(3)) / 3.0 - t_s * t_s * (t - t_s)) / 2.0
            - mu_k * n * (t - t_s).powi(2) / 2.0)
            / my
    };
    let yd_r = (c * (t_r * t_r - t_s * t_s) / 2.0 - mu_k * n * (t_r - t_s)) / my;
    let y_r = y(t_r);
    // After t_r: m_y ÿ = c t_r − c_d u − μ_k N (u = t − t_r) until ẏ = 0.
    let b = c * t_r - mu_k * n;
    let u_k = (b + (b * b + 2.0 * c_d * my * yd_r).sqrt()) / c_d;
    let t_k = t_r + u_k;
    let y2 = |u: f64| y_r + yd_r * u + (b * u * u / 2.0 - c_d * u.powi(3) / 6.0) / my;
    let s = &result.series;
    let mut checked = 0;
    for k in 0..s.t.len() {
        let t = s.t[k];
        let q = s.q[2 * k];
        let mode = s.contact_modes[k];
        let expect = if t < t_s {
            assert_eq!(mode, 1.0, "sticking at {t}");
            0.0
        } else if t > t_s && t <= t_r {
            assert_eq!(mode, 2.0, "sliding at {t}");
            y(t)
        } else if t > t_r && t < t_k - 0.01 {
            assert_eq!(mode, 2.0, "sliding at {t}");
            y2(t - t_r)
        } else if t > t_k + 0.01 {
            assert_eq!(mode, 1.0, "sticking again at {t}");
            assert!(s.qd[2 * k].abs() < 1e-12);
            y2(u_k)
        } else {
            continue;
        };
        assert!((q - expect).abs() < 1e-9, "y({t}) = {q} vs {expect}");
        assert!((s.f_n[k] - n).abs() < 1e-9);
        checked += 1;
    }
    assert!(checked > 300);
    assert_eq!(sticks.len(), 1, "events {:?}", result.events);
    assert!(
        (sticks[0] - t_k).abs() < 1e-9,
        "stick at {} vs {t_k}",
        sticks[0]
    );
    // The summary's time in each mode, at the sample resolution (h = 5 ms): sticking on
    // [0, t_s) and after t_k, sliding in between, never open; the smallest margin
    // μ_s N − |F| over the sticking samples is that of the last sample before t_s (F = c t).
    let summary = bracing::sim::Summary::new(&result);
    let modes = &summary.contact_modes[0];
    let (h, end) = (0.005, 1.8);
    assert_eq!(modes.time_open, 0.0);
    assert!(
        (modes.time_sliding - (t_k - t_s)).abs() <= h + 1e-12,
        "{modes:?}"
    );
    assert!(
        (modes.time_sticking - (t_s + end - t_k)).abs() <= h + 1e-12,
        "{modes:?}"
    );
    assert!((modes.time_open + modes.time_sticking + modes.time_sliding - end).abs() < 1e-12);
    let last_stuck = (t_s / h).ceil() * h - h;
    let margin = mu_s * n - c * last_stuck;
    assert!(
        (modes.min_friction_margin - margin).abs() < 1e-9,
        "margin {} vs {margin}",
        modes.min_friction_margin
    );
}

/// The arm's tip on the table, moving down, at the prepared state.
fn arm_at_impact(restitution: f64, two: bool) -> (BracedSystem, bracing::SystemData, Vec<f64>) {
    let model = arm_model();
    // Links at ±θ: the elbow at z = 0.5 sin θ, the tip at 0.5 sin θ − 0.4 sin θ₂'.
    let q1: f64 = 0.6;
    // Choose q2 so that the tip is at z = 0 (and the elbow above): 0.5 sin q1 + 0.4 sin(q1 + q2) = 0.
    let q2 = (-(0.5 * q1.sin()) / 0.4).asin() - q1;
    let mut contacts = vec![Contact::new(&model, &table("tip", 0.0, 0.0, restitution)).unwrap()];
    if two {
        // A second surface through the elbow, tilted, so that two contacts impact at once.
        let z_elbow = 0.5 * q1.sin();
        let y_elbow = 0.5 * q1.cos();
        let normal = [0.0, -0.3, 1.0];
        let nn = (0.09f64 + 1.0).sqrt();
        let offset = (normal[1] * y_elbow + normal[2] * z_elbow) / nn;
        let mut spec = table("elbow", 0.0, 0.0, restitution);
        spec.surface =
            bracing::contact::SurfaceSpec::Plane(bracing::contact::Plane { normal, offset });
        contacts.push(Contact::new(&model, &spec).unwrap());
    }
    let system = BracedSystem::new(model, contacts, Actuation::Torque).unwrap();
    let mut sd = system.create_data();
    let q = [q1, q2];
    let qd = vec![-1.3, 0.4];
    system.prepare(&mut sd, &q, &qd).unwrap();
    (system, sd, qd)
}

fn kinetic(sd: &bracing::SystemData, qd: &[f64]) -> f64 {
    let m = sd.mass_matrix();
    let mut e = 0.0;
    for a in 0..qd.len() {
        for b in 0..qd.len() {
            e += 0.5 * qd[a] * m[(a, b)] * qd[b];
        }
    }
    e
}

#[test]
fn elastic_impact_conserves_energy() {
    let (system, mut sd, qd) = arm_at_impact(1.0, false);
    let v_before = sd.constraint_rate()[0];
    assert!(v_before < -0.1, "approaching: {v_before}");
    system.impact(&mut sd, &[1.0]).unwrap();
    let (imp, _, dqd, lost) = sd.last_impulses();
    assert!(imp[0] > 0.0);
    let after: Vec<f64> = qd.iter().zip(dqd.iter()).map(|(a, b)| a + b).collect();
    let (k0, k1) = (kinetic(&sd, &qd), kinetic(&sd, &after));
    assert!(((k1 - k0) / k0).abs() < 1e-10, "{k0} → {k1}");
    assert!((lost / k0).abs() < 1e-10);
    // Newton restitution: v⁺ = −v⁻.
    let jc = sd.contact_jacobian();
    let v_after: f64 = (0..2).map(|j| jc[(0, j)] * after[j]).sum();
    assert!((v_after + v_before).abs() < 1e-12 * v_before.abs());
}

#[test]
fn plastic_impact_loses_half_the_jump_energy() {
    let (system, mut sd, qd) = arm_at_impact(0.0, false);
    system.impact(&mut sd, &[0.0]).unwrap();
    let (_, _, dqd, lost) = sd.last_impulses();
    let dqd: Vec<f64> = dqd.iter().copied().collect();
    let after: Vec<f64> = qd.iter().zip(&dqd).map(|(a, b)| a + b).collect();
    let direct = kinetic(&sd, &qd) - kinetic(&sd, &after);
    let half = kinetic(&sd, &dqd);
    assert!(
        (direct - half).abs() < 1e-12 * kinetic(&sd, &qd),
        "{direct} vs {half}"
    );
    assert!((lost - half).abs() < 1e-12 * kinetic(&sd, &qd));
}

#[test]
fn simultaneous_impacts_are_complementary() {
    for e in [0.0, 0.5] {
        let (system, mut sd, qd) = arm_at_impact(e, true);
        let v: Vec<f64> = sd.constraint_rate().iter().copied().collect();
        let jc = sd.contact_jacobian().clone_owned();
        system.impact(&mut sd, &[e, e]).unwrap();
        let (imp, _, dqd, _) = sd.last_impulses();
        for i in 0..2 {
            let vplus: f64 = (0..2).map(|j| jc[(i, j)] * (qd[j] + dqd[j])).sum();
            let target = -e * v[i].min(0.0);
            assert!(imp[i] >= 0.0, "impulse {i} = {}", imp[i]);
            assert!(vplus - target >= -1e-12, "v⁺ {i} = {vplus} below {target}");
            assert!(
                (imp[i] * (vplus - target)).abs() < 1e-12,
                "complementarity {i}"
            );
        }
    }
}

#[test]
fn sticking_rows_drop_the_unreachable_direction() {
    // The paper arm moves in the y–z plane: its elbow cannot move along x. A sticking elbow
    // has one tangential row (y), not a singular x row.
    let model = Model::paper_arm();
    let spec = ContactSpec {
        bilateral: true,
        static_friction: Some(0.5),
        ..table("elbow", 0.1, 0.5, 0.0)
    };
    let contact = Contact::new(&model, &spec).unwrap();
    let system = BracedSystem::with_settings(
        model,
        vec![contact],
        Actuation::Torque,
        SystemSettings {
            friction_model: FrictionModel::Coulomb,
            ..Default::default()
        },
    )
    .unwrap();
    let mut sd = system.create_data();
    let q = bracing::model::PAPER_INITIAL_Q;
    system.prepare(&mut sd, &q, &[0.0; 4]).unwrap();
    assert_eq!(sd.contact_modes()[0], ContactMode::Sticking);
    let tau = [1.0, -2.0, 0.5, 0.3];
    system.solve(&mut sd, &tau, None).unwrap();
    // The elbow stays at rest: J_p q̈ + J̇_p q̇ = 0 in y and z (q̇ = 0).
    let (_, bt_t) = sd.tangential_coefficients();
    let x_row: f64 = (0..4).map(|j| bt_t[(0, j)].abs()).sum();
    assert_eq!(x_row, 0.0, "the x row is dropped");
    let tb = sd.tangent_basis(0);
    assert!((tb[1][1].abs() - 1.0).abs() < 1e-15, "t̂₂ = ±y");
    let qdd = sd.qdd().clone_owned();
    let f_t = sd.tangential_forces()[1];
    // Check the tangential force by finite differences of the elbow velocity: one step of
    // q̇ = h q̈ moves the elbow by O(h²) only.
    let h = 1e-6;
    let qd: Vec<f64> = qdd.iter().map(|a| a * h).collect();
    let v = bracing::dynamics::point_velocity(
        system.model(),
        &mut system.model().create_data(),
        &q,
        &qd,
        system.model().point_id("elbow").unwrap(),
    )
    .unwrap();
    assert!(v.norm() < 1e-12, "elbow velocity {v:?}");
    assert!(f_t.is_finite());
    // Margin μ_s f_n − |f_t|.
    let m = sd.friction_margins()[0];
    assert!((m - (0.5 * sd.normal_forces()[0] - f_t.abs())).abs() < 1e-12);
}

#[test]
fn bad_friction_and_restitution_are_refused() {
    let model = ball_model();
    for (mu_k, mu_s, e) in [
        (0.5, 0.3, 0.0),
        (0.1, 0.1, -0.1),
        (0.1, 0.1, 1.5),
        (0.1, f64::NAN, 0.0),
    ] {
        let err = Contact::new(&model, &table("ball", mu_k, mu_s, e)).unwrap_err();
        assert!(
            matches!(err, bracing::Error::InvalidParameter { .. }),
            "{err}"
        );
        let text = err.to_string();
        assert!(
            text.contains("static_friction") || text.contains("restitution"),
            "{text}"
        );
    }
}

#[test]
fn a_unilateral_contact_below_its_surface_is_refused() {
    let model = ball_model();
    let contact = Contact::new(&model, &table("ball", 0.0, 0.0, 0.0)).unwrap();
    let system = BracedSystem::new(model, vec![contact], Actuation::Torque).unwrap();
    let initial = InitialState {
        q: vec![-0.01],
        qd: vec![0.0],
        current: Default::default(),
    };
    let err = Simulation::new(
        system,
        Box::new(Zero),
        SimulationSettings::default(),
        &initial,
    )
    .err()
    .unwrap();
    assert!(
        matches!(err, bracing::Error::ContactNotClosed { .. }),
        "{err}"
    );
}

/// Compares two JSON values numerically (relative and absolute 1e-12), skipping timings.
fn same(a: &serde_json::Value, b: &serde_json::Value, path: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs())),
                "{path}: {x} vs main's {y}"
            );
        }
        (Value::Object(x), Value::Object(y)) => {
            for (k, v) in y {
                if k == "wall_time" || k == "real_time_factor" {
                    continue;
                }
                same(&x[k], v, &format!("{path}.{k}"));
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                same(u, v, &format!("{path}[{i}]"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn the_bilateral_regularized_paper_scenario_reproduces_main() {
    for (form, file) in [
        ("paper", "main_summary_paper.json"),
        ("priority", "main_summary_priority.json"),
        ("inverse_dynamics", "main_summary_inverse-dynamics.json"),
    ] {
        let path = format!("{}/tests/fixtures/{file}", env!("CARGO_MANIFEST_DIR"));
        let main: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let scenario = bracing::Scenario::paper()
            .with_value("controller.form", serde_json::json!(form))
            .unwrap();
        let result = scenario.run().unwrap();
        let summary = bracing::sim::Summary::new(&result);
        let ours = serde_json::to_value(&summary).unwrap();
        same(&ours, &main, form);
    }
}

#[test]
fn the_paper_arm_on_a_unilateral_coulomb_table_keeps_its_force_exact() {
    // The elbow slips at t = 0 (K = 0.1 cannot hold it) and slides on: exact Coulomb friction
    // folded into the force rows, and the braced force exact at every sample.
    for form in ["paper", "priority", "inverse_dynamics"] {
        let scenario = bracing::Scenario::paper()
            .with_value("controller.form", serde_json::json!(form))
            .and_then(|s| s.with_value("contacts[0].bilateral", serde_json::json!(false)))
            .and_then(|s| s.with_value("system.friction_model", serde_json::json!("coulomb")))
            .and_then(|s| s.with_value("simulation.duration", serde_json::json!(5.0)))
            .unwrap();
        let result = scenario.run().unwrap();
        let s = &result.series;
        let worst = s.f_n.iter().map(|f| (f - 30.0).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "{form}: |f_n − 30| up to {worst}");
        assert!(
            s.contact_modes.iter().all(|&m| m == 2.0),
            "{form}: sliding throughout"
        );
        assert!(
            !result
                .events
                .iter()
                .any(|e| matches!(e.kind, EventKind::LiftOff { .. })),
            "{form}: no lift-off"
        );
    }
}

/// Regression (approach_brace_release after its lift-off): a plastic touch-down, slow along
/// the normal and fast along the table, where a sticking impulse would have to pull
/// (Λ_n < 0 from `G Λ = −v`, G = J M̃⁻¹ Jᵀ written here) is a sliding impulse, not a
/// Painlevé error: Λ_n > 0, Λ_t = μ_k Λ_n, the normal velocity 0 after it.
#[test]
fn an_impact_that_cannot_stick_slides() {
    let model = arm_model();
    let tip = model.point_id("tip").unwrap();
    let q1: f64 = 0.6;
    let q2 = (-(0.5 * q1.sin()) / 0.4).asin() - q1;
    let q = [q1, q2];
    // J (rows z, y) of the tip by central differences of its position.
    let mut data = model.create_data();
    let mut j = nalgebra::Matrix2::zeros();
    for k in 0..2 {
        let (mut a, mut b) = (q, q);
        a[k] += 1e-6;
        b[k] -= 1e-6;
        let pa = bracing::dynamics::point_position(&model, &mut data, &a, tip).unwrap();
        let pb = bracing::dynamics::point_position(&model, &mut data, &b, tip).unwrap();
        j[(0, k)] = (pa.z - pb.z) / 2e-6;
        j[(1, k)] = (pa.y - pb.y) / 2e-6;
    }
    let (mu_k, mu_s) = (0.1, 0.15);
    let contact = Contact::new(&model, &table("tip", mu_k, mu_s, 0.0)).unwrap();
    let system = BracedSystem::with_settings(
        model,
        vec![contact],
        Actuation::Torque,
        SystemSettings {
            friction_model: FrictionModel::Coulomb,
            ..Default::default()
        },
    )
    .unwrap();
    let mut sd = system.create_data();
    system.prepare(&mut sd, &q, &[0.0, 0.0]).unwrap();
    let m = nalgebra::Matrix2::from_fn(|a, b| sd.mass_matrix()[(a, b)]);
    let g = j * m.try_inverse().unwrap() * j.transpose();
    // Along the table the way that makes a sticking impulse pull.
    let vt = -g[(0, 1)].signum();
    let v = nalgebra::Vector2::new(-1e-3, vt);
    let stick = g.try_inverse().unwrap() * (-v);
    assert!(stick[0] < 0.0, "a sticking impulse would pull: {stick}");
    let qd = j.try_inverse().unwrap() * v;
    system.prepare(&mut sd, &q, qd.as_slice()).unwrap();
    system.impact(&mut sd, &[0.0]).expect("a sliding impulse");
    let (imp_n, imp_t, dqd, lost) = sd.last_impulses();
    assert!(imp_n[0] > 0.0, "Λ_n = {}", imp_n[0]);
    assert!((imp_t[0] - mu_k * imp_n[0]).abs() <= 1e-12 * imp_n[0]);
    let after = qd + nalgebra::Vector2::new(dqd[0], dqd[1]);
    let vn: f64 = (j.row(0) * after)[0];
    assert!(vn.abs() < 1e-9, "v_n after {vn}");
    assert!(lost > 0.0);
}

/// Fails once, at its first call that sees a closed contact (a controller error inside the
/// step of the touch-down, after it), when `fail` is set.
struct FailOnce {
    fail: bool,
}
impl Controller for FailOnce {
    fn control(
        &mut self,
        _: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        u.fill(0.0);
        if self.fail && ctx.data().contact_modes()[0].is_closed() {
            self.fail = false;
            return Err(bracing::Error::InvalidParameter {
                what: "test".into(),
                reason: "fails once".into(),
            });
        }
        Ok(())
    }
}

/// A plastic touch-down (e = 0) closes the contact inside a step; the step then fails (the
/// controller errs at a later stage of it). Taken again, it must start from the open contact
/// it began with: the run equals one without the failure, sample by sample, with one
/// touch-down at t₁ = √(2h/g). (With the closed mode kept, the retried step would hold the
/// ball at its gap above the table.)
#[test]
fn a_retried_step_restores_the_contact_modes() {
    let h = 0.1;
    let t1 = (2.0 * h / G).sqrt();
    let run = |fail: bool| {
        let model = ball_model();
        let contact = Contact::new(&model, &table("ball", 0.0, 0.0, 0.0)).unwrap();
        let system = BracedSystem::new(model, vec![contact], Actuation::Torque).unwrap();
        let settings = SimulationSettings {
            dt: 0.005,
            duration: 0.3,
            sample: SampleMode::Continuous,
            ..Default::default()
        };
        let initial = InitialState {
            q: vec![h],
            qd: vec![0.0],
            current: Default::default(),
        };
        let controller = FailOnce { fail };
        let mut sim = Simulation::new(system, Box::new(controller), settings, &initial).unwrap();
        let mut failures = 0;
        while !sim.finished() {
            if sim.step().is_err() {
                failures += 1;
                // The failed step began before the touch-down: open, at the start's height.
                assert_eq!(sim.system_data().contact_modes()[0], ContactMode::Open);
                assert!(sim.state()[0] > 0.0);
            }
        }
        (failures, sim.into_result())
    };
    let (f0, clean) = run(false);
    let (f1, retried) = run(true);
    assert_eq!((f0, f1), (0, 1));
    let downs: Vec<f64> = retried
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::TouchDown { .. }))
        .map(|e| e.time)
        .collect();
    assert_eq!(downs.len(), 1, "{:?}", retried.events);
    assert!((downs[0] - t1).abs() < 1e-9);
    assert_eq!(clean.series.t.len(), retried.series.t.len());
    for k in 0..clean.series.t.len() {
        assert_eq!(clean.series.q[k], retried.series.q[k], "q at sample {k}");
        assert_eq!(
            clean.series.contact_modes[k],
            retried.series.contact_modes[k]
        );
    }
    assert_eq!(clean.events.len(), retried.events.len());
}
