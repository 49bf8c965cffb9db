//! The braced system: augmented solve, structured vs general, reaction algebra, Pinocchio.

mod support;

use bracing::contact::{Plane, Sphere, SurfaceSpec};
use bracing::system::{Solver, SystemSettings};
use bracing::{Actuation, BracedSystem, Contact, ContactSpec, Model};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use support::{braced_with, pinocchio_reference, random, rng};

fn plane(point: &str, normal: [f64; 3], offset: f64, friction: f64) -> ContactSpec {
    ContactSpec {
        name: format!("{point}_plane"),
        point: point.into(),
        surface: SurfaceSpec::Plane(Plane { normal, offset }),
        friction,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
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
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    }
}

fn system(specs: &[ContactSpec], actuation: Actuation, solver: Solver) -> BracedSystem {
    let settings = SystemSettings {
        solver,
        friction_model: bracing::FrictionModel::Regularized,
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

/// `solve`, `constrained_map`, `augmented_system` and `reaction_force` before any `prepare`
/// (and after a failed one) are `NotPrepared`, naming the call.
#[test]
fn calls_before_prepare_are_not_prepared() {
    use bracing::Error;
    let sys = system(
        &[plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.1)],
        Actuation::Torque,
        Solver::Structured,
    );
    let mut sd = sys.create_data();
    let u = [0.0; 4];
    let call = |e: Error| match e {
        Error::NotPrepared { call } => call,
        other => panic!("expected NotPrepared, got {other:?}"),
    };
    assert!(!sd.is_prepared());
    assert_eq!(call(sys.solve(&mut sd, &u, None).unwrap_err()), "solve");
    assert_eq!(
        call(sys.constrained_map(&mut sd).err().unwrap()),
        "constrained_map"
    );
    assert_eq!(
        call(sys.augmented_system(&mut sd, &u, None).err().unwrap()),
        "augmented_system"
    );
    let mut f = [0.0; 1];
    assert_eq!(
        call(sys.reaction_force(&sd, &u, &mut f).unwrap_err()),
        "reaction_force"
    );
    let e = sys.solve(&mut sd, &u, None).unwrap_err();
    assert!(
        e.to_string().contains("solve needs a successful prepare"),
        "{e}"
    );
    // After a failed prepare the data is unprepared again.
    sys.prepare(&mut sd, &PAPER_Q, &[0.0; 4]).unwrap();
    assert!(sd.is_prepared());
    assert!(sys.prepare(&mut sd, &[f64::NAN; 4], &[0.0; 4]).is_err());
    assert_eq!(call(sys.solve(&mut sd, &u, None).unwrap_err()), "solve");
}

const PAPER_Q: [f64; 4] = bracing::model::PAPER_INITIAL_Q;

/// A last link whose mass sits on its joint axis with no rotational inertia: that joint moves
/// no inertia, M is singular, and `prepare` says `NotPositiveDefinite` for the mass matrix.
#[test]
fn a_joint_without_inertia_is_not_positive_definite() {
    use bracing::Error;
    use bracing::model::Inertia;
    let mut spec = Model::paper_arm().spec().clone();
    let last = spec.links.last_mut().unwrap();
    last.inertial.com = [0.0, 0.0, 0.0];
    last.inertial.inertia = Inertia::diagonal(0.0, 0.0, 0.0);
    let model = Model::new(spec).unwrap();
    let sys = BracedSystem::new(model, vec![], Actuation::Torque).unwrap();
    let mut sd = sys.create_data();
    let e = sys.prepare(&mut sd, &PAPER_Q, &[0.0; 4]).unwrap_err();
    eprintln!("{e}");
    match &e {
        Error::NotPositiveDefinite { matrix } => assert!(matrix.contains("M + J_m"), "{matrix}"),
        other => panic!("expected NotPositiveDefinite, got {other:?}"),
    }
    assert!(e.to_string().contains("a joint moves no inertia"), "{e}");
    assert!(!sd.is_prepared());
}

/// Two contacts on the same point and plane have identical constraint rows: m_c is singular
/// and both are named, the independent third contact is not; with both solvers.
#[test]
fn dependent_contacts_are_named() {
    use bracing::Error;
    let twin = |name: &str| ContactSpec {
        name: name.into(),
        ..plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.1)
    };
    let specs = [
        plane("hand", [0.0, -0.6, 1.0], 0.3, 0.0),
        twin("elbow_a"),
        twin("elbow_b"),
    ];
    for solver in [Solver::Structured, Solver::General] {
        let sys = system(&specs, Actuation::Torque, solver);
        let mut sd = sys.create_data();
        let e = sys
            .prepare(&mut sd, &PAPER_Q, &[0.1, 0.0, 0.2, 0.0])
            .unwrap_err();
        eprintln!("{solver:?}: {e}");
        match &e {
            Error::SingularMatrix { matrix, contacts } => {
                assert!(matrix.contains("m_c"), "{matrix}");
                assert_eq!(contacts, &["elbow_a", "elbow_b"]);
            }
            other => panic!("expected SingularMatrix, got {other:?}"),
        }
        assert!(e.to_string().contains("\"elbow_a\""), "{e}");
    }
}

