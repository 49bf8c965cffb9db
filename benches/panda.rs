//! Criterion benchmark of the Panda bracing scenario (`scenarios/panda_brace.toml`): the whole
//! 20-s run in each controller form (7 joints, the elbow contact and 32 collision candidates
//! against the table, RK4 at 5 ms), and the same run without the candidates.
//!
//! `cargo bench --bench panda` (needs the example-robot-data Python package: the URDF is read
//! from it, through `$BRACING_ROBOT_DATA` or `python3`).

// The tests' helpers (the bench uses the scenario per form only).
#[allow(dead_code)]
#[path = "../tests/support/panda.rs"]
mod panda;

use bracing::control::BracingForm;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn whole_run(c: &mut Criterion) {
    let forms = [
        ("inverse_dynamics", BracingForm::InverseDynamics),
        ("priority", BracingForm::Priority),
        ("paper", BracingForm::Paper),
    ];
    let mut g = c.benchmark_group("panda_brace");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, form) in forms {
        let Some(sc) = panda::panda_scenario(form) else {
            return;
        };
        g.bench_function(format!("run_20s/{name}"), |b| {
            b.iter(|| black_box(sc.run().unwrap()))
        });
    }
    // The cost of the candidates: the same run with the table checked against nothing.
    if let Some(mut sc) = panda::panda_scenario(BracingForm::InverseDynamics) {
        sc.obstacles.clear();
        g.bench_function("run_20s/inverse_dynamics_no_candidates", |b| {
            b.iter(|| black_box(sc.run().unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, whole_run);
criterion_main!(benches);
