//! Criterion benchmarks of the collision-candidate check: the gaps of 6 candidate
//! contacts of the paper arm from the step's kinematics, against one step of the paper
//! scenario and one prepare (the kinematics and the augmented system the step evaluates 4
//! times).
//!
//! The 6 candidates: the wrist, the hand and the tip of link 1 on the table (the elbow is held
//! there by the braced contact), and the elbow, the wrist and the hand on a wall y = 1.5 m.
//!
//! `cargo bench --bench collisions`

use bracing::contact::collision::candidate_gaps;
use bracing::contact::{ObstacleSpec, Plane, SurfaceSpec, candidate_contacts};
use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn plane(name: &str, normal: [f64; 3], offset: f64) -> ObstacleSpec {
    ObstacleSpec {
        name: name.into(),
        surface: SurfaceSpec::Plane(Plane { normal, offset }),
        friction: 0.1,
        static_friction: None,
        restitution: 0.0,
    }
}

fn candidates(c: &mut Criterion) {
    let sc = Scenario::paper();
    let system = sc.system().unwrap();
    let obstacles = [
        plane("table", [0.0, 0.0, 1.0], 0.0),
        plane("wall", [0.0, -1.0, 0.0], -1.5),
    ];
    let mut contacts = candidate_contacts(system.model(), &obstacles, system.contacts()).unwrap();
    contacts.truncate(6);
    assert_eq!(contacts.len(), 6);
    let mut sd = system.create_data();
    let qd = [0.1, -0.2, 0.3, -0.1];
    system.prepare(&mut sd, &PAPER_INITIAL_Q, &qd).unwrap();
    let mut gaps = [0.0; 6];
    c.bench_function("candidates/gaps6", |b| {
        b.iter(|| {
            candidate_gaps(system.model(), &sd, black_box(&contacts), &mut gaps).unwrap();
            black_box(&gaps);
        })
    });
    c.bench_function("candidates/prepare", |b| {
        b.iter(|| {
            system
                .prepare(&mut sd, black_box(&PAPER_INITIAL_Q), &qd)
                .unwrap();
        })
    });
    c.bench_function("candidates/step", |b| {
        b.iter_batched_ref(
            || sc.build().unwrap(),
            |sim| {
                sim.step().unwrap();
            },
            criterion::BatchSize::LargeInput,
        )
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = candidates
}
criterion_main!(benches);