/// `clip_input` clips currents (current mode) and voltages (voltage mode) as `solve` records
/// them, `input_torque` gives the τ of `solve`, and `reaction_force` its f_n.
#[test]
fn clip_input_input_torque_and_reaction_force_match_solve() {
    use bracing::system::Limit;
    let mut spec = Model::paper_arm().spec().clone();
    for l in &mut spec.links {
        let m = l.joint.motor.as_mut().unwrap();
        m.current_limit = Some(0.5);
        m.voltage_limit = Some(2.0);
    }
    let model = Model::new(spec).unwrap();
    let contacts = vec![Contact::new(&model, &plane("elbow", [0.0, 0.0, 1.0], 0.0, 0.2)).unwrap()];
    let (qd, i) = ([0.2, -0.1, 0.3, 0.0], [0.1, -0.4, 0.5, 0.0]);
    for actuation in [Actuation::Torque, Actuation::Current, Actuation::Voltage] {
        let sys = BracedSystem::new(model.clone(), contacts.clone(), actuation).unwrap();
        let mut sd = sys.create_data();
        let u = [0.3, -0.9, 3.0, -2.5];
        let current = actuation.has_current_state().then_some(&i[..]);
        sys.forward_dynamics(&mut sd, &PAPER_Q, &qd, &u, current)
            .unwrap();
        let (mut clipped, mut sat) = ([0.0; 4], [None; 4]);
        sys.clip_input(&u, &mut clipped, &mut sat).unwrap();
        assert_eq!(&clipped[..], sd.applied_input().as_slice(), "{actuation:?}");
        match actuation {
            Actuation::Torque => assert_eq!(clipped, u),
            Actuation::Current => {
                assert_eq!(clipped, [0.3, -0.5, 0.5, -0.5]);
                assert_eq!(
                    sat,
                    [
                        None,
                        Some(Limit::Current),
                        Some(Limit::Current),
                        Some(Limit::Current)
                    ]
                );
            }
            Actuation::Voltage => {
                assert_eq!(clipped, [0.3, -0.9, 2.0, -2.0]);
                assert_eq!(
                    sat,
                    [None, None, Some(Limit::Voltage), Some(Limit::Voltage)]
                );
            }
        }
        let mut tau = [0.0; 4];
        sys.input_torque(&u, current, &mut tau).unwrap();
        assert_eq!(&tau[..], sd.joint_torques().as_slice(), "{actuation:?}");
        let mut f = [0.0; 1];
        sys.reaction_force(&sd, &tau, &mut f).unwrap();
        assert_eq!(f[0], sd.normal_forces()[0], "{actuation:?}");
        // Wrong lengths are typed errors.
        assert!(sys.clip_input(&u[..3], &mut clipped, &mut sat).is_err());
        assert!(sys.reaction_force(&sd, &tau, &mut [0.0; 2]).is_err());
    }
    let sys = BracedSystem::new(model, contacts, Actuation::Voltage).unwrap();
    assert!(sys.input_torque(&[0.0; 4], None, &mut [0.0; 4]).is_err());
}
