//! The braced system: augmented solve, structured vs general, reaction algebra, Pinocchio.

mod support;

use bracing::contact::{Plane, Sphere, SurfaceSpec};
use bracing::system::{Solver, SystemSettings};
use bracing::{Actuation, BracedSystem, ContactSpec, Model};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use support::{braced_with, pinocchio_reference, random, rng};

fn plane(point: &str, normal: [f64; 3], offset: f64, friction: f64) -> ContactSpec {
    ContactSpec {
        name: format!("{point}_plane"),
        point: point.into(),
        surface: SurfaceSpec::Plane(Plane { normal, offset }),
        friction,
    }
}

fn sphere(point: &str, friction: f64) -> ContactSpec {
    ContactSpec {
        name: format!("{point}_sphere"),
        point: point.into(),
        surface: SurfaceSpec::Sphere(Sphere {
            center: [0.1, 0.8, -0.4],
            radius: 0.6,
            inside: false,
        }),
        friction,
    }
}

fn system(specs: &[ContactSpec], actuation: Actuation, solver: Solver) -> BracedSystem {
    let settings = SystemSettings {
        solver,
        ..Default::default()
    };
    braced_with(Model::paper_arm(), specs, actuation, settings)
}

fn contact_sets() -> Vec<(&'static str, Vec<ContactSpec>)> {
    vec![
        ("p=1 K=0", vec![plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.0)]),
        ("p=1 K=0.3", vec![plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.3)]),
        (
            "p=2 K=0",
            vec![
                plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.0),
                plane("hand", [0.0, -0.6, 1.0], 0.3, 0.0),
            ],
        ),
        (
            "p=2 K=0.3",
            vec![
                plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.3),
                sphere("hand", 0.3),
            ],
        ),
    ]
}

/// A random state and input of the paper arm: q in ±3 rad, q̇ in ±2 rad/s, u in ±5 and
/// currents in ±3 A (uniform, drawn in that order).
fn random_inputs(rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = random(rng, 4, -3.0, 3.0);
    let qd = random(rng, 4, -2.0, 2.0);
    let u = random(rng, 4, -5.0, 5.0);
    let i = random(rng, 4, -3.0, 3.0);
    (q, qd, u, i)
}

const MODES: [Actuation; 3] = [Actuation::Torque, Actuation::Current, Actuation::Voltage];

/// The structured solve and the general LU agree, and f_n = a − bᵀτ, on random states.
#[test]
fn structured_general_and_reaction_algebra_agree() {
    let mut rng = rng(11);
    for (label, specs) in contact_sets() {
        for mode in MODES {
            let fast = system(&specs, mode, Solver::Structured);
            let reference = system(&specs, mode, Solver::General);
            let mut sf = fast.create_data();
            let mut sr = reference.create_data();
            let (mut e_qdd, mut e_fn, mut e_di, mut e_alg) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            let mut n = 0;
            while n < 50 {
                let (q, qd, u, i) = random_inputs(&mut rng);
                // Skip configurations where friction makes the contact inconsistent.
                if fast.prepare(&mut sf, &q, &qd).is_err() {
                    continue;
                }
                fast.solve(&mut sf, &u, Some(&i)).unwrap();
                reference
                    .forward_dynamics(&mut sr, &q, &qd, &u, Some(&i))
                    .unwrap();
                let scale = |x: f64| x.abs().max(1.0);
                for j in 0..4 {
                    e_qdd = e_qdd.max((sf.qdd()[j] - sr.qdd()[j]).abs() / scale(sr.qdd()[j]));
                    e_di = e_di.max((sf.current_rates()[j] - sr.current_rates()[j]).abs());
                }
                let (a, bt) = sf.reaction_coefficients();
                for c in 0..specs.len() {
                    let f = sr.normal_forces()[c];
                    e_fn = e_fn.max((sf.normal_forces()[c] - f).abs() / scale(f));
                    let tau = sr.joint_torques();
                    let alg = a[c] - (0..4).map(|j| bt[(c, j)] * tau[j]).sum::<f64>();
                    e_alg = e_alg.max((alg - f).abs() / scale(f));
                }
                n += 1;
            }
            eprintln!(
                "{label:10} {:8}: qdd {e_qdd:.1e}  f_n {e_fn:.1e}  di/dt {e_di:.1e}  a-bᵀτ vs LU {e_alg:.1e}",
                mode.as_str()
            );
            assert!(
                e_qdd < 1e-10 && e_fn < 1e-10 && e_di < 1e-10 && e_alg < 1e-10,
                "{label} {mode:?}"
            );
        }
    }
}

