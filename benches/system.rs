//! Criterion benchmarks of one evaluation of the braced system (the augmented solve) and of
//! one RK4 step, on seeded random states.
//!
//! `cargo bench --bench system`

use bracing::contact::{Plane, Sphere, SurfaceSpec};
use bracing::system::{Solver, SystemSettings};
use bracing::{Actuation, BracedSystem, Contact, ContactSpec, Model};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

fn contact(model: &Model, point: &str, surface: SurfaceSpec, friction: f64) -> Contact {
    let spec = ContactSpec {
        name: point.into(),
        point: point.into(),
        surface,
        friction,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    };
    Contact::new(model, &spec).unwrap()
}

fn plane() -> SurfaceSpec {
    SurfaceSpec::Plane(Plane {
        normal: [0.0, 0.0, 1.0],
        offset: 0.0,
    })
}

/// (name, system) pairs: the paper arm with the elbow on the table (voltage mode, K = 0.1) and
/// the 7-joint arm with two contacts (elbow on a plane, hand on a sphere, K = 0.2).
fn systems(solver: Solver) -> Vec<(&'static str, BracedSystem)> {
    let settings = SystemSettings {
        solver,
        friction_model: bracing::FrictionModel::Regularized,
        ..Default::default()
    };
    let paper = Model::paper_arm();
    let c = vec![contact(&paper, "elbow", plane(), 0.1)];
    let s7 =
        Model::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/models/spatial7.toml")).unwrap();
    let sphere = SurfaceSpec::Sphere(Sphere {
        center: [0.3, 0.2, 0.9],
        radius: 0.4,
        inside: false,
    });
    let c7 = vec![
        contact(&s7, "elbow", plane(), 0.2),
        contact(&s7, "hand", sphere, 0.2),
    ];
    vec![
        (
            "paper_arm_p1_voltage",
            BracedSystem::with_settings(paper, c, Actuation::Voltage, settings).unwrap(),
        ),
        (
            "spatial7_p2_voltage",
            BracedSystem::with_settings(s7, c7, Actuation::Voltage, settings).unwrap(),
        ),
    ]
}

struct States {
    q: Vec<Vec<f64>>,
    qd: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    i: Vec<Vec<f64>>,
}

/// 64 seeded states at which the contact problem is consistent.
fn states(sys: &BracedSystem) -> States {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = sys.dof();
    let mut sd = sys.create_data();
    let mut s = States {
        q: vec![],
        qd: vec![],
        u: vec![],
        i: vec![],
    };
    let mut v =
        |lo: f64, hi: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(lo..hi)).collect() };
    while s.q.len() < 64 {
        let (q, qd) = (v(-2.5, 2.5), v(-1.0, 1.0));
        if sys.prepare(&mut sd, &q, &qd).is_ok() {
            s.q.push(q);
            s.qd.push(qd);
            s.u.push(v(-5.0, 5.0));
            s.i.push(v(-2.0, 2.0));
        }
    }
    s
}

fn evaluation(c: &mut Criterion) {
    for solver in [Solver::Structured, Solver::General] {
        for (name, sys) in systems(solver) {
            let st = states(&sys);
            let mut sd = sys.create_data();
            let mut k = 0;
            let label = format!(
                "evaluate/{name}/{}",
                if solver == Solver::Structured {
                    "structured"
                } else {
                    "general_lu"
                }
            );
            c.bench_function(&label, |b| {
                b.iter(|| {
                    k = (k + 1) % 64;
                    sys.forward_dynamics(&mut sd, &st.q[k], &st.qd[k], &st.u[k], Some(&st.i[k]))
                        .unwrap();
                    black_box(sd.qdd());
                })
            });
            if solver == Solver::Structured {
                let mut k = 0;
                c.bench_function(&format!("prepare/{name}"), |b| {
                    b.iter(|| {
                        k = (k + 1) % 64;
                        sys.prepare(&mut sd, &st.q[k], &st.qd[k]).unwrap();
                        black_box(sd.reaction_coefficients());
                    })
                });
            }
        }
    }
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(50)
}

criterion_group! { name = benches; config = config(); targets = evaluation }
criterion_main!(benches);