/// The solution satisfies the augmented equations it came from (residual of M* x = c).
#[test]
fn solution_satisfies_augmented_equations() {
    let mut rng = rng(5);
    for (label, specs) in contact_sets() {
        for mode in MODES {
            let sys = system(&specs, mode, Solver::Structured);
            let mut sd = sys.create_data();
            let mut checked = 0;
            while checked < 20 {
                let (q, qd, u, i) = random_inputs(&mut rng);
                if sys.prepare(&mut sd, &q, &qd).is_err() {
                    continue;
                }
                let (m, c) = sys.augmented_system(&mut sd, &u, Some(&i)).unwrap();
                let (m, c) = (m.clone(), c.clone());
                let p = specs.len();
                let mut x = nalgebra::DVector::zeros(sys.augmented_dim());
                x.rows_mut(0, 4).copy_from(sd.qdd());
                x.rows_mut(4, p).copy_from(sd.normal_forces());
                if mode == Actuation::Voltage {
                    x.rows_mut(4 + p, 4).copy_from(sd.current_rates());
                }
                let r = (&m * &x - &c).amax();
                assert!(r < 1e-10, "{label} {mode:?}: residual {r:e}");
                checked += 1;
            }
        }
    }
}

#[derive(Deserialize)]
struct Constrained {
    generator: String,
    cases: std::collections::BTreeMap<String, Vec<ConstrainedState>>,
}

#[derive(Deserialize)]
struct ConstrainedState {
    q: Vec<f64>,
    qd: Vec<f64>,
    u: Vec<f64>,
    qdd: Vec<f64>,
    f_n: Vec<f64>,
}

/// Braced q̈ and f_n of the paper arm (elbow on z = 0, K = 0) against Pinocchio's
/// constrained forward dynamics, without motors (torque) and with armature (current).
#[test]
fn braced_paper_arm_matches_pinocchio() {
    let text = pinocchio_reference("constrained_paper_arm");
    let fx: Constrained = serde_json::from_str(&text).unwrap();
    eprintln!("references: {}", fx.generator);
    for (mode, states) in &fx.cases {
        let actuation = match mode.as_str() {
            "torque" => Actuation::Torque,
            "current" => Actuation::Current,
            other => panic!("unknown mode {other}"),
        };
        assert!(states.len() >= 50);
        let sys = system(
            &[plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.0)],
            actuation,
            Solver::Structured,
        );
        let mut sd = sys.create_data();
        let (mut e_qdd, mut e_fn) = (0.0f64, 0.0f64);
        for s in states {
            sys.forward_dynamics(&mut sd, &s.q, &s.qd, &s.u, None)
                .unwrap();
            for j in 0..4 {
                e_qdd = e_qdd.max((sd.qdd()[j] - s.qdd[j]).abs() / s.qdd[j].abs().max(1.0));
            }
            e_fn = e_fn.max((sd.normal_forces()[0] - s.f_n[0]).abs() / s.f_n[0].abs().max(1.0));
        }
        eprintln!(
            "{mode:8}: {} states, qdd {e_qdd:.1e}, f_n {e_fn:.1e}",
            states.len()
        );
        assert!(
            e_qdd < 1e-9 && e_fn < 1e-9,
            "{mode}: qdd {e_qdd:e}, f_n {e_fn:e}"
        );
    }
}
